"""Field commands of the CLI: ``train`` (a polygon here; a robot TOML goes to
robot_commands.py) and ``query``."""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

from cspace_geodesic.cli.common import (
    load_points,
    parse_data_size,
    parse_point,
    remove_checkpoint,
    train_config_from_args,
)
from cspace_geodesic.core.atomic_io import write_atomic, write_json
from cspace_geodesic.core.errors import InputError
from cspace_geodesic.field.methods import METHODS


def add_train_parser(sub: argparse._SubParsersAction) -> None:
    """The ``train`` subcommand (polygons and robots)."""
    tr = sub.add_parser("train", help="train a geodesic field on a domain")
    tr.add_argument("domain", help="GeoJSON polygon file, a built-in domain (convex, "
                                   "non_convex, non_simply_connected), or a robot ROBOT.toml")
    tr.add_argument("--goal", default=None, help="goal point, e.g. -0.5,0.5 (required for a "
                                                 "polygon; a robot's default is its config goal, "
                                                 "or give a configuration name)")
    tr.add_argument("--data", default=None,
                    help="polygon: number of exact data points (default 0), or 'inf'")
    tr.add_argument("--paths", type=int, default=None,
                    help="robot: number of OMPL shortest paths for the data (default 10)")
    tr.add_argument("--path-budget", type=float, default=None,
                    help="robot: OMPL time per data path in s, with an OMPL --path-planner "
                         "(default 2)")
    tr.add_argument("--path-planner", default=None,
                    help="robot: planner of the data paths: roadmap (default: one lazy "
                         "roadmap for all paths) or an OMPL planner (RRTstar, AORRTC, "
                         "RRTConnect, ...)")
    tr.add_argument("--first-solution", action="store_true",
                    help="robot: stop each OMPL data path at its first solution, then simplify")
    tr.add_argument("--free", type=int, default=None,
                    help="robot: free configurations in the bank (default 20000)")
    tr.add_argument("--boundary", type=int, default=None,
                    help="robot: boundary points in the bank (default 10000)")
    tr.add_argument("--goal-region", default=None, metavar="RADII",
                    help="robot: radii (rad) of the sample banks around the goal, e.g. 0.5,1.5, "
                         "or 'none' (default: RobotDataConfig's)")
    tr.add_argument("--shell-paths", type=int, default=None, metavar="K",
                    help="robot: short data paths from 0.3-1.5 rad around the goal (0: none; "
                         "default: RobotDataConfig's)")
    tr.add_argument("--goal-graph", type=int, default=None, metavar="NODES",
                    help="robot: dense distance labels from a checked graph of NODES free "
                         "configurations within 2 rad of the goal (0: none; default: "
                         "RobotDataConfig's levers, docs/raw-success.md)")
    tr.add_argument("--margin", type=float, default=None, metavar="METRES",
                    help="robot: learn the free space shrunk by this workspace clearance (0: "
                         "none; default: RobotDataConfig's)")
    tr.add_argument("--clearance-cost", default=None, metavar="QUANTILE,S_MIN",
                    help="robot: learn the clearance-aware travel cost ∫ 1/S ds instead of the "
                         "length, S = clip(clearance / c_max, S_MIN, 1), c_max the QUANTILE of "
                         "the free bank's clearance, e.g. 0.1,0.5 or 'default' (the same; docs/"
                         "raw-success.md; default: off)")
    tr.add_argument("--refine-rounds", type=int, default=None, metavar="K",
                    help="robot: after training, K rounds of refinement from failures: 100 "
                         "fresh random starts planned, roadmap paths from the failed ones "
                         "added as data, 1000 iterations of fine-tuning (0: none; default 0)")
    tr.add_argument("--workers", type=int, default=None,
                    help="robot: parallel OMPL workers for the data (default 1)")
    tr.add_argument("--ray", default=None, metavar="ADDRESS",
                    help="robot: run OMPL data on Ray ('local', 'auto' or an address)")
    tr.add_argument("--cache-dir", type=Path, default=None,
                    help="robot: cache of banks and OMPL paths (default $CSPACE_GEODESIC_CACHE)")
    tr.add_argument("--noise", type=float, default=None,
                    help="noise level η of the data (default 0; a polygon needs --data N > 0, "
                         "a robot --paths K > 0)")
    tr.add_argument("--seed", type=int, default=None, help="seed (default: config's, 0)")
    tr.add_argument("--out", type=Path, default=None, help="output folder (default runs/NAME)")
    tr.add_argument("--config", type=Path, default=None, help="TOML file with a [train] table")
    tr.add_argument("--max-iterations", type=int, default=None, help="cap on iterations")
    tr.add_argument("--convergence", choices=("fit", "paper"), default=None,
                    help="stopping rule: 'fit' (every loss term settled and the data fit; an "
                         "unfit plateau raises the data weight and trains on; the default on "
                         "polygons and on robots trained with the goal graph) or 'paper' (the "
                         "paper's: the total loss settled; the default on robots without it)")
    tr.add_argument("--device", default=None, help="torch device (default cpu)")
    tr.add_argument("--method", choices=sorted(METHODS), default=None,
                    help="boundary encoding: the Soner condition (default) or the NTField speed "
                         "model baseline (TrainConfig.speed_* set its S*)")
    tr.add_argument("--fourier-features", type=int, default=None, metavar="M",
                    help="M random Fourier features of each input point (for distances that "
                         "change fast across thin walls: mazes, spirals; default 0, the "
                         "paper's network)")
    tr.add_argument("--fourier-scale", type=float, default=None, metavar="SIGMA",
                    help="spread of their frequencies, cycles per unit of the normalised "
                         "coordinates (default 2)")
    tr.add_argument("--all-pairs", action="store_true",
                    help="robot: learn d(x, y) for every pair of free configurations (paths "
                         "between random pairs); plan then takes any free --goal")
    tr.add_argument("--warm-start", action="store_true",
                    help="robot: start from the robot's prior field (trained once without "
                         "the scene, all pairs; cached) instead of fresh weights (docs/speed.md)")
    tr.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    tr.add_argument("--checkpoint-every", type=int, default=None,
                    help="save the training state every K iterations (default: config's, 500; "
                         "0: never)")
    tr.add_argument("--checkpoint-dir", type=Path, default=None,
                    help="folder of the training checkpoint (default OUT/checkpoint)")
    tr.add_argument("--resume", action="store_true",
                    help="continue from the checkpoint of an interrupted run of the same "
                         "command (a fresh start when there is none)")


def add_query_parser(sub: argparse._SubParsersAction) -> None:
    """The ``query`` subcommand."""
    q = sub.add_parser("query", help="distance and gradient of a trained field at points")
    q.add_argument("directory", type=Path, help="folder written by 'train'")
    q.add_argument("points", type=Path, help=".npy file of shape [N, dim], float")
    q.add_argument("--out", type=Path, default=None, help="output .npz (default POINTS.out.npz)")
    q.add_argument("--device", default="cpu", help="torch device")


def command_train(args: argparse.Namespace) -> None:
    """``cspace-geodesic train DOMAIN|ROBOT.toml ...``."""
    from cspace_geodesic.domains.loading import load_domain
    from cspace_geodesic.domains.polygon import PolygonDomain
    from cspace_geodesic.training.polygon import train_polygon
    from cspace_geodesic.viz.field_figure import save_field_figure

    if str(args.domain).lower().endswith(".toml"):
        from cspace_geodesic.cli.robot_commands import train_robot_command
        from cspace_geodesic.training.robot import ROBOT_TRAIN_CONFIG

        return train_robot_command(args, train_config_from_args(args, ROBOT_TRAIN_CONFIG))
    for flag, value in (("--paths", args.paths), ("--path-budget", args.path_budget),
                        ("--path-planner", args.path_planner),
                        ("--first-solution", args.first_solution or None),
                        ("--free", args.free), ("--boundary", args.boundary),
                        ("--workers", args.workers), ("--ray", args.ray),
                        ("--cache-dir", args.cache_dir), ("--goal-region", args.goal_region),
                        ("--shell-paths", args.shell_paths), ("--margin", args.margin),
                        ("--clearance-cost", args.clearance_cost),
                        ("--goal-graph", args.goal_graph), ("--refine-rounds", args.refine_rounds),
                        ("--all-pairs", args.all_pairs or None),
                        ("--warm-start", args.warm_start or None)):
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
    data_size = parse_data_size("0" if args.data is None else args.data)
    if args.noise is not None and data_size is None:
        raise InputError("--noise: --data inf trains on fresh exact distances, there is no data "
                         "to corrupt; give --data N or drop --noise")
    if args.noise is not None and data_size == 0:
        raise InputError("--noise: --data 0 has no data points to corrupt; give --data N > 0 or "
                         "drop --noise")
    noise = 0.0 if args.noise is None else args.noise
    out = args.out or Path("runs") / domain.name
    checkpoints = args.checkpoint_dir or out / "checkpoint"
    run = train_polygon(domain, goal, data_size, noise, config, progress=not args.quiet,
                        checkpoint_dir=checkpoints, resume=args.resume)
    # write everything into a fresh folder beside OUT, then move the files in: never half-written
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out, prefix=".partial-") as tmp:
        staging = Path(tmp)
        run.field.save(staging, extra={"data": {"size": data_size, "noise": noise},
                                       "train_result": run.result.to_json()})
        write_json(staging / "metrics.json", {"metrics": run.metrics.to_json(),
                                              "train": run.result.to_json(),
                                              "data_fit": run.fit.to_json()})
        if run.dataset is not None:
            run.dataset.save(staging / "data.npz")
        size = "inf" if data_size is None else data_size
        title = (f"{domain.name}, data={size}, η={noise}, seed={config.seed}: "
                 f"e_distance={run.metrics.e_distance:.3f}")
        save_field_figure(staging / "field.png", run.field, run.dataset, run.reference, title)
        for item in staging.iterdir():
            item.replace(out / item.name)
    remove_checkpoint(checkpoints)
    if not args.quiet:
        m, r = run.metrics, run.result
        print(f"trained {r.iterations} iterations ({r.iterations_per_second:.1f} it/s, "
              f"{'converged' if r.converged else 'not converged'}, {r.rule} rule"
              f"{f', {len(r.escapes)} plateau escapes' if r.escapes else ''}"
              f"{f', resumed from {r.resumed_from}' if r.resumed_from else ''}) -> {out}")
        print(f"e_distance {m.e_distance:.4f}  e_gradient {m.e_gradient:.4f}  "
              f"e_boundary {m.e_boundary:.4f}  mean |Δd| {m.mean_abs_distance:.4f}")
        print(run.fit.summary())
    warning = run.fit.warning()
    if warning:  # on stderr, also with --quiet: a doubtful field must not pass unnoticed
        print(f"warning: {warning}", file=sys.stderr)


def command_query(args: argparse.Namespace) -> None:
    """``cspace-geodesic query DIR POINTS.npy``."""
    from cspace_geodesic.training.robot import load_field

    field = load_field(args.directory, device=args.device)  # a robot's identity checked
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
