"""Sample banks around the goal, at several scales: where descents end, uniform banks are empty.

A uniform bank of a 7-joint C-space puts a handful of its 20 000 samples within 1.5 rad of a goal,
yet every descent ends there, and MBM goals are grasps millimetres from objects. A region bank of
radius r holds free configurations uniform in the ball of radius r (rad, Euclidean in joint
space) around the goal, within the joint limits, and boundary points found by rays started from
such configurations (``CSpaceDomain.boundary_from``); it is cached like the uniform bank
(samples/bank.py), keyed by the goal and the radius as well. ``GoalRegionConfig`` says which
radii, how many samples and what share of every Eikonal and Soner batch they supply
(``BankedDomain``, samples/banked_domain.py).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.samples.bank import SampleBank, load_or_create_bank


@dataclass(frozen=True)
class GoalRegionConfig:
    """Banks around the goal and their share of the training batches."""

    radii: tuple[float, ...] = (0.5, 1.5)
    """Radii of the balls around the goal (rad), one bank each."""
    n_free: int = 2000
    """Free configurations per bank."""
    n_boundary: int = 1500
    """Boundary points per bank (rays from its free configurations)."""
    share: float = 0.5
    """Fraction of every interior and boundary batch drawn from the region banks (split equally
    among the radii); the rest comes from the uniform bank."""

    def __post_init__(self) -> None:
        if not self.radii or not all(np.isfinite(r) and r > 0 for r in self.radii):
            raise InputError(f"goal region radii must be a non-empty list of numbers > 0, got "
                             f"{list(self.radii)}")
        for name in ("n_free", "n_boundary"):
            n = getattr(self, name)
            if isinstance(n, bool) or not isinstance(n, int) or n < 1:
                raise InputError(f"goal region {name} must be an integer >= 1, got {n!r}")
        if not 0 < self.share < 1:
            raise InputError(f"goal region share must lie strictly between 0 and 1, got "
                             f"{self.share}")


def sample_around(domain: CSpaceDomain, centre: np.ndarray, n: int, rng: np.random.Generator,
                  radii: Callable[[int, np.random.Generator], np.ndarray], where: str,
                  oversample: int = 2, max_rounds: int = 10_000) -> np.ndarray:
    """n free configurations [n, dof] at distances ``radii(m, rng)`` ([m, 1]) from ``centre``
    [dof] in uniformly random directions (rejection: outside the joint limits or in collision
    is drawn again, ``oversample`` candidates per missing one); ``where`` describes the region
    for the error."""
    centre = np.asarray(centre, dtype=np.float64)
    found: list[np.ndarray] = []
    count = 0
    for _ in range(max_rounds):
        if count >= n:
            break
        m = max(64, oversample * (n - count))
        u = rng.normal(size=(m, domain.dim))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        cand = centre + radii(m, rng) * u
        keep = cand[domain.contains(cand)]
        found.append(keep)
        count += len(keep)
    else:
        raise InputError(f"{domain.name}: found {count} of {n} free configurations {where} of "
                         f"{np.round(centre, 3).tolist()}")
    return np.concatenate(found)[:n] if found else np.zeros((0, domain.dim))


def sample_ball(domain: CSpaceDomain, centre: np.ndarray, radius: float, n: int,
                rng: np.random.Generator) -> np.ndarray:
    """n free configurations [n, dof] uniform in the ball of ``radius`` around ``centre``."""
    return sample_around(domain, centre, n, rng,
                         lambda m, g: radius * g.uniform(size=(m, 1)) ** (1.0 / domain.dim),
                         f"within {radius} rad")


def goal_region_banks(domain: CSpaceDomain, goal: np.ndarray, config: GoalRegionConfig,
                      seed: int = 0, cache_dir: str | Path | None = None,
                      progress: bool = True) -> list[SampleBank]:
    """One cached bank per radius of ``config`` around ``goal`` [dof], in the order of the radii."""
    goal = np.asarray(goal, dtype=np.float64)
    banks = []
    for radius in config.radii:
        def draw(k: int, rng: np.random.Generator, radius: float = radius) -> np.ndarray:
            return sample_ball(domain, goal, radius, k, rng)

        region = {"kind": "goal_ball", "goal": goal.tolist(), "radius": float(radius)}
        banks.append(load_or_create_bank(domain, config.n_free, config.n_boundary, seed,
                                         cache_dir, progress, sampler=draw, region=region,
                                         label=f"{domain.name} goal r={radius:g}"))
    return banks
