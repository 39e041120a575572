"""The paper-reproduction tables are unchanged by the fit rule (issue 28), on any machine
(issue 39).

An ablation trial runs under the paper's rule: its id, the hash of its whole training
configuration (the stopping rule included: under the 'fit' rule the id changes), is the
committed one, and its run stops by the rule, after the minimum and before the cap. Its
numbers are then compared with a committed run made on the same kind of machine where there is
one (experiments/results/cross_capability/CAP/: same CPU model, CPU flags, torch CPU capability
and, where recorded, torch version): bit for bit. On any other machine torch's kernels round
differently and the paper's rule turns that into hundreds of iterations (this trial: 1100 under
AVX512, 1322 under AVX2, 1143 under DEFAULT on one AMD EPYC; 1580 in the committed re-run
record compared here, made on another machine; 1550 in the quantity table's older record), so
there the run is compared with the nearest committed run of this trial within the spread
measured across capabilities (experiments/results/cross_capability.json: the largest per-seed
difference between two capabilities over the non-convex 10- and 100-point rows, 12 seeds each;
measured 494 iterations and a factor of 32 in e_distance). Across machines that bounds little:
a 10-point trial's error is chaotic in the rounding, only a row's statistics carry over
(docs/reproducibility.md). Shown to fail (2026-12-24): with the ablation on the 'fit' rule the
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


def committed_runs(trial_id: str) -> list[dict]:
    """Every committed cross-capability run of this trial (one per capability)."""
    return [json.loads(f.read_text())
            for f in sorted((RESULTS / "cross_capability").glob(f"*/trials/{trial_id}.json"))]


def same_machine_kind_record(trial_id: str) -> dict | None:
    """The committed cross-capability run of this trial made on this machine kind, if any."""
    here = machine()
    for record in committed_runs(trial_id):
        there = record["provenance"].get("machine", {})
        keys = ["cpu_model", "cpu_flags", "torch_cpu_capability"]
        if "torch_version" in there:
            keys.append("torch_version")
        if all(there.get(k) == here.get(k) for k in keys):
            return record
    return None


def measured_spread() -> tuple[float, float]:
    """(iterations, e_distance ratio): the largest per-seed difference between two
    capabilities in the committed cross-capability measurement."""
    rows = json.loads(SPREAD.read_text())["rows"].values()
    pairs = [p for row in rows for p in row["pairs"].values()]
    assert pairs, SPREAD
    return (max(p["max_abs_iterations"] for p in pairs),
            max(p["max_e_distance_ratio"] for p in pairs))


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
    d_it, ratio = measured_spread()
    runs = [record, *committed_runs(trial.id)]
    nearest = min(runs, key=lambda r: abs(r["train"]["iterations"] - it))
    assert abs(it - nearest["train"]["iterations"]) <= d_it, (it, d_it)
    old, now = nearest["metrics"]["e_distance"], new["metrics"]["e_distance"]
    assert max(now, old) / min(now, old) <= ratio, (now, old, ratio)
