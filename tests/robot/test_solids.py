"""Solids: a shape wholly inside a closed mesh that is not convex collides with it (issue 27),
in point checks, the pair list, clearance, the proof's distances and the segment proof; a mesh
that is not closed is checked as its convex hull, with a warning naming it."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from robot_fixtures import ROBOTS_DIR

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.robot.arm import Robot
from cspace_geodesic.robot.description import (
    load_robot_description,
    robot_description_from_mapping,
)
from cspace_geodesic.robot.scene import OpenMeshWarning, is_hollow, load_mesh
from cspace_geodesic.robot.segment_proof import prove_segments_free


def _robot(name: str, obstacles: list[dict], label: str) -> Robot:
    base = load_robot_description(ROBOTS_DIR / f"{name}.toml")
    mapping = base.to_mapping()
    mapping["scene"]["obstacles"] += obstacles
    return Robot(robot_description_from_mapping(mapping, base.base_dir, label))


def _inside_upper_arm(robot: Robot, q: np.ndarray) -> np.ndarray:
    """A world point inside the UR5's ``upper_arm_link`` collision mesh (closed, not convex)
    at q: its vertex centroid, checked to lie inside."""
    col = robot.collision
    k = next(i for i, s in enumerate(col.shapes) if s.link == "upper_arm_link")
    s = col.shapes[k]
    mesh = load_mesh(s.mesh_file, s.params, s.link)
    assert is_hollow(mesh)
    centre = mesh.vertices.mean(axis=0)
    assert mesh.contains(centre[None])[0] and trimesh.proximity.signed_distance(
        mesh, centre[None])[0] > 0.02
    pose = col.object_poses(q[None])[0, k]
    return pose[:3, :3] @ centre + pose[:3, 3]


def _l_shape(path, size: float) -> None:
    """A closed L-shaped (not convex) mesh of two boxes, ``size`` m across, centred."""
    a = trimesh.creation.box(extents=[size, size / 3, size / 3])
    b = trimesh.creation.box(extents=[size / 3, size, size / 3])
    b.apply_translation([-size / 3, size / 3, 0])
    union = trimesh.boolean.union([a, b], engine="manifold")
    assert union.is_watertight and not is_hollow(union.convex_hull)
    union.export(path)


def test_an_obstacle_inside_a_non_convex_link_mesh_collides_everywhere():
    ur5 = _robot("ur5", [], "ur5")
    goal = ur5.goal
    point = _inside_upper_arm(ur5, goal)
    sphere = {"name": "inner", "type": "sphere", "radius": 0.005, "position": point.tolist()}
    with pytest.raises(InputError, match="link 'upper_arm_link' collides with obstacle 'inner'"):
        _robot("ur5", [sphere], "inner-sphere")
    # the same scene with the goal elsewhere: check the goal configuration itself
    far = {**sphere, "position": [3.0, 3.0, 3.0]}
    robot = _robot("ur5", [far], "away")
    col = robot.collision
    assert not col.in_collision(goal[None])[0]
    inner = _robot_with_obstacle_at(sphere)
    col = inner.collision
    assert col.in_collision(goal[None])[0]
    assert ("upper_arm_link", "inner") in col.colliding_pairs(goal)
    assert col.clearance(goal[None]).distance[0] == 0.0
    first, other = col.checked_pairs()
    pairs = np.arange(len(first))
    d = col.pinocchio.pair_distances(goal[None], np.zeros(len(pairs), dtype=int), pairs)
    arm = next(p for p in pairs.tolist()
               if other[p] < 0 and col.obstacles[~other[p]].name == "inner"
               and col.links[col._owner[first[p]]] == "upper_arm_link")
    assert d[arm] == 0.0
    assert not prove_segments_free(col, goal[None], goal[None] + 1e-6).free[0]
    # without the containment test coal reads the pair as free: the test above can fail
    saved, col.pinocchio.containment = col.pinocchio.containment, None
    try:
        assert not col.pinocchio.collides(goal)
    finally:
        col.pinocchio.containment = saved


def _robot_with_obstacle_at(obstacle: dict) -> Robot:
    """The UR5 with ``obstacle`` added and its goal moved off it (the robot loads: its start
    and goal must be free), so that the original goal can be checked."""
    base = load_robot_description(ROBOTS_DIR / "ur5.toml")
    mapping = base.to_mapping()
    mapping["scene"]["obstacles"].append(obstacle)
    up = mapping["configurations"]["up"]
    mapping["goal"] = "up" if isinstance(mapping["goal"], str) else up
    return Robot(robot_description_from_mapping(mapping, base.base_dir, "moved-goal"))


def test_a_static_link_inside_a_closed_mesh_obstacle_is_found(tmp_path):
    """The base (no active joint moves it) wholly inside a closed L-shaped mesh obstacle: the
    robot is refused, naming the pair (coal alone, testing the mesh's surface, reads it free)."""
    _l_shape(tmp_path / "l.stl", 1.2)
    around = {"name": "around", "type": "mesh", "file": str(tmp_path / "l.stl"),
              "position": [0.0, 0.0, 0.0]}
    with pytest.raises(InputError, match=r"\('base_link', 'around'\)"):
        _robot("planar2", [around], "base-in-mesh")


def test_a_mesh_obstacle_inside_a_link_and_a_link_inside_a_mesh_obstacle(tmp_path):
    ur5 = _robot("ur5", [], "ur5")
    goal = ur5.goal
    _l_shape(tmp_path / "small_l.stl", 0.03)
    small = {"name": "small_l", "type": "mesh", "file": str(tmp_path / "small_l.stl"),
             "position": _inside_upper_arm(ur5, goal).tolist()}
    with pytest.raises(InputError, match="link 'upper_arm_link' collides with obstacle 'small_l'"):
        _robot("ur5", [small], "mesh-in-link")
    # a moving link wholly inside an L-shaped mesh: planar2's link2 (0.8 m box, centred at
    # x = 1.4 at q = 0) inside the L's long arm (0.9 × 0.3 × 0.3 m), link1 crossing its face
    _l_shape(tmp_path / "l.stl", 0.9)
    around = {"name": "around", "type": "mesh", "file": str(tmp_path / "l.stl"),
              "position": [1.4, 0.0, 0.0]}
    col = _robot("planar2", [around], "link-in-mesh").collision
    q = np.zeros(2)
    pairs = col.colliding_pairs(q)
    assert ("link2", "around") in pairs and ("link1", "around") in pairs
    saved, col.pinocchio.containment = col.pinocchio.containment, None
    try:  # coal alone sees only link1 crossing the surface
        assert ("link2", "around") not in col.colliding_pairs(q)
    finally:
        col.pinocchio.containment = saved


def test_an_open_mesh_is_its_convex_hull_with_a_warning(tmp_path):
    box = trimesh.creation.box(extents=[4.0, 4.0, 4.0])
    open_box = trimesh.Trimesh(box.vertices, box.faces[2:], process=False)  # a face missing
    assert not open_box.is_watertight
    open_box.export(tmp_path / "open_box.stl")
    cup = {"name": "cup", "type": "mesh", "file": str(tmp_path / "open_box.stl"),
           "position": [0.0, 0.0, 0.0]}
    with (pytest.warns(OpenMeshWarning, match="open_box.stl.*not closed.*convex hull"),
          pytest.raises(InputError, match=r"collides with links.*\('base_link', 'cup'\)")):
        _robot("planar2", [cup], "open")  # the base is inside the hull: a collision


def test_a_mesh_of_two_bodies_with_one_inside_a_link_collides(tmp_path):
    """Containment is decided per connected body: a closed mesh of two separate boxes, one
    inside the UR5's upper arm and one a metre away, collides (the whole mesh's bounding box
    and volume would have ruled it out)."""
    ur5 = _robot("ur5", [], "ur5")
    point = _inside_upper_arm(ur5, ur5.goal)
    near = trimesh.creation.box(extents=[0.01, 0.01, 0.01])
    near.apply_translation(point)
    far = trimesh.creation.box(extents=[0.01, 0.01, 0.01])
    far.apply_translation(point + [1.0, 1.0, 1.0])
    trimesh.util.concatenate([near, far]).export(tmp_path / "two.stl")
    two = {"name": "two", "type": "mesh", "file": str(tmp_path / "two.stl"),
           "position": [0.0, 0.0, 0.0]}
    with pytest.raises(InputError, match="link 'upper_arm_link' collides with obstacle 'two'"):
        _robot("ur5", [two], "two-bodies")


def test_the_distance_after_other_queries_sees_the_containment():
    """``distance`` answers for where the objects are now, whatever moved them last
    (``collides`` at another configuration, ``object_poses`` in between)."""
    ur5 = _robot("ur5", [], "ur5")
    goal = ur5.goal
    sphere = {"name": "inner", "type": "sphere", "radius": 0.005,
              "position": _inside_upper_arm(ur5, goal).tolist()}
    col = _robot_with_obstacle_at(sphere).collision
    scene = col.pinocchio
    first, other = col.checked_pairs()
    pair = next(p for p in range(len(first)) if other[p] < 0
                and col.obstacles[~other[p]].name == "inner"
                and col.links[col._owner[first[p]]] == "upper_arm_link")
    far = np.zeros(len(goal))  # the arm stretched out, the upper arm away from the sphere
    scene.place(far)
    assert scene.distance(pair).min_distance > 0
    assert scene.collides(goal)
    scene.place(goal)
    scene.object_poses(far[None])
    assert scene.distance(pair).min_distance == 0.0
    scene.place(far)
    scene.distance(pair)
    scene.collides(goal)  # moves the objects; the next distance is at the goal
    assert scene.distance(pair).min_distance == 0.0
