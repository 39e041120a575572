"""Sparse data tuples (x, d, ∇d): sampling, labelling and the paper's noise models."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cspace_geodesic.core.atomic_io import write_atomic
from cspace_geodesic.core.errors import InputError
from cspace_geodesic.domains.base import Domain
from cspace_geodesic.samples.free_space_graph import FreeSpaceGraph

Reference = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
"""Ground truth for one goal: points [N, dim] -> (distance [N], gradient [N, dim])."""


@dataclass(frozen=True)
class Dataset:
    """Labelled points for the data loss."""

    points: np.ndarray
    """Shape [N, dim]."""
    distance: np.ndarray
    """Shape [N]."""
    gradient: np.ndarray
    """Shape [N, dim], unit vectors pointing away from the goal."""
    goals: np.ndarray | None = None
    """Shape [N, dim]: each tuple's own goal (all-pairs data); None: the field's goal."""

    def __post_init__(self) -> None:
        n, dim = self.points.shape
        if self.distance.shape != (n,) or self.gradient.shape != (n, dim):
            raise ValueError(f"dataset shapes disagree: points {self.points.shape}, "
                             f"distance {self.distance.shape}, gradient {self.gradient.shape}")
        if self.goals is not None and self.goals.shape != (n, dim):
            raise ValueError(f"dataset goals have shape {self.goals.shape}, expected {(n, dim)}")

    def __len__(self) -> int:
        return len(self.points)

    def subset(self, idx: np.ndarray) -> Dataset:
        """The tuples at indices ``idx`` [M] (goals kept)."""
        return Dataset(self.points[idx], self.distance[idx], self.gradient[idx],
                       None if self.goals is None else self.goals[idx])

    @classmethod
    def concatenate(cls, parts: Sequence[Dataset], dim: int) -> Dataset:
        """The tuples of ``parts`` in order as one dataset ([0, dim] when there are none);
        goals are kept when every part has them, and a mix is a ValueError."""
        if not parts:
            return cls(np.zeros((0, dim)), np.zeros(0), np.zeros((0, dim)))
        with_goals = {p.goals is not None for p in parts}
        if len(with_goals) > 1:
            raise ValueError("cannot concatenate datasets with and without per-tuple goals")
        return cls(np.concatenate([p.points for p in parts]),
                   np.concatenate([p.distance for p in parts]),
                   np.concatenate([p.gradient for p in parts]),
                   np.concatenate([p.goals for p in parts]) if with_goals == {True} else None)

    def save(self, path: str | Path) -> None:
        """Write points, distance, gradient (and goals, if any) to an .npz file, atomically."""
        goals = {} if self.goals is None else {"goals": self.goals}

        def _write(tmp: Path) -> None:
            with open(tmp, "wb") as fh:
                np.savez(fh, points=self.points, distance=self.distance, gradient=self.gradient,
                         **goals)
        write_atomic(path, _write)

    @classmethod
    def load(cls, path: str | Path) -> Dataset:
        """Read a dataset written by ``save``."""
        with np.load(path, allow_pickle=False) as z:
            goals = z["goals"] if "goals" in z.files else None
            return cls(z["points"], z["distance"], z["gradient"], goals)


def sample_dataset(domain: Domain, reference: Reference, n: int,
                   rng: np.random.Generator, placement: str = "uniform",
                   goal: np.ndarray | None = None) -> Dataset:
    """n points labelled by the reference: uniform in the domain, or with ``placement =
    'farthest'`` spread by graph-geodesic farthest-point placement from ``goal``."""
    if n < 0:
        raise InputError(f"data size must be >= 0, got {n}")
    if placement == "farthest" and n > 0:
        if goal is None:
            raise ValueError("farthest-point placement needs the goal")
        points = FreeSpaceGraph(domain, goal, rng).farthest_points(n)
    elif placement in ("uniform", "farthest"):
        points = domain.sample_interior(n, rng)
    else:
        raise InputError(f"data placement must be 'uniform' or 'farthest', got {placement!r}")
    if n == 0:
        return Dataset(points, np.zeros(0), np.zeros((0, domain.dim)))
    dist, grad = reference(points)
    return Dataset(points, dist, grad)


def add_noise(data: Dataset, eta: float, rng: np.random.Generator) -> Dataset:
    """The paper's noise: d' = d + d·ξ, ξ ~ Exp(rate 1/η); g' = (g + ν)/‖g + ν‖, ν ~ N(0, η² I)."""
    if not np.isfinite(eta) or eta < 0:
        raise InputError(f"noise level must be a finite number >= 0, got {eta}")
    if eta == 0 or len(data) == 0:
        return data
    xi = rng.exponential(scale=eta, size=len(data))
    g = data.gradient + rng.normal(0.0, eta, size=data.gradient.shape)
    g /= np.linalg.norm(g, axis=1, keepdims=True)
    return Dataset(data.points.copy(), data.distance * (1 + xi), g,
                   None if data.goals is None else data.goals.copy())
