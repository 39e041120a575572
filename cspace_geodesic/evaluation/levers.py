"""The levers of the raw-success studies (issue 15 on): a lever is ``baseline`` or a
``+``-joined set of parts (``project``, ``region``, ``shell``, ``margin``, ``pairmargin``,
``nolimits``, ``dataweight``, ``refine``, ``descents``, ``bellman``, ``graph``, ``rawgraph``,
``cost``;
docs/raw-success.md says what each does), turned into the data, training, descent and
refinement configuration of a field by ``lever_configs`` under the settings of a
``LeverConfig``; ``held_out_queries`` are the starts every lever is measured on."""

from __future__ import annotations

import argparse
import hashlib
import json
from dataclasses import MISSING, dataclass, fields, is_dataclass, replace
from typing import get_type_hints

import numpy as np

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.data.clearance_cost import ClearanceCostConfig
from cspace_geodesic.data.goal_graph import GoalGraphConfig
from cspace_geodesic.data.goal_paths import PathDataConfig, shell_paths_config
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.field.config import TrainConfig
from cspace_geodesic.planning.refine import RefineConfig
from cspace_geodesic.planning.results import DescentConfig
from cspace_geodesic.samples.descent_bank import DescentBankConfig
from cspace_geodesic.samples.goal_region import GoalRegionConfig
from cspace_geodesic.samples.margin import MarginConfig
from cspace_geodesic.training.robot import ROBOT_TRAIN_CONFIG, RobotDataConfig

LEVERS = ("baseline", "project", "region", "shell", "region+shell", "margin",
          "region+shell+margin")
PARTS = ("project", "region", "shell", "margin", "pairmargin", "nolimits", "dataweight", "refine",
         "descents", "bellman", "graph", "rawgraph", "cost")


def lever_parts(lever: str) -> set[str]:
    """The parts of a lever name (``baseline``: none), or an InputError for a bad one."""
    if lever == "baseline":
        return set()
    parts = set(lever.split("+"))
    if not parts <= set(PARTS):
        raise InputError(f"lever {lever!r}: expected 'baseline' or a '+'-joined set of "
                         f"{', '.join(PARTS)}")
    if "descents" in parts and "refine" not in parts:
        raise InputError(f"lever {lever!r}: 'descents' is a part of the refinement; "
                         f"add '+refine'")
    return parts | {"project"}


@dataclass(frozen=True)
class LeverConfig:
    """The settings the levers are made under (the committed rows' defaults)."""

    seed: int = 0
    """Seed of the held-out queries."""
    train_seed: int | None = None
    """Seed of the banks, data paths and training (None: ``seed``)."""
    iterations: int = 4000
    """Training iterations (fixed)."""
    free: int = 20_000
    """Uniform free bank size."""
    boundary: int = 10_000
    """Uniform boundary bank size."""
    paths: int = 10
    """Data paths K."""
    path_planner: str = "RRTstar"
    """Planner of the data paths: an OMPL planner (the committed rows) or 'roadmap'."""
    path_budget: float = 2.0
    """Seconds per data path."""
    max_failures: int = 20
    """Data paths that may fail before data generation stops."""
    radii: tuple[float, ...] = (0.5, 1.5)
    """Goal-region radii (rad)."""
    region_share: float = 0.5
    """Share of every batch from the region banks."""
    region_free: int = 2000
    """Free samples per region."""
    region_boundary: int = 1500
    """Boundary samples per region."""
    shell: tuple[float, float] = (0.3, 1.5)
    """Inner, outer radius of the shell path starts (rad)."""
    shell_paths: int = 40
    """Shell data paths."""
    shell_planner: str = "RRTConnect"
    """Planner of the shell paths (train's default is now 'roadmap')."""
    delta: float = 0.03
    """Workspace margin (m)."""
    pair_quantile: float = 0.05
    """'pairmargin': each pair's margin is capped at half this quantile of its distance."""
    taper: float = 0.5
    """Distance from the goal over which the margin tapers (rad)."""
    method: str = "soner"
    """Field method (TrainConfig.method): soner or additive."""
    data_weight: float = 10.0
    """Data loss weight of the 'dataweight' lever."""
    convergence: str = "paper"
    """Stopping rule's bookkeeping over the fixed iterations: paper or fit."""
    bellman_weight: float = 10.0
    """'bellman': weight of the Bellman-consistency loss."""
    bellman_step: float = TrainConfig().bellman_step
    """'bellman': step length as a fraction of the bounds' diagonal."""
    bellman_reach: float = 0.0
    """'bellman': longest step toward another anchor (fraction of the diagonal; 0: random)."""
    graph_nodes: int = GoalGraphConfig().nodes
    """'graph': free nodes of the goal graph."""
    graph_radius: float = GoalGraphConfig().radius
    """'graph': radius of the goal graph's ball (rad)."""
    graph_spread: str = GoalGraphConfig().spread
    """'graph': nodes uniform in the ball's 'volume' or in the 'radius'."""
    graph_space_nodes: int = GoalGraphConfig().space_nodes
    """'graph': more nodes uniform in the whole free space."""
    refine_rounds: int = 3
    """'refine': rounds of data from failed starts + fine-tuning."""
    refine_starts: int = 100
    """'refine': fresh random starts planned per round."""
    refine_iterations: int = 1000
    """'refine': fine-tuning iterations per round."""
    descent_share: float = DescentBankConfig().share
    """'descents': share of every fine-tuning batch from the descent bank."""

    def __post_init__(self) -> None:
        if self.train_seed is None:
            object.__setattr__(self, "train_seed", self.seed)
        if self.convergence not in ("paper", "fit"):
            raise InputError(f"convergence {self.convergence!r}: expected 'paper' or 'fit'")
        if self.graph_spread not in ("volume", "radius"):
            raise InputError(f"graph_spread {self.graph_spread!r}: expected 'volume' or "
                             f"'radius'")
        if self.iterations < 1:
            raise InputError(f"iterations must be >= 1, got {self.iterations}")


def add_lever_arguments(p: argparse.ArgumentParser) -> None:
    """``--FIELD`` options for every LeverConfig field on ``p`` (for the scripts that train a
    lever's field; ``lever_settings`` reads them back)."""
    hints = get_type_hints(LeverConfig)
    for f in fields(LeverConfig):
        flag = "--" + f.name.replace("_", "-")
        doc = f"LeverConfig.{f.name} (default {f.default})"
        kind = hints[f.name]
        if kind in (int, float, str):
            p.add_argument(flag, type=kind, default=f.default, help=doc)
        elif f.name == "train_seed":
            p.add_argument(flag, type=int, default=None, help=doc)
        else:  # tuples of floats
            p.add_argument(flag, type=float, nargs="+", default=list(f.default), help=doc)


def lever_settings(args: argparse.Namespace) -> LeverConfig:
    """The LeverConfig of ``add_lever_arguments``' options."""
    values = {f.name: getattr(args, f.name) for f in fields(LeverConfig)}
    return LeverConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in values.items()})


def lever_configs(config: LeverConfig, lever: str
                  ) -> tuple[RobotDataConfig, TrainConfig, DescentConfig]:
    """The data, training and descent configuration of one lever."""
    data = PathDataConfig(paths=config.paths, planner=config.path_planner,
                          budget=config.path_budget, max_failures=config.max_failures,
                          seed=config.train_seed)
    out = RobotDataConfig(n_free=config.free, n_boundary=config.boundary,
                          bank_seed=config.train_seed, data=data)
    parts = lever_parts(lever)
    if "region" in parts:
        out = replace(out, region=GoalRegionConfig(
            radii=tuple(config.radii), n_free=config.region_free,
            n_boundary=config.region_boundary, share=config.region_share))
    if "shell" in parts:
        out = replace(out, shell=shell_paths_config(config.shell_paths, config.train_seed,
                                                    tuple(config.shell), config.shell_planner))
    if "margin" in parts or "pairmargin" in parts:
        out = replace(out, margin=MarginConfig(
            delta=config.delta, taper=config.taper,
            pair_quantile=config.pair_quantile if "pairmargin" in parts else None))
    if "nolimits" in parts:
        out = replace(out, limit_soner=False)
    if parts & {"graph", "rawgraph"}:
        out = replace(out, goal_graph=GoalGraphConfig(
            nodes=config.graph_nodes, radius=config.graph_radius, seed=config.train_seed,
            shortcut="rawgraph" not in parts, spread=config.graph_spread,
            space_nodes=config.graph_space_nodes))
    if "cost" in parts:  # the clearance-aware cost, ClearanceCostConfig's defaults
        out = replace(out, clearance_cost=ClearanceCostConfig())
    train = ROBOT_TRAIN_CONFIG.replace(seed=config.train_seed, min_iterations=config.iterations,
                                       max_iterations=config.iterations, weight_soner=100.0,
                                       weight_data=config.data_weight if "dataweight" in parts
                                       else 1.0, method=config.method)
    if config.convergence != "paper":
        train = train.replace(convergence=config.convergence)
    if "bellman" in parts:
        train = train.replace(weight_bellman=config.bellman_weight,
                              bellman_step=config.bellman_step, bellman_reach=config.bellman_reach)
    return out, train, DescentConfig(project_limits="project" in parts)


def refine_config(config: LeverConfig, lever: str) -> RefineConfig:
    """The refinement of the 'refine' lever (with its descent bank for 'descents')."""
    bank = (DescentBankConfig(share=config.descent_share)
            if "descents" in lever_parts(lever) else None)
    return RefineConfig(rounds=config.refine_rounds, starts=config.refine_starts,
                        iterations=config.refine_iterations, seed=config.train_seed,
                        descent_bank=bank)


def _non_default(value: object) -> object:
    """A dataclass as a dict of its fields that differ from their defaults (recursively), so
    that an option added later with a default leaves the keys of earlier rows valid."""
    if is_dataclass(value) and not isinstance(value, type):
        out = {}
        for f in fields(value):
            v = getattr(value, f.name)
            if f.default is MISSING or v != f.default:
                out[f.name] = _non_default(v)
        return out
    if isinstance(value, dict):
        return {k: _non_default(v) for k, v in value.items()}
    return value


def row_key(configs: dict) -> str:
    """The key of a lever's row: a hash of its configuration."""
    text = json.dumps(_non_default(configs), sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def held_out_queries(domain: CSpaceDomain, n: int, seed: int) -> np.ndarray:
    """The n held-out random free starts [n, dof] of seed ``seed`` (a stream of their own,
    apart from training's and refinement's)."""
    return domain.sample_interior(n, np.random.default_rng(np.random.SeedSequence([seed, 11])))
