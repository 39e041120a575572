"""What the viewers draw for a robot: visual meshes, fall-backs with warnings, the end-effector,
obstacle colours, path checks, and the projected outlines of the workspace figure."""

import logging
from pathlib import Path

import numpy as np
import pytest
from cspace_geodesic.viz.joint_path import arc_length, at_arc_length, check_path, read_path_file
from cspace_geodesic.viz.robot_geometry import collision_shapes, end_effector_link, visual_shapes
from cspace_geodesic.viz.workspace_figure import outline_xy, shape_points
from robot_fixtures import ROBOTS_DIR, robot_domain

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.domains.hashing import domain_hash
from cspace_geodesic.robot.arm import Robot
from cspace_geodesic.robot.description import load_robot_description

PLANAR = (ROBOTS_DIR / "planar2.toml").read_text()


def planar2_with_visuals(tmp_path: Path, link1_mesh: str) -> Robot:
    """planar2 whose link1 has a visual mesh ``link1_mesh`` and whose (geometry-less) tool link
    has a visual mesh that does not exist."""
    urdf = (ROBOTS_DIR / "planar2.urdf").read_text()
    urdf = urdf.replace('<link name="link1">', f'<link name="link1"><visual><geometry><mesh '
                        f'filename="{link1_mesh}"/></geometry></visual>')
    urdf = urdf.replace('<link name="tool"/>', '<link name="tool"><visual><geometry><mesh '
                        'filename="gone/tip.stl"/></geometry></visual></link>')
    (tmp_path / "arm.urdf").write_text(urdf)
    (tmp_path / "arm.toml").write_text(PLANAR.replace('urdf = "planar2.urdf"',
                                                      'urdf = "arm.urdf"'))
    return Robot.from_toml(tmp_path / "arm.toml")


def test_panda_draws_its_dae_meshes_and_ur5_too():
    for name, n_links in (("panda", 11), ("ur5", 7)):
        robot = robot_domain(name).robot
        shapes = [s for s in visual_shapes(robot.model) if s.source == "visual"]
        assert len({s.link for s in shapes}) == n_links
        assert all(s.shape == "mesh" and s.mesh_file.suffix == ".dae" and s.mesh_file.is_file()
                   for s in shapes)
    # the UR5's ee_link has a collision box and no visual: it is drawn with the box
    ur5 = {s.link: s for s in visual_shapes(robot_domain("ur5").robot.model)}
    assert ur5["ee_link"].source == "collision" and ur5["ee_link"].shape == "box"


def test_link_without_visual_falls_back_to_collision_quietly(caplog):
    robot = robot_domain("planar2").robot  # planar2.urdf has only <collision> elements
    with caplog.at_level(logging.WARNING):
        shapes = visual_shapes(robot.model)
    assert not caplog.records
    assert [(s.link, s.shape, s.source) for s in shapes] == [
        ("base_link", "cylinder", "collision"), ("link1", "box", "collision"),
        ("link2", "box", "collision")]


def test_missing_visual_mesh_warns_with_the_link_and_draws_collision_or_placeholder(
        tmp_path, caplog):
    robot = planar2_with_visuals(tmp_path, "meshes/link1_missing.dae")
    with caplog.at_level(logging.WARNING):
        shapes = visual_shapes(robot.model)
    messages = [r.getMessage() for r in caplog.records]
    assert any("link 'link1'" in m and "link1_missing.dae" in m and "collision geometry" in m
               for m in messages), messages
    assert any("link 'tool'" in m and "placeholder" in m for m in messages), messages
    by_link = {s.link: s for s in shapes}
    assert by_link["link1"].source == "collision" and by_link["link1"].shape == "box"
    assert by_link["tool"].source == "placeholder" and by_link["tool"].shape == "sphere"
    # the robot itself (FCL, limits) is unaffected by a missing visual mesh
    assert len(collision_shapes(robot.model)) == 3


def test_unsupported_visual_format_warns(tmp_path, caplog):
    (tmp_path / "link1.ply").write_text("ply\n")
    robot = planar2_with_visuals(tmp_path, "link1.ply")
    with caplog.at_level(logging.WARNING):
        shapes = visual_shapes(robot.model)
    assert any("link 'link1'" in r.getMessage() and ".ply" in r.getMessage()
               for r in caplog.records)
    assert {s.link: s.source for s in shapes}["link1"] == "collision"


def test_end_effector_is_the_tip_after_the_last_joint():
    for name, tip in (("panda", "panda_hand_tcp"), ("ur5", "ee_link"), ("planar2", "tool")):
        robot = robot_domain(name).robot
        assert end_effector_link(robot.model, robot.config.joints) == tip


def test_obstacle_colours_are_read_checked_and_not_hashed(tmp_path):
    cfg = load_robot_description(ROBOTS_DIR / "planar2.toml")
    assert cfg.obstacles[0].color == (0.9, 0.55, 0.2, 1.0)
    recoloured = tmp_path / "recoloured.toml"
    text = PLANAR.replace('urdf = "planar2.urdf"', f'urdf = "{ROBOTS_DIR / "planar2.urdf"}"')
    recoloured.write_text(text.replace("color = [0.9, 0.55, 0.2]", "color = [0.1, 0.2, 0.3, 0.5]"))
    other = CSpaceDomain.from_toml(recoloured)
    assert other.robot.config.obstacles[0].color == (0.1, 0.2, 0.3, 0.5)
    assert domain_hash(other) == domain_hash(robot_domain("planar2"))  # colour is cosmetic
    for bad, message in (("[0.1, 0.2]", "expected [r, g, b] or [r, g, b, a]"),
                         ("[0.1, 0.2, 1.5]", "every value must be in [0, 1]"),
                         ('"red"', "expected [r, g, b] or [r, g, b, a]")):
        recoloured.write_text(text.replace("color = [0.9, 0.55, 0.2]", f"color = {bad}"))
        with pytest.raises(InputError, match=r"obstacles\[0\] \('box'\): color") as err:
            load_robot_description(recoloured)
        assert message in str(err.value)


def test_check_path_names_what_is_wrong():
    panda = robot_domain("panda").robot
    ok = np.tile(panda.goal, (3, 1))
    assert check_path(ok, panda).shape == (3, 7)
    with pytest.raises(InputError, match=r"waypoints have 2 joint values, but robot 'panda' has "
                                         r"7 .*another robot"):
        check_path(np.zeros((5, 2)), panda, "p.npz")
    with pytest.raises(InputError, match="expected waypoints of shape"):
        check_path(np.zeros(7), panda)
    far = ok.copy()
    far[1, 3] = 1.0
    with pytest.raises(InputError, match=r"waypoint 1: joint 'panda_joint4' = 1 is outside"):
        check_path(far, panda)
    far[1, 3] = np.nan
    with pytest.raises(InputError, match="NaN"):
        check_path(far, panda)


def test_read_path_file(tmp_path):
    np.savez(tmp_path / "plan.npz", path=np.zeros((4, 2)), success=True)
    np.savez(tmp_path / "other.npz", points=np.zeros((4, 2)))
    np.save(tmp_path / "raw.npy", np.ones((3, 2)))
    (tmp_path / "junk.npz").write_text("not numpy")
    assert read_path_file(tmp_path / "plan.npz").shape == (4, 2)
    assert read_path_file(tmp_path / "raw.npy").shape == (3, 2)
    for name, message in (("other.npz", "no array named 'path'"), ("junk.npz", "not a readable"),
                          ("absent.npz", "file not found")):
        with pytest.raises(InputError, match=message):
            read_path_file(tmp_path / name)


def test_arc_length_sampling():
    path = np.array([[0.0, 0.0], [3.0, 4.0], [3.0, 6.0]])
    np.testing.assert_allclose(arc_length(path), [0, 5, 7])
    np.testing.assert_allclose(at_arc_length(path, np.array([0, 2.5, 6, 99])),
                               [[0, 0], [1.5, 2], [3, 5], [3, 6]])


def test_projected_outlines_have_the_analytic_areas():
    def area(xy):  # shoelace
        x, y = xy[:, 0], xy[:, 1]
        return 0.5 * abs(np.dot(x, np.roll(y, 1)) - np.dot(y, np.roll(x, 1)))

    turn = np.eye(4)
    c, s = np.cos(0.3), np.sin(0.3)
    turn[:2, :2] = [[c, -s], [s, c]]
    turn[:3, 3] = [1.0, 2.0, 0.5]
    assert area(outline_xy(shape_points("box", (0.4, 0.2, 0.9), turn))) == pytest.approx(0.08)
    disc = area(outline_xy(shape_points("cylinder", (0.2, 0.4), turn, segments=256)))
    assert disc == pytest.approx(np.pi * 0.04, rel=1e-3)
    ball = area(outline_xy(shape_points("sphere", (0.3,), turn, segments=256)))
    assert ball == pytest.approx(np.pi * 0.09, rel=1e-3)
    lying = np.eye(4)
    lying[:3, :3] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]  # cylinder axis along y: a rectangle
    assert area(outline_xy(shape_points("cylinder", (0.2, 0.4), lying, segments=256))) == \
        pytest.approx(0.16, rel=1e-3)
