"""The paper's canonical 2D domains, shipped as GeoJSON."""

from importlib.resources import files
from pathlib import Path

CANONICAL_DOMAINS = ("convex", "non_convex", "non_simply_connected")


def canonical_domain_path(name: str) -> Path:
    """Path of a built-in domain's GeoJSON file (one of ``CANONICAL_DOMAINS``)."""
    if name not in CANONICAL_DOMAINS:
        raise ValueError(f"unknown built-in domain {name!r}; expected one of {CANONICAL_DOMAINS}")
    return Path(str(files("cspace_geodesic.domains") / "geojson" / f"{name}.geojson"))
