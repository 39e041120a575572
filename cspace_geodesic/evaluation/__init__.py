"""Stage 8, measuring: robot field accuracy against fast marching, the OMPL-versus-neural
comparison, mplib as an external baseline (in its own environment), the paper's ablation
sweeps and the 2D studies' tables (sweep_report, robustness, error_map; run by
studies/sweep_2d.py). Imports ``core`` to ``planning``."""

from cspace_geodesic.core.lazy import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "compare": "comparison", "CompareConfig": "comparison", "Comparison": "comparison",
    "fmm_metrics": "robot_metrics", "FmmMetrics": "robot_metrics",
    "plan_with_mplib": "mplib_baseline", "MplibConfig": "mplib_baseline",
    "MplibResult": "mplib_baseline",
    "run_sweep": "ablation", "run_trial": "ablation", "Trial": "ablation",
})
