"""A vectorised broad phase for whole batches of configurations: bounding spheres and boxes.

Every robot collision shape gets a bounding sphere (in its own frame), every obstacle a
bounding box (in its own frame). For a batch of object poses [N, M, 4, 4] the sphere–sphere
(self pairs) and sphere–box (robot against scene) tests run in numpy for all N configurations
at once; only the pairs whose bounds overlap go to FCL's exact narrow phase. The bounds contain
their shapes (plus ``MARGIN``), so a skipped pair cannot collide: the answer is FCL's.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

MARGIN = 1e-6
"""Metres added to every bound (guards the tests against rounding)."""


def bounding_sphere(shape: str, params: tuple[float, ...], mesh: Any = None
                    ) -> tuple[np.ndarray, float]:
    """Centre [3] (shape frame) and radius of a sphere containing an FCL shape: box (full
    sizes), sphere (radius), cylinder (radius, length; axis z) or a trimesh (already scaled)."""
    if shape == "box":
        return np.zeros(3), 0.5 * float(np.linalg.norm(params))
    if shape == "sphere":
        return np.zeros(3), float(params[0])
    if shape == "cylinder":
        return np.zeros(3), float(np.hypot(params[0], 0.5 * params[1]))
    verts = np.asarray(mesh.vertices, dtype=np.float64)
    center = 0.5 * (verts.min(axis=0) + verts.max(axis=0))
    return center, float(np.linalg.norm(verts - center, axis=1).max())


def bounding_box(shape: str, params: tuple[float, ...], mesh: Any = None
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Centre [3] and half extents [3] (shape frame) of a box containing an FCL shape."""
    if shape == "box":
        return np.zeros(3), 0.5 * np.asarray(params, dtype=np.float64)
    if shape == "sphere":
        return np.zeros(3), np.full(3, float(params[0]))
    if shape == "cylinder":
        return np.zeros(3), np.array([params[0], params[0], 0.5 * params[1]], dtype=np.float64)
    verts = np.asarray(mesh.vertices, dtype=np.float64)
    low, high = verts.min(axis=0), verts.max(axis=0)
    return 0.5 * (low + high), 0.5 * (high - low)


@dataclass(frozen=True)
class Candidates:
    """Pairs whose bounds overlap, per configuration."""

    scene: np.ndarray
    """bool [N, K, O]: moving object k (of ``SphereFilter.moving``) against obstacle o."""
    self_pairs: np.ndarray
    """bool [N, P]: self pair p (of ``SphereFilter.pairs``)."""

    def any(self) -> np.ndarray:
        """bool [N]: some pair of this configuration needs the narrow phase."""
        return self.scene.any(axis=(1, 2)) | self.self_pairs.any(axis=1)


class SphereFilter:
    """Bounding spheres of the robot's objects against each other and the obstacles' boxes."""

    def __init__(self, centers: np.ndarray, radii: np.ndarray, moving: np.ndarray,
                 pairs: np.ndarray, box_poses: np.ndarray, box_centers: np.ndarray,
                 box_halves: np.ndarray) -> None:
        """centers [M, 3] and radii [M] per robot object (object frame); moving: indices [K]
        of the objects checked against the scene; pairs [P, 2] object index pairs checked
        for self-collision; per obstacle its world pose [O, 4, 4], box centre [O, 3] and
        half extents [O, 3] (obstacle frame)."""
        self.centers = np.asarray(centers, dtype=np.float64).reshape(-1, 3)
        self.radii = np.asarray(radii, dtype=np.float64) + MARGIN
        self.moving = np.asarray(moving, dtype=np.int64)
        self.pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
        poses = np.asarray(box_poses, dtype=np.float64).reshape(-1, 4, 4)
        rot, origin = poses[:, :3, :3], poses[:, :3, 3]
        centers_o = np.asarray(box_centers, dtype=np.float64).reshape(-1, 3)
        # a world point p in box o's frame, minus the box centre: p @ R_o − (t_o @ R_o + c_o),
        # for every box at once as one product with the rotations side by side [3, 3·O]
        self._box_rot = np.concatenate(list(rot), axis=1) if len(rot) else np.zeros((3, 0))
        self._box_offset = np.einsum("oj,oji->oi", origin, rot) + centers_o
        self._box_halves = np.asarray(box_halves, dtype=np.float64).reshape(-1, 3) + MARGIN

    def world_centers(self, poses: np.ndarray) -> np.ndarray:
        """Sphere centres in the world, [N, M, 3], from object poses [N, M, 4, 4]."""
        return np.einsum("nmij,mj->nmi", poses[..., :3, :3], self.centers) + poses[..., :3, 3]

    def gaps(self, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Lower bounds of the distance (m, negative when the bounds overlap) of every self
        pair, [N, P], and of every moving object to every obstacle, [N, K, O], from object
        poses [N, M, 4, 4]: the gap between the bounding spheres, and between a sphere and a
        box."""
        c = self.world_centers(poses)
        n = len(poses)
        i, j = self.pairs[:, 0], self.pairs[:, 1]
        diff = c[:, i] - c[:, j]  # lengths by einsum: norm over a trailing axis of 3 is slow
        self_gap = np.sqrt(np.einsum("npi,npi->np", diff, diff)) - self.radii[i] - self.radii[j]
        n_box, k = len(self._box_offset), len(self.moving)
        if not (n_box and k):
            return self_gap, np.zeros((n, k, n_box))
        local = (c[:, self.moving].reshape(-1, 3) @ self._box_rot).reshape(n, k, n_box, 3) \
            - self._box_offset
        excess = np.maximum(np.abs(local) - self._box_halves, 0.0)
        return self_gap, (np.sqrt(np.einsum("nkoi,nkoi->nko", excess, excess))
                          - self.radii[self.moving][None, :, None])

    def candidates(self, poses: np.ndarray, chunk: int = 1024) -> Candidates:
        """The pairs of each configuration whose bounds overlap; poses [N, M, 4, 4]
        (``chunk`` configurations at a time, so the temporaries stay in cache)."""
        if len(poses) > chunk:
            parts = [self.candidates(poses[s:s + chunk], chunk)
                     for s in range(0, len(poses), chunk)]
            return Candidates(np.concatenate([p.scene for p in parts]),
                              np.concatenate([p.self_pairs for p in parts]))
        c = self.world_centers(poses)
        n = len(poses)
        if len(self.pairs):
            i, j = self.pairs[:, 0], self.pairs[:, 1]
            diff = c[:, i] - c[:, j]
            reach = self.radii[i] + self.radii[j]
            self_pairs = np.einsum("npi,npi->np", diff, diff) <= reach ** 2
        else:
            self_pairs = np.zeros((n, 0), dtype=bool)
        n_box, k = len(self._box_offset), len(self.moving)
        if n_box and k:
            cm = c[:, self.moving].reshape(-1, 3)  # [N·K, 3]
            local = (cm @ self._box_rot).reshape(n, k, n_box, 3) - self._box_offset
            excess = np.maximum(np.abs(local) - self._box_halves, 0.0)
            gap2 = np.einsum("nkoi,nkoi->nko", excess, excess)
            scene = gap2 <= self.radii[self.moving][None, :, None] ** 2
        else:
            scene = np.zeros((n, k, n_box), dtype=bool)
        return Candidates(scene, self_pairs)
