"""Where the package caches what it computes (banks, OMPL paths, imported meshes)."""

from __future__ import annotations

import os
from pathlib import Path


def default_cache_dir() -> Path:
    """``$CSPACE_GEODESIC_CACHE`` or ``~/.cache/cspace-geodesic``."""
    return Path(os.environ.get("CSPACE_GEODESIC_CACHE",
                               Path.home() / ".cache" / "cspace-geodesic"))
