"""One home for "train a field for a problem, then plan queries and compare planners": a
problem is a robot config (a MoveIt scene and request imported by ``import-moveit``, or any
robot TOML with a goal); its field is trained as ``cspace-geodesic train ROBOT.toml`` trains it,
then the request's start and random free starts are planned by the raw descent, the hybrid,
OMPL RRTConnect, an asymptotically optimal OMPL planner and (optionally) mplib, every path
certified by the same proof. The study runner ``robot-queries`` (studies/robot_queries.py)
keys, stores and sums the records this module makes."""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.core.parallel import run_parallel
from cspace_geodesic.data.clearance_cost import ClearanceCostConfig
from cspace_geodesic.data.goal_graph import GoalGraphConfig
from cspace_geodesic.data.goal_paths import PathDataConfig
from cspace_geodesic.data.roadmap import RoadmapConfig
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.evaluation.comparison import baseline_record
from cspace_geodesic.evaluation.mplib_baseline import MplibConfig, plan_with_mplib
from cspace_geodesic.evaluation.path_metrics import path_metrics
from cspace_geodesic.planning.descent_check import validator_for
from cspace_geodesic.planning.planner import NeuralPlanner
from cspace_geodesic.planning.refine import RefineConfig, refined_run
from cspace_geodesic.planning.results import DescentConfig, PlanResult
from cspace_geodesic.planning.trajectory import TrajectoryLimits, robot_limits
from cspace_geodesic.reference.ompl import PLANNERS, OmplConfig, plan_task
from cspace_geodesic.robot.moveit_import import import_moveit
from cspace_geodesic.samples.goal_region import GoalRegionConfig
from cspace_geodesic.training.robot import (
    ROBOT_TRAIN_CONFIG,
    RobotDataConfig,
    RobotRun,
    default_convergence,
    train_robot,
    with_default_levers,
)


@dataclass(frozen=True)
class QueryConfig:
    """What decides a problem's records: the robot, the queries, the planners' budgets and the
    training (``None``: ``train``'s default; the smaller settings are for smoke runs)."""

    robot: str = "robots/panda_mbm.toml"
    """The robot config a MoveIt problem is imported onto."""
    queries: int = 50
    """Random free starts per problem (besides the request's own start)."""
    seed: int = 0
    """Seed of training and of the queries."""
    connect_budget: float = 5.0
    """OMPL RRTConnect's time per query (s); mplib's too."""
    ao_planner: str = "AORRTC"
    """The asymptotically optimal OMPL planner."""
    ao_budget: float = 5.0
    """Its time per query (s)."""
    no_hybrid: bool = False
    """Skip the hybrid (the OMPL repair of failed descents)."""
    mplib: bool = False
    """Add mplib's RRTConnect (its own environment, .venv-mplib) on the same starts."""
    goal_graph: int | None = None
    """Goal-graph nodes (0: none; None: train's default)."""
    convergence: str | None = None
    """train's stopping rule, 'paper' or 'fit' (None: train's default)."""
    graph_space_nodes: int | None = None
    """More goal-graph nodes uniform in the whole free space (None: train's default, none)."""
    refine_rounds: int | None = None
    """Rounds of refinement from failures after training (None: none)."""
    iterations: int | None = None
    """Fixed training iterations instead of the stopping rule (smoke runs)."""
    max_iterations: int | None = None
    """train's cap on iterations (None: train's default, 10 000)."""
    select_every: int | None = None
    """Iterations between the descent selection's checks, 0: off (None: train's default, 500
    since issue 42; off before)."""
    select_patience: int | None = None
    """Checks without a new best after which training stops (None: train's default)."""
    warm_start: bool | None = None
    """Start training from the robot's prior (training/prior.py; None: cold, train's
    default)."""
    clearance_cost: bool | None = None
    """Learn the clearance-aware cost with ``ClearanceCostConfig``'s defaults
    (data/clearance_cost.py; None: the length, train's default)."""
    free: int | None = None
    """Free configurations in the bank (None: 20 000)."""
    boundary: int | None = None
    """Boundary points in the bank (None: 10 000)."""
    paths: int | None = None
    """Data paths (None: 10)."""
    roadmap_nodes: int | None = None
    """Uniform roadmap nodes of the data paths (None: 3000)."""
    region_free: int | None = None
    """Free points of each goal-region bank (None: 2000)."""

    def __post_init__(self) -> None:
        if self.queries < 0:
            raise InputError(f"queries must be >= 0, got {self.queries}")
        if self.ao_planner not in PLANNERS:
            raise InputError(f"ao_planner {self.ao_planner!r}: expected one of {sorted(PLANNERS)}")
        if self.convergence not in (None, "paper", "fit"):
            raise InputError(f"convergence {self.convergence!r}: expected 'paper' or 'fit'")
        for name in ("connect_budget", "ao_budget"):
            if getattr(self, name) <= 0:
                raise InputError(f"{name} must be > 0, got {getattr(self, name)}")


def data_config(config: QueryConfig, domain: CSpaceDomain) -> RobotDataConfig:
    """``train ROBOT.toml``'s data configuration (smaller where a smoke setting says so)."""
    roadmap = RoadmapConfig() if config.roadmap_nodes is None else RoadmapConfig(
        nodes=config.roadmap_nodes, goal_nodes=max(1, config.roadmap_nodes // 4))
    data = PathDataConfig(paths=10 if config.paths is None else config.paths, roadmap=roadmap,
                          seed=config.seed)
    out = with_default_levers(domain, RobotDataConfig(
        n_free=config.free or 20_000, n_boundary=config.boundary or 10_000,
        bank_seed=config.seed, data=data))
    if config.goal_graph is not None:
        out = replace(out, goal_graph=None if config.goal_graph == 0 else replace(
            out.goal_graph or GoalGraphConfig(seed=config.seed), nodes=config.goal_graph))
    if config.graph_space_nodes is not None and out.goal_graph is not None:
        out = replace(out, goal_graph=replace(out.goal_graph,
                                              space_nodes=config.graph_space_nodes))
    if out.shell is not None and (config.paths is not None or config.roadmap_nodes is not None):
        out = replace(out, shell=replace(out.shell, roadmap=roadmap,
                                         paths=out.shell.paths if config.paths is None
                                         else max(1, 4 * config.paths)))
    if config.clearance_cost:
        out = replace(out, clearance_cost=ClearanceCostConfig())
    if out.region is not None and config.region_free is not None:
        out = replace(out, region=GoalRegionConfig(
            radii=out.region.radii, share=out.region.share,
            n_free=config.region_free, n_boundary=max(1, config.region_free * 3 // 4)))
    return out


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


def import_problem(config: QueryConfig, problem: dict, work: Path) -> tuple[Path | None, str]:
    """The problem's robot TOML in its work folder ``work``, written by ``import-moveit``; (None,
    the importer's message) when the request cannot be imported (e.g. its start is in
    collision)."""
    work.mkdir(parents=True, exist_ok=True)
    toml = work / "robot.toml"
    try:
        print(import_moveit(problem["scene"], problem["request"], Path(config.robot), toml,
                            problem["name"]), flush=True)
    except InputError as e:
        return None, f"error: {e}"
    return toml, ""


def mplib_records(config: QueryConfig, domain: CSpaceDomain, starts: np.ndarray,
                  goal: np.ndarray) -> list[dict]:
    """mplib's RRTConnect on the starts [Q, dof], each trajectory certified by the proof:
    [{ok (certified), found, refused, seconds}]."""
    results = plan_with_mplib(domain, starts, goal, MplibConfig(
        planning_time=config.connect_budget, seed=config.seed))
    return [{"ok": r.certified, "found": r.found, "refused": r.refused, "seconds": r.seconds}
            for r in results]


def add_mplib(config: QueryConfig, problem: dict, row: dict, command: str, work: Path) -> dict:
    """A stored row with mplib's records added on its own starts (mplib does not depend on the
    field, so the row's neural and OMPL records stay valid); ``work``: its import folder."""
    toml, message = import_problem(config, problem, work)
    if toml is None:
        raise RuntimeError(f"{problem['name']}: its row is ok but it no longer imports: {message}")
    domain = CSpaceDomain.from_toml(toml)
    starts = np.array([q["start"] for q in row["queries"]])
    records = mplib_records(config, domain, starts, domain.robot.goal)
    queries = [{**q, "mplib": m} for q, m in zip(row["queries"], records, strict=True)]
    return {**row, "queries": queries, "mplib_command": command}


def query_starts(domain: CSpaceDomain, queries: int, seed: int = 0, extra: int = 0
                 ) -> np.ndarray:
    """A problem's query starts [1 + queries + extra, dof]: the request's start, ``queries``
    random free starts (the benchmark's stream of ``seed``) and ``extra`` more from a stream of
    their own (the experiments' larger held-out sets; the first rows stay the benchmark's)."""
    start = np.array(domain.robot.config.named("start"))
    rows = [start[None], domain.sample_interior(
        queries, np.random.default_rng(np.random.SeedSequence([seed, 14])))]
    if extra:
        rows.append(domain.sample_interior(
            extra, np.random.default_rng(np.random.SeedSequence([seed, 15]))))
    return np.concatenate(rows)


def sliding_planner(planner: NeuralPlanner) -> NeuralPlanner:
    """The sliding descent (``DescentConfig.slide``) on ``planner``'s field: a planner beside
    the pure descent, which stays the measure of the field (issue 43)."""
    return NeuralPlanner(planner.field, replace(planner.config, slide=True), repairs=planner)


def timed_batch(planner: NeuralPlanner, starts: np.ndarray) -> tuple[list[PlanResult], float]:
    """``planner``'s descents from ``starts`` [Q, dof] and the batch's seconds per query."""
    t0 = time.perf_counter()
    results = planner.plan_batch(starts)
    return results, (time.perf_counter() - t0) / len(starts)


def cut_goal_distance(r: PlanResult, goal: np.ndarray) -> float:
    """How far (rad) a descent's last waypoint is from the goal."""
    return float(np.linalg.norm(r.path[-1] - goal))


def descent_record(domain: CSpaceDomain, r: PlanResult, goal: np.ndarray,
                   limits: TrajectoryLimits) -> dict:
    """A descent's query record: {ok, length, failure, cut_goal_distance (rad, a failure's
    last waypoint to the goal)} and, where certified, its ``path_metrics``."""
    return {"ok": r.success, "length": r.length if r.success else None,
            "failure": r.failure.value if r.failure else None,
            "cut_goal_distance": None if r.success else cut_goal_distance(r, goal),
            **(path_metrics(domain, r.path, limits) if r.success else {})}


def same_descent(record: dict, r: PlanResult, goal: np.ndarray) -> bool:
    """Whether descent ``r`` is the one ``record`` holds: the same success, and the same length
    (a failure: distance from its cut to the goal) to 1e-9 relative; False where the record
    lacks that number."""
    stored = record.get("length" if r.success else "cut_goal_distance")
    value = r.length if r.success else cut_goal_distance(r, goal)
    return (record["ok"] == r.success and stored is not None
            and bool(np.isclose(value, stored, rtol=1e-9, atol=0.0)))


def add_slide(row: dict, field_dir: Path) -> dict:
    """A stored row with the sliding descent's records added on its own starts, from the field
    in ``field_dir``, where that field still is the row's: its raw descents are re-planned and
    must give the row's raw records (success, and the length or a failure's distance from its
    cut to the goal, to 1e-9 relative); otherwise the row
    gets ``slide_unavailable`` (why) instead, and is not tried again."""
    from cspace_geodesic.training.robot import load_robot_field

    if not (field_dir / "model.pt").is_file():
        return {**row, "slide_unavailable": f"{field_dir}: no field"}
    field = load_robot_field(field_dir)
    starts = np.array([q["start"] for q in row["queries"]])
    planner = NeuralPlanner(field)
    again = planner.plan_batch(starts)
    goal = field.goal
    differ = [k for k, (q, r) in enumerate(zip(row["queries"], again, strict=True))
              if not same_descent(q["raw"], r, goal)]
    if differ:
        return {**row, "slide_unavailable": f"{field_dir}: the field re-plans {len(differ)} of "
                f"{len(again)} raw queries otherwise than the row (not its field)"}
    limits = robot_limits(field.domain.robot)
    slid, seconds = timed_batch(sliding_planner(planner), starts)
    queries = [{**q, "slide": descent_record(field.domain, r, goal, limits)}
               for q, r in zip(row["queries"], slid, strict=True)]
    return {**row, "queries": queries, "slide_seconds_per_query": seconds}


def train_problem(config: QueryConfig, problem: dict, work: Path, cache_dir: Path
                  ) -> tuple[RobotRun | None, dict]:
    """Import (into ``work``) and train one problem as ``run_problem`` does (banks and data
    cached in ``cache_dir``), saving the field in WORK/field; (the run, {"status": "ok"}), or
    (None, {"status": why not, "message"}) when the request does not import or has no data."""
    toml, message = import_problem(config, problem, work)
    if toml is None:
        return None, {"status": "infeasible", "message": message}
    domain = CSpaceDomain.from_toml(toml)
    data = data_config(config, domain)
    train = ROBOT_TRAIN_CONFIG.replace(
        seed=config.seed, convergence=config.convergence or default_convergence(data),
        **{k: v for k in ("max_iterations", "select_every", "select_patience")
           if (v := getattr(config, k)) is not None})
    if config.iterations is not None:
        train = train.replace(min_iterations=config.iterations, max_iterations=config.iterations)
    try:
        initial = None
        if config.warm_start:
            from cspace_geodesic.training.prior import prior_weights

            initial = prior_weights(domain, train, cache_dir)
        run = train_robot(domain, data, train, cache_dir=cache_dir, progress=True,
                          validator=validator_for(domain, domain.robot.goal, train),
                          initial=initial)
    except InputError as exc:
        return None, {"status": "data_failure", "message": str(exc)}
    if config.refine_rounds:
        run = refined_run(run, train, RefineConfig(rounds=config.refine_rounds, seed=config.seed))
    run.save(work / "field", data)
    return run, {"status": "ok"}


def run_problem(config: QueryConfig, problem: dict, command: str, work: Path,
                cache_dir: Path, workers: int = 1, ray: str | None = None) -> dict:
    """Import (into ``work``), train (banks and data cached in ``cache_dir``) and plan one
    problem; the row of its JSON. ``workers``, ``ray``: processes for the OMPL queries."""
    row: dict = {"problem": problem["name"], "scenario": problem["scenario"],
                 "scene": str(problem["scene"]), "request": str(problem["request"]),
                 "command": command}
    run, status = train_problem(config, problem, work, cache_dir)
    if run is None:
        return {**row, **status}
    domain = run.field.domain
    goal = run.field.goal
    starts = query_starts(domain, config.queries, config.seed)
    planner = NeuralPlanner(run.field)
    raw, raw_seconds = timed_batch(planner, starts)
    slid, slide_seconds = timed_batch(sliding_planner(planner), starts)
    hybrid = None if config.no_hybrid else [
        r if r.success else planner.plan_hybrid(s, raw=r)
        for s, r in zip(tqdm(starts, desc="hybrid", leave=False), raw, strict=True)]
    connect = ompl_queries(domain, starts, goal, OmplConfig(
        planner="RRTConnect", budget=config.connect_budget, simplify=0.5, first_solution=True,
        seed=config.seed * 7919), workers, ray)
    ao = ompl_queries(domain, starts, goal, OmplConfig(
        planner=config.ao_planner, budget=config.ao_budget, simplify=0.5,
        seed=config.seed * 7919 + 5000), workers, ray)
    external = mplib_records(config, domain, starts, goal) if config.mplib else None
    limits = robot_limits(domain.robot)

    def metrics(r) -> dict:  # a certified neural path's clearance and trajectory
        return path_metrics(domain, r.path, limits) if r.success else {}

    queries = []
    for k, r in enumerate(raw):
        queries.append({
            "start": starts[k].tolist(), "request": k == 0,
            "raw": descent_record(domain, r, goal, limits),
            "slide": descent_record(domain, slid[k], goal, limits),
            "hybrid": None if hybrid is None else {
                "ok": hybrid[k].success, "repaired": hybrid[k].repaired,
                "repaired_by": hybrid[k].repaired_by,
                "length": hybrid[k].length if hybrid[k].success else None,
                "seconds": hybrid[k].seconds, **metrics(hybrid[k])},
            "rrtconnect": connect[k], "ao": ao[k],
            "mplib": None if external is None else external[k]})
        queries[-1]["best_ompl"] = best_ompl(queries[-1])
    return {**row, "status": "ok", "queries": queries, "raw_seconds_per_query": raw_seconds,
            "slide_seconds_per_query": slide_seconds,
            "seconds": run.seconds, "iterations": run.result.iterations, "refine": run.refine,
            "from_cache": {"bank": run.bank.from_cache, "data": run.data.from_cache},
            **({} if run.cost is None else {"cost": asdict(run.cost)}),
            "data": run.data.summary(), "field": str(work / "field")}


