"""A robot field survives being moved: trained in one checkout, it loads and plans from a copy
(the first one gone), from its folder alone with --robot, through a symlinked
example-robot-data; a new named configuration in the TOML changes nothing; a changed URDF or
mesh byte is refused (issue 17, part 1)."""

import json
import shutil

import numpy as np
import pytest
import trimesh
from robot_fixtures import CACHE_DIR, ROBOTS_DIR

from cspace_geodesic.cli.app import main
from cspace_geodesic.core.errors import InputError
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.domains.hashing import domain_hash
from cspace_geodesic.field.config import TrainConfig
from cspace_geodesic.field.field import Field
from cspace_geodesic.field.model import GeodesicModel
from cspace_geodesic.robot import resources
from cspace_geodesic.training.robot import load_robot_field

TRAIN = ["--paths", "2", "--path-planner", "RRTConnect", "--path-budget", "5",
         "--first-solution", "--free", "1000", "--boundary", "500", "--max-iterations", "20",
         "--seed", "0", "--cache-dir", str(CACHE_DIR), "--quiet"]


def checkout(root):
    """A minimal checkout: robots/planar2.toml and its URDF."""
    (root / "robots").mkdir(parents=True)
    for name in ("planar2.toml", "planar2.urdf"):
        shutil.copy(ROBOTS_DIR / name, root / "robots" / name)
    return root


@pytest.fixture(scope="module")
def moved(tmp_path_factory):
    """A field trained in checkout A (runs/planar2), A copied to B, A removed: B's field."""
    a = checkout(tmp_path_factory.mktemp("checkout-a"))
    assert main(["train", str(a / "robots" / "planar2.toml"), *TRAIN, "--out",
                 str(a / "runs" / "planar2")]) == 0
    b = tmp_path_factory.mktemp("checkout-b") / "copy"
    shutil.copytree(a, b)
    shutil.rmtree(a)
    return b


def test_model_json_refers_to_files_as_the_config_did(moved):
    meta = json.loads((moved / "runs" / "planar2" / "model.json").read_text())["domain"]
    assert meta["config"]["urdf"] == "planar2.urdf"  # as in the TOML, not an absolute path
    assert meta["config_dir"] == "../../robots" and meta["config_file"] == "planar2.toml"


def test_a_copied_checkout_loads_and_plans(moved, tmp_path, capsys):
    field = load_robot_field(moved / "runs" / "planar2")
    assert str(field.domain.robot.config.urdf).startswith(str(moved))
    assert field.domain.config_path == str(moved / "robots" / "planar2.toml")
    out = tmp_path / "p.npz"
    assert main(["plan", str(moved / "runs" / "planar2"), "--start", "2.3,-0.5", "--out",
                 str(out)]) == 0
    with np.load(out) as z:
        assert bool(z["success"])
    np.save(tmp_path / "q.npy", np.array([[2.3, -0.5]]))
    assert main(["query", str(moved / "runs" / "planar2"), str(tmp_path / "q.npy")]) == 0


def test_the_field_folder_alone_loads_with_its_robot(moved, tmp_path):
    alone = tmp_path / "alone"
    shutil.copytree(moved / "runs" / "planar2", alone)
    with pytest.raises(InputError, match="--robot ROBOT.toml"):
        load_robot_field(alone)
    field = load_robot_field(alone, robot=moved / "robots" / "planar2.toml")
    np.testing.assert_allclose(field.goal, [2.4, -0.6])


def test_a_new_named_configuration_keeps_the_field(moved, tmp_path, capsys):
    toml = moved / "robots" / "planar2.toml"
    original = toml.read_text()
    try:
        toml.write_text(original.replace("[configurations]",
                                         "[configurations]\nnear_goal = [2.3, -0.5]"))
        out = tmp_path / "p.npz"
        assert main(["plan", str(moved / "runs" / "planar2"), "--robot", str(toml), "--start",
                     "near_goal", "--out", str(out)]) == 0
    finally:
        toml.write_text(original)


def test_a_changed_urdf_byte_is_refused(moved, tmp_path, capsys):
    copy = tmp_path / "c"
    shutil.copytree(moved, copy)
    urdf = copy / "robots" / "planar2.urdf"
    urdf.write_text(urdf.read_text().replace('effort="10"', 'effort="11"', 1))
    for argv in (["plan", str(copy / "runs" / "planar2"), "--start", "2.3,-0.5", "--out",
                  str(tmp_path / "p.npz")],
                 ["query", str(copy / "runs" / "planar2"), str(ROBOTS_DIR / "nothing.npy")]):
        assert main(argv) == 2
        assert "URDF, SRDF or meshes changed" in capsys.readouterr().err
    assert not (tmp_path / "p.npz").exists()


def mesh_robot(root):
    """planar2 with a mesh obstacle from a scene file in a subfolder (scenes/rock.stl)."""
    checkout(root)
    (root / "robots" / "scenes").mkdir()
    trimesh.creation.box(extents=(0.3, 0.3, 0.4)).export(root / "robots" / "scenes" / "rock.stl")
    (root / "robots" / "scenes" / "rocks.toml").write_text(
        '[[obstacles]]\nname = "rock"\ntype = "mesh"\nfile = "rock.stl"\n'
        'position = [-0.2, 1.2, 0.0]\n')
    toml = root / "robots" / "planar2.toml"
    toml.write_text(toml.read_text().replace("[[scene.obstacles]]", '[scene]\nfile = '
                                             '"scenes/rocks.toml"\n\n[[scene.obstacles]]', 1))
    return toml


def test_a_changed_mesh_byte_is_refused(tmp_path):
    toml = mesh_robot(tmp_path / "a")
    domain = CSpaceDomain.from_toml(toml)
    field = Field(GeodesicModel(domain.bounds, 16, 1), domain, domain.robot.goal, TrainConfig())
    field.save(tmp_path / "a" / "run", extra={"robot_hash": domain_hash(domain)})
    meta = json.loads((tmp_path / "a" / "run" / "model.json").read_text())["domain"]
    assert meta["config"]["scene"]["obstacles"][0]["file"] == "scenes/rock.stl"
    shutil.copytree(tmp_path / "a", tmp_path / "b")
    shutil.rmtree(tmp_path / "a")
    assert load_robot_field(tmp_path / "b" / "run").domain.robot.config.obstacles[0].mesh_file \
        == str(tmp_path / "b" / "robots" / "scenes" / "rock.stl")
    stl = tmp_path / "b" / "robots" / "scenes" / "rock.stl"
    data = bytearray(stl.read_bytes())
    data[0] ^= 1  # the STL header: the geometry is the same, the bytes are not
    stl.write_bytes(bytes(data))
    with pytest.raises(InputError, match="URDF, SRDF or meshes changed"):
        load_robot_field(tmp_path / "b" / "run")


def test_hash_ignores_paths_names_and_goal_but_not_geometry(tmp_path):
    base = CSpaceDomain.from_toml(ROBOTS_DIR / "planar2.toml")
    text = (ROBOTS_DIR / "planar2.toml").read_text()
    variants = {
        "renamed": text.replace('name = "planar2"', 'name = "other"')
                       .replace('name = "box"', 'name = "crate"'),
        "other_goal": text.replace('goal = "reach_left"', 'goal = "folded_down"'),
        "more_poses": text.replace("[configurations]", "[configurations]\nhome = [0.1, 0.1]"),
    }
    for name, body in variants.items():
        folder = tmp_path / name
        checkout(folder)
        (folder / "robots" / "planar2.toml").write_text(body)
        assert domain_hash(CSpaceDomain.from_toml(folder / "robots" / "planar2.toml")) == \
            domain_hash(base), name
    moved_box = tmp_path / "moved_box"
    checkout(moved_box)
    (moved_box / "robots" / "planar2.toml").write_text(
        text.replace("position = [1.1, 0.9, 0.0]", "position = [1.1, 1.0, 0.0]"))
    assert domain_hash(CSpaceDomain.from_toml(moved_box / "robots" / "planar2.toml")) != \
        domain_hash(base)
    limited = tmp_path / "limited"
    checkout(limited)
    assert "[limits]\n" in text  # the shipped TOML has a [limits] table: a joint range joins it
    (limited / "robots" / "planar2.toml").write_text(
        text.replace("[limits]\n", "[limits]\njoint1 = [-3.0, 3.0]\n", 1))
    assert domain_hash(CSpaceDomain.from_toml(limited / "robots" / "planar2.toml")) != \
        domain_hash(base)


def test_example_robot_data_through_a_symlink_hashes_the_same(tmp_path, monkeypatch):
    """A symlinked venv: the same example-robot-data files under another path."""
    real = resources.example_robot_data_root()
    before = CSpaceDomain.from_toml(ROBOTS_DIR / "ur5.toml")
    meta = before.to_metadata()
    assert meta["config"]["urdf"].startswith(resources.ERD_PREFIX)
    link = tmp_path / "venv-link"
    link.symlink_to(real, target_is_directory=True)
    monkeypatch.setattr(resources, "example_robot_data_root", lambda: link)
    after = CSpaceDomain.from_toml(ROBOTS_DIR / "ur5.toml")
    assert str(after.robot.config.urdf).startswith(str(link))
    assert domain_hash(after) == domain_hash(before)
