"""MoveIt scenes and requests (robot/moveit_scene.py, robot/moveit_request.py): poses composed
as MoveIt does, MoveIt's dimensions converted, meshes written once, bad input named, and the
shipped MotionBenchMaker problems (benchmarks/mbm) read."""

import math
import textwrap
from pathlib import Path

import numpy as np
import pytest
import trimesh
import yaml
from mbm_problems import MBM_PROBLEMS

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.robot.arm import Robot
from cspace_geodesic.robot.description import load_robot_description
from cspace_geodesic.robot.moveit_request import MotionRequest, load_moveit_request
from cspace_geodesic.robot.moveit_scene import load_moveit_scene

REPO = Path(__file__).resolve().parents[2]
MBM = MBM_PROBLEMS
MBM_SCENES = sorted(MBM.glob("*/scene*.yaml"))
S = math.sqrt(0.5)
C = math.sqrt(3) / 2

SCENE = """\
world:
  collision_objects:
    - id: shelf
      pose:                                     # 90 deg about z, at (1, 2, 3)
        position: [1, 2, 3]
        orientation: [0, 0, 0.7071067811865476, 0.7071067811865476]
      primitives:
        - type: box
          dimensions: [0.1, 0.2, 0.3]
        - type: cylinder
          dimensions: [0.4, 0.05]               # MoveIt: height, radius
      primitive_poses:
        - position: [0.5, 0, 0]                 # 90 deg about x
          orientation: [0.7071067811865476, 0, 0, 0.7071067811865476]
        - position: {x: 0, y: 0.2, z: -0.1}     # 60 deg about y, MoveIt's mapping form
          orientation: {x: 0, y: 0.5, z: 0, w: 0.8660254037844386}
    - id: ball
      primitives: [{type: sphere, dimensions: [0.25]}]
      primitive_poses: [{position: [0, 0, 1e-05], orientation: [0, 0, 0, 2]}]
    - id: gone
      operation: remove
"""


def write(tmp_path: Path, text: str, name: str = "scene.yaml") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


@pytest.fixture(autouse=True)
def _cache(tmp_path, monkeypatch):
    monkeypatch.setenv("CSPACE_GEODESIC_CACHE", str(tmp_path / "cache"))


def same_rotation(q, expected):
    """Equal to 1e-9 as quaternions, up to the sign (q and -q are one rotation)."""
    q, expected = np.asarray(q), np.asarray(expected)
    assert min(np.abs(q - expected).max(), np.abs(q + expected).max()) < 1e-9, (q, expected)


def test_object_pose_is_composed_in_front_of_each_primitive_pose(tmp_path):
    shelf0, shelf1, ball = load_moveit_scene(write(tmp_path, SCENE))
    assert [o.name for o in (shelf0, shelf1, ball)] == ["shelf_0", "shelf_1", "ball"]
    # by hand: Rz(90) maps (x, y, z) to (-y, x, z); qz90 * qx90 = (1/2, 1/2, 1/2, 1/2)
    np.testing.assert_allclose(shelf0.position, [1.0, 2.5, 3.0], atol=1e-9)
    same_rotation(shelf0.quaternion, [0.5, 0.5, 0.5, 0.5])
    # qz90 * qy60 = (-s/2, s/2, s c, s c) with s = sqrt(1/2), c = cos 30 deg
    np.testing.assert_allclose(shelf1.position, [0.8, 2.0, 2.9], atol=1e-9)
    same_rotation(shelf1.quaternion, [-S / 2, S / 2, S * C, S * C])
    assert (shelf0.shape, shelf0.params) == ("box", (0.1, 0.2, 0.3))
    assert (shelf1.shape, shelf1.params) == ("cylinder", (0.05, 0.4))  # (radius, length)
    # no object pose: the primitive pose as given, the quaternion normalised, 1e-05 a number
    assert (ball.shape, ball.params, ball.position) == ("sphere", (0.25,), (0.0, 0.0, 1e-05))
    same_rotation(ball.quaternion, [0, 0, 0, 1])


def hamilton(a, b):
    """a ⊗ b for quaternions (x, y, z, w)."""
    va, wa, vb, wb = np.asarray(a[:3]), a[3], np.asarray(b[:3]), b[3]
    return np.array([*(wa * vb + wb * va + np.cross(va, vb)), wa * wb - va @ vb])


def matrix(q):
    """Rotation matrix of a unit quaternion (x, y, z, w)."""
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def test_random_compositions_match_quaternion_formulas(tmp_path):
    rng = np.random.default_rng(3)
    for _ in range(5):
        qo, qp = (q / np.linalg.norm(q) for q in rng.normal(size=(2, 4)))
        po, pp = rng.normal(size=(2, 3))
        text = yaml.safe_dump({"world": {"collision_objects": [{
            "id": "o", "pose": {"position": po.tolist(), "orientation": qo.tolist()},
            "primitives": [{"type": "box", "dimensions": [1, 1, 1]}],
            "primitive_poses": [{"position": pp.tolist(), "orientation": qp.tolist()}]}]}})
        (ob,) = load_moveit_scene(write(tmp_path, text))
        np.testing.assert_allclose(ob.position, po + matrix(qo) @ pp, atol=1e-9)
        same_rotation(ob.quaternion, hamilton(qo, qp))


MESH = """\
world:
  collision_objects:
    - id: tet
      meshes:
        - vertices: [{x: 0, y: 0, z: 0}, {x: 1, y: 0, z: 0}, {x: 0, y: 1, z: 0}, {x: 0, y: 0, z: 1}]
          triangles: [{vertex_indices: [0, 2, 1]}, {vertex_indices: [0, 1, 3]},
                      {vertex_indices: [0, 3, 2]}, {vertex_indices: [1, 2, 3]}]
      mesh_poses: [{position: [0.5, 0, 0], orientation: [0, 0, 0, 1]}]
"""


def test_inline_mesh_is_one_stl_named_by_its_content(tmp_path):
    meshes = tmp_path / "meshes"
    (tet,) = load_moveit_scene(write(tmp_path, MESH), mesh_dir=meshes)
    assert tet.shape == "mesh" and tet.params == (1.0, 1.0, 1.0) and tet.position == (0.5, 0, 0)
    path = Path(tet.mesh_file)
    assert path.parent == meshes.resolve() and path.name.startswith("mesh-")
    loaded = trimesh.load(path, force="mesh")
    assert len(loaded.faces) == 4 and loaded.is_watertight
    np.testing.assert_allclose(sorted(map(tuple, loaded.vertices)),
                               [(0, 0, 0), (0, 0, 1), (0, 1, 0), (1, 0, 0)])
    # the list forms of the same mesh give the same file; another mesh another file
    lists = MESH.replace("{x: 0, y: 0, z: 0}, {x: 1, y: 0, z: 0}, {x: 0, y: 1, z: 0}, "
                         "{x: 0, y: 0, z: 1}", "[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]")
    lists = lists.replace("{vertex_indices: [0, 2, 1]}", "[0, 2, 1]")
    assert lists != MESH
    (again,) = load_moveit_scene(write(tmp_path, lists, "lists.yaml"), mesh_dir=meshes)
    assert again.mesh_file == tet.mesh_file and len(list(meshes.iterdir())) == 1
    other = MESH.replace("{x: 0, y: 0, z: 1}]", "{x: 0, y: 0, z: 2}]")
    (moved,) = load_moveit_scene(write(tmp_path, other, "other.yaml"), mesh_dir=meshes)
    assert moved.mesh_file != tet.mesh_file and len(list(meshes.iterdir())) == 2


def test_default_mesh_folder_is_in_the_cache(tmp_path):
    (tet,) = load_moveit_scene(write(tmp_path, MESH))
    assert Path(tet.mesh_file).parent == (tmp_path / "cache" / "moveit-meshes").resolve()


def test_mesh_file_reference_is_relative_to_the_yaml(tmp_path):
    (tmp_path / "m").mkdir()
    trimesh.creation.box([0.1, 0.1, 0.1]).export(tmp_path / "m" / "cube.stl")
    text = """\
    world:
      collision_objects:
        - id: cube
          meshes: [{resource: m/cube.stl}]
          mesh_poses: [{position: [0, 0, 0], orientation: [0, 0, 0, 1]}]
    """
    (cube,) = load_moveit_scene(write(tmp_path, text))
    assert cube.mesh_file == str((tmp_path / "m" / "cube.stl").resolve())
    assert cube.mesh_ref == "m/cube.stl"


def test_empty_world_has_no_obstacles(tmp_path):
    assert load_moveit_scene(write(tmp_path, "world:\n  collision_objects: []\n")) == ()


def objects(body: str) -> str:
    return "world:\n  collision_objects:\n" + textwrap.indent(textwrap.dedent(body), "    ")


BOX = "primitives: [{type: box, dimensions: [1, 1, 1]}]\n"
POSE = "primitive_poses: [{position: [0, 0, 0], orientation: [0, 0, 0, 1]}]\n"
BAD_SCENES = {
    "malformed": ("world:\n  collision_objects: [\n    - id: a\n", ["not valid YAML", "line"]),
    "no objects": ("world: {}\n", ["world.collision_objects"]),
    "not a scene": ("[1, 2]\n", ["planning scene"]),
    "unknown type": (objects("- id: a\n  primitives: [{type: cone, dimensions: [1, 1]}]\n"
                             "  " + POSE), ["collision_objects[0] ('a'): primitives[0]: type",
                                            "cone"]),
    "dimension count": (objects("- id: a\n  primitives: [{type: cylinder, dimensions: [1]}]\n"
                                "  " + POSE), ["primitives[0]: dimensions",
                                               "[height, radius]", "got 1 values"]),
    "non-positive": (objects("- id: a\n  primitives: [{type: box, dimensions: [1, 0, 1]}]\n"
                             "  " + POSE), ["primitives[0]: dimensions", "> 0"]),
    "pose count": (objects("- id: a\n  primitives: [{type: box, dimensions: [1, 1, 1]},\n"
                           "               {type: sphere, dimensions: [1]}]\n  " + POSE),
                   ["('a'): primitive_poses", "1 poses for 2 primitives"]),
    "zero quaternion": (objects("- id: a\n  " + BOX + "  primitive_poses: [{position: [0, 0, 0],"
                                " orientation: [0, 0, 0, 0]}]\n"),
                        ["primitive_poses[0].orientation", "zero"]),
    "zero object quaternion": (objects("- id: a\n  pose: {position: [0, 0, 0], orientation: "
                                       "{x: 0, y: 0, z: 0, w: 0}}\n  " + BOX + "  " + POSE),
                               ["('a'): pose.orientation", "zero"]),
    "orientation size": (objects("- id: a\n  " + BOX + "  primitive_poses: [{position: [0, 0, "
                                 "0], orientation: [0, 0, 1]}]\n"),
                         ["primitive_poses[0].orientation [x, y, z, w]", "got 3 values"]),
    "missing mesh file": (objects("- id: a\n  meshes: [{resource: nope.stl}]\n"
                                  "  mesh_poses: [{position: [0, 0, 0], orientation: [0, 0, 0, "
                                  "1]}]\n"), ["meshes[0]: resource", "not found", "nope.stl"]),
    "no triangles": (objects("- id: a\n  meshes: [{vertices: [[0, 0, 0]], triangles: []}]\n"
                             "  mesh_poses: [{position: [0, 0, 0], orientation: [0, 0, 0, 1]}]"
                             "\n"), ["meshes[0]: triangles", "no triangles"]),
    "index out of range": (objects("- id: a\n  meshes: [{vertices: [[0, 0, 0], [1, 0, 0], "
                                   "[0, 1, 0]], triangles: [[0, 1, 3]]}]\n  mesh_poses: "
                                   "[{position: [0, 0, 0], orientation: [0, 0, 0, 1]}]\n"),
                           ["meshes[0]: triangles[0]", "index 3 is out of range"]),
    "repeated names": (objects("- id: a\n  " + BOX + "  " + POSE + "- id: a\n  " + BOX + "  "
                               + POSE), ["unique", "'a'"]),
    "typo field": (objects("- id: a\n  " + BOX + "  primitive_pose: []\n"),
                   ["unknown field(s) ['primitive_pose']"]),
    "append": (objects("- id: a\n  operation: append\n  " + BOX + "  " + POSE),
               ["('a'): operation"]),
}


@pytest.mark.parametrize("case", sorted(BAD_SCENES))
def test_bad_scene_is_an_input_error_naming_the_field(tmp_path, case):
    text, needles = BAD_SCENES[case]
    path = write(tmp_path, text)
    with pytest.raises(InputError) as info:
        load_moveit_scene(path)
    message = str(info.value)
    assert message.startswith(str(path)), message
    for needle in needles:
        assert needle in message, (needle, message)


@pytest.mark.parametrize("path", MBM_SCENES, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_every_shipped_mbm_scene_reads(path):
    raw = yaml.safe_load(path.read_text())["world"]["collision_objects"]
    obstacles = load_moveit_scene(path)
    assert len(obstacles) == sum(len(o["primitives"]) for o in raw)
    assert len({o.name for o in obstacles}) == len(obstacles)
    for ob, obj in zip(obstacles, raw, strict=True):  # one primitive each, no object pose
        (prim,), (pose,) = obj["primitives"], obj["primitive_poses"]
        dims = prim["dimensions"]
        assert ob.name == obj["id"] and ob.params == (
            tuple(dims) if prim["type"] == "box" else (dims[1], dims[0]))
        np.testing.assert_allclose(ob.position, pose["position"], atol=1e-12)
        same_rotation(ob.quaternion, np.array(pose["orientation"])
                      / np.linalg.norm(pose["orientation"]))


# requests

@pytest.fixture(scope="module")
def mbm_robot():
    return load_robot_description(REPO / "robots" / "panda_mbm.toml")


MBM_REQUEST = MBM / "box_panda" / "request0001.yaml"


def test_mbm_request_start_and_goal_are_the_yaml_numbers(mbm_robot):
    raw = yaml.safe_load(MBM_REQUEST.read_text())
    state = dict(zip(raw["start_state"]["joint_state"]["name"],
                     raw["start_state"]["joint_state"]["position"], strict=True))
    goal = {c["joint_name"]: c["position"]
            for c in raw["goal_constraints"][0]["joint_constraints"]}
    request = load_moveit_request(MBM_REQUEST, mbm_robot)
    assert isinstance(request, MotionRequest) and request.source == str(MBM_REQUEST)
    assert request.start == tuple(state[j] for j in mbm_robot.joints)
    assert request.goal == tuple(goal[j] for j in mbm_robot.joints)
    assert request.goal[1] == 1.7628 and request.start[3] == -2.356  # as printed in the file


REQUEST = """\
start_state:
  joint_state:
    name: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6,
           panda_joint7, panda_finger_joint1, panda_finger_joint2]
    position: [0, -0.785, 0, -2.356, 0, 1.571, 0.785, 0.065, 0.065]
goal_constraints:
  - joint_constraints:
      - {joint_name: panda_joint1, position: 0.1}
      - {joint_name: panda_joint2, position: 0.2}
      - {joint_name: panda_joint3, position: 0.3}
      - {joint_name: panda_joint4, position: -0.4}
      - {joint_name: panda_joint5, position: 0.5}
      - {joint_name: panda_joint6, position: 0.6}
      - {joint_name: panda_joint7, position: 0.7}
"""


def test_request_joints_follow_the_robot_order(tmp_path, mbm_robot):
    shuffled = REQUEST.replace("      - {joint_name: panda_joint1, position: 0.1}\n", "") \
        + "      - {joint_name: panda_joint1, position: 0.1}\n"
    request = load_moveit_request(write(tmp_path, shuffled, "r.yaml"), mbm_robot)
    assert request.goal == (0.1, 0.2, 0.3, -0.4, 0.5, 0.6, 0.7)
    assert request.start == (0, -0.785, 0, -2.356, 0, 1.571, 0.785)


HELD = {"panda_finger_joint1": 0.065, "panda_finger_joint2": 0.065}
BAD_REQUESTS = {
    "malformed": (REQUEST.replace("position: 0.1}", "position: 0.1"), None,
                  ["not valid YAML", "line 9, column 9"]),
    "no start": (REQUEST.replace("start_state", "start"), None, ["'start_state.joint_state'"]),
    "no goal": (REQUEST.replace("goal_constraints", "goals"), None, ["'goal_constraints'"]),
    "lengths": (REQUEST.replace("0.065, 0.065]", "0.065]"), None,
                ["start_state.joint_state: 9 names but 8 positions"]),
    "missing start joint": (REQUEST.replace("panda_joint3, ", "panda_finger_joint3, "), None,
                            ["start_state.joint_state: missing joint(s) ['panda_joint3']"]),
    "missing goal joint": (REQUEST.replace("      - {joint_name: panda_joint5, position: 0.5}\n",
                                           ""), None,
                           ["goal_constraints[0].joint_constraints: missing joint(s) "
                            "['panda_joint5']"]),
    "unknown joint": (REQUEST.replace("panda_finger_joint2]", "elbow]"), HELD,
                      ["start_state.joint_state: joint 'elbow' is not a joint of"]),
    "held value": (REQUEST.replace("0.065, 0.065]", "0.04, 0.04]"), None,
                   ["joint 'panda_finger_joint1' = 0.04", "holds it at 0.065"]),
    "held mimic value": (REQUEST.replace("0.065, 0.065]", "0.065, 0.04]"), HELD,
                         ["joint 'panda_finger_joint2' = 0.04", "holds it at 0.065"]),
    "twice": (REQUEST.replace("panda_finger_joint2]", "panda_joint1]"), None,
              ["start_state.joint_state.name[8]: joint 'panda_joint1' is given twice"]),
    "not a number": (REQUEST.replace("position: 0.6}", "position: high}"), None,
                     ["goal_constraints[0].joint_constraints[5].position", "'high'"]),
    "alternative goals": (REQUEST + "  - joint_constraints: []\n", None, ["2 alternative goals"]),
}


@pytest.mark.parametrize("case", sorted(BAD_REQUESTS))
def test_bad_request_is_an_input_error_naming_the_field(tmp_path, mbm_robot, case):
    text, held, needles = BAD_REQUESTS[case]
    path = write(tmp_path, text, "r.yaml")
    with pytest.raises(InputError) as info:
        load_moveit_request(path, mbm_robot, held=held)
    message = str(info.value)
    assert message.startswith(str(path)), message
    for needle in needles:
        assert needle in message, (needle, message)


def test_joints_outside_the_description_are_left_to_the_urdf_check(tmp_path, mbm_robot):
    path = write(tmp_path, REQUEST.replace("panda_finger_joint2]", "elbow]"), "r.yaml")
    assert load_moveit_request(path, mbm_robot).goal[0] == 0.1  # no URDF: cannot tell
    load_moveit_request(write(tmp_path, REQUEST, "ok.yaml"), mbm_robot, held=HELD)


# [scene] file = "x.yaml" in a robot TOML

def test_robot_toml_reads_a_moveit_scene_file(tmp_path):
    (tmp_path / "scenes").mkdir()
    write(tmp_path, """\
    world:
      collision_objects:
        - id: post
          primitives: [{type: cylinder, dimensions: [0.4, 0.2]}]
          primitive_poses: [{position: [-1, -1, 0], orientation: [0, 0, 0, 1]}]
    """, "scenes/posts.yml")
    (tmp_path / "arm.toml").write_text(textwrap.dedent(f"""\
        name = "planar2_moveit"
        urdf = "{REPO / 'robots' / 'planar2.urdf'}"
        joints = ["joint1", "joint2"]
        goal = [2.4, -0.6]

        [scene]
        file = "scenes/posts.yml"

        [[scene.obstacles]]
        name = "box"
        type = "box"
        size = [0.4, 0.4, 0.4]
        position = [1.1, 0.9, 0.0]
        """))
    description = load_robot_description(tmp_path / "arm.toml")
    post, box = description.obstacles
    assert (post.name, post.shape, post.params, post.position) == (
        "post", "cylinder", (0.2, 0.4), (-1.0, -1.0, 0.0))
    assert box.name == "box"
    robot = Robot(description)
    assert robot.why_not_free(np.array([-2.35, 0.0])) is not None  # the arm through the post
    assert robot.why_not_free(np.array([2.4, -0.6])) is None


def test_the_21_mbm_problems_ship_with_the_repository():
    """Problems 1, 3 and 4 of each of the seven scenarios, scene beside request (issue 39: a
    clone runs every MBM test; an empty folder would leave the parametrised test above with no
    cases and pass)."""
    scenarios = sorted(p.name for p in MBM.iterdir() if p.is_dir())
    assert len(scenarios) == 7, scenarios
    for scenario in scenarios:
        for k in (1, 3, 4):
            assert (MBM / scenario / f"scene000{k}.yaml").is_file(), (scenario, k)
            assert (MBM / scenario / f"request000{k}.yaml").is_file(), (scenario, k)
    assert len(MBM_SCENES) == 21
    assert "Apache" in (MBM.parent / "LICENSE-Apache-2.0").read_text()
