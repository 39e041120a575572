"""Neural planning against OMPL on the same random queries, side by side in one run.

For each random free start (fixed seed): neural descent (raw), neural + repair (hybrid: a goal
roadmap, then OMPL), OMPL RRTConnect + simplification, an asymptotically optimal OMPL
planner (RRT* or BIT*) with a time budget, and optionally mplib's RRTConnect (``mplib``: what a
user would pick instead, in its own environment). Lengths are reported relative to the best OMPL
length of the same query.
The optimal planner's queries can run in a process pool (its time is its budget anyway);
neural and RRTConnect run one after the other in this process, so their times compare.
The hybrid reuses the raw descent of its query; the raw plans are also made once more with all
starts in one batch, for the amortised time per query of batched planning (``batched``).
Every reported path, neural or OMPL, is certified by domains/certification.py with the same
settings (``DescentConfig.certify_subdivision``, ``certify_proof``): a baseline succeeds when OMPL
solved the query exactly and its simplified path passes that certification (OMPL's own motion
checks are at the Domain's resolution only, and a shortcut can graze an obstacle between them);
an exact OMPL path that fails it is counted as a failure, ``uncertified`` in its record.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from cspace_geodesic.core.atomic_io import write_atomic, write_json
from cspace_geodesic.core.errors import InputError
from cspace_geodesic.core.parallel import run_parallel
from cspace_geodesic.core.provenance import stamped
from cspace_geodesic.domains.base import Domain
from cspace_geodesic.domains.certification import first_invalid_segment
from cspace_geodesic.evaluation.benchmark_log import (
    Experiment,
    PlannerRuns,
    log_name,
    make_database,
    write_log,
)
from cspace_geodesic.evaluation.mplib_baseline import MplibConfig, plan_with_mplib
from cspace_geodesic.field.field import Field
from cspace_geodesic.planning.planner import NeuralPlanner
from cspace_geodesic.planning.results import DescentConfig
from cspace_geodesic.reference.ompl import (
    OmplConfig,
    OmplPlanner,
    OmplResult,
    path_length,
    plan_task,
)

METHODS = ("neural", "neural+repair", "RRTConnect", "optimal")


@dataclass(frozen=True)
class CompareConfig:
    """The queries and the OMPL baselines of a comparison."""

    queries: int = 100
    """Number of random free starts."""
    seed: int = 0
    """Seed of the starts and of OMPL."""
    optimal_planner: str = "RRTstar"
    """The asymptotically optimal baseline: RRTstar or BITstar (any of ``PLANNERS``)."""
    ompl_budget: float = 5.0
    """Time budget of the optimal baseline (s)."""
    connect_budget: float = 5.0
    """Largest RRTConnect time (s); it stops at its first solution."""
    simplify: float = 0.5
    """OMPL simplification time of both baselines (s)."""
    mplib: bool = False
    """Add mplib's RRTConnect (``connect_budget`` s) as an external row, its trajectories
    certified like every path (evaluation/mplib_baseline.py; needs mplib's environment)."""

    def __post_init__(self) -> None:
        if self.queries < 1:
            raise InputError(f"--queries must be >= 1, got {self.queries}")
        OmplConfig(planner=self.optimal_planner, budget=self.ompl_budget, simplify=self.simplify)
        OmplConfig(planner="RRTConnect", budget=self.connect_budget)


@dataclass(frozen=True)
class MethodSummary:
    """One row of the comparison table."""

    method: str
    success_rate: float
    median_length_ratio: float
    """Median of length / best OMPL length of the query (successful queries with a best)."""
    p95_length_ratio: float
    median_seconds: float
    p95_seconds: float
    median_reference_ratio: float | None = None
    """Median of length / reference geodesic (planar2: FMM), when a reference is given."""
    repairs: int = 0
    """Hybrid only: queries where OMPL repaired a failed descent."""


@dataclass(frozen=True)
class Comparison:
    """Per-query results and the summary table."""

    config: CompareConfig
    robot: str
    starts: np.ndarray
    """[Q, dof]."""
    records: dict[str, list[dict]]
    """Per method, per query: success, length, seconds (and the neural failure reasons)."""
    rows: tuple[MethodSummary, ...]
    labels: dict[str, str]
    """Display name of each method."""
    batched: dict | None = None
    """The raw neural plans again, all starts in one batch (planning/batch.py):
    ``seconds_per_query`` (the batch's wall time / Q) and ``same_plans`` (queries whose
    success, failure and path match the sequential plan)."""

    def to_json(self) -> dict:
        return {"robot": self.robot, "config": asdict(self.config),
                "starts": self.starts.tolist(), "rows": [asdict(r) for r in self.rows],
                "labels": self.labels, "records": self.records, "batched": self.batched}

    def markdown(self, command: str | None = None) -> str:
        """The summary table (markdown), with the command that re-runs it."""
        ref = any(r.median_reference_ratio is not None for r in self.rows)
        head = ("| method | success | median len / best OMPL | p95 | median time (s) | "
                "p95 time (s) |" + (" median len / FMM |" if ref else ""))
        lines = [f"{self.robot}: {self.config.queries} random free starts, seed "
                 f"{self.config.seed}, {self.labels['optimal']}", "", head,
                 "|---" * (6 + ref) + "|"]
        for r in self.rows:
            extra = ""
            if ref:
                extra = (f" {r.median_reference_ratio:.3f} |"
                         if r.median_reference_ratio is not None else " – |")
            name = self.labels[r.method] + (f" ({r.repairs} repaired)" if r.repairs else "")
            lines.append(f"| {name} | {100 * r.success_rate:.0f}% | {r.median_length_ratio:.3f} "
                         f"| {r.p95_length_ratio:.3f} | {r.median_seconds:.3f} | "
                         f"{r.p95_seconds:.3f} |{extra}")
        if self.batched:
            b = self.batched
            lines += ["", f"Raw neural planning of the same {self.config.queries} starts in one "
                      f"batch: {b['seconds_per_query']:.4f} s per query (amortised); "
                      f"{b['same_plans']}/{self.config.queries} plans identical to the "
                      f"sequential ones."]
        refused = {m: sum(bool(r.get("uncertified")) for r in self.records[m])
                   for m in ("RRTConnect", "optimal", "mplib") if m in self.records}
        if any(refused.values()):
            lines += ["", "Exact OMPL (and mplib) paths refused by the certification (counted as "
                      "failures): "
                      + ", ".join(f"{self.labels[m]} {n}" for m, n in refused.items())]
        if command:
            lines += ["", f"Re-run: `{command}`"]
        return "\n".join(lines) + "\n"

    def benchmark_experiment(self, command: str | None = None,
                             properties: dict | None = None) -> Experiment:
        """The comparison as an OMPL benchmark experiment (evaluation/benchmark_log.py): one
        planner block per method, one run per query; ``solved``: the planner returned what it
        calls a solution (OMPL: an exact path, then ``certified`` or refused by the proof);
        clearance and trajectory duration are not measured here (nan)."""
        names = {"neural": "neural_raw", "neural+repair": "neural_hybrid",
                 "RRTConnect": "geometric_RRTConnect",
                 "optimal": f"geometric_{self.config.optimal_planner}",
                 "mplib": "mplib_RRTConnect"}
        planners = [PlannerRuns(names[m], [
            {"time": r["seconds"], "solved": bool(r["success"] or r.get("uncertified")),
             "certified": bool(r["success"]),
             "solution length": r["length"] if r["success"] else None} for r in recs])
            for m, recs in self.records.items()]
        return Experiment(
            name=log_name(f"{self.robot}-compare-seed{self.config.seed}"), planners=planners,
            time_limit=self.config.ompl_budget, seed=self.config.seed,
            total_seconds=float(sum(r["seconds"] for recs in self.records.values()
                                    for r in recs)),
            properties={k: (v, "REAL") for k, v in (properties or {}).items()},
            setup=command or "")

    def save(self, directory: str | Path, command: str | None = None,
             properties: dict | None = None) -> tuple[Path, Path]:
        """Write ``compare.json`` (with its provenance, core/provenance.py), ``compare.md``,
        and the OMPL benchmark log ``compare.log`` with its database ``compare.db``
        (``ompl_benchmark_statistics``; ``properties``: experiment properties, e.g. the
        field's training time in s) into ``directory``, each atomically."""
        directory = Path(directory)
        js, md = directory / "compare.json", directory / "compare.md"
        write_json(js, stamped({**self.to_json(), "command": command}, self.config))
        text = self.markdown(command)
        write_atomic(md, lambda tmp: tmp.write_text(text))
        log = write_log(directory / "compare.log", self.benchmark_experiment(command, properties))
        make_database(directory / "compare.db", [log])
        return js, md


def compare(field: Field, config: CompareConfig, planner: DescentConfig | None = None,
            reference: Callable[[np.ndarray], np.ndarray] | None = None, workers: int = 1,
            ray_address: str | None = None, progress: bool = False) -> Comparison:
    """Run every method on ``config.queries`` random free starts toward the field's goal."""
    domain = field.domain
    goal = field.goal
    rng = np.random.default_rng(np.random.SeedSequence([config.seed, 4]))
    starts = domain.sample_interior(config.queries, rng)
    descent = planner or DescentConfig()
    neural = NeuralPlanner(field, descent)
    ompl = OmplPlanner(domain)
    methods = METHODS + (("mplib",) if config.mplib else ())
    records: dict[str, list[dict]] = {m: [] for m in methods}
    meta = domain.to_metadata()
    tasks = [(k, meta, s, goal, OmplConfig(planner=config.optimal_planner,
                                            budget=config.ompl_budget, simplify=config.simplify,
                                            seed=config.seed * 7919 + k))
             for k, s in enumerate(starts)]
    optimal: dict[int, dict] = {}
    for outcome in run_parallel(plan_task, tasks, workers, ray_address):
        if not outcome.ok:
            raise RuntimeError(f"OMPL worker failed:\n{outcome.error}")
        optimal[outcome.task[0]] = baseline_record(domain, outcome.value, descent)
    for k, start in enumerate(starts):
        raw = neural.plan(start)
        records["neural"].append({"success": raw.success, "length": raw.length,
                                  "seconds": raw.seconds,
                                  "failure": raw.failure.value if raw.failure else None})
        hyb = raw if raw.success else neural.plan_hybrid(start, raw=raw)
        records["neural+repair"].append({
            "success": hyb.success, "length": hyb.length, "seconds": hyb.seconds,
            "repaired": hyb.repaired,
            "failure": hyb.failure.value if hyb.failure else None})
        rc = ompl.plan(start, goal, OmplConfig(planner="RRTConnect", budget=config.connect_budget,
                                               simplify=config.simplify,
                                               seed=config.seed * 7919 + k))
        records["RRTConnect"].append(baseline_record(domain, rc, descent))
        records["optimal"].append(optimal[k])
        if progress:
            print(f"query {k + 1}/{len(starts)}: neural {'ok' if raw.success else raw.failure}",
                  flush=True)
    if config.mplib:
        for r in plan_with_mplib(domain, starts, goal, MplibConfig(
                planning_time=config.connect_budget, seed=config.seed), descent=descent):
            records["mplib"].append({"success": r.certified,
                                     "length": path_length(r.path) if r.certified else np.inf,
                                     "seconds": r.seconds, "uncertified": r.refused})
    batch = neural.plan_batch(starts)  # the raw plans again, all starts at once
    same = sum(rec["success"] == b.success and rec["failure"] == (b.failure and b.failure.value)
               and abs(rec["length"] - b.length) <= 1e-6
               for rec, b in zip(records["neural"], batch, strict=True))
    batched = {"seconds_per_query": batch[0].seconds, "same_plans": int(same)}
    best = np.array([min([records[m][k]["length"] for m in ("RRTConnect", "optimal")
                          if records[m][k]["success"]], default=np.inf)
                     for k in range(len(starts))])
    ref = reference(starts) if reference is not None else None
    rows = tuple(_summary(m, records[m], best, ref) for m in methods)
    labels = {"neural": "neural (raw)", "neural+repair": "neural + repair",
              "RRTConnect": "OMPL RRTConnect + simplify",
              "optimal": f"OMPL {config.optimal_planner} ({config.ompl_budget:g} s) + simplify",
              "mplib": "mplib RRTConnect (C++ OMPL + FCL)"}
    return Comparison(config, domain.name, starts, records, rows, labels, batched)


def baseline_record(domain: Domain, result: OmplResult, descent: DescentConfig) -> dict:
    """An OMPL baseline's record: it succeeds when its path is exact and passes the neural
    paths' certification (``uncertified``: exact, but refused by it)."""
    certified = result.exact and first_invalid_segment(
        domain, result.path, descent.certify_subdivision, descent.certify_proof) is None
    return {"success": bool(certified), "length": result.length if certified else float("inf"),
            "seconds": result.seconds, "uncertified": bool(result.exact and not certified)}


def _summary(method: str, recs: list[dict], best: np.ndarray,
             ref: np.ndarray | None) -> MethodSummary:
    ok = np.array([r["success"] for r in recs])
    length = np.array([r["length"] for r in recs])
    seconds = np.array([r["seconds"] for r in recs])
    use = ok & np.isfinite(best)
    ratio = length[use] / best[use]
    pct = lambda a, q: float(np.percentile(a, q)) if len(a) else float("nan")  # noqa: E731
    ref_ratio = None
    if ref is not None:
        good = ok & np.isfinite(ref) & (ref > 1e-6)
        ref_ratio = pct(length[good] / ref[good], 50)
    return MethodSummary(method=method, success_rate=float(ok.mean()),
                         median_length_ratio=pct(ratio, 50), p95_length_ratio=pct(ratio, 95),
                         median_seconds=pct(seconds, 50), p95_seconds=pct(seconds, 95),
                         median_reference_ratio=ref_ratio,
                         repairs=int(sum(r.get("repaired", False) for r in recs)))
