"""Certification of reported paths: segment checks finer than the Domain's own resolution.

The Domain checks a segment at points at most ``resolution`` apart, which is what OMPL's motion
validator and the descent use. A grazing contact shorter than that can slip between two
samples (the panda soak found such contacts of 0.002–0.008 rad at 0.01 rad), so every path the
planner reports is certified again with each segment cut into pieces at most
``resolution / subdivision`` long. Domains without a resolution (polygons: shapely checks the
segment exactly) are certified by their own ``segment_valid``.

Points, however dense, can still straddle a contact (the 2000-query soak found one finger
grazing the shelf for 0.0007 rad). With ``prove`` (the planner's default), a robot segment that
passes the points is also proven free from FCL clearance at its ends and a bound on how far
the arm can move along it (robot/segment_proof.py): that proof cannot miss a contact.
"""

from __future__ import annotations

import numpy as np

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.domains.base import Domain


def certify_segments(domain: Domain, a: np.ndarray, b: np.ndarray, subdivision: int = 4,
                     prove: bool = False) -> np.ndarray:
    """Whether each segment a[i] → b[i] (both [N, dim]) is free when checked at points at most
    ``domain.resolution / subdivision`` apart and, with ``prove`` on a domain that can
    (``prove_segments_free``: robots), proven free; bool [N]."""
    if subdivision < 1:
        raise InputError(f"certification subdivision must be >= 1, got {subdivision}")
    resolution = getattr(domain, "resolution", None)
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if len(a) == 0:
        return np.ones(0, dtype=bool)
    if resolution is None or subdivision == 1:
        ok = domain.segment_valid(a, b)
    else:
        fine = resolution / subdivision
        pieces = np.maximum(1, np.ceil(np.linalg.norm(b - a, axis=1) / fine)).astype(int)
        seg = np.repeat(np.arange(len(a)), pieces + 1)
        frac = np.concatenate([np.linspace(0.0, 1.0, k + 1) for k in pieces])
        pts = a[seg] + frac[:, None] * (b[seg] - a[seg])
        free = domain.contains(pts)
        ok = np.bincount(seg[~free], minlength=len(a)) == 0
    prover = getattr(domain, "prove_segments_free", None)
    if prove and prover is not None and ok.any():
        ok[ok] = prover(a[ok], b[ok])
    return ok
