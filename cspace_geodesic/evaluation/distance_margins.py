"""How far coal's distances can be off, per shape pair the project uses, and the segment proof's
margins set from it (experiments/trust/distance_margins.py runs it; the committed measurement is
experiments/results/distance_margins.json, which tests/robot/test_distance_margins.py pins the
proof's defaults to).

The segment proof (robot/segment_proof.py) accepts a segment when the pair distances at its ends
exceed the motion bound plus twice a margin; the margin covers how much the collision library
can *overstate* a distance. This measures that overstatement, coal − true, for every pair of the
shapes the project builds (``robot/scene.coal_geometry``): box, sphere, cylinder, a convex mesh
(coal ``Convex``: the Panda's links) and a mesh that is not convex (a triangle hierarchy: the
UR5's links), each against each (15 classes). Each sample: shape sizes drawn at random (the
meshes are the robots' own files), a random rotation of the second shape and a random direction,
the second shape moved along it until coal's distance is a target drawn log-uniform in
``TARGET_RANGE`` (where the proof asks); coal's request is the project's own
(``pinocchio_scene.configure_request``). The true distance is bracketed independently
(evaluation/distance_bracket.py): overstatement ≤ coal − lower where a lower bound is known,
and ≥ coal − upper always (two non-convex meshes have only the upper bound).

The margin rule: ``margin = SAFETY × worst overstatement`` over the classes it covers (pairs
with a cylinder, and the rest), rounded up to 1, 2 or 5 × a power of ten, and never below
``FLOOR`` (the proof's own float noise).
"""

from __future__ import annotations

import math
from pathlib import Path

import coal
import numpy as np
import trimesh
from scipy.spatial.transform import Rotation
from tqdm import tqdm

from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.evaluation.distance_bracket import (
    CONVEX,
    Shape,
    convex_bracket,
    mesh_bracket,
    mesh_upper,
)
from cspace_geodesic.robot.pinocchio_scene import configure_request
from cspace_geodesic.robot.scene import coal_geometry, is_own_hull, load_mesh

KINDS = ("box", "sphere", "cylinder", "convex mesh", "mesh")
SAFETY = 10.0
"""The margin is this many times the worst overstatement measured."""
FLOOR = 1e-6
"""The least margin (m): below a micrometre the geometry itself is not defined better than the
library measures it (pinocchio's and pytorch-kinematics' link poses differ by 0.09 µm on the
Panda; mesh files hold single-precision vertices, 0.1 µm on a 1 m link)."""
TARGET_RANGE = (1e-5, 0.5)
"""coal distances the samples are placed at (m), log-uniform."""


def robot_meshes(robots: Path) -> dict[str, list[tuple[str, trimesh.Trimesh]]]:
    """The robots' own collision meshes (``robots``: the folder of the shipped robot configs):
    convex (the Panda's) and not convex (the UR5's)."""
    out: dict[str, list] = {"convex mesh": [], "mesh": []}
    for toml in ("panda.toml", "ur5.toml"):
        for s in CSpaceDomain.from_toml(robots / toml).robot.collision.shapes:
            if s.shape != "mesh":
                continue
            mesh = load_mesh(s.mesh_file, s.params, s.link)
            out["convex mesh" if is_own_hull(mesh) else "mesh"].append((s.link, mesh))
    return out


def random_shape(kind: str, meshes: dict, rng: np.random.Generator) -> Shape:
    """A shape of ``kind``: primitive sizes drawn at random, a mesh drawn from ``meshes``."""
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
    """The 4 × 4 pose of a rotation [3, 3] and a translation [3]."""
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
    """One class's figures (the result's ``classes`` entry): overstatement bounds, the worst."""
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



def worst_bound(record: dict) -> float:
    """The record's overstatement bound: coal − lower where known, else coal − upper."""
    return record["over_at_most"] if record["over_at_most"] is not None \
        else record["over_at_least"]
