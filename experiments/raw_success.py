"""Raw certified success of the pure descent per lever (issue 15), on the same held-out queries.

Run (the committed tables; seed 0):
    OMP_NUM_THREADS=1 .venv/bin/python experiments/raw_success.py robots/planar2.toml
    OMP_NUM_THREADS=1 .venv/bin/python experiments/raw_success.py robots/ur5.toml \
        --path-planner RRTConnect --path-budget 20
    OMP_NUM_THREADS=1 .venv/bin/python experiments/raw_success.py robots/panda.toml \
        --path-planner RRTConnect --path-budget 20

Levers (``--levers``; default the seven below, in this order): ``baseline`` is the uniform banks
and the K data paths with the descent not projected on the limits; every other lever is a
``+``-joined set of
- ``project``: the descent projected onto the joint-limit box (planning/steps.py), implied by
  all the others;
- ``region``: goal-region banks (samples/goal_region.py) supplying a share of every batch;
- ``shell``: short RRT-Connect data paths from a shell around the goal (data/goal_paths.py);
- ``margin``: the free space shrunk by a workspace margin (samples/margin.py);
- ``pairmargin``: the margin per robot-object–obstacle pair, each capped at half the
  ``--pair-quantile`` of the pair's distance over free configurations (``PairMargin``);
- ``nolimits``: Soner points of obstacles only, none on the joint-limit faces;
- ``dataweight``: the data loss weighted ``--data-weight`` (default 10) instead of 1, against
  the robots' Soner weight of 100;
- ``refine``: after training, rounds of refinement from failures (planning/refine.py): fresh
  random starts (not the held-out ones) planned, roadmap paths from the failed ones added as
  data, the field fine-tuned (``--refine-rounds``, ``--refine-starts``,
  ``--refine-iterations``);
- ``bellman``: the Bellman-consistency loss over certified local steps (training/bellman.py)
  weighted ``--bellman-weight``, step ``--bellman-step`` (fraction of the bounds' diagonal);
- ``graph``: dense distance-only labels near the goal from a checked graph, shortened through
  visible ancestors (data/goal_graph.py; ``--graph-nodes`` within ``--graph-radius``);
- ``rawgraph``: the same labels without the shortcuts (raw graph distances);
- ``descents``: with ``refine``, each round's failed descents also seed a bank of free and
  boundary samples along their final stretch (samples/descent_bank.py) that supplies
  ``--descent-share`` of every batch of the fine-tuning.

Per lever: train (banks and data cached, so every lever sees the same uniform bank and the same
K paths), plan the held-out random free starts (seed stream distinct from training's) by raw
batched descent, certified with the proof; hybrid (OMPL repair) on the failures; the sliding
descent (planning/steps.py, its own mode, reported beside the pure one); failure reasons
and how far from the goal each failed path was cut; self-consistency (raw success from the
starts of the field's own K data paths); median length over the best certified OMPL path
(RRT-Connect + simplify, planned once per query set); planar2: mean |Δd| against FMM. One JSON
per lever under OUT (default experiments/results/raw_success/<robot>/), written as it finishes
and reused when its configuration is unchanged (resumable); then <robot>.md and <robot>.png
tabulate every row in OUT, of this run and of earlier ones (each row's JSON has its command).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import time
from dataclasses import MISSING, fields, is_dataclass, replace
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from cspace_geodesic.core.atomic_io import write_atomic, write_json
from cspace_geodesic.core.provenance import capture, rerun_command, stamped
from cspace_geodesic.data.goal_graph import GoalGraphConfig
from cspace_geodesic.data.goal_paths import PathDataConfig, shell_paths_config
from cspace_geodesic.domains.certification import first_invalid_segment
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.evaluation.robot_metrics import fmm_metrics
from cspace_geodesic.field.config import TrainConfig
from cspace_geodesic.planning.planner import NeuralPlanner
from cspace_geodesic.planning.refine import RefineConfig, refined_run
from cspace_geodesic.planning.results import DescentConfig
from cspace_geodesic.reference.ompl import OmplConfig, OmplPlanner
from cspace_geodesic.samples.descent_bank import DescentBankConfig
from cspace_geodesic.samples.goal_region import GoalRegionConfig
from cspace_geodesic.samples.margin import MarginConfig
from cspace_geodesic.training.robot import ROBOT_TRAIN_CONFIG, RobotDataConfig, train_robot

ROOT = Path(__file__).resolve().parents[1]
LEVERS = ("baseline", "project", "region", "shell", "region+shell", "margin",
          "region+shell+margin")
PARTS = ("project", "region", "shell", "margin", "pairmargin", "nolimits", "dataweight", "refine",
         "descents", "bellman", "graph", "rawgraph")


def lever_parts(lever: str) -> set[str]:
    """The parts of a lever name (``baseline``: none), or argparse's error for a bad one."""
    if lever == "baseline":
        return set()
    parts = set(lever.split("+"))
    if not parts <= set(PARTS):
        raise argparse.ArgumentTypeError(f"lever {lever!r}: expected 'baseline' or a '+'-joined "
                                         f"set of {', '.join(PARTS)}")
    if "descents" in parts and "refine" not in parts:
        raise argparse.ArgumentTypeError(f"lever {lever!r}: 'descents' is a part of the "
                                         f"refinement; add '+refine'")
    return parts | {"project"}


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_arguments(p)
    return finish_args(p, p.parse_args(argv))


def add_arguments(p: argparse.ArgumentParser) -> None:
    """This script's options (the robot, the data, training and lever settings) on ``p``."""
    p.add_argument("robot", type=Path, help="robot config, e.g. robots/panda.toml")
    p.add_argument("--levers", nargs="+", default=list(LEVERS),
                   help="levers to measure (see the module docstring)")
    p.add_argument("--queries", type=int, default=100, help="held-out random starts")
    p.add_argument("--seed", type=int, default=0, help="seed of the held-out queries")
    p.add_argument("--train-seed", type=int, default=None,
                   help="seed of the banks, data paths and training (default: --seed); a "
                        "row of another seed is written as LEVER@seedS.json")
    p.add_argument("--iterations", type=int, default=4000, help="training iterations (fixed)")
    p.add_argument("--free", type=int, default=20_000, help="uniform free bank size")
    p.add_argument("--boundary", type=int, default=10_000, help="uniform boundary bank size")
    p.add_argument("--paths", type=int, default=10, help="data paths K")
    p.add_argument("--path-planner", default="RRTstar",
                   help="planner of the data paths: an OMPL planner (the committed rows) or "
                        "roadmap (train's default now)")
    p.add_argument("--path-budget", type=float, default=2.0, help="s per data path")
    p.add_argument("--max-failures", type=int, default=20)
    p.add_argument("--radii", type=float, nargs="+", default=[0.5, 1.5],
                   help="goal-region radii (rad)")
    p.add_argument("--region-share", type=float, default=0.5,
                   help="share of every batch from the region banks")
    p.add_argument("--region-free", type=int, default=2000, help="free samples per region")
    p.add_argument("--region-boundary", type=int, default=1500,
                   help="boundary samples per region")
    p.add_argument("--shell", type=float, nargs=2, default=[0.3, 1.5],
                   help="inner, outer radius of the shell path starts (rad)")
    p.add_argument("--shell-paths", type=int, default=40, help="shell data paths")
    p.add_argument("--shell-planner", default="RRTConnect",
                   help="planner of the shell paths (the committed rows: RRTConnect; train's "
                        "default is now roadmap)")
    p.add_argument("--delta", type=float, default=0.03, help="workspace margin (m)")
    p.add_argument("--pair-quantile", type=float, default=0.05,
                   help="'pairmargin' lever: each pair's margin is capped at half this quantile "
                        "of its distance over free configurations")
    p.add_argument("--taper", type=float, default=0.5,
                   help="distance from the goal over which the margin tapers (rad)")
    p.add_argument("--method", default="soner",
                   help="field method (TrainConfig.method): soner (the paper's factorisation) "
                        "or additive (field/additive_model.py)")
    p.add_argument("--data-weight", type=float, default=10.0,
                   help="data loss weight of the 'dataweight' lever")
    p.add_argument("--convergence", choices=("paper", "fit"), default="paper",
                   help="stopping rule's bookkeeping over the fixed iterations (TrainConfig."
                        "convergence): paper (train's robot default: nothing changes the "
                        "training) or fit (best-fit restores and data-weight escapes)")
    p.add_argument("--bellman-weight", type=float, default=10.0,
                   help="'bellman' lever: weight of the Bellman-consistency loss")
    p.add_argument("--bellman-step", type=float, default=TrainConfig().bellman_step,
                   help="'bellman' lever: step length as a fraction of the bounds' diagonal")
    p.add_argument("--bellman-reach", type=float, default=0.0,
                   help="'bellman' lever: longest step toward another anchor, as a fraction of "
                        "the bounds' diagonal (0: steps of --bellman-step in random directions)")
    p.add_argument("--graph-nodes", type=int, default=GoalGraphConfig().nodes,
                   help="'graph' lever: free nodes of the goal graph")
    p.add_argument("--graph-radius", type=float, default=GoalGraphConfig().radius,
                   help="'graph' lever: radius of the goal graph's ball (rad)")
    p.add_argument("--graph-spread", choices=("volume", "radius"), default=GoalGraphConfig().spread,
                   help="'graph' lever: nodes uniform in the ball's volume or in the radius")
    p.add_argument("--graph-space-nodes", type=int, default=GoalGraphConfig().space_nodes,
                   help="'graph' lever: more nodes uniform in the whole free space")
    p.add_argument("--refine-rounds", type=int, default=3,
                   help="'refine' lever: rounds of data from failed starts + fine-tuning")
    p.add_argument("--refine-starts", type=int, default=100,
                   help="'refine' lever: fresh random starts planned per round")
    p.add_argument("--refine-iterations", type=int, default=1000,
                   help="'refine' lever: fine-tuning iterations per round")
    p.add_argument("--descent-share", type=float, default=DescentBankConfig().share,
                   help="'descents' lever: share of every fine-tuning batch from the descent "
                        "bank")
    p.add_argument("--no-hybrid", action="store_true",
                   help="skip the OMPL repair of failed descents (the slowest part of a lever)")
    p.add_argument("--workers", type=int, default=1, help="processes for the OMPL data")
    p.add_argument("--out", type=Path, default=None, help="results folder")


def finish_args(p: argparse.ArgumentParser, args: argparse.Namespace) -> argparse.Namespace:
    """``args`` with the training seed defaulted and every lever checked (``p.error``)."""
    if args.train_seed is None:
        args.train_seed = args.seed
    for lever in args.levers:
        try:
            lever_parts(lever)
        except argparse.ArgumentTypeError as exc:
            p.error(str(exc))
    return args


def lever_configs(args: argparse.Namespace, lever: str
                  ) -> tuple[RobotDataConfig, TrainConfig, DescentConfig]:
    """The data, training and descent configuration of one lever."""
    data = PathDataConfig(paths=args.paths, planner=args.path_planner, budget=args.path_budget,
                          max_failures=args.max_failures, seed=args.train_seed)
    config = RobotDataConfig(n_free=args.free, n_boundary=args.boundary,
                             bank_seed=args.train_seed,
                             data=data)
    parts = lever_parts(lever)
    if "region" in parts:
        config = replace(config, region=GoalRegionConfig(
            radii=tuple(args.radii), n_free=args.region_free, n_boundary=args.region_boundary,
            share=args.region_share))
    if "shell" in parts:
        config = replace(config, shell=shell_paths_config(args.shell_paths, args.train_seed,
                                                          tuple(args.shell),
                                                          args.shell_planner))
    if "margin" in parts or "pairmargin" in parts:
        config = replace(config, margin=MarginConfig(
            delta=args.delta, taper=args.taper,
            pair_quantile=args.pair_quantile if "pairmargin" in parts else None))
    if "nolimits" in parts:
        config = replace(config, limit_soner=False)
    if parts & {"graph", "rawgraph"}:
        config = replace(config, goal_graph=GoalGraphConfig(
            nodes=args.graph_nodes, radius=args.graph_radius, seed=args.train_seed,
            shortcut="rawgraph" not in parts, spread=args.graph_spread,
            space_nodes=args.graph_space_nodes))
    train = ROBOT_TRAIN_CONFIG.replace(seed=args.train_seed, min_iterations=args.iterations,
                        max_iterations=args.iterations, weight_soner=100.0,
                        weight_data=args.data_weight if "dataweight" in parts else 1.0,
                        method=args.method)
    if args.convergence != "paper":
        train = train.replace(convergence=args.convergence)
    if "bellman" in parts:
        train = train.replace(weight_bellman=args.bellman_weight, bellman_step=args.bellman_step,
                              bellman_reach=args.bellman_reach)
    return config, train, DescentConfig(project_limits="project" in parts)


def refine_config(args: argparse.Namespace, lever: str) -> RefineConfig:
    """The refinement of the 'refine' lever (with its descent bank for 'descents')."""
    bank = (DescentBankConfig(share=args.descent_share)
            if "descents" in lever_parts(lever) else None)
    return RefineConfig(rounds=args.refine_rounds, starts=args.refine_starts,
                        iterations=args.refine_iterations, seed=args.train_seed,
                        descent_bank=bank)


def _non_default(value: object) -> object:
    """A dataclass as a dict of its fields that differ from their defaults (recursively), so
    that an option added later with a default leaves the keys of earlier rows valid."""
    if is_dataclass(value) and not isinstance(value, type):
        out = {}
        for f in fields(value):
            v = getattr(value, f.name)
            if f.default is MISSING or v != f.default:
                out[f.name] = _non_default(v)
        return out
    if isinstance(value, dict):
        return {k: _non_default(v) for k, v in value.items()}
    return value


def row_key(configs: dict) -> str:
    """The key of a lever's row: a hash of its configuration."""
    text = json.dumps(_non_default(configs), sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def best_ompl(domain: CSpaceDomain, starts: np.ndarray, goal: np.ndarray, descent: DescentConfig,
              seed: int) -> list[float]:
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


def evaluate(args: argparse.Namespace, lever: str, domain: CSpaceDomain, starts: np.ndarray,
             best: np.ndarray) -> dict:
    """Train and measure one lever."""
    config, train, descent = lever_configs(args, lever)
    run = train_robot(domain, config, train, workers=args.workers, progress=True)
    if "refine" in lever_parts(lever):
        run = refined_run(run, train, refine_config(args, lever), descent)
    field, seconds, refined = run.field, run.seconds, run.refine
    planner = NeuralPlanner(field, descent)
    goal = field.goal
    t0 = time.perf_counter()
    raw = planner.plan_batch(starts)
    plan_seconds = time.perf_counter() - t0
    hybrid = None if args.no_hybrid else [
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
            cut.append(float(np.linalg.norm(r.path[-1] - goal)))
    ratios = [r.length / b for r, b in zip(raw, best, strict=True) if r.success and np.isfinite(b)]
    row = {"lever": lever, "raw_success": float(np.mean([r.success for r in raw])),
           "hybrid_success": None if hybrid is None else float(np.mean([r.success
                                                                         for r in hybrid])),
           "slide_success": float(np.mean([r.success for r in slid])),
           "failures": failures, "failure_goal_distance_median": _median(cut),
           "failure_goal_distances": cut,
           "self_consistency": float(np.mean(self_ok)), "self_consistency_of": len(self_ok),
           "median_length_ratio": _median(ratios),
           "data_paths": run.data.n_paths, "data_points": run.data.n_points,
           "seconds": seconds, "plan_seconds_per_query": plan_seconds / len(starts),
           "iterations": run.result.iterations, "refine_rounds": refined}
    if domain.dim <= 2:
        m = fmm_metrics(field)
        row["mean_distance_relative"] = m.mean_distance_relative
    return row


def _percent(value: float | None) -> str:
    return "–" if value is None else f"{100 * value:.0f}%"


def _median(values: list[float]) -> float | None:
    return float(np.median(values)) if values else None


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


def held_out_queries(domain: CSpaceDomain, n: int, seed: int) -> np.ndarray:
    """The n held-out random free starts [n, dof] of seed ``seed`` (a stream of their own,
    apart from training's and refinement's)."""
    return domain.sample_interior(n, np.random.default_rng(np.random.SeedSequence([seed, 11])))


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    capture()
    torch.set_num_threads(1)
    command = rerun_command(__file__, argv)
    domain = CSpaceDomain.from_toml(args.robot)
    out = args.out or ROOT / "experiments" / "results" / "raw_success" / domain.name
    out.mkdir(parents=True, exist_ok=True)
    starts = held_out_queries(domain, args.queries, args.seed)
    goal = domain.robot.goal
    ref_file = out / "ompl_reference.json"
    ref = json.loads(ref_file.read_text()) if ref_file.is_file() else None
    if ref is None or ref["starts"] != starts.tolist():
        best = best_ompl(domain, starts, goal, DescentConfig(), args.seed)
        write_json(ref_file, stamped({"starts": starts.tolist(), "best_length": best},
                                     {"robot": domain.name, "queries": args.queries,
                                      "seed": args.seed}))
    else:
        best = ref["best_length"]
    best_arr = np.array(best, dtype=float)
    rows = []
    for lever in args.levers:
        config, train, descent = lever_configs(args, lever)
        configs = {"data": config, "train": train, "descent": descent,
                   "queries": args.queries, "robot": domain.name}
        if "refine" in lever_parts(lever):
            configs["refine"] = refine_config(args, lever)
        key = row_key(configs)
        name = lever if args.train_seed == args.seed else f"{lever}@seed{args.train_seed}"
        file = out / f"{name}.json"
        stored = json.loads(file.read_text()) if file.is_file() else {}
        if stored.get("key") == key and (args.no_hybrid or stored["hybrid_success"] is not None):
            row = stored
        else:
            print(f"[{domain.name}] lever {lever} ...", flush=True)
            row = {**evaluate(args, lever, domain, starts, best_arr), "lever": name, "key": key,
                   "command": command}
            row = stamped(row, configs)
            write_json(file, row)
        print(f"[{domain.name}] {lever}: raw {100 * row['raw_success']:.0f}%, hybrid "
              f"{_percent(row['hybrid_success'])}, self-consistency "
              f"{100 * row['self_consistency']:.0f}%", flush=True)
        rows.append(row)
    rows = all_rows(out)
    text = markdown(domain.name, rows, args.queries)
    write_atomic(out / f"{domain.name}.md", lambda tmp: tmp.write_text(text))
    figure(out / f"{domain.name}.png", domain.name, rows)
    print(text)


if __name__ == "__main__":
    main()
