"""Reference collision checks, the slow way: every pair tested on its own with FCL, no broad
phase, one configuration at a time. The tests compare ``RobotCollision``'s batched answers with
these, and experiments/bench_collision.py times against them."""

from __future__ import annotations

import fcl
import numpy as np

from cspace_geodesic.robot.collision import RobotCollision


def fcl_broadphase_in_collision(collision: RobotCollision, q: np.ndarray) -> np.ndarray:
    """``in_collision`` with FCL's broad phase per configuration, q: [N, dof] -> bool [N]: every
    object placed, DynamicAABBTree managers for the moving links against the scene, every
    checked self pair tested (the implementation before the sphere filter)."""
    q = np.atleast_2d(q)
    out = np.zeros(len(q), dtype=bool)
    if not len(q):
        return out
    g = collision.placed(q[0])
    robot = fcl.DynamicAABBTreeCollisionManager()
    robot.registerObjects([obj for _, obj, moves in g.robot if moves])
    robot.setup()
    scene = fcl.DynamicAABBTreeCollisionManager()
    if g.scene:
        scene.registerObjects([obj for _, obj in g.scene])
    scene.setup()
    request = fcl.CollisionRequest()
    for n, poses in enumerate(collision.object_poses(q)):
        for (_, obj, _), pose in zip(g.robot, poses, strict=True):
            obj.setTransform(fcl.Transform(pose[:3, :3], pose[:3, 3]))
        robot.update()
        hit = False
        if g.scene:
            data = fcl.CollisionData(request=request)
            robot.collide(scene, data, fcl.defaultCollisionCallback)
            hit = bool(data.result.is_collision)
        out[n] = hit or any(fcl.collide(g.robot[i][1], g.robot[j][1], request,
                                        fcl.CollisionResult()) for i, j in g.self_pairs)
    return out


def naive_in_collision(collision: RobotCollision, q: np.ndarray) -> np.ndarray:
    """``RobotCollision.in_collision`` the slow way, q: [N, dof] -> bool [N]: every moving
    (link shape, obstacle) pair and every checked self pair tested on its own."""
    q = np.atleast_2d(q)
    out = np.zeros(len(q), dtype=bool)
    request = fcl.CollisionRequest()
    for n in range(len(q)):
        g = collision.placed(q[n])
        hit = any(fcl.collide(obj, sobj, request, fcl.CollisionResult())
                  for _, obj, moves in g.robot if moves for _, sobj in g.scene)
        out[n] = hit or any(fcl.collide(g.robot[i][1], g.robot[j][1], request,
                                        fcl.CollisionResult()) for i, j in g.self_pairs)
    return out


def brute_force_pairs(collision: RobotCollision, q: np.ndarray, include_disabled: bool = False
                      ) -> set[tuple[str, str]]:
    """Every colliding pair at one configuration q [dof], testing all object pairs with
    ``fcl.collide`` (adjacent pairs never; SRDF-disabled pairs when asked)."""
    g = collision.placed(q)
    hits = set()
    for i, (a, obj, moves_i) in enumerate(g.robot):
        for name, sobj in g.scene:
            if fcl.collide(obj, sobj, fcl.CollisionRequest(), fcl.CollisionResult()):
                hits.add((a, name))
        for b, other, moves_j in g.robot[i + 1:]:
            pair = frozenset((a, b))
            if a == b or pair in g.adjacent or not (moves_i or moves_j) or (
                    pair in g.disabled and not include_disabled):
                continue
            if fcl.collide(obj, other, fcl.CollisionRequest(), fcl.CollisionResult()):
                hits.add((a, b))
    return hits


def brute_force_distance(collision: RobotCollision, q: np.ndarray) -> float:
    """Minimum of ``fcl.distance`` over every checked pair at one configuration q [dof]."""
    g = collision.placed(q)
    pairs = [(obj, sobj) for _, obj, moves in g.robot if moves for _, sobj in g.scene]
    pairs += [(g.robot[i][1], g.robot[j][1]) for i, j in g.self_pairs]
    request = fcl.DistanceRequest(enable_nearest_points=True)
    best = min((fcl.distance(a, b, request, fcl.DistanceResult()) for a, b in pairs),
               default=np.inf)
    return max(best, 0.0)
