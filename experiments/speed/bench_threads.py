"""Both cores for training (issue 42, item 1): one full closed-form training step in 7D (the
Panda's C-space; Eikonal + Soner + data on the robot batches, ResMLP 5×128, Adam) with torch's
intra-op pool at 1 and 2 threads, side by side in one group; the machine's cores are in the
JSON's machine_info. A ratio near 1 says a second thread buys the step nothing at this size.

Run: OMP_NUM_THREADS=2 SPEED_THREADS=2 .venv/bin/python -m pytest \
    experiments/speed/bench_threads.py --benchmark-json=experiments/results/speed/threads.json
"""

from __future__ import annotations

import pytest
import torch
from bench_train import Runner, make_batch, project_terms, setup

from cspace_geodesic.training.robot import ROBOT_TRAIN_CONFIG


@pytest.mark.parametrize("threads", [1, 2])
def bench_training_step_threads(benchmark, device: str, threads: int) -> None:
    """The step at ``threads`` intra-op threads (restored afterwards)."""
    n = ROBOT_TRAIN_CONFIG.batch_interior
    benchmark.group = f"training step, 7D ({n} points a term, ResMLP 5x128, Adam): threads"
    model, _ = setup(7, device)
    runner = Runner(project_terms("closed_form"), model, make_batch(7, n, device))
    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        benchmark.extra_info["threads"] = torch.get_num_threads()
        benchmark(runner.step)
    finally:
        torch.set_num_threads(before)
