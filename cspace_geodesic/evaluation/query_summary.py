"""The sums of ``robot-queries`` problem rows (problem_queries.py records): success per
scenario and planner, found / certified / refused in OMPL's words, trajectories, the hybrid's
repairs, data + training minutes; as summary.md, success.png and an OMPL benchmark log per
problem with the database ``ompl_benchmark_statistics`` makes of them."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cspace_geodesic.evaluation.benchmark_log import (
    Experiment,
    PlannerRuns,
    make_database,
    write_log,
)
from cspace_geodesic.evaluation.problem_queries import best_ompl, ompl_ok


def query_ok(q: dict, method: str) -> bool:
    """Whether ``method`` planned query ``q`` (a certified path; OMPL's of length > 0)."""
    return ompl_ok(q[method]) if method in ("rrtconnect", "ao") else bool(q[method]["ok"])


def rate(qs: list[dict], method: str) -> float | None:
    """The share of the queries that ``method`` planned, over those that recorded it."""
    vals = [query_ok(q, method) for q in qs if q.get(method) is not None]
    return float(np.mean(vals)) if vals else None


def _ratio(qs: list[dict]) -> float | None:
    r = [q["raw"]["length"] / best for q in qs
         if q["raw"]["ok"] and (best := best_ompl(q)) is not None]
    return float(np.median(r)) if r else None


def cached(row: dict) -> bool:
    """Whether the problem's banks or data paths were loaded from a cache (then its data +
    training time is not a measurement of them)."""
    cache = row.get("from_cache") or {"bank": row["seconds"]["bank"] < 1.0,
                                      "data": row["data"]["from_cache"]}
    return bool(cache["bank"] or cache["data"])


def minutes(row: dict) -> float:
    """A row's data + training (+ refinement) minutes."""
    return sum(row["seconds"].get(k, 0.0) for k in ("bank", "data", "train", "refine")) / 60


def median(values: list[float]) -> float | None:
    return float(np.median(values)) if values else None


def _num(value: float | None, digits: int = 2) -> str:
    return "–" if value is None else f"{value:.{digits}f}"


def pct(v: float | None) -> str:
    """A percentage, with one decimal unless it is whole (199 of 200 is 99.5%, not 100%)."""
    if v is None:
        return "–"
    p = 100 * v
    return f"{p:.0f}%" if abs(p - round(p)) < 1e-9 else f"{p:.1f}%"


PLANNER_NAMES = {"raw": "neural, raw descent", "slide": "neural, sliding descent",
                 "hybrid": "neural hybrid (descent + certified repair)",
                 "rrtconnect": "OMPL RRTConnect", "ao": "OMPL AO planner",
                 "mplib": "mplib RRTConnect"}
"""The planners of a query record, and their names in the tables."""


def _found(q: dict, method: str) -> bool:
    """Whether the planner returned a path it calls a solution (before our proof): the
    descent's and the hybrid's paths are certified as they are made, OMPL's exact ones and
    mplib's "Success" are found, then re-certified."""
    rec = q[method]
    if method in ("rrtconnect", "ao"):
        return bool(rec.get("exact", rec["ok"]))
    if method == "mplib":
        return bool(rec["found"])
    return bool(rec["ok"])


def repair_counts(qs: list[dict]) -> dict[str, int]:
    """How the hybrid planned the queries whose rows record ``repaired_by`` (rows made before
    it are left out): none needed, roadmap, ompl (from the cut), ompl-from-start, failed."""
    out = dict.fromkeys(("queries", "none", "roadmap", "ompl", "ompl-from-start", "failed"), 0)
    for q in qs:
        h = q.get("hybrid")
        if not h or "repaired_by" not in h:
            continue
        out["queries"] += 1
        key = ("failed" if not h["ok"] else "none" if h["repaired_by"] is None
               else h["repaired_by"])
        out[key] = out.get(key, 0) + 1
    return out


def planner_counts(qs: list[dict]) -> dict[str, dict]:
    """Per planner over the queries that recorded it: queries, found, certified, refused (found
    but not certified), median and 90th-percentile seconds per query (all its queries)."""
    out = {}
    for method in PLANNER_NAMES:
        rs = [q for q in qs if q.get(method) is not None]
        if not rs:
            continue
        found = [_found(q, method) for q in rs]
        ok = [query_ok(q, method) for q in rs]
        seconds = [q[method]["seconds"] for q in rs if "seconds" in q[method]]
        timed = [q[method] for q in rs if q[method].get("duration") is not None]
        best = [q[method]["duration"] / b for q in rs
                if q[method].get("duration") is not None
                and (b := best_ompl_duration(q)) is not None]
        marked = [q[method]["approximate"] for q in rs if "approximate" in q[method]]
        out[method] = {"queries": len(rs), "found": int(sum(found)), "certified": int(sum(ok)),
                       "approximate": int(sum(marked)) if marked else None,
                       "refused": int(sum(f and not c for f, c in zip(found, ok, strict=True))),
                       "median_seconds": median(seconds),
                       "p90_seconds": float(np.percentile(seconds, 90)) if seconds else None,
                       "trajectories": len(timed),
                       "median_duration": median([t["duration"] for t in timed]),
                       "duration_per_rad": median([t["duration"] / t["length"] for t in timed
                                                    if t.get("length")]),
                       "duration_vs_best_ompl": median(best),
                       "spline_share": (float(np.mean([t["trajectory"] == "spline"
                                                       for t in timed])) if timed else None),
                       "parameterise_seconds": median([t["parameterise_seconds"]
                                                        for t in timed])}
    return out


def best_ompl_duration(q: dict) -> float | None:
    """The shortest trajectory duration of the query's certified OMPL paths, or None."""
    d = [q[m]["duration"] for m in ("rrtconnect", "ao")
         if ompl_ok(q[m]) and q[m].get("duration") is not None]
    return min(d) if d else None


def log_planner_name(method: str, row: dict) -> str:
    """A planner's name in the OMPL benchmark log (OMPL's ``geometric_`` prefix for its own)."""
    ao = (row.get("provenance") or {}).get("config", {}).get("ao_planner", "AORRTC")
    return {"raw": "neural_raw", "slide": "neural_slide", "hybrid": "neural_hybrid",
            "rrtconnect": "geometric_RRTConnect", "ao": f"geometric_{ao}",
            "mplib": "mplib_RRTConnect"}[method]


def benchmark_experiment(row: dict) -> Experiment:
    """A problem row as an OMPL benchmark experiment (evaluation/benchmark_log.py): one
    planner block per planner the row recorded, one run per query. ``time``: the neural
    descent's is its batch's time per query (the descents run as one batch); ``solved``: the
    planner returned what it calls a solution (``_found``); ``certified``: it passed the proof
    (the summary's success)."""
    config = (row.get("provenance") or {}).get("config", {})
    planners = []
    for method in PLANNER_NAMES:
        qs = [q for q in row["queries"] if q.get(method) is not None]
        if not qs:
            continue
        runs = []
        for q in qs:
            rec = q[method]
            runs.append({
                "time": row.get(f"{method}_seconds_per_query", rec.get("seconds")),
                "solved": _found(q, method), "certified": query_ok(q, method),
                "approximate solution": rec.get("approximate"),
                "solution length": rec.get("length") if query_ok(q, method) else None,
                "solution clearance": rec.get("clearance"),
                "trajectory duration": rec.get("duration")})
        planners.append(PlannerRuns(log_planner_name(method, row), runs))
    seconds = row["seconds"]
    return Experiment(
        name=row["problem"], planners=planners,
        time_limit=float(config.get("connect_budget", 5.0)), seed=int(config.get("seed", 0)),
        total_seconds=float(sum(seconds.values())),
        properties={"scenario": (row["scenario"], "TEXT"),
                    "training_time": (minutes(row) * 60, "REAL"),
                    "data_time": (seconds.get("bank", 0.0) + seconds.get("data", 0.0), "REAL"),
                    "iterations": (row.get("iterations"), "INTEGER"),
                    "from_cache": (cached(row), "BOOLEAN")},
        setup=row["command"], date=str((row.get("provenance") or {}).get("date", "")),
        host="")


def write_benchmark(out: Path, rows: list[dict]) -> Path | None:
    """The OMPL benchmark logs of the rows that planned (OUT/ompl/PROBLEM.log) and the
    database ``ompl_benchmark_statistics`` makes of them (OUT/ompl/benchmark.db)."""
    ok = [r for r in rows if r["status"] == "ok"]
    if not ok:
        return None
    folder = out / "ompl"
    for old in folder.glob("*.log"):
        if old.stem not in {r["problem"] for r in ok}:
            old.unlink()
    logs = [write_log(folder / f"{r['problem']}.log", benchmark_experiment(r)) for r in ok]
    return make_database(folder / "benchmark.db", logs)


def first_plan_seconds(row: dict) -> float:
    """Seconds from nothing to the request's first certified neural plan: the row's data +
    training (+ refinement), then its request query (the hybrid's time where it ran, else the
    raw batch's time per query; in the process that trained, so without a fresh process's
    start-up)."""
    request = next(q for q in row["queries"] if q["request"])
    hybrid = request.get("hybrid")
    query = hybrid["seconds"] if hybrid and "seconds" in hybrid else row["raw_seconds_per_query"]
    return minutes(row) * 60 + float(query)


def clearance_quantiles(qs: list[dict]) -> dict | None:
    """The median and 5 % quantile (mm) of the raw descents' path clearance (the smallest
    arm-to-scene distance along each certified raw path), over the queries that record it."""
    c = [1000 * q["raw"]["clearance"] for q in qs
         if q["raw"]["ok"] and q["raw"].get("clearance") is not None]
    return {"median": float(np.median(c)), "q05": float(np.percentile(c, 5))} if c else None


def summarise(rows: list[dict]) -> list[dict]:
    """Per-scenario and overall figures of the problem rows."""
    groups: dict[str, list[dict]] = {}
    for r in rows:
        groups.setdefault(r["scenario"], []).append(r)
    out = []
    for name, rs in [*sorted(groups.items()), ("all", rows)]:
        ok = [r for r in rs if r["status"] == "ok"]
        request = [q for r in ok for q in r["queries"] if q["request"]]
        rand = [q for r in ok for q in r["queries"] if not q["request"]]
        out.append({
            "scenario": name, "problems": len(rs), "fields": len(ok),
            "not_ok": {r["problem"]: r["status"] for r in rs if r["status"] != "ok"},
            "request_raw": sum(q["raw"]["ok"] for q in request),
            "request_hybrid": sum(bool(q["hybrid"] and q["hybrid"]["ok"]) for q in request),
            "request_rrtconnect": sum(query_ok(q, "rrtconnect") for q in request),
            "request_ao": sum(query_ok(q, "ao") for q in request), "requests": len(request),
            "random_queries": len(rand), "raw": rate(rand, "raw"), "slide": rate(rand, "slide"),
            "slide_raw": rate([q for q in rand if q.get("slide") is not None], "raw"),
            "raw_clearance_mm": clearance_quantiles(rand + request),
            "hybrid": rate(rand, "hybrid"), "rrtconnect": rate(rand, "rrtconnect"),
            "ao": rate(rand, "ao"), "length_ratio": _ratio(rand + request),
            "mplib": rate(rand, "mplib"), "request_mplib": sum(
                bool(q.get("mplib") and q["mplib"]["ok"]) for q in request),
            "mplib_requests": sum(q.get("mplib") is not None for q in request),
            "mplib_refused": sum(bool(q.get("mplib") and q["mplib"]["refused"])
                                 for q in rand + request),
            "planners": planner_counts([  # the descents' time is their batch's, per query
                {**q, **{m: {**q[m], "seconds": r[f"{m}_seconds_per_query"]}
                         for m in ("raw", "slide") if q.get(m) is not None
                         and f"{m}_seconds_per_query" in r}}
                for r in ok for q in r["queries"]]),
            "cut_goal_distance": median([q["raw"]["cut_goal_distance"] for q in rand + request
                                      if not q["raw"]["ok"]]),
            "raw_seconds": median([r["raw_seconds_per_query"] for r in ok]),
            "rrtconnect_seconds": median([q["rrtconnect"]["seconds"] for q in rand + request]),
            "minutes": median([minutes(r) for r in ok if not cached(r)]),
            "max_minutes": max([minutes(r) for r in ok if not cached(r)], default=None),
            "first_plan_minutes": median([first_plan_seconds(r) / 60 for r in ok
                                          if not cached(r)]),
            "rrtconnect_first_plan_seconds": median([q["rrtconnect"]["seconds"] for q in request
                                                     if query_ok(q, "rrtconnect")]),
            "cached": [r["problem"] for r in ok if cached(r)],
            "hybrid_repairs": repair_counts(rand + request)})
    return out


def markdown(summary: list[dict], commands: list[str], queries: int) -> str:
    lines = ["# MotionBenchMaker (Panda): neural field vs OMPL", "",
             "Re-run (the rows came from these commands, seed in each; a problem is reused "
             "while its configuration is unchanged):", "", *[f"- `{c}`" for c in commands], "",
             f"Per problem: the request's own start → goal, and {queries} random free starts "
             "→ the same goal. Every path (neural and OMPL) is certified with the same proof. "
             "Length ratio: median over raw successes of the neural length / the best "
             "certified OMPL length of that query. Time to first plan: from nothing to the "
             "request's certified plan, the field's data + training then its request query "
             "(hybrid), against RRTConnect's certified request query (no training).", "",
             "| scenario | problems (fields) | request raw / hybrid / RRTC / AO | random raw | "
             "sliding (raw on its queries) | hybrid | RRTConnect | AO | median len / best OMPL "
             "| raw clearance (mm): median, 5 % | median cut: distance to goal (rad) | "
             "neural s/query | RRTC s/query | data + train (min): median, max | time to first "
             "plan: neural (min) / RRTC (s), medians |",
             "|---" * 15 + "|"]
    for s in summary:
        n = s["requests"]
        c = s.get("raw_clearance_mm")
        sliding = ("–" if s.get("slide") is None
                   else f"{pct(s['slide'])} ({pct(s['slide_raw'])})")
        clearance = "–" if c is None else f"{c['median']:.1f}, {c['q05']:.1f}"
        lines.append(
            f"| {s['scenario']} | {s['problems']} ({s['fields']}) | {s['request_raw']}/{n} / "
            f"{s['request_hybrid']}/{n} / {s['request_rrtconnect']}/{n} / {s['request_ao']}/{n} "
            f"| {pct(s['raw'])} | {sliding} | {pct(s['hybrid'])} | "
            f"{pct(s['rrtconnect'])} | {pct(s['ao'])} | {_num(s['length_ratio'], 3)} | "
            f"{clearance} | "
            f"{_num(s['cut_goal_distance'])} | {_num(s['raw_seconds'], 3)} | "
            f"{_num(s['rrtconnect_seconds'])} | {_num(s['minutes'], 1)}, "
            f"{_num(s['max_minutes'], 1)} | {_num(s.get('first_plan_minutes'), 1)} / "
            f"{_num(s.get('rrtconnect_first_plan_seconds'))} |")
    lines += ["", "Per planner, all queries (request and random starts), in OMPL's words where "
              "it has them: solved = the planner reports a solution (OMPL: an exact one; mplib: "
              "\"Success\"), approximate solution = OMPL returned a path that stops short of "
              "the goal (a failure), certified = solved and accepted by the proof, refused = "
              "solved, not accepted; seconds per query over all its queries (raw descent: its "
              "batch's time per query). The same runs as an OMPL benchmark log per problem "
              "(ompl/PROBLEM.log) and the database ompl_benchmark_statistics made of them "
              "(ompl/benchmark.db), for Planner Arena.", "",
              "| planner | queries | solved | approximate solution | certified | refused | "
              "certified share | median s | p90 s |", "|---" * 9 + "|"]
    for method, c in summary[-1]["planners"].items():
        approx = c.get("approximate")
        lines.append(f"| {PLANNER_NAMES[method]} | {c['queries']} | {c['found']} | "
                     f"{'–' if approx is None else approx} | "
                     f"{c['certified']} | {c['refused']} | {pct(c['certified'] / c['queries'])} | "
                     f"{_num(c['median_seconds'], 3)} | {_num(c['p90_seconds'], 3)} |")
    timed = {m: c for m, c in summary[-1]["planners"].items() if c.get("trajectories")}
    if timed:
        lines += ["", "Trajectories (planning/trajectory.py: TOPP-RA on a spline through the "
                  "certified waypoints where its samples pass the same proof, else stops at "
                  "every corner; the robot TOML's velocity and acceleration limits, 100 Hz): "
                  "per planner over its certified paths; duration / best OMPL: the median over "
                  "the queries of the duration over the shorter of the two OMPL trajectories.",
                  "", "| planner | trajectories | median duration (s) | s per rad of path | "
                  "duration / best OMPL | spline (rest: stops at corners) | time to "
                  "parameterise (median s) |", "|---" * 7 + "|"]
        for method, c in timed.items():
            lines.append(f"| {PLANNER_NAMES[method]} | {c['trajectories']} | "
                         f"{_num(c['median_duration'])} | {_num(c['duration_per_rad'], 3)} | "
                         f"{_num(c['duration_vs_best_ompl'], 3)} | {pct(c['spline_share'])} | "
                         f"{_num(c['parameterise_seconds'], 3)} |")
    repairs = summary[-1]["hybrid_repairs"]
    if repairs["queries"]:
        lines += ["", f"The hybrid's repairs, over the {repairs['queries']} queries whose rows "
                  f"record them: {repairs['none']} needed none (raw success), "
                  f"{repairs['roadmap']} through the goal roadmap, {repairs['ompl']} by OMPL "
                  f"from the descent's cut, {repairs['ompl-from-start']} by the fallback "
                  f"(RRTConnect from the start), {repairs['failed']} not planned."]
    if summary[-1]["mplib"] is not None:
        lines += ["", "mplib RRTConnect (C++ OMPL + FCL, its trajectories certified by the same "
                  "proof; only the problems whose rows have its records): " + "; ".join(
                      f"{s['scenario']} {s['request_mplib']}/{s['mplib_requests']} requests, "
                      f"{pct(s['mplib'])} random, {s['mplib_refused']} found but refused"
                      for s in summary if s["mplib_requests"])]
    reused = summary[-1]["cached"]
    if reused:
        lines += ["", "Data + train times leave out problems whose banks or data paths came "
                  "from the cache of an earlier run (the same content, not timed): "
                  + ", ".join(reused) + "."]
    missing = {k: v for s in summary[:-1] for k, v in s["not_ok"].items()}
    if missing:
        lines += ["", "Problems without a field: " + ", ".join(f"{k} ({v})"
                                                              for k, v in missing.items())]
    return "\n".join(lines) + "\n"


def figure(path: Path, summary: list[dict]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 3.4))
    x = np.arange(len(summary))
    for k, (key, label) in enumerate([("raw", "neural raw"), ("hybrid", "neural hybrid"),
                                      ("rrtconnect", "RRTConnect"), ("ao", "AO OMPL")]):
        ax.bar(x + (k - 1.5) * 0.2, [100 * (s[key] or 0) for s in summary], 0.2, label=label)
    ax.set_xticks(x, [s["scenario"] for s in summary], rotation=20, fontsize=8)
    ax.set_ylabel("certified success (%)")
    ax.set_ylim(0, 105)
    ax.set_title("MotionBenchMaker Panda: random starts → the request's goal")
    ax.legend(fontsize=7, ncol=4, loc="upper center")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
