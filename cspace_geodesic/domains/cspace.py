"""A robot's free configuration space as a Domain: joint limits minus FCL collisions.

Boundary points come from rays: from a free configuration, step in a random direction
(``march_step``) to the first colliding configuration or the joint-limit face. A free face point
is a boundary point with the axis normal; otherwise bisect between the last free and the first
colliding step to ``tolerance`` and keep the free end, whose inward normal is the normalised
clearance gradient (robot/collision.py).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from cspace_geodesic.core.chunking import check_chunk, map_rows
from cspace_geodesic.core.errors import InputError, as_points
from cspace_geodesic.domains.base import Domain, rejection_sample, sampled_segment_valid
from cspace_geodesic.robot.arm import Robot
from cspace_geodesic.robot.description import load_robot_description, robot_description_from_mapping
from cspace_geodesic.robot.resources import ERD_PREFIX
from cspace_geodesic.robot.segment_proof import prove_segments_free

SEGMENT_SCREEN = 8
"""``CSpaceDomain.segment_screen``'s default: OMPL's motions, the roadmap's edges and the
shortcuts are checked at every 8th point first (at 0.01 rad, 0.08 rad apart)."""

class BoundaryPoints(NamedTuple):
    """Boundary points found by rays (``CSpaceDomain.boundary_from``), k of them."""

    points: np.ndarray
    """[k, dof], each checked free."""
    normals: np.ndarray
    """Inward unit normals [k, dof]."""
    on_limits: np.ndarray
    """bool [k]: on a joint-limit face (else next to an obstacle)."""
    rates: np.ndarray
    """[k]: |∇q clearance| (m per rad) at an obstacle point, the rate at which a step along
    the normal gains clearance; 0 on a limit face."""


class CSpaceDomain(Domain):
    """Free joint space of a robot in its scene, as a box of joint limits minus obstacles."""

    def __init__(self, robot: Robot, tolerance: float = 1e-4, resolution: float = 0.01,
                 march_step: float = 0.05, config_path: str | None = None) -> None:
        if not (tolerance > 0 and resolution > 0 and march_step > 0):
            raise InputError(f"boundary tolerance ({tolerance}), segment resolution "
                             f"({resolution}) and march step ({march_step}) must be > 0")
        self.robot = robot
        self.name = robot.name
        self.tolerance = tolerance
        """Bisection stops when the free/colliding interval is this short (rad)."""
        self._resolution = resolution
        self.march_step = march_step
        """Rays from free points look for the first collision at this step (rad)."""
        self.config_path = config_path
        self.last_boundary_on_limits = np.zeros(0, dtype=bool)
        """For the last ``sample_boundary`` call: which points lie on a joint-limit face."""
        self.segment_screen = SEGMENT_SCREEN
        """``segment_valid`` checks every ``segment_screen``-th point of a segment first, then
        the others of the segments still free (the same answers; 1: all at once)."""

    @classmethod
    def from_toml(cls, path: str | Path, **kwargs: Any) -> CSpaceDomain:
        """Build from a robot TOML config."""
        return cls(Robot(load_robot_description(path)), config_path=str(Path(path).resolve()),
                   **kwargs)

    @classmethod
    def from_metadata(cls, meta: dict[str, Any], folder: Path | None = None) -> CSpaceDomain:
        """Rebuild from ``to_metadata(folder)`` output: the config is inline, its files are
        referred to as the config did and resolved again here, relative references from the
        config's folder as stored (relative to ``folder``, where the metadata lies), else from
        where that folder was when the metadata was written."""
        try:
            where = f"checkpoint metadata of {meta['name']!r}"
            base = _config_dir(meta, folder, where)
            config = robot_description_from_mapping(meta["config"], base, where)
            config_file = meta["config_file"]
            config_path = None if config_file is None else base / config_file
            return cls(Robot(config), tolerance=float(meta["tolerance"]),
                       resolution=float(meta["resolution"]), march_step=float(meta["march_step"]),
                       config_path=str(config_path) if config_path and config_path.is_file()
                       else None)
        except (KeyError, TypeError) as exc:
            raise InputError(f"checkpoint metadata: robot domain is incomplete ({exc})") from None

    def to_metadata(self, folder: Path | None = None) -> dict[str, Any]:
        """The inline config with file references as the config gave them, and the config's
        folder (``config_dir``) relative to ``folder`` when given (where the metadata is
        written: a copied or moved checkout still finds the files), plus its absolute form."""
        base = self.robot.config.base_dir.resolve()
        rel = str(base) if folder is None else os.path.relpath(base, Path(folder).resolve())
        config_file = None if self.config_path is None else Path(self.config_path).name
        return {"kind": "robot", "name": self.name, "config_dir": rel,
                "config_dir_absolute": str(base), "config_file": config_file,
                "config": self.robot.config.to_mapping(), "tolerance": self.tolerance,
                "resolution": self.resolution, "march_step": self.march_step}

    # --- Domain interface ---------------------------------------------------------------
    @property
    def dim(self) -> int:
        return self.robot.dof

    @property
    def bounds(self) -> np.ndarray:
        return self.robot.limits.copy()

    @property
    def resolution(self) -> float:
        """Segment checks are at most this far apart in joint space (rad, Euclidean)."""
        return self._resolution

    def contains(self, x: np.ndarray) -> np.ndarray:
        """Within the joint limits and free of collisions; ``chunk_size`` points at a time
        (and the collision check ``robot.collision.chunk_size`` at a time)."""
        return map_rows(self._contains, check_chunk(self.chunk_size), as_points(x, self.dim))

    def _contains(self, x: np.ndarray) -> np.ndarray:
        inside = self.robot.within_limits(x)
        if inside.any():
            inside[inside] = ~self.robot.collision.in_collision(x[inside])
        return inside

    def sample_interior(self, n: int, rng: np.random.Generator) -> np.ndarray:
        return rejection_sample(self, n, rng)

    def sample_boundary(self, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """n boundary points (free side, within ``tolerance`` of a collision, or on a joint-limit
        face) and inward unit normals, [n, dim] each. Not uniform on the boundary: the share on
        joint-limit faces is ``last_boundary_on_limits.mean()``."""
        if n < 0:
            raise ValueError(f"number of samples must be >= 0, got {n}")
        found = self.boundary_points(n, rng, self.sample_interior,
                                     lambda missing: max(8, int(1.2 * missing) + 1))
        self.last_boundary_on_limits = found.on_limits
        return found.points, found.normals

    def boundary_points(self, n: int, rng: np.random.Generator,
                        starts: Callable[[int, np.random.Generator], np.ndarray],
                        batch: Callable[[int], int] = lambda missing: missing,
                        max_rounds: int = 1000) -> BoundaryPoints:
        """n boundary points by rays (``boundary_from``) from free configurations that
        ``starts(k, rng)`` draws, ``batch(missing)`` rays at a time until n are found (a ray may
        give none: its hit had no normal)."""
        parts: list[BoundaryPoints] = []
        count = 0
        for _ in range(max_rounds):
            if count >= n:
                break
            parts.append(self.boundary_from(starts(batch(n - count), rng), rng))
            count += len(parts[-1].points)
        else:
            raise RuntimeError(f"boundary sampling in {self.name!r} found {count} of {n} points")
        if not parts:
            return BoundaryPoints(np.zeros((0, self.dim)), np.zeros((0, self.dim)),
                                  np.zeros(0, dtype=bool), np.zeros(0))
        return BoundaryPoints(*(np.concatenate(column)[:n] for column in zip(*parts, strict=True)))

    def boundary_from(self, start: np.ndarray, rng: np.random.Generator) -> BoundaryPoints:
        """One ray per free configuration of ``start`` [m, dof], in a random direction, to the
        first collision or the joint-limit face: k <= m boundary points, shuffled. Every
        returned point was checked free; an obstacle point whose clearance is 0 or whose
        clearance gradient vanishes gives no normal and is dropped."""
        start = as_points(start, self.dim, "ray starts")
        m = len(start)
        low, high = self.bounds
        u = rng.normal(size=(m, self.dim))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        with np.errstate(divide="ignore", invalid="ignore"):
            t_axis = np.where(u > 0, (high - start) / u, np.where(u < 0, (low - start) / u, np.inf))
        axis = np.argmin(t_axis, axis=1)
        rows = np.arange(m)
        t_face = t_axis[rows, axis]
        face = start + t_face[:, None] * u
        face[rows, axis] = np.where(u[rows, axis] > 0, high[axis], low[axis])  # exactly on it
        # march along each ray until the first collision or the face
        lo, hi = np.zeros(m), t_face.copy()
        hit = np.zeros(m, dtype=bool)
        alive = np.ones(m, dtype=bool)
        k = 1
        while alive.any():
            idx = np.flatnonzero(alive)
            t = np.minimum(k * self.march_step, t_face[idx])
            q = start[idx] + t[:, None] * u[idx]
            at_face = t >= t_face[idx]
            q[at_face] = face[idx[at_face]]
            coll = self.robot.collision.in_collision(q)
            hit[idx[coll]] = True
            hi[idx[coll]] = t[coll]
            lo[idx[~coll]] = t[~coll]  # the last configuration checked free on the ray
            alive[idx[coll | at_face]] = False
            k += 1
        # joint-limit faces: the face point is free, the normal points back into the box
        lim_n = np.zeros((m, self.dim))
        lim_n[rows, axis] = -np.sign(u[rows, axis])
        # obstacles: bisect [free, colliding] along the ray
        active = hit.copy()
        while active.any() and np.max(hi[active] - lo[active]) > self.tolerance:
            idx = np.flatnonzero(active & (hi - lo > self.tolerance))
            mid = 0.5 * (lo[idx] + hi[idx])
            coll = self.robot.collision.in_collision(start[idx] + mid[:, None] * u[idx])
            hi[idx[coll]] = mid[coll]
            lo[idx[~coll]] = mid[~coll]
        surf = start[hit] + lo[hit, None] * u[hit]
        if len(surf):
            dist, grad = self.robot.collision.clearance_gradient(surf)
        else:
            dist, grad = np.zeros(0), surf
        norm = np.linalg.norm(grad, axis=1)
        good = (dist > 0) & np.isfinite(norm) & (norm > 1e-12)
        obs_n = grad[good] / norm[good, None]
        points = np.concatenate([face[~hit], surf[good]])
        normals = np.concatenate([lim_n[~hit], obs_n])
        on_limits = np.concatenate([np.ones((~hit).sum(), bool), np.zeros(good.sum(), bool)])
        rates = np.concatenate([np.zeros((~hit).sum()), norm[good]])
        order = rng.permutation(len(points))
        return BoundaryPoints(points[order], normals[order], on_limits[order], rates[order])

    def obstacle_distance(self, x: np.ndarray) -> np.ndarray:
        """Workspace clearance of the whole arm (m): its FCL minimum distance to the scene and
        between its own checked link pairs, as NTFields use it; 0 in contact. [N, dof] -> [N].
        Joint limits are not obstacles here (NTFields do not encode them either)."""
        return self.robot.collision.clearance(as_points(x, self.dim)).distance

    proof_suffices = True
    """The proof checks every pair the point checks do (``collision.checked_pairs``), with a
    margin, and cannot miss a contact between two checks: with free ends, what it accepts is
    free, so certification with a proof skips the points (domains/certification.py)."""

    def prove_segments(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Which segments a[i] → b[i] ([N, dof] each, ends free) are proven collision-free by
        clearance and the arm's motion bound (robot/segment_proof.py); bool [N]."""
        a, b = as_points(a, self.dim, "segment starts"), as_points(b, self.dim, "segment ends")
        collision = self.robot.collision
        return map_rows(lambda s, e: prove_segments_free(collision, s, e).free,
                        max(1, check_chunk(collision.chunk_size) // 2), a, b)

    def why_not_free(self, q: np.ndarray) -> str | None:
        """None when q [dof] is free, else the joint outside its limits or the colliding
        links."""
        return self.robot.why_not_free(q)

    def segment_valid(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Each segment checked at points at most ``resolution`` apart (endpoints included),
        every ``segment_screen``-th first."""
        return sampled_segment_valid(self, a, b, self.resolution, self.segment_screen)


def _config_dir(meta: dict[str, Any], folder: Path | None, where: str) -> Path:
    """The folder a robot's relative file references are resolved from: ``config_dir`` (from
    ``folder`` when it is relative), else ``config_dir_absolute``; InputError naming both when
    neither holds the files."""
    config = meta["config"]
    if not isinstance(config, dict):
        raise InputError(f"{where}: field 'config' must be a table, got {config!r}")
    stored = Path(meta["config_dir"])
    candidates = [stored if stored.is_absolute() or folder is None else Path(folder) / stored,
                  Path(meta["config_dir_absolute"])]
    scene = config.get("scene", {})
    obstacles = scene.get("obstacles", []) if isinstance(scene, dict) else []
    refs = [config.get("urdf"), config.get("srdf"),
            *(o.get("file") for o in obstacles if isinstance(o, dict))]
    local = [r for r in refs if isinstance(r, str) and not r.startswith(ERD_PREFIX)
             and not Path(r).is_absolute()]
    for base in candidates:
        if all((base / r).is_file() for r in local):
            return base.resolve()
    raise InputError(f"{where}: the robot's files {local} are in neither {candidates[0]} nor "
                     f"{candidates[1]}; copy the robot config's folder beside the field as it "
                     f"was, or pass the robot config (--robot ROBOT.toml)")
