"""Checkpoints and --resume: a run killed with SIGKILL resumes to the same final weights; the
divergence guard rolls back on a NaN or a loss jump; damaged or foreign checkpoints are refused."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

import cspace_geodesic as cg
from cspace_geodesic.cli.app import main
from cspace_geodesic.data.dataset import Dataset
from cspace_geodesic.data.sources import DataSource, FixedData
from cspace_geodesic.field.config import load_train_config
from cspace_geodesic.training.checkpoint import CHECKPOINT_FILE

GOAL = np.array([-0.5, 0.5])
ROOT = Path(__file__).resolve().parents[2]
TINY = """[train]
min_iterations = 300
max_iterations = 300
window = 50
width = 32
layers = 2
batch_interior = 64
batch_boundary = 64
adaptive_fraction = 0.25
"""
"""A small network that trains 300 iterations in a few seconds; the adaptive pool (refreshed
every 100 iterations) is part of what a checkpoint must restore."""


@pytest.fixture
def one_thread():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # as the subprocess (OMP_NUM_THREADS=1): the same arithmetic
    yield
    torch.set_num_threads(threads)


def assert_same_weights(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for k in a:
        assert torch.equal(a[k].cpu(), b[k].cpu()), k


def test_sigkill_then_resume_reaches_the_uninterrupted_weights(tmp_path, one_thread, capsys):
    config_file = tmp_path / "tiny.toml"
    config_file.write_text(TINY)
    out = tmp_path / "run"
    argv = ["train", "non_convex", "--goal", "-0.5,0.5", "--data", "10", "--seed", "0",
            "--config", str(config_file), "--checkpoint-every", "70", "--out", str(out),
            "--quiet"]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-m", "cspace_geodesic.cli", *argv], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    checkpoint = out / "checkpoint" / CHECKPOINT_FILE
    deadline = time.monotonic() + 240
    while not checkpoint.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    assert proc.poll() is None, proc.stderr.read().decode()[-2000:]
    proc.send_signal(signal.SIGKILL)
    assert proc.wait(timeout=60) == -signal.SIGKILL
    proc.stderr.close()
    killed_at = json.loads(checkpoint.read_text())["iteration"]
    assert killed_at in (70, 140, 210, 280) and not (out / "model.pt").exists()

    assert main([*argv, "--resume"]) == 0
    capsys.readouterr()
    meta = json.loads((out / "model.json").read_text())
    assert meta["train_result"]["resumed_from"] >= killed_at
    assert not (out / "checkpoint").exists()  # the finished run's checkpoint is removed

    config = load_train_config(config_file).replace(seed=0)
    reference = cg.train_polygon(cg.load_domain("non_convex"), GOAL, 10, 0.0, config,
                                 progress=False)
    weights = torch.load(out / "model.pt", map_location="cpu", weights_only=True)
    assert_same_weights(reference.field.model.state_dict(), weights)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["metrics"] == reference.metrics.to_json()
    assert metrics["train"]["final_loss"] == reference.result.final_loss
    assert metrics["train"]["iterations"] == 300


class CorruptOnce(DataSource):
    """Real data, except that the batch of one chosen call is corrupted by ``how``."""

    def __init__(self, data: Dataset, at: int, how=lambda d: np.full_like(d, np.nan)) -> None:
        self.inner, self.at, self.how, self.calls = FixedData(data), at, how, 0

    def batch(self, size, rng):
        self.calls += 1
        b = self.inner.batch(size, rng)
        if self.calls == self.at:
            return Dataset(b.points, self.how(b.distance), b.gradient)
        return b


@pytest.fixture(scope="module")
def data10(domains):
    d = domains["non_convex"]
    return cg.sample_dataset(d, cg.ExactPolygonReference(d, GOAL), 10, np.random.default_rng(0))


SMALL = cg.TrainConfig(seed=0, max_iterations=60, min_iterations=60, window=10, width=32,
                       layers=2, batch_interior=64, batch_boundary=64, checkpoint_every=20)


def test_divergence_guard_survives_a_resume(domains, data10, tmp_path, caplog, one_thread):
    d = domains["non_convex"]
    field, result = cg.train_field(d, GOAL, CorruptOnce(data10, at=25), SMALL, progress=False,
                                   checkpoint_dir=tmp_path)
    assert result.rollbacks == 1 and result.learning_rate == SMALL.learning_rate / 2
    assert "rolled back" in caplog.text and result.iterations == 60
    assert json.loads((tmp_path / CHECKPOINT_FILE).read_text())["iteration"] == 40
    # resume from iteration 40: the rollback count and the halved learning rate come back
    again, resumed = cg.train_field(d, GOAL, CorruptOnce(data10, at=-1), SMALL, progress=False,
                                    checkpoint_dir=tmp_path, resume=True)
    assert resumed.resumed_from == 40 and resumed.rollbacks == 1
    assert resumed.learning_rate == result.learning_rate
    assert resumed.final_loss == result.final_loss
    assert_same_weights(field.model.state_dict(), again.model.state_dict())


def test_loss_jump_rolls_back_to_finite_weights(domains, data10, caplog):
    jump = CorruptOnce(data10, at=30, how=lambda d: 1e6 * d)
    field, result = cg.train_field(domains["non_convex"], GOAL, jump, SMALL, progress=False)
    assert result.rollbacks == 1 and result.learning_rate == SMALL.learning_rate / 2
    assert "diverged; rolled back" in caplog.text
    assert np.all(np.isfinite(field.distance(data10.points)))


def test_endless_nan_gives_up_with_a_clear_error(domains, data10):
    class AlwaysNan(DataSource):
        def batch(self, size, rng):
            return Dataset(data10.points, np.full(len(data10), np.nan), data10.gradient)

    with pytest.raises(RuntimeError, match="diverged 4 times"):
        cg.train_field(domains["non_convex"], GOAL, AlwaysNan(), SMALL.replace(max_rollbacks=3),
                       progress=False)


@pytest.fixture
def saved(domains, data10, tmp_path):
    config = SMALL.replace(max_iterations=30, min_iterations=30)
    cg.train_field(domains["non_convex"], GOAL, FixedData(data10), config, progress=False,
                   checkpoint_dir=tmp_path)
    return config, tmp_path


def test_resume_with_other_settings_names_the_field(domains, data10, saved):
    config, folder = saved
    with pytest.raises(cg.InputError, match=r"checkpoint.json: written for another run: "
                                            r"config field 'learning_rate' was 0.001, now 0.01"):
        cg.train_field(domains["non_convex"], GOAL, FixedData(data10),
                       config.replace(learning_rate=0.01), checkpoint_dir=folder, resume=True)
    with pytest.raises(cg.InputError, match="field 'goal'"):
        cg.train_field(domains["non_convex"], np.array([-0.6, 0.5]), FixedData(data10),
                       config, checkpoint_dir=folder, resume=True)


def test_damaged_checkpoints_are_refused(domains, data10, saved):
    config, folder = saved
    meta = json.loads((folder / CHECKPOINT_FILE).read_text())
    state = folder / meta["state_file"]
    state.write_bytes(state.read_bytes()[:1000])  # truncated
    with pytest.raises(cg.InputError, match="does not match the sha256"):
        cg.train_field(domains["non_convex"], GOAL, FixedData(data10), config,
                       checkpoint_dir=folder, resume=True)
    for text, message in (("{not json", "not a readable checkpoint"),
                          ('{"format": 2, "iteration": "x"}', "field 'iteration' must be int"),
                          (json.dumps({**meta, "state_file": "../../etc/passwd"}),
                           "field 'state_file' must be a file name"),
                          ("[]", "expected a JSON object")):
        (folder / CHECKPOINT_FILE).write_text(text)
        with pytest.raises(cg.InputError, match=message):
            cg.train_field(domains["non_convex"], GOAL, FixedData(data10), config,
                           checkpoint_dir=folder, resume=True)


def test_cli_resume_refusal_is_one_line_exit_2(tmp_path, capsys):
    out = tmp_path / "run"
    (out / "checkpoint").mkdir(parents=True)
    (out / "checkpoint" / CHECKPOINT_FILE).write_text("garbage")
    assert main(["train", "non_convex", "--goal", "-0.5,0.5", "--max-iterations", "5",
                 "--out", str(out), "--resume", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1 and "checkpoint.json" in err
    assert not (out / "model.pt").exists()


def test_robot_training_resumes_to_the_same_weights(tmp_path, one_thread):
    from robot_fixtures import CACHE_DIR, SMALL_RUN, robot_domain

    from cspace_geodesic.training.robot import train_robot

    config = SMALL.replace(weight_soner=100.0)
    runs = [train_robot(robot_domain("planar2"), SMALL_RUN, config, cache_dir=CACHE_DIR,
                        progress=False, checkpoint_dir=tmp_path, resume=resume)
            for resume in (False, True)]
    assert runs[1].result.resumed_from == 40 and runs[0].result.resumed_from == 0
    assert runs[1].result.final_loss == runs[0].result.final_loss
    assert_same_weights(runs[0].field.model.state_dict(), runs[1].field.model.state_dict())
    meta = json.loads((tmp_path / CHECKPOINT_FILE).read_text())
    assert meta["run"]["bank"].startswith("planar2-") and meta["run"]["data"].startswith("Fixed")


def test_the_fit_rule_state_survives_a_resume(domains, data10, tmp_path, one_thread):
    """With a fit tolerance of 0 the fit rule escapes (data weight x4) and keeps its best
    weights; resuming from the last checkpoint (150) must bring back the escapes, the best
    state and the patience, and reach the same weights and events as the run itself. Not
    restoring the escapes (the data scale falls back to 1) fails it, checked; the best state
    is not exercised (no collapse after 150 in this run)."""
    d = domains["non_convex"]
    config = SMALL.replace(max_iterations=200, min_iterations=30, checkpoint_every=50,
                           fit_tolerance=0.0, tolerance=1.0)
    field, result = cg.train_field(d, GOAL, FixedData(data10), config, progress=False,
                                   checkpoint_dir=tmp_path)
    assert result.rule == "fit" and any(e <= 150 for e in result.escapes), result
    assert json.loads((tmp_path / CHECKPOINT_FILE).read_text())["iteration"] == 150
    again, resumed = cg.train_field(d, GOAL, FixedData(data10), config, progress=False,
                                    checkpoint_dir=tmp_path, resume=True)
    assert resumed.resumed_from == 150
    assert (resumed.escapes, resumed.restores) == (result.escapes, result.restores)
    assert resumed.final_loss == result.final_loss
    assert_same_weights(field.model.state_dict(), again.model.state_dict())
