"""A content hash of a domain: its metadata plus, for robots, the bytes of every resource file.

Stored in checkpoints and cache keys; a field trained for one robot config is rejected for
another (or after its URDF, SRDF or meshes changed).
"""

from __future__ import annotations

import hashlib
import json
from typing import Any

from cspace_geodesic.domains.base import Domain


def _rounded(value: Any) -> Any:
    """Floats to 9 decimals (a config read back from metadata differs in the last bits)."""
    if isinstance(value, float):
        return round(value, 9) + 0.0
    if isinstance(value, dict):
        return {k: _rounded(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_rounded(v) for v in value]
    return value


def domain_hash(domain: Domain) -> str:
    """Hex digest (20 characters) of what defines ``domain``'s free space."""
    h = hashlib.sha256()
    meta = domain.to_metadata()
    meta.pop("config_path", None)  # where the file lives does not change the space
    for obstacle in meta.get("config", {}).get("scene", {}).get("obstacles", []):
        obstacle.pop("color", None)  # nor does the colour the viewers draw an obstacle in
    h.update(json.dumps(_rounded(meta), sort_keys=True).encode())
    robot = getattr(domain, "robot", None)
    if robot is not None:
        for path in sorted(robot.resource_files()):
            h.update(str(path).encode())
            h.update(path.read_bytes())
    return h.hexdigest()[:20]
