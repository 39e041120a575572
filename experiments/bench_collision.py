"""Collision checks and boundary samples per second for planar2, Panda and UR5.

Three implementations of the same answer, side by side in one run (interleaved rounds, median):
"batched" is ``RobotCollision.in_collision`` — one FK call for the whole batch, the FCL objects
and their geometry reused (only transforms set), and a vectorised bounding-sphere broad phase
(robot/broad_phase.py) that sends only the pairs that can touch to FCL; "FCL broadphase" is the
implementation before issue 7 (every object placed per configuration, DynamicAABBTree managers
for robot against scene, every allowed self pair tested: ``fcl_broadphase_in_collision``);
"naive" is FK one configuration at a time and every link shape against every obstacle with
``fcl.collide`` (``naive_in_collision``; both in experiments/collision_reference.py). Also
segment certification (``segment_valid``, 0.05-rad segments at 0.01 rad),
the normal accuracy (cosine to finite differences of clearance) and the share of boundary
samples on joint-limit faces. Writes experiments/results/bench_collision.json.

    OMP_NUM_THREADS=1 .venv/bin/python experiments/bench_collision.py [--configs 2000]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch
from bench_common import interleaved, machine, median
from collision_reference import fcl_broadphase_in_collision, naive_in_collision

from cspace_geodesic.core.atomic_io import write_json
from cspace_geodesic.core.provenance import capture, stamped
from cspace_geodesic.domains.cspace import CSpaceDomain

ROOT = Path(__file__).resolve().parents[1]


def rate(fn, n: int) -> float:
    start = time.perf_counter()
    fn()
    return n / (time.perf_counter() - start)


def normal_cosines(dom: CSpaceDomain, p: np.ndarray, n: np.ndarray, h: float = 1e-6):
    col = dom.robot.collision
    out = []
    for q, m in zip(p, n, strict=True):
        eye = np.eye(dom.dim) * h
        plus, minus = col.clearance(q[None] + eye), col.clearance(q[None] - eye)
        fd = (plus.distance - minus.distance) / (2 * h)
        out.append(float(fd @ m / np.linalg.norm(fd)))
    return np.array(out)


def bench(name: str, n_cfg: int, n_naive: int, n_boundary: int, n_cos: int,
          rounds: int = 3) -> dict:
    dom = CSpaceDomain.from_toml(ROOT / "robots" / f"{name}.toml")
    col = dom.robot.collision
    rng = np.random.default_rng(0)
    q = rng.uniform(dom.bounds[0], dom.bounds[1], size=(n_cfg, dom.dim))
    col.in_collision(q[:10])  # warm-up
    times = interleaved({"batched": lambda: col.in_collision(q),
                         "broadphase": lambda: fcl_broadphase_in_collision(col, q),
                         "naive": lambda: naive_in_collision(col, q[:n_naive])}, rounds)
    batched, broadphase = n_cfg / median(times["batched"]), n_cfg / median(times["broadphase"])
    naive = n_naive / median(times["naive"])
    agree = bool(np.array_equal(col.in_collision(q[:n_naive]),
                                naive_in_collision(col, q[:n_naive])))
    agree_broadphase = bool(np.array_equal(col.in_collision(q),
                                           fcl_broadphase_in_collision(col, q)))
    seg_rng = np.random.default_rng(1)  # its own draws: the boundary sample below is unchanged
    free = dom.sample_interior(n_cfg // 20, seg_rng)
    step = seg_rng.normal(size=free.shape)
    ends = free + 0.05 * step / np.linalg.norm(step, axis=1, keepdims=True)
    t0 = time.perf_counter()
    dom.segment_valid(free, ends)
    segments = len(free) / (time.perf_counter() - t0)
    clearance = rate(lambda: col.clearance(q[:n_naive]), n_naive)
    start = time.perf_counter()
    p, nrm = dom.sample_boundary(n_boundary, rng)
    boundary_rate = n_boundary / (time.perf_counter() - start)
    on_limits = dom.last_boundary_on_limits
    obs = np.flatnonzero(~on_limits)[:n_cos]
    cos = normal_cosines(dom, p[obs], nrm[obs])
    free_fraction = float(1 - col.in_collision(q).mean())
    row = {"robot": name, "dof": dom.dim, "collision_free_fraction": free_fraction,
           "checks_per_s_batched": batched, "checks_per_s_broadphase": broadphase,
           "checks_per_s_naive": naive, "speedup": batched / naive,
           "speedup_over_broadphase": batched / broadphase, "naive_agrees": agree,
           "broadphase_agrees": agree_broadphase, "segments_per_s": segments,
           "clearance_per_s": clearance,
           "boundary_samples_per_s": boundary_rate,
           "boundary_share_joint_limits": float(on_limits.mean()),
           "boundary_share_obstacles": float(1 - on_limits.mean()),
           "normal_cosine_fraction_above_0.99": float(np.mean(cos > 0.99)),
           "normal_cosine_median": float(np.median(cos)), "normal_samples": len(cos)}
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--configs", type=int, default=2000, help="configurations per robot")
    parser.add_argument("--boundary", type=int, default=300, help="boundary samples per robot")
    parser.add_argument("--out", type=Path,
                        default=ROOT / "experiments" / "results" / "bench_collision.json")
    args = parser.parse_args()
    capture()
    torch.set_num_threads(1)
    rows = [bench(name, args.configs, max(50, args.configs // 10), args.boundary, 100)
            for name in ("planar2", "panda", "ur5")]
    print(f"{'robot':8} {'batched/s':>10} {'FCL bp/s':>9} {'naive/s':>9} {'×bp':>5} "
          f"{'×naive':>6} {'segm/s':>7} {'clear/s':>8} {'bound/s':>8} {'on limits':>9} "
          f"{'cos>0.99':>8}")
    for r in rows:
        print(f"{r['robot']:8} {r['checks_per_s_batched']:10.0f} "
              f"{r['checks_per_s_broadphase']:9.0f} {r['checks_per_s_naive']:9.0f} "
              f"{r['speedup_over_broadphase']:5.1f} {r['speedup']:6.1f} "
              f"{r['segments_per_s']:7.0f} {r['clearance_per_s']:8.0f} "
              f"{r['boundary_samples_per_s']:8.1f} {100 * r['boundary_share_joint_limits']:8.1f}% "
              f"{100 * r['normal_cosine_fraction_above_0.99']:7.1f}%")
    write_json(args.out, stamped({"machine": machine(), "command": "OMP_NUM_THREADS=1 "
                                  ".venv/bin/python experiments/bench_collision.py", "args":
                                  {k: str(v) for k, v in vars(args).items()}, "results": rows},
                                 vars(args)))
    print(f"-> {args.out}")


if __name__ == "__main__":
    main()
