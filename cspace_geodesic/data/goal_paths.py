"""Sparse data tuples from shortest paths: d = arc length left, ∇d = tangent away from the goal.

K random free starts (by default spread out by farthest-point selection) are joined to the goal
by near-shortest paths: by default all through one lazy roadmap rooted at the goal
(data/roadmap.py) and batched shortcutting (data/shortcut.py), deterministic for a seed and
certified with the proof of reported paths; or by one OMPL query per start (``planner`` an OMPL
planner, e.g. RRTstar, AORRTC) under a time budget, then simplified, in parallel
(``run_parallel``: process pool, or Ray), kept when OMPL solved it exactly (every motion
accepted by OMPL's motion validator: the one certification, domains/certification.py, at the
Domain's own resolution). Points are placed along each path every ``spacing`` rad of arc length
(start included, goal excluded); each is labelled with the path length remaining to the goal and
the unit tangent pointing away from the goal (the negated direction of travel). The result is
cached as an npz keyed by the domain hash, goal and parameters (OMPL under a time budget is
timing-dependent, so the cache is what makes such a run repeatable). A lock per cache file makes
two runs that need the same data agree on it: the first plans and writes, the second waits and
loads the same paths. A damaged cache file is planned again, never used.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import time
import zipfile
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from cspace_geodesic.core.atomic_io import load_or_build, write_atomic
from cspace_geodesic.core.errors import InputError
from cspace_geodesic.core.parallel import run_parallel
from cspace_geodesic.data.dataset import Dataset
from cspace_geodesic.data.roadmap import LazyRoadmap, RoadmapConfig
from cspace_geodesic.data.shortcut import shortcut_paths
from cspace_geodesic.domains.certification import first_invalid_segment
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.domains.endpoints import check_endpoint
from cspace_geodesic.domains.hashing import domain_hash
from cspace_geodesic.reference.ompl import OmplConfig, plan_task
from cspace_geodesic.samples.bank import default_cache_dir
from cspace_geodesic.samples.goal_region import sample_around

log = logging.getLogger(__name__)
DATA_FORMAT = 2  # 2: paths checked and proven by coal (issue 25); 1: by python-fcl
ROADMAP = "roadmap"
"""``PathDataConfig.planner`` of the roadmap data paths (the default)."""


@dataclass(frozen=True)
class PathDataConfig:
    """How the OMPL data tuples are generated."""

    paths: int = 10
    """Number of shortest paths K (each from a random free start to the goal)."""
    planner: str = ROADMAP
    """``"roadmap"`` (one lazy roadmap rooted at the goal for all paths, data/roadmap.py, then
    batched shortcutting), or an OMPL planner (one query per path, e.g. RRTstar, AORRTC)."""
    budget: float = 2.0
    """OMPL: planning time per path (s)."""
    simplify: float = 0.5
    """OMPL: simplification time per path (s)."""
    roadmap: RoadmapConfig = RoadmapConfig()
    """roadmap: its nodes and edges."""
    shortcut_rounds: int = 60
    """roadmap: rounds of batched random shortcuts (data/shortcut.py) of the roadmap paths."""
    spacing: float = 0.05
    """Arc length between labelled points along a path (rad)."""
    first_solution: bool = False
    """Stop each path at OMPL's first exact solution (then simplify): quick, less optimal."""
    spread_starts: bool = True
    """Pick the starts by farthest-point selection among 50·K random free configurations (so
    the few paths cover the space); False: K plain random free starts."""
    max_failures: int = 10
    """Starts OMPL may fail on (no exact path in budget) before giving up."""
    seed: int = 0
    """Seed of the starts and of OMPL."""
    shell: tuple[float, float] | None = None
    """(inner, outer): draw the starts at a distance from the goal uniform in [inner, outer]
    (rad, Euclidean in joint space; free, within the limits) instead of over the whole space:
    short paths that label the final approach (``spread_starts`` is then ignored)."""

    def __post_init__(self) -> None:
        if isinstance(self.paths, bool) or not isinstance(self.paths, int) or self.paths < 0:
            raise InputError(f"number of OMPL paths must be an integer >= 0, got {self.paths!r}")
        if not self.spacing > 0:
            raise InputError(f"path point spacing must be > 0, got {self.spacing}")
        if self.max_failures < 0:
            raise InputError(f"max_failures must be >= 0, got {self.max_failures}")
        if self.planner != ROADMAP:
            OmplConfig(planner=self.planner, budget=self.budget, simplify=self.simplify)
        if isinstance(self.shortcut_rounds, bool) or not isinstance(self.shortcut_rounds, int) \
                or self.shortcut_rounds < 0:
            raise InputError(f"shortcut_rounds must be an integer >= 0, got "
                             f"{self.shortcut_rounds!r}")
        if self.shell is not None:
            inner, outer = self.shell
            if not (np.isfinite(outer) and 0 <= inner < outer):
                raise InputError(f"path start shell must be (inner, outer) with 0 <= inner < "
                                 f"outer, got {self.shell}")


def shell_paths_config(paths: int, seed: int, shell: tuple[float, float] = (0.3, 1.5),
                       planner: str = ROADMAP) -> PathDataConfig:
    """The short data paths of the final approach: ``paths`` paths from starts ``shell`` rad
    from the goal, one failure allowed per path; by the roadmap (default), or by an OMPL
    planner (2 s each, simplified 0.2 s)."""
    return PathDataConfig(paths=paths, planner=planner, budget=2.0, simplify=0.2,
                          max_failures=max(paths, 1), seed=seed, shell=shell)


@dataclass(frozen=True)
class PathData:
    """The OMPL paths and the data tuples along them."""

    dataset: Dataset
    """Labelled points: [N, dof], [N], [N, dof]."""
    paths: tuple[np.ndarray, ...]
    """Each path's waypoints [K_i, dof], start first, goal last."""
    lengths: np.ndarray
    """Length of each path [P]."""
    failures: int
    """Starts for which OMPL found no exact path within the budget."""
    seconds: float
    """Generation time (0 when loaded from the cache)."""
    path: Path | None
    """The cache file, if any."""
    from_cache: bool

    @property
    def n_paths(self) -> int:
        return len(self.paths)

    @property
    def n_points(self) -> int:
        return len(self.dataset)

    def summary(self) -> dict:
        """Counts and timings for reports (JSON)."""
        return {"paths": self.n_paths, "points": self.n_points, "failures": self.failures,
                "mean_length": float(self.lengths.mean()) if len(self.lengths) else None,
                "seconds": self.seconds, "from_cache": self.from_cache,
                "cache": str(self.path) if self.path else None}


def label_path(path: np.ndarray, spacing: float) -> Dataset:
    """Points every ``spacing`` along ``path`` [K, dof] (start to goal, goal excluded), with the
    remaining arc length [N] and the unit tangent pointing away from the goal [N, dof]."""
    path = np.asarray(path, dtype=np.float64)
    seg = np.diff(path, axis=0)
    seg_len = np.linalg.norm(seg, axis=1)
    keep = seg_len > 1e-12
    seg, seg_len, heads = seg[keep], seg_len[keep], path[:-1][keep]
    dim = path.shape[1]
    if len(seg) == 0:
        return Dataset(np.zeros((0, dim)), np.zeros(0), np.zeros((0, dim)))
    cum = np.concatenate([[0.0], np.cumsum(seg_len)])
    total = cum[-1]
    s = np.arange(0.0, total - 1e-9, spacing)
    idx = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seg) - 1)
    direction = seg[idx] / seg_len[idx, None]
    points = heads[idx] + (s - cum[idx])[:, None] * direction
    return Dataset(points, total - s, -direction)


def _cache_key(domain: CSpaceDomain, goal: np.ndarray, config: PathDataConfig) -> str:
    h = hashlib.sha256(json.dumps({"format": DATA_FORMAT, "domain": domain_hash(domain),
                                   "goal": goal.tolist(), "config": asdict(config)},
                                  sort_keys=True).encode())
    return h.hexdigest()[:20]


def ompl_path_data(domain: CSpaceDomain, goal: np.ndarray | None, config: PathDataConfig,
                   workers: int = 1, ray_address: str | None = None,
                   cache_dir: str | Path | None = None, use_cache: bool = True) -> PathData:
    """K OMPL shortest paths to ``goal`` (default: the robot's) and their data tuples."""
    goal = domain.robot.goal if goal is None else np.asarray(goal, dtype=np.float64)
    check_endpoint(domain, goal, "goal")
    cache = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    file = cache / f"{domain.name}-paths-{_cache_key(domain, goal, config)}.npz"
    if not use_cache:
        return _generate(domain, goal, config, workers, ray_address, None)

    def build() -> PathData:
        data = _generate(domain, goal, config, workers, ray_address, file)
        _save(file, data, domain.dim)
        return data

    return load_or_build(file, lambda: _load(file, config.spacing, domain.dim), build)


def _generate(domain: CSpaceDomain, goal: np.ndarray, config: PathDataConfig, workers: int,
              ray_address: str | None, file: Path | None) -> PathData:
    """Plan the K paths (in parallel) and label them."""
    rng = np.random.default_rng(np.random.SeedSequence([config.seed, 3]))

    def endpoints(need: int) -> np.ndarray:
        starts = (_shell_starts(domain, goal, need, config.shell, rng) if config.shell else
                  _starts(domain, goal, need, config.spread_starts, rng))
        return np.stack([starts, np.broadcast_to(goal, starts.shape)], axis=1)

    def no_path(failures: int, found: int) -> str:
        return (f"{domain.name}: OMPL {config.planner} found no exact path to the goal "
                f"{np.round(goal, 4).tolist()} within {config.budget} s from {failures} random "
                f"starts (found {found} of {config.paths}); raise the budget or check that the "
                f"goal is reachable")

    if config.planner == ROADMAP:
        paths, failures, seconds = roadmap_paths(domain, goal, config, endpoints)
    else:
        paths, failures, seconds = plan_exact_paths(domain, config, endpoints, workers,
                                                    ray_address, no_path)
    return _from_paths(paths, config.spacing, domain.dim, failures, seconds, file)


def plan_exact_paths(domain: CSpaceDomain, config: PathDataConfig,
                     endpoints: Callable[[int], np.ndarray], workers: int,
                     ray_address: str | None, no_path: Callable[[int, int], str]
                     ) -> tuple[tuple[np.ndarray, ...], int, float]:
    """Plan ``config.paths`` exact OMPL paths in parallel between the endpoints that
    ``endpoints(need)`` draws ([need, 2, dof]: start, goal), drawing again for the failures;
    more than ``config.max_failures`` failures raise InputError(``no_path(failures, found)``).
    Returns the paths in a stable order (whatever the completion order), the failure count and
    the seconds taken."""
    meta = domain.to_metadata()
    t0 = time.perf_counter()
    found: list[tuple[int, np.ndarray]] = []
    failures, attempt = 0, 0
    while len(found) < config.paths:
        tasks = []
        for start, goal in endpoints(config.paths - len(found)):
            ompl = OmplConfig(planner=config.planner, budget=config.budget,
                              simplify=config.simplify, first_solution=config.first_solution,
                              seed=config.seed * 100_003 + attempt)
            tasks.append((attempt, meta, start, goal, ompl))
            attempt += 1
        for outcome in run_parallel(plan_task, tasks, workers, ray_address):
            if not outcome.ok:
                raise RuntimeError(f"OMPL data worker failed:\n{outcome.error}")
            if outcome.value.exact:
                found.append((outcome.task[0], outcome.value.path))
            else:
                failures += 1
        if failures > config.max_failures:
            raise InputError(no_path(failures, len(found)))
    found.sort(key=lambda item: item[0])
    return tuple(p for _, p in found), failures, time.perf_counter() - t0


def roadmap_paths(domain: CSpaceDomain, goal: np.ndarray, config: PathDataConfig,
                  endpoints: Callable[[int], np.ndarray]
                  ) -> tuple[tuple[np.ndarray, ...], int, float]:
    """``config.paths`` paths to ``goal`` from one lazy roadmap (data/roadmap.py), shortcut
    (data/shortcut.py, every shortcut proven) and certified with the proof of reported paths
    (``first_invalid_segment`` at subdivision 4, ``prove``); a path that fails it falls back
    to its unshortened route, and a route edge the proof refuses is blocked in the roadmap (its
    edges were checked at the Domain's resolution only). Starts the roadmap cannot connect
    (e.g. in a pocket of the free space cut off from the goal) are replaced by nodes the
    roadmap has already joined to the goal (``retry_starts``: spread out, or in the shell);
    more than ``config.max_failures`` failures raise InputError naming them. Deterministic for
    a seed: no time budget is involved. Returns (paths, failures, seconds)."""
    t0 = time.perf_counter()
    rng = np.random.default_rng(np.random.SeedSequence([config.seed, 4]))
    roadmap = LazyRoadmap(domain, goal, rng, config.roadmap)
    found: list[np.ndarray] = []
    failed: list[np.ndarray] = []
    while len(found) < config.paths:
        need = config.paths - len(found)
        starts = (retry_starts(roadmap, goal, need, config, [p[0] for p in found] + failed,
                               rng) if failed else None)
        if starts is None:
            starts = endpoints(need)[:, 0]
        routes = roadmap.paths_to_goal(roadmap.add_nodes(starts))
        failed += [s for s, r in zip(starts, routes, strict=True) if r is None]
        reached = [r for r in routes if r is not None]
        for route, path in zip(reached, shortcut_paths(domain, reached, rng,
                                                       rounds=config.shortcut_rounds,
                                                       prove=True), strict=True):
            if first_invalid_segment(domain, path, subdivision=4, prove=True) is None:
                found.append(path)
                continue
            bad = first_invalid_segment(domain, route, subdivision=4, prove=True)
            if bad is None:  # a shortcut failed the final proof, the route itself passes
                found.append(route)
            else:  # a roadmap edge the final proof refuses: blocked, the start counts failed
                roadmap.block(route[bad], route[bad + 1])
                failed.append(route[0])
        if len(failed) > config.max_failures:
            shown = "; ".join(str(np.round(q, 3).tolist()) for q in failed[:5])
            raise InputError(
                f"{domain.name}: the data roadmap ({len(roadmap.nodes)} nodes) connected "
                f"{len(found)} of {config.paths} starts to the goal {np.round(goal, 4).tolist()}; "
                f"{len(failed)} starts failed (first: {shown}). Check that the goal is "
                f"reachable, or give the roadmap more nodes (RoadmapConfig.nodes, "
                f"goal_nodes) or plan the data with OMPL (--path-planner RRTConnect "
                f"--path-budget 10)")
    return tuple(found[:config.paths]), len(failed), time.perf_counter() - t0


def retry_starts(roadmap: LazyRoadmap, goal: np.ndarray, n: int, config: PathDataConfig,
                 taken: list[np.ndarray], rng: np.random.Generator) -> np.ndarray | None:
    """n starts [n, dof] among the roadmap's nodes already joined to the goal
    (``LazyRoadmap.settled_nodes``), within ``config.shell`` when set; spread out (the
    farthest from the goal and from ``taken`` and each other) with ``config.spread_starts``,
    else at random. None when fewer than n such nodes exist."""
    cand = roadmap.nodes[roadmap.settled_nodes()]
    if config.shell is not None:
        gap = np.linalg.norm(cand - goal, axis=1)
        cand = cand[(gap >= config.shell[0]) & (gap <= config.shell[1])]
    for q in taken:
        cand = cand[np.linalg.norm(cand - q, axis=1) > 1e-9]
    if len(cand) < n:
        return None
    if not config.spread_starts or config.shell is not None:
        return cand[rng.choice(len(cand), size=n, replace=False)]
    return _farthest(cand, [goal, *taken], n)


def _farthest(cand: np.ndarray, fixed: list[np.ndarray], n: int) -> np.ndarray:
    """n rows of ``cand`` [m, dof] picked greedily, each the farthest (Euclidean) from the
    ``fixed`` points and the rows picked before it."""
    nearest = np.min([np.linalg.norm(cand - f, axis=1) for f in fixed], axis=0)
    chosen = []
    for _ in range(n):
        k = int(np.argmax(nearest))
        chosen.append(k)
        nearest = np.minimum(nearest, np.linalg.norm(cand - cand[k], axis=1))
    return cand[chosen]


def _starts(domain: CSpaceDomain, goal: np.ndarray, n: int, spread: bool,
            rng: np.random.Generator) -> np.ndarray:
    """n random free starts [n, dof]; with ``spread``, greedily the farthest (Euclidean) from
    the goal and from each other among 50·n random candidates."""
    if not spread:
        return domain.sample_interior(n, rng)
    return _farthest(domain.sample_interior(50 * n, rng), [goal], n)


def _shell_starts(domain: CSpaceDomain, goal: np.ndarray, n: int, shell: tuple[float, float],
                  rng: np.random.Generator) -> np.ndarray:
    """n free starts [n, dof] at a distance from ``goal`` uniform in ``shell`` (inner, outer),
    in uniformly random directions."""
    return sample_around(domain, goal, n, rng,
                         lambda m, g: g.uniform(shell[0], shell[1], size=(m, 1)),
                         f"{shell[0]}-{shell[1]} rad (widen the shell)", oversample=4)


def merge_path_data(parts: list[PathData]) -> PathData:
    """The paths and data tuples of several ``PathData`` as one (the first one's cache file)."""
    first = parts[0]
    if len(parts) == 1:
        return first
    ds = Dataset.concatenate([p.dataset for p in parts], first.dataset.points.shape[1])
    return PathData(ds, tuple(q for p in parts for q in p.paths),
                    np.concatenate([p.lengths for p in parts]), sum(p.failures for p in parts),
                    sum(p.seconds for p in parts), first.path, all(p.from_cache for p in parts))


HELD_OUT_SEED = 7919
"""Added to a data config's seed for its held-out paths (other starts, other OMPL runs)."""


def held_out_config(config: PathDataConfig) -> PathDataConfig:
    """The paths whose tuples are held out from training: 10 % of ``config.paths`` (at least
    one), planned like them from starts of another seed. Planned besides the training paths,
    so the training data is what it is without them (whole paths: the tuples along one path
    are near copies of each other, single held-out tuples would measure nothing)."""
    return replace(config, paths=max(1, math.ceil(0.1 * config.paths)),
                   seed=config.seed + HELD_OUT_SEED)


def _from_paths(paths: tuple[np.ndarray, ...], spacing: float, dim: int, failures: int,
                seconds: float, file: Path | None, from_cache: bool = False) -> PathData:
    ds = Dataset.concatenate([label_path(p, spacing) for p in paths], dim)
    lengths = np.array([np.linalg.norm(np.diff(p, axis=0), axis=1).sum() for p in paths])
    return PathData(ds, paths, lengths, failures, seconds, file, from_cache)


def _save(file: Path, data: PathData, dim: int) -> None:
    counts = np.array([len(p) for p in data.paths], dtype=np.int64)
    vertices = np.concatenate(data.paths) if data.paths else np.zeros((0, dim))

    def _write(tmp: Path) -> None:
        with open(tmp, "wb") as fh:
            np.savez(fh, vertices=vertices, counts=counts, failures=data.failures,
                     seconds=data.seconds)

    write_atomic(file, _write)


def _load(file: Path, spacing: float, dim: int) -> PathData | None:
    """The cached paths, or None when missing; a damaged file is reported and ignored."""
    if not file.is_file():
        return None
    try:
        with np.load(file, allow_pickle=False) as z:
            vertices, counts = z["vertices"], z["counts"]
            failures = int(z["failures"])
    except (OSError, ValueError, KeyError, TypeError, EOFError, zipfile.BadZipFile) as exc:
        log.warning("%s: unreadable cache file (%s); planning the paths again", file, exc)
        return None
    if (vertices.ndim != 2 or vertices.shape[1] != dim or counts.ndim != 1
            or counts.dtype.kind not in "iu" or np.any(counts < 2)
            or int(counts.sum()) != len(vertices) or not np.all(np.isfinite(vertices))):
        log.warning("%s: cache file has inconsistent paths; planning them again", file)
        return None
    paths = tuple(np.split(vertices, np.cumsum(counts)[:-1])) if len(counts) else ()
    return _from_paths(paths, spacing, dim, failures, 0.0, file, from_cache=True)
