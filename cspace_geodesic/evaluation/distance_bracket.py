"""An independent bracket [lower, upper] of the true distance between two collision shapes (box,
sphere, cylinder, a convex mesh, a mesh that is not convex), for measuring how far coal's
distances can be off (evaluation/distance_margins.py):

- **both convex**: rigorous. The upper bound is the distance of a feasible pair of points
  (SciPy SLSQP on the two solids, each given by its own inequalities: the box's faces, the
  sphere's and the cylinder's exact curved surfaces, the hull's facets; the points are checked
  to lie in the solids); the lower bound is the gap between the two shapes' support functions
  along the direction that pair gives (separating-plane duality; exact support functions for
  every primitive and the hull's vertices).
- **a non-convex mesh against a convex shape**: the upper bound from alternating exact
  projections (trimesh's closest point on the mesh, closed forms on primitives) started at the
  16 closest pairs of dense surface samples of both shapes (``mesh_upper``); the lower bound,
  rigorous, the least over the mesh's triangles of a separating-plane gap (``mesh_bracket``).
- **two non-convex meshes**: the upper bound only (``mesh_upper``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import coal
import numpy as np
import trimesh
from scipy.optimize import minimize
from scipy.spatial import ConvexHull, cKDTree

CONVEX = {"box", "sphere", "cylinder", "convex mesh"}
"""The shape kinds that are convex solids."""


@dataclass
class Shape:
    """One collision shape in its own frame: kind, parameters, the trimesh of a mesh, its coal
    geometry, and what the independent computation needs (hull facets and vertices)."""

    kind: str
    params: tuple[float, ...]
    mesh: trimesh.Trimesh | None
    geometry: coal.CollisionGeometry
    name: str

    def __post_init__(self) -> None:
        self.vertices = None if self.mesh is None else np.asarray(self.mesh.vertices)
        self.facets = None if self.kind != "convex mesh" else ConvexHull(self.vertices).equations
        self.radius = (np.linalg.norm(self.vertices, axis=1).max() if self.vertices is not None
                       else {"box": lambda p: 0.5 * np.linalg.norm(p),
                             "sphere": lambda p: p[0],
                             "cylinder": lambda p: math.hypot(p[0], p[1] / 2)}[self.kind](
                           self.params))




# -- convex solids -------------------------------------------------------------------------

def inside(shape: Shape, t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """The solid's inequalities g(x) >= 0 at a world point x [3] (shape at pose t)."""
    local = t[:3, :3].T @ (x - t[:3, 3])
    if shape.kind == "box":
        half = np.asarray(shape.params) / 2
        return np.concatenate([half - local, half + local])
    if shape.kind == "sphere":
        return np.array([shape.params[0] ** 2 - local @ local])
    if shape.kind == "cylinder":
        r, h = shape.params
        return np.array([r * r - local[0] ** 2 - local[1] ** 2, h / 2 - local[2], h / 2 + local[2]])
    return -(shape.facets[:, :3] @ local + shape.facets[:, 3])


def support(shape: Shape, t: np.ndarray, n: np.ndarray) -> float:
    """max over the solid of n·x (shape at pose t, n [3] a unit vector), exact."""
    return float(supports(shape, t, n[None])[0])


def convex_bracket(a: Shape, ta: np.ndarray, b: Shape, tb: np.ndarray) -> tuple[float, float]:
    """[lower, upper] of the true distance of two convex solids (see the module docstring)."""
    mm = 1000.0  # solved in millimetres, where distances of 1e-5..5e-2 m are well scaled
    x0 = mm * np.concatenate([ta[:3, 3], tb[:3, 3]])
    res = minimize(lambda z: float((z[:3] - z[3:]) @ (z[:3] - z[3:])), x0,
                   jac=lambda z: 2 * np.concatenate([z[:3] - z[3:], z[3:] - z[:3]]),
                   constraints=[{"type": "ineq", "fun": lambda z: mm * inside(a, ta, z[:3] / mm)},
                                {"type": "ineq", "fun": lambda z: mm * inside(b, tb, z[3:] / mm)}],
                   method="SLSQP", options={"ftol": 1e-15, "maxiter": 1000})
    candidates = [alternating_pair(a, ta, b, tb)]
    p, q = project_into(a, ta, res.x[:3] / mm), project_into(b, tb, res.x[3:] / mm)
    if p is not None and q is not None:
        candidates.append((p, q))
    p, q = min(candidates, key=lambda c: float(np.linalg.norm(c[0] - c[1])))
    upper = float(np.linalg.norm(p - q))

    def gap(v: np.ndarray) -> float:  # the support gap along v, a lower bound for every v
        n = v / np.linalg.norm(v)
        return -support(b, tb, -n) - support(a, ta, n)

    dual = minimize(lambda v: -gap(v), (q - p) / upper, method="Nelder-Mead",
                    options={"xatol": 1e-13, "fatol": 1e-16, "maxiter": 2000})
    lower = max(0.0, gap((q - p) / upper), gap(dual.x))
    return lower, upper


def alternating_pair(a: Shape, ta: np.ndarray, b: Shape, tb: np.ndarray, rounds: int = 300
                     ) -> tuple[np.ndarray, np.ndarray]:
    """A pair of points of the two surfaces from alternating exact projections started at a's
    centre (for two disjoint convex solids they converge to the nearest pair): the fallback
    where the solver's point is not in its solid."""
    p = ta[:3, 3][None]
    for _ in range(rounds):
        q = closest_on(b, tb, p)
        p = closest_on(a, ta, q)
    return p[0], closest_on(b, tb, p)[0]


def project_into(shape: Shape, t: np.ndarray, x: np.ndarray) -> np.ndarray | None:
    """x moved toward the solid's centre (by at most 1e-6 of its distance to it) until every
    inequality holds, so that the upper bound is a distance between points of the two solids;
    None where that does not suffice."""
    local_centre = np.zeros(3) if shape.vertices is None else shape.vertices.mean(0)
    centre = t[:3, :3] @ local_centre + t[:3, 3]
    for eps in (0.0, *10.0 ** np.arange(-14, -5)):
        y = centre + (x - centre) * (1 - eps)
        if inside(shape, t, y).min() >= 0:
            return y
    return None  # the solver did not converge into the solid


# -- a mesh that is not convex -------------------------------------------------------------

def closest_on(shape: Shape, t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """The closest points of the shape's surface (at pose t) to points x [K, 3] outside it."""
    local = (x - t[:3, 3]) @ t[:3, :3]
    if shape.kind == "box":
        half = np.asarray(shape.params) / 2
        near = np.clip(local, -half, half)
    elif shape.kind == "sphere":
        near = local * (shape.params[0] / np.linalg.norm(local, axis=1, keepdims=True))
    elif shape.kind == "cylinder":
        r, h = shape.params
        radial = np.linalg.norm(local[:, :2], axis=1, keepdims=True)
        near = np.concatenate([local[:, :2] * np.minimum(1, r / np.maximum(radial, 1e-300)),
                               np.clip(local[:, 2:], -h / 2, h / 2)], axis=1)
    else:
        near = trimesh.proximity.closest_point(shape.mesh, local)[0]
    return near @ t[:3, :3].T + t[:3, 3]


def surface_samples(shape: Shape, t: np.ndarray, n: int, rng: np.random.Generator
                    ) -> np.ndarray:
    """Points of the shape's surface at pose t [n (+ vertices), 3]."""
    if shape.mesh is not None:
        pts = np.concatenate([shape.vertices,
                              trimesh.sample.sample_surface(shape.mesh, n, seed=rng)[0]])
    else:
        outer = {"box": lambda: trimesh.creation.box(extents=shape.params),
                 "sphere": lambda: trimesh.creation.icosphere(4, radius=shape.params[0]),
                 "cylinder": lambda: trimesh.creation.cylinder(*shape.params, sections=64)}
        pts = trimesh.sample.sample_surface(outer[shape.kind](), n, seed=rng)[0]
        pts = closest_on(shape, np.eye(4), pts * 1.01)  # onto the exact surface
    return pts @ t[:3, :3].T + t[:3, 3]


def mesh_upper(a: Shape, ta: np.ndarray, b: Shape, tb: np.ndarray, rng: np.random.Generator,
               samples: int = 20_000, starts: int = 16, rounds: int = 200) -> float:
    """An upper bound of the distance between the surfaces: alternating exact projections from
    the ``starts`` closest pairs of dense surface samples of both shapes."""
    pa, pb = surface_samples(a, ta, samples, rng), surface_samples(b, tb, samples, rng)
    gap, _ = cKDTree(pb).query(pa)
    p = pa[np.argsort(gap)[:starts]]
    q = closest_on(b, tb, p)
    best = float(np.linalg.norm(p - q, axis=1).min())
    for _ in range(rounds):
        p = closest_on(a, ta, q)
        q = closest_on(b, tb, p)
        best = min(best, float(np.linalg.norm(p - q, axis=1).min()))
    return best


def supports(shape: Shape, t: np.ndarray, n: np.ndarray) -> np.ndarray:
    """``support`` for many unit vectors n [K, 3] -> [K]."""
    local = n @ t[:3, :3]
    top = n @ t[:3, 3]
    if shape.kind == "box":
        return top + np.abs(local) @ (np.asarray(shape.params) / 2)
    if shape.kind == "sphere":
        return top + shape.params[0]
    if shape.kind == "cylinder":
        r, h = shape.params
        return top + r * np.linalg.norm(local[:, :2], axis=1) + h / 2 * np.abs(local[:, 2])
    return (local @ shape.vertices.T).max(axis=1) + top


def triangle_direction(tri: np.ndarray, other: Shape, to: np.ndarray) -> np.ndarray:
    """The direction from a convex solid to a triangle [3, 3] (world) between their nearest
    points, by SciPy SLSQP on the triangle's barycentric coordinates and the solid's
    inequalities (in millimetres), as ``convex_bracket`` does for two solids."""
    mm = 1000.0

    def point(z: np.ndarray) -> np.ndarray:  # z: barycentric w1, w2, then the solid's point
        return tri[0] + z[0] * (tri[1] - tri[0]) + z[1] * (tri[2] - tri[0])

    def objective(z: np.ndarray) -> float:
        gap = mm * point(z) - z[2:]
        return float(gap @ gap)

    x0 = np.concatenate([[1 / 3, 1 / 3], mm * to[:3, 3]])
    res = minimize(objective, x0, method="SLSQP", options={"ftol": 1e-15, "maxiter": 1000},
                   constraints=[{"type": "ineq", "fun": lambda z: np.array(
                                    [z[0], z[1], 1 - z[0] - z[1]])},
                                {"type": "ineq", "fun": lambda z: mm * inside(other, to,
                                                                               z[2:] / mm)}])
    v = point(res.x) - res.x[2:] / mm
    return v / max(float(np.linalg.norm(v)), 1e-300)


def mesh_bracket(mesh: Shape, tm: np.ndarray, other: Shape, to: np.ndarray, upper: float,
                 rounds: int = 50, polish: int = 400) -> tuple[float, float]:
    """[lower, upper] of the distance between a (non-convex) mesh's surface and a convex solid,
    given an upper bound ``upper``. The lower bound is rigorous: the least over the mesh's
    triangles of a separating-plane gap. Each triangle's gap is taken along the direction from
    the solid's closest point to its centroid; for the triangles that might be nearer than
    ``upper``, along the direction between their nearest points (alternating projections,
    ``rounds``); the least gaps are then polished (the direction maximising the gap,
    Nelder-Mead), smallest first, until the least gap is a polished one (or ``polish``
    triangles were polished: the bound is then looser, never wrong). The upper bound is the
    least of ``upper`` and the distances of the projected pairs (points of both surfaces)."""
    tri = mesh.mesh.triangles @ tm[:3, :3].T + tm[:3, 3]  # [T, 3, 3] world
    centroid = tri.mean(axis=1)
    n = centroid - closest_on(other, to, centroid)
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    gap = np.einsum("tvk,tk->tv", tri, n).min(axis=1) - supports(other, to, n)
    # the triangles that might be nearer than ``upper``: their directions from alternating
    # exact projections (triangle <-> solid), which converge to the pair's nearest points
    near = np.flatnonzero(gap < upper)
    x = centroid[near]
    for _ in range(rounds):
        y = closest_on(other, to, x)
        x = trimesh.triangles.closest_point(tri[near], y)
    m = x - closest_on(other, to, x)
    m /= np.maximum(np.linalg.norm(m, axis=1, keepdims=True), 1e-300)
    gap[near] = np.maximum(gap[near], np.einsum("tvk,tk->tv", tri[near], m).min(axis=1)
                           - supports(other, to, m))
    pairs = float(np.linalg.norm(x - closest_on(other, to, x), axis=1).min(initial=np.inf))
    n[near] = m
    polished = np.zeros(len(tri), dtype=bool)
    for _ in range(polish):
        k = int(np.argmin(gap))
        if polished[k] or gap[k] >= upper:
            break
        def g(v: np.ndarray, k: int = k) -> float:
            u = v / np.linalg.norm(v)
            return float((tri[k] @ u).min() - support(other, to, u))
        start = triangle_direction(tri[k], other, to)
        res = minimize(lambda v: -g(v), start, method="Nelder-Mead",
                       options={"xatol": 1e-13, "fatol": 1e-16, "maxiter": 2000})
        gap[k] = max(gap[k], g(start), g(res.x))
        polished[k] = True
    return max(0.0, float(gap.min())), min(upper, pairs)

