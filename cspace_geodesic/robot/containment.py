"""Closed meshes that are not convex, as solids.

coal tests a closed mesh that is not convex (a triangle hierarchy, ``scene.coal_geometry``) by
its surface: a shape wholly inside it has no triangle in common with it and reads as free. (A
mesh that is its own convex hull is a coal ``Convex``, a solid; primitives are solids; a shape
wholly inside a solid overlaps it, so coal finds those.) Two closed surfaces that do not cross
are either apart or nested, so where coal finds such a pair free one point decides: the pair
overlaps exactly when a point of the other shape lies inside the mesh (trimesh's ray test).
That test runs only for the pairs that hold such a mesh, only when the other shape is no larger
in volume, and only when the other shape's extreme points all lie in the mesh's own bounding
box (one batched transform per configuration), so it costs nothing on robots and scenes without
such meshes (the Panda, MotionBenchMaker) and little where they are far apart.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

VOLUME_SLACK = 1e-9
"""m³ a shape may exceed the mesh's volume by and still be tested (rounding of the volumes)."""


@dataclass(frozen=True)
class SolidShape:
    """What the containment test needs of one collision object (its own frame)."""

    pieces: tuple[tuple[np.ndarray, float], ...]
    """Per connected piece of the solid (one for a primitive; a mesh's separate bodies each):
    its points [K, 3] — extreme points along the axes (a box's corners, a sphere's poles, a
    cylinder's rim points, a mesh piece's extreme vertices), the first one the one tested for
    being inside — and its volume (m³). Any piece wholly inside a mesh is an overlap."""
    volume: float
    """The whole solid's volume (m³)."""
    hollow_mesh: Any = None
    """The trimesh of a closed mesh that coal tests as a surface (not convex), else None."""


def solid_shape(shape: str, params: tuple[float, ...], mesh: Any = None,
                hollow: bool = False) -> SolidShape:
    """The ``SolidShape`` of a collision shape (``hollow``: a closed mesh coal tests as a
    surface)."""
    if shape == "box":
        half = np.asarray(params, dtype=np.float64) / 2
        signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
        return _one(signs * half, float(np.prod(params)))
    if shape == "sphere":
        r = params[0]
        return _one(np.concatenate([np.eye(3), -np.eye(3)]) * r, 4 / 3 * math.pi * r ** 3)
    if shape == "cylinder":
        r, h = params
        rim = np.array([[r, 0], [-r, 0], [0, r], [0, -r]], dtype=np.float64)
        points = np.concatenate([np.c_[rim, np.full(4, z)] for z in (-h / 2, h / 2)])
        return _one(points, math.pi * r * r * h)
    bodies = mesh.split(only_watertight=False) if len(mesh.faces) else []
    pieces = tuple(_mesh_piece(b) for b in bodies) or (_mesh_piece(mesh),)
    return SolidShape(pieces, sum(v for _, v in pieces), mesh if hollow else None)


def _one(points: np.ndarray, volume: float) -> SolidShape:
    return SolidShape(((points, volume),), volume)


def _mesh_piece(mesh: Any) -> tuple[np.ndarray, float]:
    """A mesh body's extreme vertices and volume (its hull's where it is not closed)."""
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    extreme = np.unique(np.concatenate([vertices.argmin(axis=0), vertices.argmax(axis=0)]))
    volume = abs(float(mesh.volume)) if mesh.is_watertight else float(mesh.convex_hull.volume)
    return vertices[extreme], volume


class Containment:
    """Which checked pairs overlap because one shape lies wholly inside a closed non-convex
    mesh of the other (see the module). Objects are indexed as pinocchio's geometry model holds
    them: the robot's objects, then the obstacles."""

    def __init__(self, shapes: list[SolidShape], first: np.ndarray, second: np.ndarray) -> None:
        """``shapes``: one per object; pair ``p`` is object ``first[p]`` against object
        ``second[p]`` (both object indices)."""
        inner, outer, pair, points = [], [], [], []
        for p, (a, b) in enumerate(zip(np.asarray(first).tolist(), np.asarray(second).tolist(),
                                       strict=True)):
            for i, o in ((a, b), (b, a)):
                if shapes[o].hollow_mesh is None:
                    continue
                for piece, volume in shapes[i].pieces:
                    if volume <= shapes[o].volume + VOLUME_SLACK:
                        inner.append(i)
                        outer.append(o)
                        pair.append(p)
                        points.append(piece)
        self.inner = np.asarray(inner, dtype=np.int64)
        self.outer = np.asarray(outer, dtype=np.int64)
        self.pair = np.asarray(pair, dtype=np.int64)
        """Candidate (inner object, outer mesh, pair) triples, [T]: one per piece of the inner
        object that could fit."""
        self.objects = np.unique(np.concatenate([self.inner, self.outer]))
        """The objects whose placements the test reads."""
        k = max((len(x) for x in points), default=1)
        self._points = np.stack([_pad(x, k) for x in points]) if points else \
            np.zeros((0, k, 3))  # [T, K, 3] in the inner object's frame
        self._lo = np.array([shapes[o].hollow_mesh.bounds[0] for o in outer]).reshape(-1, 3)
        self._hi = np.array([shapes[o].hollow_mesh.bounds[1] for o in outer]).reshape(-1, 3)
        self._meshes = [shapes[o].hollow_mesh for o in outer]
        reach = [np.linalg.norm(shapes[o].hollow_mesh.vertices, axis=1).max()
                 + np.linalg.norm(x, axis=1).max() for o, x in zip(outer, points, strict=True)]
        self._reach = np.asarray(reach, dtype=np.float64)
        """[T]: the inner object's origin is at most this far from the mesh's origin when it
        lies inside the mesh (the mesh's radius about its origin + the inner points')."""

    def __bool__(self) -> bool:
        return len(self.pair) > 0

    def contained(self, placements: np.ndarray, pairs: np.ndarray | None = None,
                  triples: np.ndarray | None = None) -> np.ndarray:
        """The pairs (indices, sorted, unique) among ``pairs`` (default: all) in which one
        shape lies inside the other's closed non-convex mesh, for object placements
        [n_objects, 4, 4] at which coal finds those pairs free; ``triples``: only these
        candidate triples can hold (e.g. those whose shape overlaps the mesh's convex hull).
        (Where coal finds a pair in contact the answer for it is meaningless and not asked
        for.)"""
        t = np.arange(len(self.pair)) if triples is None else np.asarray(triples, dtype=np.int64)
        if pairs is not None:
            t = t[np.isin(self.pair[t], pairs)]
        gap = placements[self.inner[t], :3, 3] - placements[self.outer[t], :3, 3]
        t = t[np.einsum("ti,ti->t", gap, gap) <= self._reach[t] ** 2]
        if not len(t):
            return np.zeros(0, dtype=np.int64)
        outer, inner = placements[self.outer[t]], placements[self.inner[t]]
        back = np.swapaxes(outer[:, :3, :3], 1, 2)  # world -> the mesh's frame
        rot = back @ inner[:, :3, :3]  # the inner object's frame -> the mesh's, [T, 3, 3]
        shift = (back @ (inner[:, :3, 3] - outer[:, :3, 3])[..., None])[..., 0]
        local = self._points[t] @ np.swapaxes(rot, 1, 2) + shift[:, None]  # [T, K, 3]
        boxed = ((local.min(axis=1) >= self._lo[t]) & (local.max(axis=1) <= self._hi[t])).all(-1)
        hits = [int(self.pair[s]) for s, point in zip(t[boxed].tolist(), local[boxed, 0],
                                                        strict=True)
                if self._meshes[s].contains(point[None])[0]]
        return np.unique(np.asarray(hits, dtype=np.int64))


def _pad(points: np.ndarray, k: int) -> np.ndarray:
    """points [n, 3] repeated to [k, 3] (the first point stays first)."""
    return points[np.arange(k) % len(points)]
