"""Train a geodesic field: Eikonal + Soner + data losses, the paper's convergence rule.

``train_field`` is the loop; each step of it has a name here:

- ``BatchSampler.draw``: one iteration's points and targets — interior and boundary points
  (from the curriculum's growing region while it grows, interior partly residual-weighted),
  a y per physics point in all-pairs mode, the data batch — always in the same RNG order;
- ``loss_terms``: d and ∇d of every part in one pass, the field method's physics terms
  (field/methods.py) and the data term;
- ``RollbackGuard``: a NaN or a loss jump restores the last good weights, learning rate halved;
- the stopping rule (training/convergence.py): the paper's (the window mean settles) or the
  default fit-aware one (every term settled *and* the data fit; an unfit plateau is escaped);
- ``LoopCheckpoints``: save the whole loop state every ``checkpoint_every`` iterations and
  resume from it bit for bit (training/checkpoint.py).
"""

from __future__ import annotations

import copy
import logging
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.data.clearance_cost import ClearanceCost
from cspace_geodesic.data.sources import DataSource, FixedData
from cspace_geodesic.domains.base import Domain
from cspace_geodesic.domains.endpoints import check_endpoint
from cspace_geodesic.field.closed_form import batch_distance_and_gradient
from cspace_geodesic.field.config import TrainConfig
from cspace_geodesic.field.data_fit import model_fit
from cspace_geodesic.field.field import Field
from cspace_geodesic.field.losses import TrainingBatch, data_loss
from cspace_geodesic.field.methods import field_method
from cspace_geodesic.field.model import GeodesicModel
from cspace_geodesic.field.speed_model import SpeedTarget
from cspace_geodesic.samples.curriculum import GrowingRegion
from cspace_geodesic.training.adaptive_sampling import ResidualResampler
from cspace_geodesic.training.bellman import StepPool, StepSet, bellman_loss, bellman_targets
from cspace_geodesic.training.checkpoint import Checkpointer, LoopState, run_identity
from cspace_geodesic.training.convergence import (
    BestFit,
    ConvergenceRule,
    FitAwareRule,
    PlateauEscape,
    Verdict,
)
from cspace_geodesic.training.descent_selection import DescentSelection, Validator

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class TrainResult:
    """What one training run did."""

    iterations: int
    converged: bool
    final_loss: float
    """Mean total loss over the last window."""
    final_terms: dict[str, float]
    """Mean of each loss term over the last window."""
    seconds: float
    iterations_per_second: float
    rollbacks: int
    """Divergence rollbacks (NaN or loss jump) taken."""
    losses: tuple[float, ...] = field(default=(), repr=False)
    """Total loss of each iteration of the kept weights (the convergence rule's history; a
    rollback drops the iterations it undoes). Not in ``to_json``."""
    learning_rate: float = float("nan")
    """Final Adam learning rate (halved by each rollback)."""
    resumed_from: int = 0
    """Iteration the run resumed from (0: a fresh start)."""
    rule: str = "paper"
    """The stopping rule ('fit' or 'paper', ``TrainConfig.convergence``)."""
    paper_stop: int | None = None
    """The iteration at which the paper's rule held first (None: never); where a 'paper' run
    stops."""
    escapes: tuple[int, ...] = ()
    """Iterations at which the 'fit' rule found the data unfit on a plateau (settled, or no
    progress for its patience) and raised the data weight."""
    restores: tuple[int, ...] = ()
    """Iterations at which the 'fit' rule found the data fit collapsed and brought back the
    best-fitting weights (the last may be the end of training)."""
    fit_limit: float | None = None
    """The mean relative data residual the 'fit' rule accepts (None: no data, or 'paper')."""
    selection: tuple[tuple[int, float], ...] = ()
    """The descent selection's checks, (iteration, validation success), in order
    (``TrainConfig.select_every``; empty when off)."""
    selected_iteration: int | None = None
    """The iteration whose state the field keeps (None: the last, no selection)."""
    selection_stop: int | None = None
    """The iteration at which ``TrainConfig.select_patience`` ended training (None: it did
    not)."""

    def to_json(self) -> dict:
        out = asdict(self)
        del out["losses"]
        for name in ("escapes", "restores"):
            out[name] = list(getattr(self, name))
        out["selection"] = [list(c) for c in self.selection]
        return out


def seeded_model(bounds: np.ndarray, config: TrainConfig) -> GeodesicModel:
    """A fresh model of ``config.method`` whose initial weights depend only on ``config.seed``;
    bounds: [2, dim]."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(config.seed)
        model = config.new_model(bounds)
    return model.to(config.device)


class BatchSampler:
    """Draws each iteration's ``TrainingBatch``. The order of the draws from the shared
    generator is fixed (seeds and checkpoint resumption depend on it): interior points,
    boundary points, a y per physics point (all pairs), the data batch."""

    def __init__(self, domain: Domain, goal: np.ndarray, data: DataSource,
                 config: TrainConfig) -> None:
        """goal: [dim]."""
        self.domain, self.data, self.config = domain, data, config
        self.device = torch.device(config.device)
        self.goal = torch.tensor(goal, dtype=torch.float32, device=self.device)
        self.region = GrowingRegion(
            domain, goal, config.curriculum_iterations, config.curriculum_metric,
            np.random.default_rng(np.random.SeedSequence([config.seed, 4])))
        self.resampler = (ResidualResampler(domain, self.goal, config.adaptive_fraction)
                          if config.adaptive_fraction > 0 else None)
        self.speed_target = (
            SpeedTarget(config.speed_s_const, config.speed_d_min, config.speed_d_max)
            if field_method(config.method).uses_speed
            # the clearance-aware cost: S = clip(c / c_max, s_min, 1), as its labels take it
            else ClearanceCost(config.cost_c_max, config.cost_s_min).speed
            if config.cost_c_max > 0 else None)
        self.pool = (StepPool(domain, goal, config.bellman_pool, config.bellman_directions,
                              config.bellman_step, config.bellman_refresh, config.seed,
                              self.device, config.bellman_reach)
                     if config.weight_bellman > 0 else None)

    def tensor(self, a: np.ndarray) -> torch.Tensor:
        """A float32 tensor on the training device."""
        return torch.as_tensor(a, dtype=torch.float32, device=self.device)

    def draw(self, model: GeodesicModel, it: int, rng: np.random.Generator
             ) -> tuple[TrainingBatch, StepSet | None]:
        """The batch of iteration ``it`` (``model`` scores the adaptive pool) and, with the
        Bellman term on, its anchors and steps (drawn last, after the data batch; their
        points are the batch's 'bellman' part)."""
        batch = self._draw(model, it, rng)
        if self.pool is None:
            return batch, None
        pool = self.pool.at(it)
        index = torch.as_tensor(rng.integers(len(pool), size=self.config.batch_bellman),
                                device=self.device)
        steps = pool.take(index)
        points, goals = dict(batch.points), dict(batch.goals)
        points["bellman"], goals["bellman"] = steps.anchors, self.goal
        return replace(batch, points=points, goals=goals), steps

    def _draw(self, model: GeodesicModel, it: int, rng: np.random.Generator) -> TrainingBatch:
        """The paper's parts of the batch of iteration ``it``."""
        points: dict[str, torch.Tensor] = {}
        normals = speed = None
        if self.config.use_physics:
            points, normals, speed = self._physics_points(model, it, rng)
        # y of each point: the goal, or (all pairs) a free sample per physics point
        goals = {k: self.tensor(self.domain.sample_interior(len(v), rng))
                 if self.config.all_pairs else self.goal for k, v in points.items()}
        batch = self.data.batch(self.config.batch_data, rng)
        if batch is None:
            return TrainingBatch(points, goals, normals, speed)
        if batch.goals is None and self.config.all_pairs:
            raise InputError("all-pairs training needs data tuples with their own goals "
                             "(Dataset.goals), e.g. OMPL paths between random pairs")
        points["data"] = self.tensor(batch.points)
        goals["data"] = self.goal if batch.goals is None else self.tensor(batch.goals)
        return TrainingBatch(points, goals, normals, speed, self.tensor(batch.distance),
                             self.tensor(batch.gradient))

    def _physics_points(self, model: GeodesicModel, it: int, rng: np.random.Generator
                        ) -> tuple[dict[str, torch.Tensor], torch.Tensor | None,
                                   torch.Tensor | None]:
        """{'interior': [N, dim], 'boundary': [Nb, dim] (when Nb > 0)}, the boundary
        normals [Nb, dim] and, for a speed method, S* at both [N + Nb]."""
        c = self.config
        if self.region.active(it):
            x = self.region.sample_interior(c.batch_interior, it, rng)
            xb, nb = self.region.sample_boundary(c.batch_boundary, it, rng)
        else:
            x = (self.resampler.sample(model, c.batch_interior, it, rng) if self.resampler
                 else self.domain.sample_interior(c.batch_interior, rng))
            xb, nb = self.domain.sample_boundary(c.batch_boundary, rng)
        points, normals, speed = {"interior": self.tensor(x)}, None, None
        if self.speed_target is not None:
            speed = self.tensor(self.speed_target(self.domain.obstacle_distance(
                np.concatenate([x, xb]) if len(xb) else x)))
        if len(xb):
            points["boundary"], normals = self.tensor(xb), self.tensor(nb)
        return points, normals, speed


def loss_terms(model: GeodesicModel, batch: TrainingBatch, config: TrainConfig,
               steps: StepSet | None = None) -> dict[str, torch.Tensor]:
    """The weighted loss terms of one batch, in the order 'eikonal', 'soner', 'data',
    'bellman': d and ∇d of every part in one pass (``config.training_step``), the physics
    terms of ``config.method`` (field/methods.py), the data term, and with ``steps`` (the
    batch's 'bellman' anchors) the Bellman term (training/bellman.py)."""
    fields = batch_distance_and_gradient(model, batch.goals, batch.points, config.training_step)
    terms = field_method(config.method).physics_terms(fields, batch, config)
    if "data" in fields:
        dd, gd = fields["data"]
        terms["data"] = config.weight_data * data_loss(dd, gd, batch.data_distance,
                                                       batch.data_gradient)
    if steps is not None:
        target, valid = bellman_targets(model, steps, batch.goals["bellman"])
        terms["bellman"] = config.weight_bellman * bellman_loss(fields["bellman"][0], target,
                                                                valid)
    if not terms:
        raise InputError("nothing to train: physics losses are off and there is no data")
    return terms


class RollbackGuard:
    """Divergence rollback: keeps the (model, optimizer) state of the last window boundary;
    a non-finite loss, or one far above the recent mean, restores it with the learning rate
    halved, at most ``config.max_rollbacks`` times. The loop goes back to that boundary's
    iteration: the losses of the steps taken after it are dropped from the histories (they
    belong to the discarded weights), so the convergence rule judges only the weights kept."""

    def __init__(self, model: GeodesicModel, optimizer: torch.optim.Optimizer,
                 config: TrainConfig) -> None:
        self.model, self.optimizer, self.config = model, optimizer, config
        self.rollbacks = 0
        self.good_state = self._snapshot()

    def _snapshot(self) -> tuple[dict, dict]:
        return copy.deepcopy(self.model.state_dict()), copy.deepcopy(self.optimizer.state_dict())

    def remember(self) -> None:
        """The current state becomes the one to roll back to."""
        self.good_state = self._snapshot()

    def diverged(self, value: float, rule: ConvergenceRule) -> bool:
        """A non-finite loss, or one above ``divergence_factor`` × the recent mean (floored)."""
        if not np.isfinite(value):
            return True
        floor = 1e-2  # small losses fluctuate by large factors; only jumps above 100 × 1e-2 count
        return len(rule.losses) >= rule.window and value > self.config.divergence_factor * max(
            rule.recent_mean(), floor)

    @staticmethod
    def good_iteration(it: int, window: int) -> int:
        """The iteration of the state kept at iteration ``it``: the last window boundary
        (``remember`` runs after every ``window``-th step, and a rollback returns to it)."""
        return it - it % window

    def roll_back(self, it: int, value: float) -> None:
        """Restore the good state and halve the learning rate; RuntimeError past the limit."""
        self.rollbacks += 1
        if self.rollbacks > self.config.max_rollbacks:
            raise RuntimeError(f"training diverged {self.rollbacks} times; last loss {value}")
        rates = [group["lr"] for group in self.optimizer.param_groups]  # in effect now
        self.model.load_state_dict(self.good_state[0])
        self.optimizer.load_state_dict(self.good_state[1])
        for group, rate in zip(self.optimizer.param_groups, rates, strict=True):
            group["lr"] = 0.5 * rate  # halved again at each rollback to the same state
        log.warning("iteration %d: loss %s diverged; rolled back, learning rate now %.2e",
                    it, value, self.optimizer.param_groups[0]["lr"])


class TermLog:
    """Each loss term's value per iteration (0 where a term is off)."""

    NAMES = ("eikonal", "soner", "data", "bellman")

    def __init__(self) -> None:
        self.values: dict[str, list[float]] = {k: [] for k in self.NAMES}

    def add(self, terms: dict[str, torch.Tensor]) -> None:
        for name in self.values:
            self.values[name].append(float(terms[name].detach()) if name in terms else 0.0)

    def truncate(self, n: int) -> None:
        """Keep the first ``n`` iterations (a rollback discards the rest)."""
        for values in self.values.values():
            del values[n:]

    def final(self, window: int) -> dict[str, float]:
        """Mean of each term over the last ``window`` iterations."""
        return {k: float(np.mean(v[-window:])) if v else 0.0 for k, v in self.values.items()}


class LoopCheckpoints:
    """Saves the loop's whole state (weights, optimizer, RNGs, adaptive pool, rollback state,
    loss histories) every ``config.checkpoint_every`` iterations, and restores it."""

    def __init__(self, checkpointer: Checkpointer, config: TrainConfig, model: GeodesicModel,
                 optimizer: torch.optim.Optimizer, rng: np.random.Generator,
                 resampler: ResidualResampler | None, guard: RollbackGuard,
                 rule: ConvergenceRule, terms: TermLog,
                 selection: DescentSelection | None = None) -> None:
        self.checkpointer, self.config = checkpointer, config
        self.model, self.optimizer, self.rng, self.resampler = model, optimizer, rng, resampler
        self.guard, self.rule, self.terms, self.selection = guard, rule, terms, selection

    def resume(self) -> tuple[int, float]:
        """Restore the last checkpoint, if any: (its iteration, the seconds spent before it);
        (0, 0.0) when there is none."""
        state = self.checkpointer.load(self.model, self.optimizer, self.rng, self.resampler)
        if state is None:
            return 0, 0.0
        self.guard.rollbacks, self.guard.good_state = state.rollbacks, state.good_state
        self.rule.losses, self.terms.values = state.losses, state.terms
        self.rule.paper_stop = state.paper_stop
        self.rule.escapes = list(state.escapes)
        best = self.rule.best
        if best is not None:
            best.restores, best.best = list(state.restores), state.best_fit
            best.best_state, best.progress = state.best_state, state.progress
        if self.selection is not None:
            self.selection.scores = list(state.selection_scores)
            self.selection.best = state.selection_best
            self.selection.best_state = state.selection_state
        return state.iteration, state.seconds

    def save_if_due(self, it: int, seconds: float) -> None:
        """Save after iteration ``it`` when it is a checkpoint iteration before the last."""
        every = self.config.checkpoint_every
        best = self.rule.best
        if every and it % every == 0 and it < self.config.max_iterations:
            self.checkpointer.save(
                LoopState(it, self.guard.rollbacks, self.rule.losses, self.terms.values,
                          self.guard.good_state, seconds, self.rule.paper_stop,
                          list(self.rule.escapes), list(self.rule.restores),
                          best.best if best is not None else float("inf"),
                          best.best_state if best is not None else None,
                          best.progress if best is not None else (float("inf"), 0),
                          *((list(sel.scores), sel.best, sel.best_state)
                            if (sel := self.selection) is not None else ())),
                self.model, self.optimizer, self.rng, self.resampler)


MIN_LEARNING_RATE = 1e-5
"""The 'fit' rule's escapes never cut the learning rate below this."""


def stopping_rule(model: GeodesicModel, optimizer: torch.optim.Optimizer, goal: np.ndarray,
                  data: DataSource, config: TrainConfig, terms: TermLog, label_noise: float
                  ) -> ConvergenceRule:
    """``config.convergence``'s rule; it starts counting once the curriculum region covers the
    domain. The 'fit' rule measures the fit on the whole fixed dataset (fresh exact data, the
    paper's infinite-data mode, and no data: settling is enough)."""
    start = config.min_iterations + config.curriculum_iterations
    if config.convergence == "paper":
        return ConvergenceRule(start, config.window, config.tolerance)
    labels = data.data if isinstance(data, FixedData) and len(data.data) else None
    fit = None if labels is None else (lambda: model_fit(model, labels, goal))
    best = None if fit is None else BestFit(fit, model, optimizer, MIN_LEARNING_RATE)
    return FitAwareRule(start, config.window, config.tolerance, lambda: terms.values, fit,
                        config.fit_tolerance + label_noise, best)


def train_field(domain: Domain, goal: np.ndarray, data: DataSource, config: TrainConfig,
                progress: bool = True, checkpoint_dir: str | Path | None = None,
                resume: bool = False, initial: torch.nn.Module | None = None,
                label_noise: float = 0.0,
                on_paper_stop: Callable[[GeodesicModel, int], None] | None = None,
                validator: Validator | None = None) -> tuple[Field, TrainResult]:
    """Train d(·, goal) on ``domain``; returns the trained Field and what training did.

    With ``checkpoint_dir``, the whole training state is saved there every
    ``config.checkpoint_every`` iterations (training/checkpoint.py); ``resume`` continues from
    the last checkpoint of the same run (a fresh start when there is none), reaching the same
    weights as an uninterrupted run. With ``config.all_pairs`` it trains d(x, y) for every pair:
    each physics point gets its own y from ``domain.sample_interior`` (a BankedDomain: the free
    bank), each data tuple its own goal (``Dataset.goals``, required); ``goal`` is then only
    the field's default goal. ``initial``: a model of the same method and size whose weights
    training starts from (fine-tuning, planning/refine.py) instead of seeded ones.
    ``label_noise``: the data labels' relative noise level (the paper's η; an allowance for
    OMPL's upper bounds), added to ``config.fit_tolerance`` by the 'fit' rule.
    ``on_paper_stop(model, iteration)`` is called once, where the paper's rule first holds
    (a sweep measures both rules in one run while nothing differs before it). ``validator``:
    the score of ``config.select_every``'s descent selection (training/descent_selection.py;
    required when it is on): the field keeps the best-scoring state. goal: [dim].
    """
    goal = check_endpoint(domain, goal, "goal")
    if config.select_every and config.all_pairs:
        raise InputError("config field 'select_every' cannot be combined with 'all_pairs' (the "
                         "descent selection plans toward one goal): set select_every = 0")
    if config.select_every and validator is None:
        raise InputError(f"select_every = {config.select_every}: the descent selection needs a "
                         f"validator (planning/descent_check.py: descent_validator), or set "
                         f"select_every = 0")
    selection = (DescentSelection(validator, config.select_every, config.select_patience)
                 if config.select_every else None)
    rng = np.random.default_rng(np.random.SeedSequence([config.seed, 1]))
    model = seeded_model(domain.bounds, config)
    if initial is not None:
        model.load_state_dict(initial.state_dict())
        model.train()
    optimizer = torch.optim.Adam(model.parameters(), lr=config.learning_rate)
    sampler = BatchSampler(domain, goal, data, config)
    guard, terms_log = RollbackGuard(model, optimizer, config), TermLog()
    rule = stopping_rule(model, optimizer, goal, data, config, terms_log, label_noise)
    escape = PlateauEscape(config.escape_factor)
    checkpoints = None if checkpoint_dir is None else LoopCheckpoints(
        Checkpointer(checkpoint_dir, run_identity(domain, goal, data, config)), config, model,
        optimizer, rng, sampler.resampler, guard, rule, terms_log, selection)
    it, prior_seconds = checkpoints.resume() if resume and checkpoints is not None else (0, 0.0)
    resumed_from, converged, start = it, False, time.perf_counter()
    selection_stop: int | None = None
    bar = tqdm(total=config.max_iterations, initial=it, disable=not progress, desc="train",
               unit="it", leave=False, mininterval=0.5)
    while it < config.max_iterations:
        optimizer.zero_grad(set_to_none=True)
        batch, steps = sampler.draw(model, it, rng)
        terms = loss_terms(model, batch, config, steps)
        scale = escape.data_scale(len(rule.escapes))
        if "data" in terms and scale != 1.0:
            terms["data"] = terms["data"] * scale
        loss = sum(terms.values())
        value = float(loss.detach())
        if guard.diverged(value, rule):
            guard.roll_back(it, value)
            it = guard.good_iteration(it, config.window)
            rule.truncate(it)
            terms_log.truncate(it)
            bar.n = it
            continue
        loss.backward()
        optimizer.step()
        it += 1
        terms_log.add(terms)
        if it % config.window == 0:
            guard.remember()
            bar.set_postfix(loss=f"{rule.recent_mean():.2e}")
        bar.update(1)
        stopped_before = rule.paper_stop is not None
        verdict = rule.add(value)
        if on_paper_stop is not None and not stopped_before and rule.paper_stop is not None:
            on_paper_stop(model, it)
        if verdict is Verdict.STOP:
            converged = True
            break
        if verdict is Verdict.ESCAPE:
            log.info("iteration %d: the data is not fit and the fit does not improve; data "
                     "weight x%g", it, escape.data_scale(len(rule.escapes)))
        if verdict is Verdict.RESTORED:
            guard.remember()
        if selection is not None and selection.due(it):
            score = selection.check(model, it)
            bar.set_postfix(loss=f"{rule.recent_mean():.2e}", descents=f"{score:.0%}")
            if selection.exhausted():
                log.info("iteration %d: %d descent checks without a new best; the state of "
                         "iteration %d is kept", it, selection.patience, selection.best[1])
                selection_stop = it
                break
        if checkpoints is not None:
            checkpoints.save_if_due(it, prior_seconds + time.perf_counter() - start)
    bar.close()
    if not converged and rule.best is not None:
        rule.best.check(it)  # never end on a collapsed fit: restores the best if it collapsed
    selected = None if selection is None else selection.finish(model, it)
    session = time.perf_counter() - start
    result = TrainResult(
        iterations=it, converged=converged, final_loss=rule.recent_mean(),
        final_terms=terms_log.final(config.window), seconds=prior_seconds + session,
        iterations_per_second=(it - resumed_from) / session if session > 0 else float("nan"),
        rollbacks=guard.rollbacks, learning_rate=float(optimizer.param_groups[0]["lr"]),
        resumed_from=resumed_from, losses=tuple(rule.losses), rule=config.convergence,
        paper_stop=rule.paper_stop, escapes=tuple(rule.escapes),
        restores=tuple(rule.restores),
        fit_limit=rule.fit_limit,
        selection=() if selection is None else tuple(selection.scores),
        selected_iteration=selected, selection_stop=selection_stop)
    model.eval()
    return Field(model=model, domain=domain, goal=goal, config=config), result
