"""What a certified path is worth beyond its length, for the benchmark tables and logs: its
clearance to the scene and the duration of its trajectory.

``path_metrics(domain, path, limits)`` -> ``{"clearance", "duration", "trajectory",
"parameterise_seconds"}``:

- ``clearance``: the smallest distance (m) from the arm to the scene over the path's waypoints
  (coal, ``scene_only``: the obstacles, not the arm's other links), as OMPL's "solution
  clearance" takes the validity checker's clearance at the path's states;
- ``duration``: the trajectory's length in time (s) under the robot's velocity and acceleration
  limits (planning/trajectory.py: TOPP-RA where its spline stays certified, else stops at the
  corners), ``trajectory`` which of the two, ``parameterise_seconds`` what that took.
"""

from __future__ import annotations

import numpy as np

from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.planning.trajectory import TrajectoryLimits, time_parameterise


def path_clearance(domain: CSpaceDomain, path: np.ndarray) -> float:
    """The smallest arm-to-scene distance (m) over the waypoints [K, dof]."""
    return float(np.min(domain.robot.collision.clearance(np.asarray(path),
                                                         scene_only=True).distance))


def path_metrics(domain: CSpaceDomain, path: np.ndarray, limits: TrajectoryLimits,
                 rate: float = 100.0) -> dict:
    """Clearance and trajectory of a certified path [K, dof] (module docstring)."""
    traj = time_parameterise(domain, np.asarray(path), limits, rate)
    return {"clearance": path_clearance(domain, path), "duration": traj.duration,
            "trajectory": traj.method, "parameterise_seconds": traj.seconds}
