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
MARGIN_FORMAT = 2  # 2: the margin is the clearance to the scene (1: self-collision pairs too)


@dataclass(frozen=True)
class MarginConfig:
    """The workspace margin of the shrunk free space."""

    delta: float = 0.03
    """Margin δ (m of workspace clearance)."""
    taper: float = 0.5
    """Within this distance of the goal (rad) the margin tapers to half the goal's clearance."""

    def __post_init__(self) -> None:
        if not (np.isfinite(self.delta) and self.delta > 0):
            raise InputError(f"margin delta must be a number > 0 (metres), got {self.delta}")
        if not (np.isfinite(self.taper) and self.taper > 0):
            raise InputError(f"margin taper must be a number > 0 (rad), got {self.taper}")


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
                                   "margin": asdict(config)}, sort_keys=True).encode())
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
        want = margin_at(bank.boundary[rows], goal, config, goal_clearance)
        moved = bank.boundary[rows] + (want / bank.rates[rows])[:, None] * bank.normals[rows]
        inside = np.all((moved >= low) & (moved <= high), axis=1)
        dist, grad = domain.robot.collision.clearance_gradient(moved, scene_only=True)
        norm = np.linalg.norm(grad, axis=1)
        good = inside & (dist >= 0.5 * want) & np.isfinite(norm) & (norm > 1e-12)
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
