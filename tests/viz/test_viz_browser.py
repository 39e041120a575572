"""The replay in a real browser: headless Chromium (software WebGL) opens the static HTML of a
short Panda replay offline, draws the robot, and logs no JavaScript error; the live server's
page draws a replay too. Skipped only where Chromium is not installed."""

import io

import numpy as np
import pytest
from cspace_geodesic.viz.browser import capture, find_chromium
from cspace_geodesic.viz.meshcat_server import MeshcatServer
from cspace_geodesic.viz.replay import ReplayConfig, add_replay, write_replay_html
from PIL import Image
from robot_fixtures import robot_domain

from cspace_geodesic.reference.ompl import OmplConfig, OmplPlanner

pytestmark = pytest.mark.skipif(
    find_chromium() is None,
    reason="Chromium is not installed: the set-up (`make install`) runs `apt-get install -y "
           "chromium`, which needs root and a Debian/Ubuntu package source")

DELTA = np.array([0.5, 0.25, 0.0, 0.35, 0.0, 0.2, 0.0])


def pixels(png: bytes) -> np.ndarray:
    with Image.open(io.BytesIO(png)) as im:
        return np.asarray(im.convert("RGB"), dtype=np.int16)


def test_panda_replay_html_draws_the_robot_offline_without_js_errors(tmp_path):
    domain = robot_domain("panda")
    robot = domain.robot
    start = np.array(robot.config.named("ready"))
    path = np.linspace(start, start + DELTA, 12)
    assert domain.segment_valid(path[:-1], path[1:]).all()  # a certified little path
    ompl = OmplPlanner(domain).plan(start, start - DELTA / 2, OmplConfig(
        planner="RRTConnect", budget=30.0, simplify=0.0, seed=0))
    assert ompl.exact
    legend = ["panda: a short test replay", "blue ghost: OMPL RRTConnect"]
    with_robot, without = tmp_path / "panda.html", tmp_path / "panda_scene_only.html"
    config = ReplayConfig(speed=1.0)
    write_replay_html(with_robot, robot, path, ompl.path, robot.goal, config, legend)
    write_replay_html(without, robot, path, ompl.path, robot.goal, config, legend,
                      draw_robots=False)
    shots = {}
    for page in (with_robot, without):
        shot = capture(page.as_uri(), width=800, height=600, seek=0.5)
        (tmp_path / f"{page.stem}.png").write_bytes(shot.png)
        assert shot.errors == [], (page.name, shot.errors)
        shots[page.stem] = shot
    robot_shapes = 11 + 2 * 10  # solid (visual DAE per link) + OMPL ghost + goal ghost
    assert shots["panda"].objects >= shots["panda_scene_only"].objects + robot_shapes
    a, b = pixels(shots["panda"].png), pixels(shots["panda_scene_only"].png)
    assert a.shape == b.shape == (600, 800, 3)
    changed = np.abs(a - b).max(axis=2) > 40
    assert changed.mean() > 0.02, f"only {100 * changed.mean():.2f}% of the pixels differ"
    rows, cols = np.nonzero(changed)  # the robot stands near the middle of the view
    assert 150 < cols.mean() < 650 and 100 < rows.mean() < 500


def test_live_server_page_draws_a_replay(tmp_path):
    robot = robot_domain("planar2").robot
    with MeshcatServer(port=None) as server:
        add_replay(server.vis, robot, np.linspace([0.0, 0.0], [0.6, 0.4], 6), goal=robot.goal)
        shot = capture(server.web_url, width=640, height=480)
    (tmp_path / "live.png").write_bytes(shot.png)
    assert shot.errors == [], shot.errors
    # 3 obstacles, solid robot (3 shapes), goal ghost (3), traces (2 lines + goal dot)
    assert shot.objects >= 3 + 3 + 3 + 3
