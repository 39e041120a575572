"""The Domain interface: everything the trainer, metrics and planner may ask of a free space."""

from __future__ import annotations

from abc import ABC, abstractmethod
from pathlib import Path
from typing import Any

import numpy as np

from cspace_geodesic.core.chunking import check_chunk, ragged_ranges, weighted_groups
from cspace_geodesic.core.errors import InputError, as_points

SCREEN_MIN_STEPS = 4
"""``sampled_segment_valid`` screens only segments of at least this many times ``screen``
steps."""

SEGMENT_POINTS = 65_536
"""Default number of sampled points a segment check hands ``contains`` at once."""


class Domain(ABC):
    """A compact free space in R^dim with a sampleable boundary and inward unit normals."""

    name: str
    chunk_size: int = SEGMENT_POINTS
    """Points per chunk of ``contains`` and of the points ``segment_valid`` samples: the
    memory of a query is bounded whatever the batch."""

    @property
    @abstractmethod
    def dim(self) -> int:
        """Number of coordinates of a point."""

    @property
    @abstractmethod
    def bounds(self) -> np.ndarray:
        """Axis-aligned bounds, shape [2, dim]: row 0 the lower corner, row 1 the upper."""

    @abstractmethod
    def contains(self, x: np.ndarray) -> np.ndarray:
        """Membership of the closed domain. x: [N, dim] -> bool [N]."""

    @abstractmethod
    def sample_interior(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """n points uniform in the domain, shape [n, dim]."""

    @abstractmethod
    def sample_boundary(self, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """n points uniform on the boundary and their inward unit normals, both [n, dim]."""

    @abstractmethod
    def segment_valid(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Whether each straight segment a[i]→b[i] stays in the domain: exactly, or at points
        at most ``resolution`` apart. a, b: [N, dim] -> bool [N].

        Callers that certify paths go through domains/certification.py, not this method.
        """

    @property
    @abstractmethod
    def resolution(self) -> float | None:
        """Largest gap between the points at which ``segment_valid`` checks a segment; None
        when it checks segments exactly (polygons). Abstract, like ``prove_segments``: a
        domain (or a view wrapping one) that does not say what it can certify is an error,
        not a silent exact or unproven certification."""

    @abstractmethod
    def prove_segments(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Which segments a[i]→b[i] ([N, dim] each, already accepted by the point checks) are
        proven free between the points, bool [N]. An exact domain has nothing to prove (its
        ``segment_valid`` has decided: all True); robots prove (robot/segment_proof.py)."""

    proof_suffices: bool = False
    """``prove_segments`` accepts a segment whose ends are in the domain only when it is free
    (robots: clearance and the motion bound): certification with a proof then checks the
    ends and the proof, not the points between, which could only pass. False: the points
    decide first (an exact domain, whose proof is the default all True)."""

    def why_not_free(self, q: np.ndarray) -> str | None:
        """None when the point q [dim] is in the domain, else why not (robots name the joint
        outside its limits or the colliding links)."""
        inside = self.contains(as_points(q, self.dim, "point"))[0]
        return None if inside else f"outside the domain {self.name!r}"

    def obstacle_distance(self, x: np.ndarray) -> np.ndarray:
        """Distance of each point to the obstacles, x: [N, dim] -> [N] (the NTField speed
        model's input). Domains that cannot measure it say so."""
        raise InputError(f"domain {self.name!r} cannot measure distances to its obstacles")

    @abstractmethod
    def to_metadata(self, folder: Path | None = None) -> dict[str, Any]:
        """A JSON-serialisable description; ``domain_from_metadata`` rebuilds from it.
        ``folder``: where it is written, so that file references can be stored relative to
        it."""


def rejection_sample(
    domain: Domain, n: int, rng: np.random.Generator, max_rounds: int = 10_000
) -> np.ndarray:
    """n points uniform in ``domain`` by rejection from its bounding box, shape [n, dim]."""
    if n < 0:
        raise ValueError(f"number of samples must be >= 0, got {n}")
    low, high = domain.bounds
    found: list[np.ndarray] = []
    count = 0
    batch = max(64, 2 * n)
    for _ in range(max_rounds):
        if count >= n:
            break
        cand = rng.uniform(low, high, size=(batch, domain.dim))
        keep = cand[domain.contains(cand)]
        found.append(keep)
        count += len(keep)
    else:
        raise RuntimeError(f"rejection sampling in {domain.name!r} found {count} of {n} points")
    return np.concatenate(found, axis=0)[:n] if found else np.zeros((0, domain.dim))


def sampled_segment_valid(domain: Domain, a: np.ndarray, b: np.ndarray,
                          spacing: float, screen: int = 1) -> np.ndarray:
    """Whether each segment a[i] → b[i] ([N, dim] each) is in ``domain`` at points at most
    ``spacing`` apart, both ends included (``domain.contains``); bool [N]. The segments go to
    ``contains`` in groups of at most ``domain.chunk_size`` points (a longer segment alone).

    ``screen`` > 1 checks the same points in two passes: first every ``screen``-th point of
    each segment (and its end), then the others of the segments still free. The answer is the
    same (a subset of the same points, a colliding one refuses the segment either way); the
    colliding segments, most of a planner's trial segments, cost a fraction of their points.
    Segments of fewer than ``SCREEN_MIN_STEPS * screen`` steps (RRT*'s short motions) are
    checked whole in the first pass: a second call would cost more than their points."""
    a = as_points(a, domain.dim, "segment starts")
    b = as_points(b, domain.dim, "segment ends")
    if a.shape != b.shape:
        raise InputError(f"segment starts {list(a.shape)} and ends {list(b.shape)} differ")
    if screen < 1:
        raise InputError(f"segment check screen must be >= 1, got {screen}")
    if len(a) == 0:
        return np.ones(0, dtype=bool)
    steps = np.maximum(1, np.ceil(np.linalg.norm(b - a, axis=1) / spacing)).astype(np.int64)
    out = np.empty(len(a), dtype=bool)
    for g in weighted_groups(steps + 1, check_chunk(domain.chunk_size)):
        out[g] = _segments_free_at_points(domain, a[g], b[g], steps[g], screen)
    return out


def _segments_free_at_points(domain: Domain, a: np.ndarray, b: np.ndarray,
                             steps: np.ndarray, screen: int = 1) -> np.ndarray:
    """Segment i checked at the steps[i] + 1 points i·(1/steps[i]) of the way, the last
    exactly at b (``np.linspace``'s points), every ``screen``-th first; bool [N]."""
    counts = steps + 1
    seg, local = ragged_ranges(counts)
    frac = local * (1.0 / steps[seg])
    last = np.cumsum(counts) - 1
    frac[last] = 1.0
    pts = a[seg] + frac[:, None] * (b[seg] - a[seg])
    if screen == 1:
        free = domain.contains(pts)
        return np.bincount(seg[~free], minlength=len(a)) == 0
    coarse = (local % screen == 0) | (steps[seg] < SCREEN_MIN_STEPS * screen)  # short: at once
    coarse[last] = True
    ok = np.ones(len(a), dtype=bool)
    for part in (coarse, ~coarse):
        rows = np.flatnonzero(part & ok[seg])
        if len(rows):
            ok[seg[rows[~domain.contains(pts[rows])]]] = False
    return ok
