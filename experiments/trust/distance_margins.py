"""How far coal's distances can be off, per pair of the shape kinds the project builds, and the
segment proof's margins set from it (cspace_geodesic/evaluation/distance_margins.py: the
measurement and the margin rule; evaluation/distance_bracket.py: the independent bracket of the
true distance). ``tests/robot/test_distance_margins.py`` pins the proof's defaults to the
committed result and re-measures a few samples per class live.

    OMP_NUM_THREADS=1 .venv/bin/python experiments/trust/distance_margins.py [--samples 200]
        [--seed 0]

Writes experiments/results/distance_margins.{json,md} and distance_margins.png.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import coal
import numpy as np

from cspace_geodesic.core.atomic_io import write_atomic, write_json
from cspace_geodesic.core.provenance import stamped
from cspace_geodesic.evaluation.distance_margins import (
    KINDS,
    margins,
    measure,
    robot_meshes,
    summarise,
    worst_bound,
)

ROOT = Path(__file__).resolve().parents[2]


def markdown(r: dict) -> str:
    def um(x: float | None) -> str:
        return "–" if x is None else f"{1e6 * x:.3g}"

    rows = [f"| {k} | {c['samples']} | {um(c['over_at_most_max'])} | "
            f"{um(c['over_at_least_max'])} | {um(c['over_at_least_median'])} | "
            f"{um(c['under_max'])} | {um(c['bracket_width_max'])} |"
            for k, c in r["classes"].items()]
    m = r["margins"]
    return "\n".join([
        "# coal's distance error per shape pair, and the proof's margins", "",
        f"Re-run: `{r['command']}` (seed {r['seed']}; coal {r['coal']}).", "",
        "Overstatement = coal − true distance (what the proof's margin must cover). Every "
        "pair but mesh–mesh has a rigorous bracket [lower, upper] of the true distance (a "
        "non-convex mesh triangle by triangle), so the overstatement is at most coal − lower; "
        "mesh–mesh has only an upper bound, so coal − upper is a lower bound of it. "
        "\"Understated\" is upper − coal: where it is large, the upper bound (dense samples and "
        "projections) is loose, not coal — the lower bound is within nanometres of coal there. "
        "In micrometres:", "",
        "| pair | samples | overstated at most (max) | overstated at least (max) | at least "
        "(median) | understated (max) | bracket width (max) |",
        "|---" * 7 + "|", *rows, "",
        f"Margins (rule: {m['safety']:g} × the worst overstatement, rounded up to 1/2/5 × 10^k, "
        f"at least {1e6 * m['floor']:g} µm): pairs with a cylinder — worst "
        f"{um(m['worst_cylinder'])} µm → **{1e6 * m['cylinder_margin']:g} µm**; the rest — "
        f"worst {um(m['worst'])} µm → **{1e6 * m['margin']:g} µm**.", ""])


def figure(path: Path, records: dict, margin: dict) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 4.5))
    ax.boxplot([[max(abs(worst_bound(x)), 1e-13) for x in v] for v in records.values()],
               whis=(0, 100))
    ax.set_yscale("log")
    ax.set_xticks(range(1, len(records) + 1), list(records), rotation=60, ha="right",
                  fontsize=7)
    for key, color in (("margin", "tab:green"), ("cylinder_margin", "tab:orange")):
        ax.axhline(margin[key], color=color, ls="--", label=f"{key} (rule)")
    ax.set_ylabel("|overstatement bound| (m)")
    ax.set_title("coal distance error per shape pair (convex: coal − lower; mesh: coal − upper)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    write_atomic(path, lambda tmp: fig.savefig(tmp, format="png", dpi=110))
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--samples", type=int, default=200, help="placed pairs per class")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=ROOT / "experiments/results/distance_margins.json")
    args = p.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    meshes = robot_meshes(ROOT / "robots")
    records = {f"{ka}–{kb}": measure(ka, kb, args.samples, meshes, rng)
               for i, ka in enumerate(KINDS) for kb in KINDS[i:]}
    classes = {k: summarise(v) for k, v in records.items()}
    command = ("OMP_NUM_THREADS=1 .venv/bin/python experiments/trust/distance_margins.py "
               + " ".join(sys.argv[1:] if argv is None else argv)).strip()
    result = {"command": command, "seed": args.seed, "coal": coal.__version__,
              "args": {"samples": args.samples, "seed": args.seed}, "classes": classes,
              "margins": margins(classes),
              "worst_records": {k: sorted(v, key=worst_bound)[-5:] for k, v in records.items()}}
    write_json(args.out, stamped(result, result["args"]))
    write_atomic(args.out.with_suffix(".md"), lambda tmp: tmp.write_text(markdown(result)))
    figure(args.out.with_suffix(".png"), records, result["margins"])
    print(markdown(result), f"-> {args.out}", sep="\n")


if __name__ == "__main__":
    main()
