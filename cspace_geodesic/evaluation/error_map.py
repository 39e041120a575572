"""Where a 2D field errs: one run of the robustness sweep (evaluation/robustness.py) retrained
and mapped against the exact geodesic, with the error by true-distance band and the worst
points. Its max error is the sweep record's (the same configuration, the same evaluation set).

Writes OUT/DOMAIN-nDATA-sSEED[-LEVER].{png,md,json}: the signed error d − d_exact on the
sweep's 4 000 evaluation points (red: the field is short), the data points, the goal; mean and
max |error| per band of the exact distance; the 10 worst points with their exact, learned and
Euclidean distances and their distance to the nearest data point.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

BAND = 0.5
"""Width of the exact-distance bands of the table."""


def bands(true: np.ndarray, err: np.ndarray) -> list[dict]:
    """Per band [lo, lo + BAND) of the exact distance: points, mean and max |error|."""
    out = []
    for lo in np.arange(0.0, float(true.max()) + BAND, BAND):
        m = (true >= lo) & (true < lo + BAND)
        if m.any():
            out.append({"from": float(lo), "to": float(lo + BAND), "points": int(m.sum()),
                        "mean_abs": float(np.abs(err[m]).mean()),
                        "max_abs": float(np.abs(err[m]).max())})
    return out


def worst(points: np.ndarray, true: np.ndarray, err: np.ndarray, goal: np.ndarray,
          data: np.ndarray, k: int = 10) -> list[dict]:
    """The k points of largest |error| [k] with what explains them."""
    order = np.argsort(-np.abs(err))[:k]
    nearest = (np.linalg.norm(data[None, :, :] - points[order, None, :], axis=2).min(axis=1)
               if len(data) else np.full(len(order), np.inf))
    return [{"point": points[i].tolist(), "exact": float(true[i]),
             "field": float(true[i] + err[i]), "euclidean": float(np.linalg.norm(points[i] - goal)),
             "nearest_data": float(n)} for i, n in zip(order, nearest, strict=True)]


def markdown(title: str, command: str, summary: dict) -> str:
    lines = [f"# {title}", "", f"Re-run: `{command}`", "",
             f"Max |error| {summary['max_abs']:.3f}, mean {summary['mean_abs']:.4f}; "
             f"{summary['iterations']} iterations, {summary['seconds']:.0f} s; data fit (mean "
             f"relative residual) {100 * summary['data_mean_relative']:.2f} %, max |Δd| on the "
             f"data {summary['data_max_distance']:.3f}.", "",
             "| exact distance | points | mean abs error | max abs error |", "|---|---|---|---|"]
    lines += [f"| {b['from']:.1f}–{b['to']:.1f} | {b['points']} | {b['mean_abs']:.4f} | "
              f"{b['max_abs']:.3f} |" for b in summary["bands"]]
    lines += ["", "| worst point | exact | field | Euclidean | nearest data point |",
              "|---|---|---|---|---|"]
    lines += [f"| ({w['point'][0]:.3f}, {w['point'][1]:.3f}) | {w['exact']:.3f} | "
              f"{w['field']:.3f} | {w['euclidean']:.3f} | {w['nearest_data']:.3f} |"
              for w in summary["worst"]]
    return "\n".join(lines) + "\n"


def figure(path: Path, title: str, points: np.ndarray, err: np.ndarray, data: np.ndarray,
           goal: np.ndarray) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lim = max(float(np.abs(err).max()), 1e-6)
    fig, ax = plt.subplots(figsize=(5.6, 5))
    sc = ax.scatter(*points.T, c=err, s=4, cmap="RdBu", vmin=-lim, vmax=lim)
    if len(data):
        ax.scatter(*data.T, s=14, facecolors="none", edgecolors="k", lw=0.6, label="data")
    ax.plot(*goal, "k*", ms=10, label="goal")
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=9)
    ax.legend(loc="lower right", fontsize=7)
    fig.colorbar(sc, ax=ax, label="d − d_exact")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def map_errors(name: str, size: int, seed: int, lever: str | None, out: Path, command: str,
               config: Any = None) -> dict:
    """Train the sweep's run of (domain, size, seed[, lever]) and write its error map; the
    summary."""
    from cspace_geodesic.core.atomic_io import write_atomic, write_json
    from cspace_geodesic.core.provenance import stamped
    from cspace_geodesic.evaluation.robustness import LEVERS, problem
    from cspace_geodesic.field.config import TrainConfig
    from cspace_geodesic.training.polygon import train_polygon

    domain, goal, evalset = problem(name)
    t0 = time.perf_counter()
    run = train_polygon(domain, goal, size, 0.0,
                        TrainConfig(seed=seed).replace(**LEVERS.get(lever or "", {})),
                        evalset=evalset)
    seconds = time.perf_counter() - t0
    d, _ = run.field(evalset.interior)
    err = d - evalset.distance
    data = run.dataset.points if run.dataset is not None else np.zeros((0, 2))
    summary = {"domain": name, "data": size, "seed": seed, "variant": lever,
               "max_abs": float(np.abs(err).max()), "mean_abs": float(np.abs(err).mean()),
               "iterations": run.result.iterations, "seconds": seconds,
               "data_mean_relative": run.fit.train.mean_relative,
               "data_max_distance": run.fit.train.max_distance,
               "bands": bands(evalset.distance, err),
               "worst": worst(evalset.interior, evalset.distance, err, goal, data)}
    stem = f"{name}-n{size}-s{seed}" + (f"-{lever}" if lever else "")
    title = (f"{name}, {size} exact points, seed {seed}" + (f", {lever}" if lever else "")
             + ": d − d_exact")
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / f"{stem}.json", stamped({**summary, "command": command}, config))
    text = markdown(title, command, summary)
    write_atomic(out / f"{stem}.md", lambda tmp: tmp.write_text(text))
    figure(out / f"{stem}.png", title, evalset.interior, err, data, goal)
    return summary
