"""``cspace-geodesic import-moveit``: a MoveIt scene and request as a robot TOML that the other
commands read, checked before anything is written."""

import shutil
import textwrap
import tomllib
from pathlib import Path

import numpy as np
import pytest
import yaml
from mbm_problems import MBM_PROBLEMS

from cspace_geodesic.cli.app import main
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.robot.arm import Robot
from cspace_geodesic.robot.description import load_robot_description

REPO = Path(__file__).resolve().parents[2]
PANDA_MBM = REPO / "robots" / "panda_mbm.toml"
PROBLEM = MBM_PROBLEMS / "box_panda"
SCENE, REQUEST = PROBLEM / "scene0001.yaml", PROBLEM / "request0001.yaml"


@pytest.fixture(autouse=True)
def _cache(tmp_path, monkeypatch):
    monkeypatch.setenv("CSPACE_GEODESIC_CACHE", str(tmp_path / "cache"))


def request_values(path: Path) -> tuple[list[float], list[float]]:
    """(start, goal) of a request, read with PyYAML alone, in the joints' order 1..7."""
    raw = yaml.safe_load(path.read_text())
    state = raw["start_state"]["joint_state"]
    start = dict(zip(state["name"], state["position"], strict=True))
    goal = {c["joint_name"]: c["position"]
            for c in raw["goal_constraints"][0]["joint_constraints"]}
    joints = [f"panda_joint{k}" for k in range(1, 8)]
    return [start[j] for j in joints], [goal[j] for j in joints]


@pytest.fixture(scope="module")
def imported(tmp_path_factory):
    """The MBM problem imported: (OUT.toml, the robot built from it)."""
    out = tmp_path_factory.mktemp("import") / "robots" / "box1.toml"
    rc = main(["import-moveit", str(SCENE), "--request", str(REQUEST), "--robot",
               str(PANDA_MBM), "--out", str(out)])
    assert rc == 0
    return out, Robot.from_toml(out)


def test_mbm_problem_becomes_a_robot_toml(imported):
    out, robot = imported
    start, goal = request_values(REQUEST)
    description = load_robot_description(out)
    assert description.name == "box1"
    assert description.goal == tuple(goal) and description.named("goal") == tuple(goal)
    assert description.named("start") == tuple(start)
    assert description.named("ready") == load_robot_description(PANDA_MBM).named("ready")
    raw = yaml.safe_load(SCENE.read_text())["world"]["collision_objects"]
    assert [o.name for o in description.obstacles] == [o["id"] for o in raw]
    assert description.fixed == (("panda_finger_joint1", 0.065),)
    assert tomllib.loads(out.read_text())["goal"] == "goal"
    np.testing.assert_array_equal(robot.goal, goal)
    assert robot.why_not_free(np.array(start)) is None
    assert CSpaceDomain.from_toml(out).dim == 7  # what train reads
    assert sorted(p.name for p in out.parent.iterdir()) == ["box1.toml"]


def test_written_robot_is_checked_by_name(imported, capsys):
    out, _ = imported
    assert main(["check", str(out), "goal"]) == 0
    assert capsys.readouterr().out.startswith("free: clearance")


def cube_object(name: str, centre, half: float = 0.05) -> dict:
    """A collision object: an inline-mesh cube (8 vertices, 12 triangles) at ``centre``."""
    v = [[sx * half, sy * half, sz * half] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
    faces = [[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
             [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]]
    return {"id": name,
            "meshes": [{"vertices": [dict(zip("xyz", p, strict=True)) for p in v],
                        "triangles": [{"vertex_indices": f} for f in faces]}],
            "mesh_poses": [{"position": [float(c) for c in centre],
                            "orientation": [0, 0, 0, 1]}]}


def scene_with(tmp_path: Path, *extra: dict) -> Path:
    raw = yaml.safe_load(SCENE.read_text())
    raw["world"]["collision_objects"] += list(extra)
    path = tmp_path / "scene.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


def test_inline_mesh_is_written_beside_out(tmp_path, capsys):
    scene = scene_with(tmp_path, cube_object("crate", [-1.5, -1.5, 1.5]))
    out = tmp_path / "out" / "with_crate.toml"
    assert main(["import-moveit", str(scene), "--request", str(REQUEST), "--robot",
                 str(PANDA_MBM), "--out", str(out), "--name", "crate_problem"]) == 0
    line = capsys.readouterr().out
    assert line.count("\n") == 1 and "8 obstacles" in line and "1 mesh file" in line, line
    stls = sorted((tmp_path / "out").glob("*.stl"))
    assert len(stls) == 1 and stls[0].name.startswith("with_crate-mesh-")
    table = tomllib.loads(out.read_text())
    assert table["name"] == "crate_problem"
    assert table["scene"]["obstacles"][-1]["file"] == stls[0].name  # relative to OUT
    moved = tmp_path / "elsewhere"
    shutil.copytree(tmp_path / "out", moved)  # self-contained: the folder moves as a whole
    crate = load_robot_description(moved / "with_crate.toml").obstacles[-1]
    assert crate.shape == "mesh" and Path(crate.mesh_file) == (moved / stls[0].name).resolve()


def hand_position(which: str) -> list[float]:
    """Where the Panda's hand is at the request's start or goal."""
    robot = Robot.from_toml(PANDA_MBM)
    q = request_values(REQUEST)[0 if which == "start" else 1]
    return robot.kinematics.link_poses(np.array([q]), ["panda_hand"])[0, 0, :3, 3].tolist()


def refused(argv: list[str], capsys, *needles: str) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: "), err
    for needle in needles:
        assert needle in err, (needle, err)
    return err


def test_colliding_goal_exits_2_and_writes_nothing(tmp_path, capsys):
    scene = scene_with(tmp_path, cube_object("blocker", hand_position("goal")))
    out = tmp_path / "out" / "blocked.toml"
    refused(["import-moveit", str(scene), "--request", str(REQUEST), "--robot", str(PANDA_MBM),
             "--out", str(out)], capsys, "goal", "is not free", "link 'panda_hand' collides "
             "with obstacle 'blocker'")
    assert not (tmp_path / "out").exists() and not list(tmp_path.rglob("*.stl"))


def test_colliding_start_names_the_start(tmp_path, capsys):
    scene = scene_with(tmp_path, cube_object("blocker", hand_position("start")))
    out = tmp_path / "out.toml"
    refused(["import-moveit", str(scene), "--request", str(REQUEST), "--robot", str(PANDA_MBM),
             "--out", str(out)], capsys, f"{REQUEST}: start [0.0, -0.785", "is not free",
            "collides with obstacle 'blocker'")
    assert not out.exists() and not list(tmp_path.rglob("*.stl"))


def test_goal_out_of_limits_is_refused(tmp_path, capsys):
    text = REQUEST.read_text().replace("position: -0.8667848896139277", "position: 0.5")
    assert text != REQUEST.read_text()
    request = tmp_path / "request.yaml"
    request.write_text(text)
    refused(["import-moveit", str(SCENE), "--request", str(request), "--robot", str(PANDA_MBM),
             "--out", str(tmp_path / "out.toml")], capsys, "goal", "panda_joint4",
            "outside its limits")
    assert not (tmp_path / "out.toml").exists()


def test_without_a_request_the_robot_keeps_its_goal(tmp_path, capsys):
    out = tmp_path / "scene_only.toml"
    assert main(["import-moveit", str(SCENE), "--robot", str(PANDA_MBM), "--out", str(out)]) == 0
    assert "goal 'ready'" in capsys.readouterr().out
    table = tomllib.loads(out.read_text())
    assert table["goal"] == "ready" and "start" not in table["configurations"]
    assert len(load_robot_description(out).obstacles) == 7


def test_relative_references_are_rewritten_from_outs_folder(tmp_path, capsys):
    base = tmp_path / "a" / "arm.toml"
    base.parent.mkdir()
    shutil.copy(REPO / "robots" / "planar2.urdf", base.parent)
    base.write_text('name = "arm"\nurdf = "planar2.urdf"\njoints = ["joint1", "joint2"]\n'
                    'goal = [2.4, -0.6]\n')
    scene = tmp_path / "posts.yaml"
    scene.write_text(textwrap.dedent("""\
        world:
          collision_objects:
            - id: post
              primitives: [{type: cylinder, dimensions: [0.4, 0.2]}]
              primitive_poses: [{position: [-1, -1, 0], orientation: [0, 0, 0, 1]}]
        """))
    request = tmp_path / "req.yaml"
    request.write_text(textwrap.dedent("""\
        start_state: {joint_state: {name: [joint2, joint1], position: [2.0, -1.5]}}
        goal_constraints:
          - joint_constraints: [{joint_name: joint1, position: 2.4},
                                {joint_name: joint2, position: -0.6}]
        """))
    out = tmp_path / "b" / "c" / "arm_posts.toml"
    assert main(["import-moveit", str(scene), "--request", str(request), "--robot", str(base),
                 "--out", str(out)]) == 0
    table = tomllib.loads(out.read_text())
    assert table["urdf"] == "../../a/planar2.urdf"
    robot = Robot.from_toml(out)
    assert robot.config.named("start") == (-1.5, 2.0) and robot.config.obstacles[0].name == "post"


@pytest.mark.parametrize("case", ["robot with a scene", "bad out", "unknown joint",
                                  "missing scene"])
def test_bad_input_exits_2_and_writes_nothing(tmp_path, capsys, case):
    out = tmp_path / "out" / "x.toml"
    argv = ["import-moveit", str(SCENE), "--request", str(REQUEST), "--robot", str(PANDA_MBM),
            "--out", str(out)]
    needles = {"robot with a scene": ["panda.toml", "has a scene of its own"],
               "bad out": ["--out", ".toml"],
               "unknown joint": ["joint 'elbow' is not a joint of"],
               "missing scene": ["nope.yaml", "file not found"]}[case]
    if case == "robot with a scene":
        argv[5] = str(REPO / "robots" / "panda.toml")
    elif case == "bad out":
        argv[-1] = str(tmp_path / "out" / "x.yaml")
    elif case == "unknown joint":  # only the URDF knows panda_finger_joint2 but not 'elbow'
        request = tmp_path / "request.yaml"
        request.write_text(REQUEST.read_text().replace("panda_finger_joint2]", "elbow]"))
        argv[3] = str(request)
    else:
        argv[1] = str(tmp_path / "nope.yaml")
    refused(argv, capsys, *needles)
    assert not (tmp_path / "out").exists()
