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
segment must also be proven free, which cannot miss a contact. Where the Domain's proof
suffices on its own (``proof_suffices``: robots, whose proof checks every pair the points do),
a proven segment with free ends passes every point, so with ``prove`` only the ends and the
proof are checked: the same answers, without the points (issue 16: they were a third of a
batched certification).
"""

from __future__ import annotations

import numpy as np

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.domains.base import Domain, sampled_segment_valid

POINT_SCREEN = 4
"""Certification checks every ``POINT_SCREEN``-th point of a segment first (``screen`` of
``sampled_segment_valid``): the same answers, and a colliding segment costs a fraction of its
points."""


def certify_segments(domain: Domain, a: np.ndarray, b: np.ndarray, subdivision: int = 4,
                     prove: bool = False, screen: int = POINT_SCREEN) -> np.ndarray:
    """Whether each segment a[i] → b[i] (both [N, dim]) is free when checked at points at most
    ``domain.resolution / subdivision`` apart (an exact domain: by its ``segment_valid``) and,
    with ``prove``, proven free by ``domain.prove_segments``; bool [N]. Where the Domain's
    ``proof_suffices``, segments are checked at their ends and proven, without the points
    between (they could only pass them). ``screen``:
    below the Domain's resolution, every ``screen``-th point is checked first (the same
    answers; at ``subdivision=1`` the Domain's ``segment_valid`` decides how)."""
    return _certify(domain, a, b, subdivision, prove, screen)


def _certify(domain: Domain, a: np.ndarray, b: np.ndarray, subdivision: int, prove: bool,
             screen: int, paths: np.ndarray | None = None) -> np.ndarray:
    """``certify_segments``; with ``paths`` (int [N]: segment i belongs to path ``paths[i]``,
    a path's segments in order) only each path's first refused segment is sought: segments
    after a path's first refused one (by an end, then by the points) are refused without their
    points or proof (the first refused segment of every path is the one ``certify_segments``
    gives)."""
    if subdivision < 1:
        raise InputError(f"certification subdivision must be >= 1, got {subdivision}")
    resolution = domain.resolution
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if len(a) == 0:
        return np.ones(0, dtype=bool)
    ok = np.zeros(len(a), dtype=bool)
    rest = np.ones(len(a), dtype=bool)
    alone = prove and domain.proof_suffices
    if rest.any() and (alone or paths is not None):
        # the ends first (descents run on through an obstacle once inside, so a path's first
        # colliding end bounds its first refused segment); with a proof that suffices, they
        # are all that is checked besides the proof
        rest &= _ends_inside(domain, a, b, rest)
        if paths is not None:
            rest &= ~_after_first(paths, np.flatnonzero(~rest), len(a))
    if not rest.any():
        return ok
    if alone:
        ok[rest] = True
    elif resolution is None or subdivision == 1:
        ok[rest] = domain.segment_valid(a[rest], b[rest])
    else:
        ok[rest] = sampled_segment_valid(domain, a[rest], b[rest], resolution / subdivision,
                                         screen)
    check = rest & ok
    if paths is not None and check.any():
        later = _after_first(paths, np.flatnonzero(~ok), len(a))
        check &= ~later
        ok[later] = False
    if prove and check.any():
        ok[check] = domain.prove_segments(a[check], b[check])
    return ok


def _ends_inside(domain: Domain, a: np.ndarray, b: np.ndarray, rows: np.ndarray
                 ) -> np.ndarray:
    """bool [N]: both ends of segment i (a ``rows`` one) are in the domain. A start that is
    the previous segment's end (a path) is not checked again: that end was checked."""
    inside = np.ones(len(a), dtype=bool)
    at = np.flatnonzero(rows)
    end_ok = domain.contains(b[at])
    inside[at] = end_ok
    chained = np.zeros(len(a), dtype=bool)
    chained[1:] = np.all(a[1:] == b[:-1], axis=1)
    starts = at[~chained[at]]
    if len(starts):
        inside[starts] &= domain.contains(a[starts])
    follow = at[chained[at]]
    prev_ok = np.zeros(len(a), dtype=bool)
    prev_ok[at] = end_ok
    inside[follow] &= prev_ok[follow - 1]
    return inside


def _after_first(paths: np.ndarray, refused: np.ndarray, n: int) -> np.ndarray:
    """bool [n]: segment i comes after the first of ``refused`` (indices) in its path
    ``paths[i]`` (a path's segments in order)."""
    first = np.full(int(paths.max()) + 1, n)
    if len(refused):
        np.minimum.at(first, paths[refused], refused)
    return np.arange(n) > first[paths]


def checked_segments(domain: Domain, a: np.ndarray, b: np.ndarray, prove: bool = False,
                     screen: int = 8) -> np.ndarray:
    """``certify_segments`` at the Domain's own resolution (``subdivision=1``), after a coarse
    pass at points ``screen`` times the resolution apart that rejects most colliding segments
    at a fraction of the cost (the planners' many trial segments mostly collide). The coarse
    points are not all among the fine ones, so a segment colliding only at one of them is
    refused too (it collides); everything accepted is accepted by
    ``certify_segments(domain, a, b, 1, prove)``; bool [N]."""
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
    ``certify_segments`` rejects, or None when every segment is certified (K <= 1 included).
    Segments after the first one the points refuse are not proven (they cannot be first)."""
    path = np.asarray(path, dtype=np.float64)
    if len(path) < 2:
        return None
    ok = _certify(domain, path[:-1], path[1:], subdivision, prove, POINT_SCREEN,
                  np.zeros(len(path) - 1, dtype=np.int64))
    bad = np.flatnonzero(~ok)
    return int(bad[0]) if len(bad) else None


def first_invalid_segments(domain: Domain, paths: list[np.ndarray], wave: int = 32,
                           subdivision: int = 4, prove: bool = False) -> list[int | None]:
    """``first_invalid_segment`` of each path [K_p, dim], checking ``wave`` segments of every
    unresolved path per certification call (all paths together) and a path no further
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
        owner = np.repeat(np.arange(len(parts)), [len(p) - 1 for _, p in parts])
        ok = _certify(domain, a, b, subdivision, prove, POINT_SCREEN, owner)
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
