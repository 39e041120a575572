"""Room to spare: the free space shrunk by a workspace margin δ, tapering to the goal's clearance.

The margin is the clearance to the scene's obstacles: self-collision boundaries stay exact (two
links of an arm may be millimetres apart over the whole C-space, as the UR5's wrist and flange
are; a margin on them dropped every data tuple of the UR5).

A descent that follows a learned shortest path with any error grazes the obstacles the path
grazes. Learning the geodesic of the free space shrunk by δ (workspace clearance ≥ δ) gives the
certified descent a cushion against the true geometry. The shrunk boundary's Soner points come
from the bank's obstacle points: each moves along its inward normal n by δ(q) / |∇q c| (first
order: the clearance c grows by δ), its clearance and normal are computed again there, and it is
kept when the clearance reached at least half of δ(q) (and the joint limits hold). Joint-limit
points are unchanged (the limits are exact). Data tuples whose clearance is below δ(q) are
dropped (data/margin_data.py): they lie in the layer the shrunk space excludes. Near the goal
the margin tapers linearly, over ``taper`` rad, to half the goal's own clearance (when that is
below δ), so that the goal stays inside: MBM goals are grasps millimetres from objects.

With ``pair_quantile`` the margin is per pair of a robot collision object and an obstacle
(``PairMargin``): each pair's δ is capped at half that quantile of the pair's distance over
uniform free configurations, and the taper ends at half the pair's own distance at the goal. A
pair that is a constant 2.9 cm apart in every configuration (the UR5's shoulder above its
table) then gets 1.45 cm instead of removing every data tuple, while the pairs that move keep δ.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from cspace_geodesic.core.atomic_io import load_or_build
from cspace_geodesic.core.errors import InputError
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.samples.bank import SampleBank, load_bank, save_bank

CHUNK = 256
MARGIN_FORMAT = 3  # 3: coal distances (issue 25); 2: the margin is the clearance to the scene
#   (1: self-collision pairs too)


@dataclass(frozen=True)
class MarginConfig:
    """The workspace margin of the shrunk free space."""

    delta: float = 0.03
    """Margin δ (m of workspace clearance)."""
    taper: float = 0.5
    """Within this distance of the goal (rad) the margin tapers to half the goal's clearance."""
    pair_quantile: float | None = None
    """Per-pair margins (``PairMargin``): each robot-object–obstacle pair's δ is capped at half
    this quantile of its distance over uniform free configurations (None: one margin on the
    clearance to the scene)."""

    def __post_init__(self) -> None:
        if not (np.isfinite(self.delta) and self.delta > 0):
            raise InputError(f"margin delta must be a number > 0 (metres), got {self.delta}")
        if not (np.isfinite(self.taper) and self.taper > 0):
            raise InputError(f"margin taper must be a number > 0 (rad), got {self.taper}")
        if self.pair_quantile is not None and not 0 < self.pair_quantile < 1:
            raise InputError(f"margin pair_quantile must lie strictly between 0 and 1, got "
                             f"{self.pair_quantile}")


class PairMargin:
    """The margin of every (moving robot object, obstacle) pair, for ``pair_quantile``."""

    def __init__(self, domain: CSpaceDomain, goal: np.ndarray, config: MarginConfig,
                 samples: int = 300, seed: int = 0) -> None:
        """Caps from the pair distances at ``samples`` uniform free configurations (their own
        seed, so every bank of a run gets the same margins)."""
        if config.pair_quantile is None:
            raise InputError("per-pair margins need MarginConfig.pair_quantile")
        self.collision = domain.robot.collision
        self.columns = np.flatnonzero(self.collision.checked_pairs()[1] < 0)
        """Columns of ``checked_pairs`` that are scene pairs, [P]."""
        self.goal = np.asarray(goal, dtype=np.float64)
        self.taper = config.taper
        typical = self.distances(domain.sample_interior(samples, np.random.default_rng(seed)))
        self.delta = np.minimum(config.delta,
                                0.5 * np.quantile(typical, config.pair_quantile, axis=0))
        """Each pair's margin away from the goal (m), [P]."""
        self.floor = np.minimum(self.delta, 0.5 * self.distances(self.goal[None])[0])
        """Each pair's margin at the goal (m), [P]."""

    def distances(self, q: np.ndarray, need: np.ndarray | None = None) -> np.ndarray:
        """Distance (m) of every scene pair at configurations q [N, dof], [N, P]; with ``need``
        [N, P], a bounding-volume lower bound stands where it is already at least ``need``."""
        q = np.asarray(q, dtype=np.float64)
        out = self.collision.pair_lower_bounds(self.collision.object_poses(q))[:, self.columns]
        rows, cols = np.nonzero(out < need if need is not None else np.ones_like(out, bool))
        if len(rows):
            out[rows, cols] = self.collision.pair_distances(q, rows, self.columns[cols])
        return out

    def at(self, q: np.ndarray) -> np.ndarray:
        """The margin of every pair at configurations q [N, dof], [N, P] (tapered near the
        goal)."""
        t = np.minimum(1.0, np.linalg.norm(q - self.goal, axis=1) / self.taper)[:, None]
        return self.floor + (self.delta - self.floor) * t

    def satisfied(self, q: np.ndarray, factor: float = 1.0) -> np.ndarray:
        """bool [N]: every pair of q [N, dof] is at least ``factor`` times its margin apart."""
        want = factor * self.at(q)
        return np.all(self.distances(q, want) >= want, axis=1)


def margin_at(q: np.ndarray, goal: np.ndarray, config: MarginConfig,
              goal_clearance: float) -> np.ndarray:
    """The margin δ(q) [N] at configurations q [N, dof]: δ beyond ``taper`` rad from the goal,
    falling linearly to min(δ, goal_clearance / 2) at the goal."""
    floor = min(config.delta, 0.5 * goal_clearance)
    t = np.minimum(1.0, np.linalg.norm(q - goal, axis=1) / config.taper)
    return floor + (config.delta - floor) * t


def shrink_bank(domain: CSpaceDomain, bank: SampleBank, goal: np.ndarray, config: MarginConfig,
                progress: bool = True) -> SampleBank:
    """``bank`` with its obstacle points moved onto the shrunk boundary (cached beside it)."""
    goal = np.asarray(goal, dtype=np.float64)
    h = hashlib.sha256(json.dumps({"format": MARGIN_FORMAT, "bank": bank.path.name,
                                   "goal": goal.tolist(),
                                   "margin": {k: v for k, v in asdict(config).items()
                                              if v is not None}}, sort_keys=True).encode())
    path = bank.path.with_name(f"{bank.path.stem}-margin-{h.hexdigest()[:12]}.npz")
    return load_or_build(path, lambda: load_bank(path, len(bank.free), len(bank.boundary),
                                                 domain.dim),
                         lambda: _shrink(domain, bank, goal, config, path, progress))


def scene_clearance(domain: CSpaceDomain, q: np.ndarray) -> np.ndarray:
    """Clearance (m) of configurations q [N, dof] to the scene's obstacles, [N]."""
    return domain.robot.collision.clearance(q, scene_only=True).distance


def _shrink(domain: CSpaceDomain, bank: SampleBank, goal: np.ndarray, config: MarginConfig,
            path: Path, progress: bool) -> SampleBank:
    goal_clearance = float(scene_clearance(domain, goal[None])[0])
    pairs = PairMargin(domain, goal, config) if config.pair_quantile is not None else None
    candidates = np.flatnonzero(~bank.on_limits & (bank.rates > 0))
    near = domain.robot.collision.clearance(bank.boundary[candidates])
    obstacle = candidates[~near.other_is_link]  # self-collision boundary points stay
    boundary, normals = bank.boundary.copy(), bank.normals.copy()
    rates = bank.rates.copy()
    keep = np.ones(len(boundary), dtype=bool)
    low, high = domain.bounds
    for start in tqdm(range(0, len(obstacle), CHUNK), desc=f"{domain.name} margin",
                      disable=not progress, leave=False):
        rows = obstacle[start:start + CHUNK]
        here = bank.boundary[rows]
        if pairs is None:
            want = margin_at(here, goal, config, goal_clearance)
        else:  # the margin of the pair the point touches
            nearest = np.argmin(pairs.distances(here), axis=1)
            want = pairs.at(here)[np.arange(len(rows)), nearest]
        moved = here + (want / bank.rates[rows])[:, None] * bank.normals[rows]
        inside = np.all((moved >= low) & (moved <= high), axis=1)
        dist, grad = domain.robot.collision.clearance_gradient(moved, scene_only=True)
        norm = np.linalg.norm(grad, axis=1)
        good = inside & np.isfinite(norm) & (norm > 1e-12)
        if pairs is None:
            good &= dist >= 0.5 * want
        elif good.any():
            good[good] = pairs.satisfied(moved[good], 0.5)
        if good.any():  # and free of self-collision
            good[good] = ~domain.robot.collision.in_collision(moved[good])
        boundary[rows[good]] = moved[good]
        normals[rows[good]] = grad[good] / norm[good, None]
        rates[rows[good]] = norm[good]
        keep[rows[~good]] = False
    # rows that could not be moved are replaced by kept ones, so the bank keeps its size
    fill = np.flatnonzero(keep)
    if not len(fill):
        raise RuntimeError(f"{domain.name}: no boundary point could be moved by the margin "
                           f"{config.delta} m")
    lost = np.flatnonzero(~keep)
    src = fill[np.random.default_rng(0).integers(0, len(fill), size=len(lost))]
    boundary[lost], normals[lost], rates[lost] = boundary[src], normals[src], rates[src]
    on_limits = bank.on_limits.copy()
    on_limits[lost] = on_limits[src]
    save_bank(path, bank.free, boundary, normals, on_limits, rates)
    return SampleBank(bank.free, boundary, normals, on_limits, rates, path, False, 0.0, 0.0)
