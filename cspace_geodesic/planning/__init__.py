"""Stage 7, plans from a field: gradient descent with a bounded step, batched, each reported
path certified by its domain (domains/certification.py), with an optional (always reported)
repair (a goal roadmap, then OMPL). ``results`` holds the configuration and result types both
planners share.
Imports ``core`` to ``training``."""

from cspace_geodesic.core.lazy import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "NeuralPlanner": "planner", "DescentConfig": "results", "PlanResult": "results",
    "Failure": "results", "plan_batch": "batch",
})
