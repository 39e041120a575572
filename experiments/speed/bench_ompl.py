"""OMPL on the certification's checker, and the certified neural planner (panda): RRTConnect
(5 s budget, simplified 0.5 s; 10 free starts, seed 0) and RRT* (2 s, simplified; 6 starts) to
the robot's goal, with the Domain's motion checks (``segment_valid``), OMPL's motion-check
time and the configurations checked (``contains``) counted; the 10 data paths of that goal
(the roadmap, ``PathDataConfig()``, nothing cached); certified neural queries (``--field``,
default runs/panda-pipeline: 30 one by one, 100 as one batch; a digest of the plans). Against a
baseline commit: this same file run on its package, saved, then compared (README.md)."""

from __future__ import annotations

import hashlib
import time
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from cspace_geodesic.data.goal_paths import PathDataConfig, ompl_path_data
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.reference import ompl as ompl_module
from cspace_geodesic.reference.ompl import OmplConfig, OmplPlanner

ROOT = Path(__file__).resolve().parents[2]
FIELDS = ("runs/panda-pipeline",)
TALLY = {"motions": 0, "motion_seconds": 0.0, "segments": 0, "states": 0}


class Counting(CSpaceDomain):
    """The Domain, counting the motions and configurations it checks."""

    def segment_valid(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        TALLY["segments"] += len(a)
        return super().segment_valid(a, b)

    def contains(self, x: np.ndarray) -> np.ndarray:
        TALLY["states"] += len(x)
        return super().contains(x)


@pytest.fixture(autouse=True)
def counted_motions(monkeypatch: pytest.MonkeyPatch) -> None:
    """OMPL's motion checks timed (the validator of this package and of the baselines)."""
    check = ompl_module._DomainMotionValidator.checkMotion

    def counted(self, a, b):  # noqa: ANN001 (OMPL states)
        t0 = time.perf_counter()
        ok = check(self, a, b)
        TALLY["motions"] += 1
        TALLY["motion_seconds"] += time.perf_counter() - t0
        return ok

    monkeypatch.setattr(ompl_module._DomainMotionValidator, "checkMotion", counted)
    TALLY.update(motions=0, motion_seconds=0.0, segments=0, states=0)


@cache
def panda() -> Counting:
    return Counting.from_toml(ROOT / "robots" / "panda.toml")


@pytest.mark.parametrize("name", ["RRTConnect", "RRTstar"])
def bench_ompl(benchmark, name: str) -> None:
    domain = panda()
    n, budget = (10, 5.0) if name == "RRTConnect" else (6, 2.0)
    benchmark.group = f"OMPL {name}, {n} queries ({budget} s budget, simplified)"
    starts, planner = domain.sample_interior(n, np.random.default_rng(0)), OmplPlanner(domain)
    out = benchmark.pedantic(lambda: [planner.plan(s, domain.robot.goal, OmplConfig(
        planner=name, budget=budget, seed=i)) for i, s in enumerate(starts)], rounds=1)
    seconds = sum(r.seconds for r in out)
    lengths = [r.length for r in out if r.exact]
    benchmark.extra_info.update({
        "exact": sum(r.exact for r in out),
        "median s per query": float(np.median([r.seconds for r in out])),
        "motion checks/s": TALLY["motions"] / seconds,
        "ms per motion check": 1e3 * TALLY["motion_seconds"] / max(1, TALLY["motions"]),
        "configurations checked/s": TALLY["states"] / seconds,
        "mean length (rad)": float(np.mean(lengths)) if lengths else None})


def bench_data_paths(benchmark) -> None:
    benchmark.group = "the data paths of the goal (roadmap, 10 paths)"
    data = benchmark.pedantic(lambda: ompl_path_data(panda(), None, PathDataConfig(
        paths=10, seed=0), use_cache=False), rounds=1)
    benchmark.extra_info.update({"paths": data.n_paths, "failed starts": data.failures})


@pytest.mark.parametrize("name", ["sequential, 30", "batch of 100"])
def bench_neural(benchmark, field_dir: Path, name: str) -> None:
    from cspace_geodesic.planning.planner import NeuralPlanner
    from cspace_geodesic.training.robot import load_robot_field

    field = load_robot_field(field_dir)
    starts = field.domain.sample_interior(100, np.random.default_rng(0))
    planner = NeuralPlanner(field)
    planner.plan_batch(starts[:5])  # warm-up
    benchmark.group = f"certified neural queries, {field_dir}"
    run = ((lambda: [planner.plan(s) for s in starts[:30]]) if name.startswith("sequential")
           else (lambda: planner.plan_batch(starts)))
    plans = benchmark.pedantic(run, rounds=1)
    benchmark.extra_info.update({
        "successes": sum(p.success for p in plans),
        "plans digest": hashlib.sha256(repr([[str(p.failure), p.steps, round(p.length, 9)]
                                             for p in plans]).encode()).hexdigest()[:12]})
