"""Joint-space paths for the viewers: checks against a robot, path files, arc-length sampling."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.robot.arm import Robot


def check_path(path: np.ndarray, robot: Robot, what: str = "path") -> np.ndarray:
    """A joint path as float64 [K, dof] (K >= 1) within the limits, or an InputError."""
    arr = np.asarray(path)
    if arr.dtype.kind not in "fiu":
        raise InputError(f"{what}: expected numbers, got dtype {arr.dtype}")
    if arr.ndim != 2 or len(arr) == 0:
        raise InputError(f"{what}: expected waypoints of shape [K, {robot.dof}], got shape "
                         f"{list(arr.shape)}")
    if arr.shape[1] != robot.dof:
        raise InputError(f"{what}: waypoints have {arr.shape[1]} joint values, but robot "
                         f"{robot.name!r} has {robot.dof} (joints {list(robot.config.joints)}); "
                         f"is it a path for another robot?")
    arr = arr.astype(np.float64)
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{what}: contains NaN or infinite values")
    low, high = robot.limits
    bad = np.argwhere((arr < low - 1e-6) | (arr > high + 1e-6))
    if len(bad):
        k, j = bad[0]
        raise InputError(f"{what}: waypoint {k}: joint {robot.config.joints[j]!r} = "
                         f"{arr[k, j]:g} is outside its limits [{low[j]:g}, {high[j]:g}]")
    return arr


def read_path_file(path: Path) -> np.ndarray:
    """Waypoints from ``path.npz`` (written by ``plan``: key 'path') or an ``.npy`` array; the
    shape is checked by the caller (``check_path``)."""
    try:
        data = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise InputError(f"{path}: file not found") from None
    except (ValueError, OSError) as exc:
        raise InputError(f"{path}: not a readable .npz or .npy file ({exc})") from None
    if isinstance(data, np.ndarray):
        return data
    with data:
        if "path" not in data.files:
            raise InputError(f"{path}: no array named 'path' (found {sorted(data.files)}); "
                             f"expected a file written by 'cspace-geodesic plan --out'")
        return data["path"]


def arc_length(path: np.ndarray) -> np.ndarray:
    """Cumulative joint-space length along path [K, dof] -> [K], starting at 0."""
    steps = np.linalg.norm(np.diff(path, axis=0), axis=1) if len(path) > 1 else np.zeros(0)
    return np.concatenate([[0.0], np.cumsum(steps)])


def at_arc_length(path: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Configurations [len(s), dof] at arc lengths s (clipped to the path's length)."""
    total = arc_length(path)
    if total[-1] == 0:
        return np.repeat(path[:1], len(s), axis=0)
    s = np.clip(s, 0.0, total[-1])
    return np.stack([np.interp(s, total, path[:, j]) for j in range(path.shape[1])], axis=1)


def densify(path: np.ndarray, step: float = 0.02) -> np.ndarray:
    """Configurations at most ``step`` rad apart along path [K, dof]."""
    length = arc_length(path)[-1]
    return at_arc_length(path, np.linspace(0, length, max(2, int(np.ceil(length / step)) + 1)))
