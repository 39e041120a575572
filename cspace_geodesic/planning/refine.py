"""Refinement from failures: data paths from the starts whose descent failed, then fine-tuning.

A round plans ``starts`` fresh random free starts (their own seed stream, never the held-out
queries of an evaluation) by raw batched descent; from every start whose descent failed, the
goal roadmap (the hybrid repair's, planning/roadmap_repair.py) gives a near-shortest certified
path, labelled like every data path (``label_path``: d = arc length left, ∇d = the tangent away
from the goal); the field is then fine-tuned from its current weights for ``iterations`` on the
old data plus the new. The paths come from the same shortest-path tree, so they agree with
each other and with the roadmap data paths where they meet; no point of a failed descent
becomes a boundary point by itself (that naive leak mining made raw success worse: issue 15).
With ``RefineConfig.descent_bank``, the last stretch of every failed descent also seeds a bank of
free and boundary samples (samples/descent_bank.py; boundary points found by rays, checked free,
with clearance-gradient normals) that supplies a small share of every batch of the fine-tuning.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.data.dataset import Dataset
from cspace_geodesic.data.goal_paths import label_path
from cspace_geodesic.data.sources import FixedData
from cspace_geodesic.domains.base import Domain
from cspace_geodesic.field.config import TrainConfig
from cspace_geodesic.field.field import Field
from cspace_geodesic.planning.planner import NeuralPlanner
from cspace_geodesic.planning.results import DescentConfig
from cspace_geodesic.samples.banked_domain import BankedDomain
from cspace_geodesic.samples.descent_bank import DescentBankConfig, descent_bank, merge_banks
from cspace_geodesic.training.trainer import train_field


@dataclass(frozen=True)
class RefineConfig:
    """Rounds of refinement from failures."""

    rounds: int = 3
    """Plan, add paths from the failed starts, fine-tune: this many times."""
    starts: int = 100
    """Fresh random free starts planned per round."""
    iterations: int = 1000
    """Fine-tuning iterations per round (fixed)."""
    spacing: float = 0.05
    """Arc length between labelled points of the new paths (rad)."""
    seed: int = 0
    """Seed of the starts."""
    descent_bank: DescentBankConfig | None = None
    """Also sample along the failed descents' final stretch (None: data paths only)."""

    def __post_init__(self) -> None:
        for name in ("rounds", "starts", "iterations"):
            n = getattr(self, name)
            if isinstance(n, bool) or not isinstance(n, int) or n < 1:
                raise InputError(f"refine field {name!r} must be an integer >= 1, got {n!r}")
        if not self.spacing > 0:
            raise InputError(f"refine spacing must be > 0, got {self.spacing}")


def refine_field(field: Field, training_domain: Domain, data: Dataset, train: TrainConfig,
                 config: RefineConfig = RefineConfig(), descent: DescentConfig | None = None,
                 progress: bool = True) -> tuple[Field, Dataset, list[dict]]:
    """``field`` refined on ``training_domain`` (the banked domain it was trained on, so the
    physics points are the same) from ``data`` plus the paths from its failed starts. Returns
    the refined field (on ``field.domain``), all data, and per round {starts, failed, paths,
    points, raw_success}."""
    goal = field.goal
    planner = NeuralPlanner(field, descent)
    repair = planner.roadmap_repair(goal)
    rng = np.random.default_rng(np.random.SeedSequence([config.seed, 31]))
    bank_rng = np.random.default_rng(np.random.SeedSequence([config.seed, 32]))
    if config.descent_bank is not None and not isinstance(training_domain, BankedDomain):
        raise InputError("a descent bank extends a banked training domain (a robot run's); got "
                         f"{type(training_domain).__name__}")
    along = None
    tuning_domain = training_domain
    rounds = []
    for k in range(config.rounds):
        starts = field.domain.sample_interior(config.starts, rng)
        raw = planner.plan_batch(starts)
        failed = [s for s, r in zip(starts, raw, strict=True) if not r.success]
        if config.descent_bank is not None:
            along = merge_banks(along, descent_bank(
                field.domain, [r.path for r in raw if not r.success], config.descent_bank,
                bank_rng))
            if along is not None:
                tuning_domain = BankedDomain(
                    training_domain.inner, training_domain.bank,
                    [*training_domain.regions, (along, config.descent_bank.share)])
        paths = [p for p in (repair.repair(s) for s in failed) if p is not None]
        labelled = [label_path(p, config.spacing) for p in paths]
        data = Dataset.concatenate([data, *labelled], data.points.shape[1])
        rounds.append({"round": k, "starts": len(starts), "failed": len(failed),
                       "paths": len(paths), "points": int(sum(len(d) for d in labelled)),
                       "raw_success": float(np.mean([r.success for r in raw])),
                       "descent_bank": None if along is None else
                       {"free": len(along.free), "boundary": len(along.boundary)}})
        if not paths:
            break
        tune = train.replace(min_iterations=config.iterations, max_iterations=config.iterations)
        tuned, _ = train_field(tuning_domain, goal, FixedData(data), tune, progress=progress,
                               initial=field.model)
        field = Field(model=tuned.model, domain=field.domain, goal=goal, config=field.config)
        planner = NeuralPlanner(field, descent, repairs=planner)  # the roadmap carries over
    return field, data, rounds
