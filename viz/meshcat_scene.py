"""A robot and its scene in meshcat: link shapes posed by forward kinematics, obstacles.

Tree (under meshcat's root ``/meshcat``)::

    obstacles/<name>               one per obstacle, at its pose, in its colour
    <robot path>/<link>            a group per link: its world pose (set or animated)
    <robot path>/<link>/<k>        the link's k-th shape at its origin in the link frame

A robot is drawn with its visual meshes (``visual_shapes``) or, for translucent ghosts, with its
collision shapes, which carry no materials of their own and are small.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import meshcat
import meshcat.geometry as g
import numpy as np
from meshcat.animation import Animation

from cspace_geodesic.robot.arm import Robot
from cspace_geodesic.robot.scene import Obstacle

from .meshcat_geometry import OBSTACLE_PALETTE, RGBA, meshcat_object, phong
from .robot_geometry import LinkShape, collision_shapes, visual_shapes

GEOMETRIES = ("visual", "collision")


def robot_shapes(robot: Robot, geometry: str = "visual") -> tuple[LinkShape, ...]:
    """The shapes to draw for ``robot``: 'visual' (meshes, with fall-backs) or 'collision'."""
    if geometry not in GEOMETRIES:
        raise ValueError(f"geometry must be one of {GEOMETRIES}, got {geometry!r}")
    return visual_shapes(robot.model) if geometry == "visual" else collision_shapes(robot.model)


def draw_obstacles(vis: meshcat.Visualizer, obstacles: Sequence[Obstacle],
                   path: str = "obstacles") -> None:
    """Every obstacle at its pose, in its ``color`` (else one of ``OBSTACLE_PALETTE``)."""
    for k, ob in enumerate(obstacles):
        rgba = ob.color or OBSTACLE_PALETTE[k % len(OBSTACLE_PALETTE)]
        mesh = None if ob.mesh_file is None else Path(ob.mesh_file)
        obj, local = meshcat_object(ob.shape, ob.params, mesh, rgba)
        node = vis[f"{path}/{ob.name}"]
        node.set_object(obj)
        node.set_transform(ob.pose() @ local)


class RobotDrawing:
    """One copy of a robot under ``path``: solid (``rgba`` None: the shapes' own colours) or
    a single colour, translucent when its alpha is below 1."""

    def __init__(self, robot: Robot, path: str, geometry: str = "visual",
                 rgba: RGBA | None = None) -> None:
        self.robot = robot
        self.path = path
        self.rgba = rgba
        self.shapes = robot_shapes(robot, geometry)
        self.links = tuple(dict.fromkeys(s.link for s in self.shapes))
        """Links that carry a shape, [L]."""

    def draw(self, vis: meshcat.Visualizer) -> None:
        """Send every shape (once); poses come from ``set_configuration`` or an animation."""
        count: dict[str, int] = {}
        for s in self.shapes:
            k = count[s.link] = count.get(s.link, -1) + 1
            rgba = self.rgba if self.rgba is not None else s.rgba
            obj, local = meshcat_object(s.shape, s.params, s.mesh_file, rgba)
            node = vis[f"{self.path}/{s.link}/{k}"]
            node.set_object(obj)
            node.set_transform(s.origin @ local)

    def link_poses(self, q: np.ndarray) -> np.ndarray:
        """World poses of ``links`` for configurations q [N, dof] -> [N, L, 4, 4]."""
        return self.robot.kinematics.link_poses(q, list(self.links))

    def set_configuration(self, vis: meshcat.Visualizer, q: np.ndarray) -> None:
        """Pose the links at one configuration q [dof]."""
        poses = self.link_poses(np.asarray(q, np.float64)[None])[0]
        for link, pose in zip(self.links, poses, strict=True):
            vis[f"{self.path}/{link}"].set_transform(pose)

    def animate(self, animation: Animation, vis: meshcat.Visualizer, frames: np.ndarray) -> None:
        """Key every link at every frame: frames [F, dof], frame f at f / fps seconds."""
        poses = self.link_poses(frames)
        for f, frame_poses in enumerate(poses):
            with animation.at_frame(vis, f) as frame:
                for link, pose in zip(self.links, frame_poses, strict=True):
                    frame[f"{self.path}/{link}"].set_transform(pose)


def draw_polyline(vis: meshcat.Visualizer, path: str, points: np.ndarray, rgba: RGBA) -> None:
    """A line through points [K, 3] (world frame)."""
    r, gr, b, _ = rgba
    color = (int(255 * r) << 16) | (int(255 * gr) << 8) | int(255 * b)
    geometry = g.PointsGeometry(np.asarray(points, np.float32).T)
    vis[path].set_object(g.Line(geometry, g.LineBasicMaterial(color=color)))


def draw_marker(vis: meshcat.Visualizer, path: str, position: np.ndarray, rgba: RGBA,
                radius: float = 0.02) -> None:
    """A small sphere at ``position`` [3]."""
    vis[path].set_object(g.Mesh(g.Sphere(radius), phong(rgba)))
    pose = np.eye(4)
    pose[:3, 3] = position
    vis[path].set_transform(pose)
