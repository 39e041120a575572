"""A clearance-aware travel cost (issue 43, item 1): T(x) = min over free paths γ from x to the
goal of ∫ 1/S(γ) ds, with the speed S(x) = clip(c(x) / c_max, s_min, 1) from the arm's
workspace clearance c(x) (coal through ``Domain.obstacle_distance``, as NTFields take it).

Its optimal paths keep clearance where the free space allows and still reach every free
configuration (S ≥ s_min > 0: nothing becomes infeasible, unlike a shrunk free space). The
field stays the paper's (Soner boundary condition, factorised model); only what it is taught
changes: the Eikonal term becomes ‖∇T‖ = 1/S (``TrainConfig.cost_c_max``), and the data
labels use the same cost: ``cost_label_path`` relabels a data path with the cost to go along
it, and the goal graph's Dijkstra (data/goal_graph.py) weighs its edges by it.

``ClearanceCostConfig.calibrate`` picks c_max per robot and scene as a quantile of the free
bank's clearance: c_max is where the arm counts as "in the open". The data paths keep their
route (planned for length, then relabelled): their labels are costs along them, upper bounds
of T, as the graph's are.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.data.dataset import Dataset
from cspace_geodesic.data.goal_paths import label_path
from cspace_geodesic.domains.base import Domain


@dataclass(frozen=True)
class ClearanceCost:
    """S(c) = clip(c / c_max, s_min, 1) for clearances c (m); the cost rate is 1/S."""

    c_max: float
    """Clearance (m) from which the speed is 1."""
    s_min: float
    """The smallest speed (at contact)."""

    def __post_init__(self) -> None:
        if not (np.isfinite(self.c_max) and self.c_max > 0):
            raise InputError(f"clearance cost: c_max must be a clearance > 0 (m), got "
                             f"{self.c_max}")
        if not 0 < self.s_min < 1:
            raise InputError(f"clearance cost: s_min must be in (0, 1), got {self.s_min}")

    def speed(self, clearance: np.ndarray) -> np.ndarray:
        """S [N] from clearances [N] (inf allowed: far from everything)."""
        c = np.asarray(clearance, dtype=np.float64)
        return np.clip(c / self.c_max, self.s_min, 1.0)

    def slowness(self, domain: Domain, points: np.ndarray) -> np.ndarray:
        """1/S at ``points`` [N, dim] -> [N] (their clearance from ``domain``)."""
        if not len(points):
            return np.zeros(0)
        return 1.0 / self.speed(domain.obstacle_distance(np.asarray(points)))


@dataclass(frozen=True)
class ClearanceCostConfig:
    """How a robot run picks its ``ClearanceCost`` (``RobotDataConfig.clearance_cost``)."""

    quantile: float = 0.1
    """c_max = this quantile of the free bank's clearance (0.1: 22–31 mm on the four MBM
    development problems; chosen there against 0.5, 116–117 mm, experiments/mbm/
    clearance_cost.py)."""
    s_min: float = 0.5
    """The speed at contact: a path through contact costs 1/s_min = 2 × its length (chosen
    with the quantile, against 0.2)."""
    sample: int = 4000
    """Free bank rows whose clearance gives the quantile (the first ones: the rows are
    independent uniform samples)."""

    def __post_init__(self) -> None:
        if not 0 < self.quantile <= 1:
            raise InputError(f"clearance cost: quantile must be in (0, 1], got {self.quantile}")
        if not 0 < self.s_min < 1:
            raise InputError(f"clearance cost: s_min must be in (0, 1), got {self.s_min}")
        if self.sample < 1:
            raise InputError(f"clearance cost: sample must be >= 1, got {self.sample}")

    def calibrate(self, domain: Domain, free: np.ndarray) -> ClearanceCost:
        """The cost of a scene from its free bank [N, dim]: c_max its clearance quantile."""
        c = domain.obstacle_distance(np.asarray(free)[:self.sample])
        c = c[np.isfinite(c)]
        if not len(c) or not np.quantile(c, self.quantile) > 0:
            raise InputError(f"clearance cost: the free bank's clearance quantile "
                             f"{self.quantile} is not > 0 (is there a scene?)")
        return ClearanceCost(float(np.quantile(c, self.quantile)), self.s_min)


def cost_label_path(domain: Domain, path: np.ndarray, spacing: float,
                    cost: ClearanceCost) -> Dataset:
    """``label_path``'s points every ``spacing`` along ``path`` [K, dim] (start to goal), each
    labelled with the cost to go along the path, ∫ 1/S ds by the trapezoid rule over the
    points and the path's end [N], and gradient 1/S(x) times the unit tangent away from the
    goal [N, dim] (‖∇T‖ = 1/S)."""
    geometric = label_path(path, spacing)
    if not len(geometric):
        return geometric
    points = np.concatenate([geometric.points, np.asarray(path, dtype=np.float64)[-1:]])
    rate = cost.slowness(domain, points)
    s = np.append(geometric.distance, 0.0)  # arc length still to go; 0 at the end
    piece = 0.5 * (rate[:-1] + rate[1:]) * (s[:-1] - s[1:])
    to_go = np.cumsum(piece[::-1])[::-1]
    return Dataset(geometric.points, to_go, geometric.gradient * rate[:-1, None])


def cost_path_labels(domain: Domain, paths: tuple[np.ndarray, ...] | list[np.ndarray],
                     spacing: float, cost: ClearanceCost) -> Dataset:
    """``cost_label_path`` of every path, as one dataset."""
    return Dataset.concatenate([cost_label_path(domain, p, spacing, cost) for p in paths],
                               domain.dim)
