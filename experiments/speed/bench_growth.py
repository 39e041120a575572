"""Cost growth with the number of joints: planar2 (2), ur5 (6), panda (7). Per robot: a fresh
sample bank (1000 free / 300 boundary samples, seed 12345; its rates and the time they imply for
the pipeline's 20000 / 10000), planar2's data paths (``PathDataConfig(paths=10)``, today the
roadmap), training (60 fixed iterations on the banked domain with the pipeline's data,
``training_step`` autograd and closed_form), 20 certified queries (sequential, batched) and the
field alone (float32, float64) at 1 to 10000 points. Fields and data: ``runs/<robot>-pipeline``
(a robot without one is skipped); the pipelines' own times: experiments/results/<robot>/."""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np
import pytest

from cspace_geodesic.data.dataset import Dataset
from cspace_geodesic.data.goal_paths import PathDataConfig, ompl_path_data
from cspace_geodesic.data.sources import FixedData
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.field.config import TrainConfig
from cspace_geodesic.planning.planner import NeuralPlanner
from cspace_geodesic.samples.bank import load_or_create_bank
from cspace_geodesic.samples.banked_domain import BankedDomain
from cspace_geodesic.training.robot import load_robot_field
from cspace_geodesic.training.trainer import train_field

ROOT = Path(__file__).resolve().parents[2]
ROBOTS = ("planar2", "ur5", "panda")
FREE, BOUNDARY, PIPELINE_BANK = 1000, 300, (20_000, 10_000)


def run_dir(robot: str) -> Path:
    folder = ROOT / "runs" / f"{robot}-pipeline"
    if not (folder / "model.pt").is_file():
        pytest.skip(f"no pipeline run {folder}")
    return folder


@cache
def domain(robot: str) -> CSpaceDomain:
    return CSpaceDomain.from_toml(ROOT / "robots" / f"{robot}.toml")


@pytest.mark.parametrize("name", ROBOTS)
def bench_bank(benchmark, tmp_path: Path, name: str) -> None:
    benchmark.group = f"a fresh sample bank, {FREE} free / {BOUNDARY} boundary"
    bank = benchmark.pedantic(lambda: load_or_create_bank(
        domain(name), FREE, BOUNDARY, seed=12345, cache_dir=tmp_path, progress=False), rounds=1)
    free, boundary = FREE / bank.seconds_free, BOUNDARY / bank.seconds_boundary
    benchmark.extra_info.update({"free/s": free, "boundary/s": boundary,
                                 "implied s for 20000 / 10000": PIPELINE_BANK[0] / free
                                 + PIPELINE_BANK[1] / boundary})


def bench_planar2_data(benchmark, tmp_path: Path) -> None:
    benchmark.group = "data paths, planar2: PathDataConfig(paths=10), one worker"
    data = benchmark.pedantic(lambda: ompl_path_data(
        domain("planar2"), None, PathDataConfig(paths=10), workers=1,
        cache_dir=tmp_path, use_cache=False), rounds=1)
    benchmark.extra_info.update({"paths": data.n_paths, "points": data.n_points})


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("name", ["autograd", "closed_form"])
def bench_training(benchmark, tmp_path: Path, device: str, robot: str, name: str) -> None:
    folder, dom = run_dir(robot), domain(robot)
    benchmark.group = f"training, {robot}: 60 iterations (Soner weight 100)"
    bank = load_or_create_bank(dom, FREE, BOUNDARY, seed=12345, cache_dir=tmp_path,
                               progress=False)
    cfg = TrainConfig(seed=0, min_iterations=60, max_iterations=60, weight_soner=100.0,
                      training_step=name, device=device)
    data = FixedData(Dataset.load(folder / "data.npz"))
    _, res = benchmark.pedantic(lambda: train_field(BankedDomain(dom, bank), dom.robot.goal,
                                                    data, cfg, progress=False), rounds=2)
    benchmark.extra_info["implied s for 2000 iterations"] = 2000 / res.iterations_per_second


@cache
def field_and_starts(robot: str, device: str) -> tuple:
    field = load_robot_field(run_dir(robot), device=device)
    return field, field.domain.sample_interior(20, np.random.default_rng(0))


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("name", ["sequential", "batched"])
def bench_query(benchmark, device: str, robot: str, name: str) -> None:
    field, starts = field_and_starts(robot, device)
    benchmark.group = f"20 certified queries, {robot}"
    planner = NeuralPlanner(field)
    run = ((lambda: [planner.plan(s) for s in starts]) if name == "sequential"
           else (lambda: planner.plan_batch(starts)))
    benchmark.pedantic(run, rounds=2, warmup_rounds=1)


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("batch", [1, 10, 100, 1000, 10_000])
@pytest.mark.parametrize("name", ["float32", "float64"])
def bench_field_batch(benchmark, device: str, robot: str, batch: int, name: str) -> None:
    field = field_and_starts(robot, device)[0]
    benchmark.group = f"field call, {robot}, {batch} points"
    low, high = field.domain.bounds
    x = np.random.default_rng(1).uniform(low, high, size=(batch, field.dim))
    benchmark(field, x, float64=name == "float64")
