"""The per-configuration backend (pinocchio + coal) against the checker before it (python-fcl on
pytorch-kinematics poses: experiments/collision_reference.py): agreement, then speed.

Per robot (planar2, ur5, panda, and panda_mbm on three MotionBenchMaker scenes, imported from
``../shared/mbm`` as ``cspace-geodesic import-moveit`` imports them):

- **configurations**: ``--configs`` random configurations within the limits (seed 0), in
  collision by ``RobotCollision.in_collision`` and by FCL's broad phase + every checked self pair
  (``fcl_broadphase_in_collision``); every disagreement is listed with the pair that decides it
  and both engines' distances of that pair;
- **distances**: every checked pair at ``--distance-configs`` of them, coal (``pair_distances``)
  against FCL, where both are > 0: the largest differences against the proof's margins
  (``segment_proof.DISTANCE_MARGIN``, ``CYLINDER_MARGIN``);
- **segments**: ``--segments`` random short segments (a free start, a random direction, length
  uniform in (0, ``--segment-length``] rad, clipped to the limits): proven free by the segment
  proof on the new backend, and free at points ``resolution / 2`` apart by FCL. A proven
  segment that FCL finds colliding would be unsound (the count must be 0); a segment free at
  FCL's points that the proof refuses is the proof's caution (counted);
- **speed** (the variants taking turns, ``--rounds`` rounds, medians): one state check
  (``in_collision`` of one configuration) against FCL's broad phase on one configuration, the
  same per state in a batch of 1000, one pair distance (coal against FCL, the mean over every
  pair of one configuration), and the proof of one short free segment.

    OMP_NUM_THREADS=1 .venv/bin/python experiments/bench_backends.py [--configs 100000]
        [--segments 20000] [--robots planar2 ur5 panda bookshelf_small-0001 box-0003 cage-0004]

Writes experiments/results/bench_backends.json and .md.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import fcl
import numpy as np
from bench_common import interleaved, machine, md_table, median, save_results
from collision_reference import (
    fcl_broadphase_in_collision,
    fcl_pair_distances,
    placed,
    referee,
)
from tqdm import tqdm

from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.robot.moveit_import import import_moveit
from cspace_geodesic.robot.segment_proof import (
    CYLINDER_MARGIN,
    DISTANCE_MARGIN,
    prove_segments_free,
)

ROOT = Path(__file__).resolve().parents[1]
MBM = ROOT.parent / "shared" / "mbm" / "panda"
OUT = ROOT / "experiments" / "results" / "bench_backends.json"
ROBOTS = ("planar2", "ur5", "panda", "bookshelf_small-0001", "box-0003", "cage-0004")


def robot_toml(name: str, work: Path) -> Path:
    """A shipped robot config, or an MBM problem ``SCENARIO-000K`` imported into ``work``."""
    own = ROOT / "robots" / f"{name}.toml"
    if own.is_file():
        return own
    scenario, k = name.rsplit("-", 1)
    folder = MBM / f"{scenario}_panda"
    out = work / f"{name}.toml"
    print(import_moveit(folder / f"scene{k}.yaml", folder / f"request{k}.yaml",
                        ROOT / "robots" / "panda_mbm.toml", out))
    return out


def explain(domain: CSpaceDomain, q: np.ndarray, samples: int = 20_000) -> dict:
    """Why the engines disagree at q: the pairs each finds colliding, both engines' distances
    of those pairs and the referee's answer (``samples`` surface samples; 0: containment
    only)."""
    col = domain.robot.collision
    first, other = col.checked_pairs()
    coal_pairs = col.pinocchio.colliding_pairs(q).tolist()
    g = placed(col, q)
    req = fcl.CollisionRequest()
    fcl_pairs = [p for p, (a, b) in enumerate(zip(first.tolist(), other.tolist(), strict=True))
                 if fcl.collide(g.robot[a][1], g.robot[b][1] if b >= 0 else g.scene[~b][1], req,
                                fcl.CollisionResult())]
    fcl_d = fcl_pair_distances(col, q)
    rows = []
    for p in sorted(set(coal_pairs) | set(fcl_pairs)):
        a, b = int(first[p]), int(other[p])
        rows.append({"pair": [col.links[col._owner[a]],
                              col.links[col._owner[b]] if b >= 0 else col.obstacles[~b].name],
                     "coal_collides": p in coal_pairs, "fcl_collides": p in fcl_pairs,
                     "coal_distance": float(col.pair_distances(q[None], [0], [p])[0]),
                     "fcl_distance": float(fcl_d[p]), **referee(col, q, a, b, samples)})
    return {"q": q.tolist(), "pairs": rows}


def agreement(domain: CSpaceDomain, n_configs: int, n_dist: int, n_seg: int, length: float,
              rng: np.random.Generator) -> dict:
    col = domain.robot.collision
    low, high = domain.bounds
    q = rng.uniform(low, high, size=(n_configs, domain.dim))
    new, ref = np.zeros(n_configs, bool), np.zeros(n_configs, bool)
    for s in tqdm(range(0, n_configs, 1000), desc=f"{domain.name}: configurations", leave=False):
        new[s:s + 1000] = col.in_collision(q[s:s + 1000])
        ref[s:s + 1000] = fcl_broadphase_in_collision(col, q[s:s + 1000])
    bad = np.flatnonzero(new != ref)
    explained = [explain(domain, q[i], 20_000 if k < 20 else 0)
                 for k, i in enumerate(tqdm(bad, desc=f"{domain.name}: referee", leave=False))]
    # distances of every checked pair
    cyl = col.pair_has_cylinder()
    first, other = col.checked_pairs()
    diffs, cyl_of, where = [], [], []
    for n in tqdm(range(n_dist), desc=f"{domain.name}: distances", leave=False):
        new_d = col.pair_distances(q[n:n + 1], np.zeros(len(first), np.int64),
                                   np.arange(len(first)))
        ref_d = fcl_pair_distances(col, q[n])
        both = np.flatnonzero((new_d > 0) & (ref_d > 0))
        diffs.append(new_d[both] - ref_d[both])
        cyl_of.append(cyl[both])
        where += [(n, p, new_d[p], ref_d[p]) for p in both.tolist()]
    diff, on_cyl = np.concatenate(diffs), np.concatenate(cyl_of)
    allowed = np.where(on_cyl, CYLINDER_MARGIN, DISTANCE_MARGIN)
    beyond = np.flatnonzero(np.abs(diff) > allowed)
    worst = []
    for i in beyond[np.argsort(-np.abs(diff[beyond]))][:10].tolist():
        n, p, new_d, ref_d = where[i]
        a, b = int(first[p]), int(other[p])
        worst.append({"pair": [col.links[col._owner[a]], col.links[col._owner[b]] if b >= 0
                               else col.obstacles[~b].name],
                      "coal": float(new_d), "fcl": float(ref_d), **referee(col, q[n], a, b)})
    # short segments: the proof on the new backend against FCL at points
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
    return {
        "configs": n_configs, "collision_fraction": float(ref.mean()),
        "disagreements": len(bad),
        "coal_colliding_fcl_free": int(np.sum(new & ~ref)),
        "coal_free_fcl_colliding": int(np.sum(~new & ref)),
        "disagreement_details": explained[:20],
        "disagreements_explained": sum(
            all(p["contained"] or not (p["coal_collides"] and not p["fcl_collides"])
                for p in d["pairs"]) and any(p["contained"] and p["coal_collides"]
                                             for p in d["pairs"])
            for d in explained),
        "distance_configs": n_dist, "distance_pairs": len(diff),
        "distance_max_over": float(diff.max(initial=0.0)),
        "distance_max_under": float(-diff.min(initial=0.0)),
        "distance_p99_abs": float(np.percentile(np.abs(diff), 99)) if len(diff) else 0.0,
        "distance_beyond_margin": len(beyond), "distance_beyond_details": worst,
        "segments": n_seg, "segment_length_max": length, "points_spacing": spacing,
        "proven": int(proven.sum()), "fcl_points_free": int(fcl_free.sum()),
        "proven_but_fcl_colliding": len(unsound),
        "points_free_proof_refused": int(np.sum(fcl_free & ~proven)),
        "unsound_details": [{"a": start[i].tolist(), "b": end[i].tolist()} for i in unsound[:20]],
    }


def speed(domain: CSpaceDomain, rounds: int, rng: np.random.Generator) -> dict:
    col = domain.robot.collision
    low, high = domain.bounds
    q = rng.uniform(low, high, size=(1000, domain.dim))
    one = q[:1]
    k = iter(range(10**9))

    def single_new() -> None:
        i = next(k) % 1000
        col.in_collision(q[i:i + 1])

    def single_ref() -> None:
        i = next(k) % 1000
        fcl_broadphase_in_collision(col, q[i:i + 1])

    t = interleaved({"new": lambda: [single_new() for _ in range(50)],
                     "fcl": lambda: [single_ref() for _ in range(50)]}, rounds)
    state_new, state_ref = median(t["new"]) / 50, median(t["fcl"]) / 50
    t = interleaved({"new": lambda: col.in_collision(q),
                     "fcl": lambda: fcl_broadphase_in_collision(col, q)}, max(3, rounds // 3))
    batch_new, batch_ref = median(t["new"]) / len(q), median(t["fcl"]) / len(q)
    first, other = col.checked_pairs()
    zeros, every = np.zeros(len(first), np.int64), np.arange(len(first))
    t = interleaved({"new": lambda: col.pair_distances(one, zeros, every),
                     "fcl": lambda: fcl_pair_distances(col, one[0])}, rounds)
    dist_new, dist_ref = (median(t["new"]) / max(1, len(first)),
                          median(t["fcl"]) / max(1, len(first)))
    a = domain.sample_interior(200, rng)
    u = rng.normal(size=a.shape)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    b = np.clip(a + 0.1 * u, low, high)
    free = domain.segment_valid(a, b)
    a, b = a[free], b[free]
    t0 = time.process_time()
    for i in range(len(a)):
        prove_segments_free(col, a[i:i + 1], b[i:i + 1])
    proof = (time.process_time() - t0) / max(1, len(a))
    return {"state_new_us": 1e6 * state_new, "state_fcl_us": 1e6 * state_ref,
            "batch_new_us": 1e6 * batch_new, "batch_fcl_us": 1e6 * batch_ref,
            "pair_distance_new_us": 1e6 * dist_new, "pair_distance_fcl_us": 1e6 * dist_ref,
            "proof_short_segment_ms": 1e3 * proof, "proof_segments": len(a),
            "pairs": len(first)}


def markdown(r: dict) -> str:
    rows = r["robots"]
    agree = md_table(
        ["robot", "pairs", "configs (colliding)", "disagree: coal only / FCL only",
         "of them, a shape inside the other",
         "distance pairs", "coal − FCL: max over / under (m)", "beyond margin",
         "segments proven / FCL-free", "proven but FCL colliding", "FCL-free, proof refused"],
        [[k, v["speed"]["pairs"], f"{v['configs']} ({100 * v['collision_fraction']:.1f}%)",
          f"{v['coal_colliding_fcl_free']} / {v['coal_free_fcl_colliding']}",
          v["disagreements_explained"],
          v["distance_pairs"], f"{v['distance_max_over']:.2e} / {v['distance_max_under']:.2e}",
          v["distance_beyond_margin"], f"{v['proven']} / {v['fcl_points_free']}",
          v["proven_but_fcl_colliding"], v["points_free_proof_refused"]]
         for k, v in rows.items()])
    fast = md_table(
        ["robot", "state check: coal / FCL (µs)", "ratio", "in a batch of 1000 (µs/state)",
         "ratio", "pair distance (µs)", "ratio", "proof of a 0.1 rad segment (ms)"],
        [[k, f"{s['state_new_us']:.1f} / {s['state_fcl_us']:.1f}",
          f"{s['state_fcl_us'] / s['state_new_us']:.1f}x",
          f"{s['batch_new_us']:.1f} / {s['batch_fcl_us']:.1f}",
          f"{s['batch_fcl_us'] / s['batch_new_us']:.1f}x",
          f"{s['pair_distance_new_us']:.1f} / {s['pair_distance_fcl_us']:.1f}",
          f"{s['pair_distance_fcl_us'] / max(s['pair_distance_new_us'], 1e-9):.1f}x",
          f"{s['proof_short_segment_ms']:.2f}"]
         for k, v in rows.items() for s in [v["speed"]]])
    details = []
    for k, v in rows.items():
        for d in v["disagreement_details"][:10]:
            pairs = "; ".join(
                f"{p['pair'][0]}–{p['pair'][1]}: coal {'hit' if p['coal_collides'] else 'free'}, "
                f"FCL {'hit' if p['fcl_collides'] else 'free'} ({p['fcl_distance']:.2e} m), "
                f"{'one inside the other' if p['contained'] else 'neither inside the other'}, "
                f"sampled surfaces {p['sampled_distance']:.2e} m" for p in d["pairs"])
            details.append(f"- {k}: {pairs}")
    worst = [f"- {k}: {w['pair'][0]}–{w['pair'][1]}: coal {w['coal']:.4e}, FCL {w['fcl']:.4e}, "
             f"sampled surfaces {w['sampled_distance']:.4e} m"
             f"{', one inside the other' if w['contained'] else ''}"
             for k, v in rows.items() for w in v["distance_beyond_details"]]
    return "\n\n".join([
        "# The per-configuration backend (pinocchio + coal) against python-fcl",
        f"`{r['command']}` (seed {r['args']['seed']}; machine: {r['machine']['cpu']}, "
        f"{r['machine']['cores']} cores)",
        "## Agreement", agree,
        "Distances: every checked pair at the first configurations, where both engines are > 0; "
        f"the margins are the proof's ({1e6 * DISTANCE_MARGIN:g} µm, {1e6 * CYLINDER_MARGIN:g} "
        "µm with a cylinder: experiments/distance_margins.py). Segments: proven by the "
        "proof on coal, checked by FCL at points half the resolution apart.",
        "Disagreements (the first 10 per robot; all in the JSON):",
        "\n".join(details) or "none",
        "Pair distances beyond the margin (the 10 largest per robot; sampled surfaces: the least "
        "distance between 20 000 samples of each surface, an upper bound of the true one):",
        "\n".join(worst) or "none",
        "## Speed (medians of interleaved rounds; the proof in process time)", fast])


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--robots", nargs="+", default=list(ROBOTS))
    p.add_argument("--configs", type=int, default=100_000)
    p.add_argument("--distance-configs", type=int, default=500)
    p.add_argument("--segments", type=int, default=20_000)
    p.add_argument("--segment-length", type=float, default=0.1)
    p.add_argument("--rounds", type=int, default=15)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=OUT)
    args = p.parse_args(argv)
    result = {"args": {k: str(v) if isinstance(v, Path) else v for k, v in vars(args).items()},
              "command": "OMP_NUM_THREADS=1 .venv/bin/python experiments/bench_backends.py "
                         + " ".join(sys.argv[1:] if argv is None else argv),
              "machine": machine(), "robots": {}}
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.robots:
            domain = CSpaceDomain.from_toml(robot_toml(name, Path(tmp)))
            rng = np.random.default_rng(args.seed)
            row = agreement(domain, args.configs, args.distance_configs, args.segments,
                            args.segment_length, rng)
            row["speed"] = speed(domain, args.rounds, rng)
            result["robots"][name] = row
            print(name, {k: v for k, v in row.items() if not k.endswith("details")}, flush=True)
    save_results(args.out, result, markdown(result))


if __name__ == "__main__":
    main()
