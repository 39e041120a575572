"""What to draw for each link of a URDF: its visual shapes, else its collision shapes.

A link's visual mesh that cannot be found (or has a format the viewer cannot read) is a
warning naming the link; the link is then drawn with its collision geometry, or with a small
placeholder sphere when it has none. A link without any ``<visual>`` falls back to its
collision shapes quietly (that is the URDF's own convention).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.robot.urdf_model import CollisionShape, UrdfModel, geometry_shape

log = logging.getLogger(__name__)

MESH_FORMATS = (".dae", ".stl", ".obj")
"""Mesh files the meshcat viewer reads."""
PLACEHOLDER_RADIUS = 0.03
"""Radius (m) of the sphere drawn for a link whose geometry is missing."""


@dataclass(frozen=True)
class LinkShape(CollisionShape):
    """One shape to draw, fixed to a link: a collision shape's fields, its colour and where it
    came from."""

    rgba: tuple[float, float, float, float] | None = None
    """The URDF material's colour, or None (a DAE keeps its own materials)."""
    source: str = "visual"
    """visual | collision | placeholder."""


def collision_shapes(model: UrdfModel) -> tuple[LinkShape, ...]:
    """Every collision shape of the URDF (the geometry FCL checks), in URDF order."""
    return tuple(LinkShape(s.link, s.shape, s.params, s.origin, s.mesh_file, None, "collision")
                 for s in model.shapes)


def visual_shapes(model: UrdfModel) -> tuple[LinkShape, ...]:
    """Per link: its ``<visual>`` shapes; the collision shapes when it has no visual or one of
    its visual meshes is missing (a warning names the link); a placeholder when it has none."""
    colliders: dict[str, list[LinkShape]] = {}
    for s in collision_shapes(model):
        colliders.setdefault(s.link, []).append(s)
    out: list[LinkShape] = []
    for link in model.urdf.robot.links:
        if not link.visuals:
            out += colliders.get(link.name, [])
            continue
        shapes, problem = _link_visuals(model, link)
        if problem is None:
            out += shapes
        elif colliders.get(link.name):
            log.warning("link %r: %s; drawing its collision geometry instead", link.name, problem)
            out += colliders[link.name]
        else:
            log.warning("link %r: %s, and it has no collision geometry; drawing a placeholder "
                        "sphere", link.name, problem)
            out.append(LinkShape(link.name, "sphere", (PLACEHOLDER_RADIUS,), np.eye(4),
                                 source="placeholder"))
    return tuple(out)


def _link_visuals(model: UrdfModel, link) -> tuple[list[LinkShape], str | None]:
    """A link's visual shapes, or the reason one of them cannot be drawn."""
    shapes = []
    for vis in link.visuals:
        try:
            s = geometry_shape(link.name, vis, model.path)
        except InputError:
            return [], f"visual mesh {vis.geometry.mesh.filename!r} not found"
        if s is None:
            return [], "a visual has no box, sphere, cylinder or mesh"
        if s.mesh_file is not None and s.mesh_file.suffix.lower() not in MESH_FORMATS:
            return [], (f"visual mesh {vis.geometry.mesh.filename!r} is not one of "
                        f"{list(MESH_FORMATS)}")
        shapes.append(LinkShape(s.link, s.shape, s.params, s.origin, s.mesh_file,
                                _material_rgba(model, vis.material)))
    return shapes, None


def _material_rgba(model: UrdfModel, material) -> tuple[float, float, float, float] | None:
    """RGBA of a visual's material: inline, or by name from the URDF's global materials."""
    if material is None:
        return None
    color = material.color
    if color is None and material.name:
        named = {m.name: m for m in model.urdf.robot.materials}
        color = getattr(named.get(material.name), "color", None)
    if color is None or color.rgba is None:
        return None
    return tuple(float(c) for c in np.asarray(color.rgba, np.float64)[:4])  # type: ignore


def end_effector_link(model: UrdfModel, active_joints: tuple[str, ...]) -> str:
    """The link whose trace a replay draws: from the child of the last active joint, the
    deepest link reached through fixed joints (the Panda's ``panda_hand_tcp``)."""
    joints = model.urdf.joint_map
    start = joints[active_joints[-1]].child
    children: dict[str, list[str]] = {}
    for j in model.urdf.robot.joints:
        if j.type == "fixed":
            children.setdefault(j.parent, []).append(j.child)
    best, best_depth = start, 0
    stack = [(start, 0)]
    while stack:
        link, depth = stack.pop(0)
        if depth > best_depth:
            best, best_depth = link, depth
        stack += [(c, depth + 1) for c in children.get(link, [])]
    return best
