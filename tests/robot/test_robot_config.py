from pathlib import Path

import numpy as np
import pytest
from robot_fixtures import ROBOTS_DIR, robot_domain

from cspace_geodesic.cli.app import main
from cspace_geodesic.core.errors import InputError
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.robot.description import load_robot_description
from cspace_geodesic.samples.bank import load_or_create_bank

PLANAR = (ROBOTS_DIR / "planar2.toml").read_text()
URDF = str(ROBOTS_DIR / "planar2.urdf")


def write_config(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "robot.toml"
    path.write_text(text.replace('urdf = "planar2.urdf"', f'urdf = "{URDF}"'))
    return path


def test_shipped_configs_load_with_free_goals():
    for name in ("planar2", "panda", "ur5"):
        cfg = load_robot_description(ROBOTS_DIR / f"{name}.toml")
        dom = robot_domain(name)
        assert dom.contains(dom.robot.goal[None])[0]
        assert len(cfg.configurations) >= 2 and cfg.name == name
    panda = robot_domain("panda").robot
    assert panda.dof == 7 and panda.fixed["panda_finger_joint2"] == 0.02  # mimic followed
    assert len(robot_domain("panda").robot.config.obstacles) == 7


BAD = [
    (lambda t: t.replace(f'urdf = "{URDF}"', 'urdf = "missing.urdf"'), "urdf: file not found"),
    (lambda t: t.replace(f'urdf = "{URDF}"', 'urdf = "example-robot-data:nope/robot.urdf"'),
     "not a file of example-robot-data"),
    (lambda t: t.replace('"joint2"]', '"joint3"]'), "unknown joint 'joint3'"),
    (lambda t: t.replace("reach_left = [2.4, -0.6]", "reach_left = [0.45, 0.2]"),
     "collides with obstacle 'box'"),
    (lambda t: t.replace("reach_left = [2.4, -0.6]", "reach_left = [2.4, 2.9]"),
     "outside its limits"),
    (lambda t: t.replace("size = [0.4, 0.4, 0.4]", "size = [0.4, -0.4, 0.4]"),
     "must be > 0"),
    (lambda t: t.replace("radius = 0.2\n", "radius = -0.2\n"), "must be > 0"),
    (lambda t: t + "\n[configurations\n", "not valid TOML"),
    (lambda t: t.replace("reach_left = [2.4, -0.6]", "reach_left = [2.4]"),
     "expected a list of 2 numbers"),
    (lambda t: t.replace('goal = "reach_left"', 'goal = [1.0, 2.0, 3.0]'),
     "expected a list of 2 numbers"),
    (lambda t: t.replace('goal = "reach_left"', 'goal = "nowhere"'), "not a named configuration"),
    (lambda t: t.replace('type = "box"', 'type = "cone"'), "expected one of"),
    (lambda t: t.replace('goal = "reach_left"\n', 'goal = "reach_left"\ncolour = 3\n'),
     "unknown field(s) ['colour']"),
]


@pytest.mark.parametrize("edit, message", BAD)
def test_bad_config_is_a_clear_error(tmp_path, edit, message):
    path = write_config(tmp_path, edit(PLANAR.replace('urdf = "planar2.urdf"', f'urdf = "{URDF}"')))
    with pytest.raises(InputError) as info:
        CSpaceDomain.from_toml(path)
    assert message in str(info.value), str(info.value)


def test_missing_mesh_in_urdf_and_scene(tmp_path):
    urdf = (ROBOTS_DIR / "planar2.urdf").read_text().replace(
        '<box size="0.8 0.08 0.08"/>', '<mesh filename="meshes/gone.stl"/>')
    (tmp_path / "arm.urdf").write_text(urdf)
    path = write_config(tmp_path, PLANAR.replace('urdf = "planar2.urdf"', 'urdf = "arm.urdf"'))
    with pytest.raises(InputError, match="mesh file not found"):
        CSpaceDomain.from_toml(path)
    scene = PLANAR + '\n[[scene.obstacles]]\nname = "rock"\ntype = "mesh"\nfile = "rock.stl"\n'
    with pytest.raises(InputError, match="mesh file not found"):
        CSpaceDomain.from_toml(write_config(tmp_path, scene))


def test_scene_file_and_mesh_obstacle(tmp_path):
    import trimesh

    trimesh.creation.box((0.2, 0.2, 0.4)).export(tmp_path / "block.stl")
    (tmp_path / "scene.toml").write_text(
        '[[obstacles]]\nname = "block"\ntype = "mesh"\nfile = "block.stl"\nscale = 2.0\n'
        'position = [0.0, 1.5, 0.0]\nquaternion = [0.0, 0.0, 0.0, 1.0]\n')
    text = PLANAR.split("[[scene.obstacles]]")[0] + '[scene]\nfile = "scene.toml"\n'
    dom = CSpaceDomain.from_toml(write_config(tmp_path, text))
    assert [o.name for o in dom.robot.config.obstacles] == ["block"]
    assert not dom.contains(np.array([[np.pi / 2, 0.0]]))[0]  # arm straight up hits it
    assert dom.contains(np.array([[0.0, 0.0]]))[0]


def test_sample_bank_cache_hit_and_invalidation(tmp_path):
    path = write_config(tmp_path, PLANAR)
    dom = CSpaceDomain.from_toml(path)
    cache = tmp_path / "cache"
    first = load_or_create_bank(dom, 50, 30, seed=1, cache_dir=cache, progress=False)
    assert not first.from_cache and first.path.is_file()
    assert first.free.shape == (50, 2) and first.normals.shape == (30, 2)
    again = load_or_create_bank(dom, 50, 30, seed=1, cache_dir=cache, progress=False)
    assert again.from_cache and again.path == first.path
    np.testing.assert_array_equal(again.boundary, first.boundary)
    other_seed = load_or_create_bank(dom, 50, 30, seed=2, cache_dir=cache, progress=False)
    assert other_seed.path != first.path
    path.write_text(path.read_text().replace("position = [1.1, 0.9, 0.0]",
                                             "position = [1.2, 0.9, 0.0]"))
    moved = load_or_create_bank(CSpaceDomain.from_toml(path), 50, 30, seed=1, cache_dir=cache,
                                progress=False)
    assert not moved.from_cache and moved.path != first.path
    assert len(list(cache.glob("*.npz"))) == 3 and not list(cache.glob(".*"))


def test_cli_sample_and_check(tmp_path, capsys):
    robot = str(ROBOTS_DIR / "planar2.toml")
    cache = tmp_path / "cache"
    assert main(["sample", robot, "--free", "40", "--boundary", "20", "--cache-dir", str(cache),
                 "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "40 free samples" in out and "20 boundary samples" in out and str(cache) in out
    assert main(["sample", robot, "--free", "40", "--boundary", "20", "--cache-dir",
                 str(cache), "--quiet"]) == 0
    assert "loaded from the cache" in capsys.readouterr().out
    assert main(["check", robot, "-0.5,0.3"]) == 0
    assert "free: clearance" in capsys.readouterr().out
    assert main(["check", robot, "0.45,0.2"]) == 1
    assert "link 'link2' collides with obstacle 'box'" in capsys.readouterr().out
    assert main(["check", robot, "folded_down"]) == 0
    assert main(["check", robot, "-0.5,0.3,1"]) == 2
    assert "expected 2 values" in capsys.readouterr().err


def test_cli_bad_input_writes_nothing(tmp_path, capsys):
    cache = tmp_path / "cache"
    bad = write_config(tmp_path, PLANAR.replace("radius = 0.2\n", "radius = -0.2\n"))
    assert main(["sample", str(bad), "--cache-dir", str(cache), "--quiet"]) == 2
    assert "must be > 0" in capsys.readouterr().err
    assert main(["sample", str(ROBOTS_DIR / "planar2.toml"), "--free", "-3", "--cache-dir",
                 str(cache)]) == 2
    assert "--free" in capsys.readouterr().err
    assert not cache.exists()


def test_a_mimic_of_an_active_joint_is_refused(tmp_path):
    """FK holds a <mimic> joint still while the motion bound moves it with its source: a robot
    whose mimic follows an active joint is refused; one following a held joint is built."""
    urdf = (ROBOTS_DIR / "planar2.urdf").read_text().replace(
        '  <link name="tool"/>',
        '  <link name="tool"/>\n  <joint name="finger" type="revolute">\n'
        '    <parent link="tool"/><child link="finger_link"/>\n'
        '    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>\n'
        '    <limit lower="-1" upper="1" effort="1" velocity="1"/>\n'
        '    <mimic joint="joint2" multiplier="0.5" offset="0"/>\n  </joint>\n'
        '  <link name="finger_link"><collision><origin xyz="0.1 0 0" rpy="0 0 0"/>\n'
        '    <geometry><box size="0.2 0.04 0.04"/></geometry></collision></link>')
    (tmp_path / "planar2.urdf").write_text(urdf)
    text = (ROBOTS_DIR / "planar2.toml").read_text()
    (tmp_path / "active.toml").write_text(text)
    with pytest.raises(InputError, match=r"\['finger'\].*mimic an active joint"):
        CSpaceDomain.from_toml(tmp_path / "active.toml")
    held = text.replace('joints = ["joint1", "joint2"]', 'joints = ["joint1"]').replace(
        "[configurations]", "[fixed]\njoint2 = 0.0\n\n[configurations]").replace(
        "reach_left = [2.4, -0.6]", "reach_left = [2.4]").replace(
        "straight_right = [0.0, 0.0]", "straight_right = [0.0]").replace(
        "folded_down = [-1.5, 2.0]", "folded_down = [-1.5]").replace(
        "acceleration = [2.0, 2.0]", "acceleration = [2.0]")
    (tmp_path / "held.toml").write_text(held)
    assert CSpaceDomain.from_toml(tmp_path / "held.toml").dim == 1
