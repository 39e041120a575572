"""``cspace-geodesic view DIR``: replay a plan in meshcat (live, or a static HTML file) and draw
the 2D figure of a field.

The plan is the neural descent from ``--start`` (``--hybrid``: with the OMPL repair), the
waypoints of ``--path FILE`` or the trajectory of ``--trajectory FILE`` (written by ``plan
--trajectory``; replayed at real time, and with ``--compare-ompl`` the OMPL path too, under the
same limits); ``--compare-ompl`` adds an OMPL path from the same start. ``--figure``: the 2D
figure for polygon domains and 2-joint robots; for arms, the joint positions and velocities of
the neural (and OMPL) trajectories against time and their end-effector traces
(viz/trajectory_figure.py). Without ``--html`` or ``--figure`` a meshcat server runs until
Ctrl-C.
"""

from __future__ import annotations

import argparse
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from cspace_geodesic.cli.common import parse_configuration, parse_point
from cspace_geodesic.core.errors import InputError, as_points
from cspace_geodesic.field.field import Field

if TYPE_CHECKING:
    from cspace_geodesic.planning.trajectory import Trajectory
    from cspace_geodesic.robot.arm import Robot


def add_view_parser(sub: argparse._SubParsersAction) -> None:
    """The ``view`` subcommand's arguments."""
    vw = sub.add_parser("view", help="replay a plan in meshcat (live or static HTML) and draw "
                                     "2D figures of a field")
    vw.add_argument("directory", type=Path, help="folder written by 'train'")
    src = vw.add_mutually_exclusive_group(required=True)
    src.add_argument("--start", help="plan from q1,...,qn (or a configuration name)")
    src.add_argument("--path", type=Path,
                     help="replay this path: path.npz written by 'plan', or an .npy [K, dof]")
    src.add_argument("--trajectory", type=Path,
                     help="replay this trajectory at real time: the .json written by 'plan "
                          "--trajectory' (meshcat's Animations controls: play, time slider)")
    vw.add_argument("--hybrid", action="store_true",
                    help="with --start: repair a failed descent with OMPL (reported)")
    vw.add_argument("--compare-ompl", action="store_true",
                    help="also plan with OMPL from the same start: a translucent ghost robot")
    vw.add_argument("--ompl-planner", default=None,
                    help="OMPL planner of --compare-ompl (default RRTConnect)")
    vw.add_argument("--ompl-budget", type=float, default=None,
                    help="its time budget in s (default 5)")
    vw.add_argument("--html", type=Path, default=None,
                    help="write a self-contained static HTML replay instead of serving it")
    vw.add_argument("--figure", type=Path, default=None,
                    help="write a figure as a PNG: the 2D figure (polygon domains, 2-joint "
                         "robots), or an arm's trajectories (positions, velocities, "
                         "end-effector traces)")
    vw.add_argument("--port", type=int, default=None,
                    help="live mode: web port (default 7000; the next free one if taken)")
    vw.add_argument("--speed", type=float, default=None,
                    help="replay speed in rad/s of joint motion (default 1)")
    vw.add_argument("--geometry", default=None,
                    help="robot drawn with its 'visual' meshes (default) or 'collision' shapes")
    vw.add_argument("--ee-link", default=None,
                    help="link whose trace is drawn (default: the tip after the last joint)")
    vw.add_argument("--robot", type=Path, default=None,
                    help="refuse the field unless it was trained for this robot config")
    vw.add_argument("--seed", type=int, default=None,
                    help="seed of --compare-ompl and of --figure's samples (default 0)")


@dataclass(frozen=True)
class ViewPlan:
    """The paths a view shows and the sentences that describe them."""

    path: np.ndarray
    """Neural (or file) path [K, dim]."""
    ompl_path: np.ndarray | None
    """OMPL path [K, dim] (exact or approximate), None when not asked or none found."""
    lines: tuple[str, ...]
    """What is shown, one sentence a line (printed, and the HTML legend)."""
    neural_label: str
    ompl_label: str
    trajectory: Trajectory | None = None
    """The trajectory of ``path`` (``--trajectory``, or made for an arm's ``--figure``)."""
    ompl_trajectory: Trajectory | None = None
    """The OMPL path's, where it is exact and a trajectory is shown."""


def command_view(args: argparse.Namespace) -> int:
    """Run ``view``: see the module docstring."""
    from cspace_geodesic.training.robot import load_robot_field

    if args.port is not None and not 0 < args.port < 65536:
        raise InputError(f"--port: expected a port in 1..65535, got {args.port}")
    for flag, out in (("--html", args.html), ("--figure", args.figure)):
        if out is not None and out.is_dir():
            raise InputError(f"{flag}: {out} is a directory; expected a file name")
    domain_meta = Field.load_metadata(args.directory).get("domain")
    is_robot = isinstance(domain_meta, dict) and domain_meta.get("kind") == "robot"
    field = load_robot_field(args.directory, args.robot) if is_robot else \
        Field.load(args.directory)
    if not is_robot and args.robot is not None:
        raise InputError(f"--robot: {args.directory} holds a field on the 2D domain "
                         f"{field.domain.name!r}, not a robot's")
    if not is_robot and (args.figure is None or args.html is not None):
        raise InputError(f"{args.directory}: a field on the 2D domain {field.domain.name!r} has "
                         f"no robot to replay in meshcat; use --figure OUT.png")
    if args.trajectory is not None and not is_robot:
        raise InputError(f"--trajectory: {args.directory} holds a field on the 2D domain "
                         f"{field.domain.name!r}; trajectories are replayed on robots")
    if args.hybrid and args.path is not None:
        raise InputError("--hybrid plans from --start; a --path file is replayed as it is")
    if args.hybrid and args.trajectory is not None:
        raise InputError("--hybrid plans from --start; a --trajectory file is replayed as it is")
    if args.trajectory is not None and args.speed is not None:
        raise InputError("--speed: a --trajectory replays at real time; drop --speed")
    refuse_unused_view_flags(args, is_robot, is_robot and args.figure is not None
                             and field.dim != 2)
    config = None
    if is_robot:
        from cspace_geodesic.viz.replay import ReplayConfig

        config = ReplayConfig(speed=args.speed, geometry=args.geometry)  # bad values: InputError
        links = field.domain.robot.model.urdf.link_map
        if args.ee_link is not None and args.ee_link not in links:
            raise InputError(f"--ee-link: end-effector link {args.ee_link!r} is not a link of "
                             f"{field.domain.name!r}; links: {sorted(links)}")
    plan = make_plan(field, args)
    for line in plan.lines:
        print(line)
    if args.figure is not None:
        if field.dim == 2:
            write_figure(args, field, plan)
        else:
            write_trajectory_figure(args, field, plan)
        print(f"figure -> {args.figure}")
    if not is_robot:
        return 0
    robot = display_robot(field)
    if args.html is not None:
        from cspace_geodesic.viz.replay import write_replay_html

        path, ompl = _replayed(args, plan)
        replay = write_replay_html(args.html, robot, path, ompl, field.goal,
                                   config, legend=_legend(plan, robot.name), ee_link=args.ee_link)
        size = args.html.stat().st_size / 2**20
        print(f"replay: {replay.seconds:.1f} s {_pace(args, plan)}, end-effector "
              f"{replay.end_effector!r} -> {args.html} ({size:.1f} MB, opens offline)")
        return 0
    if args.figure is not None:
        return 0
    return serve_live(args, robot, field, plan, config)


VIEW_DEFAULTS = {"ompl_planner": "RRTConnect", "ompl_budget": 5.0, "port": 7000, "speed": 1.0,
                 "geometry": "visual", "seed": 0}
"""What the flags left out (None) mean; a flag given where it does nothing is refused."""


def refuse_unused_view_flags(args: argparse.Namespace, is_robot: bool,
                             arm_figure: bool = False) -> None:
    """An InputError for a flag that this view would ignore (``arm_figure``: the figure is an
    arm's trajectory figure, which draws an end-effector trace); then fill in the defaults."""
    replay = is_robot and (args.html is not None or args.figure is None)
    live = replay and args.html is None
    if not args.compare_ompl:
        for flag, value in (("--ompl-planner", args.ompl_planner),
                            ("--ompl-budget", args.ompl_budget)):
            if value is not None:
                raise InputError(f"{flag}: only --compare-ompl plans with OMPL; add "
                                 f"--compare-ompl or drop {flag}")
    if args.port is not None and not live:
        raise InputError("--port: only the live meshcat server (a robot field, no --html, no "
                         "--figure) uses a port; drop --port")
    if not replay:
        for flag, value in (("--speed", args.speed), ("--geometry", args.geometry),
                            *((("--ee-link", args.ee_link),) if not arm_figure else ())):
            if value is not None:
                raise InputError(f"{flag}: only a meshcat replay of a robot (--html, or live) "
                                 f"uses it; a --figure alone has none, drop {flag}")
    if args.seed is not None and not (args.compare_ompl or args.figure is not None):
        raise InputError("--seed: only --compare-ompl and --figure draw random numbers; "
                         "drop --seed")
    for name, value in VIEW_DEFAULTS.items():
        if getattr(args, name) is None:
            setattr(args, name, value)


def make_plan(field: Field, args: argparse.Namespace) -> ViewPlan:
    """The neural plan (or the path file) and, with --compare-ompl, the OMPL path."""
    from cspace_geodesic.planning.planner import NeuralPlanner
    from cspace_geodesic.reference.ompl import OmplConfig, OmplPlanner

    robot = _robot_of(field)
    unit = " rad" if robot is not None else ""  # a polygon's lengths are in its own units
    lines: list[str] = []
    trajectory = None
    if args.trajectory is not None:
        path, trajectory, label = _trajectory_file(args.trajectory, robot)
        lines.append(f"{field.domain.name}: {label}: {trajectory.duration:.2f} s, "
                     f"{len(path)} samples")
    elif args.path is not None:
        from cspace_geodesic.viz.joint_path import arc_length, check_path, read_path_file

        raw = read_path_file(args.path)
        path = (check_path(raw, robot, str(args.path)) if robot is not None
                else _polygon_path(raw, field, args.path))
        label = f"path from {args.path.name}"
        lines.append(f"{field.domain.name}: {label}: {len(path)} waypoints, "
                     f"{arc_length(path)[-1]:.3f}{unit}")
    else:
        start = _parse_start(args.start, field)
        planner = NeuralPlanner(field)
        result = planner.plan_hybrid(start) if args.hybrid else planner.plan(start)
        path = result.path
        where = np.round(start, 3).tolist()
        if result.success and not result.repaired:
            label = f"neural plan ({result.length:.2f})"
            lines.append(f"{field.domain.name}: neural descent from {where} reached the goal: "
                         f"{result.length:.3f}{unit}, {len(path)} waypoints, "
                         f"{result.seconds:.2f} s")
        elif result.success:
            by = "OMPL" if result.repaired_by == "ompl" else "the goal roadmap"
            label = f"neural + {by} repair ({result.length:.2f})"
            lines.append(f"{field.domain.name}: neural descent from {where} failed "
                         f"({result.descent_failure.value}); {by} repaired it: "
                         f"{result.length:.3f}{unit}, {len(path)} waypoints, "
                         f"{result.seconds:.2f} s")
        else:
            label = f"neural plan, failed: {result.failure.value}"
            lines.append(f"{field.domain.name}: neural descent from {where} failed "
                         f"({result.failure.value}) after {result.length:.3f}{unit}: showing the "
                         f"certified prefix ({len(path)} waypoints); the goal is the green ghost")
    ompl_path, ompl_label, ompl_exact = None, "OMPL path", False
    if args.compare_ompl:
        cfg = OmplConfig(planner=args.ompl_planner, budget=args.ompl_budget, simplify=0.5,
                         seed=args.seed)
        res = OmplPlanner(field.domain).plan(path[0], field.goal, cfg)
        what = f"OMPL {cfg.planner} ({cfg.budget:g} s budget)"
        if res.exact:
            ompl_path, ompl_label = res.path, f"OMPL {cfg.planner} ({res.length:.2f})"
            ompl_exact = True
            lines.append(f"{what}: exact path, {res.length:.3f}{unit}, {len(res.path)} "
                         f"waypoints, {res.seconds:.2f} s")
        elif res.approximate:
            ompl_path, ompl_label = res.path, f"OMPL {cfg.planner} (approximate)"
            lines.append(f"{what}: only an approximate path that stops short of the goal")
        else:
            lines.append(f"{what}: no path found")
    ompl_trajectory = None
    arm_figure = args.figure is not None and robot is not None and field.dim != 2
    if trajectory is not None and ompl_path is not None and not ompl_exact:
        lines.append("the approximate OMPL path is not replayed beside a trajectory")
        ompl_path = None
    if (trajectory is None and arm_figure) or (trajectory is not None and ompl_exact):
        from cspace_geodesic.planning.trajectory import domain_limits, time_parameterise

        limits = domain_limits(field.domain)
        if trajectory is None:
            trajectory = time_parameterise(field.domain, path, limits)
            lines.append(f"neural trajectory ({trajectory.method}): {trajectory.duration:.2f} s")
        if ompl_exact:
            ompl_trajectory = time_parameterise(field.domain, ompl_path, limits)
            lines.append(f"OMPL trajectory ({ompl_trajectory.method}): "
                         f"{ompl_trajectory.duration:.2f} s, the same limits")
    return ViewPlan(path, ompl_path, tuple(lines), label, ompl_label, trajectory,
                    ompl_trajectory)


def _trajectory_file(file: Path, robot: Robot | None) -> tuple[np.ndarray, Trajectory, str]:
    """A --trajectory file's positions (checked against the robot), trajectory and label."""
    from cspace_geodesic.planning.trajectory import read_trajectory
    from cspace_geodesic.viz.joint_path import check_path

    trajectory = read_trajectory(file)
    if robot is None or trajectory.joint_names != tuple(robot.config.joints):
        raise InputError(f"{file}: joint_names {list(trajectory.joint_names)} are not this "
                         f"robot's joints {list(robot.config.joints) if robot else []}")
    path = check_path(trajectory.positions, robot, str(file))
    return path, trajectory, f"trajectory from {file.name}"


def _replayed(args: argparse.Namespace, plan: ViewPlan):
    """What the replay moves: with --trajectory, the trajectories at real time (the file's,
    and OMPL's under the same limits); else the paths at the replay speed."""
    if args.trajectory is None:
        return plan.path, plan.ompl_path
    ompl = None if plan.ompl_trajectory is None else (plan.ompl_trajectory.time_from_start,
                                                      plan.ompl_trajectory.positions)
    return (plan.trajectory.time_from_start, plan.trajectory.positions), ompl


def _pace(args: argparse.Namespace, plan: ViewPlan) -> str:
    return "at real time" if args.trajectory is not None else f"at {args.speed:g} rad/s"


def write_trajectory_figure(args: argparse.Namespace, field: Field, plan: ViewPlan) -> None:
    """An arm's figure: the neural (and OMPL) trajectories against time, end-effector traces."""
    from cspace_geodesic.viz.trajectory_figure import save_trajectory_figure

    shown = [(plan.neural_label, plan.trajectory)]
    if plan.ompl_trajectory is not None:
        shown.append((plan.ompl_label, plan.ompl_trajectory))
    save_trajectory_figure(args.figure, display_robot(field), shown, args.ee_link,
                           title=f"{field.domain.name}: {plan.neural_label}")


def _robot_of(field: Field) -> Robot | None:
    """The robot of a robot field, None for a polygon field."""
    from cspace_geodesic.domains.cspace import CSpaceDomain

    return field.domain.robot if isinstance(field.domain, CSpaceDomain) else None


def _parse_start(text: str, field: Field) -> np.ndarray:
    robot = _robot_of(field)
    if robot is not None:
        return parse_configuration(text, robot, "--start")
    start = parse_point(text, "--start")
    if start.shape != (field.dim,):
        raise InputError(f"--start: expected {field.dim} numbers, got {len(start)}")
    return start


def _polygon_path(raw: np.ndarray, field: Field, source: Path) -> np.ndarray:
    """Waypoints [K, 2] of a 2D field's domain (inside its bounds)."""
    arr = np.asarray(raw)
    if arr.ndim != 2 or len(arr) == 0 or arr.dtype.kind not in "fiu":
        raise InputError(f"{source}: expected waypoints of shape [K, {field.dim}], got shape "
                         f"{list(arr.shape)} ({arr.dtype})")
    path = as_points(arr, field.dim, str(source))
    low, high = field.domain.bounds
    if np.any(path < low - 1e-9) or np.any(path > high + 1e-9):
        raise InputError(f"{source}: waypoints leave the bounds {low.tolist()}..{high.tolist()} "
                         f"of {field.domain.name!r}")
    return path


def display_robot(field: Field):
    """The field's robot, or the same robot rebuilt from its config file when that still
    matches the field's hash (it then has the file's obstacle colours)."""
    from cspace_geodesic.domains.cspace import CSpaceDomain
    from cspace_geodesic.domains.hashing import domain_hash

    domain = field.domain
    source = domain.config_path if isinstance(domain, CSpaceDomain) else None
    if source and Path(source).is_file():
        try:
            fresh = CSpaceDomain.from_toml(source)
            if domain_hash(fresh) == domain_hash(domain):
                return fresh.robot
        except InputError:
            pass
    return domain.robot


def _legend(plan: ViewPlan, robot: str) -> list[str]:
    lines = list(plan.lines)
    lines.append(f"{robot}: solid robot = {plan.neural_label}, red line = its end-effector trace")
    if plan.ompl_path is not None:
        lines.append(f"translucent blue ghost + blue line = {plan.ompl_label}, moving at the "
                     f"same joint speed")
    lines.append("translucent green ghost + green dot = the goal")
    lines.append("Open Controls (top right) > Animations: play, pause, reset, time, timeScale")
    return lines


def write_figure(args: argparse.Namespace, field: Field, plan: ViewPlan) -> None:
    """The 2D figure with the plan, the data (points or OMPL data paths) and the reference."""
    from cspace_geodesic.data.dataset import Dataset
    from cspace_geodesic.viz.cspace_figure import FigurePaths, save_cspace_figure

    data, data_paths = None, []
    is_robot = _robot_of(field) is not None
    data_file, paths_file = args.directory / "data.npz", args.directory / "paths.npz"
    if not is_robot and data_file.is_file():
        data = Dataset.load(data_file)
    if is_robot and paths_file.is_file():
        with np.load(paths_file, allow_pickle=False) as z:
            data_paths = np.split(z["vertices"], np.cumsum(z["counts"])[:-1])
    paths = FigurePaths(neural=plan.path, neural_label=plan.neural_label, ompl=plan.ompl_path,
                        ompl_label=plan.ompl_label, data_paths=data_paths)
    save_cspace_figure(args.figure, field, paths, data, seed=args.seed,
                       title=f"{field.domain.name}: {plan.neural_label}",
                       robot=display_robot(field) if is_robot else None)


def serve_live(args: argparse.Namespace, robot, field: Field, plan: ViewPlan, config) -> int:
    """Serve the replay on meshcat until Ctrl-C (or until the server process dies)."""
    from cspace_geodesic.viz.meshcat_server import MeshcatServer
    from cspace_geodesic.viz.replay import add_replay

    # a process started in the background by a non-interactive shell inherits SIGINT ignored
    # (bash does that to '&' jobs), and Python then raises no KeyboardInterrupt: the server
    # would not stop on Ctrl-C / SIGINT, the only way out this mode offers
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        server = MeshcatServer(port=args.port)
    except RuntimeError as exc:  # no free port, or the server process failed to start
        print(f"error: {exc}", file=sys.stderr)
        return 1
    with server:
        if server.moved_from is not None:
            print(f"port {server.moved_from} is in use; serving on port {server.port} instead")
        path, ompl = _replayed(args, plan)
        replay = add_replay(server.vis, robot, path, ompl, field.goal, config, args.ee_link)
        print(f"replay: {replay.seconds:.1f} s {_pace(args, plan)}, end-effector "
              f"{replay.end_effector!r}; the legend lines above describe it")
        try:  # from the message on, Ctrl-C stops cleanly (it may come before the loop runs)
            print(f"meshcat is serving the replay at {server.web_url}  (Ctrl-C to stop)",
                  flush=True)
            while server.running:
                time.sleep(0.25)
        except KeyboardInterrupt:
            print("stopped")
            return 0
    print("error: the meshcat server stopped unexpectedly", file=sys.stderr)
    return 1
