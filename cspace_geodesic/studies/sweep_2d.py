"""The 2D paper studies: training runs on polygons swept over domains, data sizes, noise
levels, seeds, variants and training levers, run through ``run_parallel`` (process pool or Ray),
resumed from the records already under ``out``, and tabulated (sweep_report.py).

The ablation studies (quantity, noise, validation, recheck, capability) are trials of
evaluation/ablation.py (``out/trials/ID.json``, the id ending in the configuration's hash);
'options', 'robustness' and 'error-map' train with the fit rule (robustness.py). Every summary
JSON carries ``runs``: one row per training run in one format (``run_row``).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from tqdm.auto import tqdm

from cspace_geodesic.core.atomic_io import write_atomic, write_json
from cspace_geodesic.core.errors import InputError
from cspace_geodesic.core.parallel import run_parallel
from cspace_geodesic.core.provenance import capture, stamped
from cspace_geodesic.evaluation import robustness, sweep_report
from cspace_geodesic.evaluation.ablation import (
    VARIANTS,
    Trial,
    load_record,
    run_sweep,
    sample_goal,
    trial_path,
)

STUDIES = ("quantity", "noise", "validation", "recheck", "capability", "options", "robustness",
           "error-map")
CAPABILITIES = ("default", "avx2", "avx512")
"""Values ``ATEN_CPU_CAPABILITY`` accepts (a CPU runs those it supports and the ones below)."""


@dataclass(frozen=True)
class Config:
    """One 2D study: what it sweeps and which table it writes."""

    study: str = "quantity"
    """What runs and which results it writes (module docstring; README of experiments/paper)."""
    domains: tuple[str, ...] = ("non_convex",)
    """Built-in domains, or robustness.GOALS names for 'robustness' and 'error-map'."""
    sizes: tuple[int | str, ...] = (10,)
    """Exact data points per run; "inf" is the infinite-data mode."""
    noises: tuple[float, ...] = (0.0,)
    """Noise levels η of the data."""
    seeds: tuple[int, ...] = tuple(range(12))
    """Seeds (an ablation trial's seed draws its goal, data, noise, batches and weights)."""
    variants: tuple[str, ...] = ("faithful",)
    """Ablation trial variants: 'faithful' (paper), 'improved' (farthest-point data), 'speed'."""
    levers: tuple[str, ...] = ()
    """robustness.LEVERS names: the fit rule with them ('options': one row each, 'faithful'
    none; 'robustness': each against the plain fit rule; 'error-map': the lever's run)."""
    max_iterations: int = 10_000
    """Ablation trials' iteration cap."""
    min_iterations: int = 1000
    """Ablation trials' minimum iterations."""
    capabilities: tuple[str, ...] = ("avx512", "avx2")
    """'capability': torch CPU capabilities, each run in a process of its own."""
    paper_tables: str = ""
    """The paper's numbers (JSON, e.g. experiments/paper/paper_tables.json); "" compares none."""
    report_only: bool = False
    """Tabulate the runs already finished under ``out``; train nothing."""
    legacy_ids: bool = False
    """With report_only: read a trial's record saved under its id without configuration hash
    where there is one (the records of the committed quantity and noise tables)."""
    figure: bool = True
    """Draw the study's figure (quantity, noise, robustness)."""
    data: tuple[int | None, ...] = field(init=False, repr=False, compare=False)
    """``sizes`` as trial data sizes (None: infinite)."""

    def __post_init__(self) -> None:
        def bad(name: str, value: Any, want: str) -> InputError:
            return InputError(f"sweep-2d config: field {name!r} = {value!r}; expected {want}")

        if self.study not in STUDIES:
            raise bad("study", self.study, f"one of {list(STUDIES)}")
        named = set(robustness.GOALS) if self.study in ("robustness", "error-map") else None
        for d in self.domains:
            if not isinstance(d, str) or (named is not None and d not in named):
                raise bad("domains", d, f"one of {sorted(named or ['a built-in domain'])}")
        for s in self.sizes:
            if s != "inf" and (not isinstance(s, int) or isinstance(s, bool) or s < 0):
                raise bad("sizes", s, 'integers >= 0 or "inf"')
        object.__setattr__(self, "data", tuple(None if s == "inf" else s for s in self.sizes))
        for eta in self.noises:
            if not isinstance(eta, int | float) or isinstance(eta, bool) or eta < 0:
                raise bad("noises", eta, "numbers >= 0")
        object.__setattr__(self, "noises", tuple(float(e) for e in self.noises))
        for s in self.seeds:
            if not isinstance(s, int) or isinstance(s, bool) or s < 0:
                raise bad("seeds", s, "integers >= 0")
        for v in self.variants:
            if v not in VARIANTS:
                raise bad("variants", v, f"one of {list(VARIANTS)}")
        for lever in self.levers:
            if lever not in robustness.LEVERS and lever != "faithful":
                raise bad("levers", lever, f"one of {sorted(robustness.LEVERS)}")
        for c in self.capabilities:
            if c not in CAPABILITIES:
                raise bad("capabilities", c, f"one of {list(CAPABILITIES)}")
        if not 1 <= self.min_iterations <= self.max_iterations:
            raise bad("min_iterations", self.min_iterations, "1 <= min <= max_iterations")
        if not (self.domains and self.sizes and self.noises and self.seeds and self.variants):
            raise bad("domains/sizes/noises/seeds/variants", "[]", "non-empty lists")


def trials(config: Config) -> list[Trial]:
    """The ablation trials the config sweeps (domain, variant, size, noise, seed order)."""
    return [Trial(d, n, eta, s, v, config.max_iterations, config.min_iterations)
            for d in config.domains for v in config.variants for n in config.data
            for eta in config.noises for s in config.seeds]


def run_row(domain: str, data: int | None, noise: float, seed: int, variant: str,
            metrics: dict, iterations: int, seconds: float) -> dict[str, Any]:
    """The one row format of every study's ``runs``: a training run and its errors."""
    return {"domain": domain, "data": data, "noise": noise, "seed": seed, "variant": variant,
            "iterations": iterations, "seconds": seconds, "metrics": metrics}


def trial_row(rec: dict) -> dict[str, Any]:
    t = rec["trial"]
    return run_row(t["domain"], t["data_size"], t["noise"], t["seed"], t["variant"],
                   rec["metrics"], rec["train"]["iterations"], rec["seconds"])


def sweep(config: Config, ts: list[Trial], out: Path, workers: int,
          ray_address: str | None) -> list[dict]:
    """The trials' records: run (those unfinished) or, with report_only, the finished ones."""
    if not config.report_only:
        return run_sweep(ts, out, workers=workers, ray_address=ray_address)
    found = []
    for t in ts:
        rec = load_record(out / "trials" / f"{t.name}.json") if config.legacy_ids else None
        rec = rec or load_record(trial_path(out, t))
        if rec is not None:
            found.append(rec)
    return found


def write_text(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, lambda tmp: tmp.write_text(text))


def write_summary(path: Path, summary: dict, config: Config, runs: list[dict]) -> None:
    write_json(path, stamped({**summary, "runs": runs}, asdict(config)))


def run(config: Config, out: Path, workers: int = 1, ray_address: str | None = None) -> int:
    """Run the study; 0, or 1 when a run failed."""
    capture()
    out = Path(out)
    paper = json.loads(Path(config.paper_tables).read_text()) if config.paper_tables else {}
    return STUDY_RUNNERS[config.study](config, out, workers, ray_address, paper)


def _failed(records: list[dict]) -> int:
    return int(any(r.get("status") != "ok" for r in records))


def _table(config: Config, out: Path, workers: int, ray: str | None, paper: dict) -> int:
    """'quantity' and 'noise': the trials, their table, summary and figure."""
    start = time.perf_counter()
    records = sweep(config, trials(config), out, workers, ray)
    variant = config.variants[0]
    make = sweep_report.quantity if config.study == "quantity" else sweep_report.noise
    text, summary = make(records, variant, paper)
    summary.update(sweep_seconds_this_run=time.perf_counter() - start,
                   machine=sweep_report.machine())
    stem = out / f"{config.study}_{variant}"
    write_text(stem.with_suffix(".md"), text)
    write_summary(stem.with_suffix(".json"), summary, config,
                  [trial_row(r) for r in sweep_report.ok(records)])
    if config.figure and records:
        import matplotlib

        matplotlib.use("Agg")
        if config.study == "quantity":
            sweep_report.quantity_figure(records, variant, paper, stem.with_suffix(".png"))
        else:
            sweep_report.noise_figure(records, stem.with_suffix(".png"))
    print(text)
    return _failed(records)


def _validation(config: Config, out: Path, workers: int, ray: str | None, paper: dict) -> int:
    """Soner condition against the speed model: the table (its contour figure retrains one
    seed: experiments/paper/figures.py)."""
    start = time.perf_counter()
    records = sweep(config, trials(config), out, workers, ray)
    text, summary = sweep_report.validation(records, sweep_report.study_command())
    summary.update(machine=sweep_report.machine(), seconds=time.perf_counter() - start)
    write_text(out / "validation_speed_vs_soner.md", text)
    write_summary(out / "validation_speed_vs_soner.json", summary, config,
                  [trial_row(r) for r in sweep_report.ok(records)])
    print(text)
    return _failed(records)


def _recheck(config: Config, out: Path, workers: int, ray: str | None, paper: dict) -> int:
    """Today's trainer against the committed trials (saved under ids without hash)."""
    ts = trials(config)
    records = sweep(config, ts, out, workers, ray)
    by_id = {r["id"]: r for r in records}
    pairs: dict[int, list] = {}
    for t in ts:
        new, old = by_id.get(t.id), load_record(out / "trials" / f"{t.name}.json")
        if new is not None and new.get("status") == "ok" and old is not None:
            pairs.setdefault(t.data_size, []).append((t.seed, old["metrics"], new["metrics"]))
    text, summary = sweep_report.recheck(pairs, config.domains[0], list(config.seeds),
                                         sweep_report.study_command())
    write_text(out / "ablation_recheck.md", text)
    write_summary(out / "ablation_recheck.json", summary, config,
                  [trial_row(r) for r in sweep_report.ok(records)])
    print(text)
    return _failed(records)


def _capability(config: Config, out: Path, workers: int, ray: str | None, paper: dict) -> int:
    """The trials once per torch CPU capability (a child process each: torch reads
    ``ATEN_CPU_CAPABILITY`` once, when it loads), then their spread."""
    folder = out / "cross_capability"
    if not config.report_only:
        for cap in config.capabilities:
            env = {**os.environ, "ATEN_CPU_CAPABILITY": cap, "OMP_NUM_THREADS": "1"}
            cmd = [sys.executable, "-m", __name__, cap, str(folder / cap.upper()), str(workers),
                   ray or "", json.dumps(asdict(config))]
            subprocess.run(cmd, env=env, check=True)
    ts = trials(config)
    names = {n: f"{config.domains[0]}, {n} points" for n in config.data}
    per_cap = {c.upper(): {names[n]: [load_record(trial_path(folder / c.upper(), t))
                                      for t in ts if t.data_size == n] for n in config.data}
               for c in config.capabilities}
    committed = {names[n]: [load_record(out / "trials" / f"{t.name}.json")
                            for t in ts if t.data_size == n] for n in config.data}
    rows = sweep_report.capability_rows(per_cap, committed)
    command = sweep_report.study_command()
    write_text(out / "cross_capability.md",
               sweep_report.capability(rows, command, len(config.seeds)))
    runs = [trial_row(r) for recs in per_cap.values() for rs in recs.values() for r in rs if r]
    write_summary(out / "cross_capability.json", {"rows": rows, "command": command}, config,
                  runs)
    print((out / "cross_capability.md").read_text())
    return 0


def _capability_child(cap: str, folder: str, workers: str, ray: str, config_json: str) -> None:
    """The child of ``_capability``: check torch holds ``cap``, then sweep the trials."""
    import torch

    got = torch.backends.cpu.get_cpu_capability()
    if got.lower() != cap.lower():
        raise SystemExit(f"ATEN_CPU_CAPABILITY={cap}: torch runs {got} (this CPU does not "
                         f"support {cap})")
    values = json.loads(config_json)
    values.pop("data", None)
    config = Config(**{k: tuple(v) if isinstance(v, list) else v for k, v in values.items()})
    capture()
    run_sweep(trials(config), Path(folder), workers=int(workers), ray_address=ray or None)


def option_run(job: tuple[str, int, str, int]) -> dict[str, Any]:
    """One physics-level run (domain, size, lever, seed): the fit rule with the lever, the goal
    drawn from the seed as in the ablation."""
    from cspace_geodesic.domains.loading import load_domain
    from cspace_geodesic.field.config import TrainConfig
    from cspace_geodesic.training.polygon import train_polygon

    domain, size, lever, seed = job
    start = time.perf_counter()
    r = train_polygon(load_domain(domain), sample_goal(domain, seed), size, 0.0,
                      TrainConfig(seed=seed, **robustness.LEVERS.get(lever, {})), progress=False)
    return run_row(domain, size, 0.0, seed, lever, r.metrics.to_json(), r.result.iterations,
                   time.perf_counter() - start)


def _options(config: Config, out: Path, workers: int, ray: str | None, paper: dict) -> int:
    """The physics-only (or few-data) training levers: one row per lever and seed."""
    path = out / "physics_only_options.json"
    jobs = [(config.domains[0], config.data[0], lever, s) for lever in config.levers
            for s in config.seeds]
    runs, failed = [], 0
    if config.report_only and path.exists():  # its rows, as the JSON has them
        keys = {"option", "seed", "iterations"}
        runs = [run_row(config.domains[0], config.data[0], 0.0, r["seed"], r["option"],
                        {k: v for k, v in r.items() if k not in keys}, r["iterations"],
                        r.get("seconds")) for r in json.loads(path.read_text())["rows"]]
    outcomes = [] if config.report_only else run_parallel(option_run, jobs, workers, ray)
    for o in tqdm(outcomes, total=len(jobs), desc="options", disable=config.report_only):
        if o.ok:
            runs.append(o.value)
        else:
            failed += 1
            print(f"{o.task}: failed\n{o.error}", flush=True)
    order = {(j[2], j[3]): i for i, j in enumerate(jobs)}
    runs.sort(key=lambda r: order.get((r["variant"], r["seed"]), len(order)))
    rows = [{"option": r["variant"], "seed": r["seed"], "iterations": r["iterations"],
             **r["metrics"]} for r in runs]
    for r in rows:
        print(f"{r['option']:>34} seed {r['seed']}: e_distance {r['e_distance']:.3f} "
              f"e_boundary {r['e_boundary']:.3f} ({r['iterations']} it)")
    options = {lever: robustness.LEVERS.get(lever, {}) for lever in config.levers}
    write_summary(path, {"domain": config.domains[0], "data": config.data[0], "options": options,
                         "rows": rows}, config, runs)
    return int(failed > 0)


def _robustness_jobs(config: Config) -> list[tuple[str, int, int]]:
    return [(d, n, s) for n in config.data for d in config.domains for s in config.seeds]


def _train_records(fn, jobs: list[tuple], desc: str, workers: int, ray: str | None) -> int:
    """``fn`` over ``jobs`` (parallel), a line per record; the number that failed."""
    failed = 0
    bar = tqdm(total=len(jobs), desc=desc)
    for o in run_parallel(fn, jobs, workers, ray):
        rec = o.value if o.ok else {"error": o.error}
        failed += "error" in rec
        bar.update(1)
        print(f"{o.task[1:]}: " + (f"failed: {rec['error']}" if "error" in rec else
                                    f"max error {rec['fit']['metrics']['e_distance']:.3f}"),
              flush=True)
    bar.close()
    return failed


def _robustness(config: Config, out: Path, workers: int, ray: str | None, paper: dict) -> int:
    """Fit rule against the paper's rule over seeds (every record under out/records/), or,
    with levers, the fit rule with each lever against the plain fit rule."""
    jobs = _robustness_jobs(config)
    command = sweep_report.study_command()
    failed = 0
    for lever in config.levers:
        todo = [(out, *j, lever) for j in jobs
                if not robustness.record_path(out, *j, lever).exists()]
        if todo and not config.report_only:
            failed += _train_records(robustness.run_lever, todo, lever, workers, ray)
        # every record of the lever there (the config's first, in its order), so runs split
        # over domains or seeds leave the whole table
        recorded = [json.loads(f.read_text()) for f in
                    sorted((out / f"records-{lever}").glob("*.json"))]
        done = list(dict.fromkeys(
            [j for j in jobs if robustness.record_path(out, *j, lever).exists()]
            + [(r["domain"], r["data"], r["seed"]) for r in recorded]))
        table = robustness.lever_table(out, lever, done)
        write_text(out / f"variant-{lever}.md",
                   f"# The fit rule against the fit rule with `{lever}` "
                   f"({robustness.LEVERS[lever]})\n\nRe-run: `{command}` (records in "
                   f"records-{lever}/). 'found': max error <= {robustness.GOOD}.\n\n" + table)
        print(table)
    if config.levers:
        return int(failed > 0)
    todo = [(out, *j) for j in jobs if not robustness.record_path(out, *j).exists()]
    if todo and not config.report_only:
        failed += _train_records(robustness.run_rules, todo, "robustness", workers, ray)
    # every record there, so runs split over domains or seeds leave the whole table
    records = [json.loads(f.read_text()) for f in sorted((out / "records").glob("*.json"))]
    bad = [r for r in records if "error" in r]
    records = [r for r in records if "error" not in r]
    summary, table = robustness.summarise(records)
    summary["failed"] = bad
    if bad:
        table += ("\nFailed runs (training diverged past its rollbacks): " + ", ".join(
            f"{r['domain']} n={r['data']} seed {r['seed']}" for r in bad) + "\n")
    runs = [run_row(r["domain"], r["data"], 0.0, r["seed"], rule, r[rule]["metrics"],
                    r[rule]["iterations"], r[rule]["seconds"])
            for r in records for rule in ("paper", "fit")]
    write_summary(out / "summary.json", summary, config, runs)
    write_text(out / "summary.md",
               "# Robustness over seeds: the paper's stopping rule against the fit rule\n\n"
               f"Re-run: `{command}` (records kept in records/; delete them to retrain). "
               f"'found': seeds with max error <= {robustness.GOOD}.\n\n" + table)
    if config.figure and records:
        robustness.figure(records, out / "robustness.png")
    print(table)
    return int(failed > 0)


def error_map_job(job: tuple[str, int, int, str | None, Path, str, dict]) -> dict:
    from cspace_geodesic.evaluation.error_map import map_errors

    return map_errors(*job)


def _error_map(config: Config, out: Path, workers: int, ray: str | None, paper: dict) -> int:
    """Each (domain, size, seed[, lever]) robustness run retrained and mapped."""
    command = sweep_report.study_command()
    jobs = [(d, n, s, lever, out, command, asdict(config)) for d in config.domains
            for n in config.data for s in config.seeds for lever in (config.levers or (None,))]
    failed = 0
    for o in run_parallel(error_map_job, jobs, workers, ray):
        failed += not o.ok
        print(f"{o.task[:4]}: " + (f"max |error| {o.value['max_abs']:.3f}" if o.ok
                                    else f"failed\n{o.error}"), flush=True)
    return int(failed > 0)


STUDY_RUNNERS = {"quantity": _table, "noise": _table, "validation": _validation,
                 "recheck": _recheck, "capability": _capability,
                 "options": _options, "robustness": _robustness, "error-map": _error_map}
"""study -> the function that runs it (config, out, workers, ray address, paper tables)."""


if __name__ == "__main__":
    _capability_child(*sys.argv[1:6])
