"""A Domain view that draws interior and boundary samples from a cached SampleBank.

Training asks for samples every iteration; drawing them from a bank (with replacement) keeps
FCL out of the training loop. Everything else (membership, segments, bounds, metadata) is the
wrapped domain's, so a field trained on this view saves and loads as the robot's domain.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from cspace_geodesic.domains.base import Domain
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.samples.bank import SampleBank


class BankedDomain(Domain):
    """``domain`` whose ``sample_interior`` / ``sample_boundary`` resample ``bank``."""

    def __init__(self, domain: CSpaceDomain, bank: SampleBank) -> None:
        if len(bank.free) == 0 or len(bank.boundary) == 0:
            raise ValueError("a banked domain needs free and boundary samples in its bank")
        if bank.free.shape[1] != domain.dim or bank.boundary.shape[1] != domain.dim:
            raise ValueError(f"bank of dimension {bank.free.shape[1]} for a {domain.dim}-DOF "
                             f"domain")
        self.inner = domain
        self.bank = bank
        self.name = domain.name
        self._clearance: dict[bytes, float] = {}

    @property
    def dim(self) -> int:
        return self.inner.dim

    @property
    def bounds(self) -> np.ndarray:
        return self.inner.bounds

    def contains(self, x: np.ndarray) -> np.ndarray:
        return self.inner.contains(x)

    def sample_interior(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """n free configurations [n, dof] drawn from the bank with replacement."""
        return self.bank.free[rng.integers(0, len(self.bank.free), size=n)]

    def sample_boundary(self, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """n boundary points and inward normals [n, dof] drawn from the bank."""
        idx = rng.integers(0, len(self.bank.boundary), size=n)
        return self.bank.boundary[idx], self.bank.normals[idx]

    def segment_valid(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return self.inner.segment_valid(a, b)

    @property
    def resolution(self) -> float:
        return self.inner.resolution

    def prove_segments(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return self.inner.prove_segments(a, b)

    def why_not_free(self, q: np.ndarray) -> str | None:
        return self.inner.why_not_free(q)

    def obstacle_distance(self, x: np.ndarray) -> np.ndarray:
        """The wrapped domain's clearance, memoised per configuration: training redraws the
        same bank rows, and an FCL mesh distance costs tens of milliseconds on a 7-DOF arm."""
        x = np.ascontiguousarray(x, dtype=np.float64)
        keys = [row.tobytes() for row in x]
        missing = [i for i, k in enumerate(keys) if k not in self._clearance]
        if missing:
            unique = list(dict.fromkeys(keys[i] for i in missing))
            rows = np.array([np.frombuffer(k, dtype=np.float64) for k in unique])
            for k, c in zip(unique, self.inner.obstacle_distance(rows), strict=True):
                self._clearance[k] = float(c)
        return np.array([self._clearance[k] for k in keys])

    def to_metadata(self, folder: Path | None = None) -> dict[str, Any]:
        return self.inner.to_metadata(folder)
