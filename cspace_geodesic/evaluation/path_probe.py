"""Probes along a configuration-space path: samples at a fixed arc-length spacing with their
tangents and remaining length, and the room around a free configuration (how far it can move
along random directions before it leaves the free space). experiments/robots/
approach_accuracy.py measures the field's direction error against that room."""

from __future__ import annotations

import numpy as np
from tqdm import tqdm

from cspace_geodesic.domains.cspace import CSpaceDomain


def resample(path: np.ndarray, spacing: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points every ``spacing`` of arc length along ``path`` [K, dim] (the goal, its last
    vertex, left out): points [S, dim], unit tangents toward the goal [S, dim], remaining
    length [S]."""
    seg = np.diff(path, axis=0)
    length = np.linalg.norm(seg, axis=1)
    keep = length > 1e-12
    seg, length, base = seg[keep], length[keep], path[:-1][keep]
    ends = np.concatenate([[0.0], np.cumsum(length)])
    total = ends[-1]
    s = np.arange(0.0, total - 1e-9, spacing)
    k = np.clip(np.searchsorted(ends, s, side="right") - 1, 0, len(seg) - 1)
    t = (s - ends[k]) / length[k]
    points = base[k] + t[:, None] * seg[k]
    return points, seg[k] / length[k][:, None], total - s


def room(domain: CSpaceDomain, q: np.ndarray, directions: int, rng: np.random.Generator,
         first: float = 0.005, growth: float = 1.25, largest: float = 2.0
         ) -> tuple[np.ndarray, np.ndarray]:
    """Per point q [N, dim] the median and the minimum over random unit directions of the
    first grid step at which q + ε·u is not free (``largest`` when none is), [N] rad each."""
    grid = first * growth ** np.arange(int(np.ceil(np.log(largest / first) / np.log(growth))))
    u = rng.standard_normal((len(q), directions, q.shape[1]))
    u /= np.linalg.norm(u, axis=2, keepdims=True)
    hit = np.full((len(q), directions), largest)
    open_ = np.ones((len(q), directions), dtype=bool)
    for eps in tqdm(grid, desc="room", leave=False):
        rows, cols = np.nonzero(open_)
        if not len(rows):
            break
        x = q[rows] + eps * u[rows, cols]
        free = domain.contains(x)
        hit[rows[~free], cols[~free]] = eps
        open_[rows[~free], cols[~free]] = False
    return np.median(hit, axis=1), hit.min(axis=1)
