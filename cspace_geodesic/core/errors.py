"""The one exception type users see for bad input, and shape checks for public entry points."""

from __future__ import annotations

import numpy as np


class InputError(ValueError):
    """Bad user input: the message names the file, field or value and what was expected."""


def as_points(x: object, dim: int, name: str = "points") -> np.ndarray:
    """``x`` as a float64 array [N, dim], or an InputError saying what was given."""
    arr = np.asarray(x)
    if arr.dtype.kind not in "fiu":
        raise InputError(f"{name}: expected a numeric array, got dtype {arr.dtype}")
    if arr.ndim == 1 and arr.shape[0] == dim:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != dim:
        raise InputError(f"{name}: expected shape [N, {dim}], got {list(arr.shape)}")
    arr = arr.astype(np.float64, copy=False)
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name}: contains NaN or infinite values")
    return arr
