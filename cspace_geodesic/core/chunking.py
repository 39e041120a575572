"""Process a batch of any size in chunks of bounded memory.

The batched queries (``contains``, ``segment_valid``, ``in_collision``, ``clearance``, the
field's d and ∇d) build per-row intermediates (forward-kinematics poses, broad-phase tables,
sampled segment points, network activations) many times the size of their input; cut into
chunks of ``chunk`` rows, their peak memory stays bounded whatever the batch
(experiments/speed/memory.py measures it).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np

from cspace_geodesic.core.errors import InputError

DEFAULT_CHUNK = 4096
"""Rows per chunk of the collision queries (Panda: a few MB of poses and tables)."""


def check_chunk(chunk: int, what: str = "chunk size") -> int:
    """``chunk`` as a positive int, else InputError."""
    if isinstance(chunk, bool) or not isinstance(chunk, int | np.integer) or chunk < 1:
        raise InputError(f"{what} must be an integer >= 1, got {chunk!r}")
    return int(chunk)


def chunk_slices(n: int, chunk: int) -> Iterator[slice]:
    """Consecutive slices of at most ``chunk`` rows covering range(n)."""
    chunk = check_chunk(chunk)
    for start in range(0, n, chunk):
        yield slice(start, min(start + chunk, n))


def map_rows(fn: Callable[..., np.ndarray], chunk: int, *arrays: np.ndarray) -> np.ndarray:
    """``fn(*arrays)`` computed ``chunk`` rows at a time and concatenated along axis 0 (the
    arrays share their first dimension; ``fn`` maps N rows to N results)."""
    n = len(arrays[0])
    if n <= chunk:
        return fn(*arrays)
    return np.concatenate([fn(*(a[s] for a in arrays)) for s in chunk_slices(n, chunk)])


def ragged_ranges(counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Groups of ``counts[i]`` rows laid end to end: each row's group and its place in it
    (0 .. counts[i] − 1), both int [sum(counts)]."""
    counts = np.asarray(counts, dtype=np.int64)
    owner = np.repeat(np.arange(len(counts)), counts)
    return owner, np.arange(len(owner)) - np.repeat(np.cumsum(counts) - counts, counts)


def weighted_groups(weights: np.ndarray, budget: int) -> Iterator[slice]:
    """Consecutive slices of rows whose summed ``weights`` (ints >= 1, e.g. points per
    segment) stay within ``budget``; a row heavier than the budget is a group of its own."""
    budget = check_chunk(budget, "point budget")
    ends = np.cumsum(weights)
    start, n = 0, len(weights)
    while start < n:
        base = ends[start - 1] if start else 0
        stop = int(np.searchsorted(ends, base + budget, side="right"))
        stop = max(stop, start + 1)
        yield slice(start, stop)
        start = stop
