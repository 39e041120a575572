"""Replay joint-space paths in meshcat: the neural path as the solid robot, an OMPL path as a
translucent ghost moving at the same time, the goal as a static ghost, end-effector traces.

Both paths move at the same joint-space speed (rad/s, Euclidean), so the shorter one arrives
first and waits (trajectories, ``(times, positions)``, move at real time instead); every
animation track ends at the same frame, so meshcat's loop keeps them in step.
``write_replay_html`` writes meshcat's self-contained static HTML (``static_html``), which
opens offline and plays; play, pause, reset, a time scrubber and the time scale are under
"Open Controls" → Animations.
"""

from __future__ import annotations

import html
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import meshcat
import numpy as np
from meshcat.animation import Animation

from cspace_geodesic.core.atomic_io import write_atomic
from cspace_geodesic.core.errors import InputError
from cspace_geodesic.robot.arm import Robot

from .joint_path import arc_length, at_arc_length, check_path
from .meshcat_geometry import RGBA
from .meshcat_scene import (
    GEOMETRIES,
    RobotDrawing,
    draw_marker,
    draw_obstacles,
    draw_polyline,
)
from .meshcat_server import MeshcatServer
from .robot_geometry import end_effector_link

NEURAL_TRACE_RGBA: RGBA = (0.9, 0.1, 0.1, 1.0)
OMPL_RGBA: RGBA = (0.15, 0.4, 1.0, 0.35)
OMPL_TRACE_RGBA: RGBA = (0.15, 0.4, 1.0, 1.0)
GOAL_RGBA: RGBA = (0.1, 0.8, 0.3, 0.25)
CAMERA_DISTANCE = 1.7
"""Camera distance from the origin, in units of the scene's radius."""
REPETITIONS = 10_000
"""The replay loops (meshcat counts repetitions; this is "until you pause it")."""


@dataclass(frozen=True)
class ReplayConfig:
    """How a replay is timed and drawn."""

    speed: float = 1.0
    """Joint-space speed of both robots (rad/s, Euclidean)."""
    fps: int = 30
    """Keyframes per second."""
    hold: float = 1.0
    """Seconds both robots rest at the end of their paths before the loop restarts."""
    geometry: str = "visual"
    """The solid robot's shapes: 'visual' meshes or 'collision' geometry (ghosts always use
    collision geometry)."""

    def __post_init__(self) -> None:
        if not (np.isfinite(self.speed) and self.speed > 0):
            raise InputError(f"replay speed must be > 0 rad/s, got {self.speed}")
        if self.fps < 1:
            raise InputError(f"replay fps must be >= 1, got {self.fps}")
        if not self.hold >= 0:
            raise InputError(f"replay hold must be >= 0 s, got {self.hold}")
        if self.geometry not in GEOMETRIES:
            raise InputError(f"geometry {self.geometry!r}: expected one of {list(GEOMETRIES)}")


@dataclass(frozen=True)
class Replay:
    """What was put in the scene."""

    frames: int
    """Keyframes of the animation."""
    seconds: float
    """Its duration (one loop)."""
    end_effector: str
    """Link whose trace is drawn."""
    neural_length: float
    """Joint-space length of the solid robot's path (rad)."""
    ompl_length: float | None
    """Joint-space length of the ghost's path (rad), None without one."""


def resample(path: np.ndarray, n_frames: int, config: ReplayConfig) -> np.ndarray:
    """Configurations [n_frames, dof] along path [K, dof] at ``config.speed``, frame f at time
    f / fps; after the end of the path the last waypoint is held."""
    return at_arc_length(path, np.arange(n_frames) / config.fps * config.speed)


def resample_in_time(times: np.ndarray, positions: np.ndarray, n_frames: int,
                     config: ReplayConfig) -> np.ndarray:
    """A trajectory's configurations [n_frames, dof] at real time, frame f at time f / fps
    (linear between its samples, times [T], positions [T, dof]); after its end the last
    sample is held."""
    t = np.arange(n_frames) / config.fps
    return np.stack([np.interp(t, times, positions[:, j]) for j in range(positions.shape[1])],
                    axis=1)


def _timed(item: np.ndarray | tuple[np.ndarray, np.ndarray] | None
           ) -> tuple[np.ndarray | None, np.ndarray | None]:
    """A replay item: a path [K, dof] (None times: moves at ``speed``) or a trajectory
    (times [T], positions [T, dof]: moves at real time)."""
    if isinstance(item, tuple):
        return np.asarray(item[0], dtype=np.float64), np.asarray(item[1])
    return None, item


def add_replay(vis: meshcat.Visualizer, robot: Robot,
               path: np.ndarray | tuple[np.ndarray, np.ndarray],
               ompl_path: np.ndarray | tuple[np.ndarray, np.ndarray] | None = None,
               goal: np.ndarray | None = None,
               config: ReplayConfig = ReplayConfig(), ee_link: str | None = None,
               draw_robots: bool = True) -> Replay:
    """Draw the scene, the robots and the traces in ``vis`` and start the animation.

    path, ompl_path: [K, dof] joint paths (moving at ``config.speed``), or trajectories as
    (times [T], positions [T, dof]) (moving at real time); goal: [dof]. ``draw_robots`` False
    leaves out every robot (solid and ghosts) and keeps the obstacles and traces: the same
    scene without it.
    """
    times, path = _timed(path)
    ompl_times, ompl_path = _timed(ompl_path)
    path = check_path(path, robot, "path")
    ompl_path = None if ompl_path is None or len(ompl_path) == 0 else check_path(
        ompl_path, robot, "OMPL path")
    goal = None if goal is None else check_path(np.asarray(goal)[None], robot, "goal")[0]
    if ee_link is None:
        ee_link = end_effector_link(robot.model, robot.config.joints)
    elif ee_link not in robot.model.urdf.link_map:
        raise InputError(f"end-effector link {ee_link!r} is not a link of {robot.name!r}; links: "
                         f"{sorted(robot.model.urdf.link_map)}")
    lengths = [arc_length(p)[-1] for p in (path, ompl_path) if p is not None]
    durations = [t[-1] if t is not None else length / config.speed
                 for t, length in zip((times, ompl_times), lengths, strict=False)]
    seconds = max(durations) + config.hold
    n_frames = max(2, int(np.ceil(seconds * config.fps)) + 1)

    def frames_of(t: np.ndarray | None, p: np.ndarray) -> np.ndarray:
        return resample(p, n_frames, config) if t is None else resample_in_time(
            t, p, n_frames, config)

    frames = frames_of(times, path)
    draw_obstacles(vis, robot.config.obstacles)
    animation = Animation(default_framerate=config.fps)
    solid = RobotDrawing(robot, "robot", config.geometry)
    ghost = RobotDrawing(robot, "ompl_ghost", "collision", OMPL_RGBA)
    goal_ghost = RobotDrawing(robot, "goal_ghost", "collision", GOAL_RGBA)
    _trace(vis, robot, ee_link, "traces/neural", frames, NEURAL_TRACE_RGBA)
    if draw_robots:
        solid.draw(vis)
        solid.set_configuration(vis, frames[0])
        solid.animate(animation, vis, frames)
    if ompl_path is not None:
        ghost_frames = frames_of(ompl_times, ompl_path)
        _trace(vis, robot, ee_link, "traces/ompl", ghost_frames, OMPL_TRACE_RGBA)
        if draw_robots:
            ghost.draw(vis)
            ghost.set_configuration(vis, ghost_frames[0])
            ghost.animate(animation, vis, ghost_frames)
    if goal is not None:
        tip = robot.kinematics.link_poses(goal[None], [ee_link])[0, 0, :3, 3]
        draw_marker(vis, "traces/goal", tip, (*GOAL_RGBA[:3], 1.0))
        if draw_robots:
            goal_ghost.draw(vis)
            goal_ghost.set_configuration(vis, goal)
    _set_camera(vis, robot, frames)
    if animation.clips:
        vis.set_animation(animation, play=True, repetitions=REPETITIONS)
    return Replay(frames=n_frames, seconds=(n_frames - 1) / config.fps, end_effector=ee_link,
                  neural_length=float(lengths[0]),
                  ompl_length=None if ompl_path is None else float(lengths[1]))


def _trace(vis: meshcat.Visualizer, robot: Robot, link: str, where: str, frames: np.ndarray,
           rgba: RGBA) -> None:
    tips = robot.kinematics.link_poses(frames, [link])[:, 0, :3, 3]
    draw_polyline(vis, where, tips, rgba)


def _set_camera(vis: meshcat.Visualizer, robot: Robot, frames: np.ndarray) -> None:
    """Look at the origin (meshcat's orbit target) from the front left, far enough to see the
    robot along its path and the obstacles; planar arms (all links at one height) from above."""
    links = robot.kinematics.link_poses(frames[::max(1, len(frames) // 20)])[..., :3, 3]
    points = np.concatenate([links.reshape(-1, 3),
                             *(np.asarray(o.position)[None] for o in robot.config.obstacles)])
    radius = float(np.clip(np.linalg.norm(points, axis=1).max(), 0.5, 5.0))
    planar = np.ptp(links[..., 2]) < 1e-6
    direction = np.array([-0.25, -0.55, 1.0]) if planar else np.array([-0.45, -1.0, 0.7])
    x, y, z = CAMERA_DISTANCE * radius * direction / np.linalg.norm(direction)
    vis["/Cameras/default/rotated/<object>"].set_property("position", [x, z, -y])  # y-up frame


def legend_html(lines: Sequence[str]) -> str:
    """A small fixed box, top left, with one line per entry (escaped)."""
    body = "<br>".join(html.escape(line) for line in lines)
    return ('<div id="cspace-geodesic-legend" style="position:absolute;top:8px;left:8px;'
            'max-width:46em;padding:6px 9px;background:rgba(255,255,255,0.85);'
            'font:12px/1.45 sans-serif;color:#111;border-radius:4px;pointer-events:none">'
            f'{body}</div>')


def replay_html(vis: meshcat.Visualizer, legend: Sequence[str] = ()) -> str:
    """meshcat's static HTML of the current scene, with the legend box when given."""
    page = vis.static_html()
    if legend:
        at = page.rfind("</body>")
        page = page[:at] + legend_html(legend) + "\n" + page[at:]
    return page


def write_replay_html(out: str | Path, robot: Robot,
                      path: np.ndarray | tuple[np.ndarray, np.ndarray],
                      ompl_path: np.ndarray | tuple[np.ndarray, np.ndarray] | None = None,
                      goal: np.ndarray | None = None,
                      config: ReplayConfig = ReplayConfig(), legend: Sequence[str] = (),
                      ee_link: str | None = None, draw_robots: bool = True) -> Replay:
    """Build the replay on a private meshcat server and write its static HTML, atomically."""
    with MeshcatServer(port=None) as server:
        replay = add_replay(server.vis, robot, path, ompl_path, goal, config, ee_link,
                            draw_robots)
        page = replay_html(server.vis, legend)
    write_atomic(out, lambda tmp: tmp.write_text(page, encoding="utf-8"))
    return replay
