"""What collision checking needs from a URDF (parsed with yourdfpy) and an SRDF.

Per link: its collision shapes with their local poses; the kinematic adjacency of links that
carry geometry; the SRDF's disabled collision pairs.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yourdfpy

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.robot.resources import resolve_mesh_uri


@dataclass(frozen=True)
class CollisionShape:
    """One ``<collision>`` element of a link."""

    link: str
    """Link the shape is fixed to."""
    shape: str
    """box | sphere | cylinder | mesh."""
    params: tuple[float, ...]
    """box: sizes; sphere: (radius,); cylinder: (radius, length); mesh: scale xyz."""
    origin: np.ndarray
    """Pose of the shape in the link frame, [4, 4]."""
    mesh_file: Path | None = None
    """Resolved mesh file for meshes."""


@dataclass(frozen=True)
class UrdfModel:
    """A URDF's joints, collision shapes and link tree."""

    path: Path
    """The URDF file."""
    urdf: yourdfpy.URDF
    """The parsed model (no meshes loaded)."""
    shapes: tuple[CollisionShape, ...]
    """All collision shapes, grouped by link in URDF order."""
    parent_link: dict[str, str]
    """Parent link of each non-root link."""

    @property
    def collision_links(self) -> tuple[str, ...]:
        """Links with at least one collision shape, in URDF order."""
        return tuple(dict.fromkeys(s.link for s in self.shapes))

    def joint_limits(self, joint: str) -> tuple[float, float] | None:
        """(lower, upper) from the URDF, or None when it has none (continuous joints)."""
        j = self.urdf.joint_map[joint]
        if j.limit is None or j.limit.lower is None or j.limit.upper is None \
                or j.type == "continuous":
            return None
        return float(j.limit.lower), float(j.limit.upper)

    def joint_velocity(self, joint: str) -> float | None:
        """The URDF's velocity limit (rad/s or m/s), or None when it gives none (or 0)."""
        j = self.urdf.joint_map[joint]
        v = None if j.limit is None else j.limit.velocity
        return float(v) if v else None

    def movable_joints(self) -> list[str]:
        """Names of revolute, prismatic and continuous joints, in URDF order."""
        return [j.name for j in self.urdf.robot.joints
                if j.type in ("revolute", "prismatic", "continuous")]

    def adjacent_pairs(self) -> set[frozenset[str]]:
        """Pairs of geometry-carrying links joined by a joint, looking through links without
        geometry (e.g. the Panda's link8 between link7 and the hand)."""
        carriers = set(self.collision_links)
        pairs = set()
        for link in carriers:
            up = self.parent_link.get(link)
            while up is not None and up not in carriers:
                up = self.parent_link.get(up)
            if up is not None:
                pairs.add(frozenset((link, up)))
        return pairs


def load_urdf_model(path: Path) -> UrdfModel:
    """Parse a URDF with yourdfpy and resolve its collision meshes (missing ones are errors)."""
    try:
        urdf = yourdfpy.URDF.load(str(path), build_scene_graph=False, load_meshes=False,
                                  build_collision_scene_graph=False,
                                  load_collision_meshes=False)
    except FileNotFoundError:
        raise InputError(f"{path}: URDF file not found") from None
    except Exception as exc:  # lxml and yourdfpy raise several types for malformed files
        raise InputError(f"{path}: not a valid URDF ({type(exc).__name__}: {exc})") from None
    try:  # yourdfpy ignores a <link><origin> (not URDF), pytorch-kinematics applies it
        odd = [el.get("name") for el in ET.parse(path).getroot().iter("link")
               if el.find("origin") is not None]
    except ET.ParseError as exc:
        raise InputError(f"{path}: not a valid URDF ({exc})") from None
    if odd:
        raise InputError(f"{path}: link {odd[0]!r} has an <origin> of its own, which URDF does "
                         f"not define; put the offset on its joint or its geometry")
    shapes = []
    for link in urdf.robot.links:
        for k, col in enumerate(link.collisions):
            shape = geometry_shape(link.name, col, path)
            if shape is None:
                raise InputError(f"{path}: link {link.name!r} collision {k}: geometry has no "
                                 f"box, sphere, cylinder or mesh")
            shapes.append(shape)
    parent = {j.child: j.parent for j in urdf.robot.joints}
    return UrdfModel(path=path, urdf=urdf, shapes=tuple(shapes), parent_link=parent)


def srdf_disabled_pairs(path: Path, links: set[str]) -> set[frozenset[str]]:
    """The ``<disable_collisions link1= link2=/>`` pairs of an SRDF (unknown links are errors)."""
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise InputError(f"{path}: not a valid SRDF ({exc})") from None
    pairs = set()
    for el in root.iter("disable_collisions"):
        a, b = el.get("link1"), el.get("link2")
        if a is None or b is None:
            raise InputError(f"{path}: disable_collisions needs link1 and link2 attributes")
        unknown = sorted({a, b} - links)
        if unknown:
            raise InputError(f"{path}: disable_collisions names unknown link(s) {unknown}")
        pairs.add(frozenset((a, b)))
    return pairs


def geometry_shape(link: str, element: Any, urdf_path: Path) -> CollisionShape | None:
    """The shape of one ``<collision>`` or ``<visual>`` element (yourdfpy) of ``link``, its
    mesh resolved against the URDF's location (an InputError when it cannot be); None when the
    geometry has no box, sphere, cylinder or mesh."""
    origin = np.eye(4) if element.origin is None else np.asarray(element.origin, np.float64)
    g = element.geometry
    if g.box is not None:
        return CollisionShape(link, "box", tuple(map(float, g.box.size)), origin)
    if g.sphere is not None:
        return CollisionShape(link, "sphere", (float(g.sphere.radius),), origin)
    if g.cylinder is not None:
        return CollisionShape(link, "cylinder", (float(g.cylinder.radius),
                                                 float(g.cylinder.length)), origin)
    if g.mesh is not None:
        scale = (1.0, 1.0, 1.0) if g.mesh.scale is None else tuple(
            float(s) for s in np.broadcast_to(np.asarray(g.mesh.scale, np.float64), (3,)))
        return CollisionShape(link, "mesh", scale, origin,
                              resolve_mesh_uri(g.mesh.filename, urdf_path))
    return None
