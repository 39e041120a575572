"""The paper's qualitative figures, from the finished sweeps (retrains the chosen trials):

- one_point_matters.png: non-convex, one data point: the best and the worst of the 12 trials;
- noise_robustness.png: non-convex, two datasets of 10 points (the best and the worst at η = 0),
  each at η = 0 and η = 0.25.

Run after ablation_quantity.py and ablation_noise.py:
    .venv/bin/python experiments/ablation_figures.py [--variant faithful]
"""

from __future__ import annotations

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import torch  # noqa: E402
from ablation_common import RESULTS, SEEDS  # noqa: E402
from cspace_geodesic.viz.field_figure import draw_field  # noqa: E402

from cspace_geodesic.core.atomic_io import write_atomic  # noqa: E402
from cspace_geodesic.domains.loading import load_domain  # noqa: E402
from cspace_geodesic.evaluation.ablation import (  # noqa: E402
    Trial,
    load_record,
    sample_goal,
    trial_path,
    variant_config,
)
from cspace_geodesic.training.polygon import train_polygon  # noqa: E402


def finished(size: int, noise: float, variant: str) -> list[tuple[float, Trial]]:
    """(e_distance, trial) of the finished non-convex trials, best first."""
    out = []
    for s in SEEDS:
        t = Trial("non_convex", size, noise, s, variant)
        rec = load_record(trial_path(RESULTS, t))
        if rec is not None:
            out.append((rec["metrics"]["e_distance"], t))
    if len(out) < 2:
        raise SystemExit(f"need finished trials for size {size}, η={noise}; run the sweeps first")
    return sorted(out, key=lambda p: p[0])


def panel(ax, trial: Trial, label: str) -> None:
    run = train_polygon(load_domain(trial.domain), sample_goal(trial.domain, trial.seed),
                        trial.data_size, trial.noise, variant_config(trial), progress=False)
    draw_field(ax, run.field, run.dataset, run.reference)
    ax.set_title(f"{label}\nseed {trial.seed}, η={trial.noise:g}: "
                 f"e_distance={run.metrics.e_distance:.3f}", fontsize=9)


def save(fig, name: str) -> None:
    fig.tight_layout()
    write_atomic(RESULTS / name, lambda tmp: fig.savefig(tmp, dpi=90, format="png"))
    plt.close(fig)
    print(f"wrote {RESULTS / name}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--variant", choices=["faithful", "improved"], default="faithful")
    args = p.parse_args()
    torch.set_num_threads(1)  # like a sweep trial: the same numbers as the recorded trials
    suffix = "" if args.variant == "faithful" else f"_{args.variant}"

    one = finished(1, 0.0, args.variant)
    fig, axes = plt.subplots(1, 2, figsize=(11, 5.5))
    panel(axes[0], one[0][1], "one well-placed point (best of 12)")
    panel(axes[1], one[-1][1], "one badly placed point (worst of 12)")
    save(fig, f"one_point_matters{suffix}.png")

    ten = finished(10, 0.0, args.variant)
    fig, axes = plt.subplots(2, 2, figsize=(11, 11))
    for row, (label, (_, t)) in enumerate([("dataset (a): worst at η=0", ten[-1]),
                                           ("dataset (b): best at η=0", ten[0])]):
        for col, eta in enumerate([0.0, 0.25]):
            panel(axes[row, col], Trial(t.domain, t.data_size, eta, t.seed, t.variant),
                  label)
    save(fig, f"noise_robustness{suffix}.png")


if __name__ == "__main__":
    main()
