"""Robot collision queries with python-fcl: in collision, and clearance with witness points.

Robot against scene uses two DynamicAABBTree broadphase managers (robot links, obstacles);
self-collision checks the explicit list of allowed link pairs (non-adjacent, not disabled by
the SRDF), which is already the pruned set. FCL pitfalls handled here: overlapping meshes report
distance 0 (primitives -1), so clearance is clamped at 0 and means "in contact or colliding";
every query uses a fresh ``DistanceResult`` (a reused one keeps its old minimum).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, fields

import fcl
import numpy as np

from cspace_geodesic.core.cache import default_cache_dir
from cspace_geodesic.core.chunking import DEFAULT_CHUNK, check_chunk, chunk_slices, map_rows
from cspace_geodesic.core.errors import InputError
from cspace_geodesic.robot.broad_phase import (
    Candidates,
    SphereFilter,
    bounding_box,
    bounding_sphere,
)
from cspace_geodesic.robot.kinematics import Kinematics
from cspace_geodesic.robot.link_spheres import (
    DEFAULT_SPHERES,
    ShapeSpheres,
    cached_shape_spheres,
    check_containment,
)
from cspace_geodesic.robot.motion_bound import object_motion_radii
from cspace_geodesic.robot.scene import Obstacle, fcl_geometry, load_mesh, scene_objects
from cspace_geodesic.robot.sphere_checker import ScenePrimitive, SphereChecker
from cspace_geodesic.robot.urdf_model import UrdfModel

SPHERE_MIN_PAIRS = 24
"""``in_collision`` asks the covering spheres only when the bounding spheres leave at least this
many pairs of a chunk undecided (fewer go straight to FCL; the answer is FCL's either way)."""


@dataclass(frozen=True)
class Clearance:
    """Minimum distance of each configuration to the scene and to itself, with witnesses."""

    distance: np.ndarray
    """[N] metres; 0 when touching or colliding."""
    point_link: np.ndarray
    """[N, 3] world witness point on the robot link ``link``."""
    point_other: np.ndarray
    """[N, 3] world witness point on ``other`` (an obstacle or a second link)."""
    link: np.ndarray
    """[N] name of the robot link of the closest pair (object array of str)."""
    other: np.ndarray
    """[N] name of the obstacle or link it is closest to."""
    other_is_link: np.ndarray
    """[N] bool: the closest pair is a self-collision pair."""

    @classmethod
    def concatenate(cls, parts: list[Clearance]) -> Clearance:
        """The clearances of consecutive chunks as one."""
        return cls(*(np.concatenate([getattr(p, f.name) for p in parts]) for f in fields(cls)))


class _Best:
    """Running minimum of a broadphase distance query."""

    __slots__ = ("request", "distance", "result")

    def __init__(self, request: fcl.DistanceRequest) -> None:
        self.request = request
        self.distance = np.inf
        self.result: fcl.DistanceResult | None = None


def _distance_callback(o1: fcl.CollisionObject, o2: fcl.CollisionObject,
                       best: _Best) -> tuple[bool, float]:
    result = fcl.DistanceResult()  # fresh: a reused result keeps its old minimum
    d = fcl.distance(o1, o2, best.request, result)
    if d < best.distance:
        best.distance, best.result = d, result
    return best.distance <= 0, best.distance


@dataclass(frozen=True)
class PlacedGeometry:
    """A robot's FCL collision objects placed at one configuration, and the scene's."""

    robot: tuple[tuple[str, fcl.CollisionObject, bool], ...]
    """(link, object, moved by an active joint) per robot collision object, [M]."""
    scene: tuple[tuple[str, fcl.CollisionObject], ...]
    """(obstacle name, object) per obstacle."""
    self_pairs: tuple[tuple[int, int], ...]
    """Object index pairs checked for self-collision."""
    adjacent: frozenset[frozenset[str]]
    """Link pairs joined by a joint (never checked)."""
    disabled: frozenset[frozenset[str]]
    """Link pairs the SRDF disables."""


class RobotCollision:
    """Collision geometry of a robot's links (from its URDF) and of a scene, in FCL."""

    def __init__(self, model: UrdfModel, kinematics: Kinematics, obstacles: tuple[Obstacle, ...],
                 disabled: set[frozenset[str]], travel: dict[str, float]) -> None:
        """``travel``: the largest |value| of each prismatic joint in forward kinematics (for
        the motion bound, robot/motion_bound.py)."""
        self.kinematics = kinematics
        self.chunk_size = DEFAULT_CHUNK
        """Configurations per chunk of ``in_collision``, ``clearance`` and
        ``clearance_gradient``: their memory is bounded whatever the batch."""
        moving = _moving_links(model, set(kinematics.active))
        self.static_links = tuple(k for k in model.collision_links if k not in moving)
        """Links no active joint moves (e.g. the base): checked once, at construction."""
        self.links = model.collision_links
        """Links with collision geometry, [L]."""
        meshes: dict[tuple[str, tuple[float, ...]], object] = {}
        self._objects: list[fcl.CollisionObject] = []
        self._owner: list[int] = []  # link index of each object
        origins, spheres = [], []
        self.object_spheres: list[ShapeSpheres] = []
        """Covering spheres of each robot object (object frame, robot/link_spheres.py), [M]."""
        self._shape_kind: list[str] = []  # box | sphere | cylinder | mesh, per object
        self._label: dict[int, tuple[str, bool]] = {}  # id(geometry) -> (name, is robot link)
        for s in model.shapes:
            mesh = None
            if s.shape == "mesh":
                key = (str(s.mesh_file), s.params)
                if key not in meshes:
                    meshes[key] = load_mesh(s.mesh_file, s.params, f"link {s.link!r}")
                mesh = meshes[key]
            geom = fcl_geometry(s.shape, s.params, mesh)
            self._objects.append(fcl.CollisionObject(geom, fcl.Transform()))
            self._owner.append(self.links.index(s.link))
            self._label[id(geom)] = (s.link, True)
            origins.append(s.origin)
            spheres.append(bounding_sphere(s.shape, s.params, mesh))
            cover = cached_shape_spheres(s.shape, s.params, mesh, DEFAULT_SPHERES,
                                         default_cache_dir())
            if not check_containment(s.shape, s.params, cover, mesh):
                raise InputError(f"{model.path}: link {s.link!r}: its covering spheres do not "
                                 f"contain its {s.shape} (a bug in robot/link_spheres.py)")
            self.object_spheres.append(cover)
            self._shape_kind.append(s.shape)
        self._origins = np.stack(origins) if origins else np.zeros((0, 4, 4))
        self.obstacles = obstacles
        built = scene_objects(obstacles)
        self._scene = [obj for _, obj in built]
        for ob, (geom, _) in zip(obstacles, built, strict=True):
            self._label[id(geom)] = (ob.name, False)
        self._keep_alive = [geom for geom, _ in built]  # ids in _label stay valid
        self._moving = [self.links[k] in moving for k in self._owner]
        self._robot_manager = fcl.DynamicAABBTreeCollisionManager()  # moving links vs scene
        self._robot_manager.registerObjects([o for o, m in zip(self._objects, self._moving,
                                                                strict=True) if m])
        self._robot_manager.setup()
        self._scene_manager = fcl.DynamicAABBTreeCollisionManager()
        if self._scene:
            self._scene_manager.registerObjects(self._scene)
        self._scene_manager.setup()
        adjacent = model.adjacent_pairs()
        self._adjacent = adjacent
        self.static_collisions = self._static_check()
        """(static link, obstacle or static link) pairs that collide in every configuration."""
        self.disabled = disabled
        """Link pairs skipped in self-collision because the SRDF disables them."""
        self.self_pairs: list[tuple[int, int]] = []
        """Object index pairs checked for self-collision."""
        for i in range(len(self._objects)):
            for j in range(i + 1, len(self._objects)):
                a, b = self.links[self._owner[i]], self.links[self._owner[j]]
                pair = frozenset((a, b))
                moves = self._moving[i] or self._moving[j]
                if moves and a != b and pair not in adjacent and pair not in disabled:
                    self.self_pairs.append((i, j))
        self._collision_request = fcl.CollisionRequest()
        self._distance_request = fcl.DistanceRequest(enable_nearest_points=True)
        boxes = [bounding_box(ob.shape, ob.params, load_mesh(ob.mesh_file, ob.params,
                                                             f"obstacle {ob.name!r}")
                              if ob.shape == "mesh" else None) for ob in obstacles]
        self._filter = SphereFilter(
            centers=[c for c, _ in spheres], radii=[r for _, r in spheres],
            moving=[k for k, m in enumerate(self._moving) if m], pairs=self.self_pairs,
            box_poses=[ob.pose() for ob in obstacles], box_centers=[c for c, _ in boxes],
            box_halves=[h for _, h in boxes])
        """One bounding sphere per object against the obstacles' bounding boxes
        (robot/broad_phase.py): the broad phase before issue 16, kept for ``two_level=False``
        and as a second lower bound in ``pair_lower_bounds``."""
        self.spheres = SphereChecker(
            self.object_spheres, self._filter.moving, self.self_pairs,
            [_primitive(ob, box) for ob, box in zip(obstacles, boxes, strict=True)])
        """Covering spheres against exact primitives, batched in torch (robot/sphere_checker.py)."""
        mesh = np.array(self._shape_kind + [ob.shape for ob in obstacles], dtype=object) == "mesh"
        first, other = self.checked_pairs()
        self.pair_has_mesh = mesh[first] | mesh[np.where(other >= 0, other,
                                                          len(self._shape_kind) + ~other)]
        """bool [P] (``checked_pairs`` order): a mesh is in the pair, whose FCL queries cost
        enough for the covering spheres to pay."""
        n_self = len(self.self_pairs)
        self._mesh_self = self.pair_has_mesh[:n_self]
        self._mesh_scene = self.pair_has_mesh[n_self:].reshape(len(self._filter.moving),
                                                               len(obstacles))
        self.two_level = True
        """Certification's first level is ``spheres`` (False: the single bounding spheres of
        ``_filter``, the code before issue 16; the answers are FCL's either way)."""
        self.motion_radii = object_motion_radii(
            model, kinematics.active, travel, [self.links[k] for k in self._owner], self._origins,
            np.array([c for c, _ in spheres]).reshape(-1, 3), np.array([r for _, r in spheres]))
        """[M, dof]: along a segment a → b, object m moves at most |b − a| @ motion_radii[m]
        metres (robot/motion_bound.py)."""

    def _static_check(self) -> list[tuple[str, str]]:
        static = [k for k, m in enumerate(self._moving) if not m]
        if not static or not self._scene:
            return []
        self._place(self.object_poses(np.zeros((1, self.kinematics.dof)))[0])
        hits = []
        for k in static:
            for ob, sobj in zip(self.obstacles, self._scene, strict=True):
                if fcl.collide(self._objects[k], sobj, fcl.CollisionRequest(),
                               fcl.CollisionResult()):
                    hits.append((self.links[self._owner[k]], ob.name))
        return list(dict.fromkeys(hits))

    # --- placing the robot ---------------------------------------------------------------
    @contextmanager
    def levels(self, two_level: bool) -> Iterator[None]:
        """``two_level`` for the duration of a ``with`` block, then the previous setting (how
        the benchmarks and tests run the certification before issue 16 beside today's)."""
        previous, self.two_level = self.two_level, two_level
        try:
            yield
        finally:
            self.two_level = previous

    def object_poses(self, q: np.ndarray, chunk: int = 1024) -> np.ndarray:
        """World pose of every robot collision object, [N, M, 4, 4] (FK ``chunk``
        configurations at a time: large batches would leave the cache)."""
        q = np.asarray(q)
        if q.ndim == 2 and len(q) > chunk:
            return np.concatenate([self.object_poses(q[s:s + chunk], chunk)
                                   for s in range(0, len(q), chunk)])
        link_t = self.kinematics.link_poses(q, list(self.links))  # [N, L, 4, 4]
        return np.matmul(link_t[:, self._owner], self._origins)

    def _place(self, poses: np.ndarray) -> None:
        for obj, pose in zip(self._objects, poses, strict=True):
            obj.setTransform(fcl.Transform(pose[:3, :3], pose[:3, 3]))
        self._robot_manager.update()

    # --- queries -------------------------------------------------------------------------
    def in_collision(self, q: np.ndarray) -> np.ndarray:
        """Whether each configuration collides with the scene or itself. q: [N, dof] -> [N].

        Per chunk of ``chunk_size`` configurations: one FK call; bounding spheres and boxes,
        tested in numpy for the whole chunk, pick the pairs that can touch; FCL decides those
        (the same answer as testing every pair, experiments/collision_reference.py)."""
        return map_rows(self._in_collision, check_chunk(self.chunk_size), np.asarray(q))

    def _in_collision(self, q: np.ndarray) -> np.ndarray:
        poses = self.object_poses(q)
        cand = self.candidates(poses)
        out = np.zeros(len(poses), dtype=bool)
        n_scene, k_scene, o_scene = np.nonzero(cand.scene)
        n_self, p_self = np.nonzero(cand.self_pairs)
        pairs = np.asarray(self.self_pairs, dtype=np.int64).reshape(-1, 2)
        # every test as (configuration, robot object, other: object >= 0 or ~obstacle < 0)
        config = np.concatenate([n_scene, n_self])
        order = np.argsort(config, kind="stable")  # per configuration: scene first, then self
        first = np.concatenate([self._filter.moving[k_scene], pairs[p_self, 0]])[order]
        other = np.concatenate([~o_scene, pairs[p_self, 1]])[order]
        objs, scene, req = self._objects, self._scene, self._collision_request
        placed = [-1] * len(objs)  # configuration whose pose each object holds
        done = -1  # the configuration last found colliding
        for n, a, b in zip(config[order].tolist(), first.tolist(), other.tolist(), strict=True):
            if n == done:
                continue
            for m in (a, b) if b >= 0 else (a,):
                if placed[m] != n:
                    pose = poses[n, m]
                    objs[m].setTransform(fcl.Transform(pose[:3, :3], pose[:3, 3]))
                    placed[m] = n
            if fcl.collide(objs[a], objs[b] if b >= 0 else scene[~b], req, fcl.CollisionResult()):
                out[n], done = True, n
        return out

    def candidates(self, poses: np.ndarray) -> Candidates:
        """The pairs of each configuration (object poses [N, M, 4, 4]) that FCL must decide:
        those whose bounding sphere and box overlap and (``two_level``, pairs with a mesh)
        whose covering spheres overlap too. Pairs of primitives go to FCL, which decides them
        in microseconds."""
        cand = self._filter.candidates(poses)
        if not self.two_level:
            return cand
        n_scene, k_scene, o_scene = np.nonzero(cand.scene & self._mesh_scene)
        n_self, p_self = np.nonzero(cand.self_pairs & self._mesh_self)
        if len(n_scene) + len(n_self) < SPHERE_MIN_PAIRS:
            return cand  # FCL decides a few pairs sooner than the tensor calls start
        pairs = np.asarray(self.self_pairs, dtype=np.int64).reshape(-1, 2)
        gap = self.spheres.pair_gaps(
            poses, np.concatenate([n_scene, n_self]),
            np.concatenate([self._filter.moving[k_scene], pairs[p_self, 0]]),
            np.concatenate([~o_scene, pairs[p_self, 1]])).cpu().numpy()
        touch = gap <= 0
        scene, self_pairs = cand.scene.copy(), cand.self_pairs.copy()
        scene[n_scene, k_scene, o_scene] = touch[:len(n_scene)]
        self_pairs[n_self, p_self] = touch[len(n_scene):]
        return Candidates(scene, self_pairs)

    def checked_pairs(self) -> tuple[np.ndarray, np.ndarray]:
        """Every pair a query checks, as (robot object [P], other [P]: object >= 0 or
        ~obstacle < 0): the self pairs first, then each moving object against each obstacle
        (the column order of ``pair_lower_bounds``)."""
        pairs = np.asarray(self.self_pairs, dtype=np.int64).reshape(-1, 2)
        moving, n_obs = self._filter.moving, len(self.obstacles)
        return (np.concatenate([pairs[:, 0], np.repeat(moving, n_obs)]),
                np.concatenate([pairs[:, 1], np.tile(~np.arange(n_obs), len(moving))]))

    def pair_has_cylinder(self) -> np.ndarray:
        """bool [P] (``checked_pairs`` order): a cylinder is in the pair. FCL's distances of
        cylinders to cylinders and boxes come out up to 0.5 mm too large (GJK on the curved
        surface), so the proof of a segment gives them a wider margin."""
        first, other = self.checked_pairs()
        kinds = np.array(self._shape_kind + [ob.shape for ob in self.obstacles], dtype=object)
        second = np.where(other >= 0, other, len(self._shape_kind) + ~other)
        return (kinds[first] == "cylinder") | (kinds[second] == "cylinder")

    def pair_lower_bounds(self, poses: np.ndarray) -> np.ndarray:
        """Lower bounds (m, clamped at 0) of the distance of every ``checked_pairs`` pair from
        bounding spheres and boxes, [N, P], for object poses [N, M, 4, 4]."""
        self_gap, scene_gap = self._filter.gaps(poses)
        return np.maximum(np.concatenate([self_gap, scene_gap.reshape(len(poses), -1)], 1), 0.0)

    def sphere_lower_bounds(self, poses: np.ndarray, config: np.ndarray, pair: np.ndarray
                            ) -> np.ndarray:
        """Lower bounds (m, clamped at 0) from the covering spheres of ``checked_pairs`` pair
        ``pair[i]`` at configuration ``config[i]`` of the object poses [N, M, 4, 4]; [I].
        Tighter than ``pair_lower_bounds`` where the shapes are not round, dearer per pair:
        the second level of the segment proof."""
        first, other = self.checked_pairs()
        pair = np.asarray(pair, dtype=np.int64)
        gap = self.spheres.pair_gaps(poses, config, first[pair], other[pair])
        return np.maximum(gap.cpu().numpy(), 0.0)

    def pair_distances(self, poses: np.ndarray, config: np.ndarray, first: np.ndarray,
                       other: np.ndarray) -> np.ndarray:
        """FCL distance (m; 0 in contact or overlap) of robot object ``first[i]`` to object
        ``other[i]`` (>= 0) or obstacle ``~other[i]`` (< 0), both placed at configuration
        ``config[i]`` of the object poses [N, M, 4, 4]; [I]."""
        out = np.zeros(len(config))
        objs, scene, req = self._objects, self._scene, fcl.DistanceRequest()
        placed = [-1] * len(objs)
        for i in np.argsort(config, kind="stable").tolist():
            n, a, b = int(config[i]), int(first[i]), int(other[i])
            for m in (a, b) if b >= 0 else (a,):
                if placed[m] != n:
                    pose = poses[n, m]
                    objs[m].setTransform(fcl.Transform(pose[:3, :3], pose[:3, 3]))
                    placed[m] = n
            d = fcl.distance(objs[a], objs[b] if b >= 0 else scene[~b], req, fcl.DistanceResult())
            out[i] = max(d, 0.0)
        return out

    def colliding_pairs(self, q: np.ndarray) -> list[tuple[str, str]]:
        """All (link, obstacle or link) pairs in collision at one configuration q [dof]."""
        self._place(self.object_poses(np.atleast_2d(q))[0])
        pairs = []
        for i, obj in enumerate(self._objects):
            link = self.links[self._owner[i]]
            for ob, sobj in zip(self.obstacles, self._scene, strict=True):
                if fcl.collide(obj, sobj, self._collision_request, fcl.CollisionResult()):
                    pairs.append((link, ob.name))
        for i, j in self.self_pairs:
            if fcl.collide(self._objects[i], self._objects[j], self._collision_request,
                           fcl.CollisionResult()):
                pairs.append((self.links[self._owner[i]], self.links[self._owner[j]]))
        return list(dict.fromkeys(pairs))

    def clearance(self, q: np.ndarray, scene_only: bool = False) -> Clearance:
        """Minimum distance with witness points and the pair it belongs to. q: [N, dof]
        (``chunk_size`` configurations at a time); ``scene_only``: to the scene's obstacles,
        leaving the self-collision pairs out."""
        q = np.asarray(q)
        chunk = check_chunk(self.chunk_size)
        if q.ndim != 2 or len(q) <= chunk:
            return self._clearance(q, scene_only)
        return Clearance.concatenate([self._clearance(q[s], scene_only)
                                      for s in chunk_slices(len(q), chunk)])

    def _clearance(self, q: np.ndarray, scene_only: bool = False) -> Clearance:
        poses = self.object_poses(q)
        n_cfg = len(poses)
        dist = np.full(n_cfg, np.inf)
        p_link, p_other = np.zeros((n_cfg, 3)), np.zeros((n_cfg, 3))
        link, other = np.empty(n_cfg, dtype=object), np.empty(n_cfg, dtype=object)
        other_is_link = np.zeros(n_cfg, dtype=bool)
        for n, pose in enumerate(poses):
            self._place(pose)
            best = _Best(self._distance_request)
            if self._scene:
                self._robot_manager.distance(self._scene_manager, best, _distance_callback)
            for i, j in () if scene_only else self.self_pairs:
                if best.distance <= 0:
                    break
                _distance_callback(self._objects[i], self._objects[j], best)
            if best.result is None:  # no scene and no self pairs: unbounded clearance
                continue
            res = best.result
            (name1, robot1), (name2, robot2) = (self._label[id(res.o1)], self._label[id(res.o2)])
            p1, p2 = res.nearest_points
            if not robot1:  # put the robot side first
                (name1, robot1, p1), (name2, robot2, p2) = (name2, robot2, p2), (name1, robot1, p1)
            dist[n] = max(best.distance, 0.0)
            p_link[n], p_other[n] = p1, p2
            link[n], other[n], other_is_link[n] = name1, name2, robot2
        return Clearance(dist, p_link, p_other, link, other, other_is_link)

    def clearance_gradient(self, q: np.ndarray, scene_only: bool = False
                           ) -> tuple[np.ndarray, np.ndarray]:
        """Clearance [N] and its gradient with respect to q, [N, dof] (``scene_only``: as
        ``clearance``).

        ∇_q d = J_a(p_a)ᵀ n − J_b(p_b)ᵀ n with n = (p_a − p_b) / |p_a − p_b|, J the Jacobians of
        the witness points on their links (J_b = 0 for an obstacle). Rows where the distance is
        0 (contact) or unbounded have NaN gradients. ``chunk_size`` configurations at a time.
        """
        q = np.atleast_2d(np.asarray(q, dtype=np.float64))
        chunk = check_chunk(self.chunk_size)
        if len(q) <= chunk:
            return self._clearance_gradient(q, scene_only)
        parts = [self._clearance_gradient(q[s], scene_only) for s in chunk_slices(len(q), chunk)]
        return (np.concatenate([d for d, _ in parts]), np.concatenate([g for _, g in parts]))

    def _clearance_gradient(self, q: np.ndarray, scene_only: bool = False
                            ) -> tuple[np.ndarray, np.ndarray]:
        c = self._clearance(q, scene_only)
        grad = np.full(q.shape, np.nan)
        diff = c.point_link - c.point_other
        norm = np.linalg.norm(diff, axis=1)
        ok = np.isfinite(c.distance) & (norm > 0)
        normal = np.zeros_like(diff)
        normal[ok] = diff[ok] / norm[ok, None]
        grad[ok] = 0.0
        link_t = self.kinematics.link_poses(q, list(self.links))  # [N, L, 4, 4]
        for side, points, sign in (("link", c.point_link, 1.0), ("other", c.point_other, -1.0)):
            names = c.link if side == "link" else c.other
            for k, name in enumerate(self.links):
                rows = ok & (names == name)
                if side == "other":
                    rows &= c.other_is_link
                if not rows.any():
                    continue
                inv = np.linalg.inv(link_t[rows, k])
                local = np.einsum("nij,nj->ni", inv[:, :3, :3], points[rows]) + inv[:, :3, 3]
                jac = self.kinematics.point_jacobian(q[rows], name, local)  # [n, 3, dof]
                grad[rows] += sign * np.einsum("nij,ni->nj", jac, normal[rows])
        return c.distance, grad

    # --- the placed geometry, for reference checks outside the class --------------------
    def placed(self, q: np.ndarray) -> PlacedGeometry:
        """The FCL objects placed at one configuration q [dof] (reference implementations
        that test every pair on its own use it: experiments/collision_reference.py)."""
        self._place(self.object_poses(np.atleast_2d(q))[0])
        return PlacedGeometry(
            robot=tuple((self.links[k], obj, m) for obj, k, m in
                        zip(self._objects, self._owner, self._moving, strict=True)),
            scene=tuple((ob.name, obj) for ob, obj in zip(self.obstacles, self._scene,
                                                          strict=True)),
            self_pairs=tuple(self.self_pairs), adjacent=frozenset(self._adjacent),
            disabled=frozenset(self.disabled))


def _primitive(ob: Obstacle, box: tuple[np.ndarray, np.ndarray]) -> ScenePrimitive:
    """An obstacle as an exact primitive; a mesh obstacle by its bounding box (centre, half
    extents in its frame) ``box``."""
    if ob.shape != "mesh":
        return ScenePrimitive(ob.shape, ob.params, ob.pose())
    offset = np.eye(4)
    offset[:3, 3] = box[0]
    return ScenePrimitive("box", tuple(2.0 * box[1]), ob.pose() @ offset)


def _moving_links(model: UrdfModel, active: set[str]) -> set[str]:
    """Links below at least one active joint."""
    joint_of = {j.child: j.name for j in model.urdf.robot.joints}
    moving = set()
    for link in model.collision_links:
        up = link
        while up in joint_of:
            if joint_of[up] in active:
                moving.add(link)
                break
            up = model.parent_link[up]
    return moving
