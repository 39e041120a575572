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

``--two-level`` measures instead the covering spheres of issue 16 (robot/link_spheres.py,
robot/sphere_checker.py) against the certification before them (``two_level=False``: one
bounding sphere per object, then FCL), on the same configurations and segments, for planar2,
ur5, panda and a MotionBenchMaker scene (bookshelf_small 0001, imported into runs/mbm/): the
spheres per robot (count, volume against the shapes', containment check), checks/s, proof
segments/s, points-check segments/s and certified segments/s (the old certification also
checked the points before the proof; today's checks the ends and the proof,
``proof_suffices``), and agreement with FCL over random configurations and
configurations near obstacles (perturbed boundary samples) and over segments near obstacles.
Writes experiments/results/bench_collision_two_level.json and .md.

    OMP_NUM_THREADS=1 .venv/bin/python experiments/bench_collision.py --two-level
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch
from bench_common import interleaved, machine, md_table, median, old_certification, save_results
from collision_reference import fcl_broadphase_in_collision, naive_in_collision

from cspace_geodesic.core.atomic_io import write_json
from cspace_geodesic.core.provenance import capture, stamped
from cspace_geodesic.domains.certification import certify_segments
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.robot.link_spheres import shape_volume, union_volume
from cspace_geodesic.robot.scene import load_mesh
from cspace_geodesic.robot.segment_proof import prove_segments_free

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


MBM_SCENE = Path("/work/shared/mbm/panda/bookshelf_small_panda")
"""The MotionBenchMaker problem of the two-level table (scene and request 0001)."""


def mbm_toml() -> Path:
    """runs/mbm/bookshelf_small_0001.toml, imported with ``import-moveit`` when missing."""
    out = ROOT / "runs" / "mbm" / "bookshelf_small_0001.toml"
    if not out.exists():
        from cspace_geodesic.cli.app import main as cli
        cli(["import-moveit", str(MBM_SCENE / "scene0001.yaml"), "--request",
             str(MBM_SCENE / "request0001.yaml"), "--robot",
             str(ROOT / "robots" / "panda_mbm.toml"), "--out", str(out)])
    return out


def sphere_report(dom: CSpaceDomain) -> dict:
    """Covering spheres of a robot: count, their union's volume against the shapes' (Monte
    Carlo, seed 0), the containment check (run at load; repeated here, with the cached spheres
    equal to freshly built ones) and the time to build them without the cache."""
    from cspace_geodesic.robot.link_spheres import DEFAULT_SPHERES, check_containment, shape_spheres
    col, model = dom.robot.collision, dom.robot.model
    union = geometry = build = 0.0
    contained = True
    for s, sp in zip(model.shapes, col.object_spheres, strict=True):
        mesh = load_mesh(s.mesh_file, s.params, s.link) if s.shape == "mesh" else None
        t0 = time.perf_counter()
        again = shape_spheres(s.shape, s.params, mesh, DEFAULT_SPHERES)  # uncached
        build += time.perf_counter() - t0
        contained &= np.array_equal(again.radii, sp.radii)  # the cache holds the same spheres
        union += union_volume(sp, 100_000)
        geometry += shape_volume(s.shape, s.params, mesh)
        contained &= check_containment(s.shape, s.params, sp, mesh)
    return {"objects": len(col.object_spheres),
            "spheres": int(sum(len(sp.radii) for sp in col.object_spheres)),
            "volume_ratio": union / geometry, "contained": bool(contained),
            "build_seconds_uncached": build}


def near_obstacles(dom: CSpaceDomain, n: int, rng: np.random.Generator,
                   sigma: float = 0.02) -> np.ndarray:
    """n configurations within a few ``sigma`` (rad) of obstacle boundary samples, [n, dof]."""
    base = np.zeros((0, dom.dim))
    while len(base) < max(1, n // 100):
        p, _ = dom.sample_boundary(max(1, n // 100), rng)
        base = np.concatenate([base, p[~dom.last_boundary_on_limits]])
    q = np.repeat(base, int(np.ceil(n / len(base))), axis=0)[:n]
    return np.clip(q + rng.normal(scale=sigma, size=q.shape), dom.bounds[0], dom.bounds[1])


def with_old(dom, fn):
    """``fn`` run with the checks before issue 16 (``old_certification``: no covering spheres;
    for a certification, the points before the proof)."""
    def run():
        with old_certification(dom):
            return fn()
    return run


def two_level_row(toml: Path, n_cfg: int, n_seg: int, n_time: int, rounds: int) -> dict:
    """Old (bounding spheres, FCL) against new (+ covering spheres) on one robot's scene."""
    dom = CSpaceDomain.from_toml(toml)
    col = dom.robot.collision
    t0 = time.perf_counter()
    CSpaceDomain.from_toml(toml)  # spheres from the cache
    load_s = time.perf_counter() - t0
    rng = np.random.default_rng(0)
    uniform = rng.uniform(dom.bounds[0], dom.bounds[1], size=(n_cfg // 2, dom.dim))
    near = near_obstacles(dom, n_cfg - len(uniform), rng)
    q = np.concatenate([uniform, near])
    new = col.in_collision(q)
    old = with_old(dom, lambda: col.in_collision(q))()
    fcl_ref = fcl_broadphase_in_collision(col, q)  # every object placed, no sphere at all
    decided = ~col.candidates(col.object_poses(near[:n_time])).any()
    times = interleaved({
        "old_uniform": with_old(dom, lambda: col.in_collision(uniform[:n_time])),
        "new_uniform": lambda: col.in_collision(uniform[:n_time]),
        "old_near": with_old(dom, lambda: col.in_collision(near[:n_time])),
        "new_near": lambda: col.in_collision(near[:n_time])}, rounds)
    # segments near obstacles: free starts, 0.05-0.15 rad in a random direction
    start = near[~new[len(uniform):]][:n_seg]
    step = rng.normal(size=start.shape)
    step *= rng.uniform(0.05, 0.15, size=(len(start), 1)) / np.linalg.norm(step, axis=1,
                                                                          keepdims=True)
    end = np.clip(start + step, dom.bounds[0], dom.bounds[1])
    proof_new = prove_segments_free(col, start, end)
    proof_old = with_old(dom, lambda: prove_segments_free(col, start, end))()
    fast = dom.prove_segments_fast(start, end)  # the spheres alone, no FCL
    fast_refused = int(np.sum(~certify_segments(dom, start[fast], end[fast], subdivision=4)))
    certified_new = certify_segments(dom, start, end, subdivision=4, prove=True)
    certified_old = with_old(dom, lambda: certify_segments(
        dom, start, end, subdivision=4, prove=True))()
    t = np.linspace(0, 1, 10)[1:-1]  # FCL at 8 inner points of every segment proven free
    ok = np.flatnonzero(proof_new.free)
    inner = (start[ok, None] + t[:, None] * (end - start)[ok, None]).reshape(-1, dom.dim)
    inner_hit = fcl_broadphase_in_collision(col, inner).reshape(len(ok), -1).any(axis=1)
    s, e = start[:n_time // 10], end[:n_time // 10]
    seg_times = interleaved({
        "old_proof": with_old(dom, lambda: prove_segments_free(col, s, e)),
        "new_proof": lambda: prove_segments_free(col, s, e),
        "old_points": with_old(dom, lambda: dom.segment_valid(s, e)),
        "new_points": lambda: dom.segment_valid(s, e),
        "old_certify": with_old(dom, lambda: certify_segments(dom, s, e, 4, True)),
        "new_certify": lambda: certify_segments(dom, s, e, 4, True)}, rounds)
    rate_of = {k: (n_time if "uniform" in k or "near" in k else len(s)) / median(v)
               for k, v in {**times, **seg_times}.items()}
    return {"robot": dom.name, "toml": str(toml.relative_to(ROOT)), "dof": dom.dim,
            "load_seconds_cached": load_s, **sphere_report(dom),
            "configurations": len(q), "near_obstacles": len(near),
            "collision_fraction": float(fcl_ref.mean()),
            "new_free_fcl_colliding": int(np.sum(~new & fcl_ref)),
            "new_colliding_fcl_free": int(np.sum(new & ~fcl_ref)),
            "old_disagrees_with_fcl": int(np.sum(old != fcl_ref)),
            "near_decided_by_spheres_alone": float(decided.mean()),
            "segments": len(start), "segments_proven_new": int(proof_new.free.sum()),
            "segments_proven_old": int(proof_old.free.sum()),
            "proof_new_not_old": int(np.sum(proof_new.free & ~proof_old.free)),
            "proof_old_not_new": int(np.sum(proof_old.free & ~proof_new.free)),
            "proven_segments_colliding_at_inner_points": int(inner_hit.sum()),
            "fast_proven": int(fast.sum()), "fast_proven_refused_by_points": fast_refused,
            "certified_new": int(certified_new.sum()), "certified_old": int(certified_old.sum()),
            "certified_differ": int(np.sum(certified_new != certified_old)),
            "fcl_distances_old": proof_old.distances, "fcl_distances_new": proof_new.distances,
            "sphere_bounds_new": proof_new.sphere_bounds,
            "rates_per_s": rate_of,
            "ratios": {"checks_uniform": rate_of["new_uniform"] / rate_of["old_uniform"],
                       "checks_near": rate_of["new_near"] / rate_of["old_near"],
                       "proof_segments": rate_of["new_proof"] / rate_of["old_proof"],
                       "points_segments": rate_of["new_points"] / rate_of["old_points"],
                       "certify_segments": rate_of["new_certify"] / rate_of["old_certify"]}}


def two_level_markdown(rows: list[dict], command: str) -> str:
    table = md_table(
        ["robot (toml)", "spheres (objects)", "union / shape volume", "contained",
         "build s (cached load s)",
         "checks/s random: old → new (×)", "checks/s near: old → new (×)",
         "proof segments/s: old → new (×)", "points segments/s: old → new (×)",
         "certified segments/s: old (points 4× + proof) → new (ends + proof) (×)",
         "FCL distances in the proof: old → new"],
        [[f"{r['robot']} (`{r['toml']}`)", f"{r['spheres']} ({r['objects']})",
          f"{r['volume_ratio']:.2f}", "yes" if r["contained"] else "**no**",
          f"{r['build_seconds_uncached']:.1f} ({r['load_seconds_cached']:.2f})",
          *[f"{r['rates_per_s']['old_' + k]:.0f} → {r['rates_per_s']['new_' + k]:.0f} "
            f"(**{r['ratios'][m]:.2f}**)" for k, m in (("uniform", "checks_uniform"),
                                                       ("near", "checks_near"),
                                                       ("proof", "proof_segments"),
                                                       ("points", "points_segments"),
                                                       ("certify", "certify_segments"))],
          f"{r['fcl_distances_old']} → {r['fcl_distances_new']}"] for r in rows])
    agree = md_table(
        ["robot", "configurations (near obstacles)", "in collision (FCL)",
         "new free, FCL colliding", "new colliding, FCL free", "old ≠ FCL",
         "near configurations decided by spheres alone", "segments near obstacles",
         "proven: old / new", "proven by one only (new, old)",
         "proven, colliding at 8 inner points",
         "proven by spheres alone (of them refused by the points check)",
         "certified: old (points 4× + proof) / new (ends + proof) (differ)"],
        [[r["robot"], f"{r['configurations']} ({r['near_obstacles']})",
          f"{100 * r['collision_fraction']:.1f}%", r["new_free_fcl_colliding"],
          r["new_colliding_fcl_free"], r["old_disagrees_with_fcl"],
          f"{100 * r['near_decided_by_spheres_alone']:.1f}%", r["segments"],
          f"{r['segments_proven_old']} / {r['segments_proven_new']}",
          f"{r['proof_new_not_old']}, {r['proof_old_not_new']}",
          r["proven_segments_colliding_at_inner_points"],
          f"{r['fast_proven']} ({r['fast_proven_refused_by_points']})",
          f"{r['certified_old']} / {r['certified_new']} ({r['certified_differ']})"]
         for r in rows])
    return (f"# Two-level certification: covering spheres before FCL\n\nRe-run: `{command}`"
            f"\n\n{table}\n\nAgreement (FCL: every object placed, every pair, no sphere; "
            f"`fcl_broadphase_in_collision`):\n\n{agree}\n")


def main_two_level(args: argparse.Namespace) -> None:
    rows = []
    for toml in (ROOT / "robots" / "planar2.toml", ROOT / "robots" / "ur5.toml",
                 ROOT / "robots" / "panda.toml", mbm_toml()):
        rows.append(two_level_row(toml, args.configs, args.segments, args.time_configs,
                                  args.rounds))
        print(rows[-1], flush=True)
    command = ("OMP_NUM_THREADS=1 .venv/bin/python experiments/bench_collision.py --two-level"
               + ("" if args.configs == 100_000 else f" --configs {args.configs}"))
    out = ROOT / "experiments" / "results" / "bench_collision_two_level.json"
    save_results(out, {"machine": machine(), "command": command,
                       "args": {k: str(v) for k, v in vars(args).items()}, "results": rows},
                 two_level_markdown(rows, command))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--configs", type=int, default=None,
                        help="configurations per robot (default 2000; --two-level 100000)")
    parser.add_argument("--boundary", type=int, default=300, help="boundary samples per robot")
    parser.add_argument("--out", type=Path,
                        default=ROOT / "experiments" / "results" / "bench_collision.json")
    parser.add_argument("--two-level", action="store_true",
                        help="covering spheres against the certification before them")
    parser.add_argument("--segments", type=int, default=10_000,
                        help="--two-level: segments near obstacles per robot")
    parser.add_argument("--time-configs", type=int, default=5000,
                        help="--two-level: configurations per timed call (segments: a tenth)")
    parser.add_argument("--rounds", type=int, default=3, help="--two-level: interleaved rounds")
    args = parser.parse_args()
    capture()
    torch.set_num_threads(1)
    if args.two_level:
        args.configs = args.configs or 100_000
        main_two_level(args)
        return
    args.configs = args.configs or 2000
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
