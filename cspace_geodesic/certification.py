"""Certification of reported paths: segment checks finer than the Domain's own resolution.

The Domain checks a segment at points at most ``resolution`` apart, which is what OMPL's motion
validator and the descent use. A grazing contact shorter than that can slip between two
samples (the panda soak found such contacts of 0.002–0.008 rad at 0.01 rad), so every path the
planner reports is certified again with each segment cut into pieces at most
``resolution / subdivision`` long. Domains without a resolution (polygons: shapely checks the
segment exactly) are certified by their own ``segment_valid``.
"""

from __future__ import annotations

import numpy as np

from .domain import Domain
from .errors import InputError


def certify_segments(domain: Domain, a: np.ndarray, b: np.ndarray, subdivision: int = 4
                     ) -> np.ndarray:
    """Whether each segment a[i] → b[i] (both [N, dim]) is free when checked at points at most
    ``domain.resolution / subdivision`` apart; bool [N]."""
    if subdivision < 1:
        raise InputError(f"certification subdivision must be >= 1, got {subdivision}")
    resolution = getattr(domain, "resolution", None)
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if len(a) == 0:
        return np.ones(0, dtype=bool)
    if resolution is None or subdivision == 1:
        return domain.segment_valid(a, b)
    fine = resolution / subdivision
    pieces = np.maximum(1, np.ceil(np.linalg.norm(b - a, axis=1) / fine)).astype(int)
    seg = np.repeat(np.arange(len(a)), pieces + 1)
    frac = np.concatenate([np.linspace(0.0, 1.0, k + 1) for k in pieces])
    pts = a[seg] + frac[:, None] * (b[seg] - a[seg])
    ok = domain.contains(pts)
    return np.bincount(seg[~ok], minlength=len(a)) == 0
