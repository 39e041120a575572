"""Refinement from failures: data paths from the starts whose descent failed, then fine-tuning.

A round plans ``starts`` fresh random free starts (their own seed stream, never the held-out
queries of an evaluation) by raw batched descent; from every start whose descent failed, the
goal roadmap (the hybrid repair's, planning/roadmap_repair.py) gives a near-shortest certified
path, labelled like every data path (``label_path``: d = arc length left, ∇d = the tangent away
from the goal); the field is then fine-tuned from its current weights for ``iterations`` on the
old data plus the new, from ``train`` as configured: the data weight ×1 although the fit rule's
plateau escapes may have raised it to ×16–×64 during training, and the initial learning rate
although restores may have halved it. Continuing where the training ended instead
(``TrainingEnd``, ``refine_field``'s ``end``) was measured against this on five MotionBenchMaker
fields and did worse (experiments/results/mbm/refine_repair/summary.md, docs/raw-success.md), so
it is not the default. The paths come from the same shortest-path tree,
so they agree with each other and with the roadmap data paths where they meet; no point of a
failed descent becomes a boundary point by itself (that naive leak mining made raw success
worse: issue 15).
With ``RefineConfig.descent_bank``, the last stretch of every failed descent also seeds a bank of
free and boundary samples (samples/descent_bank.py; boundary points found by rays, checked free,
with clearance-gradient normals) that supplies a small share of every batch of the fine-tuning.

``learn_from_path`` is the same for one path (``plan --hybrid --learn``: the part of a hybrid
plan its repair planned, ``repair_segment``): labelled, added, fine-tuned for a few hundred
iterations.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.data.dataset import Dataset
from cspace_geodesic.data.goal_paths import label_path
from cspace_geodesic.data.sources import FixedData
from cspace_geodesic.domains.base import Domain
from cspace_geodesic.field.config import TrainConfig
from cspace_geodesic.field.field import Field
from cspace_geodesic.planning.planner import NeuralPlanner
from cspace_geodesic.planning.results import DescentConfig, PlanResult
from cspace_geodesic.samples.banked_domain import BankedDomain
from cspace_geodesic.samples.descent_bank import DescentBankConfig, descent_bank, merge_banks
from cspace_geodesic.training.convergence import PlateauEscape
from cspace_geodesic.training.robot import RobotRun
from cspace_geodesic.training.trainer import TrainResult, train_field


@dataclass(frozen=True)
class TrainingEnd:
    """Where a training ended, so that a fine-tuning continues it rather than restarting it."""

    data_scale: float = 1.0
    """The factor on the data term that the fit rule's plateau escapes left."""
    learning_rate: float | None = None
    """The learning rate in effect at the end (restores and rollbacks halve it); None: the
    configured one."""

    @classmethod
    def of(cls, escapes: int, learning_rate: float | None, train: TrainConfig) -> TrainingEnd:
        """The end of a training of ``train`` that took ``escapes`` plateau escapes and ended at
        ``learning_rate`` (a TrainResult's, or ``train.json``'s ``train_result``'s)."""
        return cls(PlateauEscape(train.escape_factor).data_scale(escapes),
                   None if learning_rate is None else float(learning_rate))

    def config(self, train: TrainConfig) -> TrainConfig:
        """``train`` as this end left it: the data weight scaled, the learning rate in effect."""
        return train.replace(weight_data=train.weight_data * self.data_scale,
                             learning_rate=(train.learning_rate if self.learning_rate is None
                                            else self.learning_rate))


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


def starts_rng(seed: int) -> np.random.Generator:
    """The generator of the rounds' fresh starts (``RefineConfig.seed``): its own stream, never
    the held-out queries of an evaluation."""
    return np.random.default_rng(np.random.SeedSequence([seed, 31]))


def refine_field(field: Field, training_domain: Domain, data: Dataset, train: TrainConfig,
                 config: RefineConfig = RefineConfig(), descent: DescentConfig | None = None,
                 progress: bool = True, end: TrainingEnd | None = None
                 ) -> tuple[Field, Dataset, list[dict]]:
    """``field`` refined on ``training_domain`` (the banked domain it was trained on, so the
    physics points are the same) from ``data`` plus the paths from its failed starts, each
    fine-tuning from ``train`` as given (``end``: continue where that training ended instead,
    each round then continuing the one before; measured worse, see the module). Returns the
    refined field (on ``field.domain``), all data, and per round {starts, failed, paths,
    points, raw_success, iterations (of its fine-tuning, 0 when it found no path), seed, and,
    with ``end``, the data weight and learning rate its fine-tuning ended with}."""
    tune = train if end is None else end.config(train)
    goal = field.goal
    planner = NeuralPlanner(field, descent)
    repair = planner.roadmap_repair(goal)
    rng = starts_rng(config.seed)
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
                       {"free": len(along.free), "boundary": len(along.boundary)},
                       "iterations": config.iterations if paths else 0, "seed": config.seed})
        if not paths:
            break
        field, result = fine_tune(field, tuning_domain, data, tune, config.iterations, progress)
        if end is not None:  # the next round continues this one
            tune = TrainingEnd.of(len(result.escapes), result.learning_rate, tune).config(tune)
            rounds[-1].update(weight_data=tune.weight_data, learning_rate=tune.learning_rate)
        planner = NeuralPlanner(field, descent, repairs=planner)  # the roadmap carries over
    return field, data, rounds


def fine_tune(field: Field, training_domain: Domain, data: Dataset, train: TrainConfig,
              iterations: int, progress: bool = True) -> tuple[Field, TrainResult]:
    """``field`` trained on for exactly ``iterations`` from its own weights (``train``'s
    losses, batches and seed; ``TrainingEnd.config`` continues a training) on
    ``training_domain`` and ``data``; on ``field.domain``, with the fine-tuning's result."""
    tune = train.replace(min_iterations=iterations, max_iterations=iterations, select_every=0)
    tuned, result = train_field(training_domain, field.goal, FixedData(data), tune,
                                progress=progress, initial=field.model)
    return Field(model=tuned.model, domain=field.domain, goal=field.goal,
                 config=field.config), result


LEARN_ITERATIONS = 300
"""Fine-tuning iterations after learning one repaired path (``plan --hybrid --learn``)."""


def repair_segment(raw: PlanResult, hybrid: PlanResult) -> np.ndarray | None:
    """The part of ``hybrid`` (``plan_hybrid`` given ``raw``) that its repair planned: from the
    descent's last certified configuration to the goal, [K, dof]; None when the descent
    succeeded (nothing was repaired) or the repair failed."""
    if not (hybrid.success and hybrid.repaired):
        return None
    k = len(raw.path) - 1
    if not np.array_equal(hybrid.path[:k + 1], raw.path):
        raise ValueError("the hybrid plan does not continue this raw descent")
    return hybrid.path[k:]


def learn_from_path(field: Field, training_domain: Domain, data: Dataset, path: np.ndarray,
                    train: TrainConfig, iterations: int = LEARN_ITERATIONS,
                    spacing: float = 0.05, progress: bool = True) -> tuple[Field, Dataset, int]:
    """``path`` [K, dof] (a certified path to the field's goal, e.g. a repair) labelled every
    ``spacing`` rad (``label_path``) and added to ``data``, then ``field`` fine-tuned from its
    weights for ``iterations`` on all of it. Returns the field, all data and the new
    points."""
    if isinstance(iterations, bool) or not isinstance(iterations, int) or iterations < 1:
        raise InputError(f"fine-tuning iterations must be an integer >= 1, got {iterations!r}")
    if not np.allclose(path[-1], field.goal, atol=1e-6):
        raise InputError(f"the path ends at {np.round(path[-1], 4).tolist()}, not at the "
                         f"field's goal {np.round(field.goal, 4).tolist()}")
    labelled = label_path(path, spacing)
    data = Dataset.concatenate([data, labelled], field.dim)
    tuned, _ = fine_tune(field, training_domain, data, train, iterations, progress)
    return tuned, data, len(labelled)


def refined_run(run: RobotRun, train: TrainConfig, config: RefineConfig,
                descent: DescentConfig | None = None, progress: bool = True) -> RobotRun:
    """``run`` after ``refine_field`` (``descent``: its planner's DescentConfig, default the
    planner's): the refined field, its data with the new paths' points, the rounds and their
    time (``seconds['refine']``). What ``train --refine-rounds`` and the benchmarks run."""
    t0 = time.perf_counter()
    trained_on = run.trained_on  # the paths' tuples and the goal graph's labels
    field, dataset, rounds = refine_field(run.field, run.training_domain, trained_on, train,
                                          config, descent, progress=progress)
    new = dataset.subset(np.arange(len(trained_on), len(dataset)))  # the rounds' points
    paths = Dataset.concatenate([run.data.dataset, new], field.dim)
    return replace(run, field=field, data=replace(run.data, dataset=paths), refine=rounds,
                   seconds={**run.seconds, "refine": time.perf_counter() - t0})
