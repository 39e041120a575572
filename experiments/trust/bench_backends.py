"""The collision backend (pinocchio + coal) against the independent python-fcl reference
(cspace_geodesic/evaluation/fcl_reference.py): agreement (evaluation/backend_agreement.py:
``--configs`` configurations, pair distances at ``--distance-configs`` of them, ``--segments``
short segments proven by the segment proof and checked by FCL at points), then speed (the
variants taking turns, ``--rounds`` rounds, medians): one state check, the same per state in a
batch of 1000, one pair distance, the proof of one short free segment. Robots: planar2, ur5,
panda and panda_mbm on three MotionBenchMaker scenes (``../shared/mbm``, imported as
``cspace-geodesic import-moveit`` imports them).

    OMP_NUM_THREADS=1 .venv/bin/python experiments/trust/bench_backends.py [--configs 100000]
        [--segments 20000] [--robots planar2 ur5 panda bookshelf_small-0001 box-0003 cage-0004]

Writes experiments/results/bench_backends.json and .md.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from cspace_geodesic.domains.cspace import CSpaceDomain  # noqa: E402
from cspace_geodesic.evaluation.backend_agreement import agreement  # noqa: E402
from cspace_geodesic.evaluation.bench_report import (
    interleaved,
    machine,
    md_table,
    median,
    save_results,
)
from cspace_geodesic.evaluation.fcl_reference import (  # noqa: E402
    fcl_broadphase_in_collision,
    fcl_pair_distances,
)
from cspace_geodesic.robot.moveit_import import import_moveit  # noqa: E402
from cspace_geodesic.robot.segment_proof import (  # noqa: E402
    CYLINDER_MARGIN,
    DISTANCE_MARGIN,
    prove_segments_free,
)

ROOT = Path(__file__).resolve().parents[2]
MBM = ROOT.parent / "shared" / "mbm" / "panda"
ROBOTS = ("planar2", "ur5", "panda", "bookshelf_small-0001", "box-0003", "cage-0004")


def robot_toml(name: str, work: Path) -> Path:
    """A shipped robot config, or an MBM problem ``SCENARIO-000K`` imported into ``work``."""
    if (ROOT / "robots" / f"{name}.toml").is_file():
        return ROOT / "robots" / f"{name}.toml"
    scenario, k = name.rsplit("-", 1)
    folder = MBM / f"{scenario}_panda"
    print(import_moveit(folder / f"scene{k}.yaml", folder / f"request{k}.yaml",
                        ROOT / "robots" / "panda_mbm.toml", work / f"{name}.toml"))
    return work / f"{name}.toml"


def speed(domain: CSpaceDomain, rounds: int, rng: np.random.Generator) -> dict:
    col = domain.robot.collision
    low, high = domain.bounds
    q = rng.uniform(low, high, size=(1000, domain.dim))
    k = iter(range(10**9))

    def states(check) -> None:
        for _ in range(50):
            i = next(k) % 1000
            check(col, q[i:i + 1])

    t = interleaved({"new": lambda: states(type(col).in_collision),
                     "fcl": lambda: states(fcl_broadphase_in_collision)}, rounds)
    state = {v: median(t[v]) / 50 for v in t}
    t = interleaved({"new": lambda: col.in_collision(q),
                     "fcl": lambda: fcl_broadphase_in_collision(col, q)}, max(3, rounds // 3))
    batch = {v: median(t[v]) / len(q) for v in t}
    first, _ = col.checked_pairs()
    zeros, every = np.zeros(len(first), np.int64), np.arange(len(first))
    t = interleaved({"new": lambda: col.pair_distances(q[:1], zeros, every),
                     "fcl": lambda: fcl_pair_distances(col, q[0])}, rounds)
    dist = {v: median(t[v]) / max(1, len(first)) for v in t}
    a = domain.sample_interior(200, rng)
    u = rng.normal(size=a.shape)
    b = np.clip(a + 0.1 * u / np.linalg.norm(u, axis=1, keepdims=True), low, high)
    free = domain.segment_valid(a, b)
    a, b = a[free], b[free]
    t0 = time.process_time()
    for i in range(len(a)):
        prove_segments_free(col, a[i:i + 1], b[i:i + 1])
    proof = (time.process_time() - t0) / max(1, len(a))
    return {"state_new_us": 1e6 * state["new"], "state_fcl_us": 1e6 * state["fcl"],
            "batch_new_us": 1e6 * batch["new"], "batch_fcl_us": 1e6 * batch["fcl"],
            "pair_distance_new_us": 1e6 * dist["new"], "pair_distance_fcl_us": 1e6 * dist["fcl"],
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
    pair = lambda s, key: (f"{s[key + '_new_us']:.1f} / {s[key + '_fcl_us']:.1f}",  # noqa: E731
                           f"{s[key + '_fcl_us'] / max(s[key + '_new_us'], 1e-9):.1f}x")
    fast = md_table(
        ["robot", "state check: coal / FCL (µs)", "ratio", "in a batch of 1000 (µs/state)",
         "ratio", "pair distance (µs)", "ratio", "proof of a 0.1 rad segment (ms)"],
        [[k, *pair(s, "state"), *pair(s, "batch"), *pair(s, "pair_distance"),
          f"{s['proof_short_segment_ms']:.2f}"] for k, v in rows.items() for s in [v["speed"]]])
    details = [f"- {k}: " + "; ".join(
        f"{p['pair'][0]}–{p['pair'][1]}: coal {'hit' if p['coal_collides'] else 'free'}, "
        f"FCL {'hit' if p['fcl_collides'] else 'free'} ({p['fcl_distance']:.2e} m), "
        f"{'one inside the other' if p['contained'] else 'neither inside the other'}, "
        f"sampled surfaces {p['sampled_distance']:.2e} m" for p in d["pairs"])
        for k, v in rows.items() for d in v["disagreement_details"][:10]]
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
        "µm with a cylinder: experiments/trust/distance_margins.py). Segments: proven by the "
        "proof on coal, checked by FCL at points half the resolution apart.",
        "Disagreements (the first 10 per robot; all in the JSON):", "\n".join(details) or "none",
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
    p.add_argument("--out", type=Path, default=ROOT / "experiments/results/bench_backends.json")
    args = p.parse_args(argv)
    result = {"args": {k: str(v) if isinstance(v, Path) else v for k, v in vars(args).items()},
              "command": "OMP_NUM_THREADS=1 .venv/bin/python experiments/trust/bench_backends.py "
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
