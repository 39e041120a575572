"""Soak: many panda planning queries in one process; every reported success is re-checked.

Each query is a random free start (seeded) planned to the field's goal by raw gradient descent
(``NeuralPlanner.plan``); every ``--hybrid-every``-th query that the descent fails is also
planned with the OMPL repair (``plan_hybrid``), reported apart. Every path reported successful
is re-checked by an independent ``CSpaceDomain`` built from the same robot config with a
segment resolution 4x finer than the one the planner certifies at (the Domain's resolution /
``DescentConfig.certify_subdivision``; self-collision included: non-adjacent link pairs minus
the SRDF's).
The process's resident memory (RSS) is read after every query, and after a garbage collection
and glibc's ``malloc_trim`` before the first query, after query 100 and at the end: memory the
allocator keeps after it was freed shows in the first, a leak in both.

Run (the committed results):
    OMP_NUM_THREADS=1 nohup .venv/bin/python experiments/soak_panda.py > soak.log 2>&1 &

Writes OUT/soak.json (counts, re-check failures, RSS, timings, per-query records) and
OUT/rss.png; partial results (soak.json) every ``--save-every`` queries (atomically), so an
interrupted run still reports the count it reached.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from collections import Counter
from pathlib import Path

import matplotlib
import numpy as np
import torch
from tqdm import tqdm

from cspace_geodesic.core.atomic_io import write_atomic, write_json
from cspace_geodesic.core.provenance import capture, rerun_command, stamped
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.planning.planner import NeuralPlanner
from cspace_geodesic.planning.results import PlanResult
from cspace_geodesic.training.robot import load_robot_field

matplotlib.use("Agg")
ROOT = Path(__file__).resolve().parents[1]
FINER = 4
WARM_UP = 100
"""After this many queries the RSS is also measured after ``malloc_trim`` (steady state)."""


def rss_mib() -> float:
    """Resident set size of this process (MiB), from /proc/self/statm."""
    pages = int(Path("/proc/self/statm").read_text().split()[1])
    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20


def trimmed_rss_mib() -> float | None:
    """RSS after a garbage collection and glibc's ``malloc_trim(0)`` (memory freed but kept by
    the allocator goes back to the system), or None where there is no glibc. A leak shows here;
    allocator high-water marks do not."""
    import ctypes
    import gc

    try:
        libc = ctypes.CDLL("libc.so.6")
    except OSError:
        return None
    gc.collect()
    libc.malloc_trim(0)
    return rss_mib()


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--field", type=Path, default=ROOT / "runs" / "panda-pipeline")
    p.add_argument("--robot", type=Path, default=ROOT / "robots" / "panda.toml")
    p.add_argument("--queries", type=int, default=1000)
    p.add_argument("--hybrid-every", type=int, default=10,
                   help="plan every k-th failed query also with the OMPL repair (0: never)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--save-every", type=int, default=50)
    p.add_argument("--out", type=Path, default=ROOT / "experiments" / "results" / "soak")
    p.add_argument("--quiet", action="store_true")
    p.add_argument("--replot", action="store_true", help="redraw OUT/rss.png from OUT/soak.json")
    return p.parse_args(argv)


def recheck(fine: CSpaceDomain, result: PlanResult, start: np.ndarray,
            goal: np.ndarray) -> str | None:
    """Why a reported success is wrong at the finer resolution, or None when it holds."""
    path = result.path
    if len(path) < 2 or not np.allclose(path[0], start) or not np.allclose(path[-1], goal):
        return "path does not join start and goal"
    if not fine.contains(path).all():
        return "a waypoint is in collision or outside the limits"
    bad = np.flatnonzero(~fine.segment_valid(path[:-1], path[1:]))
    if len(bad):
        return describe(fine, path[bad[0]], path[bad[0] + 1], int(bad[0]))
    return None


def describe(fine: CSpaceDomain, a: np.ndarray, b: np.ndarray, index: int) -> str:
    """Where a segment collides: the colliding arc length (sampled every 1e-4 rad), the link
    pairs there, and the smallest clearance at the planner's own sample points."""
    length = float(np.linalg.norm(b - a))
    t = np.linspace(0.0, 1.0, max(2, int(np.ceil(length / 1e-4)) + 1))
    hit = np.flatnonzero(fine.robot.collision.in_collision(a + t[:, None] * (b - a)))
    q = a + t[hit[len(hit) // 2]] * (b - a) if len(hit) else a
    pairs = fine.robot.collision.colliding_pairs(q)
    coarse = np.linspace(0.0, 1.0, max(1, int(np.ceil(length / (FINER * fine.resolution)))) + 1)
    clearance = fine.robot.collision.clearance(a + coarse[:, None] * (b - a)).distance.min()
    return (f"segment {index} ({length:.4f} rad) collides at {FINER}x resolution over "
            f"{len(hit) * length / len(t):.4f} rad: {pairs[:3]}; smallest clearance at the "
            f"planner's samples {1000 * clearance:.2f} mm")


def record(kind: str, k: int, r: PlanResult, why: str | None) -> dict:
    return {"query": k, "kind": kind, "success": r.success, "repaired": r.repaired,
            "failure": r.failure.value if r.failure else None,
            "descent_failure": r.descent_failure.value if r.descent_failure else None,
            "length": r.length, "seconds": r.seconds, "waypoints": len(r.path),
            "recheck_failure": why}


def summary(args: argparse.Namespace, records: list[dict], rss: list[float],
            rss_start: float, seconds: float, fine: CSpaceDomain, coarse: float,
            trimmed: tuple[float | None, ...] = (None, None, None)) -> dict:
    raw = [r for r in records if r["kind"] == "raw"]
    hyb = [r for r in records if r["kind"] == "hybrid"]

    def block(rs: list[dict]) -> dict:
        ok = [r for r in rs if r["success"]]
        return {"queries": len(rs), "successes": len(ok),
                "recheck_failures": sum(r["recheck_failure"] is not None for r in ok),
                "failures": dict(Counter(r["failure"] for r in rs if not r["success"])),
                "median_seconds": float(np.median([r["seconds"] for r in rs])) if rs else None}

    warm = rss[min(9, len(rss) - 1)] if rss else rss_start
    half = len(rss) // 2
    slope = (float(np.polyfit(np.arange(half, len(rss)), rss[half:], 1)[0] * 100)
             if len(rss) - half >= 10 else None)
    cmd = rerun_command(__file__)
    return {
        "command": cmd.strip(), "field": str(args.field), "robot": str(args.robot),
        "seed": args.seed, "queries_requested": args.queries, "queries_done": len(raw),
        "resolution": coarse, "recheck_resolution": fine.resolution,
        "self_collision_pairs": len(fine.robot.collision.self_pairs),
        "raw": block(raw), "hybrid": {**block(hyb), "every": args.hybrid_every},
        "rss_mib": {"start": rss_start, "after_10": warm, "end": rss[-1] if rss else rss_start,
                    "start_trimmed": trimmed[0], "after_100_trimmed": trimmed[1],
                    "end_trimmed": trimmed[2],
                    "max": max(rss, default=rss_start),
                    "mean_per_100": [float(np.mean(rss[i:i + 100]))
                                     for i in range(0, len(rss), 100)],
                    "slope_second_half_per_100_queries": slope},
        "seconds": seconds, "machine": platform.platform(), "torch": torch.__version__,
        "rss_trace": rss, "records": records,
    }


def save(out: Path, result: dict, figure: bool = True) -> None:
    """Write soak.json and (``figure``) rss.png."""
    write_json(out / "soak.json", result if "provenance" in result else stamped(result))
    if not figure:
        return
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 3.4))
    ax.plot(np.arange(1, len(result["rss_trace"]) + 1), result["rss_trace"], lw=1,
            label="RSS after each query")
    ax.axhline(result["rss_mib"]["start"], color="grey", ls="--", lw=0.8,
               label="before the first query")
    hybrid = [r["query"] + 1 for r in result["records"] if r["kind"] == "hybrid"]
    low = min(result["rss_trace"], default=result["rss_mib"]["start"])
    ax.plot(hybrid, [min(low, result["rss_mib"]["start"]) - 4] * len(hybrid), "|",
            color="tab:red", ms=6, label="query with an OMPL repair")
    m = result["rss_mib"]
    trims = [(x, y) for x, y in ((0, m.get("start_trimmed")),
                                 (WARM_UP, m.get("after_100_trimmed")),
                                 (result["queries_done"], m.get("end_trimmed"))) if y]
    if trims:
        ax.plot(*zip(*trims, strict=True), "o", color="black", ms=4,
                label="after gc + malloc_trim (no leak: flat)")
    ax.set_xlabel("query")
    ax.set_ylabel("RSS (MiB)")
    raw, hyb = result["raw"], result["hybrid"]
    ax.set_title(f"panda soak, {result['queries_done']} queries: raw {raw['successes']} "
                 f"successes ({raw['recheck_failures']} fail the {FINER}x re-check), hybrid "
                 f"{hyb['successes']}/{hyb['queries']} ({hyb['recheck_failures']})", fontsize=8)
    ax.legend(fontsize=7, loc="center right")
    fig.tight_layout()
    write_atomic(out / "rss.png", lambda tmp: fig.savefig(tmp, format="png", dpi=120))
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    capture()
    if args.replot:
        save(args.out, json.loads((args.out / "soak.json").read_text()))
        return 0
    torch.set_num_threads(1)
    field = load_robot_field(args.field, args.robot)
    domain = field.domain
    planner = NeuralPlanner(field)
    certified = domain.resolution / planner.config.certify_subdivision  # what plans certify at
    fine = CSpaceDomain.from_toml(args.robot, resolution=certified / FINER)
    if not fine.robot.collision.self_pairs:
        raise RuntimeError("the re-check domain has no self-collision pairs")
    import matplotlib.pyplot  # noqa: F401  (imported before RSS start: the saves use it)

    rng = np.random.default_rng(np.random.SeedSequence([args.seed, 5]))
    starts = domain.sample_interior(args.queries, rng)
    goal = field.goal
    start_trimmed, warm_trimmed = trimmed_rss_mib(), None
    rss_start = rss_mib()
    records: list[dict] = []
    rss: list[float] = []
    failed = 0
    t0 = time.perf_counter()
    bar = tqdm(total=args.queries, disable=args.quiet, desc="soak", unit="query", mininterval=5)
    for k, start in enumerate(starts):
        raw = planner.plan(start)
        records.append(record("raw", k, raw, recheck(fine, raw, start, goal) if raw.success
                              else None))
        if not raw.success:
            failed += 1
            if args.hybrid_every and failed % args.hybrid_every == 1 % args.hybrid_every:
                hyb = planner.plan_hybrid(start)
                records.append(record("hybrid", k, hyb, recheck(fine, hyb, start, goal)
                                      if hyb.success else None))
        rss.append(rss_mib())
        if k + 1 == WARM_UP:  # steady state from here: what a leak would add to
            warm_trimmed = trimmed_rss_mib()
        bar.update(1)
        bar.set_postfix(rss=f"{rss[-1]:.0f}MiB", ok=sum(r["success"] for r in records
                                                         if r["kind"] == "raw"))
        if (k + 1) % args.save_every == 0:
            save(args.out, summary(args, records, rss, rss_start, time.perf_counter() - t0,
                                   fine, certified), figure=False)
    bar.close()
    seconds = time.perf_counter() - t0
    result = summary(args, records, rss, rss_start, seconds, fine, certified,
                     (start_trimmed, warm_trimmed, trimmed_rss_mib()))
    save(args.out, result)
    bad = result["raw"]["recheck_failures"] + result["hybrid"]["recheck_failures"]
    print(f"{result['queries_done']} queries in {result['seconds']:.0f} s: raw "
          f"{result['raw']['successes']} successes, hybrid {result['hybrid']['successes']} of "
          f"{result['hybrid']['queries']}; re-check failures {bad}; RSS "
          f"{rss_start:.0f} -> {result['rss_mib']['end']:.0f} MiB (after malloc_trim: "
          f"{_mib(start_trimmed)}, {_mib(warm_trimmed)} at query {WARM_UP}, "
          f"{_mib(result['rss_mib']['end_trimmed'])} at the end) -> {args.out}")
    return 1 if bad else 0


def _mib(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.0f}"


if __name__ == "__main__":
    sys.exit(main())
