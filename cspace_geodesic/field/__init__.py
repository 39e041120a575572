"""Stage 5, the learned distance: the paper's model and the NTField speed-model baseline, the
registry of field methods, the closed-form input gradient of a training step, the losses, the
``TrainConfig`` a field is made with (saved with it), the saved ``Field`` and its accuracy
metrics against a reference. Imports ``core`` to ``data``."""

from cspace_geodesic.core.lazy import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "GeodesicModel": "model", "SpeedModel": "speed_model",
    "FieldMethod": "methods", "METHODS": "methods", "field_method": "methods",
    "TrainConfig": "config", "load_train_config": "config", "Field": "field",
    "eikonal_loss": "losses", "soner_loss": "losses", "data_loss": "losses",
    "Metrics": "metrics", "evaluate": "metrics", "evaluation_set": "metrics",
})
