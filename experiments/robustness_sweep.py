"""Seeds as a measurement: max and mean error over 10 seeds, the paper's stopping rule against
the fit-aware default, on the built-in domains and on narrow-passage polygons of our own.

Run: .venv/bin/python experiments/robustness_sweep.py [--domains ...] [--seeds 0 ... 9]
     [--data 10 100] [--workers 2]
Each (domain, data size, seed) trains once with the default 'fit' rule; the paper's rule's
result is the same run's field where that rule first held (``on_paper_stop``), as long as the
fit rule changed nothing before (no restore, no escape): else a second run with
``convergence = "paper"`` gives it. Records go to experiments/results/robustness/records/ (one
JSON each; a record already there is kept, so an interrupted sweep goes on where it stopped),
the summary of every record there (whatever ``--domains`` / ``--seeds`` trained) to
experiments/results/robustness/summary.{json,md} and the figure to robustness.png. Errors
are against the exact geodesic (reference/exact_polygon.py) on the fixed 4 000-point
evaluation set. Seeds draw the data points and the weights; goals are fixed.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

HERE = Path(__file__).parent
OUT = HERE / "results" / "robustness"
DOMAINS: dict[str, tuple[str, tuple[float, float]]] = {
    "convex": ("convex", (-0.5, 0.5)),
    "non_convex": ("non_convex", (-0.5, 0.5)),
    "non_simply_connected": ("non_simply_connected", (-0.5, 0.5)),
    "maze": ("experiments/domains/maze.geojson", (-0.75, -0.75)),
    "comb": ("experiments/domains/comb.geojson", (-0.45, 0.85)),
    "spiral": ("experiments/domains/spiral.geojson", (0.0, 0.0)),
}
"""Name -> (domain argument, goal). The polygons are written by
experiments/domains/make_domains.py."""
VARIANTS: dict[str, dict] = {
    "to-max": {"min_iterations": 10_000},
    "curriculum": {"curriculum_iterations": 2000, "curriculum_metric": "graph"},
    "residual-sampling": {"adaptive_fraction": 0.5},
    "fourier": {"fourier_features": 32, "fourier_scale": 2.0},
    "fourier-to-max": {"fourier_features": 32, "fourier_scale": 2.0, "min_iterations": 10_000},
}
"""``--variant NAME``: the fit rule with these TrainConfig overrides, against the default fit
run of the same seeds (levers for the fields that fit their data and err between it):
'to-max' never stops before max_iterations (restores and escapes on), 'curriculum' grows the
physics region from the goal along the free-space graph over 2000 iterations,
'residual-sampling' draws half the interior batch where the Eikonal residual is high,
'fourier' feeds the network 32 random Fourier features of each point (σ = 2 cycles per
normalised unit) so it can follow distances that change fast across thin walls,
'fourier-to-max' both."""
GOOD = 0.15
"""A run 'finds the field' when its max error is at most this (issue 28's target)."""


def record_path(domain: str, size: int, seed: int, variant: str | None = None) -> Path:
    folder = "records" if variant is None else f"records-{variant}"
    return OUT / folder / f"{domain}-n{size}-s{seed}.json"


def run_variant(job: tuple[str, int, int, str]) -> dict:
    """Train one (domain, size, seed) with the fit rule and ``VARIANTS[variant]``."""
    from cspace_geodesic.field.config import TrainConfig
    from cspace_geodesic.training.polygon import train_polygon

    name, size, seed, variant = job
    domain, goal, evalset = _problem(name)
    rec = {**_head(name, size, seed), "variant": variant, "overrides": VARIANTS[variant]}
    t0 = time.perf_counter()
    try:
        run = train_polygon(domain, goal, size, 0.0,
                            TrainConfig(seed=seed).replace(**VARIANTS[variant]),
                            progress=False, evalset=evalset)
    except RuntimeError as exc:
        return _save({**rec, "error": str(exc)})
    return _save({**rec, "fit": _fit_record(run, time.perf_counter() - t0)})


def _problem(name: str) -> tuple:
    """(domain, goal [2], exact evaluation set) of a sweep domain; torch on one thread."""
    import torch

    from cspace_geodesic.domains.loading import load_domain
    from cspace_geodesic.field.metrics import evaluation_set
    from cspace_geodesic.reference.exact_polygon import ExactPolygonReference

    torch.set_num_threads(1)
    spec, goal_xy = DOMAINS[name]
    domain = load_domain(HERE.parent / spec if spec.endswith(".geojson") else spec)
    goal = np.array(goal_xy)
    return domain, goal, evaluation_set(domain, ExactPolygonReference(domain, goal))


def _head(name: str, size: int, seed: int) -> dict:
    return {"domain": name, "data": size, "seed": seed, "goal": list(DOMAINS[name][1])}


def _fit_record(run, seconds: float) -> dict:
    """What a record keeps of a fit-rule run (training/polygon.py's result)."""
    return {"metrics": run.metrics.to_json(), "iterations": run.result.iterations,
            "seconds": seconds, "converged": run.result.converged,
            "escapes": list(run.result.escapes), "restores": list(run.result.restores),
            "data_fit": run.fit.to_json()}


def variant_table(variant: str, jobs: list[tuple[str, int, int]]) -> str:
    """Markdown: per (domain, size), the default fit run against the variant on the seeds both
    have: seeds found, median / worst max error, median seconds."""
    lines = [f"| domain | data | seeds | found, fit | found, {variant} | max error fit (median "
             f"/ worst) | max error {variant} | s fit | s {variant} |", "|" + "---|" * 9]
    for name, size in dict.fromkeys((d, n) for d, n, _ in jobs):
        pairs = []
        for seed in sorted({s for d, n, s in jobs if (d, n) == (name, size)}):
            base, var = record_path(name, size, seed), record_path(name, size, seed, variant)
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


def run_one(job: tuple[str, int, int]) -> dict:
    """Train one (domain, size, seed) with the fit rule (and, when needed, the paper's)."""
    from cspace_geodesic.field.config import TrainConfig
    from cspace_geodesic.field.field import Field
    from cspace_geodesic.field.metrics import evaluate
    from cspace_geodesic.training.polygon import train_polygon

    name, size, seed = job
    domain, goal, evalset = _problem(name)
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
        return _save({**_head(name, size, seed), "error": str(exc)})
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
    return _save({**_head(name, size, seed), "fit": _fit_record(fit, fit_seconds),
                  "paper": paper})


def _save(rec: dict) -> dict:
    path = record_path(rec["domain"], rec["data"], rec["seed"], rec.get("variant"))
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(rec, indent=1))
    return rec


def summarise(records: list[dict]) -> tuple[dict, str]:
    """Per (domain, size, rule): seeds found (max error <= GOOD), median / worst max error,
    median mean error, median seconds; and a markdown table."""
    rows, table = [], []
    keys = sorted({(r["domain"], r["data"]) for r in records},
                  key=lambda k: (list(DOMAINS).index(k[0]), k[1]))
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
        row["doubtful"] = int(sum(r["fit"]["data_fit"]["doubtful"] for r in rs))
        row["doubtful_and_bad"] = int(sum(r["fit"]["data_fit"]["doubtful"]
                                          and r["fit"]["metrics"]["e_distance"] > GOOD
                                          for r in rs))
        row["bad"] = int(sum(r["fit"]["metrics"]["e_distance"] > GOOD for r in rs))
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
    names = [n for n in DOMAINS if any(r["domain"] == n for r in records)]
    fig, axes = plt.subplots(1, len(sizes), figsize=(6 * len(sizes), 4.2), squeeze=False)
    for ax, size in zip(axes[0], sizes, strict=True):
        for i, name in enumerate(names):
            rs = [r for r in records if r["domain"] == name and r["data"] == size]
            for j, (rule, colour) in enumerate((("paper", "tab:red"), ("fit", "tab:blue"))):
                e = [r[rule]["metrics"]["e_distance"] for r in rs]
                x = i + (j - 0.5) * 0.3 + np.linspace(-0.06, 0.06, len(e))
                ax.scatter(x, e, s=14, color=colour,
                           label=(f"{rule} rule" if i == 0 else None))
        ax.axhline(GOOD, color="grey", lw=0.8, ls="--")
        ax.set_yscale("log")
        ax.set_xticks(range(len(names)), names, rotation=20)
        ax.set_title(f"{size} exact data points: max |d − d_gt| per seed")
        ax.legend(loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    from cspace_geodesic.core.atomic_io import write_json
    from cspace_geodesic.core.provenance import capture, stamped

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--domains", nargs="+", choices=list(DOMAINS), default=list(DOMAINS))
    p.add_argument("--seeds", type=int, nargs="+", default=list(range(10)))
    p.add_argument("--data", type=int, nargs="+", default=[100, 10])
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--summary-only", action="store_true",
                   help="tabulate the records already there, train nothing")
    p.add_argument("--variant", choices=list(VARIANTS), default=None,
                   help="train only the fit rule with these overrides, against the default "
                        "fit records of the same seeds (results in variant-NAME.md)")
    args = p.parse_args()
    capture()
    jobs = [(d, n, s) for n in args.data for d in args.domains for s in args.seeds]
    if args.variant is not None:
        return sweep_variant(args, jobs)
    todo = [j for j in jobs if not record_path(*j).exists()]
    if todo and not args.summary_only:
        _train(run_one, todo, args.workers, "sweep",
               lambda rec: f"max error paper {rec['paper']['metrics']['e_distance']:.3f}, fit "
                           f"{rec['fit']['metrics']['e_distance']:.3f}")
    # the summary tabulates every record there, so runs split by --domains / --seeds in two
    # processes each leave the whole table (the last to finish writes it)
    records = [json.loads(f.read_text()) for f in sorted((OUT / "records").glob("*.json"))]
    failed = [r for r in records if "error" in r]
    records = [r for r in records if "error" not in r]
    summary, table = summarise(records)
    summary["failed"] = failed
    if failed:
        names = ", ".join(f"{r['domain']} n={r['data']} seed {r['seed']}" for r in failed)
        table += f"\nFailed runs (training diverged past its rollbacks): {names}\n"
    write_json(OUT / "summary.json", stamped(summary, {"args": vars(args)}))
    (OUT / "summary.md").write_text(
        "# Robustness over seeds: the paper's stopping rule against the fit rule\n\n"
        f"Re-run: `.venv/bin/python experiments/robustness_sweep.py` (records kept in records/; "
        f"delete them to retrain). 'found': seeds with max error <= {GOOD}.\n\n" + table)
    figure(records, OUT / "robustness.png")
    print(table)


def _train(function: Callable[[tuple], dict], todo: list[tuple], workers: int, desc: str,
           outcome: Callable[[dict], str]) -> None:
    """``function`` over the jobs ``todo`` in ``workers`` processes, with a progress bar and a
    line per record: its job, and ``outcome(record)`` or why it failed."""
    from tqdm.auto import tqdm

    with ProcessPoolExecutor(workers) as pool:
        for rec in tqdm(pool.map(function, todo), total=len(todo), desc=desc):
            variant = f" {rec['variant']}" if "variant" in rec else ""
            print(f"{rec['domain']} n={rec['data']} seed {rec['seed']}{variant}: "
                  + (f"failed: {rec['error']}" if "error" in rec else outcome(rec)), flush=True)


def sweep_variant(args: argparse.Namespace, jobs: list[tuple[str, int, int]]) -> None:
    """Train the variant where its record is missing; write its table against the fit rule."""
    todo = [(*j, args.variant) for j in jobs if not record_path(*j, args.variant).exists()]
    if todo and not args.summary_only:
        _train(run_variant, todo, args.workers, args.variant,
               lambda rec: f"max error {rec['fit']['metrics']['e_distance']:.3f}")
    done = [j for j in jobs if record_path(*j, args.variant).exists()]
    table = variant_table(args.variant, done)
    (OUT / f"variant-{args.variant}.md").write_text(
        f"# The fit rule against the fit rule with `{args.variant}` "
        f"({VARIANTS[args.variant]})\n\nRe-run: `OMP_NUM_THREADS=1 .venv/bin/python "
        f"experiments/robustness_sweep.py --variant {args.variant} --domains "
        f"{' '.join(dict.fromkeys(d for d, _, _ in done))} --data "
        f"{' '.join(str(n) for n in dict.fromkeys(n for _, n, _ in done))} --seeds "
        f"{' '.join(str(s) for s in sorted({s for _, _, s in done}))}` (records in "
        f"records-{args.variant}/). 'found': max error <= {GOOD}.\n\n" + table)
    print(table)


if __name__ == "__main__":
    main()
