"""MotionBenchMaker benchmark: per problem, a goal-conditioned field trained with ``train``'s
defaults on its scene, planned against OMPL on the same queries (issue 14).

Run (the committed results; seed 0):
    OMP_NUM_THREADS=1 .venv/bin/python experiments/mbm_benchmark.py --queries 10 --workers 2 \
        --screenshots

Any folder of MoveIt ``sceneK.yaml`` / ``requestK.yaml`` pairs works (``--problems DIR``,
searched recursively; a problem is named ``<folder>/<K>`` and its scenario is the folder, less a
trailing ``_panda``); the robot is ``--robot`` (default robots/panda_mbm.toml). Per problem:
1. ``cspace-geodesic import-moveit`` writes its robot config (a start or goal that is not free
   is reported as infeasible, with the colliding links, never dropped);
2. the field is trained as ``cspace-geodesic train ROBOT.toml`` trains it (default banks,
   roadmap data paths, goal-region banks and shell paths where ``with_default_levers`` puts
   them, ``ROBOT_TRAIN_CONFIG``); a data-generation failure is reported with its message;
3. the queries are the request's own start and ``--queries`` random free starts (seeded), all
   to the request's goal: raw neural descent (batched), hybrid (OMPL repair of the failed
   descents), OMPL RRTConnect (``--connect-budget`` s, first solution, simplified) and an
   asymptotically optimal OMPL planner (``--ao-planner``, ``--ao-budget`` s, simplified); every
   path, neural and OMPL, is certified with the same proof (``first_invalid_segment`` at
   subdivision 4 with ``prove``), an uncertified OMPL path counts as a failure.
One JSON per problem in ``OUT/problems/`` is written as it finishes and reused while its
configuration is unchanged (resumable); ``OUT/summary.md`` tabulates every problem JSON in OUT
per scenario and overall, ``OUT/success.png`` plots success per scenario. ``--screenshots``
renders the request query of each scenario's first problem in the meshcat replay (headless
Chromium) to ``docs/images/mbm_<scenario>.png``. Fields and configs go to ``--work`` (default
runs/mbm, not committed).
"""

from __future__ import annotations

import argparse
import hashlib
import io
import json
import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import torch
from tool import run_command
from tqdm import tqdm

from cspace_geodesic.core.atomic_io import write_atomic, write_json
from cspace_geodesic.core.errors import InputError
from cspace_geodesic.core.parallel import run_parallel
from cspace_geodesic.core.provenance import capture, rerun_command, stamped
from cspace_geodesic.data.goal_graph import GoalGraphConfig
from cspace_geodesic.data.goal_paths import PathDataConfig
from cspace_geodesic.data.roadmap import RoadmapConfig
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.evaluation.benchmark_log import (
    Experiment,
    PlannerRuns,
    make_database,
    write_log,
)
from cspace_geodesic.evaluation.comparison import baseline_record
from cspace_geodesic.evaluation.mplib_baseline import MplibConfig, plan_with_mplib
from cspace_geodesic.evaluation.path_metrics import path_metrics
from cspace_geodesic.planning.planner import NeuralPlanner
from cspace_geodesic.planning.refine import RefineConfig, refined_run
from cspace_geodesic.planning.results import DescentConfig
from cspace_geodesic.planning.trajectory import robot_limits
from cspace_geodesic.reference.ompl import PLANNERS, OmplConfig, plan_task
from cspace_geodesic.robot.moveit_import import find_problems, import_moveit
from cspace_geodesic.samples.goal_region import GoalRegionConfig
from cspace_geodesic.training.robot import (
    ROBOT_TRAIN_CONFIG,
    RobotDataConfig,
    default_convergence,
    train_robot,
    with_default_levers,
)

ROOT = Path(__file__).resolve().parents[1]
SHARED_PROBLEMS = ROOT.parent / "shared" / "mbm" / "panda"


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--problems", type=Path, default=SHARED_PROBLEMS,
                   help="folder of sceneK.yaml / requestK.yaml pairs (searched recursively)")
    p.add_argument("--scenarios", nargs="*", default=None,
                   help="only these scenarios (folder names, with or without _panda)")
    p.add_argument("--limit", type=int, default=None,
                   help="at most this many problems per scenario (in file order)")
    p.add_argument("--robot", type=Path, default=ROOT / "robots" / "panda_mbm.toml")
    p.add_argument("--queries", type=int, default=50, help="random free starts per problem")
    p.add_argument("--seed", type=int, default=0, help="seed of training and of the queries")
    p.add_argument("--connect-budget", type=float, default=5.0, help="RRTConnect time (s)")
    p.add_argument("--ao-planner", default="AORRTC", choices=sorted(PLANNERS),
                   help="asymptotically optimal OMPL planner (default AORRTC)")
    p.add_argument("--ao-budget", type=float, default=5.0, help="its time (s)")
    p.add_argument("--no-hybrid", action="store_true", help="skip the OMPL repair")
    p.add_argument("--mplib", action="store_true", default=None,
                   help="add mplib's RRTConnect (--connect-budget s, its own environment "
                        ".venv-mplib) on the same starts, its trajectories certified")
    p.add_argument("--workers", type=int, default=1, help="processes for the OMPL queries")
    p.add_argument("--ray", default=None, help="Ray cluster address for the OMPL queries")
    p.add_argument("--screenshots", action="store_true",
                   help="meshcat replay of each scenario's first request to docs/images/")
    p.add_argument("--summary-only", action="store_true",
                   help="run nothing: write the summary over the problem rows in OUT")
    p.add_argument("--out", type=Path, default=ROOT / "experiments" / "results" / "mbm")
    p.add_argument("--work", type=Path, default=ROOT / "runs" / "mbm")
    p.add_argument("--cache-dir", type=Path, default=None,
                   help="banks and data paths cache (default WORK/cache, so that a problem's "
                        "data + training time is measured from an empty cache)")
    p.add_argument("--goal-graph", type=int, default=None, metavar="NODES",
                   help="train with --goal-graph NODES (dense near-goal labels; 0: none; "
                        "default: train's)")
    p.add_argument("--convergence", choices=("paper", "fit"), default=None,
                   help="train's stopping rule (default: train's for robots, the paper's; "
                        "'fit': the fit rule of docs/convergence.md)")
    p.add_argument("--graph-space-nodes", type=int, default=None, metavar="N",
                   help="the goal graph with N more nodes uniform in the whole free space "
                        "(GoalGraphConfig.space_nodes; default: train's, none)")
    p.add_argument("--refine-rounds", type=int, default=None, metavar="K",
                   help="train with --refine-rounds K (refinement from failures; train's "
                        "default: none)")
    small = p.add_argument_group("smaller runs (smoke tests; the benchmark uses the defaults)")
    small.add_argument("--iterations", type=int, default=None,
                       help="fixed training iterations instead of the convergence rule")
    small.add_argument("--free", type=int, default=None, help="free configurations in the bank")
    small.add_argument("--boundary", type=int, default=None, help="boundary points in the bank")
    small.add_argument("--paths", type=int, default=None, help="data paths (default 10)")
    small.add_argument("--roadmap-nodes", type=int, default=None,
                       help="uniform roadmap nodes of the data paths (default 3000)")
    small.add_argument("--region-free", type=int, default=None,
                       help="free points of each goal-region bank (default 2000)")
    args = p.parse_args(argv)
    if not args.problems.is_dir():
        p.error(f"--problems {args.problems}: not a folder")
    if args.queries < 0:
        p.error(f"--queries must be >= 0, got {args.queries}")
    return args


def data_config(args: argparse.Namespace, domain: CSpaceDomain) -> RobotDataConfig:
    """``train ROBOT.toml``'s data configuration (smaller where a smoke flag says so)."""
    roadmap = RoadmapConfig() if args.roadmap_nodes is None else RoadmapConfig(
        nodes=args.roadmap_nodes, goal_nodes=max(1, args.roadmap_nodes // 4))
    data = PathDataConfig(paths=10 if args.paths is None else args.paths, roadmap=roadmap,
                          seed=args.seed)
    config = RobotDataConfig(n_free=args.free or 20_000, n_boundary=args.boundary or 10_000,
                             bank_seed=args.seed, data=data)
    config = with_default_levers(domain, config)
    if args.goal_graph is not None:
        config = replace(config, goal_graph=None if args.goal_graph == 0 else replace(
            config.goal_graph or GoalGraphConfig(seed=args.seed), nodes=args.goal_graph))
    if args.graph_space_nodes is not None and config.goal_graph is not None:
        config = replace(config, goal_graph=replace(config.goal_graph,
                                                    space_nodes=args.graph_space_nodes))
    if config.shell is not None and (args.paths is not None or args.roadmap_nodes is not None):
        config = replace(config, shell=replace(config.shell, roadmap=roadmap,
                                               paths=config.shell.paths if args.paths is None
                                               else max(1, 4 * args.paths)))
    if config.region is not None and args.region_free is not None:
        config = replace(config, region=GoalRegionConfig(
            radii=config.region.radii, share=config.region.share,
            n_free=args.region_free, n_boundary=max(1, args.region_free * 3 // 4)))
    return config


def ompl_queries(domain: CSpaceDomain, starts: np.ndarray, goal: np.ndarray,
                 config: OmplConfig, workers: int, ray: str | None) -> list[dict]:
    """One OMPL query per start, each path re-certified like the neural ones
    (``baseline_record``): [{ok, exact, approximate, length, seconds}, and where it is
    certified its ``path_metrics`` (clearance, trajectory duration)]."""
    limits = robot_limits(domain.robot)
    meta = domain.to_metadata()
    tasks = [(k, meta, s, goal, OmplConfig(**{**asdict(config), "seed": config.seed + k}))
             for k, s in enumerate(starts)]
    out: list[dict] = [{}] * len(starts)
    for outcome in run_parallel(plan_task, tasks, workers, ray):
        if not outcome.ok:
            raise RuntimeError(f"OMPL worker failed:\n{outcome.error}")
        rec = baseline_record(domain, outcome.value, DescentConfig())
        out[outcome.task[0]] = {"ok": rec["success"], "exact": bool(outcome.value.exact),
                                "approximate": bool(outcome.value.approximate),
                                "length": rec["length"] if rec["success"] else None,
                                "seconds": rec["seconds"],
                                **(path_metrics(domain, outcome.value.path, limits)
                                   if rec["success"] else {})}
    return out


def ompl_ok(rec: dict) -> bool:
    """A recorded OMPL query's success. Rows recorded before OmplPlanner required an exact
    path to join start and goal hold AORRTC's zero-length 'exact' paths (the goal state alone)
    as successes; a path between a start and a goal that differ is never of length 0, so
    those are failures."""
    return bool(rec["ok"] and rec["length"] is not None and rec["length"] > 1e-9)


def best_ompl(q: dict) -> float | None:
    """The shortest successful OMPL path of a recorded query, or None."""
    lengths = [q[m]["length"] for m in ("rrtconnect", "ao") if ompl_ok(q[m])]
    return min(lengths) if lengths else None


def import_problem(args: argparse.Namespace, problem: dict) -> tuple[Path | None, str]:
    """The problem's robot TOML in its work folder, written by ``import-moveit``; (None, the
    importer's message) when the request cannot be imported (e.g. its start is in collision)."""
    work = args.work / problem["name"]
    work.mkdir(parents=True, exist_ok=True)
    toml = work / "robot.toml"
    try:
        print(import_moveit(problem["scene"], problem["request"], args.robot, toml,
                            problem["name"]), flush=True)
    except InputError as e:
        return None, f"error: {e}"
    return toml, ""


def mplib_records(args: argparse.Namespace, domain: CSpaceDomain, starts: np.ndarray,
                  goal: np.ndarray) -> list[dict]:
    """mplib's RRTConnect on the starts [Q, dof], each trajectory certified by the proof:
    [{ok (certified), found, refused, seconds}]."""
    results = plan_with_mplib(domain, starts, goal, MplibConfig(
        planning_time=args.connect_budget, seed=args.seed))
    return [{"ok": r.certified, "found": r.found, "refused": r.refused, "seconds": r.seconds}
            for r in results]


def add_mplib(args: argparse.Namespace, problem: dict, row: dict, command: str) -> dict:
    """A stored row with mplib's records added on its own starts (mplib does not depend on the
    field, so the row's neural and OMPL records stay valid)."""
    toml, message = import_problem(args, problem)
    if toml is None:
        raise RuntimeError(f"{problem['name']}: its row is ok but it no longer imports: {message}")
    domain = CSpaceDomain.from_toml(toml)
    starts = np.array([q["start"] for q in row["queries"]])
    records = mplib_records(args, domain, starts, domain.robot.goal)
    queries = [{**q, "mplib": m} for q, m in zip(row["queries"], records, strict=True)]
    return {**row, "queries": queries, "mplib_command": command}


def run_problem(args: argparse.Namespace, problem: dict, command: str) -> dict:
    """Import, train and plan one problem; the row of its JSON."""
    work = args.work / problem["name"]
    row: dict = {"problem": problem["name"], "scenario": problem["scenario"],
                 "scene": str(problem["scene"]), "request": str(problem["request"]),
                 "command": command}
    toml, message = import_problem(args, problem)
    if toml is None:
        return {**row, "status": "infeasible", "message": message}
    domain = CSpaceDomain.from_toml(toml)
    config = data_config(args, domain)
    train = ROBOT_TRAIN_CONFIG.replace(
        seed=args.seed, convergence=args.convergence or default_convergence(config))
    if args.iterations is not None:
        train = train.replace(min_iterations=args.iterations, max_iterations=args.iterations)
    try:
        run = train_robot(domain, config, train, cache_dir=args.cache_dir or args.work / "cache",
                          progress=True)
    except InputError as exc:
        return {**row, "status": "data_failure", "message": str(exc)}
    if args.refine_rounds:
        run = refined_run(run, train, RefineConfig(rounds=args.refine_rounds, seed=args.seed))
    run.save(work / "field", config)
    goal = run.field.goal
    start = np.array(domain.robot.config.named("start"))
    rng = np.random.default_rng(np.random.SeedSequence([args.seed, 14]))
    starts = np.concatenate([start[None], domain.sample_interior(args.queries, rng)])
    planner = NeuralPlanner(run.field)
    t0 = time.perf_counter()
    raw = planner.plan_batch(starts)
    raw_seconds = (time.perf_counter() - t0) / len(starts)
    hybrid = None if args.no_hybrid else [
        r if r.success else planner.plan_hybrid(s, raw=r)
        for s, r in zip(tqdm(starts, desc="hybrid", leave=False), raw, strict=True)]
    connect = ompl_queries(domain, starts, goal, OmplConfig(
        planner="RRTConnect", budget=args.connect_budget, simplify=0.5, first_solution=True,
        seed=args.seed * 7919), args.workers, args.ray)
    ao = ompl_queries(domain, starts, goal, OmplConfig(
        planner=args.ao_planner, budget=args.ao_budget, simplify=0.5,
        seed=args.seed * 7919 + 5000), args.workers, args.ray)
    external = mplib_records(args, domain, starts, goal) if args.mplib else None
    limits = robot_limits(domain.robot)

    def metrics(r) -> dict:  # a certified neural path's clearance and trajectory
        return path_metrics(domain, r.path, limits) if r.success else {}

    queries = []
    for k, r in enumerate(raw):
        queries.append({
            "start": starts[k].tolist(), "request": k == 0,
            "raw": {"ok": r.success, "length": r.length if r.success else None,
                    "failure": r.failure.value if r.failure else None,
                    "cut_goal_distance": None if r.success
                    else float(np.linalg.norm(r.path[-1] - goal)), **metrics(r)},
            "hybrid": None if hybrid is None else {
                "ok": hybrid[k].success, "repaired": hybrid[k].repaired,
                "repaired_by": hybrid[k].repaired_by,
                "length": hybrid[k].length if hybrid[k].success else None,
                "seconds": hybrid[k].seconds, **metrics(hybrid[k])},
            "rrtconnect": connect[k], "ao": ao[k],
            "mplib": None if external is None else external[k]})
        queries[-1]["best_ompl"] = best_ompl(queries[-1])
    return {**row, "status": "ok", "queries": queries, "raw_seconds_per_query": raw_seconds,
            "seconds": run.seconds, "iterations": run.result.iterations, "refine": run.refine,
            "from_cache": {"bank": run.bank.from_cache, "data": run.data.from_cache},
            "data": run.data.summary(), "field": str(work / "field")}


def _ok(q: dict, method: str) -> bool:
    return ompl_ok(q[method]) if method in ("rrtconnect", "ao") else bool(q[method]["ok"])


def _rate(qs: list[dict], method: str) -> float | None:
    vals = [_ok(q, method) for q in qs if q.get(method) is not None]
    return float(np.mean(vals)) if vals else None


def _ratio(qs: list[dict]) -> float | None:
    r = [q["raw"]["length"] / best for q in qs
         if q["raw"]["ok"] and (best := best_ompl(q)) is not None]
    return float(np.median(r)) if r else None


def _cached(row: dict) -> bool:
    """Whether the problem's banks or data paths were loaded from a cache (then its data +
    training time is not a measurement of them)."""
    cache = row.get("from_cache") or {"bank": row["seconds"]["bank"] < 1.0,
                                      "data": row["data"]["from_cache"]}
    return bool(cache["bank"] or cache["data"])


def _minutes(row: dict) -> float:
    return sum(row["seconds"].get(k, 0.0) for k in ("bank", "data", "train", "refine")) / 60


def _median(values: list[float]) -> float | None:
    return float(np.median(values)) if values else None


def _num(value: float | None, digits: int = 2) -> str:
    return "–" if value is None else f"{value:.{digits}f}"


def _pct(v: float | None) -> str:
    """A percentage, with one decimal unless it is whole (199 of 200 is 99.5%, not 100%)."""
    if v is None:
        return "–"
    p = 100 * v
    return f"{p:.0f}%" if abs(p - round(p)) < 1e-9 else f"{p:.1f}%"


PLANNER_NAMES = {"raw": "neural, raw descent",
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
        ok = [_ok(q, method) for q in rs]
        seconds = [q[method]["seconds"] for q in rs if "seconds" in q[method]]
        timed = [q[method] for q in rs if q[method].get("duration") is not None]
        best = [q[method]["duration"] / b for q in rs
                if q[method].get("duration") is not None
                and (b := best_ompl_duration(q)) is not None]
        marked = [q[method]["approximate"] for q in rs if "approximate" in q[method]]
        out[method] = {"queries": len(rs), "found": int(sum(found)), "certified": int(sum(ok)),
                       "approximate": int(sum(marked)) if marked else None,
                       "refused": int(sum(f and not c for f, c in zip(found, ok, strict=True))),
                       "median_seconds": _median(seconds),
                       "p90_seconds": float(np.percentile(seconds, 90)) if seconds else None,
                       "trajectories": len(timed),
                       "median_duration": _median([t["duration"] for t in timed]),
                       "duration_per_rad": _median([t["duration"] / t["length"] for t in timed
                                                    if t.get("length")]),
                       "duration_vs_best_ompl": _median(best),
                       "spline_share": (float(np.mean([t["trajectory"] == "spline"
                                                       for t in timed])) if timed else None),
                       "parameterise_seconds": _median([t["parameterise_seconds"]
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
    return {"raw": "neural_raw", "hybrid": "neural_hybrid",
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
                "time": row["raw_seconds_per_query"] if method == "raw" else rec.get("seconds"),
                "solved": _found(q, method), "certified": _ok(q, method),
                "approximate solution": rec.get("approximate"),
                "solution length": rec.get("length") if _ok(q, method) else None,
                "solution clearance": rec.get("clearance"),
                "trajectory duration": rec.get("duration")})
        planners.append(PlannerRuns(log_planner_name(method, row), runs))
    seconds = row["seconds"]
    return Experiment(
        name=row["problem"], planners=planners,
        time_limit=float(config.get("connect_budget", 5.0)), seed=int(config.get("seed", 0)),
        total_seconds=float(sum(seconds.values())),
        properties={"scenario": (row["scenario"], "TEXT"),
                    "training_time": (_minutes(row) * 60, "REAL"),
                    "data_time": (seconds.get("bank", 0.0) + seconds.get("data", 0.0), "REAL"),
                    "iterations": (row.get("iterations"), "INTEGER"),
                    "from_cache": (_cached(row), "BOOLEAN")},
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
            "request_rrtconnect": sum(_ok(q, "rrtconnect") for q in request),
            "request_ao": sum(_ok(q, "ao") for q in request), "requests": len(request),
            "random_queries": len(rand), "raw": _rate(rand, "raw"),
            "hybrid": _rate(rand, "hybrid"), "rrtconnect": _rate(rand, "rrtconnect"),
            "ao": _rate(rand, "ao"), "length_ratio": _ratio(rand + request),
            "mplib": _rate(rand, "mplib"), "request_mplib": sum(
                bool(q.get("mplib") and q["mplib"]["ok"]) for q in request),
            "mplib_requests": sum(q.get("mplib") is not None for q in request),
            "mplib_refused": sum(bool(q.get("mplib") and q["mplib"]["refused"])
                                 for q in rand + request),
            "planners": planner_counts([  # the descent's time is the batch's, per query
                {**q, "raw": {**q["raw"], "seconds": r["raw_seconds_per_query"]}}
                for r in ok for q in r["queries"]]),
            "cut_goal_distance": _median([q["raw"]["cut_goal_distance"] for q in rand + request
                                      if not q["raw"]["ok"]]),
            "raw_seconds": _median([r["raw_seconds_per_query"] for r in ok]),
            "rrtconnect_seconds": _median([q["rrtconnect"]["seconds"] for q in rand + request]),
            "minutes": _median([_minutes(r) for r in ok if not _cached(r)]),
            "max_minutes": max([_minutes(r) for r in ok if not _cached(r)], default=None),
            "cached": [r["problem"] for r in ok if _cached(r)],
            "hybrid_repairs": repair_counts(rand + request)})
    return out


def markdown(summary: list[dict], commands: list[str], queries: int) -> str:
    lines = ["# MotionBenchMaker (Panda): neural field vs OMPL", "",
             "Re-run (the rows came from these commands, seed in each; a problem is reused "
             "while its configuration is unchanged):", "", *[f"- `{c}`" for c in commands], "",
             f"Per problem: the request's own start → goal, and {queries} random free starts "
             "→ the same goal. Every path (neural and OMPL) is certified with the same proof. "
             "Length ratio: median over raw successes of the neural length / the best "
             "certified OMPL length of that query.", "",
             "| scenario | problems (fields) | request raw / hybrid / RRTC / AO | random raw | "
             "hybrid | RRTConnect | AO | median len / best OMPL | median cut: distance to goal "
             "(rad) | neural s/query | RRTC s/query | data + train (min): median, max |",
             "|---" * 12 + "|"]
    for s in summary:
        n = s["requests"]
        lines.append(
            f"| {s['scenario']} | {s['problems']} ({s['fields']}) | {s['request_raw']}/{n} / "
            f"{s['request_hybrid']}/{n} / {s['request_rrtconnect']}/{n} / {s['request_ao']}/{n} "
            f"| {_pct(s['raw'])} | {_pct(s['hybrid'])} | {_pct(s['rrtconnect'])} | "
            f"{_pct(s['ao'])} | {_num(s['length_ratio'], 3)} | "
            f"{_num(s['cut_goal_distance'])} | {_num(s['raw_seconds'], 3)} | "
            f"{_num(s['rrtconnect_seconds'])} | {_num(s['minutes'], 1)}, "
            f"{_num(s['max_minutes'], 1)} |")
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
                     f"{c['certified']} | {c['refused']} | {_pct(c['certified'] / c['queries'])} | "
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
                         f"{_num(c['duration_vs_best_ompl'], 3)} | {_pct(c['spline_share'])} | "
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
                      f"{_pct(s['mplib'])} random, {s['mplib_refused']} found but refused"
                      for s in summary if s["mplib_requests"])]
    cached = summary[-1]["cached"]
    if cached:
        lines += ["", "Data + train times leave out problems whose banks or data paths came "
                  "from the cache of an earlier run (the same content, not timed): "
                  + ", ".join(cached) + "."]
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


def screenshot(field: Path, png: Path) -> None:
    """The request query (hybrid, with an OMPL path beside it) in the meshcat replay."""
    from cspace_geodesic.viz.browser import capture
    from PIL import Image

    html = field / "replay.html"
    run_command(["view", str(field), "--start", "start", "--hybrid", "--compare-ompl",
                 "--html", str(html)])
    shot = capture(html.resolve().as_uri(), width=900, height=600, seek=3.0)
    if shot.errors:
        raise RuntimeError(f"{html}: the page logged errors: {shot.errors}")
    with Image.open(io.BytesIO(shot.png)) as im:
        im.convert("RGB").save(png, optimize=True)
    print(f"{png} ({png.stat().st_size // 1024} KB)")


KEYED_WHEN_SET = {"refine_rounds", "goal_graph", "graph_space_nodes", "convergence"}
"""Options added after rows were recorded: in the key only when given, so that the rows made
without them stay valid."""
NOT_KEYED = {"problems", "scenarios", "limit", "workers", "ray", "screenshots", "out", "work",
             "cache_dir", "mplib", "summary_only"}
"""What does not decide a row: the selection, parallelism, where files go, and mplib (an
external planner on the row's own starts: ``--mplib`` adds its records to a stored row)."""


DEFAULT_CONVERGENCE_TAG = "default:fit-with-goal-graph"
"""What the key says of ``train``'s stopping rule when --convergence is not given
(``default_convergence``: the fit rule where the goal graph is trained on, else the paper's)."""


def _checkout_relative(path: Path) -> str:
    """``path`` relative to the checkout when inside it, so that a row's key does not depend on
    where the repository lies (a worktree, a clean clone); otherwise as given."""
    resolved = path.resolve()
    return str(resolved.relative_to(ROOT)) if resolved.is_relative_to(ROOT) else str(path)


def problem_key(args: argparse.Namespace, problem: dict) -> str:
    """A hash of what decides a problem's row: its files' bytes and the run's settings."""
    settings = {k: (_checkout_relative(v) if isinstance(v, Path) else v)
                for k, v in vars(args).items()
                if k not in NOT_KEYED and not (k in KEYED_WHEN_SET and v is None)}
    if args.goal_graph is None:
        # train's default since the goal graph became one: rows made before it are stale
        settings["goal_graph"] = f"default:{GoalGraphConfig().nodes}"
    if args.convergence is None:
        # train's default since the fit rule became the goal graph's: rows made before are stale
        settings["convergence"] = DEFAULT_CONVERGENCE_TAG
    text = json.dumps({"settings": settings, "scene": problem["scene"].read_text(),
                       "request": problem["request"].read_text(),
                       "robot": args.robot.read_text()}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    capture()
    torch.set_num_threads(1)
    command = rerun_command(__file__, argv)
    problems = find_problems(args.problems, args.scenarios, args.limit)
    folder = args.out / "problems"
    folder.mkdir(parents=True, exist_ok=True)
    shots = set()
    for problem in [] if args.summary_only else problems:
        file = folder / f"{problem['name']}.json"
        key = problem_key(args, problem)
        stored = json.loads(file.read_text()) if file.is_file() else {}
        if stored.get("key") == key:
            row = stored
            if args.mplib and row["status"] == "ok" and any(
                    q.get("mplib") is None for q in row["queries"]):
                print(f"[mbm] {problem['name']}: adding mplib ...", flush=True)
                row = add_mplib(args, problem, row, command)
                write_json(file, row)
        else:
            print(f"[mbm] {problem['name']} ...", flush=True)
            row = stamped({**run_problem(args, problem, command), "key": key},
                          {k: str(v) for k, v in vars(args).items()})
            write_json(file, row)
        if row["status"] == "ok":
            q = row["queries"]
            print(f"[mbm] {problem['name']}: request raw {q[0]['raw']['ok']}, random raw "
                  f"{_pct(_rate(q[1:], 'raw'))}, hybrid {_pct(_rate(q[1:], 'hybrid'))}, "
                  f"RRTConnect {_pct(_rate(q[1:], 'rrtconnect'))}", flush=True)
        else:
            print(f"[mbm] {problem['name']}: {row['status']}: {row['message']}", flush=True)
        if (args.screenshots and row["status"] == "ok" and problem["scenario"] not in shots
                and (ROOT / row["field"]).is_dir()):
            shots.add(problem["scenario"])
            screenshot(ROOT / row["field"], ROOT / "docs" / "images"
                       / f"mbm_{problem['scenario']}.png")
    files = sorted(folder.glob("*.json"))
    rows = [json.loads(f.read_text()) for f in files]
    summary = summarise(rows)
    commands = list(dict.fromkeys([r["command"] for r in rows]
                                  + [r["mplib_command"] for r in rows if "mplib_command" in r]))
    write_atomic(args.out / "summary.md",
                 lambda tmp: tmp.write_text(markdown(summary, commands, args.queries)))
    # the rows it sums, so cspace-geodesic results check judges the summary by them too
    sources = [_checkout_relative(f) for f in files]
    write_json(args.out / "summary.json", stamped({"scenarios": summary, "sources": sources},
                                                  {"problems": len(rows)}))
    figure(args.out / "success.png", summary)
    db = write_benchmark(args.out, rows)
    print(markdown(summary, commands, args.queries))
    if db is not None:
        print(f"OMPL benchmark logs and database (Planner Arena) -> {db.parent}")


if __name__ == "__main__":
    main()
