"""The Domain interface: everything the trainer, metrics and planner may ask of a free space."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import numpy as np

from cspace_geodesic.core.errors import InputError


class Domain(ABC):
    """A compact free space in R^dim with a sampleable boundary and inward unit normals."""

    name: str

    @property
    @abstractmethod
    def dim(self) -> int:
        """Number of coordinates of a point."""

    @property
    @abstractmethod
    def bounds(self) -> np.ndarray:
        """Axis-aligned bounds, shape [2, dim]: row 0 the lower corner, row 1 the upper."""

    @abstractmethod
    def contains(self, x: np.ndarray) -> np.ndarray:
        """Membership of the closed domain. x: [N, dim] -> bool [N]."""

    @abstractmethod
    def sample_interior(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """n points uniform in the domain, shape [n, dim]."""

    @abstractmethod
    def sample_boundary(self, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """n points uniform on the boundary and their inward unit normals, both [n, dim]."""

    @abstractmethod
    def segment_valid(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Whether each straight segment a[i]→b[i] stays in the domain.

        a, b: [N, dim] -> bool [N].
        """

    def obstacle_distance(self, x: np.ndarray) -> np.ndarray:
        """Distance of each point to the obstacles, x: [N, dim] -> [N] (the NTField speed
        model's input). Domains that cannot measure it say so."""
        raise InputError(f"domain {self.name!r} cannot measure distances to its obstacles")

    @abstractmethod
    def to_metadata(self) -> dict[str, Any]:
        """A JSON-serialisable description; ``domain_from_metadata`` rebuilds from it."""


def rejection_sample(
    domain: Domain, n: int, rng: np.random.Generator, max_rounds: int = 10_000
) -> np.ndarray:
    """n points uniform in ``domain`` by rejection from its bounding box, shape [n, dim]."""
    if n < 0:
        raise ValueError(f"number of samples must be >= 0, got {n}")
    low, high = domain.bounds
    found: list[np.ndarray] = []
    count = 0
    batch = max(64, 2 * n)
    for _ in range(max_rounds):
        if count >= n:
            break
        cand = rng.uniform(low, high, size=(batch, domain.dim))
        keep = cand[domain.contains(cand)]
        found.append(keep)
        count += len(keep)
    else:
        raise RuntimeError(f"rejection sampling in {domain.name!r} found {count} of {n} points")
    return np.concatenate(found, axis=0)[:n] if found else np.zeros((0, domain.dim))
