"""How much one Bellman backup over certified steps tells the Euclidean field from the geodesic.

The Bellman-consistency term (training/bellman.py) regresses d(x) toward
t(x) = min over free steps x → x′ of ‖x − x′‖ + d̄(x′). A field can only learn from it what
the backup changes. This script applies one backup, with the term's own step pools, to two
fields on polygons with the exact geodesic d* (reference/exact_polygon.py):

- the Euclidean distance ‖x − g‖ (the plateau issue 26 describes: the field ignores the
  obstacles), and
- d* itself (the answer; the backup's bias comes from the finitely many step directions),

and reports, at anchors whose straight way to the goal is blocked: how far the backup raises
the Euclidean field (mean t − ‖x − g‖), the Euclidean field's true error there (mean
d* − ‖x − g‖), the backup's bias on d* (mean t − d*), and the term's loss on each field, for
short steps of length ρ in random directions and long steps toward other anchors
(``bellman_reach``), ρ and the reach as fractions of the bounds' diagonal.

    .venv/bin/python experiments/paper/bellman_backup.py

Writes experiments/results/bellman/backup.{md,json}. Seeded (pool seed 0), deterministic.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from cspace_geodesic.core.atomic_io import write_atomic, write_json
from cspace_geodesic.core.provenance import rerun_command, stamped
from cspace_geodesic.domains.loading import load_domain
from cspace_geodesic.reference.exact_polygon import ExactPolygonReference
from cspace_geodesic.reference.fixed_field import FixedField
from cspace_geodesic.training.bellman import StepPool, bellman_loss, bellman_targets

HERE = Path(__file__).parent
OUT = HERE.parent / "results" / "bellman"
DOMAINS = {"non_simply_connected": ("non_simply_connected", (-0.5, 0.5)),
           "maze": (str(HERE / "domains" / "maze.geojson"), (-0.75, -0.75))}
SETTINGS = [("short", f, 0.0, k) for f in (0.02, 0.05, 0.1, 0.2) for k in (16, 64)] + [
    ("long", 0.02, r, k) for r in (0.1, 0.35, 1.0) for k in (16, 64)]
"""(kind, ρ fraction, reach fraction, directions K)."""


def measure(name: str, kind: str, fraction: float, reach: float, k: int) -> dict:
    spec, goal_xy = DOMAINS[name]
    domain, goal = load_domain(spec), np.array(goal_xy)
    reference = ExactPolygonReference(domain, goal)
    pool = StepPool(domain, goal, 2000, k, fraction, 1, 0, torch.device("cpu"), reach).at(0)
    g = torch.tensor(goal, dtype=torch.float32)
    exact = torch.as_tensor(reference(pool.anchors.double().numpy())[0], dtype=torch.float32)
    euclid = torch.linalg.vector_norm(pool.anchors - g, dim=1)
    t_exact, valid = bellman_targets(FixedField(reference), pool, g)
    t_euclid, _ = bellman_targets(FixedField(None), pool, g)
    blocked = valid & ~pool.visible
    return {
        "domain": name, "steps": kind, "rho": fraction, "reach": reach, "directions": k,
        "blocked_share": float(blocked.float().mean()),
        "free_step_share": float(pool.free.float().mean()),
        "euclid_raise": float((t_euclid - euclid)[blocked].mean()),
        "euclid_error": float((exact - euclid)[blocked].mean()),
        "exact_bias": float((t_exact - exact)[blocked].mean()),
        "loss_euclid": float(bellman_loss(euclid, t_euclid, valid)),
        "loss_exact": float(bellman_loss(exact, t_exact, valid)),
    }


def main() -> None:
    rows = [measure(name, *s) for name in DOMAINS for s in SETTINGS]
    lines = ["| domain | steps | ρ | reach | K | raise of ‖x − g‖ | its error d* − ‖x − g‖ | "
             "raise / error | bias on d* | loss ‖x − g‖ / loss d* |", "|" + "---|" * 10]
    for r in rows:
        lines.append(
            f"| {r['domain']} | {r['steps']} | {r['rho']:g} | {r['reach']:g} | "
            f"{r['directions']} | {r['euclid_raise']:.4f} | {r['euclid_error']:.3f} | "
            f"{r['euclid_raise'] / r['euclid_error']:.1%} | {r['exact_bias']:.4f} | "
            f"{r['loss_euclid'] / r['loss_exact']:.1f} |")
    table = "\n".join(lines)
    OUT.mkdir(parents=True, exist_ok=True)
    write_json(OUT / "backup.json", stamped({"rows": rows}))
    text = ("# One Bellman backup: the Euclidean field against the exact geodesic\n\n"
            f"Re-run: `{rerun_command(__file__, [])}`. Means over the anchors (2000 per pool) "
            "whose straight segment to the goal is blocked.\n\n" + table + "\n")
    write_atomic(OUT / "backup.md", lambda tmp: tmp.write_text(text))
    print(table)


if __name__ == "__main__":
    main()
