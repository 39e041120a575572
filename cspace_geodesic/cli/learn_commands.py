"""Fine-tuning a saved robot run on the command line: ``refine DIR`` (rounds of refinement from
failures) and the learning step of ``plan DIR --hybrid --learn`` (the repair's path fed back
as data). Both rebuild the run's banked training domain, fine-tune from the field's weights and
save the field, its data and the updated train.json atomically (training/run_folder.py)."""

from __future__ import annotations

import argparse
import time
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from cspace_geodesic.core.errors import InputError


def add_refine_parser(sub: argparse._SubParsersAction) -> None:
    """The ``refine`` subcommand."""
    re = sub.add_parser("refine", help="refine a trained robot field from its failed descents "
                                       "(roadmap paths from them added as data, fine-tuned)")
    re.add_argument("directory", type=Path, help="folder written by 'train ROBOT.toml'")
    re.add_argument("--rounds", type=int, default=3, help="rounds (default 3)")
    re.add_argument("--starts", type=int, default=100,
                    help="fresh random free starts planned per round (default 100)")
    re.add_argument("--iterations", type=int, default=1000,
                    help="fine-tuning iterations per round (default 1000)")
    re.add_argument("--seed", type=int, default=None,
                    help="seed of the starts (default: the training seed plus the rounds "
                         "already recorded, so a second refine plans other starts)")
    re.add_argument("--cache-dir", type=Path, default=None,
                    help="cache of the run's banks (default $CSPACE_GEODESIC_CACHE); missing "
                         "banks are rebuilt, the same for the same seeds")
    re.add_argument("--out", type=Path, default=None,
                    help="folder for the refined run (default DIR itself)")
    re.add_argument("--quiet", action="store_true", help="no progress bars or per-round lines")


def add_learn_arguments(pl: argparse.ArgumentParser) -> None:
    """``plan``'s --learn flags."""
    pl.add_argument("--learn", action="store_true",
                    help="with --hybrid: when the descent failed and a repair succeeded, add the "
                         "repaired part as data to DIR and fine-tune DIR's field (saved in DIR)")
    pl.add_argument("--learn-iterations", type=int, default=None, metavar="I",
                    help="with --learn: fine-tuning iterations (default 300)")
    pl.add_argument("--cache-dir", type=Path, default=None,
                    help="with --learn: cache of the run's banks (default "
                         "$CSPACE_GEODESIC_CACHE)")


def check_learn_flags(args: argparse.Namespace) -> None:
    """Refuse --learn without --hybrid, and the learn flags without --learn."""
    if args.learn and not args.hybrid:
        raise InputError("--learn learns from the hybrid's repair of a failed descent: give "
                         "--hybrid too")
    for flag, value in (("--learn-iterations", args.learn_iterations),
                        ("--cache-dir", args.cache_dir)):
        if value is not None and not args.learn:
            raise InputError(f"{flag} is for --learn; drop it or give --hybrid --learn")
    if args.learn_iterations is not None and args.learn_iterations < 1:
        raise InputError(f"--learn-iterations: expected a count >= 1, got "
                         f"{args.learn_iterations}")


def command_refine(args: argparse.Namespace) -> None:
    """``cspace-geodesic refine DIR [--rounds K] [--starts N] [--iterations I] [--out DIR2]``."""
    from cspace_geodesic.planning.refine import RefineConfig, refine_field
    from cspace_geodesic.training.run_folder import SUMMARY_FILE, load_run_folder

    for flag, n in (("--rounds", args.rounds), ("--starts", args.starts),
                    ("--iterations", args.iterations)):
        if n < 1:
            raise InputError(f"{flag}: expected a count >= 1, got {n}")
    run = load_run_folder(args.directory)
    earlier = _records(run.summary, "refine", run.directory / SUMMARY_FILE)
    seed = run.field.config.seed + len(earlier) if args.seed is None else args.seed
    config = RefineConfig(rounds=args.rounds, starts=args.starts, iterations=args.iterations,
                          seed=seed)
    banked = run.training_domain(args.cache_dir, progress=not args.quiet)
    t0 = time.perf_counter()
    field, dataset, rounds = refine_field(run.field, banked, run.dataset, run.field.config,
                                          config, progress=not args.quiet)
    seconds = time.perf_counter() - t0
    for r in rounds:
        r["round"] += len(earlier)
        if not args.quiet:
            print(f"round {r['round'] + 1}: fresh-start raw success "
                  f"{100 * r['raw_success']:.0f}% of {r['starts']}, {r['failed']} failed, "
                  f"{r['paths']} new paths, {r['points']} points"
                  + ("" if r["iterations"] else "; nothing to add, stopped"))
    summary = _updated(run.summary, dataset, "refine", earlier + rounds, seconds)
    out = _save(run, field, dataset, summary, args.out)
    print(f"refined {len(rounds)} rounds (seed {seed}, {args.iterations} iterations each) in "
          f"{seconds:.0f} s: {len(dataset) - len(run.dataset)} new data points, "
          f"{len(dataset)} in all -> {out}")


def learn_from_plan(args: argparse.Namespace, run: Any, raw: Any, hybrid: Any) -> None:
    """``plan --hybrid --learn``'s step after the plan: ``run`` (a RunFolder) learns from the
    part of ``hybrid`` its repair planned, when the descent ``raw`` failed and it succeeded."""
    from cspace_geodesic.planning.refine import LEARN_ITERATIONS, learn_from_path, repair_segment
    from cspace_geodesic.training.run_folder import SUMMARY_FILE

    segment = repair_segment(raw, hybrid)
    if segment is None:
        why = ("the raw descent succeeded" if raw.success else
               "no repair succeeded (nothing certified to learn from)")
        print(f"learn: {why}; nothing learned, {run.directory} unchanged")
        return
    earlier = _records(run.summary, "learn", run.directory / SUMMARY_FILE)
    iterations = args.learn_iterations or LEARN_ITERATIONS
    banked = run.training_domain(args.cache_dir, progress=True)
    t0 = time.perf_counter()
    field, dataset, points = learn_from_path(run.field, banked, run.dataset, segment,
                                             run.field.config, iterations)
    seconds = time.perf_counter() - t0
    record = {"start": [float(v) for v in raw.path[0]], "repaired_by": hybrid.repaired_by,
              "descent_failure": raw.failure.value, "repair_length": _length(segment),
              "points": points, "iterations": iterations}
    summary = _updated(run.summary, dataset, "learn", earlier + [record], seconds)
    out = _save(run, field, dataset, summary, None)
    print(f"learned from the {hybrid.repaired_by} repair: +{points} points, fine-tuned "
          f"{iterations} iterations ({seconds:.0f} s) -> {out}")


def _records(summary: dict, key: str, source: Path) -> list[dict]:
    """The run's earlier ``key`` records (a list of tables), [] when none."""
    value = summary.get(key)
    if value is None:
        return []
    if not isinstance(value, list) or not all(isinstance(r, dict) for r in value):
        raise InputError(f"{source}: field {key!r} must be a list of tables, got {value!r}")
    return list(value)


def _updated(summary: dict, dataset: Any, key: str, records: list[dict],
             seconds: float) -> dict:
    """train.json with the data count, the ``key`` records and their seconds updated."""
    out = dict(summary)
    out[key] = records
    out["data"] = {**(summary.get("data") or {}), "points": len(dataset)}
    times = dict(summary.get("seconds") or {})
    times[key] = float(times.get(key, 0.0)) + seconds
    out["seconds"] = times
    return out


def _save(run: Any, field: Any, dataset: Any, summary: dict, out: Path | None) -> Path:
    """``save_run_folder`` with, for a 2-joint robot, the FMM metrics and the field figure
    redone for the fine-tuned field (metrics up to 2 joints) (as ``train`` writes them)."""
    from cspace_geodesic.evaluation.robot_metrics import fmm_metrics
    from cspace_geodesic.training.run_folder import save_run_folder

    metrics = fmm_metrics(field).to_json() if field.dim <= 2 else None
    figure = None
    if field.dim == 2:
        from cspace_geodesic.viz.robot_figure import robot_field_figure

        paths = _data_paths(run.directory / "paths.npz")
        figure = lambda path: robot_field_figure(path, field, paths)  # noqa: E731
    return save_run_folder(run, field, dataset, summary, out, metrics, figure)


def _data_paths(path: Path) -> list[np.ndarray]:
    """The data paths of paths.npz ([] when it is missing or unreadable: only the figure
    draws them)."""
    try:
        with np.load(path, allow_pickle=False) as z:
            vertices, counts = z["vertices"], z["counts"]
    except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile):
        return []
    return np.split(vertices, np.cumsum(counts)[:-1]) if len(counts) else []


def _length(path: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
