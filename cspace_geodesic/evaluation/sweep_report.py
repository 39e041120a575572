"""Tables and figures of the 2D paper studies (studies/sweep_2d.py) from finished trial records
(evaluation/ablation.py): cells in the paper's layout (mean ± std, (min, max), the paper's
value below), the data-quantity and data-quality tables, the framework validation, the re-check
against committed trials and the cross-capability spread."""

from __future__ import annotations

import os
import platform
import sys
from pathlib import Path
from typing import Any

import numpy as np

from cspace_geodesic.core.atomic_io import write_atomic
from cspace_geodesic.core.provenance import cli_rerun_command
from cspace_geodesic.evaluation.ablation import statistics

METRICS = ("e_distance", "e_gradient", "e_boundary")


def study_command() -> str:
    """The command that re-runs this study, as the tables print it (``report_only`` dropped)."""
    if sys.argv[1:2] != ["study"]:
        return "OMP_NUM_THREADS=1 .venv/bin/cspace-geodesic study FILE"
    return cli_rerun_command(drop=("report_only",))


def size_key(size: int | None) -> str:
    return "inf" if size is None else str(size)


def cell(stats: dict[str, float], digits: int = 3) -> str:
    """'mean ± std<br>(min, max)', the paper's two-row layout in one markdown cell."""
    if stats["n"] == 0:
        return "—"
    f = f"{{:.{digits}g}}"
    return (f"{f.format(stats['mean'])} ± {f.format(stats['std'])}<br>"
            f"({f.format(stats['min'])}, {f.format(stats['max'])})")


def paper_cell(values: list[float] | None) -> str:
    if values is None:
        return "—"
    mean, std, lo, hi = values
    return f"{mean:g} ± {std:g}<br>({lo:g}, {hi:g})"


def ok(records: list[dict]) -> list[dict]:
    return [r for r in records if r.get("status") == "ok"]


def metric_stats(records: list[dict[str, Any]], metric: str) -> dict[str, float]:
    return statistics(r["metrics"][metric] for r in ok(records))


def machine() -> dict[str, Any]:
    import torch

    return {"cpu": platform.processor() or platform.machine(), "cores": os.cpu_count() or 0,
            "torch": torch.__version__, "threads_per_trial": 1,
            "python": platform.python_version()}


def save_figure(fig, path: Path, dpi: int = 100) -> None:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    write_atomic(path, lambda tmp: fig.savefig(tmp, dpi=dpi, format="png"))
    plt.close(fig)


def _where(records: list[dict], **fields: Any) -> list[dict]:
    return [r for r in ok(records) if all(r["trial"][k] == v for k, v in fields.items())]


def quantity(records: list[dict], variant: str, paper: dict) -> tuple[str, dict]:
    """The data-quantity table (one section per domain, a row per data size) and its cells."""
    domains = list(dict.fromkeys(r["trial"]["domain"] for r in records))
    sizes = list(dict.fromkeys(r["trial"]["data_size"] for r in records))
    failed = [r["id"] for r in records if r.get("status") != "ok"]
    summary: dict[str, Any] = {"variant": variant,
                               "seeds": sorted({r["trial"]["seed"] for r in records}),
                               "failed": failed, "cells": {}}
    lines = [f"# Data-quantity ablation ({variant})", "",
             "Maximum absolute errors over trials: mean ± std (population), (min, max). "
             "Each cell: ours above, the paper's below (— where the paper has no value).", ""]
    for d in domains:
        lines += [f"## {d}", "", "| data | " + " | ".join(METRICS) + " | iterations |",
                  "|---|" + "---|" * (len(METRICS) + 1)]
        for n in sizes:
            recs = _where(records, domain=d, data_size=n)
            stats = {m: metric_stats(recs, m) for m in METRICS}
            its = statistics(r["train"]["iterations"] for r in recs)
            summary["cells"][f"{d}/{size_key(n)}"] = {**stats, "iterations": its}
            ref = paper.get("quantity", {}).get(d, {}).get(size_key(n), {})
            row = [f"**ours** {cell(stats[m])}<br>*paper* {paper_cell(ref.get(m))}"
                   for m in METRICS]
            done = f"{its['mean']:.0f} ± {its['std']:.0f}" if its["n"] else "—"
            lines.append(f"| {size_key(n)} | " + " | ".join(row) +
                         f" | {done} ({its['n']} trials) |")
        lines.append("")
    tail = f"Trials: {len(records) - len(failed)} ok, {len(failed)} failed."
    if "quantity" in paper:
        q = paper["quantity"]
        tail += (f" Paper's iterations: {q['iterations'][0]} ± {q['iterations'][1]}. Convex in "
                 f"the paper: {q['convex_note']}.")
    return "\n".join(lines + [tail, ""]), summary


def quantity_figure(records: list[dict], variant: str, paper: dict, path: Path) -> None:
    """e_distance per trial against data size, one panel per domain, the paper's range beside."""
    import matplotlib.pyplot as plt

    domains = list(dict.fromkeys(r["trial"]["domain"] for r in records))
    sizes = list(dict.fromkeys(r["trial"]["data_size"] for r in records))
    fig, axes = plt.subplots(1, len(domains), figsize=(5 * len(domains), 4), squeeze=False)
    rng = np.random.default_rng(0)
    for ax, d in zip(axes[0], domains, strict=True):
        for i, n in enumerate(sizes):
            vals = [r["metrics"]["e_distance"] for r in _where(records, domain=d, data_size=n)]
            ax.scatter(i - 0.12 + rng.uniform(-0.06, 0.06, len(vals)), vals, s=14,
                       color="tab:blue", label="ours (trials)" if i == 0 else None)
            if vals:
                ax.boxplot([vals], positions=[i - 0.12], widths=0.2, showfliers=False)
            ref = paper.get("quantity", {}).get(d, {}).get(size_key(n))
            if ref:
                mean, _, lo, hi = ref["e_distance"]
                ax.errorbar([i + 0.15], [mean], yerr=[[mean - lo], [hi - mean]], fmt="o",
                            color="tab:red", capsize=3,
                            label="paper (mean, min–max)" if i == 0 else None)
        ax.set_xticks(range(len(sizes)), [size_key(n).replace("inf", "∞") for n in sizes])
        ax.set_yscale("log")
        ax.set_xlabel("dataset size")
        ax.set_ylabel("e_distance (max |d − d_gt|)")
        ax.set_title(d)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"Data-quantity ablation, {variant}")
    save_figure(fig, path)


def consistency(records, sizes, noises) -> tuple[float, float]:
    """The paper's headline pair: (mean over datasets of the std across noise levels,
    mean over (size, η) cells of the std across datasets)."""
    e = {(r["trial"]["data_size"], r["trial"]["noise"], r["trial"]["seed"]):
         r["metrics"]["e_distance"] for r in ok(records)}
    seeds = sorted({k[2] for k in e})
    across_noise = [np.std([e[(n, eta, s)] for eta in noises]) for n in sizes for s in seeds
                    if all((n, eta, s) in e for eta in noises)]
    across_data = [np.std([e[(n, eta, s)] for s in seeds if (n, eta, s) in e])
                   for n in sizes for eta in noises]
    return float(np.mean(across_noise)), float(np.mean(across_data))


def noise(records: list[dict], variant: str, paper: dict) -> tuple[str, dict]:
    """The data-quality table (a row per noise level, a column per data size), its headline
    pair (std across noise levels against std across datasets) and its cells."""
    sizes = list(dict.fromkeys(r["trial"]["data_size"] for r in records))
    noises = list(dict.fromkeys(r["trial"]["noise"] for r in records))
    domain = records[0]["trial"]["domain"] if records else "?"
    summary: dict[str, Any] = {"variant": variant, "cells": {},
                               "failed": [r["id"] for r in records if r.get("status") != "ok"]}
    lines = [f"# Data-quality ablation ({variant}), {domain.replace('_', '-')} domain", "",
             "e_distance over datasets: mean ± std (population), (min, max); ours above, the "
             "paper's below.", "", "| noise η | " + " | ".join(f"{n} points" for n in sizes) +
             " |", "|---|" + "---|" * len(sizes)]
    ref = paper.get("noise", {})
    for eta in noises:
        row = []
        for n in sizes:
            stats = metric_stats(_where(records, data_size=n, noise=eta), "e_distance")
            summary["cells"][f"{n}/{eta:g}"] = stats
            row.append(f"**ours** {cell(stats)}<br>*paper* "
                       f"{paper_cell(ref.get(str(n), {}).get(f'{eta:g}'))}")
        lines.append(f"| {eta:g} | " + " | ".join(row) + " |")
    across_noise, across_data = consistency(records, sizes, noises)
    summary["std_across_noise_levels"], summary["std_across_datasets"] = across_noise, across_data
    lines += ["", "Mean over datasets of the std of e_distance across noise levels, against the "
              "mean over cells of the std across datasets:", "",
              "| | across noise levels | across datasets | ratio |", "|---|---|---|---|",
              f"| ours | {across_noise:.3f} | {across_data:.3f} | "
              f"{across_data / across_noise:.1f}× |"]
    if "std_across_noise_levels" in ref:
        pn, pd = ref["std_across_noise_levels"], ref["std_across_datasets"]
        lines.append(f"| paper | {pn} | {pd} | {pd / pn:.1f}× |")
    return "\n".join(lines + [""]), summary


def noise_figure(records: list[dict], path: Path) -> None:
    """e_distance against η, one line per dataset (seed), one panel per data size."""
    import matplotlib.pyplot as plt

    sizes = list(dict.fromkeys(r["trial"]["data_size"] for r in records))
    noises = list(dict.fromkeys(r["trial"]["noise"] for r in records))
    seeds = sorted({r["trial"]["seed"] for r in records})
    fig, axes = plt.subplots(1, len(sizes), figsize=(5 * len(sizes), 4), squeeze=False)
    for ax, n in zip(axes[0], sizes, strict=True):
        for s in seeds:
            vals = [next((r["metrics"]["e_distance"] for r in
                          _where(records, data_size=n, noise=eta, seed=s)), np.nan)
                    for eta in noises]
            ax.plot(noises, vals, "o-", alpha=0.6, linewidth=1)
        ax.set_yscale("log")
        ax.set_xlabel("noise level η")
        ax.set_ylabel("e_distance")
        ax.set_title(f"{n} data points: one line per dataset (seed)")
        ax.grid(alpha=0.3)
    save_figure(fig, path)


VALIDATION_METHODS = {"faithful": "Soner condition", "speed": "speed model (NTField)"}
VALIDATION_METRICS = (*METRICS, "mean_abs_distance")


def validation(records: list[dict], command: str) -> tuple[str, dict]:
    """Framework validation: one row per domain and method (Soner condition, speed model)."""
    seeds = len({r["trial"]["seed"] for r in records})
    lines = ["# Framework validation: Soner condition against the NTField speed model", "",
             f"Physics only, {seeds} seeds (goal drawn in [-1, 0] × [0, 1]); each cell mean ± "
             f"std (min, max) against the exact geodesic distance. Regenerate: `{command}`.", "",
             "| domain | method | trials | " + " | ".join(VALIDATION_METRICS) + " | iterations |",
             "|---|---|---|" + "---|" * len(VALIDATION_METRICS) + "---|"]
    summary: dict[str, Any] = {"rows": []}
    for domain in dict.fromkeys(r["trial"]["domain"] for r in records):
        for variant in dict.fromkeys(r["trial"]["variant"] for r in records):
            recs = _where(records, domain=domain, variant=variant)
            stats = {m: metric_stats(recs, m) for m in VALIDATION_METRICS}
            its = [r["train"]["iterations"] for r in recs]
            it_cell = f"{np.mean(its):.0f} ± {np.std(its):.0f}" if its else "—"
            lines.append(f"| {domain} | {VALIDATION_METHODS.get(variant, variant)} | "
                         f"{len(recs)} | " + " | ".join(cell(stats[m]) for m in
                                                         VALIDATION_METRICS) + f" | {it_cell} |")
            summary["rows"].append({"domain": domain, "method": variant, "n": len(recs),
                                    **stats, "iterations": its})
    return "\n".join(lines) + "\n", summary


def compare(old: list[float], new: list[float]) -> dict[str, Any]:
    """Both cells' statistics and whether the new mean is within one old std of the old
    mean (and the old mean within one new std of the new one)."""
    so, sn = statistics(old), statistics(new)
    delta = abs(sn["mean"] - so["mean"])
    return {"old": so, "new": sn, "delta_mean": delta,
            "agree": bool(delta <= so["std"] and delta <= sn["std"])}


def recheck(pairs: dict[int, list[tuple[int, dict, dict]]], domain: str, seeds: list[int],
            command: str) -> tuple[str, dict]:
    """Per data size, the committed trials' metrics against today's: ``pairs`` is size ->
    [(seed, committed metrics, re-run metrics)]."""
    lines = [f"# Ablation re-check: {domain}, current trainer against the committed trials",
             "", "Committed trials: `results/trials/NAME.json` (autograd training step); "
             "re-run: `results/trials/NAME-cHASH.json` (today's trainer, the same seeds). "
             "Agree: each mean within one (population) std of the other.", "",
             f"Re-run: `{command}` (seeds {seeds[0]}..{seeds[-1]})", "",
             "| data | metric | committed | re-run | Δ mean | agree |", "|---|---|---|---|---|---|"]
    cells: dict[str, Any] = {}
    per_seed: dict[str, Any] = {}
    for n, ps in pairs.items():
        per_seed[str(n)] = [{"seed": s, "old": o["e_distance"], "new": w["e_distance"]}
                            for s, o, w in ps]
        for m in METRICS:
            c = compare([o[m] for _, o, _ in ps], [w[m] for _, _, w in ps])
            cells[f"{n}/{m}"] = c
            lines.append(f"| {n} | {m} | {c['old']['mean']:.3g} ± {c['old']['std']:.3g} | "
                         f"{c['new']['mean']:.3g} ± {c['new']['std']:.3g} | "
                         f"{c['delta_mean']:.3g} | {'yes' if c['agree'] else 'no'} |")
    lines += ["", f"Trials compared per cell: {len(seeds)} seeds.", ""]
    return "\n".join(lines), {"cells": cells, "per_seed_e_distance": per_seed}


def _fmt(s: dict[str, float]) -> str:
    return "—" if s["n"] == 0 else f"{s['mean']:.3g} ± {s['std']:.3g} (n={s['n']})"


def _per_seed(row: dict[str, Any], capability: str, key: str) -> np.ndarray:
    """A row's per-seed values of ``key`` under ``capability``, NaN where a trial is missing."""
    return np.array([np.nan if x is None else x
                     for x in row["capabilities"][capability][f"per_seed_{key}"]], dtype=float)


def capability_rows(per_cap: dict[str, dict[str, list[dict | None]]],
                    committed: dict[str, list[dict | None]]) -> dict[str, Any]:
    """Per row (name -> records per seed under each capability, None where missing): e_distance
    and iterations per capability, the committed row's e_distance, and per pair of
    capabilities how far the same seeds moved."""
    rows: dict[str, Any] = {}
    for name, old in committed.items():
        caps = {c: recs[name] for c, recs in per_cap.items()}
        row: dict[str, Any] = {"capabilities": {}}
        for c, recs in caps.items():
            done = [r for r in recs if r is not None]
            row["capabilities"][c] = {
                "e_distance": statistics(r["metrics"]["e_distance"] for r in done),
                "iterations": statistics(r["train"]["iterations"] for r in done),
                "per_seed_e_distance": [r["metrics"]["e_distance"] if r else None for r in recs],
                "per_seed_iterations": [r["train"]["iterations"] if r else None for r in recs]}
        row["committed"] = {"e_distance": statistics(r["metrics"]["e_distance"]
                                                     for r in old if r)}
        pairs, names = {}, list(caps)
        for i, a in enumerate(names):
            for b in names[i + 1:]:
                da, db = (_per_seed(row, c, "e_distance") for c in (a, b))
                ia, ib = (_per_seed(row, c, "iterations") for c in (a, b))
                pairs[f"{a} vs {b}"] = {
                    "seeds_same_iterations": int(np.sum(ia == ib)),
                    "median_abs_iterations": float(np.nanmedian(np.abs(ia - ib))),
                    "max_abs_iterations": float(np.nanmax(np.abs(ia - ib))),
                    "median_rel_e_distance": float(np.nanmedian(np.abs(da - db)
                                                                / np.maximum(da, db))),
                    "max_rel_e_distance": float(np.nanmax(np.abs(da - db) / np.maximum(da, db))),
                    "max_e_distance_ratio": float(np.nanmax(np.maximum(da, db)
                                                            / np.minimum(da, db))),
                    "mean_shift_in_stds": float(abs(np.nanmean(da) - np.nanmean(db))
                                                / max(np.nanstd(da), np.nanstd(db)))}
        row["pairs"] = pairs
        rows[name] = row
    return rows


def capability(rows: dict[str, Any], command: str, seeds: int) -> str:
    """The cross-capability markdown: each row's statistics per capability, then per pair."""
    caps = list(next(iter(rows.values()))["capabilities"]) if rows else []
    lines = ["# The 2D reproduction across torch CPU capabilities", "",
             f"Re-run: `{command}` (seeds 0-{seeds - 1}, faithful variant, paper's stopping "
             "rule, one thread per trial). Each capability ran in its own process with "
             "`ATEN_CPU_CAPABILITY` set; provenance of each trial names the capability torch "
             "used and the CPU model.", "",
             "| row | " + " | ".join(f"{c}: e_distance" for c in caps)
             + " | committed table (as of 5cad74a) | " + " | ".join(f"{c}: iterations"
                                                                  for c in caps) + " |",
             "|---|" + "---|" * (2 * len(caps) + 1)]
    for name, row in rows.items():
        lines.append(f"| {name} | " + " | ".join(_fmt(row["capabilities"][c]["e_distance"])
                                                 for c in caps)
                     + f" | {_fmt(row['committed']['e_distance'])} | "
                     + " | ".join(_fmt(row["capabilities"][c]["iterations"]) for c in caps)
                     + " |")
    lines += ["", "Per seed, between capabilities (same seed, same code, same machine):", "",
              "| row | pair | seeds stopping at the same iteration | iterations apart (median, "
              "max) | e_distance apart, relative to the larger (median, max) | largest e_distance "
              "ratio | row means apart, in row stds |",
              "|---|---|---|---|---|---|---|"]
    for name, row in rows.items():
        for pair, p in row["pairs"].items():
            lines.append(f"| {name} | {pair} | {p['seeds_same_iterations']} of {seeds} | "
                         f"{p['median_abs_iterations']:.0f}, {p['max_abs_iterations']:.0f} | "
                         f"{p['median_rel_e_distance']:.0%}, {p['max_rel_e_distance']:.0%} | "
                         f"{p['max_e_distance_ratio']:.1f}x | {p['mean_shift_in_stds']:.2f} |")
    return "\n".join(lines) + "\n"
