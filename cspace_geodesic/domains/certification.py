"""The one certification of segments and paths: every planner, repair, baseline and data path.

A Domain declares what it can do (domains/base.py): ``segment_valid`` checks a segment, exactly
(``resolution`` None: polygons, shapely) or at points at most ``resolution`` apart (robots), and
``prove_segments`` proves segments free between those points (robots: robot/segment_proof.py;
the default has nothing to prove). The functions here are what callers use:

- ``certify_segments``: a batch of segments, at ``resolution / subdivision`` and, with
  ``prove``, proven; ``subdivision=1`` without ``prove`` is exactly ``segment_valid``, the check
  OMPL's motion validator makes (reference/ompl.py), so OMPL paths (the baselines, the data
  paths) are accepted by this same check;
- ``first_invalid_segment``: the first segment of one path that fails (descent, OMPL repair);
- ``first_invalid_segments``: the same for many paths at once, in waves (batched descent).

Why finer than the resolution: a grazing contact shorter than it can slip between two samples
(the panda soak found such contacts of 0.002–0.008 rad at 0.01 rad), so reported descent and
repair paths are certified with each segment cut into pieces at most ``resolution /
subdivision`` long. Points, however dense, can still straddle a contact (the 2000-query soak
found one finger grazing the shelf for 0.0007 rad); with ``prove`` (the planner's default) a
segment that passes the points must also be proven free, which cannot miss a contact.
"""

from __future__ import annotations

import numpy as np

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.domains.base import Domain, sampled_segment_valid


def certify_segments(domain: Domain, a: np.ndarray, b: np.ndarray, subdivision: int = 4,
                     prove: bool = False) -> np.ndarray:
    """Whether each segment a[i] → b[i] (both [N, dim]) is free when checked at points at most
    ``domain.resolution / subdivision`` apart (an exact domain: by its ``segment_valid``) and,
    with ``prove``, proven free by ``domain.prove_segments``; bool [N]. With ``prove``, the
    segments ``domain.prove_segments_fast`` proves are accepted first, without those checks
    (they could only pass them: the two levels of robots, docs/sphere-geometry.md)."""
    if subdivision < 1:
        raise InputError(f"certification subdivision must be >= 1, got {subdivision}")
    resolution = domain.resolution
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if len(a) == 0:
        return np.ones(0, dtype=bool)
    fast = domain.prove_segments_fast(a, b) if prove else np.zeros(len(a), dtype=bool)
    ok = fast.copy()
    rest = ~fast
    if not rest.any():
        return ok
    if resolution is None or subdivision == 1:
        ok[rest] = domain.segment_valid(a[rest], b[rest])
    else:
        ok[rest] = sampled_segment_valid(domain, a[rest], b[rest], resolution / subdivision)
    check = rest & ok
    if prove and check.any():
        ok[check] = domain.prove_segments(a[check], b[check])
    return ok


def checked_segments(domain: Domain, a: np.ndarray, b: np.ndarray, prove: bool = False,
                     screen: int = 8) -> np.ndarray:
    """``certify_segments`` at the Domain's own resolution (``subdivision=1``), after a coarse
    pass at ``screen`` times the resolution that rejects most colliding segments at a fraction
    of the cost (the planners' many trial segments mostly collide). Accepts exactly what
    ``certify_segments(domain, a, b, 1, prove)`` accepts; bool [N]."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if domain.resolution is None or len(a) == 0 or screen <= 1:
        return certify_segments(domain, a, b, 1, prove)
    ok = sampled_segment_valid(domain, a, b, domain.resolution * screen)
    if ok.any():
        ok[ok] = certify_segments(domain, a[ok], b[ok], 1, prove)
    return ok


def first_invalid_segment(domain: Domain, path: np.ndarray, subdivision: int = 4,
                          prove: bool = False) -> int | None:
    """Index of the first segment of ``path`` [K, dim] (segment i: waypoint i → i + 1) that
    ``certify_segments`` rejects, or None when every segment is certified (K <= 1 included)."""
    path = np.asarray(path, dtype=np.float64)
    if len(path) < 2:
        return None
    bad = np.flatnonzero(~certify_segments(domain, path[:-1], path[1:], subdivision, prove))
    return int(bad[0]) if len(bad) else None


def first_invalid_segments(domain: Domain, paths: list[np.ndarray], wave: int = 32,
                           subdivision: int = 4, prove: bool = False) -> list[int | None]:
    """``first_invalid_segment`` of each path [K_p, dim], checking ``wave`` segments of every
    unresolved path per ``certify_segments`` call (all paths together) and a path no further
    than its first rejected segment. Certification answers per segment, so the indices are the
    ones ``first_invalid_segment`` gives path by path."""
    if wave < 1:
        raise InputError(f"wave must be >= 1 segment, got {wave}")
    first: list[int | None] = [None] * len(paths)
    todo = [k for k, p in enumerate(paths) if len(p) > 1]
    offset = 0
    while todo:
        parts = [(k, paths[k][offset:offset + wave + 1]) for k in todo]
        a = np.concatenate([p[:-1] for _, p in parts])
        b = np.concatenate([p[1:] for _, p in parts])
        ok = certify_segments(domain, a, b, subdivision, prove)
        at, nxt = 0, []
        for k, p in parts:
            seg = ok[at:at + len(p) - 1]
            at += len(p) - 1
            bad = np.flatnonzero(~seg)
            if len(bad):
                first[k] = offset + int(bad[0])
            elif offset + wave < len(paths[k]) - 1:
                nxt.append(k)
        todo, offset = nxt, offset + wave
    return first
