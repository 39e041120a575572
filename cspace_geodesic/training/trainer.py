"""Train a geodesic field: Eikonal + Soner + data losses, the paper's convergence rule."""

from __future__ import annotations

import copy
import logging
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

from cspace_geodesic.core.errors import InputError, as_points
from cspace_geodesic.data.sources import DataSource
from cspace_geodesic.domains.base import Domain
from cspace_geodesic.field.closed_form import batch_distance_and_gradient
from cspace_geodesic.field.config import TrainConfig
from cspace_geodesic.field.field import Field
from cspace_geodesic.field.losses import data_loss, eikonal_loss, soner_loss
from cspace_geodesic.field.methods import model_class
from cspace_geodesic.field.model import GeodesicModel
from cspace_geodesic.field.speed_model import SpeedTarget, speed_eikonal_loss
from cspace_geodesic.samples.curriculum import GrowingRegion
from cspace_geodesic.training.adaptive_sampling import ResidualResampler
from cspace_geodesic.training.checkpoint import Checkpointer, LoopState, run_identity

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
    learning_rate: float = float("nan")
    """Final Adam learning rate (halved by each rollback)."""
    resumed_from: int = 0
    """Iteration the run resumed from (0: a fresh start)."""

    def to_json(self) -> dict:
        return asdict(self)


class ConvergenceRule:
    """At least ``min_iterations``; then stop when the mean loss of the last ``window``
    iterations differs from that of the previous ``window`` by less than ``tolerance``."""

    def __init__(self, min_iterations: int, window: int, tolerance: float) -> None:
        self.min_iterations, self.window, self.tolerance = min_iterations, window, tolerance
        self.losses: list[float] = []

    def add(self, loss: float) -> bool:
        """Record one iteration's loss; True when training should stop."""
        self.losses.append(loss)
        n, w = len(self.losses), self.window
        if n < max(self.min_iterations, 2 * w):
            return False
        last = np.mean(self.losses[-w:])
        prev = np.mean(self.losses[-2 * w:-w])
        return abs(last - prev) < self.tolerance

    def recent_mean(self) -> float:
        return float(np.mean(self.losses[-self.window:])) if self.losses else float("nan")


def seeded_model(bounds: np.ndarray, config: TrainConfig) -> GeodesicModel:
    """A fresh model whose initial weights depend only on ``config.seed``."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(config.seed)
        model = model_class(config.method)(bounds, config.width, config.layers)
    return model.to(config.device)


def train_field(domain: Domain, goal: np.ndarray, data: DataSource, config: TrainConfig,
                progress: bool = True, checkpoint_dir: str | Path | None = None,
                resume: bool = False) -> tuple[Field, TrainResult]:
    """Train d(·, goal) on ``domain``; returns the trained Field and what training did.

    With ``checkpoint_dir``, the whole training state is saved there every
    ``config.checkpoint_every`` iterations (training/checkpoint.py); ``resume`` continues from
    the last checkpoint of the same run (a fresh start when there is none), reaching the same
    weights as an uninterrupted run. With ``config.all_pairs`` it trains d(x, y) for every pair:
    each physics point gets its own y from ``domain.sample_interior`` (a BankedDomain: the free
    bank), each data tuple its own goal (``Dataset.goals``, required); ``goal`` is then only
    the field's default goal.
    """
    goal = as_points(goal, domain.dim, "goal")[0]
    if not domain.contains(goal[None])[0]:
        raise InputError(f"goal {goal.tolist()} lies outside the domain {domain.name!r}")
    device = torch.device(config.device)
    rng = np.random.default_rng(np.random.SeedSequence([config.seed, 1]))
    model = seeded_model(domain.bounds, config)
    optimizer = torch.optim.Adam(model.parameters(), lr=config.learning_rate)
    goal_t = torch.tensor(goal, dtype=torch.float32, device=device)
    tensor = lambda a: torch.as_tensor(a, dtype=torch.float32, device=device)  # noqa: E731
    speed_target = SpeedTarget(config.speed_s_const, config.speed_d_min, config.speed_d_max)

    region = GrowingRegion(domain, goal, config.curriculum_iterations, config.curriculum_metric,
                           np.random.default_rng(np.random.SeedSequence([config.seed, 4])))
    resampler = (ResidualResampler(domain, goal_t, config.adaptive_fraction)
                 if config.adaptive_fraction > 0 else None)
    # the convergence rule starts counting once the region covers the domain
    rule = ConvergenceRule(config.min_iterations + config.curriculum_iterations, config.window,
                           config.tolerance)
    terms_log: dict[str, list[float]] = {"eikonal": [], "soner": [], "data": []}
    good_state = (copy.deepcopy(model.state_dict()), copy.deepcopy(optimizer.state_dict()))
    rollbacks, converged, it = 0, False, 0
    checkpoints = (Checkpointer(checkpoint_dir, run_identity(domain, goal, data, config))
                   if checkpoint_dir is not None else None)
    prior_seconds, resumed_from = 0.0, 0
    if resume and checkpoints is not None:
        state = checkpoints.load(model, optimizer, rng, resampler)
        if state is not None:
            it = resumed_from = state.iteration
            rollbacks, good_state, prior_seconds = state.rollbacks, state.good_state, state.seconds
            rule.losses, terms_log = state.losses, state.terms
    start = time.perf_counter()
    bar = tqdm(total=config.max_iterations, initial=it, disable=not progress, desc="train",
               unit="it", leave=False, mininterval=0.5)
    while it < config.max_iterations:
        optimizer.zero_grad(set_to_none=True)
        terms, points = {}, {}
        if config.use_physics:
            if region.active(it):
                x = region.sample_interior(config.batch_interior, it, rng)
                xb, nb = region.sample_boundary(config.batch_boundary, it, rng)
            else:
                x = (resampler.sample(model, config.batch_interior, it, rng) if resampler
                     else domain.sample_interior(config.batch_interior, rng))
                xb, nb = domain.sample_boundary(config.batch_boundary, rng)
            points["eikonal"] = tensor(x)
            if config.method == "speed":  # S* at the interior and boundary points
                speeds = tensor(speed_target(domain.obstacle_distance(
                    np.concatenate([x, xb]) if len(xb) else x)))
            if len(xb):
                points["soner"], normals = tensor(xb), tensor(nb)
        # y of each point: the goal, or (all pairs) a free sample per physics point
        ys = {k: tensor(domain.sample_interior(len(v), rng)) if config.all_pairs else goal_t
              for k, v in points.items()}
        batch = data.batch(config.batch_data, rng)
        if batch is not None:
            points["data"] = tensor(batch.points)
            if batch.goals is None and config.all_pairs:
                raise InputError("all-pairs training needs data tuples with their own goals "
                                 "(Dataset.goals), e.g. OMPL paths between random pairs")
            ys["data"] = goal_t if batch.goals is None else tensor(batch.goals)
        # d and ∇d of every term's points in one pass (field/closed_form.py)
        fields = batch_distance_and_gradient(model, ys, points, config.training_step)
        if "eikonal" in fields:
            if config.method == "speed":  # ‖∇T‖ = 1/S* everywhere, no Soner term
                grads = torch.cat([fields["eikonal"][1]]
                                  + ([fields["soner"][1]] if "soner" in fields else []))
                terms["eikonal"] = config.weight_eikonal * speed_eikonal_loss(grads, speeds)
                fields.pop("soner", None)
            else:
                terms["eikonal"] = config.weight_eikonal * eikonal_loss(fields["eikonal"][1])
        if "soner" in fields:
            terms["soner"] = config.weight_soner * soner_loss(fields["soner"][1], normals)
        if "data" in fields:
            dd, gd = fields["data"]
            terms["data"] = config.weight_data * data_loss(
                dd, gd, tensor(batch.distance), tensor(batch.gradient))
        if not terms:
            raise InputError("nothing to train: physics losses are off and there is no data")
        loss = sum(terms.values())
        value = float(loss.detach())
        if _diverged(value, rule, config):
            rollbacks += 1
            if rollbacks > config.max_rollbacks:
                raise RuntimeError(f"training diverged {rollbacks} times; last loss {value}")
            model.load_state_dict(good_state[0])
            optimizer.load_state_dict(good_state[1])
            for group in optimizer.param_groups:
                group["lr"] *= 0.5
            log.warning("iteration %d: loss %s diverged; rolled back, learning rate now %.2e",
                        it, value, optimizer.param_groups[0]["lr"])
            continue
        loss.backward()
        optimizer.step()
        it += 1
        for name in terms_log:
            terms_log[name].append(float(terms[name].detach()) if name in terms else 0.0)
        if it % config.window == 0:
            good_state = (copy.deepcopy(model.state_dict()), copy.deepcopy(optimizer.state_dict()))
            bar.set_postfix(loss=f"{rule.recent_mean():.2e}")
        bar.update(1)
        if rule.add(value):
            converged = True
            break
        if (checkpoints is not None and config.checkpoint_every
                and it % config.checkpoint_every == 0 and it < config.max_iterations):
            checkpoints.save(LoopState(it, rollbacks, rule.losses, terms_log, good_state,
                                       prior_seconds + time.perf_counter() - start),
                             model, optimizer, rng, resampler)
    bar.close()
    session = time.perf_counter() - start
    result = TrainResult(
        iterations=it, converged=converged, final_loss=rule.recent_mean(),
        final_terms={k: float(np.mean(v[-config.window:])) if v else 0.0
                     for k, v in terms_log.items()},
        seconds=prior_seconds + session,
        iterations_per_second=(it - resumed_from) / session if session > 0 else float("nan"),
        rollbacks=rollbacks, learning_rate=float(optimizer.param_groups[0]["lr"]),
        resumed_from=resumed_from)
    model.eval()
    return Field(model=model, domain=domain, goal=goal, config=config), result


def _diverged(value: float, rule: ConvergenceRule, config: TrainConfig) -> bool:
    """A non-finite loss, or one far above the recent mean (with a floor)."""
    if not np.isfinite(value):
        return True
    floor = 1e-2  # small losses fluctuate by large factors; only jumps above 100 × 1e-2 count
    return len(rule.losses) >= rule.window and value > config.divergence_factor * max(
        rule.recent_mean(), floor)
