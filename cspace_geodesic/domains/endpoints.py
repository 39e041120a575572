"""The one validation of starts and goals: shape, finite numbers, and in the free space.

Every planner (descent, batched descent, OMPL), the OMPL data paths and the references call
these; a point that is not free is refused with the Domain's reason (``Domain.why_not_free``:
for robots the joint outside its limits or the links that collide).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from cspace_geodesic.core.errors import InputError, as_points
from cspace_geodesic.domains.base import Domain


def check_endpoint(domain: Domain, q: np.ndarray, what: str) -> np.ndarray:
    """One start or goal ``q`` ([dim] or [1, dim]) as float64 [dim], or an InputError naming
    ``what`` when it has the wrong size, is not finite or is not free."""
    try:
        arr = np.asarray(q, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise InputError(f"{what}: expected {domain.dim} joint values, got {q!r}") from None
    if arr.shape != (domain.dim,):
        raise InputError(f"{what}: expected {domain.dim} joint values, got {arr.size}")
    arr = as_points(arr, domain.dim, what)
    _refuse_not_free(domain, arr, lambda k: what)
    return arr[0]


def check_endpoints(domain: Domain, points: np.ndarray, what: str) -> np.ndarray:
    """Many starts or goals [B, dim] as float64 [B, dim], or an InputError naming the first
    that is not free (``what`` is the singular noun: "start 3 [...] is not free: ...")."""
    arr = np.asarray(points)
    if arr.ndim != 2 or arr.shape[1] != domain.dim:
        raise InputError(f"{what}s: expected shape [B, {domain.dim}], got {list(arr.shape)}")
    arr = as_points(arr, domain.dim, f"{what}s")
    _refuse_not_free(domain, arr, lambda k: f"{what} {k}")
    return arr


def _refuse_not_free(domain: Domain, points: np.ndarray, name: Callable[[int], str]) -> None:
    """InputError for the first of ``points`` [N, dim] outside ``domain``, called ``name(k)``."""
    free = domain.contains(points)
    if not free.all():
        k = int(np.flatnonzero(~free)[0])
        why = domain.why_not_free(points[k]) or "outside the domain"
        raise InputError(f"{name(k)} {np.round(points[k], 4).tolist()} is not free: {why}")
