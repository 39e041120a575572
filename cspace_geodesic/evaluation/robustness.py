"""Seeds as a measurement (issue 28): per (domain, data size, seed), the default 'fit' stopping
rule against the paper's rule, or against the fit rule with a training lever (``LEVERS``), with
fixed goals (``GOALS``) and errors against the exact geodesic on the fixed 4 000-point set.

A record is ``OUT/records[-LEVER]/DOMAIN-nDATA-sSEED.json``; one already there is kept, so an
interrupted sweep goes on where it stopped. The paper's result is the fit run's field where
that rule first held (``on_paper_stop``) when the fit rule changed nothing before (no restore,
no escape), else a run of its own with ``convergence = "paper"``.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
"""The checkout (the narrow-passage polygons are read from its experiments/paper/domains/)."""
POLYGONS = ROOT / "experiments" / "paper" / "domains"
"""The narrow-passage polygons (maze, comb, spiral), written by make_domains.py there."""
GOALS: dict[str, tuple[float, float]] = {
    "convex": (-0.5, 0.5), "non_convex": (-0.5, 0.5), "non_simply_connected": (-0.5, 0.5),
    "maze": (-0.75, -0.75), "comb": (-0.45, 0.85), "spiral": (0.0, 0.0),
}
"""Sweep domain -> its goal (built-in names, or a polygon in ``POLYGONS``)."""
LEVERS: dict[str, dict[str, Any]] = {
    "to-max": {"min_iterations": 10_000},
    "curriculum": {"curriculum_iterations": 2000, "curriculum_metric": "graph"},
    "residual-sampling": {"adaptive_fraction": 0.5},
    "fourier": {"fourier_features": 32, "fourier_scale": 2.0},
    "fourier-to-max": {"fourier_features": 32, "fourier_scale": 2.0, "min_iterations": 10_000},
    "soner_weight_10": {"weight_soner": 10.0},
    "euclidean_curriculum_1000": {"curriculum_iterations": 1000,
                                  "curriculum_metric": "euclidean"},
    "graph_curriculum_1000": {"curriculum_iterations": 1000, "curriculum_metric": "graph"},
    "residual_resampling_0.5": {"adaptive_fraction": 0.5},
    "residual_resampling_0.5_soner_10": {"adaptive_fraction": 0.5, "weight_soner": 10.0},
}
"""Named TrainConfig overrides on the fit rule: 'to-max' never stops before max_iterations,
'curriculum' grows the physics region from the goal along the free-space graph over 2000
iterations, 'residual-sampling' draws half the interior batch where the Eikonal residual is
high, 'fourier' feeds 32 random Fourier features (σ = 2), 'fourier-to-max' both; the
underscored ones are the physics-only options (sweep-2d's 'options' study)."""
GOOD = 0.15
"""A run 'finds the field' when its max error is at most this (issue 28's target)."""


def domain_spec(name: str) -> str:
    """What load_domain reads for a sweep domain: a built-in name or its polygon's path."""
    if name not in GOALS:
        raise ValueError(f"unknown sweep domain {name!r}; expected one of {list(GOALS)}")
    path = POLYGONS / f"{name}.geojson"
    return str(path) if path.exists() else name


def record_path(out: Path, domain: str, size: int, seed: int, lever: str | None = None) -> Path:
    folder = "records" if lever is None else f"records-{lever}"
    return Path(out) / folder / f"{domain}-n{size}-s{seed}.json"


def problem(name: str) -> tuple:
    """(domain, goal [2], exact evaluation set) of a sweep domain; torch on one thread."""
    import torch

    from cspace_geodesic.domains.loading import load_domain
    from cspace_geodesic.field.metrics import evaluation_set
    from cspace_geodesic.reference.exact_polygon import ExactPolygonReference

    torch.set_num_threads(1)
    domain, goal = load_domain(domain_spec(name)), np.array(GOALS[name])
    return domain, goal, evaluation_set(domain, ExactPolygonReference(domain, goal))


def _head(name: str, size: int, seed: int) -> dict:
    return {"domain": name, "data": size, "seed": seed, "goal": list(GOALS[name])}


def _fit_record(run, seconds: float) -> dict:
    """What a record keeps of a fit-rule run (training/polygon.py's result)."""
    return {"metrics": run.metrics.to_json(), "iterations": run.result.iterations,
            "seconds": seconds, "converged": run.result.converged,
            "escapes": list(run.result.escapes), "restores": list(run.result.restores),
            "data_fit": run.fit.to_json()}


def run_lever(job: tuple[Path, str, int, int, str]) -> dict:
    """Train one (out, domain, size, seed, lever) with the fit rule and ``LEVERS[lever]``."""
    from cspace_geodesic.field.config import TrainConfig
    from cspace_geodesic.training.polygon import train_polygon

    out, name, size, seed, lever = job
    domain, goal, evalset = problem(name)
    rec = {**_head(name, size, seed), "variant": lever, "overrides": LEVERS[lever]}
    t0 = time.perf_counter()
    try:
        run = train_polygon(domain, goal, size, 0.0,
                            TrainConfig(seed=seed).replace(**LEVERS[lever]),
                            progress=False, evalset=evalset)
    except RuntimeError as exc:
        return _save(out, {**rec, "error": str(exc)})
    return _save(out, {**rec, "fit": _fit_record(run, time.perf_counter() - t0)})


def run_rules(job: tuple[Path, str, int, int]) -> dict:
    """Train one (out, domain, size, seed) with the fit rule (and, when needed, the paper's)."""
    from cspace_geodesic.field.config import TrainConfig
    from cspace_geodesic.field.field import Field
    from cspace_geodesic.field.metrics import evaluate
    from cspace_geodesic.training.polygon import train_polygon

    out, name, size, seed = job
    domain, goal, evalset = problem(name)
    config = TrainConfig(seed=seed)
    seen: dict = {}

    def at_paper_stop(model, iteration: int) -> None:
        was = model.training
        model.eval()
        seen["metrics"] = evaluate(Field(model=model, domain=domain, goal=goal, config=config),
                                   evalset).to_json()
        seen["iteration"] = iteration
        model.train(was)

    t0 = time.perf_counter()
    try:
        fit = train_polygon(domain, goal, size, 0.0, config, progress=False, evalset=evalset,
                            on_paper_stop=at_paper_stop)
    except RuntimeError as exc:  # diverged past max_rollbacks: a result too, not a crash
        return _save(out, {**_head(name, size, seed), "error": str(exc)})
    fit_seconds = time.perf_counter() - t0
    changed = [e for e in (*fit.result.escapes, *fit.result.restores)
               if fit.result.paper_stop is None or e <= fit.result.paper_stop]
    if seen and not changed:
        paper = {"metrics": seen["metrics"], "iterations": seen["iteration"],
                 "seconds": fit_seconds * seen["iteration"] / fit.result.iterations,
                 "from": "the fit run at the paper's stop"}
    else:
        t0 = time.perf_counter()
        run = train_polygon(domain, goal, size, 0.0, config.replace(convergence="paper"),
                            progress=False, evalset=evalset)
        paper = {"metrics": run.metrics.to_json(), "iterations": run.result.iterations,
                 "seconds": time.perf_counter() - t0, "from": "a run of its own"}
    return _save(out, {**_head(name, size, seed), "fit": _fit_record(fit, fit_seconds),
                       "paper": paper})


def _save(out: Path, rec: dict) -> dict:
    from cspace_geodesic.core.atomic_io import write_atomic

    path = record_path(out, rec["domain"], rec["data"], rec["seed"], rec.get("variant"))
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, lambda tmp: tmp.write_text(json.dumps(rec, indent=1)))
    return rec


def lever_table(out: Path, lever: str, jobs: list[tuple[str, int, int]]) -> str:
    """Markdown: per (domain, size), the default fit run against the lever on the seeds both
    have: seeds found, median / worst max error, median seconds."""
    lines = [f"| domain | data | seeds | found, fit | found, {lever} | max error fit (median "
             f"/ worst) | max error {lever} | s fit | s {lever} |", "|" + "---|" * 9]
    for name, size in dict.fromkeys((d, n) for d, n, _ in jobs):
        pairs = []
        for seed in sorted({s for d, n, s in jobs if (d, n) == (name, size)}):
            base = record_path(out, name, size, seed)
            var = record_path(out, name, size, seed, lever)
            if base.exists() and var.exists():
                b, v = json.loads(base.read_text()), json.loads(var.read_text())
                if "error" not in b and "error" not in v:
                    pairs.append((b["fit"], v["fit"]))
        if not pairs:
            continue
        cols = []
        for k in (0, 1):
            e = np.array([p[k]["metrics"]["e_distance"] for p in pairs])
            cols.append((int((e <= GOOD).sum()), float(np.median(e)), float(e.max()),
                         float(np.median([p[k]["seconds"] for p in pairs]))))
        (fb, mb, wb, sb), (fv, mv, wv, sv) = cols
        lines.append(f"| {name} | {size} | {len(pairs)} | {fb} | {fv} | {mb:.3f} / {wb:.2f} | "
                     f"{mv:.3f} / {wv:.2f} | {sb:.0f} | {sv:.0f} |")
    return "\n".join(lines) + "\n"


def summarise(records: list[dict]) -> tuple[dict, str]:
    """Per (domain, size, rule): seeds found (max error <= GOOD), median / worst max error,
    median mean error, median seconds; and a markdown table."""
    rows, table = [], []
    keys = sorted({(r["domain"], r["data"]) for r in records},
                  key=lambda k: (list(GOALS).index(k[0]), k[1]))
    for name, size in keys:
        rs = [r for r in records if r["domain"] == name and r["data"] == size]
        row = {"domain": name, "data": size, "seeds": len(rs)}
        for rule in ("paper", "fit"):
            emax = np.array([r[rule]["metrics"]["e_distance"] for r in rs])
            emean = np.array([r[rule]["metrics"]["mean_abs_distance"] for r in rs])
            secs = np.array([r[rule]["seconds"] for r in rs])
            row[rule] = {"found": int((emax <= GOOD).sum()), "median_max": float(np.median(emax)),
                         "worst_max": float(emax.max()), "median_mean": float(np.median(emean)),
                         "median_seconds": float(np.median(secs))}
        bad = [r["fit"]["metrics"]["e_distance"] > GOOD for r in rs]
        row["doubtful"] = int(sum(r["fit"]["data_fit"]["doubtful"] for r in rs))
        row["doubtful_and_bad"] = int(sum(r["fit"]["data_fit"]["doubtful"] and b
                                          for r, b in zip(rs, bad, strict=True)))
        row["bad"] = int(sum(bad))
        rows.append(row)
        p, f = row["paper"], row["fit"]
        table.append(f"| {name} | {size} | {len(rs)} | {p['found']} | {f['found']} | "
                     f"{p['median_max']:.3f} / {p['worst_max']:.2f} | "
                     f"{f['median_max']:.3f} / {f['worst_max']:.2f} | "
                     f"{p['median_mean']:.4f} | {f['median_mean']:.4f} | "
                     f"{p['median_seconds']:.0f} | {f['median_seconds']:.0f} | "
                     f"{row['doubtful_and_bad']} of {row['bad']} |")
    head = ("| domain | data | seeds | found, paper | found, fit | max error paper (median / "
            "worst) | max error fit | mean error paper (median) | mean error fit | s paper | "
            "s fit | bad fit runs flagged doubtful |\n|" + "---|" * 12)
    return {"good": GOOD, "rows": rows}, head + "\n" + "\n".join(table) + "\n"


def figure(records: list[dict], path: Path) -> None:
    """Max error per seed, paper's rule against the fit rule, one panel per data size."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sizes = sorted({r["data"] for r in records})
    names = [n for n in GOALS if any(r["domain"] == n for r in records)]
    fig, axes = plt.subplots(1, len(sizes), figsize=(6 * len(sizes), 4.2), squeeze=False)
    for ax, size in zip(axes[0], sizes, strict=True):
        for i, name in enumerate(names):
            rs = [r for r in records if r["domain"] == name and r["data"] == size]
            for j, (rule, colour) in enumerate((("paper", "tab:red"), ("fit", "tab:blue"))):
                e = [r[rule]["metrics"]["e_distance"] for r in rs]
                x = i + (j - 0.5) * 0.3 + np.linspace(-0.06, 0.06, len(e))
                ax.scatter(x, e, s=14, color=colour, label=(f"{rule} rule" if i == 0 else None))
        ax.axhline(GOOD, color="grey", lw=0.8, ls="--")
        ax.set_yscale("log")
        ax.set_xticks(range(len(names)), names, rotation=20)
        ax.set_title(f"{size} exact data points: max |d − d_gt| per seed")
        ax.legend(loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
