"""How much room the final approach leaves, and how accurate the field is there (issue 15).

The question: why do pure descents on the arms collide in the last radian before the goal, and
what accuracy would a field need? For each held-out query (the starts of the levers study, same
seed) a certified reference path to the goal is planned (AORRTC + simplify, 5 s: near-shortest;
RRT-Connect's simplified paths were up to 5 times longer near the goal), then resampled every
``--spacing`` rad of arc length. At every sample q, with r the path length still to go:

- **descent from the path**: the raw certified descent started at q (plan_batch). Success
  from points *on* a certified path near the goal measures the final approach alone;
- **direction error** θ: the angle between −∇d(q) and the path's tangent there (the simplified
  path is near-shortest, so its tangent stands in for the geodesic's direction);
- **distance error**: |d(q) − r| / r (r bounds the geodesic distance from above);
- **off the paths**: descents from ``--near`` random free starts per shell around the goal
  (distance uniform in the shell, direction uniform), whether the straight segment from each to
  the goal is certified free, each start's distance to the nearest
  sample of any reference path (the corridor the certified paths use), the detour of its own
  certified reference path (length L over the straight distance to the goal: how far behind
  an obstacle it sits) and the field's d / L (below 1: the field underestimates);
- **room** ρ: the median (and the minimum), over ``--directions`` random unit directions u,
  of the first step ε (grid from 0.005 rad, ×1.25) at which q + εu leaves the free space
  (FCL) — how far the configuration can stray before touching; and the allowed error
  θ* = asin(min(1, ρ / r)): a direction wrong by θ held over the rest of the way strays
  r·sin θ from the path. In many joints a random direction mostly misses the nearest
  obstacle, so the median direction's room is generous and the nearest one's strict.

Rows are binned by r; the share of samples with θ < θ* says whether the field is accurate
enough where it has to be. planar2, where the descent succeeds, is the control.

    OMP_NUM_THREADS=1 .venv/bin/python experiments/approach_accuracy.py robots/panda.toml \
        --path-planner roadmap --shell-planner roadmap --lever region+shell
    OMP_NUM_THREADS=1 .venv/bin/python experiments/approach_accuracy.py robots/planar2.toml

Besides ``--lever``, ``--spacing``, ``--directions``, ``--near``, ``--save``, ``--tag`` and
``--results``, the options are the lever settings of the levers study (the same cached banks
and data; the field is trained again, seeded, as that lever's row was). Writes
experiments/results/approach_accuracy/<robot>[-<tag>].{json,md,png}.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from cspace_geodesic.core.atomic_io import write_atomic, write_json
from cspace_geodesic.core.errors import InputError
from cspace_geodesic.core.provenance import capture, rerun_command, stamped
from cspace_geodesic.domains.certification import first_invalid_segment
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.evaluation.levers import (
    add_lever_arguments,
    held_out_queries,
    lever_configs,
    lever_parts,
    lever_settings,
)
from cspace_geodesic.evaluation.path_probe import resample, room
from cspace_geodesic.field.field import Field
from cspace_geodesic.planning.planner import NeuralPlanner
from cspace_geodesic.planning.results import DescentConfig
from cspace_geodesic.reference.ompl import OmplConfig, OmplPlanner, path_length
from cspace_geodesic.samples.goal_region import sample_around
from cspace_geodesic.training.robot import train_robot

ROOT = Path(__file__).resolve().parents[2]
BINS = (0.0, 0.25, 0.5, 1.0, 1.5, 3.0, np.inf)
"""Edges of the remaining-path-length bins (rad)."""
SHELLS = ((0.1, 0.25), (0.25, 0.5), (0.5, 1.0), (1.0, 1.5), (1.5, 3.0))
"""Shells around the goal (rad) of the random near-goal starts."""


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    """This script's options and the lever settings (one parser, so --help lists both)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("robot", type=Path, help="robot config, e.g. robots/panda.toml")
    p.add_argument("--queries", type=int, default=100, help="held-out random starts")
    p.add_argument("--workers", type=int, default=1, help="processes for the OMPL data")
    add_lever_arguments(p)
    p.add_argument("--lever", default="region+shell", help="the lever of the field "
                   "(evaluation/levers.py)")
    p.add_argument("--spacing", type=float, default=0.1, help="arc length between samples (rad)")
    p.add_argument("--directions", type=int, default=32, help="random directions for the room")
    p.add_argument("--near", type=int, default=50, help="random starts per shell near the goal")
    p.add_argument("--save", type=Path, default=None, help="save the trained run here")
    p.add_argument("--tag", default=None, help="suffix of the result files")
    p.add_argument("--results", type=Path, default=ROOT / "experiments" / "results"
                   / "approach_accuracy", help="folder of the result files")
    args = p.parse_args(argv)
    if args.spacing <= 0 or args.directions < 1 or args.near < 1:
        p.error(f"--spacing {args.spacing} must be > 0, --directions {args.directions} and "
                f"--near {args.near} >= 1")
    try:
        lever_parts(args.lever)
        args.settings = lever_settings(args)
    except InputError as exc:
        p.error(str(exc))
    return args


def reference_paths(domain: CSpaceDomain, starts: np.ndarray, goal: np.ndarray, seed: int,
                    budget: float = 5.0) -> tuple[list[np.ndarray | None], np.ndarray]:
    """The certified AORRTC + simplify path of each query (``budget`` s; None when none was
    found), or the straight segment where it is certified free; and which starts [n] have that
    free straight way. An asymptotically optimal planner: RRT-Connect's simplified paths
    measured up to 5 times longer than AORRTC's on the panda's near-goal starts."""
    ompl, descent = OmplPlanner(domain), DescentConfig()
    out: list[np.ndarray | None] = []
    straight = np.zeros(len(starts), dtype=bool)
    for k, s in enumerate(tqdm(starts, desc="reference paths", leave=False)):
        line = np.stack([s, goal])
        if first_invalid_segment(domain, line, descent.certify_subdivision,
                                 descent.certify_proof) is None:
            out.append(line)  # the straight way is free: it is the shortest (AORRTC refuses it)
            straight[k] = True
            continue
        r = ompl.plan(s, goal, OmplConfig(planner="AORRTC", budget=budget, simplify=0.5,
                                          seed=seed * 7919 + k))
        ok = r.exact and first_invalid_segment(domain, r.path, descent.certify_subdivision,
                                               descent.certify_proof) is None
        out.append(r.path if ok else None)
    return out, straight


def measure(field: Field, paths: list[np.ndarray | None], spacing: float, directions: int,
            seed: int) -> dict[str, np.ndarray]:
    """Every sample of every reference path: remaining length, success of the descent from
    it, direction error (rad), relative distance error, room (rad), allowed error (rad)."""
    parts = [resample(p, spacing) for p in paths if p is not None]
    q = np.concatenate([p[0] for p in parts])
    tangent = np.concatenate([p[1] for p in parts])
    remaining = np.concatenate([p[2] for p in parts])
    d, g = field(q, float64=True)
    cos = np.einsum("ij,ij->i", -g / np.linalg.norm(g, axis=1, keepdims=True), tangent)
    angle = np.arccos(np.clip(cos, -1.0, 1.0))
    success = np.array([r.success for r in NeuralPlanner(field).plan_batch(q)])
    rho, rho_min = room(field.domain, q, directions, np.random.default_rng(seed))
    return {"remaining": remaining, "success": success, "angle": angle,
            "distance_error": np.abs(d - remaining) / remaining, "room": rho,
            "room_min": rho_min, "allowed": np.arcsin(np.clip(rho / remaining, 0.0, 1.0)),
            "allowed_min": np.arcsin(np.clip(rho_min / remaining, 0.0, 1.0))}


def near_goal(field: Field, corridor: np.ndarray, n: int, seed: int) -> list[dict]:
    """Per shell of ``SHELLS``: descent success from n random free starts in it; the share of
    starts whose straight segment to the goal is certified free; per start the distance (rad)
    to the nearest ``corridor`` point [C, dim], the detour L / ‖x − g‖ of its certified
    reference path (AORRTC 2 s, length L) and the field's d / L; shares and medians over the
    starts whose descents succeed and over those that fail."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 23]))
    rows = []
    for k, (lo, hi) in enumerate(SHELLS):
        starts = sample_around(field.domain, field.goal, n, rng,
                               lambda m, g, lo=lo, hi=hi: g.uniform(lo, hi, size=(m, 1)),
                               f"{lo}-{hi} rad")
        ok = np.array([r.success for r in NeuralPlanner(field).plan_batch(starts)])
        off = np.linalg.norm(starts[:, None] - corridor[None], axis=2).min(axis=1)
        paths, straight = reference_paths(field.domain, starts, field.goal,
                                          seed * 1000 + k + 1, budget=2.0)
        length = np.array([np.inf if p is None else path_length(p) for p in paths])
        detour = length / np.linalg.norm(starts - field.goal, axis=1)
        under = field(starts, float64=True)[0] / length
        row = {"from": lo, "to": hi, "starts": n, "descent_success": float(ok.mean()),
               "with_reference": int(np.isfinite(length).sum()),
               "straight_free_success": float(straight[ok].mean()) if ok.any() else None,
               "straight_free_failure": float(straight[~ok].mean()) if (~ok).any() else None}
        for key, values in (("corridor_distance", off), ("detour", detour),
                            ("d_over_length", under)):
            for name, sel in (("success", ok), ("failure", ~ok)):
                v = values[sel & np.isfinite(length)]
                row[f"{key}_{name}"] = float(np.median(v)) if len(v) else None
        rows.append(row)
    return rows


def binned(m: dict[str, np.ndarray]) -> list[dict]:
    """Per remaining-length bin: samples, descent success, medians, share accurate enough."""
    rows = []
    for lo, hi in zip(BINS[:-1], BINS[1:], strict=True):
        sel = (m["remaining"] >= lo) & (m["remaining"] < hi)
        if not sel.any():
            continue
        rows.append({
            "from": lo, "to": None if np.isinf(hi) else hi, "samples": int(sel.sum()),
            "descent_success": float(m["success"][sel].mean()),
            "angle_median_deg": float(np.degrees(np.median(m["angle"][sel]))),
            "allowed_median_deg": float(np.degrees(np.median(m["allowed"][sel]))),
            "room_median": float(np.median(m["room"][sel])),
            "room_min_median": float(np.median(m["room_min"][sel])),
            "distance_error_median": float(np.median(m["distance_error"][sel])),
            "accurate_enough": float((m["angle"][sel] < m["allowed"][sel]).mean()),
            "accurate_enough_min": float((m["angle"][sel] < m["allowed_min"][sel]).mean()),
        })
    return rows


def _opt(value: float | None) -> str:
    return "–" if value is None else f"{value:.2f}"


def _pct(value: float | None) -> str:
    return "–" if value is None else f"{100 * value:.0f}%"


def markdown(title: str, rows: list[dict], near: list[dict], command: str, extra: str) -> str:
    head = ("| path left r (rad) | samples | descent from the path | direction error θ (median) "
            "| room ρ: median direction / nearest (rad, medians) | allowed θ* = asin(ρ/r) "
            "(median) | θ < θ*: median direction / nearest | |d − r| / r (median) |")
    lines = [f"# {title}", "", f"Re-run: `{command}`", "", extra, "", head, "|---" * 8 + "|"]
    for r in rows:
        span = f"{r['from']:.2f}–{'∞' if r['to'] is None else format(r['to'], '.2f')}"
        lines.append(
            f"| {span} | {r['samples']} | {100 * r['descent_success']:.0f}% | "
            f"{r['angle_median_deg']:.1f}° | {r['room_median']:.3f} / "
            f"{r['room_min_median']:.3f} | {r['allowed_median_deg']:.1f}° | "
            f"{100 * r['accurate_enough']:.0f}% / {100 * r['accurate_enough_min']:.0f}% | "
            f"{r['distance_error_median']:.3f} |")
    lines += ["", "Descents from random free starts near the goal (off the reference paths); "
              "successes / failures, medians over the starts with a certified reference path "
              "(length L):", "",
              "| distance from the goal (rad) | starts (with reference) | descent success | "
              "straight way to the goal free | distance to the nearest reference-path point "
              "(rad) | detour L / ‖x − g‖ | field d / L |", "|---|---|---|---|---|---|---|"]
    for r in near:
        lines.append(f"| {r['from']:.2f}–{r['to']:.2f} | {r['starts']} ({r['with_reference']}) "
                     f"| {100 * r['descent_success']:.0f}% | "
                     f"{_pct(r['straight_free_success'])} / {_pct(r['straight_free_failure'])} | "
                     f"{_opt(r['corridor_distance_success'])} / "
                     f"{_opt(r['corridor_distance_failure'])} | {_opt(r['detour_success'])} / "
                     f"{_opt(r['detour_failure'])} | {_opt(r['d_over_length_success'])} / "
                     f"{_opt(r['d_over_length_failure'])} |")
    return "\n".join(lines) + "\n"


def figure(path: Path, title: str, m: dict[str, np.ndarray]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.6))
    ok = m["success"]
    ax.scatter(m["remaining"][ok], np.degrees(m["angle"][ok]), s=5, c="tab:green",
               label="direction error θ, descent from here succeeds")
    ax.scatter(m["remaining"][~ok], np.degrees(m["angle"][~ok]), s=5, c="tab:red",
               label="direction error θ, descent from here fails")
    order = np.argsort(m["remaining"])
    ax.plot(m["remaining"][order], np.degrees(m["allowed"][order]), "k.", ms=1.5,
            label="allowed θ* = asin(room / r)")
    ax.set_xlabel("path left to the goal r (rad)")
    ax.set_ylabel("degrees")
    ax.set_ylim(0, 90)
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    args = parse_args(argv)
    capture()
    torch.set_num_threads(1)
    command = rerun_command(__file__, argv)
    domain = CSpaceDomain.from_toml(args.robot)
    starts = held_out_queries(domain, args.queries, args.seed)
    goal = domain.robot.goal
    t0 = time.perf_counter()
    paths, _ = reference_paths(domain, starts, goal, args.seed)
    config, train, descent = lever_configs(args.settings, args.lever)
    run = train_robot(domain, config, train, workers=args.workers, progress=True)
    raw = float(np.mean([r.success for r in NeuralPlanner(run.field, descent).plan_batch(starts)]))
    if args.save is not None:
        run.save(args.save, config)
    m = measure(run.field, paths, args.spacing, args.directions, args.seed)
    rows = binned(m)
    corridor = np.concatenate([resample(p, args.spacing)[0] for p in paths if p is not None])
    near = near_goal(run.field, corridor, args.near, args.seed)
    name = domain.name + (f"-{args.tag}" if args.tag else "")
    title = f"{domain.name}, lever {args.lever}: room and accuracy along certified paths"
    extra = (f"{sum(p is not None for p in paths)} of {len(paths)} held-out queries with a "
             f"certified reference path; raw success of the descents from the queries' own "
             f"starts {100 * raw:.0f}%; field trained {run.result.iterations} iterations.")
    text = markdown(title, rows, near, command, extra)
    args.results.mkdir(parents=True, exist_ok=True)
    result = stamped({"robot": domain.name, "lever": args.lever, "raw_success": raw,
                      "bins": rows, "near_goal": near, "seconds": time.perf_counter() - t0,
                      "samples": {k: v.tolist() for k, v in m.items()}, "command": command},
                     {"queries": args.queries, "seed": args.seed, "lever": args.lever,
                      "spacing": args.spacing, "directions": args.directions,
                      "near": args.near,
                      "data": config, "train": train})
    write_json(args.results / f"{name}.json", result)
    write_atomic(args.results / f"{name}.md", lambda tmp: tmp.write_text(text))
    figure(args.results / f"{name}.png", title, m)
    print(text)


if __name__ == "__main__":
    main()
