"""The robot pipeline on the command line: train ROBOT.toml, plan, compare, and bad input."""

import json
import shlex
import shutil

import numpy as np
import pytest
from robot_fixtures import CACHE_DIR, ROBOTS_DIR

from cspace_geodesic.cli.app import main

TRAIN = ["--paths", "3", "--path-planner", "RRTConnect", "--path-budget", "5",
         "--first-solution", "--free", "2000",
         "--boundary", "1000",
         "--max-iterations", "150", "--seed", "0", "--cache-dir", str(CACHE_DIR), "--quiet",
         "--shell-paths", "0"]  # the default shell paths (tested below) would add 40 paths


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    out = tmp_path_factory.mktemp("robot") / "planar2"
    assert main(["train", str(ROBOTS_DIR / "planar2.toml"), *TRAIN, "--out", str(out)]) == 0
    return out


def run_fails(argv, capsys, message):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err, err


def test_train_writes_everything(trained):
    for name in ("model.pt", "model.json", "metrics.json", "train.json", "data.npz",
                 "paths.npz", "field.png"):
        assert (trained / name).is_file(), name
    meta = json.loads((trained / "model.json").read_text())
    assert meta["domain"]["kind"] == "robot" and len(meta["robot_hash"]) == 20
    assert meta["data"]["paths"] == 3 and meta["data"]["points"] > 3
    assert meta["goal"] == pytest.approx([2.4, -0.6])
    metrics = json.loads((trained / "metrics.json").read_text())
    assert metrics["e_distance_relative"] > 0 and metrics["max_distance"] > 1
    assert not list(trained.glob(".*"))
    summary = json.loads((trained / "train.json").read_text())
    fit = summary["data_fit"]  # 3 paths trained on, one more held out
    assert fit["train"]["tuples"] == meta["data"]["points"]
    assert fit["held_out"]["tuples"] == summary["data"]["held_out_points"] > 0
    assert summary["train_result"]["rule"] == "paper"  # robots keep the paper's rule


def test_plan_round_trip(trained, tmp_path, capsys):
    out = tmp_path / "p.npz"
    rc = main(["plan", str(trained), "--start", "2.3,-0.5", "--out", str(out)])
    text = capsys.readouterr().out
    assert rc == 0 and "success: length" in text and "time" in text, text
    with np.load(out) as z:
        assert bool(z["success"]) and z["path"].shape[1] == 2
        np.testing.assert_allclose(z["path"][0], [2.3, -0.5])
        np.testing.assert_allclose(z["path"][-1], [2.4, -0.6])
    # a far start: this short training's descent fails there (exit code 1) ...
    raw = tmp_path / "raw.npz"
    rc = main(["plan", str(trained), "--start", "straight_right", "--out", str(raw)])
    text = capsys.readouterr().out
    assert rc == 1 and "failed (" in text, text
    with np.load(raw) as z:
        failure = str(z["failure"])
        assert not bool(z["success"]) and not bool(z["repaired"]) and failure
    # ... and --hybrid repairs it (through the goal roadmap), which the output and the file report
    rc = main(["plan", str(trained), "--start", "straight_right", "--hybrid",
               "--goal", "reach_left"])
    text = capsys.readouterr().out
    assert rc == 0 and f"roadmap repair used after descent failed ({failure})" in text, text
    with np.load(trained / "path.npz") as z:
        assert bool(z["success"]) and bool(z["repaired"]) and str(z["failure"]) == ""
        assert str(z["repaired_by"]) == "roadmap"
        np.testing.assert_allclose(z["path"][0], [0.0, 0.0])
        np.testing.assert_allclose(z["path"][-1], [2.4, -0.6])


def test_compare_writes_table(trained, tmp_path, capsys):
    assert main(["compare", str(trained), "--queries", "2", "--ompl-budget", "0.2", "--out",
                 str(tmp_path), "--quiet"]) == 0
    result = json.loads((tmp_path / "compare.json").read_text())
    assert [r["method"] for r in result["rows"]] == ["neural", "neural+repair", "RRTConnect",
                                                     "optimal"]
    assert len(result["records"]["neural"]) == 2 and len(result["starts"]) == 2
    assert "--queries 2" in result["command"]
    md = (tmp_path / "compare.md").read_text()
    assert "OMPL RRTstar (0.2 s)" in md and "len / FMM" in md
    # the OMPL benchmark database holds the same successes as the table's rows
    import sqlite3

    with sqlite3.connect(tmp_path / "compare.db") as c:
        got = dict(c.execute("SELECT p.name, AVG(r.certified) FROM runs r JOIN plannerConfigs p "
                             "ON r.plannerid = p.id GROUP BY p.name").fetchall())
        training = c.execute("SELECT training_time FROM experiments").fetchone()[0]
    names = {"neural": "neural_raw", "neural+repair": "neural_hybrid",
             "RRTConnect": "geometric_RRTConnect", "optimal": "geometric_RRTstar"}
    assert got == {names[r["method"]]: pytest.approx(r["success_rate"]) for r in result["rows"]}
    summary = json.loads((trained / "train.json").read_text())
    assert training == pytest.approx(sum(summary["seconds"].values()))


@pytest.mark.parametrize("start, message", [
    ("0.8,0.2", "collides with obstacle 'box'"),
    ("3.5,0.0", "outside its limits"),
    ("0.1,0.2,0.3", "expected 2 values"),
    ("nowhere", "no configuration named 'nowhere'"),
])
def test_plan_bad_start_writes_nothing(trained, tmp_path, capsys, start, message):
    out = tmp_path / "p.npz"
    run_fails(["plan", str(trained), "--start", start, "--out", str(out)], capsys, message)
    assert not out.exists()


def test_plan_other_goal_is_refused(trained, tmp_path, capsys):
    run_fails(["plan", str(trained), "--start", "2.3,-0.5", "--goal", "folded_down", "--out",
               str(tmp_path / "p.npz")], capsys, "trained for the goal")


def test_checkpoint_for_another_robot_config_is_refused(trained, tmp_path, capsys):
    other = tmp_path / "moved.toml"
    text = (ROBOTS_DIR / "planar2.toml").read_text()
    other.write_text(text.replace("position = [1.1, 0.9, 0.0]", "position = [1.1, 1.0, 0.0]")
                     .replace('urdf = "planar2.urdf"', f'urdf = "{ROBOTS_DIR / "planar2.urdf"}"'))
    out = tmp_path / "p.npz"
    run_fails(["plan", str(trained), "--start", "2.3,-0.5", "--robot", str(other), "--out",
               str(out)], capsys, "hash")
    assert not out.exists()
    # the same config elsewhere is accepted
    same = tmp_path / "same.toml"
    same.write_text(text.replace('urdf = "planar2.urdf"',
                                 f'urdf = "{ROBOTS_DIR / "planar2.urdf"}"'))
    assert main(["plan", str(trained), "--start", "2.3,-0.5", "--robot", str(same), "--out",
                 str(out)]) == 0


def test_checkpoint_whose_urdf_changed_is_refused(trained, tmp_path, capsys):
    copy = tmp_path / "run"
    shutil.copytree(trained, copy)
    (copy / "path.npz").unlink(missing_ok=True)
    urdf = tmp_path / "planar2.urdf"
    urdf.write_text((ROBOTS_DIR / "planar2.urdf").read_text())
    meta = json.loads((copy / "model.json").read_text())
    meta["domain"]["config"]["urdf"] = str(urdf)
    (copy / "model.json").write_text(json.dumps(meta))
    urdf.write_text(urdf.read_text().replace('effort="10"', 'effort="11"'))
    run_fails(["plan", str(copy), "--start", "2.3,-0.5"], capsys, "URDF, SRDF or meshes changed")
    assert not (copy / "path.npz").exists()


def test_train_goal_unreachable_within_budget(tmp_path, capsys):
    out = tmp_path / "out"
    argv = ["train", str(ROBOTS_DIR / "planar2.toml"), *TRAIN, "--out", str(out)]
    argv[argv.index("5")] = "1e-6"
    run_fails(argv, capsys, "no exact path to the goal")
    assert not out.exists()


@pytest.mark.parametrize("extra, message", [
    (["--goal", "0.8,0.2"], "collides"),
    (["--goal", "0.5"], "expected 2 values"),
    (["--data", "10"], "--paths"),
    (["--paths", "-1"], "paths"),
])
def test_train_bad_input_writes_nothing(tmp_path, capsys, extra, message):
    out = tmp_path / "out"
    run_fails(["train", str(ROBOTS_DIR / "planar2.toml"), *TRAIN, *extra, "--out", str(out)],
              capsys, message)
    assert not out.exists()


def test_paths_flag_is_for_robots(tmp_path, capsys):
    run_fails(["train", "convex", "--goal", "0,0", "--paths", "3", "--out", str(tmp_path / "o")],
              capsys, "robot configs")


@pytest.mark.parametrize("flag", ["--free", "--boundary"])
def test_zero_bank_size_is_refused_not_the_default(tmp_path, capsys, flag):
    out = tmp_path / "out"
    argv = ["train", str(ROBOTS_DIR / "planar2.toml"), *TRAIN, "--out", str(out)]
    argv[argv.index(flag) + 1] = "0"
    run_fails(argv, capsys, f"{flag}: expected a count >= 1, got 0")
    assert not out.exists()


@pytest.mark.parametrize("extra", [
    ["--path-planner", "RRTConnect"], ["--first-solution"], ["--path-budget", "1"],
    ["--workers", "2"], ["--ray", "local"], ["--noise", "0.1"],
])
def test_path_flags_with_no_paths_are_refused(tmp_path, capsys, extra):
    out = tmp_path / "out"
    run_fails(["train", str(ROBOTS_DIR / "planar2.toml"), "--paths", "0", *extra, "--free",
               "2000", "--boundary", "1000", "--max-iterations", "2", "--cache-dir",
               str(CACHE_DIR), "--quiet", "--out", str(out)], capsys,
              f"{extra[0]}: --paths 0 plans no OMPL paths")
    assert not out.exists()


def test_data_is_refused_on_a_robot_even_when_zero(tmp_path, capsys):
    out = tmp_path / "out"
    run_fails(["train", str(ROBOTS_DIR / "planar2.toml"), *TRAIN, "--data", "0", "--out",
               str(out)], capsys, "--data is for polygon domains")
    assert not out.exists()


def test_compare_rerun_command_keeps_every_flag(trained, tmp_path, capsys):
    from cspace_geodesic.cli.app import build_parser

    same = tmp_path / "same.toml"
    same.write_text((ROBOTS_DIR / "planar2.toml").read_text().replace(
        'urdf = "planar2.urdf"', f'urdf = "{ROBOTS_DIR / "planar2.urdf"}"'))
    out = tmp_path / "my results"
    argv = ["compare", str(trained), "--queries", "1", "--ompl-budget", "0.1", "--seed", "3",
            "--workers", "2", "--robot", str(same), "--out", str(out), "--quiet"]
    assert main(argv) == 0
    command = json.loads((out / "compare.json").read_text())["command"]
    assert f"Re-run: `{command}`" in (out / "compare.md").read_text()
    words = shlex.split(command)
    assert words[0] == "cspace-geodesic"
    again, asked = build_parser().parse_args(words[1:]), build_parser().parse_args(argv)
    assert {k: v for k, v in vars(again).items() if k != "quiet"} == \
        {k: v for k, v in vars(asked).items() if k != "quiet"}


def test_train_with_no_paths_saves_an_empty_paths_file(tmp_path):
    out = tmp_path / "out"
    assert main(["train", str(ROBOTS_DIR / "planar2.toml"), "--paths", "0", "--free", "2000",
                 "--boundary", "1000", "--max-iterations", "2", "--cache-dir", str(CACHE_DIR),
                 "--quiet", "--out", str(out)]) == 0
    with np.load(out / "paths.npz") as z:
        assert z["vertices"].shape == (0, 2) and len(z["counts"]) == 0


def test_train_lever_flags_reach_the_run(tmp_path):
    out = tmp_path / "out"
    assert main(["train", str(ROBOTS_DIR / "planar2.toml"), *TRAIN, "--goal-region", "0.3,0.8",
                 "--shell-paths", "2", "--margin", "0.02", "--goal-graph", "200",
                 "--out", str(out)]) == 0
    summary = json.loads((out / "train.json").read_text())
    config = summary["robot_config"]
    assert summary["train_result"]["rule"] == "fit"  # the goal graph's labels: the fit rule
    assert config["region"]["radii"] == [0.3, 0.8]
    assert config["goal_graph"]["nodes"] == 200 and config["goal_graph"]["radius"] == 2.0
    assert config["shell"]["paths"] == 2 and config["shell"]["shell"] == [0.3, 1.5]
    assert config["margin"]["delta"] == 0.02
    with np.load(out / "paths.npz") as z:
        assert len(z["counts"]) == 3 + 2  # the K data paths and the shell paths
    off = tmp_path / "off"
    assert main(["train", str(ROBOTS_DIR / "planar2.toml"), *TRAIN, "--goal-region", "none",
                 "--shell-paths", "0", "--margin", "0", "--goal-graph", "0",
                 "--out", str(off)]) == 0
    summary = json.loads((off / "train.json").read_text())
    config = summary["robot_config"]
    assert config["region"] is None and config["shell"] is None and config["margin"] is None
    assert config["goal_graph"] is None and summary["train_result"]["rule"] == "paper"
    told = tmp_path / "told"
    assert main(["train", str(ROBOTS_DIR / "planar2.toml"), *TRAIN, "--goal-graph", "200",
                 "--convergence", "paper", "--out", str(told)]) == 0
    assert json.loads((told / "train.json").read_text())["train_result"]["rule"] == "paper"
    cost = tmp_path / "cost"
    assert main(["train", str(ROBOTS_DIR / "planar2.toml"), *TRAIN, "--clearance-cost",
                 "0.4,0.3", "--out", str(cost)]) == 0
    summary = json.loads((cost / "train.json").read_text())
    assert summary["robot_config"]["clearance_cost"]["quantile"] == 0.4
    assert summary["cost"]["s_min"] == 0.3 and summary["cost"]["c_max"] > 0
    model = json.loads((cost / "model.json").read_text())["config"]
    assert model["cost_c_max"] == summary["cost"]["c_max"] and model["cost_s_min"] == 0.3


@pytest.mark.parametrize("extra, message", [
    (["--goal-region", "0.5,x"], "--goal-region: expected radii"),
    (["--goal-region", "-1"], "goal region radii"),
    (["--shell-paths", "-2"], "--shell-paths: expected a count"),
    (["--margin", "-0.1"], "--margin: expected a workspace clearance"),
    (["--goal-graph", "-5"], "--goal-graph: expected a node count"),
    (["--clearance-cost", "0.5"], "--clearance-cost: expected QUANTILE,S_MIN"),
    (["--clearance-cost", "0.5,1.5"], "s_min must be in"),
])
def test_bad_lever_flags_write_nothing(tmp_path, capsys, extra, message):
    out = tmp_path / "out"
    run_fails(["train", str(ROBOTS_DIR / "planar2.toml"), *TRAIN, *extra, "--out", str(out)],
              capsys, message)
    assert not out.exists()


def test_lever_flags_are_for_robots(tmp_path, capsys):
    for extra in (["--goal-region", "0.5"], ["--shell-paths", "3"], ["--margin", "0.02"],
                  ["--goal-graph", "100"], ["--clearance-cost", "default"]):
        run_fails(["train", "convex", "--goal", "0,0", *extra, "--out", str(tmp_path / "o")],
                  capsys, "robot configs")


def test_default_levers_follow_the_measurement():
    from robot_fixtures import robot_domain

    from cspace_geodesic.training.robot import RobotDataConfig, ball_share, with_default_levers

    planar2 = with_default_levers(robot_domain("planar2"), RobotDataConfig())
    assert planar2.region is None  # a uniform bank covers 2 joints' goal region (~22% within 1.5)
    assert planar2.shell.paths == 40 and planar2.shell.shell == (0.3, 1.5)
    panda = with_default_levers(robot_domain("panda"), RobotDataConfig())
    assert panda.region is not None and panda.region.radii == (0.5, 1.5)
    assert planar2.goal_graph is None and panda.goal_graph.nodes == 10_000
    assert ball_share(robot_domain("panda"), 1.5) < 0.01 < ball_share(robot_domain("planar2"), 1.5)
    assert panda.margin is None and panda.limit_soner


@pytest.mark.parametrize("extra, message", [
    (["--path-budget", "1"], "--path-budget sets OMPL's time per data path"),
    (["--first-solution"], "--first-solution sets OMPL's time per data path"),
    (["--workers", "2"], "--workers runs OMPL data queries in parallel"),
    (["--ray", "local"], "--ray runs OMPL data queries in parallel"),
])
def test_ompl_only_flags_with_roadmap_data_are_refused(tmp_path, capsys, extra, message):
    out = tmp_path / "out"
    run_fails(["train", str(ROBOTS_DIR / "planar2.toml"), *extra, "--free", "2000",
               "--boundary", "1000", "--max-iterations", "2", "--cache-dir", str(CACHE_DIR),
               "--quiet", "--out", str(out)], capsys, message)
    assert not out.exists()


def test_train_refine_rounds_add_data_from_failed_starts(tmp_path, capsys):
    out = tmp_path / "refined"
    base = tmp_path / "base"
    short = [a if a != "150" else "60" for a in TRAIN]
    assert main(["train", str(ROBOTS_DIR / "planar2.toml"), *short, "--out", str(base)]) == 0
    assert main(["train", str(ROBOTS_DIR / "planar2.toml"), *short, "--refine-rounds", "1",
                 "--out", str(out)]) == 0
    summary = json.loads((out / "train.json").read_text())
    (round0,) = summary["refine"]
    assert round0["starts"] == 100 and round0["failed"] > 0 and round0["paths"] > 0
    assert summary["seconds"]["refine"] > 0 and "refine" not in json.loads(
        (base / "train.json").read_text())
    with np.load(out / "data.npz") as a, np.load(base / "data.npz") as b:
        assert len(a["points"]) == len(b["points"]) + round0["points"]
    assert main(["plan", str(out), "--start", "straight_right"]) in (0, 1)
    run_fails(["train", str(ROBOTS_DIR / "planar2.toml"), *short, "--refine-rounds", "-1",
               "--out", str(tmp_path / "bad")], capsys, "--refine-rounds: expected a count")
    assert not (tmp_path / "bad").exists()


def test_plan_writes_a_certified_trajectory(trained, tmp_path, capsys):
    """``plan --trajectory t.json``: the hybrid plan of a far start, time-parameterised under
    planar2.toml's limits, written as JSON (ROS JointTrajectory fields) and CSV with the same
    samples; the samples keep the limits (finite differences, +1 %) and pass the proof."""
    from cspace_geodesic.domains.certification import first_invalid_segment
    from cspace_geodesic.domains.cspace import CSpaceDomain

    out = tmp_path / "t.json"
    rc = main(["plan", str(trained), "--start", "straight_right", "--hybrid", "--trajectory",
               str(out), "--rate", "50", "--out", str(tmp_path / "p.npz")])
    text = capsys.readouterr().out
    assert rc == 0 and "trajectory (" in text, text
    traj = json.loads(out.read_text())
    assert traj["joint_names"] == ["joint1", "joint2"]
    t = np.array([p["time_from_start"] for p in traj["points"]])
    q = np.array([p["positions"] for p in traj["points"]])
    qd = np.array([p["velocities"] for p in traj["points"]])
    assert t[0] == 0 and np.all(np.diff(t) <= 1 / 50 + 1e-12) and traj["duration"] == t[-1]
    np.testing.assert_allclose(q[0], [0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(q[-1], [2.4, -0.6], atol=1e-9)
    v = np.diff(q, axis=0) / np.diff(t)[:, None]
    a = np.diff(qd, axis=0) / np.diff(t)[:, None]
    assert np.abs(v).max() <= 1.01 * 1.0 and np.abs(a).max() <= 1.01 * 2.0  # planar2.toml
    domain = CSpaceDomain.from_toml(ROBOTS_DIR / "planar2.toml")
    assert first_invalid_segment(domain, q, 4, prove=True) is None
    rows = np.loadtxt(tmp_path / "t.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(rows[:, 0], t)
    np.testing.assert_allclose(rows[:, 1:3], q)
    run_fails(["plan", str(trained), "--start", "2.3,-0.5", "--trajectory",
               str(tmp_path / "t.txt")], capsys, "expected a file ending in .json")
    run_fails(["plan", str(trained), "--start", "2.3,-0.5", "--trajectory", str(out),
               "--rate", "0"], capsys, "rate must be a number of samples per second > 0")
    run_fails(["plan", str(trained), "--start", "2.3,-0.5", "--rate", "50"], capsys,
              "--rate: only --trajectory samples in time")
    bad = tmp_path / "bad.json"
    bad.write_text(out.read_text().replace('"seconds_to_parameterise": ',
                                           '"seconds_to_parameterise": "x", "_": '))
    from cspace_geodesic.core.errors import InputError
    from cspace_geodesic.planning.trajectory import read_trajectory

    with pytest.raises(InputError, match="'seconds_to_parameterise' must be a number"):
        read_trajectory(bad)


def test_plan_writes_a_trajectory_on_the_panda(tmp_path, capsys):
    """``plan --hybrid --trajectory`` on the 7-joint Panda (an untrained field: its descent
    fails and the repair plans): the trajectory ends at the goal, keeps Franka's limits from
    panda.toml (finite differences, +1 %) and passes the proof."""
    from viz_fixtures import panda_dir

    from cspace_geodesic.domains.certification import first_invalid_segment
    from cspace_geodesic.domains.cspace import CSpaceDomain

    out = tmp_path / "t.json"
    rc = main(["plan", str(panda_dir()), "--start", "ready", "--hybrid", "--trajectory",
               str(out), "--out", str(tmp_path / "p.npz")])
    text = capsys.readouterr().out
    assert rc == 0 and "trajectory (" in text, text
    traj = json.loads(out.read_text())
    t = np.array([p["time_from_start"] for p in traj["points"]])
    q = np.array([p["positions"] for p in traj["points"]])
    qd = np.array([p["velocities"] for p in traj["points"]])
    domain = CSpaceDomain.from_toml(ROBOTS_DIR / "panda.toml")
    np.testing.assert_allclose(q[-1], domain.robot.goal, atol=1e-9)
    vmax = [domain.robot.model.joint_velocity(j) for j in domain.robot.config.joints]
    amax = [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0]
    assert np.all(np.abs(np.diff(q, axis=0) / np.diff(t)[:, None]) <= 1.01 * np.array(vmax))
    assert np.all(np.abs(np.diff(qd, axis=0) / np.diff(t)[:, None]) <= 1.01 * np.array(amax))
    assert first_invalid_segment(domain, q, 4, prove=True) is None


def test_stage_times_line():
    """train's last line: the wall time of each stage it ran, and the sum."""
    from cspace_geodesic.cli.robot_commands import stage_times

    assert stage_times({"bank": 6.2, "data": 51.4, "train": 286.0}) == (
        "time per stage: bank 6 s, data 51 s, train 286 s; 5.7 min in all")
    assert stage_times({"bank": 1.0, "data": 2.0, "train": 3.0, "refine": 54.0}).endswith(
        "refine 54 s; 1.0 min in all")
