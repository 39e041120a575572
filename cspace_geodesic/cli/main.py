"""The ``cspace-geodesic`` command line: train and query fields, sample and check robots."""

from __future__ import annotations

import argparse
import logging
import re
import sys
import tempfile
from pathlib import Path

import numpy as np

from cspace_geodesic.core.atomic_io import write_atomic, write_json
from cspace_geodesic.core.errors import InputError
from cspace_geodesic.domains.loading import load_domain
from cspace_geodesic.domains.polygon import PolygonDomain
from cspace_geodesic.field.config import TrainConfig, load_train_config
from cspace_geodesic.field.field import Field


def parse_point(text: str, what: str) -> np.ndarray:
    """'x1,...,xn' -> float array [n]."""
    try:
        values = np.array([float(v) for v in text.split(",")], dtype=np.float64)
    except ValueError:
        raise InputError(f"{what}: expected comma-separated numbers like 0.5,-0.2, got "
                         f"{text!r}") from None
    if not np.all(np.isfinite(values)):
        raise InputError(f"{what}: values must be finite, got {text!r}")
    return values


def parse_data_size(text: str) -> int | None:
    """A non-negative integer, or 'inf' for the infinite-data mode (returned as None)."""
    if text.lower() in ("inf", "infinite", "∞"):
        return None
    try:
        n = int(text)
    except ValueError:
        raise InputError(f"--data: expected a non-negative integer or 'inf', "
                         f"got {text!r}") from None
    if n < 0:
        raise InputError(f"--data: expected a non-negative integer or 'inf', got {n}")
    return n


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="cspace-geodesic", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    tr = sub.add_parser("train", help="train a geodesic field on a domain")
    tr.add_argument("domain", help="GeoJSON polygon file, a built-in domain (convex, "
                                   "non_convex, non_simply_connected), or a robot ROBOT.toml")
    tr.add_argument("--goal", default=None, help="goal point, e.g. -0.5,0.5 (required for a "
                                                 "polygon; a robot's default is its config goal, "
                                                 "or give a configuration name)")
    tr.add_argument("--data", default="0", help="polygon: number of exact data points, or 'inf'")
    tr.add_argument("--paths", type=int, default=None,
                    help="robot: number of OMPL shortest paths for the data (default 10)")
    tr.add_argument("--path-budget", type=float, default=None,
                    help="robot: OMPL RRT* time per path in s (default 2)")
    tr.add_argument("--path-planner", default="RRTstar",
                    help="robot: OMPL planner of the data paths (default RRTstar)")
    tr.add_argument("--first-solution", action="store_true",
                    help="robot: stop each OMPL data path at its first solution, then simplify")
    tr.add_argument("--free", type=int, default=None,
                    help="robot: free configurations in the bank (default 20000)")
    tr.add_argument("--boundary", type=int, default=None,
                    help="robot: boundary points in the bank (default 10000)")
    tr.add_argument("--workers", type=int, default=1,
                    help="robot: parallel OMPL workers for the data (default 1)")
    tr.add_argument("--ray", default=None, metavar="ADDRESS",
                    help="robot: run OMPL data on Ray ('local', 'auto' or an address)")
    tr.add_argument("--cache-dir", type=Path, default=None,
                    help="robot: cache of banks and OMPL paths (default $CSPACE_GEODESIC_CACHE)")
    tr.add_argument("--noise", type=float, default=0.0, help="noise level η of the data")
    tr.add_argument("--seed", type=int, default=None, help="seed (default: config's, 0)")
    tr.add_argument("--out", type=Path, default=None, help="output folder (default runs/NAME)")
    tr.add_argument("--config", type=Path, default=None, help="TOML file with a [train] table")
    tr.add_argument("--max-iterations", type=int, default=None, help="cap on iterations")
    tr.add_argument("--device", default=None, help="torch device (default cpu)")
    tr.add_argument("--method", choices=["soner", "speed"], default=None,
                    help="boundary encoding: the Soner condition (default) or the NTField speed "
                         "model baseline (TrainConfig.speed_* set its S*)")
    tr.add_argument("--all-pairs", action="store_true",
                    help="robot: learn d(x, y) for every pair of free configurations (paths "
                         "between random pairs); plan then takes any free --goal")
    tr.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    tr.add_argument("--checkpoint-every", type=int, default=None,
                    help="save the training state every K iterations (default: config's, 500; "
                         "0: never)")
    tr.add_argument("--checkpoint-dir", type=Path, default=None,
                    help="folder of the training checkpoint (default OUT/checkpoint)")
    tr.add_argument("--resume", action="store_true",
                    help="continue from the checkpoint of an interrupted run of the same "
                         "command (a fresh start when there is none)")

    q = sub.add_parser("query", help="distance and gradient of a trained field at points")
    q.add_argument("directory", type=Path, help="folder written by 'train'")
    q.add_argument("points", type=Path, help=".npy file of shape [N, dim], float")
    q.add_argument("--out", type=Path, default=None, help="output .npz (default POINTS.out.npz)")
    q.add_argument("--device", default="cpu", help="torch device")

    sa = sub.add_parser("sample", help="free and boundary samples of a robot (cached)")
    sa.add_argument("robot", type=Path, help="robot config, e.g. robots/planar2.toml")
    sa.add_argument("--free", type=int, default=1000, help="free configurations (default 1000)")
    sa.add_argument("--boundary", type=int, default=1000, help="boundary points (default 1000)")
    sa.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    sa.add_argument("--cache-dir", type=Path, default=None,
                    help="cache folder (default $CSPACE_GEODESIC_CACHE, else "
                         "~/.cache/cspace-geodesic)")
    sa.add_argument("--quiet", action="store_true", help="no progress bar")

    pl = sub.add_parser("plan", help="plan with a trained robot field (gradient descent)")
    pl.add_argument("directory", type=Path, help="folder written by 'train ROBOT.toml'")
    pl.add_argument("--start", required=True, help="start q1,...,qn or a configuration name")
    pl.add_argument("--goal", default=None, help="goal (must be the field's goal, unless it "
                                                 "was trained with --all-pairs)")
    pl.add_argument("--hybrid", action="store_true",
                    help="repair a failed descent with OMPL RRTConnect (reported)")
    pl.add_argument("--robot", type=Path, default=None,
                    help="refuse the field unless it was trained for this robot config")
    pl.add_argument("--out", type=Path, default=None, help="output .npz (default DIR/path.npz)")

    co = sub.add_parser("compare", help="neural planning against OMPL on random queries")
    co.add_argument("directory", type=Path, help="folder written by 'train ROBOT.toml'")
    co.add_argument("--queries", type=int, default=100, help="random free starts (default 100)")
    co.add_argument("--ompl-budget", type=float, default=5.0,
                    help="time budget of the optimal OMPL planner in s (default 5)")
    co.add_argument("--optimal-planner", default="RRTstar", help="RRTstar (default) or BITstar")
    co.add_argument("--seed", type=int, default=0, help="seed of the queries (default 0)")
    co.add_argument("--workers", type=int, default=1,
                    help="parallel workers for the optimal planner's queries (default 1)")
    co.add_argument("--robot", type=Path, default=None,
                    help="refuse the field unless it was trained for this robot config")
    co.add_argument("--out", type=Path, default=None,
                    help="folder for compare.json and compare.md (default DIR)")
    co.add_argument("--quiet", action="store_true", help="no per-query progress")

    ch = sub.add_parser("check", help="is a configuration free? if not, what collides")
    ch.add_argument("robot", type=Path, help="robot config, e.g. robots/panda.toml")
    ch.add_argument("q", help="joint values q1,...,qn, or the name of a configuration")

    from cspace_geodesic.cli.view_commands import add_view_parser

    add_view_parser(sub)
    return parser


def train_config_from_args(args: argparse.Namespace,
                           default: TrainConfig | None = None) -> TrainConfig:
    """The [train] table of --config (or ``default``) with the command-line overrides."""
    config = load_train_config(args.config) if args.config else (default or TrainConfig())
    overrides = {k: v for k, v in (("seed", args.seed), ("max_iterations", args.max_iterations),
                                   ("device", args.device),
                                   ("method", getattr(args, "method", None)),
                                   ("checkpoint_every", getattr(args, "checkpoint_every", None)),
                                   ("all_pairs", getattr(args, "all_pairs", None) or None))
                 if v is not None}
    if "max_iterations" in overrides:
        overrides["min_iterations"] = min(config.min_iterations, overrides["max_iterations"])
    return config.replace(**overrides)


def command_train(args: argparse.Namespace) -> None:
    from cspace_geodesic.training.polygon import train_polygon
    from cspace_geodesic.viz.field_figure import save_field_figure

    if str(args.domain).lower().endswith(".toml"):
        from cspace_geodesic.cli.robot_commands import train_robot_command
        from cspace_geodesic.training.robot import ROBOT_TRAIN_CONFIG

        return train_robot_command(args, train_config_from_args(args, ROBOT_TRAIN_CONFIG))
    for flag, value in (("--paths", args.paths), ("--path-budget", args.path_budget),
                        ("--free", args.free), ("--boundary", args.boundary),
                        ("--all-pairs", args.all_pairs or None)):
        if value is not None:
            raise InputError(f"{flag} is for robot configs (ROBOT.toml), not {args.domain}")
    config = train_config_from_args(args)
    if config.all_pairs:
        raise InputError(f"all-pairs training is for robot configs (ROBOT.toml), not "
                         f"{args.domain}: set all_pairs = false in {args.config}")
    domain = load_domain(args.domain)
    if not isinstance(domain, PolygonDomain):
        raise InputError(f"{args.domain}: training needs a polygon domain or a robot .toml")
    if args.goal is None:
        raise InputError(f"--goal is required for the polygon domain {args.domain}")
    goal = parse_point(args.goal, "--goal")
    if goal.shape != (domain.dim,):
        raise InputError(f"--goal: expected {domain.dim} numbers, got {len(goal)}")
    data_size = parse_data_size(args.data)
    out = args.out or Path("runs") / domain.name
    checkpoints = args.checkpoint_dir or out / "checkpoint"
    run = train_polygon(domain, goal, data_size, args.noise, config, progress=not args.quiet,
                        checkpoint_dir=checkpoints, resume=args.resume)
    # write everything into a fresh folder beside OUT, then move the files in: never half-written
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out, prefix=".partial-") as tmp:
        staging = Path(tmp)
        run.field.save(staging, extra={"data": {"size": data_size, "noise": args.noise},
                                       "train_result": run.result.to_json()})
        write_json(staging / "metrics.json", {"metrics": run.metrics.to_json(),
                                              "train": run.result.to_json()})
        if run.dataset is not None:
            run.dataset.save(staging / "data.npz")
        title = (f"{domain.name}, data={args.data}, η={args.noise}, seed={config.seed}: "
                 f"e_distance={run.metrics.e_distance:.3f}")
        save_field_figure(staging / "field.png", run.field, run.dataset, run.reference, title)
        for item in staging.iterdir():
            item.replace(out / item.name)
    remove_checkpoint(checkpoints)
    if not args.quiet:
        m, r = run.metrics, run.result
        print(f"trained {r.iterations} iterations ({r.iterations_per_second:.1f} it/s, "
              f"{'converged' if r.converged else 'not converged'}"
              f"{f', resumed from {r.resumed_from}' if r.resumed_from else ''}) -> {out}")
        print(f"e_distance {m.e_distance:.4f}  e_gradient {m.e_gradient:.4f}  "
              f"e_boundary {m.e_boundary:.4f}  mean |Δd| {m.mean_abs_distance:.4f}")


def remove_checkpoint(directory: Path) -> None:
    """Delete a finished run's checkpoint: its outputs are written, nothing to resume."""
    from cspace_geodesic.training.checkpoint import CHECKPOINT_FILE, Checkpointer

    if (directory / CHECKPOINT_FILE).exists():
        Checkpointer(directory, {}).remove()


def load_points(path: Path, dim: int) -> np.ndarray:
    """Read an .npy of shape [N, dim] (N >= 1) with a float dtype, or say what is wrong with
    it. Never unpickles; memory-maps first, so a header that promises more data than the file
    holds is an error rather than a huge allocation."""
    try:
        arr = np.load(path, allow_pickle=False, mmap_mode="r")
    except FileNotFoundError:
        raise InputError(f"{path}: file not found") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a directory, expected an .npy file") from None
    except (ValueError, OSError, EOFError) as exc:
        raise InputError(f"{path}: not a readable .npy array ({exc})") from None
    if not isinstance(arr, np.ndarray):  # an .npz archive
        arr.close()
        raise InputError(f"{path}: expected one .npy array, got an .npz archive")
    if arr.dtype.kind != "f":
        raise InputError(f"{path}: expected a float array, got dtype {arr.dtype}")
    if arr.ndim != 2 or arr.shape[1] != dim:
        raise InputError(f"{path}: expected shape [N, {dim}], got {list(arr.shape)}")
    if len(arr) == 0:
        raise InputError(f"{path}: expected at least one point, got shape {list(arr.shape)}")
    out = np.array(arr, dtype=np.float64)
    del arr  # close the memory map
    if not np.all(np.isfinite(out)):
        raise InputError(f"{path}: contains NaN or infinite values")
    return out


def command_query(args: argparse.Namespace) -> None:
    field = Field.load(args.directory, device=args.device)
    points = load_points(args.points, field.dim)
    dist, grad = field(points)
    out = args.out or args.points.with_suffix(".out.npz")

    def _write(tmp: Path) -> None:
        with open(tmp, "wb") as fh:
            np.savez(fh, distance=dist, gradient=grad)

    write_atomic(out, _write)
    inside = field.domain.contains(points)
    print(f"{len(points)} points ({int((~inside).sum())} outside the domain): distance "
          f"min {dist.min():.4f} mean {dist.mean():.4f} max {dist.max():.4f} -> {out}")


def command_sample(args: argparse.Namespace) -> None:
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


def parse_configuration(text: str, robot, what: str = "configuration") -> np.ndarray:
    """'q1,...,qn' or a configuration name of ``robot`` -> [dof], or an InputError."""
    text = text.strip()
    if re.fullmatch(r"[A-Za-z_][\w-]*", text):
        q = np.array(robot.config.named(text))
    else:
        q = parse_point(text, what)
    if q.shape != (robot.dof,):
        raise InputError(f"{what}: expected {robot.dof} values (one per joint "
                         f"{list(robot.config.joints)}), got {len(q)}")
    return q


def command_check(args: argparse.Namespace) -> int:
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


NUMBER_LIST = re.compile(r"-[\d.]+(e[-+]?\d+)?(,[-+]?[\d.]+(e[-+]?\d+)?)*", re.IGNORECASE)


def protect_negative_positionals(argv: list[str]) -> list[str]:
    """Let ``check ROBOT -0.5,0.3`` through: argparse would read '-0.5,0.3' as an option.

    A comma-separated number list that starts with '-' is moved after a '--'.
    """
    if not argv or argv[0] != "check" or "--" in argv:
        return argv
    numbers = [a for a in argv[1:] if NUMBER_LIST.fullmatch(a)]
    if not numbers:
        return argv
    return [a for a in argv if a not in numbers] + ["--", *numbers]


POINT_OPTIONS = ("--goal", "--start")


def join_point_options(argv: list[str]) -> list[str]:
    """Let ``--goal -0.5,0.5`` through: argparse would read '-0.5,0.5' as an option."""
    out: list[str] = []
    i = 0
    while i < len(argv):
        if argv[i] in POINT_OPTIONS and i + 1 < len(argv):
            out.append(f"{argv[i]}={argv[i + 1]}")
            i += 2
        else:
            out.append(argv[i])
            i += 1
    return out


def main(argv: list[str] | None = None) -> int:
    argv = join_point_options(sys.argv[1:] if argv is None else list(argv))
    args = build_parser().parse_args(protect_negative_positionals(argv))
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    from cspace_geodesic.cli.robot_commands import command_compare, command_plan
    from cspace_geodesic.cli.view_commands import command_view

    commands = {"train": command_train, "query": command_query, "sample": command_sample,
                "check": command_check, "plan": command_plan, "compare": command_compare,
                "view": command_view}
    try:
        rc = commands[args.command](args)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return int(rc or 0)


if __name__ == "__main__":
    sys.exit(main())
