"""Framework validation: the Soner boundary condition against the NTField speed model.

Both fields share the network body, batches, optimiser and convergence rule; only the boundary
treatment differs (Soner: ‖∇d‖ = 1 plus ReLU(∇d·n) on the boundary; speed: ‖∇T‖ = 1/S* with
the paper's d_min = 0.1, d_max = 0.2, s_const = 1). Physics only (no data), seeds 0..11 as in the
ablations (the seed draws the goal in [-1, 0] × [0, 1]); the square of side 2 is the 'convex'
domain. The Soner trials are the quantity ablation's size-0 trials (shared files, run once).

Run: .venv/bin/python experiments/validation_square.py [--workers 2] [--seeds 0 1 ...]
Writes results/validation_speed_vs_soner.{md,json} and results/validation_contours.png.
"""

from __future__ import annotations

import argparse
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
from ablation_common import RESULTS, SEEDS, cell, machine, metric_stats, write_summary, write_text  # noqa: E402
from cspace_geodesic.viz.field_figure import draw_field  # noqa: E402

from cspace_geodesic.core.atomic_io import write_atomic  # noqa: E402
from cspace_geodesic.domains.loading import load_domain  # noqa: E402
from cspace_geodesic.evaluation.ablation import Trial, run_sweep, sample_goal, variant_config  # noqa: E402
from cspace_geodesic.training.polygon import train_polygon  # noqa: E402

DOMAINS = ("convex", "non_convex", "non_simply_connected")
METHODS = {"faithful": "Soner condition", "speed": "speed model (NTField)"}
METRICS = ("e_distance", "e_gradient", "e_boundary", "mean_abs_distance")


def table(records: dict[tuple[str, str], list[dict]], seconds: float) -> tuple[str, dict]:
    """Markdown and JSON summaries: one row per domain and method."""
    lines = ["# Framework validation: Soner condition against the NTField speed model", "",
             "Physics only, 12 seeds (goal drawn in [-1, 0] × [0, 1]); each cell mean ± std "
             "(min, max) against the exact geodesic distance. Regenerate: "
             "`.venv/bin/python experiments/validation_square.py`.", "",
             "| domain | method | trials | " + " | ".join(METRICS) + " | iterations |",
             "|---|---|---|" + "---|" * len(METRICS) + "---|"]
    summary: dict = {"machine": machine(), "seconds": seconds, "rows": []}
    for domain in DOMAINS:
        for variant, label in METHODS.items():
            recs = [r for r in records[(domain, variant)] if r["status"] == "ok"]
            stats = {m: metric_stats(recs, m) for m in METRICS}
            its = [r["train"]["iterations"] for r in recs]
            it_cell = f"{np.mean(its):.0f} ± {np.std(its):.0f}" if its else "—"
            lines.append(f"| {domain} | {label} | {len(recs)} | "
                         + " | ".join(cell(stats[m]) for m in METRICS) + f" | {it_cell} |")
            summary["rows"].append({"domain": domain, "method": variant, "n": len(recs),
                                    **stats, "iterations": its})
    return "\n".join(lines) + "\n", summary


def figure(seed: int) -> None:
    """Equidistant contours of both fields (and the exact ones, dashed) per domain."""
    fig, axes = plt.subplots(len(DOMAINS), 2, figsize=(9, 4.4 * len(DOMAINS)))
    for row, domain in enumerate(DOMAINS):
        for col, (variant, label) in enumerate(METHODS.items()):
            trial = Trial(domain, 0, 0.0, seed, variant)
            run = train_polygon(load_domain(domain), sample_goal(domain, seed), 0, 0.0,
                                variant_config(trial), progress=False)
            ax = axes[row, col]
            draw_field(ax, run.field, None, run.reference)
            ax.set_title(f"{domain}: {label}\ne_distance {run.metrics.e_distance:.3f}, "
                         f"mean |error| {run.metrics.mean_abs_distance:.3f}", fontsize=9)
    fig.suptitle("learned contours (white), exact geodesic (dashed), seed "
                 f"{seed}", fontsize=10)
    fig.tight_layout()
    path = RESULTS / "validation_contours.png"
    write_atomic(path, lambda tmp: fig.savefig(tmp, dpi=80, format="png"))
    plt.close(fig)
    print(f"wrote {path}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--seeds", type=int, nargs="+", default=SEEDS)
    p.add_argument("--figure-seed", type=int, default=0)
    p.add_argument("--no-figure", action="store_true")
    p.add_argument("--quiet", action="store_true")
    args = p.parse_args()
    torch.set_num_threads(1)
    keys = [(d, v) for d in DOMAINS for v in METHODS]
    trials = [Trial(d, 0, 0.0, s, v) for d, v in keys for s in args.seeds]
    start = time.perf_counter()
    done = run_sweep(trials, RESULTS, workers=args.workers, progress=not args.quiet)
    seconds = time.perf_counter() - start
    by_key = {k: [r for r in done if (r["trial"]["domain"], r["trial"]["variant"]) == k]
              for k in keys}
    md, summary = table(by_key, seconds)
    write_text(RESULTS / "validation_speed_vs_soner.md", md)
    write_summary(RESULTS / "validation_speed_vs_soner.json", summary, vars(args))
    print(md)
    if not args.no_figure:
        figure(args.figure_seed)


if __name__ == "__main__":
    main()
