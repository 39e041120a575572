"""Stage 2, free spaces: the ``Domain`` interface (membership, bounds, interior and boundary
sampling with inward normals, segment validity and what a domain can certify), polygons with
holes (shapely, GeoJSON), robot C-spaces (FCL), loading a domain from a name, file or checkpoint
metadata, its content hash, the one certification of reported paths (certification.py), the one
validation of starts and goals (endpoints.py), and the paper's built-in GeoJSON domains.
Imports ``core`` and ``robot``."""

from cspace_geodesic.core.lazy import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "Domain": "base", "PolygonDomain": "polygon", "CSpaceDomain": "cspace",
    "load_domain": "loading", "domain_from_metadata": "loading", "domain_hash": "hashing",
    "certify_segments": "certification", "first_invalid_segment": "certification",
    "first_invalid_segments": "certification", "check_endpoint": "endpoints",
    "check_endpoints": "endpoints", "CANONICAL_DOMAINS": "builtin",
})
