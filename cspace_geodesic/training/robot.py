"""One robot run: sample banks -> OMPL data tuples -> train d(·, goal) with the 2D trainer.

Interior and boundary points come from the cached banks (``BankedDomain``), data tuples from
OMPL shortest paths (``ompl_data``), optionally corrupted by the paper's noise. The saved field
carries the domain hash, so it is refused for another robot config.
"""

from __future__ import annotations

import math
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np
import torch

from cspace_geodesic.core.atomic_io import write_json
from cspace_geodesic.core.errors import InputError
from cspace_geodesic.data.clearance_cost import (
    ClearanceCost,
    ClearanceCostConfig,
    cost_path_labels,
)
from cspace_geodesic.data.dataset import Dataset, add_noise
from cspace_geodesic.data.goal_graph import GoalGraphConfig, goal_graph
from cspace_geodesic.data.goal_paths import (
    PathData,
    PathDataConfig,
    held_out_config,
    merge_path_data,
    ompl_path_data,
    shell_paths_config,
)
from cspace_geodesic.data.margin_data import drop_within_margin
from cspace_geodesic.data.pair_paths import ompl_pair_data
from cspace_geodesic.data.sources import FixedData
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.domains.hashing import domain_hash
from cspace_geodesic.field.config import TrainConfig
from cspace_geodesic.field.data_fit import FitReport, fit_report
from cspace_geodesic.field.field import METADATA_FILE, Field
from cspace_geodesic.samples.bank import SampleBank, load_or_create_bank
from cspace_geodesic.samples.banked_domain import BankedDomain
from cspace_geodesic.samples.goal_region import GoalRegionConfig, goal_region_banks
from cspace_geodesic.samples.margin import MarginConfig, shrink_bank
from cspace_geodesic.training.descent_selection import Validator
from cspace_geodesic.training.trainer import TrainResult, train_field

ROBOT_TRAIN_CONFIG = TrainConfig(weight_soner=100.0, convergence="paper", select_every=500)
"""Training defaults for robots (``train ROBOT.toml`` without --config): the paper's, except a
Soner weight of 100, the paper's stopping rule and the descent selection every 500 iterations
(issue 42: the state whose validation descents do best, not the last one; chosen on the
development problems, experiments/results/mbm/iterations/: +4.6 points of raw success at the
10 000-iteration cap, where a 4000 cap cost 2.5 points against the last state and 8.5 on 13
problems in a fresh run, docs/speed.md#time-to-first-plan-issue-42); ``train`` switches to the
fit rule where
the goal graph's labels are trained on (``default_convergence``: measured there; without the
graph OMPL's labels are upper bounds a field cannot fit like exact ones, and the fit rule lost);
``train`` reports the data fit either way.
The Soner weight, measured on planar2 (experiments/soner_weight_planar2.py: 2000 iterations,
10 paths, 100 queries): raw planning success for Soner weight 1 / 10 / 30 / 100: 81% / 82% /
79% / 100% (mean distance error 0.9% / 1.3% / 1.4% / 2.6%): thin C-space obstacles get few
boundary points per batch, and with a low weight the descent runs into them."""


@dataclass(frozen=True)
class RobotDataConfig:
    """Samples, data and noise of a robot run (the network's training is ``TrainConfig``)."""

    n_free: int = 20_000
    """Free configurations in the bank (Eikonal points are drawn from it)."""
    n_boundary: int = 10_000
    """Boundary points with normals in the bank (Soner points are drawn from it)."""
    bank_seed: int = 0
    """Seed of the banks."""
    noise: float = 0.0
    """Noise level η of the data tuples (the paper's models)."""
    data: PathDataConfig = PathDataConfig()
    """OMPL paths for the data tuples."""
    region: GoalRegionConfig | None = None
    """Banks around the goal supplying a share of every batch (None: the uniform bank only)."""
    shell: PathDataConfig | None = None
    """Extra short OMPL paths from starts in a shell around the goal (its ``shell`` set), added
    to the data tuples (None: none)."""
    limit_soner: bool = True
    """Soner points on the joint-limit faces too (half or more of the boundary bank); False:
    only obstacle points, the limits being enforced by the descent's projection."""
    margin: MarginConfig | None = None
    """Learn the geodesic of the free space shrunk by this workspace margin (samples/margin.py):
    boundary points moved onto the shrunk boundary, data tuples inside the margin dropped
    (None: the free space itself)."""
    goal_graph: GoalGraphConfig | None = None
    """Dense distance-only labels near the goal from a checked graph, shortened through
    visible ancestors (data/goal_graph.py), added to the data tuples (None: none)."""
    clearance_cost: ClearanceCostConfig | None = None
    """Learn the clearance-aware travel cost instead of the length (data/clearance_cost.py):
    c_max from the free bank's clearance, the Eikonal term ‖∇T‖ = 1/S, the data paths and the
    goal graph labelled with ∫ 1/S ds (None: the geodesic length, the paper's)."""

    def __post_init__(self) -> None:
        for name in ("n_free", "n_boundary"):
            if getattr(self, name) < 1:
                raise InputError(f"{name} must be >= 1, got {getattr(self, name)}")
        if not (np.isfinite(self.noise) and self.noise >= 0):
            raise InputError(f"noise must be a finite number >= 0, got {self.noise}")
        if self.shell is not None and self.shell.shell is None:
            raise InputError("the shell paths' PathDataConfig needs its 'shell' (inner, outer)")


@dataclass(frozen=True)
class RobotRun:
    """What one robot training run produced."""

    field: Field
    """The trained field (its domain is the robot's CSpaceDomain)."""
    result: TrainResult
    data: PathData
    bank: SampleBank
    robot_hash: str
    seconds: dict[str, float]
    """Wall time of 'bank', 'data' and 'train'."""
    training_domain: BankedDomain | None = None
    """The banked domain the field was trained on (its physics points), for fine-tuning."""
    refine: list[dict] | None = None
    """Rounds of refinement from failures applied after training (planning/refine.py), or
    None."""
    held_out: Dataset | None = None
    """Tuples of the held-out data paths (``held_out_config``: 10 % more paths, planned like
    the training ones and never trained on); None for an all-pairs run or without paths."""
    labels: Dataset | None = None
    """The goal graph's distance-only labels trained on besides the paths' tuples
    (``RobotDataConfig.goal_graph``), or None."""
    cost: ClearanceCost | None = None
    """The clearance-aware cost the labels and the Eikonal term use
    (``RobotDataConfig.clearance_cost``), or None (lengths)."""

    @property
    def trained_on(self) -> Dataset:
        """The paths' tuples and the goal graph's labels: what the field was trained on (and
        what data.npz holds, so fine-tuning keeps both)."""
        if self.labels is None:
            return self.data.dataset
        return Dataset.concatenate([self.data.dataset, self.labels], self.field.dim)

    def data_fit(self, config: RobotDataConfig) -> FitReport:
        """The field's fit of the data trained on and of the held-out paths' tuples."""
        limit = self.field.config.fit_tolerance + label_noise(config)
        r = self.result
        kept = None if self.refine else dict(r.selection).get(r.selected_iteration)
        descents = None if kept is None else (kept, self.field.config.select_starts)
        return fit_report(self.field.model, self.field.goal, self.data.dataset, self.held_out,
                          limit, descents)

    def save(self, directory: str | Path, config: RobotDataConfig, metrics: dict | None = None,
             figure: Callable[[Path], None] | None = None) -> None:
        """Write the field (model.pt, model.json), data.npz, paths.npz, train.json and, when
        given, metrics.json and field.png (``figure(path)``) into ``directory``: everything is
        staged first and moved in at the end."""
        out = Path(directory)
        out.mkdir(parents=True, exist_ok=True)
        summary = {"robot_hash": self.robot_hash, "robot_config": asdict(config),
                   "data": {**self.data.summary(), "held_out_points":
                            0 if self.held_out is None else len(self.held_out),
                            "goal_graph_labels": 0 if self.labels is None else len(self.labels)},
                   "cost": None if self.cost is None else asdict(self.cost),
                   "train_result": self.result.to_json(),
                   "data_fit": self.data_fit(config).to_json(), "seconds": self.seconds}
        if self.refine is not None:
            summary["refine"] = self.refine
        with tempfile.TemporaryDirectory(dir=out, prefix=".partial-") as tmp:
            staging = Path(tmp)
            self.field.save(staging, extra=summary, final=out)
            self.trained_on.save(staging / "data.npz")
            counts = np.array([len(p) for p in self.data.paths], dtype=np.int64)
            with open(staging / "paths.npz", "wb") as fh:
                np.savez(fh, vertices=np.concatenate(self.data.paths) if self.data.paths else
                         np.zeros((0, self.field.dim)), counts=counts)
            write_json(staging / "train.json", summary)
            if metrics is not None:
                write_json(staging / "metrics.json", metrics)
            if figure is not None:
                figure(staging / "field.png")
            for item in staging.iterdir():
                item.replace(out / item.name)


OMPL_LABEL_ALLOWANCE = 0.05
"""The relative residual allowed for OMPL labels beyond ``RobotDataConfig.noise``: a label is
the length of a shortcut path, an upper bound of the geodesic, which a field that keeps
‖∇d‖ = 1 cannot follow exactly. Fields trained with the robot defaults fit their own OMPL
tuples to a mean relative residual of 6 % (planar2, the quick pipeline) and 11 % (panda)
(docs/convergence.md); with ``fit_tolerance`` 2 % the limit is 7 %, and a field is called
doubtful above 2.5 × that (17.5 %) on its held-out paths."""


def label_noise(config: RobotDataConfig) -> float:
    """The labels' relative noise level the 'fit' rule allows a robot run."""
    return config.noise + OMPL_LABEL_ALLOWANCE


REGION_COVERED_SHARE = 0.01
"""The goal-region banks are a default only where a uniform bank puts less than this share of
its samples within their largest radius (``ball_share``): 2 joints get about 20% there, and
on planar2 the region banks took raw success from 100% to 84%; 6 and 7 joints get about 1e-4,
and there they helped (docs/raw-success.md)."""


def ball_share(domain: CSpaceDomain, radius: float) -> float:
    """The share of the joint-limit box within ``radius`` (rad) of a point: the ball's volume
    over the box's, the share of a uniform bank expected there (obstacles and the clipping of
    the ball by the limits aside)."""
    low, high = domain.bounds
    d = domain.dim
    ball = math.pi ** (d / 2) / math.gamma(d / 2 + 1) * radius ** d
    return min(1.0, ball / float(np.prod(high - low)))


def with_default_levers(domain: CSpaceDomain, config: RobotDataConfig) -> RobotDataConfig:
    """``config`` with the levers ``train ROBOT.toml`` uses by default, from the measurement of
    docs/raw-success.md: shell data paths (40 short RRT-Connect paths from 0.3-1.5 rad around
    the goal), and where a uniform bank leaves the goal region empty
    (``REGION_COVERED_SHARE``) goal-region banks and the goal graph's dense labels
    (data/goal_graph.py; it lifts the panda's raw success several-fold and leaves planar2's at
    100 %, so it stays off where the region is covered). The margin and the other levers stay
    off by default."""
    region = GoalRegionConfig()
    if ball_share(domain, max(region.radii)) >= REGION_COVERED_SHARE:
        region = None
    graph = None if region is None else GoalGraphConfig(seed=config.data.seed)
    return replace(config, region=region, shell=shell_paths_config(40, config.data.seed),
                   goal_graph=graph)


def default_convergence(config: RobotDataConfig) -> str:
    """The stopping rule ``train ROBOT.toml`` uses for a run of ``config`` without --convergence
    or --config: the fit rule where the goal graph's labels are trained on, else the paper's.

    Measured (docs/mbm.md, docs/raw-success.md): with the graph's labels the fit rule (it never
    calls these fields fit, so it trains to ``max_iterations`` with best-fit restores and
    data-weight escapes) took the 21 MotionBenchMaker problems' random starts from 31 to 50 %
    raw and the panda's two seeds from 77 / 50 to 77 / 82 %; without them it halved the panda
    and took planar2 from 100 to 42 %."""
    return "fit" if config.goal_graph is not None else "paper"


def training_domain(domain: CSpaceDomain, config: RobotDataConfig, goal: np.ndarray,
                    cache_dir: str | Path | None = None, progress: bool = True) -> BankedDomain:
    """The banked domain a run of ``config`` trains on toward ``goal`` [dof]: its uniform bank,
    the goal-region banks (``config.region``) with their shares, both shrunk by
    ``config.margin``, limit-face Soner points or not; from the cache, else built (the same
    for the same config and seeds)."""
    bank = load_or_create_bank(domain, config.n_free, config.n_boundary, config.bank_seed,
                               cache_dir, progress=progress)
    regions: list[tuple[SampleBank, float]] = []
    if config.region is not None:
        share = config.region.share / len(config.region.radii)
        regions = [(b, share) for b in goal_region_banks(domain, goal, config.region,
                                                          config.bank_seed, cache_dir, progress)]
    if config.margin is not None:
        bank = shrink_bank(domain, bank, goal, config.margin, progress)
        regions = [(shrink_bank(domain, b, goal, config.margin, progress), s)
                   for b, s in regions]
    return BankedDomain(domain, bank, regions, obstacles_only=not config.limit_soner)


def stage_announcer(progress: bool, stages: int) -> Callable[[str], None]:
    """A function printing 'stage k/stages: WHAT' to stderr, one call per stage (nothing
    without ``progress``): where a long ``train`` is, above its progress bars."""
    count = [0]

    def announce(what: str) -> None:
        count[0] += 1
        if progress:
            print(f"stage {count[0]}/{stages}: {what}", file=sys.stderr, flush=True)

    return announce


def train_robot(domain: CSpaceDomain, config: RobotDataConfig, train: TrainConfig,
                goal: np.ndarray | None = None, workers: int = 1, ray_address: str | None = None,
                cache_dir: str | Path | None = None, progress: bool = True,
                checkpoint_dir: str | Path | None = None, resume: bool = False,
                validator: Validator | None = None,
                initial: torch.nn.Module | None = None) -> RobotRun:
    """Banks, OMPL data and training for ``domain``'s goal (default: the robot's); with
    ``train.all_pairs``, d(x, y) from paths between random free pairs (``goal`` is the field's
    default goal); ``checkpoint_dir`` / ``resume`` / ``validator`` / ``initial``: as
    ``train_field`` (the validator for ``train.select_every``: planning/descent_check.py
    ``validator_for``; ``initial`` the weights to start from, e.g. training/prior.py's)."""
    goal = domain.robot.goal if goal is None else np.asarray(goal, dtype=np.float64)
    if train.all_pairs and config.region is not None:
        raise InputError("goal-region banks are for a goal-conditioned field, not all-pairs")
    if train.all_pairs and config.goal_graph is not None:
        raise InputError("goal-graph labels are toward one goal, not for an all-pairs field")
    if train.all_pairs and config.margin is not None:
        raise InputError("a margin tapering to the goal is for a goal-conditioned field, "
                         "not all-pairs")
    if config.clearance_cost is not None and (train.all_pairs or config.margin is not None):
        raise InputError("the clearance-aware cost is for a goal-conditioned field on the free "
                         "space itself: not with all_pairs or a margin")
    t0 = time.perf_counter()
    announce = stage_announcer(progress, 3)
    announce("sample banks (free configurations, boundary points and normals)")
    banked = training_domain(domain, config, goal, cache_dir, progress)
    t1 = time.perf_counter()
    announce(f"data: {config.data.paths} data paths"
             + (f", {config.shell.paths} shell paths" if config.shell is not None else "")
             + (f", a goal graph of {config.goal_graph.nodes} nodes"
                if config.goal_graph is not None and not train.all_pairs else "")
             + f" ({t1 - t0:.0f} s so far)")
    held: Dataset | None = None
    cost = (None if config.clearance_cost is None
            else config.clearance_cost.calibrate(banked, banked.bank.free))
    if cost is not None:
        train = train.replace(cost_c_max=cost.c_max, cost_s_min=cost.s_min)
        if progress:
            print(f"clearance cost: c_max {1000 * cost.c_max:.1f} mm (the free bank's "
                  f"clearance quantile {config.clearance_cost.quantile:g}), speed at contact "
                  f"{cost.s_min:g}", file=sys.stderr, flush=True)

    def labelled_paths(part: PathData, spacing: float) -> PathData:  # the cost's labels
        return part if cost is None else replace(
            part, dataset=cost_path_labels(banked, part.paths, spacing, cost))

    if train.all_pairs:
        data = ompl_pair_data(domain, config.data, workers, ray_address, cache_dir)
    else:
        parts = [labelled_paths(ompl_path_data(domain, goal, config.data, workers,
                                               ray_address, cache_dir), config.data.spacing)]
        if config.shell is not None:
            parts.append(labelled_paths(ompl_path_data(domain, goal, config.shell, workers,
                                                       ray_address, cache_dir),
                                        config.shell.spacing))
        data = merge_path_data(parts)
        if config.data.paths:
            held = labelled_paths(ompl_path_data(domain, goal, held_out_config(config.data),
                                                 workers, ray_address, cache_dir),
                                  config.data.spacing).dataset
    labelled = data.dataset
    labels = (None if config.goal_graph is None else
              goal_graph(banked, goal, config.goal_graph, progress, cost).dataset())
    if config.margin is not None:
        labelled = drop_within_margin(domain, labelled, goal, config.margin)
        held = None if held is None else drop_within_margin(domain, held, goal, config.margin)
        labels = None if labels is None else drop_within_margin(domain, labels, goal,
                                                                config.margin)
    if labels is not None:
        labelled = Dataset.concatenate([labelled, labels], domain.dim)
    t2 = time.perf_counter()
    announce(f"training: at most {train.max_iterations} iterations"
             + (f", the best of the descent checks every {train.select_every}"
                if train.select_every else "")
             + f" ({t2 - t0:.0f} s so far; the bar gives the time left)")
    noisy = add_noise(labelled, config.noise,
                      np.random.default_rng(np.random.SeedSequence([train.seed, 2])))
    if held is not None:
        held = add_noise(held, config.noise,
                         np.random.default_rng(np.random.SeedSequence([train.seed, 6])))
    field, result = train_field(banked, goal, FixedData(noisy),
                                train, progress=progress, checkpoint_dir=checkpoint_dir,
                                resume=resume, label_noise=label_noise(config),
                                validator=validator, initial=initial)
    t3 = time.perf_counter()
    field = Field(model=field.model, domain=domain, goal=field.goal, config=field.config)
    return RobotRun(field, result, data, banked.bank, domain_hash(domain),
                    {"bank": t1 - t0, "data": t2 - t1, "train": t3 - t2}, banked,
                    held_out=held, labels=labels, cost=cost)


def load_robot_field(directory: str | Path, robot: str | Path | None = None,
                     device: str = "cpu") -> Field:
    """Load a robot field, refusing it when its robot's free space is no longer the one it was
    trained for (``robot_hash`` in its metadata; see domains/hashing.py). The robot is rebuilt
    from the metadata (its files found again from the field's folder), or from ``robot`` (a
    TOML), which must then describe the same free space."""
    directory = Path(directory)
    domain = None
    if robot is not None:
        meta = Field.load_metadata(directory)["domain"]
        if not isinstance(meta, dict) or meta.get("kind") != "robot":
            raise InputError(f"{directory}: this field was not trained on a robot "
                             f"configuration space; --robot does not apply")
        try:
            params = {k: float(meta[k]) for k in ("tolerance", "resolution", "march_step")}
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"{directory}/{METADATA_FILE}: robot domain is incomplete "
                             f"({exc})") from None
        domain = CSpaceDomain.from_toml(robot, **params)
    field = Field.load(directory, device=device, domain=domain)
    if not isinstance(field.domain, CSpaceDomain):
        raise InputError(f"{directory}: this field was trained on {field.domain.name!r}, not a "
                         f"robot configuration space")
    _check_robot_identity(directory, field.domain, robot)
    return field


def load_field(directory: str | Path, device: str = "cpu") -> Field:
    """Load any field; a robot field with ``load_robot_field``'s identity check."""
    field = Field.load(directory, device=device)
    if isinstance(field.domain, CSpaceDomain):
        _check_robot_identity(Path(directory), field.domain, None)
    return field


def _check_robot_identity(directory: Path, domain: CSpaceDomain,
                          robot: str | Path | None) -> None:
    """InputError unless ``domain`` hashes to the field's stored ``robot_hash`` (``robot``: the
    TOML the domain was built from, for the message)."""
    stored = Field.load_metadata(directory).get("robot_hash")
    if not isinstance(stored, str):
        raise InputError(f"{directory}/{METADATA_FILE}: no 'robot_hash'; retrain with "
                         f"'cspace-geodesic train ROBOT.toml'")
    now = domain_hash(domain)
    if now == stored:
        return
    if robot is not None:
        raise InputError(f"{directory}: checkpoint was trained for robot {domain.name!r} (hash "
                         f"{stored}), not for {robot} (hash {now}): its URDF, SRDF, meshes, "
                         f"joints, limits, held joint values or scene differ")
    raise InputError(f"{directory}: checkpoint was trained for robot hash {stored}, but its "
                     f"robot now hashes to {now} (URDF, SRDF or meshes changed); retrain")
