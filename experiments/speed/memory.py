"""Peak memory of the batched queries against batch size: chunked (the default) and whole.

Each measurement runs in a fresh process (``--case CASE --n N``) and reports its peak RSS
(``ru_maxrss``) and the RSS just before the query (robot, inputs and imports loaded), so the
difference is what the query itself needs. "whole" sets the chunk size to the batch (the
behaviour before chunking); it is measured up to ``--whole-max`` only.

Not a timing (pytest-benchmark times only), so a script. Run (about 5 minutes on one thread):
    OMP_NUM_THREADS=1 .venv/bin/python experiments/speed/memory.py
Writes experiments/results/bench_memory.{json,md}. Seed 0 (uniform configurations in the joint
limits).
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from cspace_geodesic.core.atomic_io import write_atomic, write_json
from cspace_geodesic.core.provenance import capture, provenance

ROOT = Path(__file__).resolve().parents[2]
CASES = {
    "in_collision": "planar2", "contains": "planar2", "segment_valid": "planar2",
    "clearance": "planar2", "field": "panda", "roadmap": "planar2",
    "panda_in_collision": "panda",
}
"""Query -> robot it runs on."""
SEGMENT_POINTS = 11
"""segment_valid: segments of 0.1 rad at the planar2 resolution of 0.01 (11 points each);
N counts configurations, so N / 11 segments."""


def rss_mib() -> float:
    """Current resident set size (MiB), from /proc."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def measure(case: str, n: int, whole: bool) -> dict[str, Any]:
    """Run one query in this process; RSS before, peak RSS and seconds."""
    from cspace_geodesic import CSpaceDomain

    robot = CASES[case]
    domain = CSpaceDomain.from_toml(ROOT / "robots" / f"{robot}.toml")
    rng = np.random.default_rng(0)
    low, high = domain.bounds
    col = domain.robot.collision
    if case == "field":
        import torch

        from cspace_geodesic.field.config import TrainConfig
        from cspace_geodesic.field.field import Field
        from cspace_geodesic.field.methods import field_method

        torch.manual_seed(0)
        model = field_method("soner").model_class(domain.bounds, 128, 5)
        field = Field(model=model, domain=domain, goal=np.zeros(domain.dim),
                      config=TrainConfig())
        x = rng.uniform(low, high, size=(n, domain.dim))
        query = (lambda: field(x, batch=n)) if whole else (lambda: field(x))
    elif case == "roadmap":
        from cspace_geodesic.samples.free_space_graph import FreeSpaceGraph

        goal = domain.sample_interior(1, rng)[0]
        if whole:
            domain.chunk_size = 1 << 40
            col.chunk_size = 1 << 40
        query = lambda: FreeSpaceGraph(domain, goal, rng, pool_size=n)  # noqa: E731
    else:
        if whole:
            domain.chunk_size = max(n, 1)
            col.chunk_size = max(n, 1)
        x = rng.uniform(low, high, size=(n, domain.dim))
        if case == "segment_valid":
            m = max(1, n // SEGMENT_POINTS)
            u = rng.normal(size=(m, domain.dim))
            a = rng.uniform(low + 0.1, high - 0.1, size=(m, domain.dim))
            b = a + 0.1 * u / np.linalg.norm(u, axis=1, keepdims=True)
            if whole:
                domain.chunk_size = m * SEGMENT_POINTS + m
            query = lambda: domain.segment_valid(a, b)  # noqa: E731
        else:
            fn = {"in_collision": col.in_collision, "panda_in_collision": col.in_collision,
                  "contains": domain.contains, "clearance": col.clearance}[case]
            query = lambda: fn(x)  # noqa: E731
    before = rss_mib()
    start = time.perf_counter()
    query()
    seconds = time.perf_counter() - start
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return {"case": case, "robot": robot, "n": n, "mode": "whole" if whole else "chunked",
            "rss_before_mib": before, "peak_rss_mib": peak, "query_mib": peak - before,
            "seconds": seconds}


def run_child(case: str, n: int, whole: bool) -> dict[str, Any]:
    cmd = [sys.executable, __file__, "--case", case, "--n", str(n)] + (["--whole"] if whole
                                                                       else [])
    done = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        return {"case": case, "n": n, "mode": "whole" if whole else "chunked",
                "error": done.stderr.strip().splitlines()[-1:] or [f"exit {done.returncode}"]}
    return json.loads(done.stdout.strip().splitlines()[-1])


def plan(args: argparse.Namespace) -> list[tuple[str, int, bool]]:
    sizes = [10 ** k for k in range(3, 7)]
    out = []
    for case in ("in_collision", "contains", "segment_valid", "clearance", "field"):
        for n in sizes:
            out += [(case, n, False)] + ([(case, n, True)] if n <= args.whole_max else [])
    out += [("panda_in_collision", n, w) for n in (10 ** 4, 10 ** 5) for w in (False, True)]
    out += [("roadmap", n, False) for n in args.roadmap_nodes]
    return out


def table(rows: list[dict[str, Any]]) -> list[str]:
    lines = ["| query | robot | batch | mode | RSS before (MiB) | peak RSS (MiB) | "
             "query (MiB) | seconds |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['case']} | | {r['n']:,} | {r['mode']} | failed: "
                         f"{' '.join(r['error'])} | | | |")
            continue
        lines.append(f"| {r['case']} | {r['robot']} | {r['n']:,} | {r['mode']} | "
                     f"{r['rss_before_mib']:.0f} | {r['peak_rss_mib']:.0f} | "
                     f"{r['query_mib']:.0f} | {r['seconds']:.1f} |")
    return lines


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--case", choices=sorted(CASES), help="measure one case (child process)")
    p.add_argument("--n", type=int, default=1000)
    p.add_argument("--whole", action="store_true", help="one chunk for the whole batch")
    p.add_argument("--whole-max", type=int, default=100_000,
                   help="largest batch measured whole (default 100000)")
    p.add_argument("--roadmap-nodes", type=int, nargs="+", default=[3000, 20_000],
                   help="planar2 roadmap sizes (12 neighbours)")
    p.add_argument("--out", type=Path,
                   default=ROOT / "experiments" / "results" / "bench_memory.json")
    args = p.parse_args()
    if args.case:
        print(json.dumps(measure(args.case, args.n, args.whole)))
        return
    capture()
    rows = []
    for case, n, whole in plan(args):
        rows.append(run_child(case, n, whole))
        print(json.dumps(rows[-1]), flush=True)
    command = "OMP_NUM_THREADS=1 .venv/bin/python experiments/speed/memory.py"
    lines = ["# Peak memory against batch size", "", f"Re-run: `{command}` (seed 0)", "",
             "A fresh process per row; RSS before: robot, inputs and imports loaded; query: "
             "peak minus before. segment_valid: batch = sampled configurations (segments of "
             "11 points); roadmap: batch = nodes (12 neighbours; chunked segment checks).", "",
             *table(rows), ""]
    write_json(args.out, {"rows": rows, "command": command,
                          "provenance": provenance({"whole_max": args.whole_max,
                                                    "roadmap_nodes": args.roadmap_nodes})})
    write_atomic(args.out.with_suffix(".md"), lambda tmp: tmp.write_text("\n".join(lines)))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
