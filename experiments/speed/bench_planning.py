"""Batched planning: certified queries per second at batch 1, 10, 100 and 1000 against
sequential, with today's certification and with the one before issue 16 ("old checker":
no covering spheres, ``RobotCollision`` levels off, the points checked before the proof), and
OMPL RRTConnect (5 s budget, the comparison's configuration) from 20 of the starts to the same
goal on each checker (for OMPL the old one also checks every point of a motion at once:
``segment_screen = 1``). Panda, the field of the robot pipeline (``--field``, default
runs/panda-pipeline), random free starts (seed 0); each variant's plans are compared with the
sequential ones, query by query."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager, nullcontext
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from cspace_geodesic.domains.cspace import SEGMENT_SCREEN
from cspace_geodesic.planning.planner import NeuralPlanner
from cspace_geodesic.reference.ompl import OmplConfig, OmplPlanner
from cspace_geodesic.training.robot import load_robot_field

ROOT = Path(__file__).resolve().parents[2]
FIELDS = ("runs/panda-pipeline",)
VARIANTS = {"sequential": 0, "batch 1": 1, "batch 10": 10, "batch 100": 100}


@contextmanager
def old_certification(domain) -> Iterator[None]:
    """The certification before issue 16: no covering spheres and the points checked before
    the proof (``proof_suffices`` False); today's again after it."""
    domain.proof_suffices = False  # the instance's, over the class's True
    try:
        with domain.robot.collision.levels(False):
            yield
    finally:
        del domain.proof_suffices


@cache
def setup(field_dir: Path, device: str) -> tuple[NeuralPlanner, np.ndarray]:
    field = load_robot_field(field_dir, device=device)
    planner = NeuralPlanner(field)
    planner.plan_batch(planner.domain.sample_interior(5, np.random.default_rng(1)))  # warm-up
    return planner, field.domain.sample_interior(1000, np.random.default_rng(0))


def plan(planner: NeuralPlanner, starts: np.ndarray, batch: int, old: bool) -> list:
    with old_certification(planner.domain) if old else nullcontext():
        if batch == 0:
            return [planner.plan(s) for s in starts]
        return [p for i in range(0, len(starts), batch)
                for p in planner.plan_batch(starts[i:i + batch])]


@cache
def sequential_plans(field_dir: Path, device: str) -> list:
    planner, starts = setup(field_dir, device)
    return plan(planner, starts[:100], 0, False)


def same(a, b) -> bool:
    return (a.success == b.success and a.failure == b.failure and a.steps == b.steps
            and a.path.shape == b.path.shape and np.allclose(a.path, b.path, atol=1e-6))


@pytest.mark.parametrize("checker", ["today's", "old checker"])
@pytest.mark.parametrize("name", [*VARIANTS, "batch 1000"])
def bench_planning(benchmark, field_dir: Path, device: str, name: str, checker: str) -> None:
    planner, starts = setup(field_dir, device)
    if name == "batch 1" and checker != "today's":
        pytest.skip("batch 1 on today's checker only")
    n, batch = (1000, 1000) if name == "batch 1000" else (100, VARIANTS[name])
    benchmark.group = f"{n} certified queries (panda, {field_dir})"
    benchmark.extra_info["variant"] = f"{name}, {checker}"
    plans = benchmark.pedantic(plan, (planner, starts[:n], batch, checker != "today's"),
                               rounds=1 if n == 1000 else 2)
    seq = sequential_plans(field_dir, device)
    benchmark.extra_info.update({
        "certified queries/s": n / benchmark.stats.stats.median,
        "plans = sequential": f"{sum(map(same, seq, plans))}/{len(seq)}",
        "success": float(np.mean([p.success for p in plans]))})


@pytest.mark.parametrize("name", ["today's", "old checker"])
def bench_rrt_connect(benchmark, field_dir: Path, device: str, name: str) -> None:
    """RRTConnect from 20 of the starts to the field's goal, on each checker."""
    planner, starts = setup(field_dir, device)
    benchmark.group = "OMPL RRTConnect, 20 queries (5 s budget)"
    ompl, domain = OmplPlanner(planner.domain), planner.domain

    def run() -> list:
        domain.segment_screen = SEGMENT_SCREEN if name == "today's" else 1
        try:
            with domain.robot.collision.levels(name == "today's"):  # OMPL's motions: points
                return [ompl.plan(s, planner.field.goal, OmplConfig(
                    planner="RRTConnect", budget=5.0, seed=i)) for i, s in enumerate(starts[:20])]
        finally:
            domain.segment_screen = SEGMENT_SCREEN

    out = benchmark.pedantic(run, rounds=1)
    benchmark.extra_info.update({"exact": sum(r.exact for r in out),
                                 "median s per query": float(np.median([r.seconds for r in out]))})
