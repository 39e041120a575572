"""The paper-reproduction tables are unchanged by the fit rule (issue 28), on any machine
(issue 39).

An ablation trial runs under the paper's rule: its id, the hash of its whole training
configuration (the stopping rule included: under the 'fit' rule the id changes), is the
committed one, and its run stops by the rule, after the minimum and before the cap. Its
numbers are then compared with a committed run made on the same kind of machine where there is
one (experiments/results/cross_capability/CAP/: same CPU model, CPU flags and torch CPU
capability): bit for bit. On any other machine torch's kernels round differently and the
paper's rule turns that into hundreds of iterations (this trial: 1100 under AVX512, 1322 under
AVX2 on one AMD EPYC; 1580 in the committed table's record, made on another machine), so there
the run is compared with the committed record within the spread measured across capabilities
(experiments/results/cross_capability.json: the largest per-seed difference between two
capabilities over the non-convex 10- and 100-point rows, 12 seeds each; measured 494
iterations and 97 % of e_distance, so across machines the error is hardly bounded at all: a
10-point trial's error is chaotic in the rounding, only the row's statistics carry over,
docs/reproducibility.md). Shown to fail (2026-12-24): with the ablation on the 'fit' rule the
id changes, and its run stops at 1937 iterations, not 1100 (AVX512, this machine kind: the
bit-for-bit comparison fails as well)."""

import json
from pathlib import Path

import pytest
import torch

from cspace_geodesic.core.provenance import machine
from cspace_geodesic.evaluation.ablation import Trial, run_trial

RESULTS = Path(__file__).parents[2] / "experiments" / "results"
RECORD = RESULTS / "trials" / "non_convex-n10-eta0-s0-faithful-it1000-10000-ce4a8ad2922ca.json"
SPREAD = RESULTS / "cross_capability.json"


def same_machine_kind_record(trial_id: str) -> dict | None:
    """The committed cross-capability run of this trial made on this machine kind, if any."""
    here = machine()
    folder = RESULTS / "cross_capability" / here["torch_cpu_capability"]
    path = folder / "trials" / f"{trial_id}.json"
    if not path.is_file():
        return None
    record = json.loads(path.read_text())
    there = record["provenance"].get("machine", {})
    keys = ("cpu_model", "cpu_flags", "torch_cpu_capability")
    return record if all(there.get(k) == here[k] for k in keys) else None


def measured_spread() -> tuple[float, float]:
    """(iterations, relative e_distance): the largest per-seed difference between two
    capabilities in the committed cross-capability measurement."""
    rows = json.loads(SPREAD.read_text())["rows"].values()
    pairs = [p for row in rows for p in row["pairs"].values()]
    assert pairs, SPREAD
    return (max(p["max_abs_iterations"] for p in pairs),
            max(p["max_rel_e_distance"] for p in pairs))


def test_the_paper_trial_keeps_its_configuration():
    record = json.loads(RECORD.read_text())
    trial = Trial(**record["trial"])
    assert trial.id == record["id"]
    assert record["train"]["converged"]


@pytest.mark.slow
def test_a_committed_paper_trial_reproduces():
    record = json.loads(RECORD.read_text())
    trial = Trial(**record["trial"])
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # as the committed runs were made
    try:
        new = run_trial(trial)
    finally:
        torch.set_num_threads(threads)
    it = new["train"]["iterations"]
    assert new["train"]["converged"] and trial.min_iterations <= it < trial.max_iterations
    same = same_machine_kind_record(trial.id)
    if same is not None:  # this machine kind: bit for bit
        assert it == same["train"]["iterations"]
        for key in ("e_distance", "e_gradient", "mean_abs_distance"):
            assert new["metrics"][key] == same["metrics"][key], key
        return
    d_it, d_rel = measured_spread()
    assert abs(it - record["train"]["iterations"]) <= d_it, (it, d_it)
    old, now = record["metrics"]["e_distance"], new["metrics"]["e_distance"]
    assert abs(now - old) / max(now, old) <= d_rel, (now, old, d_rel)
