"""How far coal's distances can be off, per shape pair the project uses, and the proof's margins
set from it.

The segment proof (robot/segment_proof.py) accepts a segment when the pair distances at its ends
exceed the motion bound plus twice a margin; the margin covers how much the collision library
can *overstate* a distance. This measures that overstatement, coal − true, for every pair of the
shapes the project builds (``robot/scene.coal_geometry``): box, sphere, cylinder, a convex mesh
(coal ``Convex``: the Panda's links) and a mesh that is not convex (a triangle hierarchy: the
UR5's links), each against each (15 classes). Each sample: shape sizes drawn at random (the
meshes are the robots' own files), a random rotation of the second shape and a random direction,
the second shape moved along it until coal's distance is a target drawn log-uniform in
[1e-5, 0.5] m (where the proof asks); coal's request is the project's own
(``pinocchio_scene.configure_request``). The true distance comes from an independent
computation:

- **both convex** (box, sphere, cylinder, convex mesh): a rigorous bracket [lower, upper]. The
  upper bound is the distance of a feasible pair of points (SciPy SLSQP on the two solids, each
  given by its own inequalities: the box's faces, the sphere's and the cylinder's exact curved
  surfaces, the hull's facets; the points are checked to lie in the solids); the lower bound is
  the gap between the two shapes' support functions along the direction that pair gives
  (separating-plane duality; exact support functions for every primitive and the hull's
  vertices). Overstatement ≤ coal − lower.
- **a non-convex mesh against a convex shape**: the upper bound from alternating exact
  projections (trimesh's closest point on the mesh, closed forms on primitives) started at the
  16 closest pairs of dense surface samples of both shapes; the lower bound, rigorous, the least
  over the mesh's triangles of a separating-plane gap (``mesh_bracket``: per triangle along the
  direction between its nearest points, SLSQP, polished).
- **two non-convex meshes**: the upper bound only; coal − upper is then a lower bound of the
  overstatement (coal's mesh distances are exact triangle distances; this checks them).

The margin rule: ``margin = SAFETY × worst overstatement`` over the classes it covers (pairs
with a cylinder, and the rest), rounded up to 1, 2 or 5 × a power of ten, and never below
``FLOOR`` (the proof's own float noise). ``tests/robot/test_distance_margins.py`` pins the
proof's defaults to this file and re-measures a few samples per class live.

    OMP_NUM_THREADS=1 .venv/bin/python experiments/distance_margins.py [--samples 200]
        [--seed 0]

Writes experiments/results/distance_margins.{json,md} and distance_margins.png.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import coal
import numpy as np
import trimesh
from bench_common import save_results
from scipy.optimize import minimize
from scipy.spatial import ConvexHull, cKDTree
from scipy.spatial.transform import Rotation
from tqdm import tqdm

from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.robot.pinocchio_scene import configure_request
from cspace_geodesic.robot.scene import coal_geometry, is_own_hull, load_mesh

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "experiments" / "results" / "distance_margins.json"
KINDS = ("box", "sphere", "cylinder", "convex mesh", "mesh")
CONVEX = {"box", "sphere", "cylinder", "convex mesh"}
SAFETY = 10.0
"""The margin is this many times the worst overstatement measured."""
FLOOR = 1e-6
"""The least margin (m): below a micrometre the geometry itself is not defined better than the
library measures it (pinocchio's and pytorch-kinematics' link poses differ by 0.09 µm on the
Panda; mesh files hold single-precision vertices, 0.1 µm on a 1 m link)."""
TARGET_RANGE = (1e-5, 0.5)
"""coal distances the samples are placed at (m), log-uniform."""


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


def robot_meshes() -> dict[str, list[tuple[str, trimesh.Trimesh]]]:
    """The robots' own collision meshes: convex (the Panda's) and not convex (the UR5's)."""
    out: dict[str, list] = {"convex mesh": [], "mesh": []}
    for toml in ("robots/panda.toml", "robots/ur5.toml"):
        for s in CSpaceDomain.from_toml(ROOT / toml).robot.collision.shapes:
            if s.shape != "mesh":
                continue
            mesh = load_mesh(s.mesh_file, s.params, s.link)
            out["convex mesh" if is_own_hull(mesh) else "mesh"].append((s.link, mesh))
    return out


def random_shape(kind: str, meshes: dict, rng: np.random.Generator) -> Shape:
    if kind == "box":
        params = tuple(rng.uniform(0.02, 0.3, 3))
    elif kind == "sphere":
        params = (rng.uniform(0.01, 0.15),)
    elif kind == "cylinder":
        params = (rng.uniform(0.01, 0.15), rng.uniform(0.02, 0.4))
    else:
        name, mesh = meshes[kind][rng.integers(len(meshes[kind]))]
        return Shape(kind, (), mesh, coal_geometry("mesh", (), mesh), name)
    return Shape(kind, params, None, coal_geometry(kind, params), kind)


def coal_distance(a: Shape, ta: np.ndarray, b: Shape, tb: np.ndarray) -> float:
    """coal's distance of the two shapes at poses ta, tb [4, 4], asked as the project asks."""
    request, result = coal.DistanceRequest(), coal.DistanceResult()
    configure_request(request)
    return coal.distance(a.geometry, coal.Transform3s(ta[:3, :3], ta[:3, 3]), b.geometry,
                         coal.Transform3s(tb[:3, :3], tb[:3, 3]), request, result)


def pose(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3], t[:3, 3] = rotation, translation
    return t


def place(a: Shape, b: Shape, rotation: np.ndarray, direction: np.ndarray, target: float
          ) -> np.ndarray | None:
    """The pose of b [4, 4] along ``direction`` from a's origin at which coal's distance is
    ``target`` (bisection), or None where the ray never gets that close."""
    lo, hi = 0.0, a.radius + b.radius + 2 * target + 0.01
    if coal_distance(a, np.eye(4), b, pose(rotation, hi * direction)) < target:
        return None
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if coal_distance(a, np.eye(4), b, pose(rotation, mid * direction)) < target:
            lo = mid
        else:
            hi = mid
    return pose(rotation, hi * direction)


# -- the independent computation: convex solids ---------------------------------------------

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


# -- the independent computation: a mesh that is not convex ---------------------------------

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


# -- the measurement ------------------------------------------------------------------------

def measure(kind_a: str, kind_b: str, samples: int, meshes: dict, rng: np.random.Generator,
            progress: bool = True) -> list[dict]:
    """``samples`` placed pairs of the two kinds: coal's distance, the reference's bracket
    (lower None where only an upper bound is known) and the overstatement bounds."""
    out = []
    bar = tqdm(total=samples, desc=f"{kind_a}–{kind_b}", leave=False, disable=not progress)
    while len(out) < samples:
        a, b = random_shape(kind_a, meshes, rng), random_shape(kind_b, meshes, rng)
        rotation = Rotation.random(random_state=rng).as_matrix()
        direction = rng.standard_normal(3)
        direction /= np.linalg.norm(direction)
        target = float(np.exp(rng.uniform(*np.log(TARGET_RANGE))))
        tb = place(a, b, rotation, direction, target)
        if tb is None:
            continue
        ta = np.eye(4)
        d = coal_distance(a, ta, b, tb)
        if kind_a in CONVEX and kind_b in CONVEX:
            lower, upper = convex_bracket(a, ta, b, tb)
        else:
            lower, upper = None, mesh_upper(a, ta, b, tb, rng)
            if kind_a != kind_b:  # the mesh is b (KINDS puts it last)
                lower, upper = mesh_bracket(b, tb, a, ta, upper)
        out.append({"a": a.name, "b": b.name, "coal": d, "lower": lower, "upper": upper,
                    "over_at_least": d - upper,
                    "over_at_most": None if lower is None else d - lower})
        bar.update()
    bar.close()
    return out


def summarise(records: list[dict]) -> dict:
    least = np.array([r["over_at_least"] for r in records])
    most = [r["over_at_most"] for r in records if r["over_at_most"] is not None]
    width = [r["upper"] - r["lower"] for r in records if r["lower"] is not None]
    return {"samples": len(records), "over_at_least_max": float(least.max()),
            "over_at_least_median": float(np.median(least)),
            "under_max": float(-least.min()),
            "over_at_most_max": float(max(most)) if most else None,
            "over_at_most_median": float(np.median(most)) if most else None,
            "bracket_width_max": float(max(width)) if width else None,
            "worst": float(max(most)) if most else float(least.max())}


def nice_ceiling(x: float) -> float:
    """The least of 1, 2, 5 × 10^k that is >= x."""
    k = math.floor(math.log10(x))
    for m in (1, 2, 5, 10):
        value = float(f"{m}e{k}")  # the decimal value itself (5 * 10 ** -6 is not 5e-6)
        if value >= x * (1 - 1e-12):
            return value
    raise AssertionError(x)


def margin_rule(worst: float) -> float:
    """The margin the proof needs for a worst overstatement ``worst`` (m)."""
    return max(FLOOR, nice_ceiling(max(SAFETY * worst, 1e-300)))


def margins(classes: dict[str, dict]) -> dict:
    """The two margins of the proof, from the classes they cover."""
    cyl = [c["worst"] for k, c in classes.items() if "cylinder" in k]
    rest = [c["worst"] for k, c in classes.items() if "cylinder" not in k]
    return {"margin": margin_rule(max(rest)), "cylinder_margin": margin_rule(max(cyl)),
            "worst": max(rest), "worst_cylinder": max(cyl), "safety": SAFETY, "floor": FLOOR}


def markdown(r: dict) -> str:
    def um(x: float | None) -> str:
        return "–" if x is None else f"{1e6 * x:.3g}"

    rows = [f"| {k} | {c['samples']} | {um(c['over_at_most_max'])} | "
            f"{um(c['over_at_least_max'])} | {um(c['over_at_least_median'])} | "
            f"{um(c['under_max'])} | {um(c['bracket_width_max'])} |"
            for k, c in r["classes"].items()]
    m = r["margins"]
    return "\n".join([
        "# coal's distance error per shape pair, and the proof's margins", "",
        f"Re-run: `{r['command']}` (seed {r['seed']}; coal {r['coal']}).", "",
        "Overstatement = coal − true distance (what the proof's margin must cover). Every "
        "pair but mesh–mesh has a rigorous bracket [lower, upper] of the true distance (a "
        "non-convex mesh triangle by triangle), so the overstatement is at most coal − lower; "
        "mesh–mesh has only an upper bound, so coal − upper is a lower bound of it. "
        "\"Understated\" is upper − coal: where it is large, the upper bound (dense samples and "
        "projections) is loose, not coal — the lower bound is within nanometres of coal there. "
        "In micrometres:", "",
        "| pair | samples | overstated at most (max) | overstated at least (max) | at least "
        "(median) | understated (max) | bracket width (max) |",
        "|---" * 7 + "|", *rows, "",
        f"Margins (rule: {m['safety']:g} × the worst overstatement, rounded up to 1/2/5 × 10^k, "
        f"at least {1e6 * m['floor']:g} µm): pairs with a cylinder — worst "
        f"{um(m['worst_cylinder'])} µm → **{1e6 * m['cylinder_margin']:g} µm**; the rest — "
        f"worst {um(m['worst'])} µm → **{1e6 * m['margin']:g} µm**.", ""])


def worst_bound(record: dict) -> float:
    """The record's overstatement bound: coal − lower where known, else coal − upper."""
    return record["over_at_most"] if record["over_at_most"] is not None \
        else record["over_at_least"]


def figure(path: Path, classes: dict, records: dict, margin: dict) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 4.5))
    names = list(classes)
    data = [[max(abs(worst_bound(x)), 1e-13) for x in records[k]] for k in names]
    ax.boxplot(data, whis=(0, 100))
    ax.set_yscale("log")
    ax.set_xticks(range(1, len(names) + 1), names, rotation=60, ha="right", fontsize=7)
    for key, color in (("margin", "tab:green"), ("cylinder_margin", "tab:orange")):
        ax.axhline(margin[key], color=color, ls="--", label=f"{key} (rule)")
    ax.set_ylabel("|overstatement bound| (m)")
    ax.set_title("coal distance error per shape pair (convex: coal − lower; mesh: coal − upper)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--samples", type=int, default=200, help="placed pairs per class")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=OUT)
    args = p.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    meshes = robot_meshes()
    records = {f"{ka}–{kb}": measure(ka, kb, args.samples, meshes, rng)
               for i, ka in enumerate(KINDS) for kb in KINDS[i:]}
    classes = {k: summarise(v) for k, v in records.items()}
    command = ("OMP_NUM_THREADS=1 .venv/bin/python experiments/distance_margins.py "
               + " ".join(sys.argv[1:] if argv is None else argv)).strip()
    result = {"command": command, "seed": args.seed, "coal": coal.__version__,
              "args": {"samples": args.samples, "seed": args.seed}, "classes": classes,
              "margins": margins(classes),
              "worst_records": {k: sorted(v, key=worst_bound)[-5:] for k, v in records.items()}}
    save_results(args.out, result, markdown(result))
    figure(args.out.with_suffix(".png"), classes, records, result["margins"])


if __name__ == "__main__":
    main()
