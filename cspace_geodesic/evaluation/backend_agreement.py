"""The collision backend (pinocchio + coal, ``RobotCollision``) against the independent python-fcl
reference (evaluation/fcl_reference.py) on one robot: configurations, pair distances and short
segments (experiments/trust/bench_backends.py runs it per robot and adds the speed).

- **configurations**: random configurations within the limits, in collision by
  ``in_collision`` and by FCL's broad phase + every checked self pair; every disagreement is
  explained by the pairs that decide it, both engines' distances of them and the referee;
- **distances**: every checked pair at the first configurations, coal against FCL where both
  are > 0, against the proof's margins (``DISTANCE_MARGIN``, ``CYLINDER_MARGIN``);
- **segments**: random short segments from free starts, proven free by the segment proof and
  free at points ``resolution / 2`` apart by FCL: a proven segment FCL finds colliding would
  be unsound (the count must be 0)."""

from __future__ import annotations

import numpy as np
from tqdm import tqdm

from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.evaluation.fcl_reference import (
    fcl_broadphase_in_collision,
    fcl_colliding_pairs,
    fcl_pair_distances,
    referee,
)
from cspace_geodesic.robot.segment_proof import (
    CYLINDER_MARGIN,
    DISTANCE_MARGIN,
    prove_segments_free,
)


def pair_names(col, a: int, b: int) -> list[str]:
    """The link (or obstacle) names of robot object ``a`` and object ``b`` / obstacle ``~b``."""
    return [col.links[col._owner[a]], col.links[col._owner[b]] if b >= 0
            else col.obstacles[~b].name]


def explain(domain: CSpaceDomain, q: np.ndarray, samples: int = 20_000) -> dict:
    """Why the engines disagree at q: the pairs each finds colliding, both engines' distances
    of those pairs and the referee's answer (``samples`` surface samples; 0: containment
    only)."""
    col = domain.robot.collision
    first, other = col.checked_pairs()
    coal_pairs = col.pinocchio.colliding_pairs(q).tolist()
    fcl_pairs = fcl_colliding_pairs(col, q)
    fcl_d = fcl_pair_distances(col, q)
    rows = []
    for p in sorted(set(coal_pairs) | set(fcl_pairs)):
        a, b = int(first[p]), int(other[p])
        rows.append({"pair": pair_names(col, a, b),
                     "coal_collides": p in coal_pairs, "fcl_collides": p in fcl_pairs,
                     "coal_distance": float(col.pair_distances(q[None], [0], [p])[0]),
                     "fcl_distance": float(fcl_d[p]), **referee(col, q, a, b, samples)})
    return {"q": q.tolist(), "pairs": rows}


def configurations(domain: CSpaceDomain, q: np.ndarray) -> dict:
    """Both engines on configurations q [N, dof]; the disagreements, explained (the first 20
    with sampled surfaces)."""
    col = domain.robot.collision
    new, ref = np.zeros(len(q), bool), np.zeros(len(q), bool)
    for s in tqdm(range(0, len(q), 1000), desc=f"{domain.name}: configurations", leave=False):
        new[s:s + 1000] = col.in_collision(q[s:s + 1000])
        ref[s:s + 1000] = fcl_broadphase_in_collision(col, q[s:s + 1000])
    bad = np.flatnonzero(new != ref)
    explained = [explain(domain, q[i], 20_000 if k < 20 else 0)
                 for k, i in enumerate(tqdm(bad, desc=f"{domain.name}: referee", leave=False))]
    return {
        "configs": len(q), "collision_fraction": float(ref.mean()),
        "disagreements": len(bad),
        "coal_colliding_fcl_free": int(np.sum(new & ~ref)),
        "coal_free_fcl_colliding": int(np.sum(~new & ref)),
        "disagreement_details": explained[:20],
        "disagreements_explained": sum(
            all(p["contained"] or not (p["coal_collides"] and not p["fcl_collides"])
                for p in d["pairs"]) and any(p["contained"] and p["coal_collides"]
                                             for p in d["pairs"])
            for d in explained)}


def distances(domain: CSpaceDomain, q: np.ndarray) -> dict:
    """Every checked pair's distance by both engines at configurations q [N, dof], where both
    are > 0: the largest differences and the (10 largest) beyond the proof's margins."""
    col = domain.robot.collision
    cyl = col.pair_has_cylinder()
    first, other = col.checked_pairs()
    diffs, cyl_of, where = [], [], []
    for n in tqdm(range(len(q)), desc=f"{domain.name}: distances", leave=False):
        new_d = col.pair_distances(q[n:n + 1], np.zeros(len(first), np.int64),
                                   np.arange(len(first)))
        ref_d = fcl_pair_distances(col, q[n])
        both = np.flatnonzero((new_d > 0) & (ref_d > 0))
        diffs.append(new_d[both] - ref_d[both])
        cyl_of.append(cyl[both])
        where += [(n, p, new_d[p], ref_d[p]) for p in both.tolist()]
    diff, on_cyl = np.concatenate(diffs), np.concatenate(cyl_of)
    beyond = np.flatnonzero(np.abs(diff) > np.where(on_cyl, CYLINDER_MARGIN, DISTANCE_MARGIN))
    worst = []
    for i in beyond[np.argsort(-np.abs(diff[beyond]))][:10].tolist():
        n, p, new_d, ref_d = where[i]
        a, b = int(first[p]), int(other[p])
        worst.append({"pair": pair_names(col, a, b), "coal": float(new_d), "fcl": float(ref_d),
                      **referee(col, q[n], a, b)})
    return {"distance_configs": len(q), "distance_pairs": len(diff),
            "distance_max_over": float(diff.max(initial=0.0)),
            "distance_max_under": float(-diff.min(initial=0.0)),
            "distance_p99_abs": float(np.percentile(np.abs(diff), 99)) if len(diff) else 0.0,
            "distance_beyond_margin": len(beyond), "distance_beyond_details": worst}


def segments(domain: CSpaceDomain, n_seg: int, length: float, rng: np.random.Generator
             ) -> dict:
    """``n_seg`` random segments (a free start, a random direction, length uniform in (0,
    ``length``], clipped to the limits): the proof on coal against FCL at points."""
    col = domain.robot.collision
    low, high = domain.bounds
    start = domain.sample_interior(n_seg, rng)
    u = rng.normal(size=start.shape)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    end = np.clip(start + rng.uniform(0, length, (n_seg, 1)) * u, low, high)
    proven = np.zeros(n_seg, bool)
    for s in tqdm(range(0, n_seg, 500), desc=f"{domain.name}: proofs", leave=False):
        proven[s:s + 500] = prove_segments_free(col, start[s:s + 500], end[s:s + 500]).free
    spacing = domain.resolution / 2
    fcl_free = np.zeros(n_seg, bool)
    for i in tqdm(range(n_seg), desc=f"{domain.name}: FCL points", leave=False):
        k = max(1, int(np.ceil(np.linalg.norm(end[i] - start[i]) / spacing)))
        pts = start[i] + np.linspace(0, 1, k + 1)[:, None] * (end[i] - start[i])
        fcl_free[i] = not fcl_broadphase_in_collision(col, pts).any()
    unsound = np.flatnonzero(proven & ~fcl_free)
    return {"segments": n_seg, "segment_length_max": length, "points_spacing": spacing,
            "proven": int(proven.sum()), "fcl_points_free": int(fcl_free.sum()),
            "proven_but_fcl_colliding": len(unsound),
            "points_free_proof_refused": int(np.sum(fcl_free & ~proven)),
            "unsound_details": [{"a": start[i].tolist(), "b": end[i].tolist()}
                                for i in unsound[:20]]}


def agreement(domain: CSpaceDomain, n_configs: int, n_dist: int, n_seg: int, length: float,
              rng: np.random.Generator) -> dict:
    """Configurations, distances (at the first ``n_dist`` of them) and segments, in the
    result's fields (bench_backends.json, per robot)."""
    low, high = domain.bounds
    q = rng.uniform(low, high, size=(n_configs, domain.dim))
    return {**configurations(domain, q), **distances(domain, q[:n_dist]),
            **segments(domain, n_seg, length, rng)}
