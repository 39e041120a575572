"""Stage 3, where training looks: cached banks of free and boundary samples, a domain that
draws from them, the free-space graph, and the curriculum region growing from the goal.
Imports ``core``, ``robot`` and ``domains``."""

from cspace_geodesic.core.lazy import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "SampleBank": "bank", "load_or_create_bank": "bank", "BankedDomain": "banked_domain",
    "FreeSpaceGraph": "free_space_graph", "GrowingRegion": "curriculum",
})
