"""One rigid obstacle of a planning scene: shape, size, world pose, optional mesh and colour."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

SHAPES = ("box", "sphere", "cylinder", "mesh")
"""The obstacle shapes."""


@dataclass(frozen=True)
class Obstacle:
    """One rigid obstacle of the scene."""

    name: str
    """Unique name, used in collision reports."""
    shape: str
    """One of ``SHAPES``."""
    params: tuple[float, ...]
    """box: (x, y, z) full sizes; sphere: (radius,); cylinder: (radius, length); mesh: scale xyz."""
    position: tuple[float, float, float]
    """Position of the shape's centre (mesh: its origin) in the world frame, metres."""
    quaternion: tuple[float, float, float, float]
    """Orientation as (x, y, z, w)."""
    mesh_file: str | None = None
    """Absolute path of the mesh file, for ``shape == 'mesh'``."""
    mesh_ref: str | None = None
    """The mesh file as the robot config refers to it (relative to the config's folder, or
    absolute when the config gave an absolute path), for ``shape == 'mesh'``."""
    color: tuple[float, float, float, float] | None = None
    """RGBA in [0, 1] for the viewers, or None (they pick one)."""

    def pose(self) -> np.ndarray:
        """World pose as a homogeneous matrix [4, 4]."""
        pose = np.eye(4)
        pose[:3, :3] = Rotation.from_quat(self.quaternion).as_matrix()
        pose[:3, 3] = self.position
        return pose

    def to_mapping(self) -> dict[str, Any]:
        """The TOML table this obstacle reads back from, relative to the robot config's folder
        (the mesh as ``mesh_ref``)."""
        out: dict[str, Any] = {"name": self.name, "type": self.shape,
                               "position": list(self.position),
                               "quaternion": list(self.quaternion)}
        if self.shape == "box":
            out["size"] = list(self.params)
        elif self.shape == "sphere":
            out["radius"] = self.params[0]
        elif self.shape == "cylinder":
            out["radius"], out["length"] = self.params
        else:
            out["file"], out["scale"] = self.mesh_ref, list(self.params)
        if self.color is not None:
            out["color"] = list(self.color)
        return out
