"""One configuration at a time: the field's d and ∇d through torch (float32, float64: the
descent's path before issue 42), the numpy reference and the compiled kernel
(field/fused_inference.py, the descent's path now: with libmvec's erf and exp, and with libm's),
per call at N = 1 and 100 on a fresh Panda-sized field (7 joints, ResMLP 5 × 128, seed 0: the
cost does not depend on the weights); then whole sequential certified queries
(``NeuralPlanner.plan``) of each ``--field`` on 30 free starts (seed 0): the torch path against
the compiled ones, their paths compared, and each query's own median time (``median query``,
timed one by one after the rounds)."""

from __future__ import annotations

import time
from functools import cache
from pathlib import Path

import numpy as np
import pytest
import torch

from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.field.config import TrainConfig
from cspace_geodesic.field.field import Field
from cspace_geodesic.field.fused_inference import (
    BUILDS,
    fused_goal_evaluator,
    kernel_library,
    numpy_goal_evaluator,
)
from cspace_geodesic.field.model import GeodesicModel
from cspace_geodesic.planning.planner import NeuralPlanner

ROOT = Path(__file__).resolve().parents[2]
FIELDS = ("runs/mbm/bookshelf_small-0004/field", "runs/mbm/table_under_pick-0004/field",
          "runs/panda-query/field")
EVALUATORS = ("torch float32", "torch float64", "numpy float64", "compiled float64",
              "compiled float64, libm")
QUERIES = 30


class TorchField(Field):
    """A field that answers through torch in float64 too: the descent's path before issue 42."""

    def _answer(self, goal, float64):
        return self._torch_answer(goal, float64)


def libm_kernel():
    """The kernel's plain build (libm's scalar erf and exp), or None where it does not build."""
    return kernel_library(BUILDS[-1:])


class LibmField(Field):
    """A field whose float64 answers come from the kernel's libm build."""

    def _answer(self, goal, float64):
        fused = fused_goal_evaluator(self.model, goal, libm_kernel()) if float64 else None
        return fused if fused is not None else self._torch_answer(goal, float64)


@cache
def evaluators() -> tuple[dict, CSpaceDomain]:
    domain = CSpaceDomain.from_toml(ROOT / "robots" / "panda.toml")
    torch.manual_seed(0)
    field = TorchField(GeodesicModel(domain.bounds, 128, 5), domain, domain.robot.goal,
                       TrainConfig())
    return dict(zip(EVALUATORS, (field.evaluator(), field.evaluator(True),
                                 numpy_goal_evaluator(field.model, field.goal),
                                 fused_goal_evaluator(field.model, field.goal),
                                 fused_goal_evaluator(field.model, field.goal, libm_kernel())),
                             strict=True)
                ), domain


@pytest.mark.parametrize("n", [1, 100])
@pytest.mark.parametrize("name", EVALUATORS)
def bench_field_call(benchmark, name: str, n: int) -> None:
    fns, domain = evaluators()
    benchmark.group = f"field call, N = {n}"
    x = domain.sample_interior(n, np.random.default_rng(0))
    d, g = benchmark(fns[name], x)
    d64, g64 = fns["torch float64"](x)
    gap = float(max(np.abs(d - d64).max(), np.abs(g - g64).max()))
    benchmark.extra_info["max abs diff vs torch float64"] = gap
    assert gap < (1e-4 if name == "torch float32" else 1e-9)


@cache
def planners(field_dir: Path) -> dict[str, NeuralPlanner]:
    compiled = Field.load(field_dir)
    slow = TorchField(compiled.model, compiled.domain, compiled.goal, compiled.config)
    libm = LibmField(compiled.model, compiled.domain, compiled.goal, compiled.config)
    return {"torch": NeuralPlanner(slow), "compiled": NeuralPlanner(compiled),
            "compiled, libm": NeuralPlanner(libm)}


@cache
def plans(field_dir: Path, name: str) -> list:
    planner = planners(field_dir)[name]
    starts = planner.domain.sample_interior(QUERIES, np.random.default_rng(0))
    return [planner.plan(s) for s in starts]


@pytest.mark.parametrize("name", ["torch", "compiled, libm", "compiled"])
def bench_certified_query(benchmark, field_dir: Path, name: str) -> None:
    """30 sequential certified queries; the compiled paths' waypoints equal torch's."""
    benchmark.group = f"{QUERIES} sequential certified queries, {field_dir}"
    planner = planners(field_dir)[name]
    starts = planner.domain.sample_interior(QUERIES, np.random.default_rng(0))
    benchmark.pedantic(lambda: [planner.plan(s) for s in starts], rounds=3, warmup_rounds=1)
    each = []
    for s in starts:
        t0 = time.perf_counter()
        planner.plan(s)
        each.append(time.perf_counter() - t0)
    gap = max(float(np.abs(a.path - b.path).max()) if len(a.path) == len(b.path) else np.inf
              for a, b in zip(plans(field_dir, "torch"), plans(field_dir, name), strict=True))
    benchmark.extra_info.update({
        "median query (ms)": 1e3 * float(np.median(each)),
        "largest waypoint difference (rad)": gap,
        "raw success": float(np.mean([r.success for r in plans(field_dir, name)]))})
    assert gap < 1e-6
