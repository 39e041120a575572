"""The ``pipeline`` runner: one robot end to end, sample banks -> data paths -> train ->
compare with OMPL (and fast marching for 2 joints). Writes the field to ``run_dir`` and the
results to OUT: train.json, metrics.json (2 joints: against FMM), compare.json, compare.md,
summary.md and, for 2 joints, field.png (field, FMM contours, data paths and the neural plans
of the comparison). ``make demo`` runs experiments/robots/pipeline_planar2_quick.toml."""

from __future__ import annotations

import platform
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import torch

from cspace_geodesic.core.atomic_io import write_atomic, write_json
from cspace_geodesic.core.errors import InputError
from cspace_geodesic.core.provenance import capture, cli_rerun_command, stamped
from cspace_geodesic.data.goal_paths import PathDataConfig
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.evaluation.comparison import CompareConfig, compare
from cspace_geodesic.evaluation.robot_metrics import fmm_metrics
from cspace_geodesic.planning.descent_check import validator_for
from cspace_geodesic.planning.planner import NeuralPlanner
from cspace_geodesic.reference.robot_fmm import robot_fmm_reference
from cspace_geodesic.training.robot import (
    ROBOT_TRAIN_CONFIG,
    RobotDataConfig,
    default_convergence,
    train_robot,
    with_default_levers,
)


@dataclass(frozen=True)
class Config:
    """One robot's pipeline: data, training and comparison sizes."""

    robot: str
    """Robot config, e.g. robots/planar2.toml."""
    run_dir: str
    """The trained field's folder (not committed)."""
    paths: int = 10
    """Data paths K."""
    path_budget: float = 2.0
    """Seconds per data path of an OMPL path_planner."""
    path_planner: str = "roadmap"
    """Planner of the data paths: roadmap (train's default) or an OMPL planner."""
    max_failures: int = 10
    """Data starts OMPL may fail on before giving up."""
    free: int = 20_000
    """Free bank size."""
    boundary: int = 10_000
    """Boundary bank size."""
    iterations: int = 2000
    """Training iterations (fixed)."""
    weight_soner: float = 100.0
    """Soner loss weight (ROBOT_TRAIN_CONFIG's)."""
    queries: int = 100
    """Comparison queries."""
    ompl_budget: float = 5.0
    """RRT* budget per comparison query (s)."""
    seed: int = 0
    """Seed of the banks, data, training and queries."""
    levers: bool = True
    """The default levers of 'train ROBOT.toml' (shell data paths, goal-region banks where
    they apply); false: the committed robot results' setting."""

    def __post_init__(self) -> None:
        for name in ("paths", "free", "boundary", "iterations", "queries"):
            if getattr(self, name) < 1:
                raise InputError(f"{name} must be >= 1, got {getattr(self, name)}")


def run(config: Config, out: Path, workers: int = 1, ray_address: str | None = None) -> int:
    """Train the robot's field and compare it with OMPL; exit status 0."""
    capture()
    torch.set_num_threads(1)
    command = cli_rerun_command()
    domain = CSpaceDomain.from_toml(Path(config.robot))
    name = domain.name
    run_dir = Path(config.run_dir)
    data = RobotDataConfig(n_free=config.free, n_boundary=config.boundary, bank_seed=config.seed,
                           data=PathDataConfig(paths=config.paths, budget=config.path_budget,
                                               max_failures=config.max_failures,
                                               planner=config.path_planner, seed=config.seed))
    if config.levers:  # what `train ROBOT.toml` adds (docs/raw-success.md)
        data = with_default_levers(domain, data)
    train = ROBOT_TRAIN_CONFIG.replace(seed=config.seed, min_iterations=config.iterations,
                                       max_iterations=config.iterations,
                                       weight_soner=config.weight_soner,
                                       convergence=default_convergence(data))
    t0 = time.perf_counter()
    print(f"[{name}] sample banks, data ({config.paths} paths), train "
          f"({config.iterations} iterations) ...", flush=True)
    run = train_robot(domain, data, train, workers=workers, progress=True,
                      validator=validator_for(domain, domain.robot.goal, train))
    print(f"[{name}] banks {run.seconds['bank']:.0f} s, data {run.seconds['data']:.0f} s "
          f"({run.data.n_paths} paths, {run.data.n_points} points), train "
          f"{run.seconds['train']:.0f} s ({run.result.iterations_per_second:.1f} it/s)",
          flush=True)
    metrics = fmm_metrics(run.field) if domain.dim <= 2 else None
    run.save(run_dir, data, metrics=metrics.to_json() if metrics else None)
    print(f"[{name}] compare on {config.queries} queries (RRT* {config.ompl_budget:g} s) ...",
          flush=True)
    reference = robot_fmm_reference(domain) if domain.dim <= 2 else None
    cmp = compare(run.field, CompareConfig(queries=config.queries, seed=config.seed,
                                           ompl_budget=config.ompl_budget),
                  reference=reference, workers=workers)
    data_time = run.seconds.get("bank", 0.0) + run.seconds.get("data", 0.0)
    cmp.save(out, command, {"training_time": sum(run.seconds.values()), "data_time": data_time})
    settings = asdict(config)
    write_json(out / "train.json", stamped({
        "robot": name, "command": command, "seconds_total": time.perf_counter() - t0,
        "seconds": run.seconds, "train_result": run.result.to_json(), "data": run.data.summary(),
        "robot_hash": run.robot_hash, "run_dir": str(run_dir),
        "machine": {"cpu": platform.processor() or platform.machine(),
                    "torch_threads": torch.get_num_threads()}}, settings))
    if metrics:
        write_json(out / "metrics.json", stamped({**metrics.to_json(), "command": command},
                                                 settings))
    text = summary(config, data, run, metrics, cmp, command)
    write_atomic(out / "summary.md", lambda tmp: tmp.write_text(text))
    if domain.dim == 2:
        from cspace_geodesic.viz.robot_figure import robot_field_figure

        plans = [r.path for r in NeuralPlanner(run.field).plan_batch(cmp.starts[:20])]
        robot_field_figure(out / "field.png", run.field, run.data.paths, plans)
    print(text)
    print(f"[{name}] results -> {out}; field -> {run_dir} "
          f"({time.perf_counter() - t0:.0f} s in all)")
    return 0


def summary(config: Config, data: RobotDataConfig, run, metrics, cmp, command: str) -> str:
    """summary.md: the data, the training, the FMM error (2 joints) and the comparison."""
    lines = [f"# {run.field.domain.name}: learned geodesic planning vs OMPL", "",
             f"Re-run: `{command}`", "",
             (f"- data: {config.paths} roadmap paths (one lazy roadmap, shortcut, proven)"
              if config.path_planner == "roadmap" else
              f"- data: {config.paths} OMPL {config.path_planner} paths "
              f"({config.path_budget:g} s budget each, simplified)")
             + (f" and {data.shell.paths} short {data.shell.planner} shell paths"
                if data.shell else "")
             + f", {run.data.n_points} points; banks {config.free} free / {config.boundary} "
               "boundary"
             + (f" and goal-region banks at {list(data.region.radii)} rad" if data.region
                else ""),
             f"- training: {run.result.iterations} iterations (Soner weight "
             f"{config.weight_soner:g}) in {run.seconds['train']:.0f} s "
             f"({run.result.iterations_per_second:.1f} it/s, 1 thread, shared 2-core machine); "
             f"banks {run.seconds['bank']:.0f} s, OMPL data {run.seconds['data']:.0f} s"]
    if metrics:
        lines.append(f"- against FMM (256² grid): max |Δd| {metrics.metrics.e_distance:.4f} "
                     f"= {100 * metrics.e_distance_relative:.2f}% of the largest distance "
                     f"{metrics.max_distance:.3f}; mean |Δd| "
                     f"{metrics.metrics.mean_abs_distance:.4f} = "
                     f"{100 * metrics.mean_distance_relative:.2f}%")
    failures: dict[str, int] = {}
    for rec in cmp.records["neural"]:
        if rec["failure"]:
            failures[rec["failure"]] = failures.get(rec["failure"], 0) + 1
    lines += [f"- raw neural failures: {failures or 'none'}", "", cmp.markdown()]
    return "\n".join(lines)
