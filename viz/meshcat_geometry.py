"""meshcat objects for primitives and mesh files (DAE, STL, OBJ), posed in a shape's frame.

DAE files are sent as meshcat ``_meshfile_object`` so they keep their own materials (the
Panda's white and black); with an explicit colour (a URDF material, a ghost) a mesh is sent as a
``_meshfile_geometry`` with a Phong material. three.js cylinders run along y, URDF and FCL
cylinders along z: ``meshcat_object`` returns the correcting transform.
"""

from __future__ import annotations

from pathlib import Path

import meshcat.geometry as g
import numpy as np
import umsgpack

RGBA = tuple[float, float, float, float]
DEFAULT_ROBOT_RGBA: RGBA = (0.78, 0.79, 0.82, 1.0)
"""Links without a colour of their own (STL/OBJ or primitives without a URDF material)."""
OBSTACLE_PALETTE: tuple[RGBA, ...] = ((0.55, 0.62, 0.72, 1.0), (0.78, 0.62, 0.45, 1.0),
                                      (0.6, 0.72, 0.56, 1.0), (0.72, 0.56, 0.68, 1.0))
"""Obstacles without a ``color`` field, by position in the scene."""

_Y_TO_Z = np.array([[1.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]])
"""Rotation by +90° about x: three.js's y-axis cylinder onto the z axis."""


class MeshFileGeometry(g.MeshGeometry):
    """A mesh file as a geometry (meshcat's current ``_meshfile_geometry`` type)."""

    def lower(self, object_data: dict) -> dict:
        return {"type": "_meshfile_geometry", "uuid": self.uuid, "format": self.mesh_format,
                "data": self.contents}


class MeshFileObject(g.Object):
    """A DAE or OBJ file drawn with the materials inside it (``_meshfile_object``)."""

    def __init__(self, contents: str, mesh_format: str) -> None:
        super().__init__(g.Box([1, 1, 1]))  # the geometry is unused: meshcat parses the file
        self.contents, self.mesh_format = contents, mesh_format

    def lower(self) -> dict:
        return {"metadata": {"version": 4.5, "type": "Object"},
                "object": {"uuid": self.uuid, "type": "_meshfile_object",
                           "format": self.mesh_format, "data": self.contents, "resources": {},
                           "matrix": list(np.eye(4).flatten())}}


def phong(rgba: RGBA) -> g.MeshPhongMaterial:
    """An opaque or (alpha < 1) translucent Phong material."""
    r, gr, b, a = rgba
    color = (int(round(255 * r)) << 16) | (int(round(255 * gr)) << 8) | int(round(255 * b))
    return g.MeshPhongMaterial(color=color, opacity=float(a), transparent=bool(a < 1.0),
                               depthWrite=bool(a >= 1.0))


def mesh_geometry(path: Path) -> MeshFileGeometry:
    """A DAE, STL or OBJ file as a meshcat geometry."""
    fmt = path.suffix.lower().lstrip(".")
    if fmt == "stl":
        _, code = g.threejs_type(np.uint8)  # the bytes travel as a Uint8Array
        return MeshFileGeometry(umsgpack.Ext(code, path.read_bytes()), "stl")
    return MeshFileGeometry(path.read_text(errors="replace"), fmt)


def meshcat_object(shape: str, params: tuple[float, ...], mesh_file: Path | None,
                   rgba: RGBA | None) -> tuple[g.Object, np.ndarray]:
    """The object for one shape and the transform [4, 4] that puts it in the shape's frame.

    ``rgba`` None keeps a DAE's own materials (other shapes get ``DEFAULT_ROBOT_RGBA``).
    """
    if shape == "mesh":
        assert mesh_file is not None
        scale = np.diag([*params, 1.0])
        fmt = mesh_file.suffix.lower().lstrip(".")
        if rgba is None and fmt == "dae":
            return MeshFileObject(mesh_file.read_text(errors="replace"), fmt), scale
        return g.Mesh(mesh_geometry(mesh_file), phong(rgba or DEFAULT_ROBOT_RGBA)), scale
    material = phong(rgba or DEFAULT_ROBOT_RGBA)
    if shape == "box":
        return g.Mesh(g.Box(list(params)), material), np.eye(4)
    if shape == "sphere":
        return g.Mesh(g.Sphere(params[0]), material), np.eye(4)
    if shape == "cylinder":
        return g.Mesh(g.Cylinder(params[1], params[0]), material), _Y_TO_Z
    raise ValueError(f"unknown shape {shape!r}")
