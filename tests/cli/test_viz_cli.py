"""``cspace-geodesic view``: static HTML, figures, path files, live mode (a real server, Ctrl-C),
and bad input (exit status 2, nothing written)."""

import os
import selectors
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from cspace_geodesic.viz.meshcat_server import any_free_port
from PIL import Image
from viz_fixtures import panda_dir, planar2_dir, polygon_dir

from cspace_geodesic.cli.app import main

REPO = Path(__file__).resolve().parents[2]


def fails(argv, capsys, message):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1, err


def test_planar2_html_and_figure_with_ompl(tmp_path, capsys):
    html, png = tmp_path / "replay.html", tmp_path / "field.png"
    rc = main(["view", str(planar2_dir()), "--start", "straight_right", "--compare-ompl",
               "--html", str(html), "--figure", str(png)])
    out = capsys.readouterr().out
    assert rc == 0, out
    assert "planar2: neural descent from [0.0, 0.0]" in out
    assert "OMPL RRTConnect (5 s budget): exact path" in out
    assert f"-> {html}" in out and "opens offline" in out and f"figure -> {png}" in out
    page = html.read_text()
    assert "cspace-geodesic-legend" in page and "translucent blue ghost" in page
    with Image.open(png) as im:
        assert im.width > 2.5 * im.height  # three panels: field, error, workspace
    assert sorted(p.name for p in tmp_path.iterdir()) == ["field.png", "replay.html"]


def test_a_plan_file_replays_and_a_failed_descent_is_shown_as_such(tmp_path, capsys):
    plan = tmp_path / "p.npz"
    main(["plan", str(planar2_dir()), "--start", "folded_down", "--out", str(plan)])
    capsys.readouterr()
    html = tmp_path / "r.html"
    assert main(["view", str(planar2_dir()), "--path", str(plan), "--html", str(html)]) == 0
    out = capsys.readouterr().out
    with np.load(plan) as z:
        assert f"path from p.npz: {len(z['path'])} waypoints" in out
    assert html.stat().st_size > 100_000
    # an untrained Panda field: the descent fails, the replay says what it shows
    html = tmp_path / "panda.html"
    assert main(["view", str(panda_dir()), "--start", "ready", "--geometry", "collision",
                 "--html", str(html)]) == 0
    out = capsys.readouterr().out
    if "failed" in out:  # what the initial weights give (a straight descent into the shelf)
        assert "showing the certified prefix" in out and "the goal is the green ghost" in out
        assert "showing the certified prefix" in html.read_text()
    else:
        assert "reached the goal" in out


def test_polygon_field_figure(tmp_path, capsys):
    png = tmp_path / "f.png"
    assert main(["view", str(polygon_dir()), "--start", "0.5,-0.5", "--compare-ompl",
                 "--figure", str(png)]) == 0
    out = capsys.readouterr().out
    assert "non_convex: neural descent from [0.5, -0.5]" in out and "OMPL" in out
    with Image.open(png) as im:
        assert 1.5 * im.height < im.width < 2.5 * im.height  # field and error panels


@pytest.mark.parametrize("extra, message", [
    (["--start", "0.5,-0.5"], "has no robot to replay in meshcat; use --figure"),
    (["--start", "0.5,-0.5", "--html", "x.html"], "use --figure"),
    (["--start", "0.5,-0.5", "--html", "x.html", "--figure", "f.png"], "no robot to replay"),
    (["--start", "0.5", "--figure", "f.png"], "--start: expected 2 numbers, got 1"),
    (["--start", "0,0.8", "--figure", "f.png"], "is not free"),
])
def test_polygon_bad_input(tmp_path, capsys, extra, message):
    extra = [str(tmp_path / e) if e.endswith((".png", ".html")) else e for e in extra]
    fails(["view", str(polygon_dir()), *extra], capsys, message)
    assert not list(tmp_path.iterdir())


def test_path_file_for_another_robot_is_refused(tmp_path, capsys):
    path = tmp_path / "planar2_path.npz"
    np.savez(path, path=np.zeros((5, 2)))
    fails(["view", str(panda_dir()), "--path", str(path), "--html", str(tmp_path / "x.html")],
          capsys, "waypoints have 2 joint values, but robot 'panda' has 7")
    assert not (tmp_path / "x.html").exists()


@pytest.mark.parametrize("extra, message", [
    (["--trajectory", "t.json", "--html", "x.html"], "t.json: not a readable trajectory JSON"),
    (["--trajectory", "t.json", "--speed", "2", "--html", "x.html"],
     "--speed: a --trajectory replays at real time"),
    (["--start", "ready", "--port", "0"], "--port: expected a port in 1..65535, got 0"),
    (["--start", "ready", "--speed", "-1", "--html", "x.html"], "replay speed must be > 0"),
    (["--start", "ready", "--geometry", "wire", "--html", "x.html"], "geometry 'wire'"),
    (["--start", "0,0,0", "--html", "x.html"], "--start: expected 7 values"),
    (["--start", "sideways", "--html", "x.html"], "no configuration named 'sideways'"),
    (["--path", "p.npz", "--hybrid", "--html", "x.html"], "--hybrid plans from --start"),
    (["--start", "ready", "--ee-link", "nose", "--html", "x.html"],
     "end-effector link 'nose' is not a link of 'panda'"),
])
def test_robot_bad_input_writes_nothing(tmp_path, capsys, extra, message):
    np.savez(tmp_path / "p.npz", path=np.zeros((2, 7)))
    before = {p.name for p in tmp_path.iterdir()}
    extra = [str(tmp_path / e) if e.endswith((".png", ".html", ".npz", ".json")) else e
             for e in extra]
    fails(["view", str(panda_dir()), *extra], capsys, message)
    assert {p.name for p in tmp_path.iterdir()} == before


def read_until(proc: subprocess.Popen, marker: str, timeout: float = 90.0) -> str:
    """stdout of ``proc`` up to the line containing ``marker``."""
    fd = proc.stdout.fileno()
    sel = selectors.DefaultSelector()
    sel.register(fd, selectors.EVENT_READ)
    text, deadline = "", time.monotonic() + timeout
    while marker not in text:
        assert sel.select(timeout=max(0.0, deadline - time.monotonic())), text
        chunk = os.read(fd, 4096).decode()
        assert chunk, f"process exited ({proc.poll()}): {text}"
        text += chunk
    sel.close()
    return text


def test_live_mode_serves_on_the_next_free_port_until_ctrl_c():
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", any_free_port()))
        busy.listen(1)
        taken = busy.getsockname()[1]
        proc = subprocess.Popen(
            [sys.executable, "-m", "cspace_geodesic.cli", "view", str(planar2_dir()), "--start",
             "straight_right", "--port", str(taken)], cwd=REPO, stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT, env={**os.environ, "OMP_NUM_THREADS": "1"})
        try:
            text = read_until(proc, "(Ctrl-C to stop)")
            assert f"port {taken} is in use; serving on port " in text, text
            url = text.split("serving the replay at ")[1].split()[0]
            assert url.startswith("http://127.0.0.1:") and f":{taken}/" not in url
            with urllib.request.urlopen(url, timeout=10) as page:
                assert b"MeshCat.Viewer" in page.read()
            proc.send_signal(signal.SIGINT)
            rest, _ = proc.communicate(timeout=30)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    assert proc.returncode == 0 and "stopped" in rest.decode()
    with pytest.raises(OSError):
        urllib.request.urlopen(url, timeout=2)  # the server went with it


@pytest.mark.parametrize("extra, message", [
    (["--ompl-planner", "RRTstar"], "--ompl-planner: only --compare-ompl plans with OMPL"),
    (["--ompl-budget", "1"], "--ompl-budget: only --compare-ompl plans with OMPL"),
    (["--port", "7001"], "--port: only the live meshcat server"),
    (["--seed", "3"], "--seed: only --compare-ompl and --figure draw random numbers"),
])
def test_robot_flags_that_would_do_nothing_are_refused(tmp_path, capsys, extra, message):
    html = tmp_path / "x.html"
    fails(["view", str(panda_dir()), "--start", "ready", "--html", str(html), *extra], capsys,
          message)
    assert not html.exists()


@pytest.mark.parametrize("extra, message", [
    (["--speed", "2"], "--speed: only a meshcat replay"),
    (["--geometry", "collision"], "--geometry: only a meshcat replay"),
    (["--ee-link", "link2"], "--ee-link: only a meshcat replay"),
    (["--port", "7001"], "--port: only the live meshcat server"),
])
def test_figure_only_flags_that_would_do_nothing_are_refused(tmp_path, capsys, extra, message):
    for directory in (planar2_dir(), polygon_dir()):
        png = tmp_path / "f.png"
        start = "straight_right" if directory == planar2_dir() else "0.5,-0.5"
        fails(["view", str(directory), "--start", start, "--figure", str(png), *extra], capsys,
              message)
        assert not png.exists()


def test_a_trajectory_replays_at_real_time_and_an_arm_gets_its_figure(tmp_path, capsys):
    """``plan --trajectory`` then ``view --trajectory``: the replay lasts the trajectory's
    duration (plus the hold at the end), with OMPL's trajectory under the same limits; the
    file is refused on another robot. ``view --figure`` on the 7-joint Panda draws positions,
    velocities and end-effector traces of the neural and the OMPL trajectory."""
    import json

    traj = tmp_path / "t.json"
    assert main(["plan", str(planar2_dir()), "--start", "2.3,-0.5", "--trajectory",
                 str(traj), "--out", str(tmp_path / "p.npz")]) == 0
    duration = json.loads(traj.read_text())["duration"]
    capsys.readouterr()
    html = tmp_path / "r.html"
    assert main(["view", str(planar2_dir()), "--trajectory", str(traj), "--compare-ompl",
                 "--html", str(html)]) == 0
    out = capsys.readouterr().out
    assert "trajectory from t.json" in out and "at real time" in out, out
    assert "OMPL trajectory (" in out, out
    seconds = float(out.split("replay: ")[1].split(" s ")[0])
    ompl = float(out.split("OMPL trajectory (")[1].split("): ")[1].split(" s")[0])
    # hold 1 s; printed to 0.1 s, frames at 1/30 s
    assert seconds == pytest.approx(max(duration, ompl) + 1.0, abs=0.09)
    fails(["view", str(panda_dir()), "--trajectory", str(traj), "--html",
           str(tmp_path / "x.html")], capsys, "are not this robot's joints")
    png = tmp_path / "arm.png"
    assert main(["view", str(panda_dir()), "--start", "ready", "--compare-ompl", "--figure",
                 str(png), "--ee-link", "panda_hand"]) == 0
    out = capsys.readouterr().out
    assert "neural trajectory (" in out and "OMPL trajectory (" in out, out
    with Image.open(png) as im:
        assert im.width > 2.5 * im.height  # positions, velocities, traces


def test_a_one_joint_arm_gets_the_trajectory_figure(tmp_path, capsys):
    """A robot with neither 2 joints nor more (one: planar2's first joint, the second held)
    gets the trajectory figure too, not a crash."""
    import torch
    from viz_fixtures import TINY

    from cspace_geodesic.domains.cspace import CSpaceDomain
    from cspace_geodesic.domains.hashing import domain_hash
    from cspace_geodesic.field.field import Field
    from cspace_geodesic.field.model import GeodesicModel

    toml = tmp_path / "one.toml"
    toml.write_text(f'name = "one"\nurdf = "{REPO / "robots" / "planar2.urdf"}"\n'
                    'joints = ["joint1"]\ngoal = [1.0]\n[fixed]\njoint2 = 0.5\n'
                    '[limits]\nacceleration = [2.0]\n')
    domain = CSpaceDomain.from_toml(toml)
    torch.manual_seed(0)
    out = tmp_path / "field"
    Field(GeodesicModel(domain.bounds, 16, 2), domain, domain.robot.goal, TINY).save(
        out, extra={"robot_hash": domain_hash(domain)})
    png = tmp_path / "one.png"
    assert main(["view", str(out), "--start", "-1.0", "--figure", str(png)]) == 0, \
        capsys.readouterr()
    assert "neural trajectory (" in capsys.readouterr().out
    with Image.open(png) as im:
        assert im.width > 2.5 * im.height
