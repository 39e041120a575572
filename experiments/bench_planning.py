"""Batched planning: certified queries per second at batch 1, 100 and 1000 against sequential.

Panda, the trained field of the robot pipeline (runs/panda-pipeline, robots/panda.toml), random
free starts (seed 0). Every query is a raw descent plus the certification of all its segments
(a plan is certified whether it succeeds or is cut at its first collision): sequential is
``NeuralPlanner.plan`` start after start, batched is ``NeuralPlanner.plan_batch`` on B starts at
once. Also "sequential, before issue 7": the same planner with the field's gradient by autograd
in float32, the FCL broad phase per configuration (``fcl_broadphase_in_collision`` of
experiments/collision_reference.py) and
certification at the Domain's own resolution (``certify_subdivision=1``; the planner now
certifies 4x finer and proves every segment free, domains/certification.py), the code the first
comparison tables were made with. "old checker" is today's planner with the certification before
issue 16 (``old_certification`` of bench_common.py: ``RobotCollision.two_level = False``, no
covering spheres, robot/link_spheres.py, and the points checked before the proof;
for OMPL also ``segment_screen = 1``: every point of a motion at once, cspace.py);
OMPL RRTConnect (the comparison's configuration) plans the first ``--ompl`` starts to the same
goal with each checker, so the neural/RRTConnect time ratio is on the same checker. Sequential
and batched plans are compared query by query; the time of descent and certification is
split; cProfile shows where a query's time goes. Writes experiments/results/bench_planning.json
and .md.

    OMP_NUM_THREADS=1 .venv/bin/python experiments/bench_planning.py [--device cuda]
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import time
from pathlib import Path

import numpy as np
import torch
from bench_common import machine, md_table, median, old_certification, save_results
from collision_reference import fcl_broadphase_in_collision

from cspace_geodesic.core.errors import as_points
from cspace_geodesic.core.provenance import capture, rerun_command
from cspace_geodesic.domains.certification import first_invalid_segment, first_invalid_segments
from cspace_geodesic.domains.cspace import SEGMENT_SCREEN
from cspace_geodesic.field.field import Field
from cspace_geodesic.planning.batch import descend_batch
from cspace_geodesic.planning.planner import NeuralPlanner
from cspace_geodesic.planning.results import DescentConfig
from cspace_geodesic.reference.ompl import OmplConfig, OmplPlanner
from cspace_geodesic.training.robot import load_robot_field

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "experiments" / "results"


class AutogradField(Field):
    """The field as it answered before issue 7: float32, ∇d by autograd (one graph per call)."""

    def __call__(self, x: np.ndarray, goal: np.ndarray | None = None, batch: int = 65_536,
                 float64: bool = False) -> tuple[np.ndarray, np.ndarray]:
        x = as_points(x, self.dim)
        y = torch.tensor(self.goal, dtype=torch.float32, device=self.model.center.device)
        xs = torch.as_tensor(x, dtype=torch.float32, device=y.device)
        d, g = self.model.distance_and_gradient(xs, y.expand_as(xs))
        return d.detach().cpu().double().numpy(), g.detach().cpu().double().numpy()


def same(a, b) -> bool:
    return (a.success == b.success and a.failure == b.failure and a.steps == b.steps
            and a.path.shape == b.path.shape and np.allclose(a.path, b.path, atol=1e-6))


def sequential(planner: NeuralPlanner, starts: np.ndarray) -> tuple[float, list]:
    t0 = time.perf_counter()
    plans = [planner.plan(s) for s in starts]
    return time.perf_counter() - t0, plans


def batched(planner: NeuralPlanner, starts: np.ndarray, batch: int) -> tuple[float, list]:
    t0 = time.perf_counter()
    plans = [p for s in range(0, len(starts), batch)
             for p in planner.plan_batch(starts[s:s + batch])]
    return time.perf_counter() - t0, plans


def split(planner: NeuralPlanner, starts: np.ndarray) -> dict:
    """Seconds of descent and of certification, sequential (per start) and batched."""
    field, dom, goal, cfg = planner.field, planner.domain, planner.field.goal, planner.config
    t0 = time.perf_counter()
    paths = [planner._descend(s, goal)[0] for s in starts]
    t1 = time.perf_counter()
    k = cfg.certify_subdivision  # the planner certifies at dom.resolution / k
    for p in paths:
        first_invalid_segment(dom, p, k, cfg.certify_proof)  # what NeuralPlanner.plan does
    t2 = time.perf_counter()
    bpaths, _ = descend_batch(field, starts, goal, cfg)
    t3 = time.perf_counter()
    first_invalid_segments(dom, bpaths, subdivision=k, prove=cfg.certify_proof)
    t4 = time.perf_counter()
    checked = sum(int(np.maximum(1, np.ceil(np.linalg.norm(np.diff(p, axis=0), axis=1)
                                            / (dom.resolution / k))).sum() + len(p) - 1)
                  for p in paths if len(p) > 1)
    return {"queries": len(starts), "sequential_descent_s": t1 - t0,
            "sequential_certification_s": t2 - t1, "batched_descent_s": t3 - t2,
            "batched_certification_s": t4 - t3, "points_along_paths": checked}


def rrt_connect(planner: NeuralPlanner, starts: np.ndarray) -> dict:
    """OMPL RRTConnect (the comparison's configuration) from each start to the field's goal,
    with the new checker and with the old one (interleaved query by query): median seconds,
    successes."""
    ompl = OmplPlanner(planner.domain)
    col = planner.domain.robot.collision
    out: dict[str, list] = {"new": [], "old": []}
    for i, s in enumerate(starts):
        for name in ("new", "old"):
            planner.domain.segment_screen = SEGMENT_SCREEN if name == "new" else 1
            try:
                with col.levels(name == "new"):  # OMPL's motions are points only
                    out[name].append(ompl.plan(s, planner.field.goal, OmplConfig(
                        planner="RRTConnect", budget=5.0, seed=i)))
            finally:
                planner.domain.segment_screen = SEGMENT_SCREEN
    return {k: {"queries": len(v), "exact": int(sum(r.exact for r in v)),
                "seconds_median": median([r.seconds for r in v]),
                "seconds_mean": float(np.mean([r.seconds for r in v]))}
            for k, v in out.items()}


def profile(fn, top: int = 12) -> list[dict]:
    """cProfile of fn(): the functions with the largest cumulative time."""
    prof = cProfile.Profile()
    prof.enable()
    fn()
    prof.disable()
    stats = pstats.Stats(prof, stream=io.StringIO())
    total = max(v[3] for v in stats.stats.values())
    rows = sorted(stats.stats.items(), key=lambda kv: -kv[1][3])
    out = []
    for (file, line, name), (_, ncalls, tottime, cumtime, _) in rows:
        where = f"{Path(file).name}:{line}({name})"
        if "cspace_geodesic" not in file and "pytorch_kinematics" not in file \
                and not name.startswith("<built-in method fcl"):
            continue
        out.append({"function": where, "calls": ncalls, "cumulative_share": cumtime / total,
                    "self_share": tottime / total})
        if len(out) >= top:
            break
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--run", type=Path, default=ROOT / "runs" / "panda-pipeline")
    p.add_argument("--robot", type=Path, default=ROOT / "robots" / "panda.toml")
    p.add_argument("--device", default="cpu")
    p.add_argument("--queries", type=int, default=1000, help="starts (the batch-1000 run)")
    p.add_argument("--sequential", type=int, default=100, help="starts planned sequentially")
    p.add_argument("--before", type=int, default=30, help="starts for 'before issue 7'")
    p.add_argument("--batch1", type=int, default=30, help="starts planned in batches of 1")
    p.add_argument("--rounds", type=int, default=2, help="interleaved rounds")
    p.add_argument("--ompl", type=int, default=20, help="starts planned by RRTConnect")
    p.add_argument("--out", type=Path, default=OUT / "bench_planning.json")
    args = p.parse_args()
    capture()
    torch.set_num_threads(1)
    field = load_robot_field(args.run, robot=args.robot, device=args.device)
    starts = field.domain.sample_interior(args.queries, np.random.default_rng(0))
    planner = NeuralPlanner(field)
    col = field.domain.robot.collision
    # before issue 7 and the certification fix: autograd field, FCL broad phase, certification
    # at the Domain's own resolution
    old = NeuralPlanner(AutogradField(field.model, field.domain, field.goal, field.config),
                        DescentConfig(certify_subdivision=1, certify_proof=False))

    def before(s: np.ndarray) -> tuple[float, list]:
        # the FCL path before the sphere filter
        col.in_collision = lambda q: fcl_broadphase_in_collision(col, q)
        try:
            return sequential(old, s)
        finally:
            del col.in_collision

    def old_checker(fn):
        def run(s: np.ndarray) -> tuple[float, list]:
            with old_certification(planner.domain):
                return fn(s)
        return run

    planner.plan_batch(starts[:5])  # warm-up
    variants = (("sequential", lambda s: sequential(planner, s), starts[:args.sequential]),
                ("batch 100", lambda s: batched(planner, s, 100), starts[:args.sequential]),
                ("batch 10", lambda s: batched(planner, s, 10), starts[:args.sequential]),
                ("batch 1", lambda s: batched(planner, s, 1), starts[:args.batch1]),
                ("sequential, old checker", old_checker(lambda s: sequential(planner, s)),
                 starts[:args.sequential]),
                ("batch 100, old checker", old_checker(lambda s: batched(planner, s, 100)),
                 starts[:args.sequential]),
                ("sequential, before issue 7", before, starts[:args.before]))
    times: dict[str, list[float]] = {name: [] for name, _, _ in variants}
    plans: dict[str, list] = {}
    for _ in range(args.rounds):
        for name, fn, s in variants:
            seconds, plans[name] = fn(s)
            times[name].append(seconds / len(s))
            print(f"{name}: {len(s) / seconds:.2f} queries/s", flush=True)
    seconds, plans["batch 1000"] = batched(planner, starts, 1000)
    times["batch 1000"] = [seconds / len(starts)]
    seconds, plans["batch 1000, old checker"] = old_checker(
        lambda s: batched(planner, s, 1000))(starts)
    times["batch 1000, old checker"] = [seconds / len(starts)]
    rate = {k: 1 / median(v) for k, v in times.items()}
    seq = plans["sequential"]
    agree = {k: int(sum(same(a, b) for a, b in zip(seq, plans[k], strict=False)))
             for k in plans if k != "sequential"}
    ompl = rrt_connect(planner, starts[:args.ompl])
    compared = {k: min(len(seq), len(plans[k])) for k in agree}
    parts = split(planner, starts[:args.sequential])
    prof = {"sequential (20 queries)": profile(lambda: sequential(planner, starts[:20])),
            "batch 100": profile(lambda: batched(planner, starts[:100], 100))}
    result = {
        "machine": machine(args.device), "command": rerun_command(__file__),
        "args": {k: str(v) for k, v in vars(args).items()},
        "queries_per_second": rate,
        "speedup_over_sequential": {k: v / rate["sequential"] for k, v in rate.items()},
        "speedup_over_sequential_before_issue_7": {
            k: v / rate["sequential, before issue 7"] for k, v in rate.items()},
        "seconds_per_query_rounds": times,
        "plans_identical_to_sequential": agree, "plans_compared": compared,
        "success_rate": {k: float(np.mean([r.success for r in v])) for k, v in plans.items()},
        "failures_batch_1000": {str(f): sum(r.failure == f for r in plans["batch 1000"])
                                for f in {r.failure for r in plans["batch 1000"]}},
        "time_split": parts, "profiles": prof, "rrt_connect": ompl,
        "neural_over_rrt_connect_time": {
            "new checker, sequential": (1 / rate["sequential"]) / ompl["new"]["seconds_median"],
            "new checker, batch 100": (1 / rate["batch 100"]) / ompl["new"]["seconds_median"],
            "old checker, sequential": (1 / rate["sequential, old checker"])
            / ompl["old"]["seconds_median"]}}
    save_results(args.out, result, markdown(result))


def markdown(r: dict) -> str:
    m = r["machine"]
    rows = [[k, f"{v:.2f}", f"{r['speedup_over_sequential'][k]:.2f}",
             f"{r['speedup_over_sequential_before_issue_7'][k]:.2f}",
             f"{r['plans_identical_to_sequential'].get(k, '–')}"
             + (f"/{r['plans_compared'][k]}" if k in r["plans_compared"] else ""),
             f"{100 * r['success_rate'][k]:.0f}%"]
            for k, v in r["queries_per_second"].items()]
    s = r["time_split"]
    out = [f"# Batched planning (panda): {m['cpu']}, {m['torch_threads']} thread(s), torch "
           f"{m['torch']}, device {m['device']}", "", f"Re-run: `{r['command']}`", "",
           md_table(["planner", "certified queries/s", "× sequential",
                     "× sequential before issue 7", "plans = sequential", "success"], rows), "",
           f"Time split over {s['queries']} queries (paths {s['points_along_paths']} points "
           f"long at the certification's resolution / 4, which the proof covers without "
           f"checking them): sequential descent {s['sequential_descent_s']:.2f} s + "
           f"certification {s['sequential_certification_s']:.2f} s; batched descent "
           f"{s['batched_descent_s']:.2f} s + certification {s['batched_certification_s']:.2f} s.",
           ""]
    o, ratio = r["rrt_connect"], r["neural_over_rrt_connect_time"]
    out += [f"OMPL RRTConnect (5 s budget, {o['new']['queries']} of the starts, same goal): "
            f"new checker {o['new']['seconds_median']:.3f} s median ({o['new']['exact']} exact), "
            f"old checker {o['old']['seconds_median']:.3f} s ({o['old']['exact']} exact). "
            f"Certified neural query / RRTConnect time on the same checker: new, sequential "
            f"{ratio['new checker, sequential']:.2f}; new, batch 100 "
            f"{ratio['new checker, batch 100']:.3f}; old, sequential "
            f"{ratio['old checker, sequential']:.2f}.", ""]
    for name, rows_ in r["profiles"].items():
        out += [f"cProfile, {name} (cumulative share of the run):", ""]
        out += [f"- {row['function']}: {100 * row['cumulative_share']:.0f}% "
                f"({row['calls']} calls)" for row in rows_[:8]]
        out.append("")
    return "\n".join(out)


if __name__ == "__main__":
    main()
