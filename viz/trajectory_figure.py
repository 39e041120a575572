"""The trajectory figure of an arm (PNG): joint positions and velocities against time for the
neural and the OMPL trajectory of one query, and the end-effector traces over the scene seen
from above (obstacles as the convex outlines of their projections)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from cspace_geodesic.core.atomic_io import write_atomic  # noqa: E402
from cspace_geodesic.planning.trajectory import Trajectory  # noqa: E402
from cspace_geodesic.robot.arm import Robot  # noqa: E402

from .robot_geometry import end_effector_link  # noqa: E402
from .workspace_figure import draw_obstacles_xy  # noqa: E402

STYLES = ("-", "--", ":")
"""Line style of the first, second, third trajectory (the colour is the joint's)."""
TRACE_COLORS = ("red", "#2060ff", "#30a050")


def save_trajectory_figure(out: str | Path, robot: Robot,
                           trajectories: Sequence[tuple[str, Trajectory]],
                           ee_link: str | None = None, title: str | None = None) -> None:
    """PNG: positions and velocities [rad, rad/s] of every joint against time, one line style
    per trajectory (``(label, Trajectory)``, the first solid), and their ``ee_link`` traces
    (default: the tip after the last joint) over the scene from above."""
    ee = ee_link or end_effector_link(robot.model, robot.config.joints)
    fig, axes = plt.subplots(1, 3, figsize=(16, 5), gridspec_kw={"width_ratios": [1, 1, 1.1]})
    colors = plt.cm.tab10(np.arange(len(robot.config.joints)) % 10)
    for k, (label, traj) in enumerate(trajectories):
        style = STYLES[k % len(STYLES)]
        for j, name in enumerate(robot.config.joints):
            tag = f"{name}" if k == 0 else None
            axes[0].plot(traj.time_from_start, traj.positions[:, j], style, color=colors[j],
                         linewidth=1.3, label=tag)
            axes[1].plot(traj.time_from_start, traj.velocities[:, j], style, color=colors[j],
                         linewidth=1.3)
        axes[1].plot([], [], style, color="black",
                     label=f"{label}: {traj.duration:.2f} s ({traj.method})")
        tip = robot.kinematics.link_poses(traj.positions, [ee])[:, 0, :3, 3]
        axes[2].plot(tip[:, 0], tip[:, 1], style, color=TRACE_COLORS[k % len(TRACE_COLORS)],
                     linewidth=1.8, zorder=5, label=f"{label}: {ee} trace")
        axes[2].plot(*tip[0, :2], "o", color="black", markersize=4, zorder=6)
    draw_obstacles_xy(axes[2], robot)
    axes[0].set(xlabel="time (s)", ylabel="joint position (rad)", title="positions")
    axes[1].set(xlabel="time (s)", ylabel="joint velocity (rad/s)", title="velocities")
    axes[2].set(xlabel="x (m)", ylabel="y (m)", title="end-effector traces, from above "
                                                       "(dot: start)")
    axes[2].set_aspect("equal")
    axes[2].autoscale_view()
    axes[0].legend(fontsize=7, loc="best")
    axes[1].legend(fontsize=7, loc="best")
    axes[2].legend(fontsize=7, loc="best")
    fig.suptitle(title or f"{robot.name}: trajectories", fontsize=11)
    fig.tight_layout()
    write_atomic(out, lambda tmp: fig.savefig(tmp, dpi=100, format="png"))
    plt.close(fig)
