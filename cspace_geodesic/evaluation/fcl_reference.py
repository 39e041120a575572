"""Reference collision checks, independent of the library's engine: python-fcl (not coal) on
geometry built here from the URDF shapes and the scene, placed by pytorch-kinematics (not
pinocchio), every pair tested on its own or through FCL's own broad phase, one configuration at
a time. The tests and experiments/trust/bench_backends.py compare ``RobotCollision`` (pinocchio
+ coal, robot/pinocchio_scene.py) with it: the checker before issue 25 was this engine.

python-fcl is a dev extra (``pip install -e '.[dev]'``), imported at the first call that needs
it; without it those calls raise an ImportError saying so."""

from __future__ import annotations

import functools
from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from cspace_geodesic.robot.collision import RobotCollision
from cspace_geodesic.robot.scene import load_mesh


@functools.cache
def fcl_module() -> ModuleType:
    """python-fcl, imported once; an ImportError naming the dev extra where it is absent."""
    try:
        import fcl
    except ImportError as e:
        raise ImportError("the python-fcl collision reference needs python-fcl, a dev extra: "
                          "pip install -e '.[dev]' (or pip install python-fcl)") from e
    return fcl


def fcl_geometry(shape: str, params: tuple[float, ...], mesh=None) -> Any:
    """An FCL geometry: primitives directly, meshes (trimesh, scaled) as a BVHModel."""
    fcl = fcl_module()
    if shape == "box":
        return fcl.Box(*params)
    if shape == "sphere":
        return fcl.Sphere(params[0])
    if shape == "cylinder":
        return fcl.Cylinder(params[0], params[1])
    model = fcl.BVHModel()
    verts = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    model.beginModel(len(verts), len(faces))
    model.addSubModel(verts, faces)
    model.endModel()
    return model


@dataclass
class FclScene:
    """A robot's collision objects and its scene in python-fcl."""

    robot: list[tuple[str, Any, bool]]
    """(link, object, moved by an active joint) per robot object, [M]."""
    scene: list[tuple[str, Any]]
    """(obstacle name, object) per obstacle, posed."""
    keep: list
    """The geometries (FCL objects do not own them)."""


_SCENES: dict[int, FclScene] = {}


def fcl_scene(collision: RobotCollision) -> FclScene:
    """The FCL twin of ``collision``'s geometry (built once per collision object)."""
    fcl = fcl_module()
    if id(collision) not in _SCENES:
        moving = set(np.asarray(collision._filter.moving).tolist())
        keep, robot, scene = [], [], []
        for k, s in enumerate(collision.shapes):
            mesh = load_mesh(s.mesh_file, s.params, s.link) if s.shape == "mesh" else None
            g = fcl_geometry(s.shape, s.params, mesh)
            keep.append(g)
            robot.append((s.link, fcl.CollisionObject(g, fcl.Transform()), k in moving))
        for ob in collision.obstacles:
            mesh = load_mesh(ob.mesh_file, ob.params, ob.name) if ob.shape == "mesh" else None
            g = fcl_geometry(ob.shape, ob.params, mesh)
            keep.append(g)
            pose = ob.pose()
            scene.append((ob.name, fcl.CollisionObject(g, fcl.Transform(pose[:3, :3],
                                                                        pose[:3, 3]))))
        _SCENES[id(collision)] = FclScene(robot, scene, keep)
    return _SCENES[id(collision)]


def torch_object_poses(collision: RobotCollision, q: np.ndarray) -> np.ndarray:
    """Object poses [N, M, 4, 4] from pytorch-kinematics and the URDF shape origins."""
    q = np.atleast_2d(np.asarray(q, dtype=np.float64))
    links = [s.link for s in collision.shapes]
    link_t = collision.kinematics.link_poses(q, links)
    return np.matmul(link_t, np.stack([s.origin for s in collision.shapes]))


def placed(collision: RobotCollision, q: np.ndarray) -> FclScene:
    """The FCL twin placed at one configuration q [dof]."""
    fcl = fcl_module()
    g = fcl_scene(collision)
    for (_, obj, _), pose in zip(g.robot, torch_object_poses(collision, q)[0], strict=True):
        obj.setTransform(fcl.Transform(pose[:3, :3], pose[:3, 3]))
    return g


def fcl_broadphase_in_collision(collision: RobotCollision, q: np.ndarray) -> np.ndarray:
    """``in_collision`` with FCL's broad phase per configuration, q: [N, dof] -> bool [N]: every
    object placed, DynamicAABBTree managers for the moving links against the scene, every
    checked self pair tested (the implementation before issue 7)."""
    fcl = fcl_module()
    q = np.atleast_2d(q)
    out = np.zeros(len(q), dtype=bool)
    if not len(q):
        return out
    g = fcl_scene(collision)
    robot = fcl.DynamicAABBTreeCollisionManager()
    robot.registerObjects([obj for _, obj, moves in g.robot if moves])
    robot.setup()
    scene = fcl.DynamicAABBTreeCollisionManager()
    if g.scene:
        scene.registerObjects([obj for _, obj in g.scene])
    scene.setup()
    request = fcl.CollisionRequest()
    for n, poses in enumerate(torch_object_poses(collision, q)):
        for (_, obj, _), pose in zip(g.robot, poses, strict=True):
            obj.setTransform(fcl.Transform(pose[:3, :3], pose[:3, 3]))
        robot.update()
        hit = False
        if g.scene:
            data = fcl.CollisionData(request=request)
            robot.collide(scene, data, fcl.defaultCollisionCallback)
            hit = bool(data.result.is_collision)
        out[n] = hit or any(fcl.collide(g.robot[i][1], g.robot[j][1], request,
                                        fcl.CollisionResult())
                            for i, j in collision.self_pairs)
    return out


def naive_in_collision(collision: RobotCollision, q: np.ndarray) -> np.ndarray:
    """``RobotCollision.in_collision`` the slow way, q: [N, dof] -> bool [N]: every moving
    (link shape, obstacle) pair and every checked self pair tested on its own with FCL."""
    fcl = fcl_module()
    q = np.atleast_2d(q)
    out = np.zeros(len(q), dtype=bool)
    request = fcl.CollisionRequest()
    for n in range(len(q)):
        g = placed(collision, q[n])
        hit = any(fcl.collide(obj, sobj, request, fcl.CollisionResult())
                  for _, obj, moves in g.robot if moves for _, sobj in g.scene)
        out[n] = hit or any(fcl.collide(g.robot[i][1], g.robot[j][1], request,
                                        fcl.CollisionResult()) for i, j in collision.self_pairs)
    return out


def brute_force_pairs(collision: RobotCollision, q: np.ndarray, include_disabled: bool = False
                      ) -> set[tuple[str, str]]:
    """Every colliding pair at one configuration q [dof], testing all object pairs with
    ``fcl.collide`` (adjacent pairs never; SRDF-disabled pairs when asked)."""
    fcl = fcl_module()
    g = placed(collision, q)
    hits = set()
    for i, (a, obj, moves_i) in enumerate(g.robot):
        for name, sobj in g.scene:
            if fcl.collide(obj, sobj, fcl.CollisionRequest(), fcl.CollisionResult()):
                hits.add((a, name))
        for b, other, moves_j in g.robot[i + 1:]:
            pair = frozenset((a, b))
            if a == b or pair in collision.adjacent or not (moves_i or moves_j) or (
                    pair in collision.disabled and not include_disabled):
                continue
            if fcl.collide(obj, other, fcl.CollisionRequest(), fcl.CollisionResult()):
                hits.add((a, b))
    return hits


def fcl_pair_distances(collision: RobotCollision, q: np.ndarray) -> np.ndarray:
    """``fcl.distance`` (clamped at 0) of every ``checked_pairs`` pair at one configuration q
    [dof], [P]."""
    fcl = fcl_module()
    g = placed(collision, q)
    first, other = collision.checked_pairs()
    request = fcl.DistanceRequest()
    return np.array([max(fcl.distance(g.robot[a][1], g.robot[b][1] if b >= 0 else g.scene[~b][1],
                                      request, fcl.DistanceResult()), 0.0)
                     for a, b in zip(first.tolist(), other.tolist(), strict=True)])


def brute_force_distance(collision: RobotCollision, q: np.ndarray) -> float:
    """Minimum of ``fcl.distance`` over every checked pair at one configuration q [dof]."""
    return float(np.min(fcl_pair_distances(collision, q), initial=np.inf))


def world_mesh(pose: np.ndarray, shape: str, params: tuple, mesh_file) -> trimesh.Trimesh:
    """One collision shape as a closed trimesh placed at ``pose`` [4, 4] (an independent
    referee: trimesh's containment and dense surface samples)."""
    if shape == "box":
        return trimesh.creation.box(extents=params, transform=pose)
    if shape == "sphere":
        return trimesh.creation.icosphere(subdivisions=4, radius=params[0]).apply_transform(pose)
    if shape == "cylinder":
        return trimesh.creation.cylinder(radius=params[0], height=params[1], sections=128,
                                         transform=pose)
    return load_mesh(mesh_file, params, "referee").copy().apply_transform(pose)


def pair_meshes(col, q: np.ndarray, a: int, b: int) -> tuple[trimesh.Trimesh, trimesh.Trimesh]:
    """Robot object ``a`` and object ``b`` (>= 0) or obstacle ``~b`` at q as trimeshes."""
    poses = torch_object_poses(col, q)[0]
    s = col.shapes[a]
    one = world_mesh(poses[a], s.shape, s.params, s.mesh_file)
    if b >= 0:
        t = col.shapes[b]
        return one, world_mesh(poses[b], t.shape, t.params, t.mesh_file)
    ob = col.obstacles[~b]
    return one, world_mesh(ob.pose(), ob.shape, ob.params, ob.mesh_file)


def referee(col, q: np.ndarray, a: int, b: int, samples: int = 20_000) -> dict:
    """Whether either shape of the pair has a vertex inside the other (closed meshes:
    trimesh's ray test) and the least distance between ``samples`` samples of each surface (an
    upper bound of the true distance, within the samples' spacing of it; None for 0)."""
    m1, m2 = pair_meshes(col, q, a, b)
    inside = bool(m2.is_watertight and m2.contains(m1.vertices).any()) or bool(
        m1.is_watertight and m1.contains(m2.vertices).any())
    if samples == 0:
        return {"contained": inside, "sampled_distance": None}
    rng = np.random.default_rng(0)
    p1 = trimesh.sample.sample_surface(m1, samples, seed=rng)[0]
    p2 = trimesh.sample.sample_surface(m2, samples, seed=rng)[0]
    return {"contained": inside, "sampled_distance": float(cKDTree(p2).query(p1)[0].min())}


def fcl_colliding_pairs(collision: RobotCollision, q: np.ndarray) -> list[int]:
    """The indices of the ``checked_pairs`` pairs that FCL finds colliding at q [dof]."""
    fcl = fcl_module()
    g = placed(collision, q)
    first, other = collision.checked_pairs()
    request = fcl.CollisionRequest()
    return [p for p, (a, b) in enumerate(zip(first.tolist(), other.tolist(), strict=True))
            if fcl.collide(g.robot[a][1], g.robot[b][1] if b >= 0 else g.scene[~b][1], request,
                           fcl.CollisionResult())]
