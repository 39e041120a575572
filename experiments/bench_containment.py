"""What the solids cost: one state check with and without the containment test of closed
non-convex meshes (robot/containment.py), side by side in one run.

Per robot, ``--configs`` free configurations (rejection-sampled, seed 0) and as many uniform
random ones; each round checks all of them once with the test (the default) and once with
``PinocchioScene.containment`` switched off (coal alone: what the check cost before the
solids), the variants taking turns, ``--rounds`` rounds, medians. Also: how many checks the
ray test itself ran, and how many configurations the test turned into collisions.

    OMP_NUM_THREADS=1 .venv/bin/python experiments/bench_containment.py [--robots ur5 panda]

Writes experiments/results/bench_containment.{json,md}.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from bench_common import interleaved, machine, md_table, median, save_results

from cspace_geodesic.core.provenance import rerun_command
from cspace_geodesic.domains.cspace import CSpaceDomain

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "experiments" / "results" / "bench_containment.json"


def measure(name: str, n: int, rounds: int) -> dict:
    domain = CSpaceDomain.from_toml(ROOT / "robots" / f"{name}.toml")
    scene = domain.robot.collision.pinocchio
    rng = np.random.default_rng(0)
    lo, hi = domain.bounds
    sets = {"free": domain.sample_interior(n, rng), "random": rng.uniform(lo, hi, (n, len(lo)))}
    test = scene.containment
    out: dict = {"robot": name, "triples": 0 if test is None else len(test.pair)}
    for label, q in sets.items():
        def check(with_test: bool, q: np.ndarray = q) -> list[bool]:
            scene.containment = test if with_test else None
            try:
                return [scene.collides(row) for row in q]
            finally:
                scene.containment = test

        times = interleaved({"with": lambda: check(True), "without": lambda: check(False)},
                            rounds)
        hits = np.array(check(True)) & ~np.array(check(False))
        out[label] = {"with_us": 1e6 * median(times["with"]) / n,
                      "without_us": 1e6 * median(times["without"]) / n,
                      "contained": int(hits.sum()), "configs": n}
    return out


def markdown(r: dict) -> str:
    def cell(x: dict) -> str:
        return f"{x['with_us']:.1f} / {x['without_us']:.1f} ({x['with_us'] / x['without_us']:.1f}×)"

    rows = [[x["robot"], x["triples"], cell(x["free"]), cell(x["random"]),
             f"{x['random']['contained']} of {x['random']['configs']}"] for x in r["robots"]]
    return "\n".join([
        "# One state check with and without the containment test (solids)", "",
        f"Re-run: `{r['command']}` (seed 0; {r['machine']['cpu']}, {r['machine']['cores']} "
        f"cores, load {r['machine']['load_average'][0]:.1f}).", "",
        md_table(["robot", "candidate (shape, mesh) triples", "free configs: with / without "
                  "(µs)", "random configs: with / without (µs)",
                  "random configs only the test finds colliding"], rows), ""])


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robots", nargs="+", default=["ur5", "panda"])
    p.add_argument("--configs", type=int, default=500)
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--out", type=Path, default=OUT)
    args = p.parse_args(argv)
    command = rerun_command(__file__, argv)
    result = {"command": command, "machine": machine(),
              "args": {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items()},
              "robots": [measure(r, args.configs, args.rounds) for r in args.robots]}
    save_results(args.out, result, markdown(result))


if __name__ == "__main__":
    main()
