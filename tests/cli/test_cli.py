import json

import numpy as np
import pytest

import cspace_geodesic as cg
from cspace_geodesic.cli.app import main


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "field"
    rc = main(["train", "non_convex", "--goal", "-0.5,0.5", "--data", "10", "--seed", "1",
               "--max-iterations", "30", "--out", str(out), "--quiet"])
    assert rc == 0
    return out


def test_train_writes_everything(trained):
    for name in ("model.pt", "model.json", "metrics.json", "field.png", "data.npz"):
        assert (trained / name).is_file(), name
    meta = json.loads((trained / "model.json").read_text())
    assert meta["goal"] == [-0.5, 0.5] and meta["config"]["seed"] == 1
    assert meta["domain"]["kind"] == "polygon" and "torch" in meta["versions"]
    metrics = json.loads((trained / "metrics.json").read_text())
    assert set(metrics["metrics"]) >= {"e_distance", "e_gradient", "e_boundary"}
    assert metrics["train"]["iterations"] == 30
    assert not list(trained.glob(".*"))  # no temporary files left


def test_query_round_trip(trained, tmp_path, capsys):
    pts = np.array([[0.5, 0.5], [-0.5, -0.5], [-0.9, 0.9]])
    np.save(tmp_path / "p.npy", pts)
    assert main(["query", str(trained), str(tmp_path / "p.npy"), "--out",
                 str(tmp_path / "o.npz")]) == 0
    assert "3 points" in capsys.readouterr().out
    with np.load(tmp_path / "o.npz") as z:
        assert z["distance"].shape == (3,) and z["gradient"].shape == (3, 2)
        field = cg.Field.load(trained)
        d, g = field(pts)
        np.testing.assert_allclose(z["distance"], d)
        np.testing.assert_allclose(z["gradient"], g)


def run_fails(argv, capsys, message):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err, err


@pytest.mark.parametrize("extra, message", [
    (["--goal", "0.0,0.5"], "outside the domain"),
    (["--goal", "0.5"], "expected 2 numbers"),
    (["--goal", "a,b"], "comma-separated numbers"),
    (["--goal", "-0.5,0.5", "--data", "-4"], "--data"),
    (["--goal", "-0.5,0.5", "--data", "ten"], "--data"),
    (["--goal", "-0.5,0.5", "--noise", "-0.1"], "--noise"),
])
def test_bad_train_input_writes_nothing(tmp_path, capsys, extra, message):
    out = tmp_path / "out"
    run_fails(["train", "non_convex", *extra, "--out", str(out), "--max-iterations", "2",
               "--quiet"], capsys, message)
    assert not out.exists()


def test_bad_domain_and_config(tmp_path, capsys):
    bad = tmp_path / "bad.geojson"
    bad.write_text('{"type": "Point", "coordinates": [0, 0]}')
    run_fails(["train", str(bad), "--goal", "0,0", "--quiet"], capsys, str(bad))
    cfg = tmp_path / "c.toml"
    cfg.write_text("[train]\nlearning_rate = 'fast'\n")
    run_fails(["train", "convex", "--goal", "0,0", "--config", str(cfg), "--quiet"], capsys,
              "learning_rate")
    cfg.write_text("[train]\nlerning_rate = 0.1\n")
    run_fails(["train", "convex", "--goal", "0,0", "--config", str(cfg), "--quiet"], capsys,
              "unknown field")


@pytest.mark.parametrize("array, message", [
    (np.zeros((4, 3)), "expected shape [N, 2]"),
    (np.zeros(4), "expected shape [N, 2]"),
    (np.zeros((4, 2), dtype=np.int64), "float array"),
    (np.array([[np.nan, 0.0]]), "NaN"),
])
def test_bad_points(trained, tmp_path, capsys, array, message):
    np.save(tmp_path / "p.npy", array)
    run_fails(["query", str(trained), str(tmp_path / "p.npy")], capsys, message)
    assert not (tmp_path / "p.out.npz").exists()


def test_points_not_npy(trained, tmp_path, capsys):
    (tmp_path / "p.npy").write_text("hello")
    run_fails(["query", str(trained), str(tmp_path / "p.npy")], capsys, "not a readable .npy")


def test_directory_without_model(tmp_path, capsys):
    np.save(tmp_path / "p.npy", np.zeros((1, 2)))
    run_fails(["query", str(tmp_path), str(tmp_path / "p.npy")], capsys, "no model.pt")
    run_fails(["query", str(tmp_path / "nope"), str(tmp_path / "p.npy")], capsys,
              "not a directory")


def test_corrupted_checkpoint(trained, tmp_path, capsys):
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "model.json").write_text((trained / "model.json").read_text())
    (broken / "model.pt").write_bytes((trained / "model.pt").read_bytes()[:1000])
    np.save(tmp_path / "p.npy", np.zeros((1, 2)))
    run_fails(["query", str(broken), str(tmp_path / "p.npy")], capsys, "corrupted")
    (broken / "model.pt").write_bytes((trained / "model.pt").read_bytes())
    (broken / "model.json").write_text("{ half")
    run_fails(["query", str(broken), str(tmp_path / "p.npy")], capsys, "corrupted metadata")


@pytest.mark.parametrize("extra, flag", [
    (["--path-planner", "RRTConnect"], "--path-planner"),
    (["--first-solution"], "--first-solution"),
    (["--workers", "2"], "--workers"),
    (["--workers", "1"], "--workers"),
    (["--ray", "local"], "--ray"),
    (["--cache-dir", "cache"], "--cache-dir"),
    (["--warm-start"], "--warm-start"),
])
def test_robot_only_flags_are_refused_on_a_polygon(tmp_path, capsys, extra, flag):
    out = tmp_path / "out"
    run_fails(["train", "non_convex", "--goal", "-0.5,0.5", "--data", "5", *extra, "--out",
               str(out), "--max-iterations", "2", "--quiet"], capsys,
              f"{flag} is for robot configs (ROBOT.toml), not non_convex")
    assert not out.exists() and not (tmp_path / "cache").exists()


@pytest.mark.parametrize("data, why", [
    ("inf", "--data inf trains on fresh exact distances"),
    ("0", "--data 0 has no data points"),
])
def test_noise_without_data_points_is_refused(tmp_path, capsys, data, why):
    out = tmp_path / "out"
    run_fails(["train", "non_convex", "--goal", "-0.5,0.5", "--data", data, "--noise", "0.1",
               "--out", str(out), "--max-iterations", "2", "--quiet"], capsys,
              f"--noise: {why}")
    assert not out.exists()
