"""The ``levers`` runner: raw certified success of the pure descent per lever (issue 15 on;
evaluation/levers.py), on the same held-out queries, for one robot. Per lever and training
seed: train (banks and data cached, so every lever sees the same uniform bank and the same K
paths), plan the held-out random free starts by raw batched descent, certified with the
proof; hybrid (OMPL repair) on the failures; the sliding descent beside the pure one; failure
reasons and how far from the goal each failed path was cut; self-consistency (raw success from
the starts of the field's own K data paths); median length over the best certified OMPL path
(RRT-Connect + simplify, planned once per query set, OUT/ompl_reference.json); planar2: mean
|Δd| against FMM. One JSON per lever (``LEVER@seedS`` for another training seed) under OUT,
reused while its configuration is unchanged; then OUT/<robot>.{md,png} over every row in OUT.
With ``rules``, each stopping rule goes to OUT/RULE and OUT/seeds.{md,json,png} give raw
success per seed and rule (issue 28)."""

from __future__ import annotations

import json
import shutil
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from cspace_geodesic.core.atomic_io import write_atomic, write_json
from cspace_geodesic.core.errors import InputError
from cspace_geodesic.core.provenance import capture, cli_rerun_command, stamped
from cspace_geodesic.domains.certification import first_invalid_segment
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.evaluation.levers import (
    LEVERS,
    LeverConfig,
    held_out_queries,
    lever_configs,
    lever_parts,
    refine_config,
    row_key,
)
from cspace_geodesic.evaluation.problem_queries import cut_goal_distance
from cspace_geodesic.evaluation.query_summary import median
from cspace_geodesic.evaluation.robot_metrics import fmm_metrics
from cspace_geodesic.planning.descent_check import validator_for
from cspace_geodesic.planning.planner import NeuralPlanner
from cspace_geodesic.planning.refine import refined_run
from cspace_geodesic.planning.results import DescentConfig
from cspace_geodesic.reference.ompl import OmplConfig, OmplPlanner
from cspace_geodesic.training.robot import train_robot

TARGET = 0.95
"""planar2's raw-success target (issue 15), the line in the seeds figure."""


@dataclass(frozen=True)
class Config:
    """One robot's lever rows: which levers, seeds and rules, on how many held-out queries."""

    robot: str
    """Robot config, e.g. robots/panda.toml."""
    levers: tuple[str, ...] = LEVERS
    """Levers to measure (evaluation/levers.py)."""
    queries: int = 100
    """Held-out random starts."""
    train_seeds: tuple[int, ...] = ()
    """Training seeds, one row each (empty: the settings' train_seed)."""
    rules: tuple[str, ...] = ()
    """Stopping rules, each in OUT/RULE, with the seeds table (empty: the settings' one, in OUT)."""
    no_hybrid: bool = False
    """Skip the OMPL repair of failed descents (the slowest part of a lever)."""
    summary_only: bool = False
    """Run nothing: tabulate the rows in OUT."""
    settings: LeverConfig = field(default_factory=LeverConfig)
    """The settings the levers are made under."""

    def __post_init__(self) -> None:
        for lever in self.levers:
            lever_parts(lever)
        if self.queries < 1:
            raise InputError(f"queries must be >= 1, got {self.queries}")
        if self.rules and len(self.levers) != 1:
            raise InputError(f"rules {list(self.rules)}: the seeds table is of one lever, got "
                             f"levers {list(self.levers)}")
        bad = sorted(set(self.rules) - {"paper", "fit"})
        if bad:
            raise InputError(f"rules {bad}: expected 'paper' or 'fit'")


def row_file(out: Path, lever: str, seed: int, queries_seed: int) -> Path:
    """Where the row of ``lever`` trained with ``seed`` goes (the queries' seed: LEVER.json)."""
    return out / (f"{lever}.json" if seed == queries_seed else f"{lever}@seed{seed}.json")


def ompl_reference(domain: CSpaceDomain, starts: np.ndarray, goal: np.ndarray,
                   descent: DescentConfig, seed: int) -> list[float]:
    """The certified RRT-Connect + simplify length of each query (inf when none)."""
    ompl = OmplPlanner(domain)
    lengths = []
    for k, s in enumerate(tqdm(starts, desc="OMPL reference", leave=False)):
        r = ompl.plan(s, goal, OmplConfig(planner="RRTConnect", budget=5.0, simplify=0.5,
                                          seed=seed * 7919 + k))
        ok = r.exact and first_invalid_segment(domain, r.path, descent.certify_subdivision,
                                               descent.certify_proof) is None
        lengths.append(r.length if ok else float("inf"))
    return lengths


def evaluate(settings: LeverConfig, lever: str, domain: CSpaceDomain, starts: np.ndarray,
             best: np.ndarray, no_hybrid: bool, workers: int) -> dict:
    """Train and measure one lever."""
    config, train, descent = lever_configs(settings, lever)
    run = train_robot(domain, config, train, workers=workers, progress=True,
                      validator=validator_for(domain, domain.robot.goal, train))
    if "refine" in lever_parts(lever):
        run = refined_run(run, train, refine_config(settings, lever), descent)
    field, seconds, refined = run.field, run.seconds, run.refine
    planner = NeuralPlanner(field, descent)
    goal = field.goal
    t0 = time.perf_counter()
    raw = planner.plan_batch(starts)
    plan_seconds = time.perf_counter() - t0
    hybrid = None if no_hybrid else [
        r if r.success else planner.plan_hybrid(s, raw=r)
        for s, r in zip(tqdm(starts, desc="hybrid", leave=False), raw, strict=True)]
    slid = NeuralPlanner(field, replace(descent, slide=True)).plan_batch(starts)
    own = np.array([p[0] for p in run.data.paths[:config.data.paths]])
    self_ok = [r.success for r in planner.plan_batch(own)]
    failures: dict[str, int] = {}
    cut = []
    for r in raw:
        if r.failure:
            failures[r.failure.value] = failures.get(r.failure.value, 0) + 1
            cut.append(cut_goal_distance(r, goal))
    ratios = [r.length / b for r, b in zip(raw, best, strict=True) if r.success and np.isfinite(b)]
    row = {"lever": lever, "raw_success": float(np.mean([r.success for r in raw])),
           "hybrid_success": None if hybrid is None else float(np.mean([r.success
                                                                         for r in hybrid])),
           "slide_success": float(np.mean([r.success for r in slid])),
           "failures": failures, "failure_goal_distance_median": median(cut),
           "failure_goal_distances": cut,
           "self_consistency": float(np.mean(self_ok)), "self_consistency_of": len(self_ok),
           "median_length_ratio": median(ratios),
           "data_paths": run.data.n_paths, "data_points": run.data.n_points,
           "seconds": seconds, "plan_seconds_per_query": plan_seconds / len(starts),
           "iterations": run.result.iterations, "refine_rounds": refined}
    if domain.dim <= 2:
        m = fmm_metrics(field)
        row["mean_distance_relative"] = m.mean_distance_relative
    return row


def _percent(value: float | None) -> str:
    return "–" if value is None else f"{100 * value:.0f}%"


def markdown(robot: str, rows: list[dict], queries: int) -> str:
    fmm = any("mean_distance_relative" in r for r in rows)
    commands = list(dict.fromkeys(r["command"] for r in rows))
    head = ("| lever | raw | hybrid | sliding | failures | cut: median distance to goal (rad) | "
            "self-consistency | median len / best OMPL | data + train (min) |"
            + (" mean abs error vs FMM |" if fmm else ""))
    lines = [f"# {robot}: raw certified success per lever ({queries} held-out queries)", "",
             "Re-run (the rows came from these commands, seed in each; a row is reused while "
             "its configuration is unchanged):", "", *[f"- `{c}`" for c in commands], "",
             head, "|---" * (9 + fmm) + "|"]
    for r in rows:
        minutes = sum(r["seconds"].get(k, 0.0) for k in ("bank", "data", "train", "refine")) / 60
        cut = r["failure_goal_distance_median"]
        ratio = r["median_length_ratio"]
        lines.append(
            f"| {r['lever']} | {100 * r['raw_success']:.0f}% | {_percent(r['hybrid_success'])} "
            f"| {100 * r['slide_success']:.0f}% | {r['failures'] or '–'} | "
            f"{'–' if cut is None else f'{cut:.2f}'} | "
            f"{100 * r['self_consistency']:.0f}% of {r['self_consistency_of']} | "
            f"{'–' if ratio is None else f'{ratio:.3f}'} | {minutes:.1f} |"
            + (f" {100 * r['mean_distance_relative']:.2f}% |" if fmm else ""))
    return "\n".join(lines) + "\n"


def figure(path: Path, robot: str, rows: list[dict]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.2))
    x = np.arange(len(rows))
    ax.bar(x - 0.2, [100 * r["raw_success"] for r in rows], 0.4, label="raw")
    ax.bar(x + 0.2, [100 * r["self_consistency"] for r in rows], 0.4, label="self-consistency")
    ax.axhline(95, color="k", lw=0.8, ls="--")
    ax.set_xticks(x, [r["lever"] for r in rows])
    ax.set_ylabel("certified success (%)")
    ax.set_ylim(0, 100)
    ax.set_title(f"{robot}: pure descent per lever")
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def all_rows(out: Path) -> list[dict]:
    """Every lever row in ``out`` (this and earlier invocations): the default levers in their
    order, then the others by name."""
    rows = [json.loads(f.read_text()) for f in sorted(out.glob("*.json"))
            if f.name != "ompl_reference.json"]
    order = {lever: k for k, lever in enumerate(LEVERS)}
    return sorted(rows, key=lambda r: (order.get(r["lever"], len(LEVERS)), r["lever"]))


def seeds_summary(out: Path, lever: str, seeds: list[int], rules: tuple[str, ...],
                  queries_seed: int = 0) -> dict:
    """Per rule: the raw success of every seed whose row exists, and its spread
    (``queries_seed``: the held-out queries' seed, whose row is LEVER.json)."""
    result: dict = {"lever": lever, "rules": {}}
    for rule in rules:
        files = {s: row_file(out / rule, lever, s, queries_seed) for s in seeds}
        rows = {s: json.loads(f.read_text()) for s, f in files.items() if f.is_file()}
        raw = [rows[s]["raw_success"] for s in sorted(rows)]
        result["rules"][rule] = {
            "seeds": sorted(rows), "raw_success": raw,
            "self_consistency": [rows[s]["self_consistency"] for s in sorted(rows)],
            "train_minutes": [rows[s]["seconds"]["train"] / 60 for s in sorted(rows)],
            "median": float(np.median(raw)) if raw else None,
            "worst": float(min(raw)) if raw else None,
            "at_target": int(sum(r >= TARGET for r in raw)),
        }
    return result


def seeds_markdown(robot: str, result: dict, command: str) -> str:
    lines = [f"# {robot}: raw certified success over seeds, the paper's rule against the fit "
             f"rule (lever {result['lever']})", "", f"Re-run: `{command}`", "",
             "| rule | seeds | raw success per seed (%) | median | worst | seeds ≥ 95 % | "
             "train min (median) |", "|---|---|---|---|---|---|---|"]
    for rule, r in result["rules"].items():
        if not r["seeds"]:
            continue
        per_seed = " / ".join(f"{100 * v:.0f}" for v in r["raw_success"])
        lines.append(f"| {rule} | {len(r['seeds'])} | {per_seed} | {100 * r['median']:.0f}% | "
                     f"{100 * r['worst']:.0f}% | {r['at_target']} | "
                     f"{np.median(r['train_minutes']):.1f} |")
    return "\n".join(lines) + "\n"


def seeds_figure(path: Path, robot: str, result: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.2))
    for k, (rule, r) in enumerate(result["rules"].items()):
        jitter = np.linspace(-0.12, 0.12, max(len(r["seeds"]), 1))[:len(r["seeds"])]
        ax.scatter(k + jitter, [100 * v for v in r["raw_success"]], s=18, label=rule)
    ax.axhline(100 * TARGET, color="k", lw=0.8, ls="--")
    ax.set_xticks(range(len(result["rules"])), [f"{r} rule" for r in result["rules"]])
    ax.set_ylabel("raw certified success (%)")
    ax.set_ylim(0, 102)
    ax.set_title(f"{robot}: one dot per seed ({result['lever']})")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def lever_rows(config: Config, settings: LeverConfig, out: Path, command: str,
               workers: int) -> list[dict]:
    """Train and measure every lever not stored in ``out`` under ``settings``; the rows."""
    domain = CSpaceDomain.from_toml(Path(config.robot))
    out.mkdir(parents=True, exist_ok=True)
    starts = held_out_queries(domain, config.queries, settings.seed)
    goal = domain.robot.goal
    ref_file = out / "ompl_reference.json"
    ref = json.loads(ref_file.read_text()) if ref_file.is_file() else None
    if ref is None or ref["starts"] != starts.tolist():
        best = ompl_reference(domain, starts, goal, DescentConfig(), settings.seed)
        write_json(ref_file, stamped({"starts": starts.tolist(), "best_length": best},
                                     {"robot": domain.name, "queries": config.queries,
                                      "seed": settings.seed}))
    else:
        best = ref["best_length"]
    best_arr = np.array(best, dtype=float)
    rows = []
    for lever in config.levers:
        data, train, descent = lever_configs(settings, lever)
        configs = {"data": data, "train": train, "descent": descent,
                   "queries": config.queries, "robot": domain.name}
        if "refine" in lever_parts(lever):
            configs["refine"] = refine_config(settings, lever)
        key = row_key(configs)
        file = row_file(out, lever, settings.train_seed, settings.seed)
        stored = json.loads(file.read_text()) if file.is_file() else {}
        if stored.get("key") == key and (config.no_hybrid
                                         or stored["hybrid_success"] is not None):
            row = stored
        else:
            print(f"[{domain.name}] lever {lever} ...", flush=True)
            row = {**evaluate(settings, lever, domain, starts, best_arr, config.no_hybrid,
                              workers), "lever": file.stem, "key": key, "command": command}
            row = stamped(row, configs)
            write_json(file, row)
        print(f"[{domain.name}] {lever}: raw {100 * row['raw_success']:.0f}%, hybrid "
              f"{_percent(row['hybrid_success'])}, self-consistency "
              f"{100 * row['self_consistency']:.0f}%", flush=True)
        rows.append(row)
    return rows


def write_tables(out: Path, robot: str, queries: int) -> str:
    """OUT/<robot>.{md,png} over every lever row in OUT; the markdown."""
    rows = all_rows(out)
    text = markdown(robot, rows, queries)
    write_atomic(out / f"{robot}.md", lambda tmp: tmp.write_text(text))
    figure(out / f"{robot}.png", robot, rows)
    return text


def share_reference(out: Path, rules: tuple[str, ...]) -> None:
    """Copy the OMPL reference of the queries into every rule's folder that lacks it (each
    rule's rows are measured on the same queries; lever_rows recomputes it where they differ)."""
    found = [out / r / "ompl_reference.json" for r in rules
             if (out / r / "ompl_reference.json").is_file()]
    for rule in rules:
        target = out / rule / "ompl_reference.json"
        if found and not target.is_file():
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(found[0], target)


def run(config: Config, out: Path, workers: int = 1, ray_address: str | None = None) -> int:
    """Every (rule, training seed, lever) row not yet in OUT, then the tables; exit status 0."""
    capture()
    torch.set_num_threads(1)
    command = cli_rerun_command()
    robot = Path(config.robot).stem
    base = config.settings
    seeds = config.train_seeds or (base.train_seed,)
    folders = [(out / rule, replace(base, convergence=rule)) for rule in config.rules] or [
        (out, base)]
    for folder, settings in folders:
        share_reference(out, config.rules)
        if not config.summary_only:
            for seed in tqdm(seeds, desc="training seeds", disable=len(seeds) == 1):
                lever_rows(config, replace(settings, train_seed=seed), folder, command, workers)
        if any(folder.glob("*.json")):
            print(write_tables(folder, robot, config.queries))
    if config.rules:  # one lever (Config checks it)
        result = seeds_summary(out, config.levers[0], list(seeds), config.rules, base.seed)
        write_json(out / "seeds.json", stamped({**result, "command": command},
                                               {"robot": robot, "seeds": list(seeds)}))
        text = seeds_markdown(robot, result, command)
        write_atomic(out / "seeds.md", lambda tmp: tmp.write_text(text))
        seeds_figure(out / "seeds.png", robot, result)
        print(text)
    return 0
