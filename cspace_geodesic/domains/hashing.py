"""A content hash of a domain: what decides its free space, and nothing else.

Stored in checkpoints and cache keys; a field trained for one free space is refused for another.
For a robot that is the bytes of its URDF, SRDF and meshes (link and obstacle), its active
joints, their limits, the values of every other joint, the scene's geometry and the domain's
sampling parameters: not where the files live (a field, bank or cache survives being moved to
another checkout or venv), not the robot's or the obstacles' names and colours, not the named
configurations, not the goal (a field's goal is its own metadata, checked on its own).
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

from cspace_geodesic.domains.base import Domain
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.domains.polygon import PolygonDomain


def _rounded(value: Any) -> Any:
    """Floats to 9 decimals (a config read back from metadata differs in the last bits)."""
    if isinstance(value, float):
        return round(value, 9) + 0.0
    if isinstance(value, dict):
        return {k: _rounded(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_rounded(v) for v in value]
    return value


def file_digest(path: str | Path) -> str:
    """SHA-256 of a file's bytes (hex)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def robot_identity(domain: CSpaceDomain) -> dict[str, Any]:
    """The content that decides a robot domain's free space (JSON; see the module docstring)."""
    robot, config = domain.robot, domain.robot.config
    obstacles = []
    for ob in config.obstacles:
        table = ob.to_mapping()
        for cosmetic in ("name", "color", "file"):  # a mesh by its bytes, not its path
            table.pop(cosmetic, None)
        if ob.mesh_file is not None:
            table["mesh"] = file_digest(ob.mesh_file)
        obstacles.append(table)
    return {
        "kind": "robot",
        "urdf": file_digest(config.urdf),
        "srdf": None if config.srdf is None else file_digest(config.srdf),
        # link meshes in the URDF's order, so each digest stays bound to its link
        "link_meshes": [[s.link, None if s.mesh_file is None else file_digest(s.mesh_file)]
                        for s in robot.model.shapes],
        "joints": list(config.joints),
        "limits": robot.limits.tolist(),
        "held": sorted([j, float(v)] for j, v in robot.fixed.items()),
        "obstacles": obstacles,
        "tolerance": domain.tolerance, "resolution": domain.resolution,
        "march_step": domain.march_step,
    }


def domain_hash(domain: Domain) -> str:
    """Hex digest (20 characters) of what defines ``domain``'s free space: a robot domain's
    ``robot_identity``, a polygon domain's geometry. Any other domain is a TypeError (a view such
    as a banked domain is hashed by the domain it wraps)."""
    if isinstance(domain, CSpaceDomain):
        identity = robot_identity(domain)
    elif isinstance(domain, PolygonDomain):
        identity = domain.to_metadata()
    else:
        raise TypeError(f"domain_hash: no content identity for a {type(domain).__name__}; "
                        f"hash the CSpaceDomain or PolygonDomain it stands for")
    return hashlib.sha256(json.dumps(_rounded(identity), sort_keys=True).encode()).hexdigest()[:20]
