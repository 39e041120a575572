"""Peak memory of the batched queries against batch size: chunked (the default) and whole.

Not a timing, so a script, not a pytest-benchmark module. Each row runs in a fresh process
(``--case CASE --n N [--whole]``) and reports its peak RSS (``ru_maxrss``) and the RSS just
before the query (robot, inputs and imports loaded): the difference is what the query needs.
"whole" sets the chunk size to the batch (the behaviour before chunking), up to ``--whole-max``.
segment_valid: N configurations as N / 11 segments of 0.1 rad (planar2's resolution 0.01);
roadmap: N nodes, 12 neighbours. Seed 0. About 5 minutes on one thread:

    OMP_NUM_THREADS=1 .venv/bin/python experiments/speed/memory.py

Writes experiments/results/bench_memory.{json,md}.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from cspace_geodesic.core.atomic_io import write_atomic, write_json
from cspace_geodesic.core.provenance import capture, provenance

ROOT = Path(__file__).resolve().parents[2]
CASES = {"in_collision": "planar2", "contains": "planar2", "segment_valid": "planar2",
         "clearance": "planar2", "field": "panda", "roadmap": "planar2",
         "panda_in_collision": "panda"}
"""Query -> the robot it runs on."""
COMMAND = "OMP_NUM_THREADS=1 .venv/bin/python experiments/speed/memory.py"


def rss_mib() -> float:
    """Current resident set size (MiB), from /proc."""
    line = next(ln for ln in Path("/proc/self/status").read_text().splitlines()
                if ln.startswith("VmRSS:"))
    return int(line.split()[1]) / 1024


def query(case: str, n: int, whole: bool):
    """The query of one row, its inputs made."""
    from cspace_geodesic import CSpaceDomain

    domain = CSpaceDomain.from_toml(ROOT / "robots" / f"{CASES[case]}.toml")
    rng, (low, high), col = np.random.default_rng(0), domain.bounds, domain.robot.collision
    if case == "roadmap":
        from cspace_geodesic.samples.free_space_graph import FreeSpaceGraph

        domain.chunk_size = col.chunk_size = 1 << 40 if whole else domain.chunk_size
        goal = domain.sample_interior(1, rng)[0]
        return lambda: FreeSpaceGraph(domain, goal, rng, pool_size=n)
    x = rng.uniform(low, high, size=(n, domain.dim))
    if case == "field":
        import torch

        from cspace_geodesic.field.config import TrainConfig
        from cspace_geodesic.field.field import Field
        from cspace_geodesic.field.methods import field_method

        torch.manual_seed(0)
        field = Field(model=field_method("soner").model_class(domain.bounds, 128, 5),
                      domain=domain, goal=np.zeros(domain.dim), config=TrainConfig())
        return (lambda: field(x, batch=n)) if whole else (lambda: field(x))
    if whole:
        domain.chunk_size = col.chunk_size = max(n, 1)
    if case == "segment_valid":
        m = max(1, n // 11)
        u = rng.normal(size=(m, domain.dim))
        a = rng.uniform(low + 0.1, high - 0.1, size=(m, domain.dim))
        b = a + 0.1 * u / np.linalg.norm(u, axis=1, keepdims=True)
        if whole:
            domain.chunk_size = m * 12
        return lambda: domain.segment_valid(a, b)
    fn = {"contains": domain.contains, "clearance": col.clearance}.get(case, col.in_collision)
    return lambda: fn(x)


def measure(case: str, n: int, whole: bool) -> dict:
    """One row in this process: RSS before, peak RSS and seconds."""
    run = query(case, n, whole)
    before, start = rss_mib(), time.perf_counter()
    run()
    seconds, peak = time.perf_counter() - start, resource.getrusage(
        resource.RUSAGE_SELF).ru_maxrss / 1024
    return {"case": case, "robot": CASES[case], "n": n, "mode": "whole" if whole else "chunked",
            "rss_before_mib": before, "peak_rss_mib": peak, "query_mib": peak - before,
            "seconds": seconds}


def run_child(case: str, n: int, whole: bool) -> dict:
    done = subprocess.run([sys.executable, __file__, "--case", case, "--n", str(n),
                           *(["--whole"] if whole else [])], capture_output=True, text=True)
    if done.returncode != 0:
        return {"case": case, "n": n, "mode": "whole" if whole else "chunked",
                "error": done.stderr.strip().splitlines()[-1:] or [f"exit {done.returncode}"]}
    return json.loads(done.stdout.strip().splitlines()[-1])


def row(r: dict) -> str:
    if "error" in r:
        return (f"| {r['case']} | | {r['n']:,} | {r['mode']} | failed: {' '.join(r['error'])} "
                "| | | |")
    return (f"| {r['case']} | {r['robot']} | {r['n']:,} | {r['mode']} | {r['rss_before_mib']:.0f} "
            f"| {r['peak_rss_mib']:.0f} | {r['query_mib']:.0f} | {r['seconds']:.1f} |")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--case", choices=sorted(CASES), help="measure one row (child process)")
    p.add_argument("--n", type=int, default=1000)
    p.add_argument("--whole", action="store_true", help="one chunk for the whole batch")
    p.add_argument("--whole-max", type=int, default=100_000, help="largest batch measured whole")
    p.add_argument("--roadmap-nodes", type=int, nargs="+", default=[3000, 20_000])
    p.add_argument("--out", type=Path, default=ROOT / "experiments/results/bench_memory.json")
    args = p.parse_args()
    if args.case:
        print(json.dumps(measure(args.case, args.n, args.whole)))
        return
    capture()
    plan = [(case, n, w) for case in ("in_collision", "contains", "segment_valid", "clearance",
                                      "field") for n in (10 ** 3, 10 ** 4, 10 ** 5, 10 ** 6)
            for w in (False, True) if not w or n <= args.whole_max]
    plan += [("panda_in_collision", n, w) for n in (10 ** 4, 10 ** 5) for w in (False, True)]
    plan += [("roadmap", n, False) for n in args.roadmap_nodes]
    rows = []
    for case, n, whole in plan:
        rows.append(run_child(case, n, whole))
        print(json.dumps(rows[-1]), flush=True)
    lines = ["# Peak memory against batch size", "", f"Re-run: `{COMMAND}` (seed 0)", "",
             "A fresh process per row; RSS before: robot, inputs and imports loaded; query: "
             "peak minus before. segment_valid: batch = sampled configurations (segments of "
             "11 points); roadmap: batch = nodes (12 neighbours; chunked segment checks).", "",
             "| query | robot | batch | mode | RSS before (MiB) | peak RSS (MiB) | query (MiB) "
             "| seconds |", "|---|---|---|---|---|---|---|---|", *map(row, rows), ""]
    write_json(args.out, {"rows": rows, "command": COMMAND, "provenance": provenance(
        {"whole_max": args.whole_max, "roadmap_nodes": args.roadmap_nodes})})
    write_atomic(args.out.with_suffix(".md"), lambda tmp: tmp.write_text("\n".join(lines)))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
