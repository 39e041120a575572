"""Turn a domain argument (a file or a built-in name) or checkpoint metadata into a Domain."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.domains.base import Domain
from cspace_geodesic.domains.builtin import CANONICAL_DOMAINS, canonical_domain_path
from cspace_geodesic.domains.polygon import PolygonDomain


def load_domain(spec: str | Path) -> Domain:
    """Load a domain: a GeoJSON path, a built-in name in ``CANONICAL_DOMAINS``, or a robot
    config ``.toml`` (its free configuration space)."""
    text = str(spec)
    if text in CANONICAL_DOMAINS and not Path(text).exists():
        return PolygonDomain.from_geojson(canonical_domain_path(text))
    path = Path(text)
    if path.suffix.lower() in (".geojson", ".json"):
        return PolygonDomain.from_geojson(path)
    if path.suffix.lower() == ".toml":
        from cspace_geodesic.domains.cspace import CSpaceDomain

        return CSpaceDomain.from_toml(path)
    if not path.exists():
        raise InputError(f"{path}: no such file, and not a built-in domain {CANONICAL_DOMAINS}")
    raise InputError(f"{path}: unsupported domain file; expected .geojson, .json or a robot "
                     f".toml")


def domain_from_metadata(meta: dict[str, Any], folder: Path | None = None) -> Domain:
    """Rebuild a Domain saved by ``Domain.to_metadata(folder)`` (``folder``: where the metadata
    lies now)."""
    kind = meta.get("kind") if isinstance(meta, dict) else None
    if kind == "polygon":
        return PolygonDomain.from_metadata(meta)
    if kind == "robot":
        from cspace_geodesic.domains.cspace import CSpaceDomain

        return CSpaceDomain.from_metadata(meta, folder)
    raise InputError(f"checkpoint metadata: unknown domain kind {kind!r}; expected 'polygon' or "
                     f"'robot'")
