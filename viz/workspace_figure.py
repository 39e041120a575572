"""Top view (the x-y plane) of a robot's workspace: the obstacles, and the arm drawn at poses
along a path with its end-effector trace. Meant for planar arms (planar2), where the
projection loses nothing; every shape is drawn as the convex outline of its projection."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Polygon  # noqa: E402
from scipy.spatial import ConvexHull  # noqa: E402

from cspace_geodesic.robot.arm import Robot  # noqa: E402
from cspace_geodesic.robot.scene import load_mesh  # noqa: E402

from .joint_path import arc_length, at_arc_length, densify  # noqa: E402
from .meshcat_geometry import OBSTACLE_PALETTE  # noqa: E402
from .robot_geometry import end_effector_link  # noqa: E402


def shape_points(shape: str, params: tuple[float, ...], pose: np.ndarray,
                 mesh_file: str | Path | None = None, segments: int = 32) -> np.ndarray:
    """Points [M, 3] in the world whose convex hull is the shape (posed by ``pose`` [4, 4])."""
    if shape == "box":
        half = np.asarray(params) / 2
        local = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        local = local * half
    elif shape in ("sphere", "cylinder"):
        t = np.linspace(0, 2 * np.pi, segments, endpoint=False)
        r = params[0]
        ring = np.stack([r * np.cos(t), r * np.sin(t), np.zeros_like(t)], axis=1)
        if shape == "sphere":  # three great circles: its projection is the circle of radius r
            local = np.concatenate([ring, ring[:, [0, 2, 1]], ring[:, [2, 0, 1]]])
        else:
            half = params[1] / 2
            local = np.concatenate([ring + [0, 0, -half], ring + [0, 0, half]])
    else:
        local = np.asarray(load_mesh(mesh_file, params, "workspace figure").vertices)
    return local @ pose[:3, :3].T + pose[:3, 3]


def outline_xy(points: np.ndarray) -> np.ndarray:
    """The convex outline [M, 2] of points [N, 3] seen from above."""
    xy = points[:, :2]
    try:
        return xy[ConvexHull(xy).vertices]
    except Exception:  # degenerate (flat or tiny): scipy's QhullError
        return xy


def draw_obstacles_xy(ax: plt.Axes, robot: Robot) -> None:
    """The scene's obstacles from above (their colours and names)."""
    for k, ob in enumerate(robot.config.obstacles):
        rgba = ob.color or OBSTACLE_PALETTE[k % len(OBSTACLE_PALETTE)]
        pts = shape_points(ob.shape, ob.params, ob.pose(), ob.mesh_file)
        ax.add_patch(Polygon(outline_xy(pts), closed=True, facecolor=rgba[:3],
                             edgecolor="black", linewidth=0.8, zorder=2))
        ax.annotate(ob.name, pts[:, :2].mean(axis=0), ha="center", va="center", fontsize=7,
                    zorder=3)


def draw_workspace(ax: plt.Axes, robot: Robot, path: np.ndarray,
                   ompl_path: np.ndarray | None = None, poses: int = 9) -> None:
    """Obstacles (their colours), the arm's collision shapes at ``poses`` configurations
    evenly spaced along path [K, dof] (darker toward the end) and the end-effector traces."""
    draw_obstacles_xy(ax, robot)
    links = list(dict.fromkeys(s.link for s in robot.model.shapes))
    qs = at_arc_length(path, np.linspace(0, arc_length(path)[-1], poses))
    link_poses = robot.kinematics.link_poses(qs, links)
    for i, frame in enumerate(link_poses):
        shade = 0.25 + 0.75 * i / max(1, len(link_poses) - 1)
        for shape in robot.model.shapes:
            pose = frame[links.index(shape.link)] @ shape.origin
            pts = shape_points(shape.shape, shape.params, pose, shape.mesh_file)
            ax.add_patch(Polygon(outline_xy(pts), closed=True, zorder=4,
                                 facecolor=(0.2, 0.2, 0.25, 0.15 + 0.35 * shade),
                                 edgecolor=(0.1, 0.1, 0.1, shade), linewidth=0.8))
    ee = end_effector_link(robot.model, robot.config.joints)
    for p, color, label in ((path, "red", "neural path"), (ompl_path, "#2060ff", "OMPL path")):
        if p is None or not len(p):
            continue
        tip = robot.kinematics.link_poses(densify(p), [ee])[:, 0, :2, 3]
        ax.plot(tip[:, 0], tip[:, 1], color=color, linewidth=1.8, zorder=5,
                label=f"{label}: {ee} trace")
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")

