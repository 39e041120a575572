"""The ``soak`` runner: many planning queries in one process; every reported success re-checked.

Each query is a random free start (seeded) planned to the field's goal by raw gradient descent
(``NeuralPlanner.plan``); every ``hybrid_every``-th query that the descent fails is also
planned with the OMPL repair (``plan_hybrid``), reported apart. Every path reported successful
is re-checked by an independent ``CSpaceDomain`` built from the same robot config with a
segment resolution ``finer`` times finer than the one the planner certifies at (the Domain's
resolution / ``DescentConfig.certify_subdivision``; self-collision included). The process's
resident memory (RSS) is read after every query, and after a garbage collection and glibc's
``malloc_trim`` before the first query, after query ``WARM_UP`` and at the end: memory the
allocator keeps after it was freed shows in the first, a leak in both. One process by design
(``workers`` is not used).

Writes OUT/soak.json (counts, re-check failures, RSS, timings, per-query records; partial every
``save_every`` queries, atomically) and OUT/rss.png. Exit status 1 when a success fails the
re-check."""

from __future__ import annotations

import ctypes
import gc
import json
import os
import platform
import shlex
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cspace_geodesic.core.atomic_io import write_atomic, write_json
from cspace_geodesic.core.provenance import capture, command_line, stamped
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.planning.results import PlanResult

WARM_UP = 100
"""After this many queries the RSS is also measured after ``malloc_trim`` (steady state)."""


@dataclass(frozen=True)
class Config:
    """A soak: the field, the queries and the re-check."""

    field: str = "runs/panda-pipeline"
    """The trained field's run folder (relative to the current directory)."""
    robot: str = "robots/panda.toml"
    """The robot config the field and the re-check domain are built from."""
    queries: int = 1000
    """Random free starts planned (in one process)."""
    hybrid_every: int = 10
    """Plan every k-th failed query also with the OMPL repair (0: never)."""
    seed: int = 0
    """Seed of the starts."""
    save_every: int = 50
    """Partial soak.json every this many queries."""
    finer: int = 4
    """The re-check's resolution is the certified one divided by this."""
    replot: bool = False
    """Only redraw OUT/rss.png from OUT/soak.json."""


def rss_mib() -> float:
    """Resident set size of this process (MiB), from /proc/self/statm."""
    pages = int(Path("/proc/self/statm").read_text().split()[1])
    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20


def trimmed_rss_mib() -> float | None:
    """RSS after a garbage collection and glibc's ``malloc_trim(0)``, or None without glibc."""
    try:
        libc = ctypes.CDLL("libc.so.6")
    except OSError:
        return None
    gc.collect()
    libc.malloc_trim(0)
    return rss_mib()


def recheck(fine: CSpaceDomain, result: PlanResult, start: np.ndarray, goal: np.ndarray,
            finer: int) -> str | None:
    """Why a reported success is wrong at the finer resolution, or None when it holds."""
    path = result.path
    if len(path) < 2 or not np.allclose(path[0], start) or not np.allclose(path[-1], goal):
        return "path does not join start and goal"
    if not fine.contains(path).all():
        return "a waypoint is in collision or outside the limits"
    bad = np.flatnonzero(~fine.segment_valid(path[:-1], path[1:]))
    if not len(bad):
        return None
    a, b, index = path[bad[0]], path[bad[0] + 1], int(bad[0])
    # where it collides: the arc sampled every 1e-4 rad, the pairs there, the least clearance
    # at the planner's own sample points
    length = float(np.linalg.norm(b - a))
    t = np.linspace(0.0, 1.0, max(2, int(np.ceil(length / 1e-4)) + 1))
    col = fine.robot.collision
    hit = np.flatnonzero(col.in_collision(a + t[:, None] * (b - a)))
    pairs = col.colliding_pairs(a + t[hit[len(hit) // 2]] * (b - a) if len(hit) else a)
    coarse = np.linspace(0.0, 1.0, max(1, int(np.ceil(length / (finer * fine.resolution)))) + 1)
    clearance = col.clearance(a + coarse[:, None] * (b - a)).distance.min()
    return (f"segment {index} ({length:.4f} rad) collides at {finer}x resolution over "
            f"{len(hit) * length / len(t):.4f} rad: {pairs[:3]}; smallest clearance at the "
            f"planner's samples {1000 * clearance:.2f} mm")


def record(kind: str, k: int, r: PlanResult, why: str | None) -> dict:
    """One query's record (soak.json ``records``)."""
    return {"query": k, "kind": kind, "success": r.success, "repaired": r.repaired,
            "failure": r.failure.value if r.failure else None,
            "descent_failure": r.descent_failure.value if r.descent_failure else None,
            "length": r.length, "seconds": r.seconds, "waypoints": len(r.path),
            "recheck_failure": why}


def summary(config: Config, records: list[dict], rss: list[float], rss_start: float,
            seconds: float, fine: CSpaceDomain, coarse: float,
            trimmed: tuple[float | None, ...] = (None, None, None)) -> dict:
    """The soak.json result (without its provenance)."""
    import torch

    def block(rs: list[dict]) -> dict:
        ok = [r for r in rs if r["success"]]
        return {"queries": len(rs), "successes": len(ok),
                "recheck_failures": sum(r["recheck_failure"] is not None for r in ok),
                "failures": dict(Counter(r["failure"] for r in rs if not r["success"])),
                "median_seconds": float(np.median([r["seconds"] for r in rs])) if rs else None}

    raw = [r for r in records if r["kind"] == "raw"]
    half = len(rss) // 2
    slope = (float(np.polyfit(np.arange(half, len(rss)), rss[half:], 1)[0] * 100)
             if len(rss) - half >= 10 else None)
    return {
        "command": "OMP_NUM_THREADS=1 " + " ".join(shlex.quote(a) for a in command_line()),
        "field": config.field, "robot": config.robot,
        "seed": config.seed, "queries_requested": config.queries, "queries_done": len(raw),
        "resolution": coarse, "recheck_resolution": fine.resolution,
        "self_collision_pairs": len(fine.robot.collision.self_pairs),
        "raw": block(raw), "hybrid": {**block([r for r in records if r["kind"] == "hybrid"]),
                                      "every": config.hybrid_every},
        "rss_mib": {"start": rss_start, "after_10": rss[min(9, len(rss) - 1)] if rss else rss_start,
                    "end": rss[-1] if rss else rss_start,
                    "start_trimmed": trimmed[0], "after_100_trimmed": trimmed[1],
                    "end_trimmed": trimmed[2], "max": max(rss, default=rss_start),
                    "mean_per_100": [float(np.mean(rss[i:i + 100]))
                                     for i in range(0, len(rss), 100)],
                    "slope_second_half_per_100_queries": slope},
        "seconds": seconds, "machine": platform.platform(), "torch": torch.__version__,
        "rss_trace": rss, "records": records,
    }


def save(out: Path, result: dict, config: Config, figure: bool = True) -> None:
    """Write soak.json and (``figure``) rss.png."""
    write_json(out / "soak.json", result if "provenance" in result else stamped(result, config))
    if not figure:
        return
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 3.4))
    m, trace = result["rss_mib"], result["rss_trace"]
    ax.plot(np.arange(1, len(trace) + 1), trace, lw=1, label="RSS after each query")
    ax.axhline(m["start"], color="grey", ls="--", lw=0.8, label="before the first query")
    hybrid = [r["query"] + 1 for r in result["records"] if r["kind"] == "hybrid"]
    ax.plot(hybrid, [min(min(trace, default=m["start"]), m["start"]) - 4] * len(hybrid), "|",
            color="tab:red", ms=6, label="query with an OMPL repair")
    trims = [(x, y) for x, y in ((0, m.get("start_trimmed")), (WARM_UP, m.get("after_100_trimmed")),
                                 (result["queries_done"], m.get("end_trimmed"))) if y]
    if trims:
        ax.plot(*zip(*trims, strict=True), "o", color="black", ms=4,
                label="after gc + malloc_trim (no leak: flat)")
    ax.set_xlabel("query")
    ax.set_ylabel("RSS (MiB)")
    raw, hyb = result["raw"], result["hybrid"]
    ax.set_title(f"{Path(result['robot']).stem} soak, {result['queries_done']} queries: raw "
                 f"{raw['successes']} successes ({raw['recheck_failures']} fail the "
                 f"{config.finer}x re-check), hybrid {hyb['successes']}/{hyb['queries']} "
                 f"({hyb['recheck_failures']})", fontsize=8)
    ax.legend(fontsize=7, loc="center right")
    fig.tight_layout()
    write_atomic(out / "rss.png", lambda tmp: fig.savefig(tmp, format="png", dpi=120))
    plt.close(fig)


def run(config: Config, out: Path, workers: int = 1, ray_address: str | None = None) -> int:
    """The soak (see the module docstring); 1 when a reported success fails the re-check."""
    import torch
    from tqdm import tqdm

    from cspace_geodesic.planning.planner import NeuralPlanner
    from cspace_geodesic.training.robot import load_robot_field

    capture()
    if config.replot:
        save(out, json.loads((out / "soak.json").read_text()), config)
        return 0
    torch.set_num_threads(1)
    field = load_robot_field(Path(config.field), Path(config.robot))
    domain = field.domain
    planner = NeuralPlanner(field)
    certified = domain.resolution / planner.config.certify_subdivision  # what plans certify at
    fine = CSpaceDomain.from_toml(Path(config.robot), resolution=certified / config.finer)
    import matplotlib.pyplot  # noqa: F401  (imported before RSS start: the saves use it)

    starts = domain.sample_interior(config.queries,
                                    np.random.default_rng(np.random.SeedSequence([config.seed, 5])))
    start_trimmed, warm_trimmed = trimmed_rss_mib(), None
    rss_start = rss_mib()
    records: list[dict] = []
    rss: list[float] = []
    failed = 0

    def check(r: PlanResult, start: np.ndarray) -> str | None:
        return recheck(fine, r, start, field.goal, config.finer) if r.success else None

    t0 = time.perf_counter()
    bar = tqdm(total=config.queries, desc="soak", unit="query", mininterval=5)
    for k, start in enumerate(starts):
        raw = planner.plan(start)
        records.append(record("raw", k, raw, check(raw, start)))
        failed += not raw.success
        every = config.hybrid_every
        if not raw.success and every and failed % every == 1 % every:
            hyb = planner.plan_hybrid(start)
            records.append(record("hybrid", k, hyb, check(hyb, start)))
        rss.append(rss_mib())
        if k + 1 == WARM_UP:  # steady state from here: what a leak would add to
            warm_trimmed = trimmed_rss_mib()
        bar.update(1)
        bar.set_postfix(rss=f"{rss[-1]:.0f}MiB",
                        ok=sum(r["success"] for r in records if r["kind"] == "raw"))
        if (k + 1) % config.save_every == 0:
            save(out, summary(config, records, rss, rss_start, time.perf_counter() - t0, fine,
                              certified), config, figure=False)
    bar.close()
    result = summary(config, records, rss, rss_start, time.perf_counter() - t0, fine, certified,
                     (start_trimmed, warm_trimmed, trimmed_rss_mib()))
    save(out, result, config)
    bad = result["raw"]["recheck_failures"] + result["hybrid"]["recheck_failures"]
    m = result["rss_mib"]
    print(f"{result['queries_done']} queries in {result['seconds']:.0f} s: raw "
          f"{result['raw']['successes']} successes, hybrid {result['hybrid']['successes']} of "
          f"{result['hybrid']['queries']}; re-check failures {bad}; RSS {rss_start:.0f} -> "
          f"{m['end']:.0f} MiB (after malloc_trim: {_mib(m['start_trimmed'])}, "
          f"{_mib(m['after_100_trimmed'])} at query {WARM_UP}, {_mib(m['end_trimmed'])} at the "
          f"end) -> {out}")
    return 1 if bad else 0


def _mib(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.0f}"
