"""Banks of free configurations and boundary points with normals, cached on disk (npz).

The cache key hashes the free space's content (``domain_hash``: the bytes of the URDF, SRDF and
meshes, joints, limits, scene, sampling parameters), the counts, the seed and, for a region
bank, the region; a change to any of them is a new file. Files are written atomically, so an
interrupted run leaves no partial bank; a lock per file makes two processes that need the same
bank build it once (the second waits and loads it: ``load_or_build``). A cache file that is
unreadable or has the wrong shapes is rebuilt, never used.
"""

from __future__ import annotations

import hashlib
import json
import logging
import time
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from cspace_geodesic.core.atomic_io import load_or_build, write_atomic
from cspace_geodesic.core.cache import default_cache_dir
from cspace_geodesic.core.errors import InputError
from cspace_geodesic.domains.cspace import BoundaryPoints, CSpaceDomain
from cspace_geodesic.domains.hashing import domain_hash

log = logging.getLogger(__name__)
BANK_FORMAT = 4  # 4: checked by coal, convex meshes as solids (issue 25); 3: obstacle points
#   are the last checked-free ray point, clearance 0 dropped, clearance rates stored
CHUNK = 256


@dataclass(frozen=True)
class SampleBank:
    """Free and boundary samples of one robot domain."""

    free: np.ndarray
    """Free configurations [N, dof]."""
    boundary: np.ndarray
    """Boundary configurations [M, dof]."""
    normals: np.ndarray
    """Inward unit normals [M, dof]."""
    on_limits: np.ndarray
    """bool [M]: the boundary point lies on a joint-limit face (else next to an obstacle)."""
    rates: np.ndarray
    """[M]: |∇q clearance| at each obstacle point (m/rad), 0 on limit faces
    (``BoundaryPoints.rates``)."""
    path: Path
    """The cache file."""
    from_cache: bool
    """Loaded rather than generated."""
    seconds_free: float
    """Generation time of the free samples (0 when loaded)."""
    seconds_boundary: float
    """Generation time of the boundary samples (0 when loaded)."""


FreeSampler = Callable[[int, np.random.Generator], np.ndarray]
"""Draws k free configurations [k, dof] (the free samples, and the starts of boundary rays)."""


def bank_key(domain: CSpaceDomain, n_free: int, n_boundary: int, seed: int,
             region: dict | None = None) -> str:
    """Hex digest identifying a bank's content (``region``: the sampler's parameters, None for
    the uniform bank)."""
    h = hashlib.sha256()
    key = {"format": BANK_FORMAT, "domain": domain_hash(domain), "n_free": n_free,
           "n_boundary": n_boundary, "seed": seed}
    if region is not None:
        key["region"] = region
    h.update(json.dumps(key, sort_keys=True).encode())
    return h.hexdigest()[:20]


def load_or_create_bank(domain: CSpaceDomain, n_free: int, n_boundary: int, seed: int = 0,
                        cache_dir: str | Path | None = None, progress: bool = True,
                        sampler: FreeSampler | None = None, region: dict | None = None,
                        label: str | None = None) -> SampleBank:
    """The bank for these parameters: from the cache if present, else sampled and cached.

    By default the free samples are uniform in the free space; ``sampler`` (with ``region``,
    its parameters for the cache key, and a ``label`` for the progress bar) draws them from a
    region instead, and the boundary rays start from its samples (samples/goal_region.py)."""
    for name, n in (("free", n_free), ("boundary", n_boundary)):
        if isinstance(n, bool) or not isinstance(n, int) or n < 0:
            raise InputError(f"number of {name} samples must be an integer >= 0, got {n!r}")
    if (sampler is None) != (region is None):
        raise ValueError("a region bank needs both its sampler and its parameters")
    cache = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    path = cache / f"{domain.name}-{bank_key(domain, n_free, n_boundary, seed, region)}.npz"
    draw = sampler or domain.sample_interior
    return load_or_build(path, lambda: load_bank(path, n_free, n_boundary, domain.dim),
                         lambda: _build(domain, n_free, n_boundary, seed, path, progress, draw,
                                        label or domain.name))


def load_bank(path: Path, n_free: int, n_boundary: int, dim: int) -> SampleBank | None:
    """The cached bank, or None when missing; a damaged file is reported and ignored."""
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as z:
            free, boundary = z["free"], z["boundary"]
            normals, on_limits, rates = z["normals"], z["on_limits"], z["rates"]
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
        log.warning("%s: unreadable cache file (%s); sampling it again", path, exc)
        return None
    shapes = (free.shape, boundary.shape, normals.shape, on_limits.shape, on_limits.dtype,
              rates.shape)
    if shapes != ((n_free, dim), (n_boundary, dim), (n_boundary, dim), (n_boundary,),
                  np.dtype(bool), (n_boundary,)):
        log.warning("%s: cache file has the wrong shapes %s; sampling it again", path, shapes)
        return None
    return SampleBank(free, boundary, normals, on_limits, rates, path, True, 0.0, 0.0)


def _build(domain: CSpaceDomain, n_free: int, n_boundary: int, seed: int, path: Path,
           progress: bool, draw: FreeSampler, label: str) -> SampleBank:
    """Sample the bank and write it to ``path`` (atomically)."""
    rng = np.random.default_rng(seed)
    free, t_free = _chunks(n_free, lambda k: draw(k, rng), domain.dim, f"{label} free",
                           progress)
    parts: list[BoundaryPoints] = []

    def boundary_chunk(k: int) -> np.ndarray:
        parts.append(domain.boundary_points(k, rng, draw))
        return parts[-1].points

    _, t_bnd = _chunks(n_boundary, boundary_chunk, domain.dim, f"{label} boundary", progress)
    if not parts:  # no boundary points asked for
        parts.append(domain.boundary_points(0, rng, draw))
    boundary, normals, on_limits, rates = (np.concatenate(column)
                                           for column in zip(*parts, strict=True))
    save_bank(path, free, boundary, normals, on_limits, rates)
    return SampleBank(free, boundary, normals, on_limits, rates, path, False, t_free, t_bnd)


def save_bank(path: Path, free: np.ndarray, boundary: np.ndarray, normals: np.ndarray,
              on_limits: np.ndarray, rates: np.ndarray) -> None:
    """Write a bank's arrays (shapes as ``SampleBank``) to ``path``, atomically."""
    def _write(tmp: Path) -> None:
        with open(tmp, "wb") as fh:
            np.savez(fh, free=free, boundary=boundary, normals=normals, on_limits=on_limits,
                     rates=rates)

    write_atomic(path, _write)


def _chunks(n: int, draw: Callable[[int], np.ndarray], dim: int, label: str,
            progress: bool) -> tuple[np.ndarray, float]:
    out = []
    start = time.perf_counter()
    with tqdm(total=n, desc=label, disable=not progress or n == 0, leave=False) as bar:
        done = 0
        while done < n:
            k = min(CHUNK, n - done)
            out.append(draw(k))
            done += k
            bar.update(k)
    arr = np.concatenate(out) if out else np.zeros((0, dim))
    return arr, time.perf_counter() - start
