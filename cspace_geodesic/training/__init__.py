"""Stage 6, making a field: the training loop (convergence rule, divergence rollback,
checkpoints), residual-based resampling, and the complete polygon and robot runs.
Imports ``core`` to ``field``."""

from cspace_geodesic.core.lazy import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "train_field": "trainer", "TrainResult": "trainer",
    "train_polygon": "polygon", "PolygonRun": "polygon",
    "train_robot": "robot", "RobotDataConfig": "robot", "RobotRun": "robot",
    "ROBOT_TRAIN_CONFIG": "robot", "load_robot_field": "robot",
})
