"""Where a certified panda query's time goes, and the floor its components set (issue 16).

The planner of bench_planning.py (``--field``, default runs/panda-pipeline; random free starts,
seed 0) plans 50 starts one by one and 100 as one batch, the calls it is built from timed where
they are made: the field (the descent's ``Field.evaluator`` calls), forward kinematics (the
proof's ``PinocchioScene.object_poses``), the covering-sphere bounds
(``SphereChecker.pair_gaps``) and the exact distances (``RobotCollision.pair_distances``):
calls, rows and ms per query in extra_info (a component not called is absent), the rest being
bookkeeping, bounding volumes and collision tests. Targets: sequential ≤ 20 ms; batch 100
≤ 3.3 ms a query and ≥ 10× sequential. Then each component alone: one field call at one point
(a fresh Panda-sized field: the cost does not depend on the weights), whole, the network's
tensor operations, their 11 matrix products, and compiled (``--compile``); pytorch-kinematics
FK (the kinematics of the clearance and the viewer) at 1-1024 configurations, eager and
compiled."""

from __future__ import annotations

import time
import warnings
from collections import defaultdict
from contextlib import contextmanager
from functools import cache
from pathlib import Path

import numpy as np
import pytest
import torch
from bench_planning import setup

from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.field import closed_form
from cspace_geodesic.field.config import TrainConfig
from cspace_geodesic.field.field import Field
from cspace_geodesic.field.model import GeodesicModel
from cspace_geodesic.robot.collision import RobotCollision
from cspace_geodesic.robot.pinocchio_scene import PinocchioScene
from cspace_geodesic.robot.sphere_checker import SphereChecker

ROOT = Path(__file__).resolve().parents[2]
FIELDS = ("runs/panda-pipeline",)
# (class, method, its row argument's position; None: the method returns the function timed,
# whose first argument holds the rows)
COMPONENTS = {"field": (Field, "evaluator", None), "FK": (PinocchioScene, "object_poses", 1),
              "sphere bounds": (SphereChecker, "pair_gaps", 2),
              "FCL distances": (RobotCollision, "pair_distances", 2)}


@contextmanager
def timed_components():
    """Each component's method wrapped with a timer; yields {name: [calls, rows, seconds]}."""
    tally: dict[str, list[float]] = defaultdict(lambda: [0, 0, 0.0])
    saved = {name: getattr(cls, attr) for name, (cls, attr, _) in COMPONENTS.items()}
    for name, (cls, attr, row_arg) in COMPONENTS.items():
        def timed(*args, _f=saved[name], _n=name, _r=row_arg, **kwargs):
            t0 = time.perf_counter()
            out = _f(*args, **kwargs)
            entry = tally[_n]
            entry[0] += 1
            entry[1] += len(args[_r]) if len(args) > _r else 0
            entry[2] += time.perf_counter() - t0
            return out

        def timed_evaluator(*args, _f=saved[name], _n=name, **kwargs):
            evaluate = _f(*args, **kwargs)
            return lambda x: timed(x, _f=evaluate, _n=_n, _r=0)

        setattr(cls, attr, timed if row_arg is not None else timed_evaluator)
    try:
        yield tally
    finally:
        for name, (cls, attr, _) in COMPONENTS.items():
            setattr(cls, attr, saved[name])


@pytest.mark.parametrize("name", ["sequential, 50 starts", "batch of 100"])
def bench_query_split(benchmark, field_dir: Path, device: str, name: str) -> None:
    planner, starts = setup(field_dir, device)
    benchmark.group = "a certified panda query, split into its components"
    n = 50 if name.startswith("sequential") else 100

    def run() -> None:
        if n == 50:
            [planner.plan(s) for s in starts[:n]]
        else:
            planner.plan_batch(starts[:n])

    with timed_components() as tally:
        benchmark.pedantic(run, rounds=1)
    total = 1e3 * benchmark.stats.stats.median / n
    parts = {k: 1e3 * v[2] / n for k, v in tally.items()}
    benchmark.extra_info.update({"ms per query": total, **{
        f"{k}: calls / rows / ms": f"{v[0] / n:.1f} / {v[1] / n:.0f} / {parts[k]:.2f}"
        for k, v in tally.items()}, "the rest ms": total - sum(parts.values())})


def compiled(fn, example: tuple):
    """``torch.compile(fn, dynamic=True)``, called once."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        c = torch.compile(fn, dynamic=True)
        with torch.inference_mode():
            c(*example)
    return c


@cache
def panda() -> tuple[CSpaceDomain, Field]:
    domain = CSpaceDomain.from_toml(ROOT / "robots" / "panda.toml")
    torch.manual_seed(0)
    return domain, Field(GeodesicModel(domain.bounds, 128, 5), domain, domain.robot.goal,
                         TrainConfig())


@pytest.mark.parametrize("name", ["field call", "network's tensor operations",
                                  "its 11 matrix products", "network, compiled"])
def bench_field_call(benchmark, request, name: str) -> None:
    if "compiled" in name and not request.config.getoption("--compile"):
        pytest.skip("torch.compile: pass --compile")
    benchmark.group = "one field call at one point (float64)"
    domain, field = panda()
    model, x = field.model, domain.sample_interior(1, np.random.default_rng(1))
    xt, goal = torch.as_tensor(x), torch.as_tensor(field.goal)
    first, bias, back, *params = closed_form._goal_fold(model, goal, torch.float64)
    a = torch.addmm(bias, xt, first).view(2, -1)
    weights, hidden = params[0:-2:2], torch.zeros(2, model.width, dtype=torch.float64)

    def products() -> None:
        torch.addmm(bias, xt, first)
        for w in weights[1:]:
            torch.addmm(hidden[0], hidden, w.t())
        torch.addmm(params[-1], hidden, params[-2].t())
        for w in weights[1:]:
            torch.addmm(hidden, hidden, w)
        hidden.reshape(1, -1) @ back

    def network(a_: torch.Tensor) -> object:
        return closed_form._from_first_layer(a_, tuple(params), keep=False)

    fns = {"field call": lambda: field(x, float64=True), "its 11 matrix products": products,
           "network's tensor operations": lambda: network(a)}
    if "compiled" in name:
        c = compiled(network, (a,))
        fns[name] = lambda: c(a)
    with torch.inference_mode():
        benchmark(fns[name])


@pytest.mark.parametrize("rows", [1, 16, 128, 1024])
@pytest.mark.parametrize("name", ["eager", "compiled"])
def bench_fk(benchmark, request, rows: int, name: str) -> None:
    """pytorch-kinematics' batched FK (``forward_kinematics_tensor``)."""
    if name == "compiled" and not request.config.getoption("--compile"):
        pytest.skip("torch.compile: pass --compile")
    benchmark.group = f"panda FK, {rows} configurations"
    kin = panda()[0].robot.kinematics
    th = kin.full_joints(np.random.default_rng(2).uniform(-1, 1, (rows, kin.dof)))
    fk = kin.chain.forward_kinematics_tensor
    fk = compiled(fk, (th,)) if name == "compiled" else fk
    with torch.inference_mode():
        benchmark(fk, th)
