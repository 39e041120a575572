"""The field types a run can train (``TrainConfig.method``) and the model class of each."""

from __future__ import annotations

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.field.model import GeodesicModel
from cspace_geodesic.field.speed_model import SpeedModel

MODEL_CLASSES: dict[str, type[GeodesicModel]] = {"soner": GeodesicModel, "speed": SpeedModel}
"""method name -> model class (same constructor: bounds, width, layers)."""


def model_class(method: str) -> type[GeodesicModel]:
    """The model class of a field method, or a clear error naming the choices."""
    try:
        return MODEL_CLASSES[method]
    except KeyError:
        raise InputError(f"unknown field method {method!r}; expected one of "
                         f"{sorted(MODEL_CLASSES)}") from None
