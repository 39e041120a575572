"""One configuration at a time in C++: pinocchio forward kinematics and coal collision checks.

The robot's kinematic model comes from the same URDF as the batched kinematics
(robot/kinematics.py), reduced to the active joints with every other joint locked at its held
value; its geometry is the project's own (the coal shapes ``RobotCollision`` builds from the
URDF's collision elements, on the link frames the URDF names) and the scene's obstacles, fixed to
the world. The collision pairs are the project's pair list, in ``RobotCollision.checked_pairs``
order, passed in explicitly (never pinocchio's all-pairs default), so pair ``p`` here is pair
``p`` of the segment proof. ``collides`` runs the pair list in C++ behind coal's AABB broad
phase and stops at the first hit; a Python call per configuration costs a few microseconds on
top
(experiments/trust/bench_backends.py). ``in_collision`` answers a batch the same way, and with
more than one torch thread (``torch.get_num_threads()``, the one thread knob of the project:
``OMP_NUM_THREADS``) it hands the whole batch to pinocchio's ``computeCollisionsInParallel``
(one C++ call, a geometry pool of one model copy per thread, coal's dynamic AABB tree as the
broad phase): the same pairs, requests and answers, ×1.7 on two cores
(experiments/speed/bench_collision_pool.py). One thread keeps the loop, whose naive broad
phase is faster than the tree on one core.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
import torch

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.robot.containment import Containment, SolidShape
from cspace_geodesic.robot.scene import convex_hull_geometry

GJK_TOLERANCE = 1e-9
"""GJK's convergence tolerance in every collision and distance request."""


def configure_request(request: coal.CollisionRequest | coal.DistanceRequest) -> None:
    """Set a coal request as every query of the project asks (pinocchio's, and
    experiments/trust/distance_margins.py's measurement of coal's distance error)."""
    with warnings.catch_warnings():  # enable_cached_gjk_guess is deprecated, still read
        warnings.simplefilter("ignore", DeprecationWarning)
        # pinocchio's requests warm-start GJK from the last query's direction; with that guess
        # coal 3.0.3 answered "free" for a box inside a convex mesh (no contact requested):
        # every query starts from coal's default guess instead
        request.enable_cached_gjk_guess = False
        request.gjk_initial_guess = coal.GJKInitialGuess.DefaultGuess
    # coal's default GJK tolerance (1e-6) let a 0.17 mm penetration of a convex link and a box
    # read as free when no contact is requested; 1e-9 finds every collision FCL finds near the
    # boundary at the same speed (bench_backends.py)
    request.gjk_tolerance = GJK_TOLERANCE


class PinocchioScene:
    """A robot and its scene as a pinocchio model + coal geometry model, queried per
    configuration (active joint values [dof])."""

    def __init__(self, urdf: Path, active: tuple[str, ...], fixed: dict[str, float],
                 objects: list[tuple[str, np.ndarray, coal.CollisionGeometry]],
                 obstacles: list[tuple[str, np.ndarray, coal.CollisionGeometry]],
                 first: np.ndarray, other: np.ndarray,
                 solids: list[SolidShape] | None = None) -> None:
        """``objects``: (link, pose in the link frame [4, 4], geometry) per robot collision
        object, [M]; ``obstacles``: (name, world pose [4, 4], geometry); the pairs: robot object
        ``first[p]`` against object ``other[p]`` (>= 0) or obstacle ``~other[p]`` (< 0);
        ``solids``: per object (robot objects, then obstacles) what robot/containment.py needs
        to read closed non-convex meshes as solids (None: every mesh is convex or a surface)."""
        try:
            full = pin.buildModelFromUrdf(str(urdf))
        except Exception as exc:  # pinocchio raises ValueError / RuntimeError for bad files
            raise InputError(f"{urdf}: pinocchio cannot read it ({exc})") from None
        reference = pin.neutral(full)
        lock = []
        for jid in range(1, full.njoints):
            name = full.names[jid]
            if name in active:
                continue
            joint = full.joints[jid]
            if joint.nq != 1:
                raise InputError(f"{urdf}: joint {name!r} is not active and has {joint.nq} "
                                 f"position variables; only 1-variable joints can be held")
            reference[joint.idx_q] = float(fixed.get(name, 0.0))
            lock.append(jid)
        self.model = pin.buildReducedModel(full, lock, reference) if lock else full
        self.data = self.model.createData()
        self._pose_data = self.model.createData()  # object_poses' own, leaves ``data`` alone
        self._cos_sin: list[tuple[int, int]] = []  # (active index, idx_q) of continuous joints
        rows = np.zeros(len(active), dtype=np.int64)
        for k, name in enumerate(active):
            if not self.model.existJointName(name):
                raise InputError(f"{urdf}: pinocchio has no joint {name!r}")
            joint = self.model.joints[self.model.getJointId(name)]
            rows[k] = joint.idx_q
            if joint.nq == 2:  # continuous (unbounded revolute): cos, sin
                self._cos_sin.append((k, joint.idx_q))
            elif joint.nq != 1:
                raise InputError(f"{urdf}: active joint {name!r} has {joint.nq} position "
                                 f"variables; expected 1 (revolute, prismatic) or 2 (continuous)")
        self._rows = rows
        self._q = pin.neutral(self.model)
        self.geometry = pin.GeometryModel()
        for m, (link, origin, geom) in enumerate(objects):
            if not self.model.existBodyName(link):
                raise InputError(f"{urdf}: pinocchio has no link {link!r}")
            fid = self.model.getBodyId(link)
            frame = self.model.frames[fid]
            placement = frame.placement * pin.SE3(np.asarray(origin, dtype=np.float64))
            self.geometry.addGeometryObject(
                pin.GeometryObject(f"object{m}:{link}", frame.parentJoint, fid, placement, geom))
        for name, pose, geom in obstacles:
            self.geometry.addGeometryObject(pin.GeometryObject(
                f"obstacle:{name}", 0, 0, pin.SE3(np.asarray(pose, dtype=np.float64)), geom))
        n_obj = len(objects)
        robot_objects = self.geometry.geometryObjects[:n_obj] if n_obj else []
        object_joint = np.array([g.parentJoint for g in robot_objects], dtype=np.int64)
        self._object_placement = np.array([g.placement.homogeneous for g in robot_objects]
                                          ).reshape(n_obj, 4, 4)
        # the joints that carry an object, and each object's row among them (object_poses
        # reads only those joints' placements: reading one costs ten times the kinematics)
        carriers, self._object_carrier = np.unique(object_joint, return_inverse=True)
        self._carriers: list[int] = carriers.tolist()
        self.first = np.asarray(first, dtype=np.int64)
        self.other = np.asarray(other, dtype=np.int64)
        second = np.where(self.other >= 0, self.other, n_obj + ~self.other)
        for a, b in zip(self.first.tolist(), second.tolist(), strict=True):
            self.geometry.addCollisionPair(pin.CollisionPair(a, b))
        containment = Containment(solids, self.first, second) if solids else None
        self.containment = containment if containment else None
        """The pairs whose overlap coal misses when one shape lies inside a closed non-convex
        mesh (robot/containment.py); None where no pair holds such a mesh."""
        self._hull_screen = None if self.containment is None else self._hull_model(solids)
        """A second geometry model: each candidate triple's shape against its mesh's convex
        hull (a coal solid containing the mesh), tested in C++ first, so that the containment
        test runs only for the triples that overlap the hull."""
        self._contained: np.ndarray | None = None  # contained pairs at the last ``place``
        self._placement_buffer: np.ndarray | None = None
        self._moving_objects = [] if self.containment is None else [
            k for k in self.containment.objects.tolist() if k < n_obj]
        self.geometry_data = pin.GeometryData(self.geometry)
        for request in [*self.geometry_data.collisionRequests,
                        *self.geometry_data.distanceRequests]:
            configure_request(request)
        for request in self.geometry_data.collisionRequests:
            request.distance_upper_bound = np.inf
        self.n_objects = n_obj
        self._broad_phase = pin.BroadPhaseManager_NaiveCollisionManager(
            self.model, self.geometry, self.geometry_data)
        """coal's naive manager: every object's world AABB against the others', then the exact
        test of the checked pairs among those that overlap (it keeps to the pair list; the
        fastest of coal's managers here, experiments/trust/bench_backends.py)."""
        self._pool: tuple[int, object] | None = None  # (threads, pinocchio's broad-phase pool)

    @property
    def n_pairs(self) -> int:
        """Pairs checked, [P] (``RobotCollision.checked_pairs`` order)."""
        return len(self.first)

    def pin_configuration(self, q: np.ndarray) -> np.ndarray:
        """Pinocchio's configuration vector [nq] from active joint values q [dof]."""
        out = self._q.copy()
        out[self._rows] = q
        for k, row in self._cos_sin:
            out[row], out[row + 1] = np.cos(q[k]), np.sin(q[k])
        return out

    def pin_configurations(self, q: np.ndarray) -> np.ndarray:
        """``pin_configuration`` of each row of q [N, dof] -> [N, nq], all at once."""
        out = np.repeat(self._q[None], len(q), axis=0)
        out[:, self._rows] = q
        for k, row in self._cos_sin:
            out[:, row], out[:, row + 1] = np.cos(q[:, k]), np.sin(q[:, k])
        return out

    def collides(self, q: np.ndarray) -> bool:
        """Whether any pair is in collision at q [dof] (stops at the first), a shape inside a
        closed non-convex mesh included."""
        hit = bool(pin.computeCollisions(self.model, self.data, self._broad_phase,
                                         self.pin_configuration(q), True))
        self._contained = None  # the objects moved
        if hit or self.containment is None:
            return hit
        return len(self._screened_contained()) > 0

    def _hull_model(self, solids: list[SolidShape]) -> tuple:
        hulls = pin.GeometryModel()
        objects = self.geometry.geometryObjects
        copies: dict[int, int] = {}
        for i in self.containment.inner.tolist():  # the shapes, a mesh as its hull
            if i not in copies:
                g = objects[i]
                mesh = solids[i].hollow_mesh
                copies[i] = hulls.addGeometryObject(pin.GeometryObject(
                    f"inner{i}", g.parentJoint, g.parentFrame, g.placement,
                    g.geometry if mesh is None else convex_hull_geometry(mesh.vertices)))
        meshes: dict[int, int] = {}
        for o in self.containment.outer.tolist():
            if o not in meshes:
                g = objects[o]
                meshes[o] = hulls.addGeometryObject(pin.GeometryObject(
                    f"hull{o}", g.parentJoint, g.parentFrame, g.placement,
                    convex_hull_geometry(solids[o].hollow_mesh.vertices)))
        screen: dict[tuple[int, int], int] = {}  # (shape, mesh) -> its pair in ``hulls``
        for i, o in zip(self.containment.inner.tolist(), self.containment.outer.tolist(),
                        strict=True):
            if (i, o) not in screen:
                screen[(i, o)] = len(screen)
                hulls.addCollisionPair(pin.CollisionPair(copies[i], meshes[o]))
        if len(hulls.collisionPairs) != len(screen):
            raise AssertionError("pinocchio merged hull-screen pairs")  # indices would shift
        self._screen_of = np.array([screen[(i, o)] for i, o in zip(
            self.containment.inner.tolist(), self.containment.outer.tolist(), strict=True)],
            dtype=np.int64)  # [T]: each triple's pair in ``hulls``
        data = pin.GeometryData(hulls)
        for request in data.collisionRequests:
            configure_request(request)
        return hulls, data, pin.BroadPhaseManager_NaiveCollisionManager(self.model, hulls, data)

    def _screened_contained(self) -> np.ndarray:
        """``containment.contained`` where the last FK left the joints, behind the hull screen:
        the contained pairs, [K]."""
        hulls, data, manager = self._hull_screen
        pin.updateGeometryPlacements(self.model, self.data, hulls, data)
        manager.update(False)
        pin.computeCollisions(manager, False)  # AABBs first, then the hull pairs that overlap
        results = data.collisionResults
        overlap = np.array([results[k].isCollision() for k in range(len(results))], dtype=bool)
        if not overlap.any():
            return np.zeros(0, dtype=np.int64)
        triples = np.flatnonzero(overlap[self._screen_of])
        return self.containment.contained(self._placements(), triples=triples)

    def ends_inside(self, q: np.ndarray) -> np.ndarray:
        """bool [N]: at configuration q[n] ([N, dof]) a shape lies wholly inside a closed
        non-convex mesh of a checked pair (robot/containment.py; all False without such
        meshes). Places the objects."""
        q = np.asarray(q, dtype=np.float64)
        out = np.zeros(len(q), dtype=bool)
        if self.containment is None:
            return out
        for n, row in enumerate(q):
            self.place(row)
            out[n] = len(self._screened_contained()) > 0
        return out

    def _placements(self) -> np.ndarray:
        """World poses [n_objects, 4, 4] of the objects the containment test reads, where the
        last query placed them (the others are left as they were)."""
        if self._placement_buffer is None:  # the obstacles' poses are fixed: read once
            self._placement_buffer = np.stack([m.homogeneous for m in self.geometry_data.oMg])
        for k in self._moving_objects:
            self._placement_buffer[k] = self.geometry_data.oMg[k].homogeneous
        return self._placement_buffer

    def in_collision(self, q: np.ndarray, threads: int | None = None) -> np.ndarray:
        """``collides`` for each row of q [N, dof] -> bool [N]: with ``threads`` > 1 (default
        ``torch.get_num_threads()``) and no contained-shape test to add, in one parallel C++
        call (module docstring); the answers do not depend on ``threads``."""
        q = np.asarray(q, dtype=np.float64)
        threads = torch.get_num_threads() if threads is None else int(threads)
        if threads <= 1 or self.containment is not None or len(q) < 2 * threads:
            return np.fromiter((self.collides(row) for row in q), dtype=bool, count=len(q))
        pool = self._collision_pool(threads)
        hit = pin.computeCollisionsInParallel(threads, pool, self.pin_configurations(q).T,
                                              True)
        return np.asarray(hit, dtype=bool).reshape(len(q))

    def _collision_pool(self, threads: int) -> object:
        """Pinocchio's broad-phase pool of ``threads`` model and geometry copies, every request
        set as ``geometry_data``'s (``configure_request``), built once per thread count."""
        if self._pool is None or self._pool[0] != threads:
            pool = pin.BroadPhaseManagerPool_DynamicAABBTreeCollisionManager(
                self.model, self.geometry, threads)
            for data in pool.getGeometryDatas():
                for request in [*data.collisionRequests, *data.distanceRequests]:
                    configure_request(request)
                for request in data.collisionRequests:
                    request.distance_upper_bound = np.inf
            self._pool = (threads, pool)
        return self._pool[1]

    def colliding_pairs(self, q: np.ndarray) -> np.ndarray:
        """Indices of every pair in collision at q [dof], int [K]."""
        pin.computeCollisions(self.model, self.data, self.geometry, self.geometry_data,
                              self.pin_configuration(q), False)
        self._contained = None  # the objects moved
        results = self.geometry_data.collisionResults
        hits = np.array([p for p in range(self.n_pairs) if results[p].isCollision()],
                        dtype=np.int64)
        if self.containment is None:
            return hits
        return np.union1d(hits, self._screened_contained())

    def place(self, q: np.ndarray) -> None:
        """Place every object at configuration q [dof] (pinocchio, in C++) for ``distance``."""
        pin.updateGeometryPlacements(self.model, self.data, self.geometry, self.geometry_data,
                                     self.pin_configuration(q))
        self._contained = None

    def distance(self, pair: int) -> coal.DistanceResult:
        """coal's distance result of pair ``pair`` where ``place`` put the objects last
        (``min_distance`` <= 0 in contact or overlap, 0 when one shape lies inside a closed
        non-convex mesh of the other; nearest points in the world frame, coal's). The result is
        pinocchio's own, overwritten by the next query of the same pair."""
        result = pin.computeDistance(self.geometry, self.geometry_data, pair)
        if self.containment is not None and result.min_distance > 0:
            if self._contained is None:
                self._contained = self._screened_contained()
            if pair in self._contained:
                result.min_distance = 0.0
        return result

    def pair_distances(self, q: np.ndarray, config: np.ndarray, pair: np.ndarray) -> np.ndarray:
        """coal's distance (m; <= 0 in contact or overlap) of pair ``pair[i]`` at configuration
        ``q[config[i]]`` (q: [N, dof]); [I]. Each configuration is placed once, then its pairs
        are measured one call each."""
        config, pair = np.asarray(config, dtype=np.int64), np.asarray(pair, dtype=np.int64)
        out = np.empty(len(config))
        order = np.argsort(config, kind="stable")
        placed = -1
        plain = self.containment is None  # then ``distance`` is pinocchio's call, inlined here
        geometry, geometry_data = self.geometry, self.geometry_data
        for i, n, p in zip(order.tolist(), config[order].tolist(), pair[order].tolist(),
                           strict=True):
            if n != placed:
                self.place(q[n])
                placed = n
            out[i] = (pin.computeDistance(geometry, geometry_data, p).min_distance if plain
                      else self.distance(p).min_distance)
        return out

    def object_poses(self, q: np.ndarray) -> np.ndarray:
        """World pose of every robot collision object, [N, M, 4, 4], for q [N, dof]: per
        configuration the joints' placements (pinocchio, in C++), then each object's fixed
        placement on its joint, for all configurations at once."""
        q = np.asarray(q, dtype=np.float64)
        joints = np.empty((len(q), len(self._carriers), 4, 4))
        model, data = self.model, self._pose_data  # not self.data: placements stay valid
        placements, carriers = data.oMi, self._carriers
        for n, row in enumerate(self.pin_configurations(q)):
            pin.forwardKinematics(model, data, row)
            joints[n] = [placements[j].homogeneous for j in carriers]
        return np.matmul(joints[:, self._object_carrier], self._object_placement)

