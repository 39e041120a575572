"""Robot collision queries on coal (the maintained FCL fork): in collision, pair distances and
clearance with witness points.

One configuration at a time in C++ (robot/pinocchio_scene.py): pinocchio's forward kinematics
and coal's checks of the project's pair list behind an AABB broad phase, a few microseconds of
Python per configuration; ``in_collision`` uses it for every batch (it beat the batched torch
broad phase + per-pair loop at every batch size, experiments/trust/bench_backends.py). Object poses
for the bounds of the segment proof come from pinocchio too, whatever the batch (as fast as one
batched pytorch-kinematics call from 64 configurations on, 30x faster for one, and the same
numbers however a query is cut into batches); pytorch-kinematics stays for the Jacobians of the
clearance gradient and everything differentiable. Self-collision checks the explicit list
of allowed link pairs (non-adjacent, not disabled by the SRDF). Overlapping shapes report a
distance <= 0 (coal gives the penetration of convex pairs as a negative distance): clearance is
clamped at 0 and means "in contact or colliding".
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, fields

import coal
import numpy as np

from cspace_geodesic.core.cache import default_cache_dir
from cspace_geodesic.core.chunking import DEFAULT_CHUNK, check_chunk, chunk_slices, map_rows
from cspace_geodesic.core.errors import InputError, as_points
from cspace_geodesic.robot.broad_phase import SphereFilter, bounding_box, bounding_sphere
from cspace_geodesic.robot.containment import Containment, SolidShape, solid_shape
from cspace_geodesic.robot.kinematics import Kinematics
from cspace_geodesic.robot.link_spheres import (
    DEFAULT_SPHERES,
    ShapeSpheres,
    cached_shape_spheres,
    check_containment,
)
from cspace_geodesic.robot.motion_bound import object_motion_radii
from cspace_geodesic.robot.obstacle import Obstacle
from cspace_geodesic.robot.pinocchio_scene import GJK_TOLERANCE, PinocchioScene
from cspace_geodesic.robot.scene import (
    checked_mesh,
    coal_geometry,
    is_hollow,
    load_mesh,
    obstacle_meshes,
    scene_geometries,
)
from cspace_geodesic.robot.sphere_checker import ScenePrimitive, SphereChecker
from cspace_geodesic.robot.urdf_model import UrdfModel


def _transform(pose: np.ndarray) -> coal.Transform3s:
    return coal.Transform3s(pose[:3, :3], pose[:3, 3])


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


class RobotCollision:
    """Collision geometry of a robot's links (from its URDF) and of a scene, in coal."""

    def __init__(self, model: UrdfModel, kinematics: Kinematics, obstacles: tuple[Obstacle, ...],
                 disabled: set[frozenset[str]], travel: dict[str, float],
                 fixed: dict[str, float] | None = None) -> None:
        """``travel``: the largest |value| of each prismatic joint in forward kinematics (for
        the motion bound, robot/motion_bound.py); ``fixed``: the values the joints that are not
        active are held at (pinocchio's model locks them there; default 0)."""
        self.kinematics = kinematics
        self._collision_request = coal.CollisionRequest()
        self._collision_request.gjk_tolerance = GJK_TOLERANCE
        self.chunk_size = DEFAULT_CHUNK
        """Configurations per chunk of ``in_collision``, ``clearance`` and
        ``clearance_gradient``: their memory is bounded whatever the batch."""
        moving = _moving_links(model, set(kinematics.active))
        self.static_links = tuple(k for k in model.collision_links if k not in moving)
        """Links no active joint moves (e.g. the base): checked once, at construction."""
        self.links = model.collision_links
        """Links with collision geometry, [L]."""
        self.shapes = model.shapes
        """The URDF's collision shapes, one per robot collision object, [M]."""
        meshes: dict[tuple[str, tuple[float, ...]], object] = {}
        self._geometry: list[coal.CollisionGeometry] = []  # per robot object, [M]
        self._owner: list[int] = []  # link index of each object
        origins, spheres = [], []
        solids: list[SolidShape] = []  # per robot object, then per obstacle
        self.object_spheres: list[ShapeSpheres] = []
        """Covering spheres of each robot object (object frame, robot/link_spheres.py), [M]."""
        self._shape_kind: list[str] = []  # box | sphere | cylinder | mesh, per object
        for s in model.shapes:
            mesh = None
            if s.shape == "mesh":
                key = (str(s.mesh_file), s.params)
                if key not in meshes:
                    meshes[key] = load_mesh(s.mesh_file, s.params, f"link {s.link!r}")
                mesh = meshes[key]
            self._geometry.append(coal_geometry(s.shape, s.params, mesh,
                                                f"{s.mesh_file} (link {s.link!r})"))
            solids.append(solid_shape(s.shape, s.params, mesh,
                                      mesh is not None and is_hollow(mesh)))
            self._owner.append(self.links.index(s.link))
            origins.append(s.origin)
            # the spheres bound what coal tests: a convex hull where coal holds one
            checked = None if mesh is None else checked_mesh(mesh)
            spheres.append(bounding_sphere(s.shape, s.params, checked))
            cover = cached_shape_spheres(s.shape, s.params, checked, DEFAULT_SPHERES,
                                         default_cache_dir())
            if not check_containment(s.shape, s.params, cover, checked):
                raise InputError(f"{model.path}: link {s.link!r}: its covering spheres do not "
                                 f"contain its {s.shape} (a bug in robot/link_spheres.py)")
            self.object_spheres.append(cover)
            self._shape_kind.append(s.shape)
        self._origins = np.stack(origins) if origins else np.zeros((0, 4, 4))
        self.obstacles = obstacles
        scene_meshes = obstacle_meshes(obstacles)
        self._scene = scene_geometries(obstacles, scene_meshes)
        solids += [solid_shape(ob.shape, ob.params, m, m is not None and is_hollow(m))
                   for ob, m in zip(obstacles, scene_meshes, strict=True)]
        self._scene_at = [_transform(ob.pose()) for ob in obstacles]
        self._moving = [self.links[k] in moving for k in self._owner]
        adjacent = model.adjacent_pairs()
        self.adjacent = adjacent
        """Link pairs joined by a joint (never checked)."""
        self.disabled = disabled
        """Link pairs skipped in self-collision because the SRDF disables them."""
        self.self_pairs: list[tuple[int, int]] = []
        """Object index pairs checked for self-collision."""
        for i in range(len(self._geometry)):
            for j in range(i + 1, len(self._geometry)):
                a, b = self.links[self._owner[i]], self.links[self._owner[j]]
                pair = frozenset((a, b))
                moves = self._moving[i] or self._moving[j]
                if moves and a != b and pair not in adjacent and pair not in disabled:
                    self.self_pairs.append((i, j))
        boxes = [bounding_box(ob.shape, ob.params, m)
                 for ob, m in zip(obstacles, scene_meshes, strict=True)]
        self._filter = SphereFilter(
            centers=[c for c, _ in spheres], radii=[r for _, r in spheres],
            moving=[k for k, m in enumerate(self._moving) if m], pairs=self.self_pairs,
            box_poses=[ob.pose() for ob in obstacles], box_centers=[c for c, _ in boxes],
            box_halves=[h for _, h in boxes])
        """One bounding sphere per object against the obstacles' bounding boxes
        (robot/broad_phase.py): the first lower bound of ``pair_lower_bounds``."""
        self.spheres = SphereChecker(
            self.object_spheres, self._filter.moving, self.self_pairs,
            [_primitive(ob, box) for ob, box in zip(obstacles, boxes, strict=True)])
        """Covering spheres against exact primitives, batched in torch (robot/sphere_checker.py)."""
        first, other = self.checked_pairs()
        self.pinocchio = PinocchioScene(
            kinematics.urdf, kinematics.active, dict(fixed or {}),
            [(self.links[k], o, g) for k, o, g in zip(self._owner, self._origins, self._geometry,
                                                      strict=True)],
            [(ob.name, ob.pose(), g) for ob, g in zip(obstacles, self._scene, strict=True)],
            first, other, solids)
        self._solids = solids
        """The robot and scene in pinocchio + coal, one configuration at a time in C++
        (robot/pinocchio_scene.py); its pair ``p`` is ``checked_pairs`` pair ``p``."""
        self.static_collisions = self._static_check()
        """(static link, obstacle) pairs that collide in every configuration."""
        hierarchy = np.array([isinstance(g, coal.BVHModelBase)
                              for g in [*self._geometry, *self._scene]], dtype=bool)
        self.pair_has_hierarchy = hierarchy[first] | hierarchy[
            np.where(other >= 0, other, len(self._geometry) + ~other)]
        """bool [P] (``checked_pairs`` order): a triangle hierarchy (a mesh that is not its own
        convex hull) is in the pair, whose exact distances (about 70–100 µs) cost enough for the
        covering spheres to pay; primitives and convex meshes (5–10 µs) go straight to coal
        (experiments/trust/bench_backends.py)."""
        self.two_level = True
        """Certification's first level is ``spheres`` (False: the single bounding spheres of
        ``_filter`` only, the code before issue 16; the answers are coal's either way)."""
        self.motion_radii = object_motion_radii(
            model, kinematics.active, travel, [self.links[k] for k in self._owner], self._origins,
            np.array([c for c, _ in spheres]).reshape(-1, 3), np.array([r for _, r in spheres]))
        """[M, dof]: along a segment a → b, object m moves at most |b − a| @ motion_radii[m]
        metres (robot/motion_bound.py)."""

    def _static_check(self) -> list[tuple[str, str]]:
        static = [k for k, m in enumerate(self._moving) if not m]
        if not static or not self._scene:
            return []
        poses = self.object_poses(np.zeros((1, self.kinematics.dof)))[0]
        hits = []
        for k in static:
            at = _transform(poses[k])
            for ob, geom, ob_at in zip(self.obstacles, self._scene, self._scene_at, strict=True):
                if coal.collide(self._geometry[k], at, geom, ob_at, self._collision_request,
                                coal.CollisionResult()):
                    hits.append((self.links[self._owner[k]], ob.name))
        # a static link inside a closed non-convex mesh obstacle, or one inside such a link
        n_obj = len(self._geometry)
        first = np.repeat(static, len(self.obstacles))
        second = np.tile(np.arange(len(self.obstacles)) + n_obj, len(static))
        placements = np.concatenate([poses, np.stack([ob.pose() for ob in self.obstacles])])
        for p in Containment(self._solids, first, second).contained(placements).tolist():
            hits.append((self.links[self._owner[first[p]]],
                         self.obstacles[second[p] - n_obj].name))
        return list(dict.fromkeys(hits))

    @contextmanager
    def levels(self, two_level: bool) -> Iterator[None]:
        """``two_level`` for the duration of a ``with`` block, then the previous setting (how
        the benchmarks and tests run the certification before issue 16 beside today's)."""
        previous, self.two_level = self.two_level, two_level
        try:
            yield
        finally:
            self.two_level = previous

    # --- placing the robot ---------------------------------------------------------------
    def object_poses(self, q: np.ndarray) -> np.ndarray:
        """World pose of every robot collision object, [N, M, 4, 4] (pinocchio)."""
        return self.pinocchio.object_poses(as_points(q, self.kinematics.dof, "configurations"))

    # --- queries -------------------------------------------------------------------------
    def in_collision(self, q: np.ndarray) -> np.ndarray:
        """Whether each configuration collides with the scene or itself. q: [N, dof] -> [N].
        Each configuration in C++ (pinocchio FK, coal's AABB broad phase, then the exact test
        of the checked pairs whose boxes overlap, stopping at the first hit), ``chunk_size`` at
        a time."""
        return map_rows(self.pinocchio.in_collision, check_chunk(self.chunk_size),
                        as_points(q, self.kinematics.dof, "configurations"))

    def checked_pairs(self) -> tuple[np.ndarray, np.ndarray]:
        """Every pair a query checks, as (robot object [P], other [P]: object >= 0 or
        ~obstacle < 0): the self pairs first, then each moving object against each obstacle
        (the column order of ``pair_lower_bounds``)."""
        pairs = np.asarray(self.self_pairs, dtype=np.int64).reshape(-1, 2)
        moving, n_obs = self._filter.moving, len(self.obstacles)
        return (np.concatenate([pairs[:, 0], np.repeat(moving, n_obs)]),
                np.concatenate([pairs[:, 1], np.tile(~np.arange(n_obs), len(moving))]))

    def pair_has_cylinder(self) -> np.ndarray:
        """bool [P] (``checked_pairs`` order): a cylinder is in the pair. Distances of
        cylinders to cylinders and boxes from GJK on the curved surface can come out slightly
        too large, so the proof of a segment gives them a wider margin."""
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

    def pair_distances(self, q: np.ndarray, config: np.ndarray, pair: np.ndarray
                       ) -> np.ndarray:
        """coal distance (m; 0 in contact or overlap) of ``checked_pairs`` pair ``pair[i]`` at
        configuration ``q[config[i]]`` (q: [N, dof]), placed by pinocchio; [I]."""
        q = np.asarray(q, dtype=np.float64)
        return np.maximum(self.pinocchio.pair_distances(q, config, pair), 0.0)

    def colliding_pairs(self, q: np.ndarray) -> list[tuple[str, str]]:
        """All (link, obstacle or link) pairs in collision at one configuration q [dof]."""
        q = np.asarray(q, dtype=np.float64).reshape(-1)
        first, other = self.checked_pairs()
        pairs = []
        for p in self.pinocchio.colliding_pairs(q).tolist():
            a, b = int(first[p]), int(other[p])
            pairs.append((self.links[self._owner[a]],
                          self.links[self._owner[b]] if b >= 0 else self.obstacles[~b].name))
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
        """Per configuration, the pairs in increasing order of their bounding-volume lower
        bound, coal's exact distance of each until the next bound is no smaller than the least
        distance found (branch and bound: the minimum over every pair, with few exact ones)."""
        q = as_points(q, self.kinematics.dof, "configurations")
        n_cfg = len(q)
        dist = np.full(n_cfg, np.inf)
        p_link, p_other = np.zeros((n_cfg, 3)), np.zeros((n_cfg, 3))
        link, other_name = np.empty(n_cfg, dtype=object), np.empty(n_cfg, dtype=object)
        other_is_link = np.zeros(n_cfg, dtype=bool)
        first, other = self.checked_pairs()
        n_self = len(self.self_pairs)
        pairs = np.arange(len(first))
        bounds = self.pair_lower_bounds(self.object_poses(q))
        if scene_only:
            pairs, bounds = pairs[n_self:], bounds[:, n_self:]
        if not len(pairs):  # no scene and no self pairs: unbounded clearance
            return Clearance(dist, p_link, p_other, link, other_name, other_is_link)
        for n in range(n_cfg):
            self.pinocchio.place(q[n])
            best, best_pair = np.inf, -1
            for k in np.argsort(bounds[n], kind="stable").tolist():
                if bounds[n, k] >= best or best <= 0:
                    break
                result = self.pinocchio.distance(int(pairs[k]))
                if result.min_distance < best:
                    best, best_pair = result.min_distance, int(pairs[k])
                    p_link[n] = result.getNearestPoint1()  # copied: pinocchio reuses results
                    p_other[n] = result.getNearestPoint2()
            a, b = int(first[best_pair]), int(other[best_pair])
            dist[n] = max(best, 0.0)
            link[n] = self.links[self._owner[a]]
            other_name[n] = self.links[self._owner[b]] if b >= 0 else self.obstacles[~b].name
            other_is_link[n] = b >= 0
        return Clearance(dist, p_link, p_other, link, other_name, other_is_link)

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
