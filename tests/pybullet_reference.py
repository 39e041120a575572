"""An independent re-check of certified paths (issue 39): pybullet (Bullet's collision, not FCL
or its fork coal) places the arm by its own forward kinematics (pybullet's URDF loader, not
pinocchio or pytorch-kinematics) and measures the signed distance of every link that an active
joint moves to every obstacle, at samples between which no point of such a link moves more
than ``MAX_TRAVEL`` (frame translation plus rotation angle times the link's reach). Bullet's
collision margin is set to 0 on every body (its default rounds box corners by 1 mm).

What is shared with the library: the URDF's collision elements as yourdfpy reads them
(robot/urdf_model.py: shape, size, origin in the link frame, mesh file) and the scene's
obstacles as the robot TOML lists them (shape, size, pose). Link meshes are Bullet concave
triangle meshes (``GEOM_FORCE_CONCAVE_TRIMESH``), not their convex hulls (the UR5's links are
far from convex): Bullet sees their surface only, so an obstacle wholly inside a link mesh is
found by a containment test (trimesh) instead. Obstacle meshes are refused (every scene
re-checked here is primitives).
"""

from __future__ import annotations

import atexit
import math
import re
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet as pb
import trimesh

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.robot.arm import Robot
from cspace_geodesic.robot.resources import resolve_mesh_uri

MAX_TRAVEL = 1e-3
"""Largest motion of any point of a moved link between two checked samples (m)."""


@dataclass(frozen=True)
class Closest:
    """The closest link-obstacle pair pybullet found along a path."""

    distance: float
    """Signed distance (m): < 0 is a link inside an obstacle, by that depth; ``CUTOFF`` when
    nothing came nearer."""
    link: str | None
    obstacle: str | None
    q: np.ndarray | None
    """The configuration [dof] where it was found."""
    samples: int
    """Configurations checked."""


CUTOFF = 0.01
"""Distances beyond this (m) are not measured (reported as CUTOFF)."""


_TMP = Path(tempfile.mkdtemp(prefix="cspace-geodesic-pybullet-"))
atexit.register(shutil.rmtree, _TMP, True)


def _urdf_for_pybullet(urdf: Path) -> str:
    """The URDF with ``package://`` mesh references made absolute (pybullet does not resolve
    ROS packages), written to a temporary folder removed at exit; its path."""
    text = urdf.read_text()

    def absolute(m: re.Match[str]) -> str:
        try:
            return f'filename="{resolve_mesh_uri(m.group(1), urdf)}"'
        except InputError:  # a mesh the loader is told to ignore (visuals) may stay as it is
            return m.group(0)

    out = _TMP / f"{len(list(_TMP.iterdir()))}-{urdf.name}"
    out.write_text(re.sub(r'filename="([^"]+)"', absolute, text))
    return str(out)


def _box_corners(shape: str, params: tuple[float, ...]) -> np.ndarray:
    """The 8 corners [8, 3] of a primitive's bounding box in its own frame (box, sphere,
    cylinder of (radius, length) along z): points whose convex hull holds the shape."""
    if shape == "box":
        half = np.asarray(params) / 2
    elif shape == "sphere":
        half = np.full(3, params[0])
    else:
        half = np.array([params[0], params[0], params[1] / 2])
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
    return signs * half


def _quat(matrix: np.ndarray) -> list[float]:
    """Rotation matrix [3, 3] -> quaternion (x, y, z, w)."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(matrix).as_quat().tolist()


class PybulletScene:
    """One robot in its scene, in a pybullet DIRECT client of its own."""

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        self.client = pb.connect(pb.DIRECT)
        c = self.client
        self.arm = pb.loadURDF(_urdf_for_pybullet(robot.config.urdf), useFixedBase=True,
                               flags=pb.URDF_IGNORE_COLLISION_SHAPES
                               | pb.URDF_IGNORE_VISUAL_SHAPES,
                               physicsClientId=c)
        self.joint_index, self.link_index = {}, {}
        for j in range(pb.getNumJoints(self.arm, physicsClientId=c)):
            info = pb.getJointInfo(self.arm, j, physicsClientId=c)
            self.joint_index[info[1].decode()] = j
            self.link_index[info[12].decode()] = j
        moved = self._moved_links()
        self.shapes = []  # (link, body, (position, quaternion) of the shape in the link frame)
        self.meshes = {}  # body -> the link mesh (trimesh, in the body's frame), for containment
        reach: dict[str, float] = {}
        for s in robot.model.shapes:
            if s.link not in moved:
                continue
            body = self._body(s.shape, s.params, s.mesh_file)
            self.shapes.append((s.link, body, (s.origin[:3, 3].tolist(),
                                               _quat(s.origin[:3, :3]))))
            if s.shape == "mesh":
                self.meshes[body] = trimesh.load(str(s.mesh_file), force="mesh").apply_scale(
                    s.params)
                corners = np.asarray(self.meshes[body].vertices)
            else:
                corners = _box_corners(s.shape, s.params)
            placed = corners @ s.origin[:3, :3].T + s.origin[:3, 3]
            reach[s.link] = max(reach.get(s.link, 0.0), float(np.linalg.norm(placed,
                                                                             axis=1).max()))
        self.reach = reach
        """Per link: the farthest any point of its shapes lies from the link frame's origin (m)."""
        names = list(reach)  # the moved links with shapes, in the order of self.shapes
        self._link_list = [self.link_index[n] for n in names]
        self._shape_link = [names.index(link) for link, _, _ in self.shapes]
        self._reach = np.array([reach[n] for n in names])
        for joint, value in robot.fixed.items():  # held joints: posed once, never reset
            pb.resetJointState(self.arm, self.joint_index[joint], value, physicsClientId=c)
        self.obstacles = []  # (name, body)
        self._obstacle_boxes = []  # Bullet's AABB of each obstacle (they do not move)
        for ob in robot.config.obstacles:
            if ob.shape == "mesh":
                raise ValueError(f"obstacle {ob.name!r} is a mesh: pybullet_reference re-checks "
                                 f"primitive scenes only")
            self.add_obstacle(ob.name, ob.shape, ob.params, ob.position, ob.quaternion)

    def add_obstacle(self, name: str, shape: str, params: tuple[float, ...],
                     position, quaternion=(0.0, 0.0, 0.0, 1.0)) -> None:
        """One more primitive obstacle (box, sphere, cylinder), posed in the world."""
        body = self._body(shape, params, None)
        pb.resetBasePositionAndOrientation(body, list(position), list(quaternion),
                                           physicsClientId=self.client)
        self.obstacles.append((name, body))
        self._obstacle_boxes.append(pb.getAABB(body, physicsClientId=self.client))

    def _moved_links(self) -> set[str]:
        """Links downstream of an active joint (the URDF tree, as pybullet read it)."""
        c, moved = self.client, set()
        active = {self.joint_index[j] for j in self.robot.config.joints}
        for j in range(pb.getNumJoints(self.arm, physicsClientId=c)):
            k = j
            while k >= 0:
                if k in active:
                    moved.add(pb.getJointInfo(self.arm, j, physicsClientId=c)[12].decode())
                    break
                k = pb.getJointInfo(self.arm, k, physicsClientId=c)[16]  # parent link index
        return moved

    def _body(self, shape: str, params: tuple[float, ...], mesh: Path | None) -> int:
        """A static body of one shape, with Bullet's collision margin set to 0 (with its default
        of 1 mm, box corners and edges are rounded: a 1.3 mm corner penetration read 0.6 mm)."""
        c = self.client
        body = pb.createMultiBody(baseMass=0, baseCollisionShapeIndex=self._shape(
            shape, params, mesh), physicsClientId=c)
        pb.changeDynamics(body, -1, collisionMargin=0.0, physicsClientId=c)
        return body

    def _shape(self, shape: str, params: tuple[float, ...], mesh: Path | None) -> int:
        c = self.client
        if shape == "box":
            return pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[p / 2 for p in params],
                                           physicsClientId=c)
        if shape == "sphere":
            return pb.createCollisionShape(pb.GEOM_SPHERE, radius=params[0], physicsClientId=c)
        if shape == "cylinder":
            return pb.createCollisionShape(pb.GEOM_CYLINDER, radius=params[0], height=params[1],
                                           physicsClientId=c)
        return pb.createCollisionShape(pb.GEOM_MESH, fileName=str(mesh), meshScale=list(params),
                                       flags=pb.GEOM_FORCE_CONCAVE_TRIMESH, physicsClientId=c)

    def _frames(self, q: np.ndarray) -> list[tuple]:
        """Pose the arm's joints at q [dof]; the link frames (position, quaternion) of the
        shapes' links (pybullet's forward kinematics)."""
        c = self.client
        for joint, value in zip(self.robot.config.joints, q, strict=True):
            pb.resetJointState(self.arm, self.joint_index[joint], float(value),
                               physicsClientId=c)
        states = pb.getLinkStates(self.arm, self._link_list, computeForwardKinematics=True,
                                  physicsClientId=c)
        return [(st[4], st[5]) for st in states]

    def _poses(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The link frames at q [dof]: positions [L, 3] and unit quaternions [L, 4]."""
        frames = self._frames(q)
        return np.array([f[0] for f in frames]), np.array([f[1] for f in frames])

    def _travel(self, a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray]
                ) -> float:
        """A bound on how far any point of any link's shapes moves between two poses of the
        arm (``_poses``): per link |Δp| + reach · rotation angle (m)."""
        dp = np.linalg.norm(b[0] - a[0], axis=1)
        cos_half = np.clip(np.abs(np.sum(a[1] * b[1], axis=1)), 0.0, 1.0)
        return float(np.max(dp + self._reach * 2.0 * np.arccos(cos_half)))

    def set(self, q: np.ndarray) -> None:
        """Pose the arm and its collision bodies at q [dof]."""
        frames = self._frames(q)
        for (_, body, (pos, quat)), k in zip(self.shapes, self._shape_link, strict=True):
            wp, wq = pb.multiplyTransforms(*frames[k], pos, quat)
            pb.resetBasePositionAndOrientation(body, wp, wq, physicsClientId=self.client)

    def _pairs(self, cutoff: float):
        """(link, body, obstacle name, obstacle body) whose bounding boxes, grown by
        ``cutoff``, overlap at the current pose (Bullet's own AABBs)."""
        for link, body, _ in self.shapes:
            lo, hi = pb.getAABB(body, physicsClientId=self.client)
            for (name, ob), (olo, ohi) in zip(self.obstacles, self._obstacle_boxes, strict=True):
                if all(lo[i] - cutoff <= ohi[i] and olo[i] <= hi[i] + cutoff for i in range(3)):
                    yield link, body, name, ob

    def closest(self, q: np.ndarray) -> tuple[float, str | None, str | None]:
        """(signed distance (m), link, obstacle) of the closest link-obstacle pair at q [dof];
        (``CUTOFF``, None, None) when none is nearer. A concave link mesh is a surface to
        Bullet, so an obstacle wholly inside one touches nothing: that case (the obstacle's
        bounding box inside the link's, its centre inside the mesh by trimesh's test) is
        reported as a penetration of depth ``CUTOFF``."""
        self.set(q)
        best: tuple[float, str | None, str | None] = (CUTOFF, None, None)
        for link, body, name, ob in self._pairs(CUTOFF):
            for pt in pb.getClosestPoints(body, ob, distance=CUTOFF, physicsClientId=self.client):
                if pt[8] < best[0]:
                    best = (pt[8], link, name)
            if body in self.meshes and self._inside(body, ob):
                best = (-CUTOFF, link, name)
        return best

    def _inside(self, body: int, ob: int) -> bool:
        """Whether obstacle ``ob`` lies wholly inside link mesh ``body`` (as posed now)."""
        c = self.client
        lo, hi = pb.getAABB(body, physicsClientId=c)
        olo, ohi = pb.getAABB(ob, physicsClientId=c)
        if not all(lo[i] <= olo[i] and ohi[i] <= hi[i] for i in range(3)):
            return False
        pos, quat = pb.getBasePositionAndOrientation(body, physicsClientId=c)
        centre, _ = pb.getBasePositionAndOrientation(ob, physicsClientId=c)
        inv_pos, inv_quat = pb.invertTransform(pos, quat)
        local, _ = pb.multiplyTransforms(inv_pos, inv_quat, centre, [0, 0, 0, 1])
        return bool(self.meshes[body].contains([local])[0])

    def samples(self, path: np.ndarray) -> np.ndarray:
        """Configurations along ``path`` [K, dof] (straight joint-space segments), between
        two consecutive ones no point of any moved link moving more than ``MAX_TRAVEL``
        (bounded by ``_travel``: frame translation plus rotation times the link's reach)."""
        path = np.asarray(path, dtype=np.float64)
        out = [path[:1]]
        for a, b in zip(path[:-1], path[1:], strict=True):
            n = max(1, math.ceil(self._travel(self._poses(a), self._poses(b)) / MAX_TRAVEL))
            while True:
                qs = a + np.linspace(0.0, 1.0, n + 1)[:, None] * (b - a)
                poses = [self._poses(q) for q in qs]
                if max(self._travel(u, v) for u, v in zip(poses[:-1], poses[1:],
                                                          strict=True)) <= MAX_TRAVEL:
                    break
                n *= 2
            out.append(qs[1:])
        return np.concatenate(out)

    def closest_along(self, path: np.ndarray) -> Closest:
        """The closest link-obstacle pair along ``path`` [K, dof], sampled by ``samples``."""
        qs = self.samples(path)
        best = Closest(CUTOFF, None, None, None, len(qs))
        for q in qs:
            d, link, name = self.closest(q)
            if d < best.distance:
                best = Closest(d, link, name, np.array(q, dtype=float), len(qs))
        return best

    def close(self) -> None:
        pb.disconnect(physicsClientId=self.client)
