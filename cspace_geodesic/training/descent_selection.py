"""Keep the training state whose descents do best, not the last one (issue 42).

On the MotionBenchMaker problems the raw success of descents swings by up to 31 points between
training states 1000 iterations apart, and the last state of a run is one draw from that swing
(experiments/results/mbm/iterations/). Every ``TrainConfig.select_every`` iterations (and at the
end) a *validator* scores the model, for robots the share of descents from fixed random
validation starts that reach the goal certified (planning/descent_check.py, ~0.35 s of batched
descents for 50 starts on the Panda; it needs no OMPL). Training ends with the best-scoring
state, the later one of equal scores. With ``TrainConfig.select_patience`` it also ends early,
after that many checks in a row that did not set a new best (``exhausted``). The validator may
not touch the training's random streams: it runs under a fork of torch's RNG, and the
training's own numpy generator is never given to it.
"""

from __future__ import annotations

import copy
from collections.abc import Callable

import torch

from cspace_geodesic.field.model import GeodesicModel

Validator = Callable[[GeodesicModel], float]
"""A score of a model in [0, 1], higher is better (the model is in eval mode while scored)."""


class DescentSelection:
    """The validator's score every ``every`` iterations and the best state so far."""

    def __init__(self, validator: Validator, every: int, patience: int = 0) -> None:
        self.validator, self.every, self.patience = validator, every, patience
        self.scores: list[tuple[int, float]] = []
        """(iteration, score) of every check, in order."""
        self.best: tuple[float, int] = (-1.0, -1)
        """(score, iteration) of the best check: the later of equal scores."""
        self.best_state: dict | None = None
        """The model's state dict at that check."""

    def checked(self, iteration: int) -> bool:
        """Whether ``iteration`` was scored already (a rollback may bring it round again)."""
        return any(it == iteration for it, _ in self.scores)

    def exhausted(self) -> bool:
        """``patience`` (> 0) checks in a row since the best one, none of them a new best."""
        return self.patience > 0 and sum(it > self.best[1] for it, _ in self.scores) >= \
            self.patience

    def due(self, iteration: int) -> bool:
        return iteration % self.every == 0 and not self.checked(iteration)

    def check(self, model: GeodesicModel, iteration: int) -> float:
        """Score ``model`` at ``iteration`` and keep its state when it is the best."""
        was_training = model.training
        model.eval()
        with torch.random.fork_rng(devices=[]):
            score = float(self.validator(model))
        model.train(was_training)
        self.scores.append((iteration, score))
        if (score, iteration) >= self.best:
            self.best = (score, iteration)
            self.best_state = copy.deepcopy(model.state_dict())
        return score

    def finish(self, model: GeodesicModel, iteration: int) -> int:
        """Check the final state (unless just checked), load the best state into ``model``;
        returns the iteration of the state kept."""
        if not self.checked(iteration):
            self.check(model, iteration)
        if self.best_state is not None and self.best[1] != iteration:
            model.load_state_dict(self.best_state)
        return self.best[1]
