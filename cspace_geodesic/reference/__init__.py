"""Stage 3, ground truth: the exact polygon geodesic (visibility graph), fast marching on a grid
(scikit-fmm) for any low-dimensional domain and for robots, and the OMPL wrapper whose shortest
paths are the reference of every other domain (and the planning baseline). Imports ``core``,
``robot`` and ``domains``."""

from cspace_geodesic.core.lazy import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "ExactPolygonReference": "exact_polygon", "fmm_distance": "fmm", "FmmGrid": "fmm",
    "robot_fmm_reference": "robot_fmm",
    "OmplPlanner": "ompl", "OmplConfig": "ompl", "OmplResult": "ompl", "path_length": "ompl",
})
