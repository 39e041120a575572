"""Data tuples of the shrunk free space: those whose clearance is at least the margin δ(q).

Tuples in the layer of clearance below δ(q) (samples/margin.py) lie outside the shrunk space
whose geodesic the field learns with a margin; their labels would contradict its boundary.
"""

from __future__ import annotations

import numpy as np

from cspace_geodesic.data.dataset import Dataset
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.samples.margin import MarginConfig, PairMargin, margin_at, scene_clearance


def drop_within_margin(domain: CSpaceDomain, data: Dataset, goal: np.ndarray,
                       config: MarginConfig) -> Dataset:
    """The data tuples whose clearance to the scene is at least the margin δ(q) there (with
    ``pair_quantile``: every pair at least its own margin apart)."""
    if len(data) == 0:
        return data
    goal = np.asarray(goal, dtype=np.float64)
    if config.pair_quantile is not None:
        return data.subset(np.flatnonzero(PairMargin(domain, goal, config)
                                          .satisfied(data.points)))
    goal_clearance = float(scene_clearance(domain, goal[None])[0])
    ok = scene_clearance(domain, data.points) >= margin_at(data.points, goal, config,
                                                           goal_clearance)
    return data.subset(np.flatnonzero(ok))
