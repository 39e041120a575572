"""A Domain view that draws interior and boundary samples from a cached SampleBank.

Training asks for samples every iteration; drawing them from a bank (with replacement) keeps
FCL out of the training loop. Everything else (membership, segments, bounds, metadata) is the
wrapped domain's, so a field trained on this view saves and loads as the robot's domain.
Region banks (samples/goal_region.py) may supply a fixed share of every batch.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from cspace_geodesic.domains.base import Domain
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.samples.bank import SampleBank


class BankedDomain(Domain):
    """``domain`` whose ``sample_interior`` / ``sample_boundary`` resample ``bank``, and each
    of ``regions`` (bank, share) for ``share`` of every batch (shares sum below 1);
    ``obstacles_only``: boundary points on joint-limit faces are left out."""

    def __init__(self, domain: CSpaceDomain, bank: SampleBank,
                 regions: Sequence[tuple[SampleBank, float]] = (),
                 obstacles_only: bool = False) -> None:
        if obstacles_only:  # the Soner points of obstacles only: the limits are projected
            bank = _obstacle_rows(bank)
            regions = [(_obstacle_rows(b), s) for b, s in regions]
        for b in (bank, *(r for r, _ in regions)):
            if len(b.free) == 0 or len(b.boundary) == 0:
                raise ValueError("a banked domain needs free and boundary samples in its banks")
            if b.free.shape[1] != domain.dim or b.boundary.shape[1] != domain.dim:
                raise ValueError(f"bank of dimension {b.free.shape[1]} for a {domain.dim}-DOF "
                                 f"domain")
        shares = [s for _, s in regions]
        if any(not s > 0 for s in shares) or sum(shares) >= 1:
            raise ValueError(f"region shares must be > 0 and sum below 1, got {shares}")
        self.inner = domain
        self.bank = bank
        self.regions = list(regions)
        self.name = domain.name
        self._clearance: dict[bytes, float] = {}

    def _split(self, n: int) -> list[tuple[SampleBank, int]]:
        """How many of n samples each bank supplies: the uniform bank gets the remainder."""
        counts = [(b, int(share * n)) for b, share in self.regions]
        return [(self.bank, n - sum(k for _, k in counts)), *counts]

    @property
    def dim(self) -> int:
        return self.inner.dim

    @property
    def bounds(self) -> np.ndarray:
        return self.inner.bounds

    def contains(self, x: np.ndarray) -> np.ndarray:
        return self.inner.contains(x)

    def sample_interior(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """n free configurations [n, dof] drawn from the banks with replacement."""
        return np.concatenate([b.free[rng.integers(0, len(b.free), size=k)]
                               for b, k in self._split(n)])

    def sample_boundary(self, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """n boundary points and inward normals [n, dof] drawn from the banks."""
        points, normals = [], []
        for b, k in self._split(n):
            idx = rng.integers(0, len(b.boundary), size=k)
            points.append(b.boundary[idx])
            normals.append(b.normals[idx])
        return np.concatenate(points), np.concatenate(normals)

    def segment_valid(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return self.inner.segment_valid(a, b)

    @property
    def resolution(self) -> float:
        return self.inner.resolution

    def prove_segments(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return self.inner.prove_segments(a, b)

    @property
    def proof_suffices(self) -> bool:  # type: ignore[override]
        return self.inner.proof_suffices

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


def _obstacle_rows(bank: SampleBank) -> SampleBank:
    """``bank`` without its joint-limit boundary points."""
    keep = ~bank.on_limits
    return replace(bank, boundary=bank.boundary[keep], normals=bank.normals[keep],
                   on_limits=bank.on_limits[keep], rates=bank.rates[keep])
