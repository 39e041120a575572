"""A sample bank along where failed descents went: their last stretch before the collision.

Refinement from failures (planning/refine.py) knows, after each round, where the descents of the
field ran into an obstacle. The uniform and goal-region banks may hold nothing there. This bank
holds free configurations near the final ``tail`` rad of each failed descent (its waypoints,
each also perturbed by Gaussian noise of ``spread`` rad and kept when free) and boundary points
found by rays started from them (``CSpaceDomain.boundary_from``: every point checked free, its
normal the clearance gradient), so a share of every Eikonal and Soner batch lands where the
descents cut the corner (``BankedDomain`` regions, samples/banked_domain.py). Rays that end
on a joint-limit face give nothing: the descent is projected onto the limits.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.samples.bank import SampleBank


@dataclass(frozen=True)
class DescentBankConfig:
    """Which stretch of each failed descent is sampled, how densely, and its batch share."""

    tail: float = 1.5
    """Arc length (rad) before the collision whose waypoints seed the bank."""
    spread: float = 0.05
    """Standard deviation (rad) of the Gaussian perturbation of the seeds."""
    rays_per_path: int = 40
    """Boundary rays started per failed descent (from its seeds)."""
    share: float = 0.15
    """Fraction of every Eikonal and Soner batch drawn from this bank."""

    def __post_init__(self) -> None:
        if not (self.tail > 0 and self.spread >= 0):
            raise InputError(f"descent bank tail must be > 0 and spread >= 0 (rad), got "
                             f"{self.tail}, {self.spread}")
        if isinstance(self.rays_per_path, bool) or self.rays_per_path < 1:
            raise InputError(f"descent bank rays_per_path must be >= 1, got "
                             f"{self.rays_per_path!r}")
        if not 0 < self.share < 1:
            raise InputError(f"descent bank share must lie strictly between 0 and 1, got "
                             f"{self.share}")


def path_tail(path: np.ndarray, length: float) -> np.ndarray:
    """The waypoints [k, dof] of ``path`` [K, dof] within arc length ``length`` of its end."""
    path = np.asarray(path, dtype=np.float64)
    if len(path) < 2:
        return path.copy()
    steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
    left = np.concatenate([np.cumsum(steps[::-1])[::-1], [0.0]])  # arc length to the end
    return path[left <= length]


def descent_bank(domain: CSpaceDomain, paths: list[np.ndarray], config: DescentBankConfig,
                 rng: np.random.Generator) -> SampleBank | None:
    """A bank along the final ``config.tail`` rad of each of ``paths`` (the waypoints of failed
    descents, each cut at its last free waypoint), or None when they give no boundary point.
    Not cached: it depends on the field's own failures."""
    seeds = [path_tail(p, config.tail) for p in paths if len(p)]
    if not seeds:
        return None
    base = np.concatenate(seeds)
    jitter = base + config.spread * rng.normal(size=base.shape)
    low, high = domain.bounds
    jitter = jitter[np.all((jitter >= low) & (jitter <= high), axis=1)]
    free = np.concatenate([base, jitter[domain.contains(jitter)]]) if len(jitter) else base
    starts = np.concatenate([s[rng.integers(0, len(s), size=config.rays_per_path)]
                             for s in seeds])
    found = domain.boundary_from(starts, rng)
    obstacle = ~found.on_limits  # the limits are the descent's projection's business
    found = type(found)(*(column[obstacle] for column in found))
    if not len(found.points):
        return None
    return SampleBank(free, found.points, found.normals, found.on_limits, found.rates,
                      path=Path(), from_cache=False, seconds_free=0.0, seconds_boundary=0.0)


def merge_banks(a: SampleBank | None, b: SampleBank | None) -> SampleBank | None:
    """The rows of both banks in one (either may be None)."""
    if a is None or b is None:
        return a if b is None else b
    return SampleBank(*(np.concatenate([getattr(a, k), getattr(b, k)])
                        for k in ("free", "boundary", "normals", "on_limits", "rates")),
                      path=Path(), from_cache=False, seconds_free=0.0, seconds_boundary=0.0)
