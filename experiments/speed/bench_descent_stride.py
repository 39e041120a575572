"""The descent's straight-stretch steps against a fixed cap: for each trained field
(``--field``, default the four below where present), 300 random free starts (seed 1) planned
by the batched raw descent (``NeuralPlanner.plan_batch``, certified) with the fixed cap of
0.05 rad (``DescentConfig(straight_step=0.05)``, before issue 16's third pass) and with
``DescentConfig()`` (the cap doubles up to ``straight_step`` on straight stretches): time,
certified raw success, mean steps, median length of the successes, share of same outcome."""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np
import pytest

from cspace_geodesic.planning.planner import NeuralPlanner
from cspace_geodesic.planning.results import DescentConfig
from cspace_geodesic.training.robot import load_robot_field

FIELDS = ("runs/panda-pipeline", "runs/approach/panda", "runs/planar2-pipeline-quick",
          "runs/mbm/cage-0004/field")
VARIANTS = {"fixed cap 0.05": DescentConfig(straight_step=0.05), "straight steps": DescentConfig()}
STARTS = 300


@cache
def planner_and_starts(field_dir: Path, name: str) -> tuple[NeuralPlanner, np.ndarray]:
    field = load_robot_field(field_dir)
    return (NeuralPlanner(field, VARIANTS[name]),
            field.domain.sample_interior(STARTS, np.random.default_rng(1)))


@cache
def plans(field_dir: Path, name: str) -> list:
    planner, starts = planner_and_starts(field_dir, name)
    return planner.plan_batch(starts)


@pytest.mark.parametrize("name", list(VARIANTS))
def bench_descent_stride(benchmark, field_dir: Path, name: str) -> None:
    planner, starts = planner_and_starts(field_dir, name)
    benchmark.group = f"{STARTS} certified batched queries, {field_dir}"
    benchmark.pedantic(planner.plan_batch, (starts,), rounds=3)
    ps, others = plans(field_dir, name), [plans(field_dir, k) for k in VARIANTS]
    ok = [p for p in ps if p.success]
    benchmark.extra_info.update({
        "certified queries/s": STARTS / benchmark.stats.stats.median,
        "raw success": len(ok) / len(ps), "mean steps": float(np.mean([p.steps for p in ps])),
        "median length (rad)": float(np.median([p.length for p in ok])) if ok else None,
        "same outcome": float(np.mean([a.success == b.success for a, b in zip(*others,
                                                                                strict=True)]))})
