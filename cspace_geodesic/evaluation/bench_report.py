"""What the studies that still time by hand share (experiments/trust/bench_backends.py,
experiments/mbm/mbm_ompl.py; the speed benchmarks are on pytest-benchmark, experiments/speed/):
the machine's description, interleaved timing, a markdown table, a result written with its
provenance.

Ratios are measured side by side in one run: the variants take turns, round after round, so a
load change on this shared machine hits all of them; the figure per variant is the median over
rounds.
"""

from __future__ import annotations

import os
import platform
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from cspace_geodesic.core.atomic_io import write_atomic, write_json
from cspace_geodesic.core.provenance import stamped


def machine(device: str = "cpu") -> dict:
    """CPU model, cores, load, platform, Python, torch and its thread count (and the GPU)."""
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    out = {"cpu": cpu, "cores": os.cpu_count(), "load_average": list(os.getloadavg()),
           "platform": platform.platform(), "python": platform.python_version(),
           "torch": torch.__version__, "torch_threads": torch.get_num_threads(),
           "device": device}
    if device.startswith("cuda") and torch.cuda.is_available():
        out["gpu"] = torch.cuda.get_device_name(torch.device(device))
    return out


def interleaved(variants: dict[str, Callable[[], object]], rounds: int, device: str = "cpu"
                ) -> dict[str, list[float]]:
    """Seconds of each variant's call, per round, the variants taking turns every round."""
    times: dict[str, list[float]] = {k: [] for k in variants}
    for _ in range(rounds):
        for name, fn in variants.items():
            if device.startswith("cuda"):
                torch.cuda.synchronize()
            t0 = time.perf_counter()
            fn()
            if device.startswith("cuda"):
                torch.cuda.synchronize()
            times[name].append(time.perf_counter() - t0)
    return times


def median(values: list[float]) -> float:
    """The median, nan for none."""
    return float(np.median(values)) if values else float("nan")


def md_table(header: list[str], rows: list[list[object]]) -> str:
    """A markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def save_results(out: Path, result: dict, text: str) -> None:
    """Write the result JSON to ``out`` with its provenance (the configuration: the result's
    ``args``) and its markdown beside it (``.md``), atomically, and print the markdown and
    where it went."""
    write_json(out, stamped(result, result.get("args")))
    write_atomic(out.with_suffix(".md"), lambda tmp: tmp.write_text(text))
    print(text)
    print(f"-> {out}")
