"""The 2D paper figures that retrain chosen trials (one thread: the recorded trials' numbers).

- `ablation`: one_point_matters.png (non-convex, one data point: the best and the worst
  finished trial) and noise_robustness.png (the best and the worst 10-point dataset at η = 0,
  each at η = 0 and 0.25); run after quantity_faithful.toml and noise_faithful.toml.
- `validation`: validation_contours.png, the Soner condition and the speed model, physics
  only, on each domain (one seed).

Run: OMP_NUM_THREADS=1 .venv/bin/python experiments/paper/figures.py ablation [--variant V]
     OMP_NUM_THREADS=1 .venv/bin/python experiments/paper/figures.py validation [--seed 0]
Writes into experiments/results/.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import torch  # noqa: E402
from cspace_geodesic.viz.field_figure import draw_field  # noqa: E402

from cspace_geodesic.evaluation.ablation import Trial, load_record, train_trial, trial_path  # noqa: E402
from cspace_geodesic.evaluation.sweep_report import VALIDATION_METHODS, save_figure  # noqa: E402

RESULTS = Path(__file__).parents[1] / "results"
DOMAINS = ("convex", "non_convex", "non_simply_connected")


def finished(size: int, variant: str) -> list[Trial]:
    """The finished non-convex trials of ``size`` points at η = 0, best first."""
    done = [(rec["metrics"]["e_distance"], t) for s in range(12)
            if (rec := load_record(trial_path(RESULTS, t := Trial("non_convex", size, 0.0, s,
                                                                   variant)))) is not None]
    if len(done) < 2:
        raise SystemExit(f"need finished trials of {size} points; run the quantity study first")
    return [t for _, t in sorted(done, key=lambda p: p[0])]


def panel(ax, trial: Trial, label: str, data: bool = True) -> None:
    run = train_trial(trial)
    draw_field(ax, run.field, run.dataset if data else None, run.reference)
    ax.set_title(f"{label}\nseed {trial.seed}, η={trial.noise:g}: "
                 f"e_distance={run.metrics.e_distance:.3f}" if data else
                 f"{label}\ne_distance {run.metrics.e_distance:.3f}, "
                 f"mean |error| {run.metrics.mean_abs_distance:.3f}", fontsize=9)


def ablation(variant: str) -> None:
    suffix = "" if variant == "faithful" else f"_{variant}"
    one = finished(1, variant)
    fig, axes = plt.subplots(1, 2, figsize=(11, 5.5))
    panel(axes[0], one[0], f"one well-placed point (best of {len(one)})")
    panel(axes[1], one[-1], f"one badly placed point (worst of {len(one)})")
    save_figure(fig, RESULTS / f"one_point_matters{suffix}.png", dpi=90)
    ten = finished(10, variant)
    fig, axes = plt.subplots(2, 2, figsize=(11, 11))
    for row, (label, t) in enumerate([("dataset (a): worst at η=0", ten[-1]),
                                      ("dataset (b): best at η=0", ten[0])]):
        for col, eta in enumerate([0.0, 0.25]):
            panel(axes[row, col], Trial(t.domain, t.data_size, eta, t.seed, t.variant), label)
    save_figure(fig, RESULTS / f"noise_robustness{suffix}.png", dpi=90)


def validation(seed: int) -> None:
    fig, axes = plt.subplots(len(DOMAINS), 2, figsize=(9, 4.4 * len(DOMAINS)))
    for row, domain in enumerate(DOMAINS):
        for col, (variant, label) in enumerate(VALIDATION_METHODS.items()):
            panel(axes[row, col], Trial(domain, 0, 0.0, seed, variant), f"{domain}: {label}",
                  data=False)
    fig.suptitle(f"learned contours (white), exact geodesic (dashed), seed {seed}", fontsize=10)
    save_figure(fig, RESULTS / "validation_contours.png", dpi=80)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("figure", choices=["ablation", "validation"])
    p.add_argument("--variant", choices=["faithful", "improved"], default="faithful")
    p.add_argument("--seed", type=int, default=0, help="validation: the seed")
    args = p.parse_args()
    torch.set_num_threads(1)
    ablation(args.variant) if args.figure == "ablation" else validation(args.seed)


if __name__ == "__main__":
    main()
