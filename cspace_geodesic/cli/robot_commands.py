"""Robot commands of the CLI: ``sample``, ``check``, ``train ROBOT.toml``, ``plan DIR``,
``compare DIR``."""

from __future__ import annotations

import argparse
import shlex
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from cspace_geodesic.cli.common import parse_configuration, remove_checkpoint
from cspace_geodesic.cli.learn_commands import (
    add_learn_arguments,
    check_learn_flags,
    learn_from_plan,
)
from cspace_geodesic.core.atomic_io import write_atomic
from cspace_geodesic.core.errors import InputError
from cspace_geodesic.domains.endpoints import check_endpoint
from cspace_geodesic.field.config import TrainConfig


def add_sample_parser(sub: argparse._SubParsersAction) -> None:
    """The ``sample`` subcommand."""
    sa = sub.add_parser("sample", help="free and boundary samples of a robot (cached)")
    sa.add_argument("robot", type=Path, help="robot config, e.g. robots/planar2.toml")
    sa.add_argument("--free", type=int, default=1000, help="free configurations (default 1000)")
    sa.add_argument("--boundary", type=int, default=1000, help="boundary points (default 1000)")
    sa.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    sa.add_argument("--cache-dir", type=Path, default=None,
                    help="cache folder (default $CSPACE_GEODESIC_CACHE, else "
                         "~/.cache/cspace-geodesic)")
    sa.add_argument("--quiet", action="store_true", help="no progress bar")


def add_check_parser(sub: argparse._SubParsersAction) -> None:
    """The ``check`` subcommand."""
    ch = sub.add_parser("check", help="is a configuration free? if not, what collides")
    ch.add_argument("robot", type=Path, help="robot config, e.g. robots/panda.toml")
    ch.add_argument("q", help="joint values q1,...,qn, or the name of a configuration")


def add_plan_parser(sub: argparse._SubParsersAction) -> None:
    """The ``plan`` subcommand."""
    pl = sub.add_parser("plan", help="plan with a trained robot field (gradient descent)")
    pl.add_argument("directory", type=Path, help="folder written by 'train ROBOT.toml'")
    pl.add_argument("--start", required=True, help="start q1,...,qn or a configuration name")
    pl.add_argument("--goal", default=None, help="goal (must be the field's goal, unless it "
                                                 "was trained with --all-pairs)")
    pl.add_argument("--hybrid", action="store_true",
                    help="repair a failed descent with OMPL RRTConnect (reported)")
    pl.add_argument("--robot", type=Path, default=None,
                    help="build the robot from this config (refused unless it is the free space "
                         "the field was trained for)")
    pl.add_argument("--out", type=Path, default=None, help="output .npz (default DIR/path.npz)")
    pl.add_argument("--trajectory", type=Path, default=None, metavar="OUT.json",
                    help="also write the plan time-parameterised (TOPP-RA, certified; the "
                         "robot TOML's velocity and acceleration limits): ROS JointTrajectory "
                         "fields as OUT.json and the same samples as OUT.csv")
    pl.add_argument("--rate", type=float, default=None,
                    help="with --trajectory: samples per second (default 100)")
    add_learn_arguments(pl)


def add_compare_parser(sub: argparse._SubParsersAction) -> None:
    """The ``compare`` subcommand."""
    co = sub.add_parser("compare", help="neural planning against OMPL on random queries")
    co.add_argument("directory", type=Path, help="folder written by 'train ROBOT.toml'")
    co.add_argument("--queries", type=int, default=100, help="random free starts (default 100)")
    co.add_argument("--ompl-budget", type=float, default=5.0,
                    help="time budget of the optimal OMPL planner in s (default 5)")
    co.add_argument("--optimal-planner", default="RRTstar", help="RRTstar (default) or BITstar")
    co.add_argument("--seed", type=int, default=0, help="seed of the queries (default 0)")
    co.add_argument("--mplib", action="store_true",
                    help="add mplib's RRTConnect as an external row (needs .venv-mplib)")
    co.add_argument("--workers", type=int, default=1,
                    help="parallel workers for the optimal planner's queries (default 1)")
    co.add_argument("--robot", type=Path, default=None,
                    help="build the robot from this config (refused unless it is the free space "
                         "the field was trained for)")
    co.add_argument("--out", type=Path, default=None,
                    help="folder for compare.json and compare.md (default DIR)")
    co.add_argument("--quiet", action="store_true", help="no per-query progress")



def _robot_goal(domain, text: str | None) -> np.ndarray:
    if text is None:
        return domain.robot.goal
    return check_endpoint(domain, parse_configuration(text, domain.robot, "--goal"), "--goal")


def with_lever_flags(config, args: argparse.Namespace):
    """``config`` (a RobotDataConfig) with ``--goal-region``, ``--shell-paths``, ``--margin``,
    ``--goal-graph`` and ``--clearance-cost`` applied where given."""
    from cspace_geodesic.data.clearance_cost import ClearanceCostConfig
    from cspace_geodesic.data.goal_graph import GoalGraphConfig
    from cspace_geodesic.data.goal_paths import shell_paths_config
    from cspace_geodesic.samples.goal_region import GoalRegionConfig
    from cspace_geodesic.samples.margin import MarginConfig

    if args.goal_region is not None:
        text = args.goal_region.strip().lower()
        if text == "none":
            config = replace(config, region=None)
        else:
            try:
                radii = tuple(float(r) for r in text.split(","))
            except ValueError:
                raise InputError(f"--goal-region: expected radii in rad separated by commas "
                                 f"(e.g. 0.5,1.5) or 'none', got {args.goal_region!r}") from None
            config = replace(config, region=replace(config.region or GoalRegionConfig(),
                                                    radii=radii))
    if args.shell_paths is not None:
        if args.shell_paths < 0:
            raise InputError(f"--shell-paths: expected a count >= 0, got {args.shell_paths}")
        config = replace(config, shell=shell_paths_config(args.shell_paths, config.data.seed)
                         if args.shell_paths else None)
    if args.margin is not None:
        if args.margin < 0:
            raise InputError(f"--margin: expected a workspace clearance >= 0 (m), got "
                             f"{args.margin}")
        config = replace(config, margin=replace(config.margin or MarginConfig(),
                                                delta=args.margin) if args.margin else None)
    if args.goal_graph is not None:
        if args.goal_graph < 0:
            raise InputError(f"--goal-graph: expected a node count >= 0, got {args.goal_graph}")
        config = replace(config, goal_graph=replace(
            config.goal_graph or GoalGraphConfig(seed=config.data.seed),
            nodes=args.goal_graph) if args.goal_graph else None)
    text = getattr(args, "clearance_cost", None)
    if text is not None:
        if text.strip().lower() == "default":
            cost = ClearanceCostConfig()
        else:
            try:
                quantile, s_min = (float(v) for v in text.split(","))
            except ValueError:
                raise InputError(f"--clearance-cost: expected QUANTILE,S_MIN (e.g. 0.5,0.2) or "
                                 f"'default', got {text!r}") from None
            cost = ClearanceCostConfig(quantile=quantile, s_min=s_min)  # bad values: InputError
        config = replace(config, clearance_cost=cost)
    return config


def train_robot_command(args: argparse.Namespace, train: TrainConfig) -> None:
    """``cspace-geodesic train ROBOT.toml [--paths K] [--seed S] [--out DIR]``."""
    from cspace_geodesic.data.goal_paths import ROADMAP, PathDataConfig
    from cspace_geodesic.domains.cspace import CSpaceDomain
    from cspace_geodesic.evaluation.robot_metrics import fmm_metrics
    from cspace_geodesic.planning.descent_check import validator_for
    from cspace_geodesic.planning.refine import RefineConfig, refined_run
    from cspace_geodesic.training.robot import (
        RobotDataConfig,
        default_convergence,
        train_robot,
        with_default_levers,
    )

    if args.data is not None:
        raise InputError("--data is for polygon domains; a robot's data are OMPL paths: --paths K")
    for flag, n in (("--free", args.free), ("--boundary", args.boundary),
                    ("--workers", args.workers)):
        if n is not None and n < 1:  # 0 is not "the default": leave the flag out for that
            raise InputError(f"{flag}: expected a count >= 1, got {n}")
    if args.paths == 0:
        for flag, value in (("--path-planner", args.path_planner),
                            ("--first-solution", args.first_solution or None),
                            ("--path-budget", args.path_budget), ("--workers", args.workers),
                            ("--ray", args.ray), ("--noise", args.noise)):
            if value is not None:
                raise InputError(f"{flag}: --paths 0 plans no OMPL paths, so {flag} would do "
                                 f"nothing; give --paths K > 0 or drop {flag}")
    planner = args.path_planner or ("RRTstar" if train.all_pairs else ROADMAP)
    if planner == ROADMAP:
        for flag, value in (("--path-budget", args.path_budget),
                            ("--first-solution", args.first_solution or None)):
            if value is not None:
                raise InputError(f"{flag} sets OMPL's time per data path; the roadmap data "
                                 f"paths have no time budget: drop {flag} or give an OMPL "
                                 f"--path-planner (e.g. RRTConnect)")
        for flag, value in (("--workers", args.workers), ("--ray", args.ray)):
            if value is not None:
                raise InputError(f"{flag} runs OMPL data queries in parallel; the roadmap "
                                 f"data paths are one batched search: drop {flag} or give an "
                                 f"OMPL --path-planner")
    domain = CSpaceDomain.from_toml(args.domain)
    goal = _robot_goal(domain, args.goal)
    data = PathDataConfig(paths=10 if args.paths is None else args.paths,
                          budget=2.0 if args.path_budget is None else args.path_budget,
                          planner=planner,
                          first_solution=args.first_solution,
                          seed=train.seed)
    config = RobotDataConfig(n_free=20_000 if args.free is None else args.free,
                              n_boundary=10_000 if args.boundary is None else args.boundary,
                              bank_seed=train.seed,
                              noise=0.0 if args.noise is None else args.noise, data=data)
    config = with_default_levers(domain, config)
    if args.paths == 0 and args.shell_paths is None:  # no OMPL data: no default shell paths
        config = replace(config, shell=None)
    if train.all_pairs:  # the goal's levers are for a goal-conditioned field (flags still refused)
        config = replace(config, region=None, goal_graph=None)
    config = with_lever_flags(config, args)
    if args.convergence is None and args.config is None:
        train = train.replace(convergence=default_convergence(config))
    out = args.out or Path("runs") / domain.name
    checkpoints = args.checkpoint_dir or out / "checkpoint"
    rounds = REFINE_ROUNDS if args.refine_rounds is None else args.refine_rounds
    if rounds < 0:
        raise InputError(f"--refine-rounds: expected a count >= 0, got {rounds}")
    if rounds and train.all_pairs:
        raise InputError("--refine-rounds refines a goal-conditioned field, not all-pairs")
    validator = validator_for(domain, domain.robot.goal if goal is None else goal, train)
    initial = None
    if getattr(args, "warm_start", False):
        from cspace_geodesic.training.prior import prior_weights

        initial = prior_weights(domain, train, args.cache_dir, progress=not args.quiet)
    run = train_robot(domain, config, train, goal, args.workers or 1, args.ray, args.cache_dir,
                      progress=not args.quiet, checkpoint_dir=checkpoints, resume=args.resume,
                      validator=validator, initial=initial)
    if rounds:
        run = refined_run(run, train, RefineConfig(rounds=rounds, seed=train.seed),
                          progress=not args.quiet)
    metrics = fmm_metrics(run.field) if domain.dim <= 2 else None
    figure = None
    if domain.dim == 2:
        from cspace_geodesic.viz.robot_figure import robot_field_figure

        figure = lambda path: robot_field_figure(path, run.field, run.data.paths)  # noqa: E731
    run.save(out, config, metrics=metrics.to_json() if metrics else None, figure=figure)
    remove_checkpoint(checkpoints)
    fit = run.data_fit(config)
    if fit.warning():  # on stderr, also with --quiet
        print(f"warning: {fit.warning()}", file=sys.stderr)
    if not args.quiet:
        r = run.result
        pairs = " between random pairs (all-pairs field)" if train.all_pairs else ""
        refined = "" if not run.refine else (
            f"; refined {len(run.refine)} rounds from "
            f"{sum(r['paths'] for r in run.refine)} paths of failed starts "
            f"({run.seconds['refine']:.0f} s)")
        print(f"{domain.name}: {run.data.n_paths} data paths{pairs}, {run.data.n_points} data "
              f"points{refined}; "
              f"trained {r.iterations} iterations ({r.iterations_per_second:.1f} it/s, "
              f"{'converged' if r.converged else 'not converged'}, {r.rule} rule"
              f"{f', {len(r.escapes)} plateau escapes' if r.escapes else ''}) in "
              f"{run.seconds['train']:.0f} s -> {out}")
        print(fit.summary())
        print(stage_times(run.seconds))
        if metrics:
            print(f"against FMM: max |Δd| {metrics.metrics.e_distance:.4f} "
                  f"({100 * metrics.e_distance_relative:.2f}% of {metrics.max_distance:.3f}), "
                  f"mean |Δd| {metrics.metrics.mean_abs_distance:.4f}")


REFINE_ROUNDS = 0
"""``train ROBOT.toml``'s rounds of refinement from failures without --refine-rounds."""


def command_plan(args: argparse.Namespace) -> int:
    """``cspace-geodesic plan DIR --start q [--goal q] [--hybrid [--learn]]``."""
    from cspace_geodesic.planning.planner import NeuralPlanner
    from cspace_geodesic.training.robot import load_robot_field
    from cspace_geodesic.training.run_folder import load_run_folder

    check_learn_flags(args)
    if args.trajectory is not None and args.trajectory.suffix != ".json":
        raise InputError(f"--trajectory {args.trajectory}: expected a file ending in .json (the "
                         f"CSV is written beside it)")
    if args.rate is not None and args.trajectory is None:
        raise InputError("--rate: only --trajectory samples in time; add --trajectory OUT.json "
                         "or drop --rate")
    rate = 100.0 if args.rate is None else args.rate
    if not (np.isfinite(rate) and rate > 0):
        raise InputError(f"--rate: trajectory rate must be a number of samples per second > 0, "
                         f"got {rate!r}")
    run = load_run_folder(args.directory, args.robot) if args.learn else None
    field = run.field if run is not None else load_robot_field(args.directory, args.robot)
    robot = field.domain.robot
    limits = None
    if args.trajectory is not None:  # refuse missing limits before planning
        from cspace_geodesic.planning.trajectory import domain_limits

        limits = domain_limits(field.domain)
    start = parse_configuration(args.start, robot, "--start")
    goal = parse_configuration(args.goal, robot, "--goal") if args.goal else None
    planner = NeuralPlanner(field)
    raw = planner.plan(start, goal)
    result = planner.plan_hybrid(start, goal, raw=raw) if args.hybrid else raw
    out = args.out or args.directory / "path.npz"

    def _write(tmp: Path) -> None:
        with open(tmp, "wb") as fh:
            np.savez(fh, path=result.path, success=result.success, length=result.length,
                     seconds=result.seconds, repaired=result.repaired,
                     repaired_by=result.repaired_by or "",
                     failure=result.failure.value if result.failure else "")

    write_atomic(out, _write)
    status = "success" if result.success else f"failed ({result.failure.value})"
    print(f"{status}: length {result.length:.4f} rad, {len(result.path)} waypoints, "
          f"{result.steps} descent steps, time {result.seconds:.3f} s")
    if result.repaired:
        what = (f"{result.repaired_by} repair used" if result.repaired_by
                else "repair (roadmap, then OMPL) failed")
        print(f"{what} after descent failed ({result.descent_failure.value}): "
              f"{result.repair_seconds:.3f} s")
    print(f"path -> {out}")
    if limits is not None:
        if not result.success:
            print("no trajectory: the plan failed")
        else:
            traj = result.trajectory(field.domain, limits, rate)
            traj.write(args.trajectory)
            traj.write(args.trajectory.with_suffix(".csv"))
            print(f"trajectory ({traj.method}): {traj.duration:.3f} s, "
                  f"{len(traj.time_from_start)} samples at {rate:g} Hz, parameterised in "
                  f"{traj.seconds:.3f} s -> {args.trajectory} and "
                  f"{args.trajectory.with_suffix('.csv')}")
    if run is not None:
        learn_from_plan(args, run, raw, result)
    return 0 if result.success else 1


def command_compare(args: argparse.Namespace) -> int:
    """``cspace-geodesic compare DIR --queries N [--ompl-budget T]``."""
    from cspace_geodesic.evaluation.comparison import CompareConfig, compare
    from cspace_geodesic.reference.robot_fmm import robot_fmm_reference
    from cspace_geodesic.training.robot import load_robot_field

    if args.workers < 1:
        raise InputError(f"--workers: expected a count >= 1, got {args.workers}")
    config = CompareConfig(queries=args.queries, seed=args.seed,
                           optimal_planner=args.optimal_planner, ompl_budget=args.ompl_budget,
                           mplib=args.mplib)
    field = load_robot_field(args.directory, args.robot)
    reference = (robot_fmm_reference(field.domain, field.goal) if field.domain.dim <= 2
                 else None)
    result = compare(field, config, reference=reference, workers=args.workers,
                     progress=not args.quiet)
    words = ["cspace-geodesic", "compare", str(args.directory), "--queries", str(args.queries),
             "--ompl-budget", repr(args.ompl_budget), "--optimal-planner", args.optimal_planner,
             "--seed", str(args.seed), "--workers", str(args.workers)]
    if args.mplib:
        words.append("--mplib")
    for flag, path in (("--robot", args.robot), ("--out", args.out)):
        if path is not None:
            words += [flag, str(path)]
    command = shlex.join(words)  # every flag that decides the result or where it goes
    js, md = result.save(args.out or args.directory, command, _training_seconds(args.directory))
    print(result.markdown())
    print(f"-> {js}, {md}; OMPL benchmark log and database (Planner Arena): "
          f"{js.with_name('compare.log')}, {js.with_name('compare.db')}")
    return 0


def stage_times(seconds: dict[str, float]) -> str:
    """One line of wall time per stage ('bank', 'data', 'train', 'refine' where run) and in all,
    e.g. 'time per stage: bank 6 s, data 51 s, train 286 s; 5.7 min in all'."""
    parts = [f"{k} {v:.0f} s" for k, v in seconds.items()]
    total = sum(seconds.values())
    return f"time per stage: {', '.join(parts)}; {total / 60:.1f} min in all"


def _training_seconds(directory: Path) -> dict[str, float]:
    """The field's data and training time (s) from its train.json, for the benchmark log's
    experiment properties (none when the folder has no such record)."""
    import json

    try:
        seconds = json.loads((directory / "train.json").read_text())["seconds"]
        return {"training_time": float(sum(seconds.values())),
                "data_time": float(seconds.get("bank", 0.0) + seconds.get("data", 0.0))}
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return {}


def command_sample(args: argparse.Namespace) -> None:
    """``cspace-geodesic sample ROBOT.toml``: build (or load) the cached banks."""
    from cspace_geodesic.domains.cspace import CSpaceDomain
    from cspace_geodesic.samples.bank import load_or_create_bank

    for flag, n in (("--free", args.free), ("--boundary", args.boundary)):
        if n < 0:
            raise InputError(f"{flag}: expected a count >= 0, got {n}")
    domain = CSpaceDomain.from_toml(args.robot)
    bank = load_or_create_bank(domain, args.free, args.boundary, args.seed, args.cache_dir,
                               progress=not args.quiet)
    if bank.from_cache:
        print(f"{domain.name}: {len(bank.free)} free, {len(bank.boundary)} boundary samples "
              f"loaded from the cache")
    else:
        rate_f = len(bank.free) / bank.seconds_free if bank.seconds_free else float("nan")
        rate_b = len(bank.boundary) / bank.seconds_boundary if bank.seconds_boundary \
            else float("nan")
        print(f"{domain.name}: {len(bank.free)} free samples ({rate_f:.0f}/s), "
              f"{len(bank.boundary)} boundary samples ({rate_b:.0f}/s)")
    share = float(bank.on_limits.mean()) if len(bank.on_limits) else float("nan")
    print(f"boundary on joint-limit faces: {100 * share:.1f}%, next to obstacles: "
          f"{100 * (1 - share):.1f}%")
    print(f"cache: {bank.path}")


def command_check(args: argparse.Namespace) -> int:
    """``cspace-geodesic check ROBOT.toml Q``: 0 when Q is free, 1 when it is not."""
    from cspace_geodesic.robot.arm import Robot

    robot = Robot.from_toml(args.robot)
    q = parse_configuration(args.q, robot)
    problem = robot.why_not_free(q)
    if problem:
        print(f"not free: {problem}")
        return 1
    c = robot.collision.clearance(q[None])
    if np.isfinite(c.distance[0]):
        print(f"free: clearance {c.distance[0]:.4f} m (link {c.link[0]!r} to "
              f"{'link' if c.other_is_link[0] else 'obstacle'} {c.other[0]!r})")
    else:
        print("free: nothing to collide with")
    return 0
