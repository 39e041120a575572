"""The meshcat replay on a real meshcat server: ports, the scene tree, the animation, the static
HTML (decoded back into meshcat's commands)."""

import base64
import re
import socket
import urllib.request

import numpy as np
import pytest
import umsgpack
from cspace_geodesic.viz.meshcat_geometry import MeshFileObject, meshcat_object
from cspace_geodesic.viz.meshcat_server import MeshcatServer, any_free_port
from cspace_geodesic.viz.replay import ReplayConfig, add_replay, write_replay_html
from cspace_geodesic.viz.robot_geometry import collision_shapes, visual_shapes
from robot_fixtures import robot_domain

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.reference.ompl import OmplConfig, OmplPlanner

START, END = np.array([0.0, 0.0]), np.array([0.6, 0.4])


def commands(html: str) -> list[dict]:
    """meshcat's drawing commands embedded in a static HTML page."""
    blobs = re.findall(r'base64,([A-Za-z0-9+/=]+)"', html)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


def test_taken_port_moves_to_the_next_free_one_and_says_so():
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", any_free_port()))
        busy.listen(1)
        taken = busy.getsockname()[1]
        with MeshcatServer(port=taken) as server:
            assert server.moved_from == taken and server.port > taken
            assert server.web_url == f"http://127.0.0.1:{server.port}/static/"
            with urllib.request.urlopen(server.web_url, timeout=10) as page:
                assert page.status == 200 and b"MeshCat.Viewer" in page.read()
        assert not server.running
    with MeshcatServer(port=server.port) as again:  # a free port is used as asked
        assert again.moved_from is None and again.port == server.port


def test_static_replay_holds_scene_robots_ghosts_traces_and_one_animation(tmp_path):
    robot = robot_domain("planar2").robot
    path = np.linspace(START, END, 8)
    ompl = OmplPlanner(robot_domain("planar2")).plan(START, robot.goal, OmplConfig(
        planner="RRTConnect", budget=30.0, simplify=0.0, seed=0))
    assert ompl.exact
    out = tmp_path / "replay.html"
    config = ReplayConfig(speed=2.0, fps=10, hold=0.5)
    replay = write_replay_html(out, robot, path, ompl.path, robot.goal, config,
                               legend=["a <legend> line"])
    assert replay.end_effector == "tool" and replay.ompl_length == pytest.approx(ompl.length)
    longest = max(replay.neural_length, replay.ompl_length)
    assert replay.frames == int(np.ceil((longest / 2.0 + 0.5) * 10)) + 1
    html = out.read_text()
    assert "a &lt;legend&gt; line" in html  # the legend, escaped
    assert sorted(p.name for p in tmp_path.iterdir()) == ["replay.html"]  # nothing half-written
    cmds = commands(html)
    paths = {c["path"] for c in cmds if c["type"] == "set_object"}
    for expected in ("/meshcat/obstacles/box", "/meshcat/obstacles/post_left",
                     "/meshcat/robot/link1/0", "/meshcat/robot/link2/0",
                     "/meshcat/ompl_ghost/link2/0", "/meshcat/goal_ghost/link2/0",
                     "/meshcat/traces/neural", "/meshcat/traces/ompl", "/meshcat/traces/goal"):
        assert expected in paths, expected
    ghost = next(c for c in cmds if c.get("path") == "/meshcat/ompl_ghost/link2/0")
    assert ghost["object"]["materials"][0]["opacity"] < 1 and \
        ghost["object"]["materials"][0]["transparent"]
    box = next(c for c in cmds if c.get("path") == "/meshcat/obstacles/box")
    assert box["object"]["materials"][0]["color"] == 0xE68C33  # the config's colour
    (anim,) = [c for c in cmds if c["type"] == "set_animation"]
    assert anim["options"]["play"] and anim["options"]["repetitions"] > 1
    clips = {a["path"]: a["clip"] for a in anim["animations"]}
    assert {"/meshcat/robot/link1", "/meshcat/ompl_ghost/link2"} <= set(clips)
    ends = {track["keys"][-1]["time"] for clip in clips.values() for track in clip["tracks"]}
    assert ends == {replay.frames - 1}  # every track ends together: the loop stays in step
    tool = robot.kinematics.link_poses(path[-1:], ["link2"])[0, 0]
    last = clips["/meshcat/robot/link2"]["tracks"][0]["keys"][-1]["value"]
    np.testing.assert_allclose(last, tool[:3, 3], atol=1e-9)  # position track, FK at the end


def test_without_robots_keeps_obstacles_and_traces(tmp_path):
    robot = robot_domain("planar2").robot
    out = tmp_path / "scene.html"
    write_replay_html(out, robot, np.linspace(START, END, 4), goal=robot.goal,
                      draw_robots=False)
    paths = {c["path"] for c in commands(out.read_text()) if c["type"] == "set_object"}
    assert "/meshcat/obstacles/box" in paths and "/meshcat/traces/neural" in paths
    assert not any(p.startswith(("/meshcat/robot", "/meshcat/goal_ghost")) for p in paths)


def test_panda_keeps_its_dae_materials_and_ghosts_are_translucent_stl():
    model = robot_domain("panda").robot.model
    link1 = next(s for s in visual_shapes(model) if s.link == "panda_link1")
    solid, _ = meshcat_object(link1.shape, link1.params, link1.mesh_file, link1.rgba)
    assert isinstance(solid, MeshFileObject)
    assert solid.lower()["object"]["type"] == "_meshfile_object" and \
        solid.lower()["object"]["format"] == "dae"
    col = next(s for s in collision_shapes(model) if s.link == "panda_link1")
    ghost, _ = meshcat_object(col.shape, col.params, col.mesh_file, (0.1, 0.4, 1.0, 0.35))
    lowered = ghost.lower()
    assert lowered["geometries"][0]["type"] == "_meshfile_geometry"
    assert lowered["geometries"][0]["format"] == "stl"
    assert lowered["materials"][0]["opacity"] == pytest.approx(0.35)


def test_replay_bad_input():
    robot = robot_domain("planar2").robot
    for kwargs, message in (({"speed": 0.0}, "speed must be > 0"), ({"fps": 0}, "fps"),
                            ({"geometry": "wire"}, "geometry 'wire'")):
        with pytest.raises(InputError, match=message):
            ReplayConfig(**kwargs)
    with MeshcatServer(port=None) as server:
        with pytest.raises(InputError, match="end-effector link 'hand' is not a link"):
            add_replay(server.vis, robot, np.linspace(START, END, 3), ee_link="hand")
        with pytest.raises(InputError, match="waypoints have 7 joint values"):
            add_replay(server.vis, robot, np.zeros((3, 7)))
