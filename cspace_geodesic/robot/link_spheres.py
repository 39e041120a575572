"""Conservative sphere sets for robot collision shapes, computed from the URDF's geometry.

Each collision object (box, sphere, cylinder or triangle mesh, in its own frame) gets a few
spheres whose union provably contains what FCL tests:

- a **mesh**: its triangles are cut into pieces no longer than ``piece`` (a uniform barycentric
  subdivision, which tiles each triangle exactly), each piece goes to the nearest of a few centres
  (started from k-means of the pieces or from points along the principal axis, whichever ends
  with less sphere volume), each centre moves to a near-minimal ball of its pieces. A sphere is
  convex, so holding a piece's three vertices holds the piece: every triangle lies in the union
  (FCL's mesh queries test the triangles, the surface);
- a **box** is cut into a grid of sub-boxes, each inside its circumsphere (8 corners inside ⇒
  the sub-box inside);
- a **cylinder** into slabs along its axis, each inside the sphere through its two rim circles;
- a **sphere** is itself.

``check_containment`` re-derives the pieces (triangle pieces, sub-box corners, slab rims) and
tests each against the spheres: the proof, not the construction, is what the tests trust.
Distances from these spheres bound the true distances from below (robot/sphere_checker.py).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cspace_geodesic.core.atomic_io import write_atomic
from cspace_geodesic.core.errors import InputError

MARGIN = 1e-6
"""Metres added to every radius (covers the rounding of the containment test and of FK)."""

DEFAULT_SPHERES = 8
"""Spheres per mesh object (and the most per primitive)."""


@dataclass(frozen=True)
class ShapeSpheres:
    """The spheres of one collision object, in the object's frame."""

    centers: np.ndarray
    """[S, 3] metres."""
    radii: np.ndarray
    """[S] metres (``MARGIN`` included)."""
    cut: tuple[float, ...]
    """The decomposition the spheres cover, one piece per sphere or several: box: sub-boxes
    per axis (nx, ny, nz); cylinder: (slabs,); mesh: (longest piece edge,); sphere: ()."""


def shape_spheres(shape: str, params: tuple[float, ...], mesh: Any = None,
                  count: int = DEFAULT_SPHERES) -> ShapeSpheres:
    """Spheres containing an FCL shape: box (full sizes), sphere (radius), cylinder (radius,
    length; axis z) or a trimesh (already scaled, ``mesh.vertices`` [V, 3], ``mesh.faces``
    [F, 3]); at most ``count`` spheres (a mesh gets ``count`` unless it has fewer pieces)."""
    if count < 1:
        raise InputError(f"sphere count {count}: expected >= 1")
    if shape == "sphere":
        return ShapeSpheres(np.zeros((1, 3)), np.array([float(params[0]) + MARGIN]), ())
    if shape == "box":
        cells = _box_cells(np.asarray(params, dtype=np.float64), count)
        size = np.asarray(params, dtype=np.float64)
        centers = _grid_centers(size, cells)
        radius = 0.5 * float(np.linalg.norm(size / cells)) + MARGIN
        return ShapeSpheres(centers, np.full(len(centers), radius), tuple(map(float, cells)))
    if shape == "cylinder":
        r, length = float(params[0]), float(params[1])
        n = _slab_count(r, length, count)
        z = (np.arange(n) + 0.5) * length / n - 0.5 * length
        centers = np.stack([np.zeros(n), np.zeros(n), z], axis=1)
        radius = float(np.hypot(r, 0.5 * length / n)) + MARGIN
        return ShapeSpheres(centers, np.full(n, radius), (float(n),))
    if shape != "mesh":
        raise InputError(f"shape {shape!r}: expected box, sphere, cylinder or mesh")
    verts = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    piece = _piece_length(verts, count)
    pieces = triangle_pieces(verts[faces], piece)  # [T, 3, 3]
    fits = [_fit_balls(pieces, _kmeans_centers(pieces.mean(axis=1), count)),
            _fit_balls(pieces, _axis_centers(verts, count))]
    inner = _interior_points(mesh, 4000)
    if len(inner) >= count:  # centres inside, around which the surface pieces gather
        fits.append(_fit_balls(pieces, _kmeans_centers(inner, count), iterations=0))
    volumes = [union_volume(ShapeSpheres(c, r, ()), 20_000) for c, r in fits]
    centers, radii = fits[int(np.argmin(volumes))]
    return ShapeSpheres(centers, radii + MARGIN, (piece,))


_VERSION = 2
"""Bumped when the construction changes (the cache key includes it)."""


def cached_shape_spheres(shape: str, params: tuple[float, ...], mesh: Any = None,
                         count: int = DEFAULT_SPHERES, cache_dir: Path | None = None
                         ) -> ShapeSpheres:
    """``shape_spheres``, for a mesh kept in ``cache_dir`` under a hash of its vertices, faces
    and the sphere count (primitives take microseconds and are not cached); a cached set that
    fails ``check_containment`` is rebuilt."""
    if shape != "mesh" or cache_dir is None:
        return shape_spheres(shape, params, mesh, count)
    key = hashlib.sha256()
    for part in (np.asarray(mesh.vertices, dtype=np.float64),
                 np.asarray(mesh.faces, dtype=np.int64), np.array([count, _VERSION])):
        key.update(np.ascontiguousarray(part).tobytes())
    path = Path(cache_dir) / "link_spheres" / f"{key.hexdigest()[:24]}.npz"
    if path.exists():
        try:
            with np.load(path) as z:
                got = ShapeSpheres(z["centers"], z["radii"], tuple(map(float, z["cut"])))
            if check_containment(shape, params, got, mesh):
                return got
        except (OSError, KeyError, ValueError):
            pass  # unreadable: rebuild
    out = shape_spheres(shape, params, mesh, count)
    path.parent.mkdir(parents=True, exist_ok=True)

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as f:
            np.savez(f, centers=out.centers, radii=out.radii, cut=np.asarray(out.cut))
    write_atomic(path, write)
    return out


def triangle_pieces(tri: np.ndarray, piece: float) -> np.ndarray:
    """Each triangle of ``tri`` [F, 3, 3] cut into m² pieces (m = ceil(longest edge /
    ``piece``), the uniform barycentric subdivision, which tiles the triangle), [T, 3, 3]."""
    edges = np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2).max(axis=1)
    m_of = np.maximum(1, np.ceil(edges / piece).astype(np.int64))
    out = []
    for m in np.unique(m_of):
        t = tri[m_of == m]  # [F_m, 3, 3]
        bary = _subdivision(int(m))  # [m², 3, 3]: per piece, 3 vertices as (wA, wB, wC)
        out.append(np.einsum("pvk,fkd->fpvd", bary, t).reshape(-1, 3, 3))
    return np.concatenate(out) if out else np.zeros((0, 3, 3))


def check_containment(shape: str, params: tuple[float, ...], spheres: ShapeSpheres,
                      mesh: Any = None, tolerance: float = 1e-9) -> bool:
    """Whether the spheres contain the shape (see the module): every piece of ``spheres.cut``
    (mesh triangle pieces, sub-boxes, cylinder slabs) lies in one sphere, to ``tolerance``
    metres. The cut tiles the shape whatever its parameters; the spheres are tested here, not
    trusted from their construction."""
    c, r = spheres.centers, spheres.radii + tolerance
    if shape == "sphere":
        return bool(np.any(np.linalg.norm(c, axis=1) + float(params[0]) <= r))
    if shape == "box":
        size = np.asarray(params, dtype=np.float64)
        cells = np.asarray(spheres.cut, dtype=np.int64)
        half = 0.5 * size / cells
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1)
                            for sz in (-1, 1)]) * half  # [8, 3]
        pts = _grid_centers(size, cells)[:, None, :] + corners  # [C, 8, 3]
        return _each_in_one(pts, c, r)
    if shape == "cylinder":
        rad, length = float(params[0]), float(params[1])
        n = int(spheres.cut[0])
        z = np.linspace(-0.5 * length, 0.5 * length, n + 1)
        # farthest point of a rim circle (radius rad, height z) from a centre c
        far = [np.hypot(np.hypot(c[:, 0], c[:, 1]) + rad, np.stack([z[i], z[i + 1]])[:, None]
                        - c[None, :, 2]).max(axis=0) for i in range(n)]  # n × [S]
        return bool(all(np.any(f <= r) for f in far))
    verts = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    return _each_in_one(triangle_pieces(verts[faces], spheres.cut[0]), c, r)


def shape_volume(shape: str, params: tuple[float, ...], mesh: Any = None) -> float:
    """The shape's volume, m³ (a mesh: enclosed volume if watertight, else its convex hull's)."""
    if shape == "box":
        return float(np.prod(params))
    if shape == "sphere":
        return 4.0 / 3.0 * np.pi * params[0] ** 3
    if shape == "cylinder":
        return float(np.pi * params[0] ** 2 * params[1])
    return float(abs(mesh.volume) if mesh.is_watertight else mesh.convex_hull.volume)


def union_volume(spheres: ShapeSpheres, samples: int = 200_000, seed: int = 0) -> float:
    """Monte Carlo estimate (fixed seed) of the volume of the union of the spheres, m³."""
    c, r = spheres.centers, spheres.radii
    low, high = (c - r[:, None]).min(axis=0), (c + r[:, None]).max(axis=0)
    pts = np.random.default_rng(seed).uniform(low, high, size=(samples, 3))
    inside = np.zeros(samples, dtype=bool)
    for ck, rk in zip(c, r, strict=True):
        inside |= ((pts - ck) ** 2).sum(axis=1) <= rk * rk
    return float(inside.mean() * np.prod(high - low))


# --- construction details --------------------------------------------------------------------
def _each_in_one(pts: np.ndarray, c: np.ndarray, r: np.ndarray, chunk: int = 4096) -> bool:
    """Whether every point group pts[g] ([G, V, 3]) lies inside one common sphere."""
    for s in range(0, len(pts), chunk):
        p = pts[s:s + chunk]
        far = np.linalg.norm(p[:, :, None, :] - c[None, None], axis=3).max(axis=1)  # [g, S]
        if not np.all((far <= r).any(axis=1)):
            return False
    return True


def _piece_length(verts: np.ndarray, count: int) -> float:
    """Longest piece edge of a mesh's triangles: a fraction of its bounding box diagonal."""
    diag = float(np.linalg.norm(verts.max(axis=0) - verts.min(axis=0)))
    return max(diag, 1e-9) / (4.0 * count ** (1.0 / 3.0))


def _subdivision(m: int) -> np.ndarray:
    """Barycentric weights of the m² pieces of a triangle cut m times per edge, [m², 3, 3]."""
    pieces = []
    for i in range(m):
        for j in range(m - i):
            pieces.append([(i, j), (i + 1, j), (i, j + 1)])
            if i + j <= m - 2:
                pieces.append([(i + 1, j), (i, j + 1), (i + 1, j + 1)])
    ij = np.asarray(pieces, dtype=np.float64) / m  # [m², 3, 2]: weights of B and C
    return np.concatenate([1.0 - ij.sum(axis=2, keepdims=True), ij], axis=2)


def _kmeans_centers(x: np.ndarray, k: int, iterations: int = 30) -> np.ndarray:
    """k-means centres [k', 3] of points x [N, 3] (farthest-point start: deterministic)."""
    k = min(k, len(x))
    centers = [x[np.argmin(x.sum(axis=1))]]
    dist = np.linalg.norm(x - centers[0], axis=1)
    for _ in range(k - 1):
        centers.append(x[np.argmax(dist)])
        dist = np.minimum(dist, np.linalg.norm(x - centers[-1], axis=1))
    c = np.array(centers)
    for _ in range(iterations):
        label = np.argmin(((x[:, None, :] - c[None]) ** 2).sum(axis=2), axis=1)
        new = np.array([x[label == j].mean(axis=0) if np.any(label == j) else c[j]
                        for j in range(k)])
        if np.allclose(new, c):
            break
        c = new
    return c


def _interior_points(mesh: Any, n: int, seed: int = 0) -> np.ndarray:
    """Points inside a watertight mesh (uniform in its box, kept when inside; fixed seed),
    [n', 3]; none for a mesh that is not watertight."""
    if not getattr(mesh, "is_watertight", False):
        return np.zeros((0, 3))
    low, high = mesh.bounds
    pts = np.random.default_rng(seed).uniform(low, high, size=(n, 3))
    return pts[mesh.contains(pts)]


def _axis_centers(verts: np.ndarray, k: int) -> np.ndarray:
    """k points evenly along the principal axis of the vertices, [k, 3]."""
    mean = verts.mean(axis=0)
    axis = np.linalg.svd(verts - mean, full_matrices=False)[2][0]
    t = (verts - mean) @ axis
    return mean + np.linspace(t.min(), t.max(), 2 * k + 1)[1::2, None] * axis


def _fit_balls(pieces: np.ndarray, centers: np.ndarray, iterations: int = 4
               ) -> tuple[np.ndarray, np.ndarray]:
    """Balls around pieces [T, 3, 3] from start centres [k, 3]: each piece goes to the centre
    nearest its farthest vertex, each centre moves to a near-minimal ball of its pieces; the
    radii [k'] are measured exactly at the end (empty balls dropped)."""
    c = centers
    for _ in range(iterations):
        far = np.linalg.norm(pieces[:, :, None, :] - c[None, None], axis=3).max(axis=1)
        label = np.argmin(far, axis=1)
        c = np.array([_ball_center(pieces[label == j].reshape(-1, 3))
                      for j in np.unique(label)])
    far = np.linalg.norm(pieces[:, :, None, :] - c[None, None], axis=3).max(axis=1)
    label = np.argmin(far, axis=1)
    used = np.unique(label)
    radii = np.array([far[label == j, j].max() for j in used])
    return c[used], radii


def _ball_center(pts: np.ndarray, iterations: int = 100) -> np.ndarray:
    """Centre of a near-minimal ball around pts [N, 3] (Bădoiu–Clarkson: step toward the
    farthest point by 1/(t+1)); the radius is then measured exactly, so any centre is safe."""
    c = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    best, best_r = c, np.linalg.norm(pts - c, axis=1).max()
    for t in range(1, iterations + 1):
        far = pts[np.argmax(((pts - c) ** 2).sum(axis=1))]
        c = c + (far - c) / (t + 1)
        r = np.linalg.norm(pts - c, axis=1).max()
        if r < best_r:
            best, best_r = c, r
    return best


def _box_cells(size: np.ndarray, count: int) -> np.ndarray:
    """Grid cells per axis [3], product ≤ count: about one per shortest side of length (near
    cubes), the longest axis given up first when there are too many."""
    n = np.maximum(1, np.ceil(size / max(float(size.min()), 1e-12) - 1e-9)).astype(np.int64)
    while n.prod() > count:
        n[np.argmax(n)] -= 1
    return n


def _grid_centers(size: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """Centres of the sub-boxes of a box of ``size`` [3] centred at 0, cut in ``cells``, [C, 3]."""
    axes = [(np.arange(n) + 0.5) * s / n - 0.5 * s for s, n in zip(size, cells, strict=True)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def _slab_count(radius: float, length: float, count: int) -> int:
    """Slabs of a cylinder: about one per radius of length, at most ``count``."""
    return int(min(count, max(1, np.ceil(length / max(radius, 1e-12)))))
