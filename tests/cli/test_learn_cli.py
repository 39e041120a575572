"""Fine-tuning a saved robot run on the command line: ``refine DIR`` and ``plan --hybrid
--learn``, and every input they refuse."""

import hashlib
import json
import shutil

import numpy as np
import pytest
import torch
from robot_fixtures import CACHE_DIR, ROBOTS_DIR
from test_robot_cli import TRAIN, run_fails

from cspace_geodesic.cli.app import main
from cspace_geodesic.data.dataset import Dataset
from cspace_geodesic.training.robot import load_robot_field

CACHE = ["--cache-dir", str(CACHE_DIR)]
REFINE = ["--rounds", "1", "--starts", "10", "--iterations", "30", *CACHE, "--quiet"]
FAR = "straight_right"
"""A start from which the short training's descent fails and the roadmap repairs it."""
NEAR = "2.3,-0.5"
"""A start the raw descent plans."""


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    out = tmp_path_factory.mktemp("learn") / "planar2"
    assert main(["train", str(ROBOTS_DIR / "planar2.toml"), *TRAIN, "--out", str(out)]) == 0
    return out


@pytest.fixture
def run(trained, tmp_path):
    """A copy of the trained run folder to change."""
    copy = tmp_path / "run"
    shutil.copytree(trained, copy)
    return copy


def digests(folder):
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in folder.iterdir()}


def weights(folder):
    return torch.cat([p.flatten() for p in load_robot_field(folder).model.parameters()])


def summary(folder):
    return json.loads((folder / "train.json").read_text())


def test_refine_changes_the_field_and_appends_rounds(run, capsys):
    before, n_before = weights(run), len(Dataset.load(run / "data.npz"))
    assert main(["refine", str(run), "--rounds", "1", "--starts", "10", "--iterations", "30",
                 *CACHE]) == 0
    text = capsys.readouterr().out
    assert "round 1: fresh-start raw success" in text and "new paths" in text, text
    (r,) = summary(run)["refine"]
    assert r["round"] == 0 and r["seed"] == 0 and r["iterations"] == 30 and r["paths"] > 0
    assert len(Dataset.load(run / "data.npz")) == n_before + r["points"]
    assert not torch.equal(weights(run), before)
    meta = json.loads((run / "model.json").read_text())
    assert meta["refine"] == summary(run)["refine"] and meta["data"]["points"] > n_before
    assert summary(run)["seconds"]["refine"] > 0
    # a second refine appends its rounds, from other starts (the seed follows the rounds)
    assert main(["refine", str(run), *REFINE]) == 0
    first, second = summary(run)["refine"]
    assert first == r and second["round"] == 1 and second["seed"] == 1
    assert not list(run.glob(".partial-*"))


def test_refined_folder_loads_and_plans(run, tmp_path, capsys):
    assert main(["refine", str(run), *REFINE]) == 0
    out = tmp_path / "p.npz"
    assert main(["plan", str(run), "--start", NEAR, "--out", str(out)]) == 0
    with np.load(out) as z:
        assert bool(z["success"])
    metrics = json.loads((run / "metrics.json").read_text())  # redone for the refined field
    assert metrics["max_distance"] > 1


def test_refine_out_leaves_the_run_untouched(run, tmp_path, capsys):
    before = digests(run)
    other = tmp_path / "refined"
    assert main(["refine", str(run), *REFINE, "--out", str(other)]) == 0
    assert digests(run) == before
    for name in ("model.pt", "model.json", "data.npz", "train.json", "paths.npz",
                 "metrics.json", "field.png"):
        assert (other / name).is_file(), name
    assert len(summary(other)["refine"]) == 1 and "refine" not in summary(run)
    assert main(["plan", str(other), "--start", NEAR, "--out", str(tmp_path / "p.npz")]) == 0


def _edit_json(path, change):
    obj = json.loads(path.read_text())
    change(obj)
    path.write_text(json.dumps(obj))


@pytest.mark.parametrize("damage, message", [
    (lambda d: (d / "data.npz").unlink(), "data.npz: file not found"),
    (lambda d: (d / "data.npz").write_bytes(b"not a zip"), "data.npz: corrupted"),
    (lambda d: (d / "train.json").unlink(), "train.json: file not found"),
    (lambda d: (d / "train.json").write_text("{"), "train.json: corrupted"),
    (lambda d: _edit_json(d / "train.json", lambda o: o["robot_config"].update(n_free="x")),
     "field 'robot_config': field 'n_free' must be int"),
    (lambda d: _edit_json(d / "model.json", lambda o: o.update(robot_hash="0" * 20)),
     "but its robot now hashes to"),
    (lambda d: _edit_json(d / "model.json", lambda o: o["config"].update(all_pairs=True)),
     "an all-pairs field"),
    (lambda d: (d / "model.pt").unlink(), "no model.pt"),
])
def test_refine_refuses_a_bad_run_and_writes_nothing(run, capsys, damage, message):
    damage(run)
    before = digests(run)
    run_fails(["refine", str(run), *REFINE], capsys, message)
    assert digests(run) == before
    # plan --learn reads the same folder the same way
    run_fails(["plan", str(run), "--start", FAR, "--hybrid", "--learn", *CACHE], capsys,
              message)
    assert digests(run) == before


def test_refine_refuses_what_is_not_a_robot_run(tmp_path, capsys):
    run_fails(["refine", str(tmp_path / "missing"), *REFINE], capsys, "not a directory")
    run_fails(["refine", str(tmp_path), *REFINE], capsys, "no model.pt; train a field there")
    polygon = tmp_path / "polygon"
    assert main(["train", "convex", "--goal", "0,0", "--max-iterations", "2", "--out",
                 str(polygon)]) == 0
    run_fails(["refine", str(polygon), *REFINE], capsys, "not a robot configuration space")


@pytest.mark.parametrize("flag", ["--rounds", "--starts", "--iterations"])
def test_refine_counts_below_one_are_refused(run, capsys, flag):
    argv = ["refine", str(run), *REFINE]
    argv[argv.index(flag) + 1] = "0"
    before = digests(run)
    run_fails(argv, capsys, f"{flag}: expected a count >= 1, got 0")
    assert digests(run) == before


@pytest.mark.parametrize("extra, message", [
    (["--learn"], "give --hybrid too"),
    (["--hybrid", "--learn-iterations", "5"], "--learn-iterations is for --learn"),
    (["--hybrid", *CACHE], "--cache-dir is for --learn"),
    (["--hybrid", "--learn", "--learn-iterations", "0"], "--learn-iterations: expected a "
                                                           "count >= 1"),
])
def test_plan_learn_flags_are_checked(run, capsys, extra, message):
    before = digests(run)
    run_fails(["plan", str(run), "--start", FAR, *extra], capsys, message)
    assert digests(run) == before


def test_plan_learn_after_a_raw_success_learns_nothing(run, capsys):
    data = (run / "data.npz").read_bytes()
    weights_before = (run / "model.pt").read_bytes()
    assert main(["plan", str(run), "--start", NEAR, "--hybrid", "--learn", *CACHE]) == 0
    text = capsys.readouterr().out
    assert "success: length" in text and "the raw descent succeeded; nothing learned" in text
    assert (run / "data.npz").read_bytes() == data
    assert (run / "model.pt").read_bytes() == weights_before
    assert "learn" not in summary(run)


def test_plan_learn_adds_the_repair_and_fine_tunes(run, capsys):
    before = load_robot_field(run)
    n_before = len(Dataset.load(run / "data.npz"))
    assert main(["plan", str(run), "--start", FAR, "--hybrid", "--learn", "--learn-iterations",
                 "100", *CACHE]) == 0
    text = capsys.readouterr().out
    assert "roadmap repair used after descent failed" in text, text
    (record,) = summary(run)["learn"]
    assert record["repaired_by"] == "roadmap" and record["iterations"] == 100
    assert f"learned from the roadmap repair: +{record['points']} points, fine-tuned 100 " \
           f"iterations" in text, text
    data = Dataset.load(run / "data.npz")
    assert len(data) == n_before + record["points"] and record["points"] > 0
    with np.load(run / "path.npz") as z:  # plan's own output is kept
        assert bool(z["success"]) and bool(z["repaired"])
        path = z["path"]
    # the new points label the part the repair planned: from the descent's last certified
    # configuration (a waypoint of the plan), with the plan's arc length left
    points, label = data.points[n_before:], data.distance[n_before:]
    (k,) = np.flatnonzero(np.linalg.norm(path - points[0], axis=1) < 1e-12)
    assert 0 < k < len(path) - 1
    left = np.linalg.norm(np.diff(path[k:], axis=0), axis=1).sum()
    assert label[0] == pytest.approx(left) and record["repair_length"] == pytest.approx(left)
    after = load_robot_field(run)
    assert not torch.equal(weights(run), torch.cat([p.flatten()
                                                    for p in before.model.parameters()]))
    # the field learned the repair: along the new points its distance agrees better with the
    # lengths they were labelled with, and its gradient with their tangents, than before.
    # Whether it also beats the same fine-tuning without them (the control: training on alone
    # helps this short training too) depends on the repair: ahead on both with the fixed-cap
    # descent at 100 iterations, behind on the gradient at 100 and on the distance at 300 with
    # the straight-step descent (issue 16); experiments/learn_from_repairs.py measures the lever
    # on held-out queries instead (docs/raw-success.md)
    error, cosine = {}, {}
    for name, f in (("before", before), ("after", after)):
        d, g = f(points)
        error[name] = float(np.mean(np.abs(d - label)))
        g_label = data.gradient[n_before:]
        cosine[name] = float(np.mean(np.sum(g * g_label, axis=1) / np.linalg.norm(g, axis=1)))
    assert error["after"] < 0.7 * error["before"], error
    assert cosine["after"] > cosine["before"], cosine
