"""Time-parameterised trajectories of certified paths.

``time_parameterise(domain, path, limits, rate)`` turns a certified joint-space path [K, dof]
into a trajectory sampled at ``rate`` Hz that respects per-joint velocity and acceleration
limits:

1. a cubic spline through the waypoints (parameterised by arc length), time-optimally
   parameterised by TOPP-RA (``toppra``) under the limits (which it keeps at its gridpoints
   only: a profile whose samples or their finite differences exceed a limit is made again
   under tightened limits, ``SPLINE_TRIES``), where it is not slower than 2. and its samples,
   joined by straight segments, pass the same certification as the path
   (``first_invalid_segment(..., prove=True)``), else
2. the piecewise-linear path itself, stopping at every corner: each segment a rest-to-rest
   trapezoidal profile under the limits (joints synchronised), which stays on the certified
   segments by construction.

The result says which of the two it is (``Trajectory.method``). A robot's limits:
``robot_limits`` (velocity from the URDF or ``[limits] velocity``, acceleration from the
robot TOML's ``[limits] acceleration``). ``PlanResult.trajectory`` calls ``time_parameterise``.
"""

from __future__ import annotations

import csv
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cspace_geodesic.core.atomic_io import write_atomic, write_json
from cspace_geodesic.core.errors import InputError, as_points
from cspace_geodesic.domains.base import Domain
from cspace_geodesic.domains.certification import first_invalid_segment

SPLINE = "spline"
STOP_AT_CORNERS = "stop-at-corners"


@dataclass(frozen=True)
class TrajectoryLimits:
    """Per-joint limits of a trajectory."""

    joints: tuple[str, ...]
    """Joint names, in the order of a configuration vector."""
    velocity: tuple[float, ...]
    """Largest |q̇| per joint (rad/s or m/s)."""
    acceleration: tuple[float, ...]
    """Largest |q̈| per joint (rad/s² or m/s²)."""

    def __post_init__(self) -> None:
        for name, values in (("velocity", self.velocity), ("acceleration", self.acceleration)):
            if len(values) != len(self.joints):
                raise InputError(f"{name} limits: expected {len(self.joints)} values (joints "
                                 f"{list(self.joints)}), got {len(values)}")
            for joint, v in zip(self.joints, values, strict=True):
                if not (np.isfinite(v) and v > 0):
                    raise InputError(f"{name} limit of joint {joint!r} must be a number > 0, "
                                     f"got {v!r}")


def robot_limits(robot: Any) -> TrajectoryLimits:
    """A robot's (robot/arm.py ``Robot``) trajectory limits: velocity from its TOML's ``[limits]
    velocity`` or else the URDF, acceleration from ``[limits] acceleration``; an InputError
    names the joint that has none."""
    config = robot.config
    velocity = config.velocity
    if velocity is None:
        values = [robot.model.joint_velocity(j) for j in config.joints]
        missing = [j for j, v in zip(config.joints, values, strict=True) if v is None]
        if missing:
            raise InputError(f"{config.source}: joint {missing[0]!r} has no velocity limit in "
                             f"{config.urdf.name}; give [limits] velocity = [...] (one per "
                             f"joint in 'joints')")
        velocity = tuple(values)
    if config.acceleration is None:
        raise InputError(f"{config.source}: no acceleration limit for joint "
                         f"{config.joints[0]!r}: a trajectory needs [limits] acceleration = "
                         f"[...] (rad/s² or m/s², one per joint in 'joints')")
    return TrajectoryLimits(tuple(config.joints), tuple(velocity), tuple(config.acceleration))


def domain_limits(domain: Any) -> TrajectoryLimits:
    """A robot domain's trajectory limits (``robot_limits``). A field saved before robot TOMLs
    had ``[limits] acceleration`` carries none in its checkpoint: then the limits of the TOML
    it was built from (``domain.config_path``), where that file still describes the same free
    space (its domain hash); else the InputError says to pass ``--robot ROBOT.toml``."""
    try:
        return robot_limits(domain.robot)
    except InputError as missing:
        source = getattr(domain, "config_path", None)
        if source and Path(source).is_file():
            from cspace_geodesic.domains.cspace import CSpaceDomain
            from cspace_geodesic.domains.hashing import domain_hash

            try:
                fresh = CSpaceDomain.from_toml(source)
            except InputError:
                fresh = None
            if fresh is not None and domain_hash(fresh) == domain_hash(domain):
                return robot_limits(fresh.robot)
        raise InputError(f"{missing} (or build the robot from a TOML that has them: "
                         f"--robot ROBOT.toml)") from None


@dataclass(frozen=True)
class Trajectory:
    """A trajectory sampled in time: the fields of ROS ``trajectory_msgs/JointTrajectory``."""

    joint_names: tuple[str, ...]
    time_from_start: np.ndarray
    """Sample times [T] (s), from 0 to the duration."""
    positions: np.ndarray
    """[T, dof]"""
    velocities: np.ndarray
    """[T, dof]"""
    accelerations: np.ndarray
    """[T, dof]"""
    method: str
    """``SPLINE`` (TOPP-RA on a spline through the waypoints, certified) or
    ``STOP_AT_CORNERS`` (the certified path, at rest at every waypoint)."""
    seconds: float
    """Time it took to parameterise (s)."""

    @property
    def duration(self) -> float:
        return float(self.time_from_start[-1])

    def to_json(self) -> dict[str, Any]:
        return {"joint_names": list(self.joint_names), "method": self.method,
                "duration": self.duration, "seconds_to_parameterise": self.seconds,
                "points": [{"time_from_start": float(t), "positions": p.tolist(),
                            "velocities": v.tolist(), "accelerations": a.tolist()}
                           for t, p, v, a in zip(self.time_from_start, self.positions,
                                                 self.velocities, self.accelerations,
                                                 strict=True)]}

    def write(self, path: str | Path) -> None:
        """JSON (``.json``) or CSV (``.csv``: time, then positions, velocities and
        accelerations per joint), atomically."""
        path = Path(path)
        if path.suffix == ".json":
            write_json(path, self.to_json())
            return
        if path.suffix != ".csv":
            raise InputError(f"{path}: a trajectory is written as .json or .csv")
        header = ["time_from_start", *(f"{j}.position" for j in self.joint_names),
                  *(f"{j}.velocity" for j in self.joint_names),
                  *(f"{j}.acceleration" for j in self.joint_names)]
        rows = np.column_stack([self.time_from_start, self.positions, self.velocities,
                                self.accelerations])

        def writer(tmp: Path) -> None:
            with tmp.open("w", newline="") as f:
                out = csv.writer(f)
                out.writerow(header)
                out.writerows(rows.tolist())

        write_atomic(path, writer)


def read_trajectory(path: str | Path) -> Trajectory:
    """A trajectory written by ``Trajectory.write`` as JSON (``plan --trajectory``); an
    InputError names the file and the field that is wrong."""
    import json

    path = Path(path)
    try:
        raw = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: not a readable trajectory JSON ({exc})") from None
    if not isinstance(raw, dict) or not isinstance(raw.get("points"), list) \
            or not raw["points"]:
        raise InputError(f"{path}: expected an object with 'joint_names' and a non-empty "
                         f"'points' list (written by 'plan --trajectory')")
    names = raw.get("joint_names")
    if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
        raise InputError(f"{path}: field 'joint_names' must be a list of joint names")
    columns = {}
    for key in ("time_from_start", "positions", "velocities", "accelerations"):
        try:
            values = np.array([p[key] for p in raw["points"]], dtype=np.float64)
        except (KeyError, TypeError, ValueError):
            raise InputError(f"{path}: every point needs a numeric {key!r}") from None
        want = (len(raw["points"]),) if key == "time_from_start" else (len(raw["points"]),
                                                                         len(names))
        if values.shape != want or not np.all(np.isfinite(values)):
            raise InputError(f"{path}: {key!r} must be finite, shape {list(want)}; got "
                             f"{list(values.shape)}")
        columns[key] = values
    t = columns["time_from_start"]
    if t[0] != 0 or np.any(np.diff(t) <= 0):
        raise InputError(f"{path}: 'time_from_start' must start at 0 and increase")
    seconds = raw.get("seconds_to_parameterise", 0.0)
    if not isinstance(seconds, (int, float)) or isinstance(seconds, bool):
        raise InputError(f"{path}: 'seconds_to_parameterise' must be a number, got {seconds!r}")
    return Trajectory(tuple(names), t, columns["positions"], columns["velocities"],
                      columns["accelerations"], str(raw.get("method", "")), float(seconds))


def _times(duration: float, rate: float) -> np.ndarray:
    n = max(1, int(np.ceil(duration * rate - 1e-9)))
    return np.linspace(0.0, duration, n + 1)


def stop_at_corners(path: np.ndarray, limits: TrajectoryLimits, rate: float
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The path [K, dof] at rest at every waypoint: per segment a trapezoidal (or triangular)
    speed profile along it, as fast as the joint limits allow. (t [T], q, q̇, q̈ [T, dof])."""
    vmax, amax = np.asarray(limits.velocity), np.asarray(limits.acceleration)
    starts, profiles = [0.0], []
    for a, b in zip(path[:-1], path[1:], strict=True):
        d = b - a
        length = float(np.linalg.norm(d))
        if length == 0.0:
            continue
        u = np.abs(d) / length
        v = float(np.min(vmax[u > 0] / u[u > 0]))  # path speed, path acceleration
        acc = float(np.min(amax[u > 0] / u[u > 0]))
        t_acc = v / acc
        if acc * t_acc**2 >= length:  # triangular: never reaches v
            t_acc = float(np.sqrt(length / acc))
            v, t_flat = acc * t_acc, 0.0
        else:
            t_flat = (length - acc * t_acc**2) / v
        profiles.append((a, d / length, length, acc, t_acc, t_flat, v))
        starts.append(starts[-1] + 2 * t_acc + t_flat)
    if not profiles:
        z = np.zeros((1, path.shape[1]))
        return np.zeros(1), path[:1].copy(), z, z.copy()
    ts = _times(starts[-1], rate)
    q = np.empty((len(ts), path.shape[1]))
    qd, qdd = np.zeros_like(q), np.zeros_like(q)
    k = np.clip(np.searchsorted(starts, ts, side="right") - 1, 0, len(profiles) - 1)
    for i, (t, seg) in enumerate(zip(ts, k, strict=True)):
        a, u, length, acc, t_acc, t_flat, v = profiles[seg]
        tau = t - starts[seg]
        if tau < t_acc:
            s, sd, sdd = 0.5 * acc * tau**2, acc * tau, acc
        elif tau < t_acc + t_flat:
            s, sd, sdd = 0.5 * acc * t_acc**2 + v * (tau - t_acc), v, 0.0
        else:
            r = max(0.0, 2 * t_acc + t_flat - tau)
            s, sd, sdd = length - 0.5 * acc * r**2, acc * r, -acc
        q[i], qd[i], qdd[i] = a + s * u, sd * u, sdd * u
    q[-1], qd[-1], qdd[-1] = path[-1], 0.0, 0.0
    return ts, q, qd, qdd


def limit_excess(ts: np.ndarray, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                 limits: TrajectoryLimits) -> float:
    """The largest ratio of a sampled motion to its limit: the velocities and accelerations at
    the samples, and their finite differences between samples (what a controller replaying the
    samples sees), over each joint's limit. ≤ 1 where the trajectory keeps its limits."""
    v, a = np.asarray(limits.velocity), np.asarray(limits.acceleration)
    ratios = [np.abs(qd) / v, np.abs(qdd) / a]
    if len(ts) > 1:
        dt = np.diff(ts)[:, None]
        ratios += [np.abs(np.diff(q, axis=0)) / dt / v, np.abs(np.diff(qd, axis=0)) / dt / a]
    return float(max(r.max() for r in ratios))


SPLINE_TRIES = 4
"""TOPP-RA keeps the limits at its gridpoints only; between them the spline's motion can
exceed them by a few per cent. A profile whose samples exceed a limit (``limit_excess`` > 1 +
``LIMIT_SLACK``) is made again under the limits divided by the excess, at most this many times
in all; then the spline is given up (stops at the corners)."""
LIMIT_SLACK = 1e-3


def _spline(path: np.ndarray, limits: TrajectoryLimits, rate: float
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """TOPP-RA on a cubic spline through the waypoints whose samples keep ``limits``
    (``SPLINE_TRIES``), or None when it finds no such profile."""
    scale = 1.0
    for _ in range(SPLINE_TRIES):
        sampled = _toppra(path, np.asarray(limits.velocity) / scale,
                          np.asarray(limits.acceleration) / scale, rate)
        if sampled is None:
            return None
        excess = limit_excess(*sampled, limits)
        if excess <= 1.0 + LIMIT_SLACK:
            return sampled
        scale *= excess * (1.0 + LIMIT_SLACK)
    return None


def _toppra(path: np.ndarray, v: np.ndarray, a: np.ndarray, rate: float
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """TOPP-RA on a cubic spline through the waypoints under velocity ``v`` and acceleration
    ``a`` [dof], sampled at ``rate``; None when it finds no profile."""
    import toppra
    import toppra.algorithm
    import toppra.constraint

    toppra.setup_logging("WARNING")
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))]
    keep = np.r_[True, np.diff(s) > 1e-12]
    s, way = s[keep], path[keep]
    if len(way) < 2:
        return None
    curve = toppra.SplineInterpolator(s / s[-1], way)
    v, a = np.asarray(v, dtype=float), np.asarray(a, dtype=float)
    problem = toppra.algorithm.TOPPRA(
        [toppra.constraint.JointVelocityConstraint(np.column_stack([-v, v])),
         toppra.constraint.JointAccelerationConstraint(np.column_stack([-a, a]))],
        curve, parametrizer="ParametrizeConstAccel")
    traj = problem.compute_trajectory()
    if traj is None:
        return None
    ts = _times(float(traj.duration), rate)
    return ts, traj(ts), traj(ts, 1), traj(ts, 2)


def time_parameterise(domain: Domain, path: np.ndarray, limits: TrajectoryLimits,
                      rate: float = 100.0, subdivision: int = 4) -> Trajectory:
    """A trajectory of the certified ``path`` [K, dof] under ``limits``, sampled at ``rate``
    Hz: the TOPP-RA spline where its samples pass the proof, else the path with stops at
    its corners (module docstring)."""
    path = as_points(path, len(limits.joints), "path")
    if not (np.isfinite(rate) and rate > 0):
        raise InputError(f"trajectory rate must be a number of samples per second > 0, "
                         f"got {rate!r}")
    t0 = time.perf_counter()
    stops = stop_at_corners(path, limits, rate)
    spline = _spline(path, limits, rate) if len(path) > 2 else None
    if (spline is not None and spline[0][-1] <= stops[0][-1]
            and _certified(domain, spline[1], subdivision)):
        (ts, q, qd, qdd), method = spline, SPLINE
    else:
        (ts, q, qd, qdd), method = stops, STOP_AT_CORNERS
    return Trajectory(tuple(limits.joints), ts, q, qd, qdd, method, time.perf_counter() - t0)


def _certified(domain: Domain, samples: np.ndarray, subdivision: int) -> bool:
    """Whether the samples [T, dof], joined by straight segments, pass the proof (which
    checks each segment at the domain's resolution and cuts what it cannot prove whole)."""
    return first_invalid_segment(domain, samples, subdivision, prove=True) is None
