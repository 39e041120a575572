"""Robot commands of the CLI: ``train ROBOT.toml``, ``plan DIR``, ``compare DIR``."""

from __future__ import annotations

import argparse
import shlex
from pathlib import Path

import numpy as np

from cspace_geodesic.core.atomic_io import write_atomic
from cspace_geodesic.core.errors import InputError
from cspace_geodesic.field.config import TrainConfig


def _robot_goal(domain, text: str | None) -> np.ndarray:
    from cspace_geodesic.cli.main import parse_configuration

    if text is None:
        return domain.robot.goal
    goal = parse_configuration(text, domain.robot, "--goal")
    problem = domain.robot.why_not_free(goal)
    if problem:
        raise InputError(f"--goal {np.round(goal, 4).tolist()} is not free: {problem}")
    return goal


def train_robot_command(args: argparse.Namespace, train: TrainConfig) -> None:
    """``cspace-geodesic train ROBOT.toml [--paths K] [--seed S] [--out DIR]``."""
    from cspace_geodesic.cli.main import remove_checkpoint
    from cspace_geodesic.data.goal_paths import PathDataConfig
    from cspace_geodesic.domains.cspace import CSpaceDomain
    from cspace_geodesic.evaluation.robot_metrics import fmm_metrics
    from cspace_geodesic.training.robot import RobotDataConfig, train_robot

    if args.data != "0":
        raise InputError("--data is for polygon domains; a robot's data are OMPL paths: --paths K")
    if args.workers < 1:
        raise InputError(f"--workers: expected a count >= 1, got {args.workers}")
    domain = CSpaceDomain.from_toml(args.domain)
    goal = _robot_goal(domain, args.goal)
    data = PathDataConfig(paths=10 if args.paths is None else args.paths,
                          budget=2.0 if args.path_budget is None else args.path_budget,
                          planner=args.path_planner, first_solution=args.first_solution,
                          seed=train.seed)
    config = RobotDataConfig(n_free=args.free or 20_000, n_boundary=args.boundary or 10_000,
                              bank_seed=train.seed, noise=args.noise, data=data)
    out = args.out or Path("runs") / domain.name
    checkpoints = args.checkpoint_dir or out / "checkpoint"
    run = train_robot(domain, config, train, goal, args.workers, args.ray, args.cache_dir,
                      progress=not args.quiet, checkpoint_dir=checkpoints, resume=args.resume)
    metrics = fmm_metrics(run.field) if domain.dim <= 2 else None
    figure = None
    if domain.dim == 2:
        from cspace_geodesic.viz.robot_figure import robot_field_figure

        figure = lambda path: robot_field_figure(path, run.field, run.data.paths)  # noqa: E731
    run.save(out, config, metrics=metrics.to_json() if metrics else None, figure=figure)
    remove_checkpoint(checkpoints)
    if not args.quiet:
        r = run.result
        pairs = " between random pairs (all-pairs field)" if train.all_pairs else ""
        print(f"{domain.name}: {run.data.n_paths} OMPL paths{pairs}, {run.data.n_points} data "
              f"points; "
              f"trained {r.iterations} iterations ({r.iterations_per_second:.1f} it/s, "
              f"{'converged' if r.converged else 'not converged'}) in "
              f"{run.seconds['train']:.0f} s -> {out}")
        if metrics:
            print(f"against FMM: max |Δd| {metrics.metrics.e_distance:.4f} "
                  f"({100 * metrics.e_distance_relative:.2f}% of {metrics.max_distance:.3f}), "
                  f"mean |Δd| {metrics.metrics.mean_abs_distance:.4f}")


def command_plan(args: argparse.Namespace) -> int:
    """``cspace-geodesic plan DIR --start q [--goal q] [--hybrid]``."""
    from cspace_geodesic.cli.main import parse_configuration
    from cspace_geodesic.planning.planner import NeuralPlanner
    from cspace_geodesic.training.robot import load_robot_field

    field = load_robot_field(args.directory, args.robot)
    robot = field.domain.robot
    start = parse_configuration(args.start, robot, "--start")
    goal = parse_configuration(args.goal, robot, "--goal") if args.goal else None
    planner = NeuralPlanner(field)
    result = planner.plan_hybrid(start, goal) if args.hybrid else planner.plan(start, goal)
    out = args.out or args.directory / "path.npz"

    def _write(tmp: Path) -> None:
        with open(tmp, "wb") as fh:
            np.savez(fh, path=result.path, success=result.success, length=result.length,
                     seconds=result.seconds, repaired=result.repaired,
                     failure=result.failure.value if result.failure else "")

    write_atomic(out, _write)
    status = "success" if result.success else f"failed ({result.failure.value})"
    print(f"{status}: length {result.length:.4f} rad, {len(result.path)} waypoints, "
          f"{result.steps} descent steps, time {result.seconds:.3f} s")
    if result.repaired:
        print(f"OMPL repair used after descent failed ({result.descent_failure.value}): "
              f"{result.repair_seconds:.3f} s")
    print(f"path -> {out}")
    return 0 if result.success else 1


def command_compare(args: argparse.Namespace) -> int:
    """``cspace-geodesic compare DIR --queries N [--ompl-budget T]``."""
    from cspace_geodesic.evaluation.comparison import CompareConfig, compare
    from cspace_geodesic.reference.robot_fmm import robot_fmm_reference
    from cspace_geodesic.training.robot import load_robot_field

    if args.workers < 1:
        raise InputError(f"--workers: expected a count >= 1, got {args.workers}")
    config = CompareConfig(queries=args.queries, seed=args.seed,
                           optimal_planner=args.optimal_planner, ompl_budget=args.ompl_budget)
    field = load_robot_field(args.directory, args.robot)
    reference = (robot_fmm_reference(field.domain, field.goal) if field.domain.dim <= 2
                 else None)
    result = compare(field, config, reference=reference, workers=args.workers,
                     progress=not args.quiet)
    command = (f"cspace-geodesic compare {shlex.quote(str(args.directory))} --queries "
               f"{args.queries} --ompl-budget {args.ompl_budget:g} --optimal-planner "
               f"{args.optimal_planner} --seed {args.seed}")
    js, md = result.save(args.out or args.directory, command)
    print(result.markdown())
    print(f"-> {js}, {md}")
    return 0
