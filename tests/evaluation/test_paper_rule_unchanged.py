"""The paper-reproduction tables are unchanged by the fit rule (issue 28): an ablation trial,
which runs under the paper's rule, gives the numbers its committed record holds, and its id
(the hash of its training configuration) is the committed one. With the ablation on the
default 'fit' rule this fails: that run does not stop where the paper's rule does (1580
iterations for this trial)."""

import json
from pathlib import Path

import pytest

from cspace_geodesic.evaluation.ablation import Trial, run_trial

RECORD = (Path(__file__).parents[2] / "experiments" / "results" / "trials"
          / "non_convex-n10-eta0-s0-faithful-it1000-10000-ce4a8ad2922ca.json")


@pytest.mark.slow
def test_a_committed_paper_trial_reproduces():
    record = json.loads(RECORD.read_text())
    trial = Trial(**record["trial"])
    assert trial.id == record["id"]
    new = run_trial(trial)
    assert new["train"]["iterations"] == record["train"]["iterations"]
    for key in ("e_distance", "e_gradient", "mean_abs_distance"):
        assert new["metrics"][key] == pytest.approx(record["metrics"][key], abs=1e-5), key
