"""Data paths per goal: the lazy roadmap (the default) against one OMPL query per path.

Run (the committed table; seed 0):
    OMP_NUM_THREADS=1 .venv/bin/python experiments/data_paths.py robots/panda.toml \
        robots/ur5.toml runs/mbm/box-0001/robot.toml runs/mbm/cage-0001/robot.toml \
        runs/mbm/table_pick-0001/robot.toml

(``runs/mbm/*/robot.toml`` are written by experiments/mbm_benchmark.py, or by
``cspace-geodesic import-moveit``.) Per robot config and method, K data paths to the config's
goal from the same seeded starts (``PathDataConfig``'s start selection; a failed start is
replaced by a new one, at most K failures): paths found, failed starts, wall time, mean length,
and how many paths pass the certification of reported paths (subdivision 4 with the proof).
OMPL methods: RRTstar 2 s per path (the old default), AORRTC 2 s, RRTConnect (first solution,
2 s), each simplified; nothing is cached. Writes experiments/results/data_paths.json and .md.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch

from cspace_geodesic.core.atomic_io import write_atomic, write_json
from cspace_geodesic.core.errors import InputError
from cspace_geodesic.core.provenance import capture, rerun_command, stamped
from cspace_geodesic.data.goal_paths import ROADMAP, PathDataConfig, ompl_path_data
from cspace_geodesic.domains.certification import first_invalid_segment
from cspace_geodesic.domains.cspace import CSpaceDomain

ROOT = Path(__file__).resolve().parents[2]
METHODS = {
    "roadmap": {"planner": ROADMAP},
    "RRTstar 2 s": {"planner": "RRTstar", "budget": 2.0, "simplify": 0.5},
    "AORRTC 2 s": {"planner": "AORRTC", "budget": 2.0, "simplify": 0.5},
    "RRTConnect 2 s": {"planner": "RRTConnect", "budget": 2.0, "simplify": 0.5,
                       "first_solution": True},
}


def measure(domain: CSpaceDomain, method: str, paths: int, seed: int) -> dict:
    """One method's K paths on one robot."""
    config = PathDataConfig(paths=paths, max_failures=paths, seed=seed, **METHODS[method])
    t0 = time.perf_counter()
    try:
        data = ompl_path_data(domain, None, config, use_cache=False)
    except InputError as exc:
        return {"method": method, "found": 0, "failures": None, "seconds":
                time.perf_counter() - t0, "mean_length": None, "certified": 0,
                "error": str(exc)}
    proven = sum(first_invalid_segment(domain, p, 4, True) is None for p in data.paths)
    return {"method": method, "found": data.n_paths, "failures": data.failures,
            "seconds": time.perf_counter() - t0,
            "mean_length": float(data.lengths.mean()) if len(data.lengths) else None,
            "certified": int(proven)}


def markdown(rows: list[dict], command: str, paths: int) -> str:
    lines = ["# Data paths per goal: lazy roadmap vs one OMPL query per path", "",
             f"Re-run: `{command}`", "",
             f"K = {paths} paths per robot from the same seeded starts (a failed start is "
             f"replaced, at most {paths} failures); certified: paths that pass the proof of "
             "reported paths. Times on the shared 2-core machine (context; the ratio to the "
             "roadmap is in the last column).", "",
             "| robot | method | found | failed starts | seconds | s / path | × roadmap time "
             "| mean length (rad) | certified |", "|---" * 9 + "|"]
    base = {r["robot"]: r for r in rows if r["method"] == "roadmap"}
    for r in rows:
        length = r["mean_length"]
        per = r["seconds"] / r["found"] if r["found"] else None
        ref = base.get(r["robot"])
        ratio = r["seconds"] / ref["seconds"] if ref and ref["seconds"] else None
        failures = "gave up" if r["failures"] is None else r["failures"]
        lines.append(
            f"| {r['robot']} | {r['method']} | {r['found']} | {failures} | "
            f"{r['seconds']:.1f} | {'–' if per is None else f'{per:.1f}'} | "
            f"{'–' if ratio is None else f'{ratio:.2f}'} | "
            f"{'–' if length is None else f'{length:.2f}'} | "
            f"{r['certified']} of {r['found']} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("robots", nargs="+", type=Path, help="robot configs (TOML)")
    p.add_argument("--paths", type=int, default=10, help="K data paths per robot")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--methods", nargs="*", default=list(METHODS), choices=list(METHODS))
    p.add_argument("--out", type=Path, default=ROOT / "experiments" / "results" / "data_paths")
    args = p.parse_args(argv)
    capture()
    torch.set_num_threads(1)
    command = rerun_command(__file__, argv)
    rows = []
    for robot in args.robots:
        domain = CSpaceDomain.from_toml(robot)
        for method in args.methods:
            row = {"robot": domain.name, **measure(domain, method, args.paths, args.seed)}
            print(f"[data_paths] {domain.name} {method}: {row['found']} paths, "
                  f"{row['seconds']:.1f} s, certified {row['certified']}", flush=True)
            rows.append(row)
    write_json(args.out.with_suffix(".json"),
               stamped({"rows": rows, "command": command}, vars(args) | {
                   "robots": [str(r) for r in args.robots], "out": str(args.out)}))
    text = markdown(rows, command, args.paths)
    write_atomic(args.out.with_suffix(".md"), lambda tmp: tmp.write_text(text))
    print(text)


if __name__ == "__main__":
    main()
