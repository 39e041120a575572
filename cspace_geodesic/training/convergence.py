"""When training stops: the paper's rule, and a rule that knows what it has not fit.

- ``ConvergenceRule`` (``convergence = "paper"``): at least ``min_iterations``, then stop when
  the mean total loss of the last window differs from the previous window's by less than the
  tolerance. It declares convergence on a plateau where the field still ignores walls its data
  tuples describe (issue 28: the same 100 exact points give max error 0.09 or 1.8 by seed).
- ``FitAwareRule`` (``convergence = "fit"``, the default): the same settling test on the total
  and on every loss term, and then the data must be fit to its own noise level: the mean
  relative residual of the data tuples (field/data_fit.py) at most ``fit_tolerance`` plus the
  labels' noise level. A settled but unfit field gets an *escape* (``PlateauEscape``: the data
  weight is raised) and training goes on, to the maximum if it must; a fit that collapses
  (``BestFit``) brings back the best-fitting weights with the learning rate halved.
"""

from __future__ import annotations

import copy
import logging
from collections.abc import Callable
from enum import Enum

import numpy as np
import torch

from cspace_geodesic.field.data_fit import DataFit

log = logging.getLogger(__name__)


class Verdict(Enum):
    """What the loop does after an iteration."""

    CONTINUE = "continue"
    STOP = "stop"
    """Converged."""
    ESCAPE = "escape"
    """Settled on a plateau where the data is not fit: change course and go on."""
    RESTORED = "restored"
    """The data fit collapsed: the best-fitting weights were brought back (``BestFit``)."""


def settled(values: list[float], window: int, tolerance: float) -> bool:
    """The mean of the last ``window`` values is within ``tolerance`` of the mean of the
    ``window`` before (needs 2 × window values)."""
    if len(values) < 2 * window:
        return False
    return abs(np.mean(values[-window:]) - np.mean(values[-2 * window:-window])) < tolerance


class ConvergenceRule:
    """The paper's rule: at least ``min_iterations``; then stop when the mean loss of the last
    ``window`` iterations differs from that of the previous ``window`` by less than
    ``tolerance``."""

    def __init__(self, min_iterations: int, window: int, tolerance: float) -> None:
        self.min_iterations, self.window, self.tolerance = min_iterations, window, tolerance
        self.losses: list[float] = []
        self.paper_stop: int | None = None
        """The first iteration at which the paper's rule held."""
        self.escapes: list[int] = []
        """Iterations at which an escape was taken (the paper's rule takes none)."""
        self.best: BestFit | None = None
        """The best-fitting weights kept (the paper's rule keeps none)."""

    @property
    def restores(self) -> list[int]:
        """Iterations at which the best weights were brought back."""
        return [] if self.best is None else self.best.restores

    @property
    def fit_limit(self) -> float | None:
        """The mean relative data residual accepted (None: no fit is asked)."""
        return None

    def paper_settled(self) -> bool:
        """The paper's test on the loss history as it is now."""
        n = len(self.losses)
        return n >= max(self.min_iterations, 2 * self.window) and settled(
            self.losses, self.window, self.tolerance)

    def add(self, loss: float) -> Verdict:
        """Record one iteration's total loss."""
        self.losses.append(loss)
        if not self.paper_settled():
            return Verdict.CONTINUE
        if self.paper_stop is None:
            self.paper_stop = len(self.losses)
        return Verdict.STOP

    def truncate(self, n: int) -> None:
        """Keep the first ``n`` iterations (a rollback discards the rest)."""
        del self.losses[n:]

    def recent_mean(self) -> float:
        return float(np.mean(self.losses[-self.window:])) if self.losses else float("nan")


class FitAwareRule(ConvergenceRule):
    """Converged when the total loss and every term have settled (the paper's test on each)
    *and* ``fit()`` says the data is fit: mean relative residual <= ``limit``. Settled and unfit:
    ``Verdict.ESCAPE``. Every window, ``best`` (a ``BestFit``) may bring back the best weights
    (``Verdict.RESTORED``), and a data fit above the limit that has not improved for
    ``PATIENCE`` windows is escaped too (a field that never settles but does not learn).
    After either, the settling test starts afresh (two more windows).
    ``fit`` and ``best`` are None when there is no data to fit (physics only): then settling is
    enough."""

    def __init__(self, min_iterations: int, window: int, tolerance: float,
                 terms: Callable[[], dict[str, list[float]]],
                 fit: Callable[[], DataFit] | None, limit: float,
                 best: BestFit | None = None) -> None:
        """``terms()``: each loss term's history, as long as the loss history (the trainer's
        term log)."""
        super().__init__(min_iterations, window, tolerance)
        self.terms, self.fit, self.limit, self.best = terms, fit, limit, best
        self.last_fit: DataFit | None = None

    @property
    def fit_limit(self) -> float | None:
        return None if self.fit is None else self.limit

    def add(self, loss: float) -> Verdict:
        self.losses.append(loss)
        n = len(self.losses)
        if self.paper_stop is None and self.paper_settled():
            self.paper_stop = n
        if self.best is not None and n % self.window == 0:
            if self.best.check(n):
                return Verdict.RESTORED
            if self.best.best > self.limit and self.best.stalled(n, PATIENCE, self.window):
                self.best.reset_patience(n)
                self.escapes.append(n)
                return Verdict.ESCAPE
        since = max([0, *self.escapes, *self.restores])
        if n < max(self.min_iterations, since + 2 * self.window):
            return Verdict.CONTINUE
        histories = [self.losses, *self.terms().values()]
        if not all(settled(h, self.window, self.tolerance) for h in histories):
            return Verdict.CONTINUE
        if self.fit is not None:
            self.last_fit = self.fit()
            if self.last_fit.mean_relative > self.limit:
                self.escapes.append(n)
                return Verdict.ESCAPE
        return Verdict.STOP

    def truncate(self, n: int) -> None:
        super().truncate(n)
        self.escapes = [e for e in self.escapes if e <= n]
        if self.best is not None:
            self.best.restores = [r for r in self.best.restores if r <= n]
        if self.paper_stop is not None and self.paper_stop > n:
            self.paper_stop = None


class PlateauEscape:
    """What an escape does: multiply the data term's weight by ``factor`` (``data_scale``, at
    most ``MAX_DATA_SCALE``), pulling a living field onto the tuples it ignores. The state is
    the number of escapes taken: a rule's ``escapes``, restored with a checkpoint."""

    def __init__(self, factor: float) -> None:
        self.factor = factor

    def data_scale(self, taken: int) -> float:
        """The factor on the data term after ``taken`` escapes."""
        return min(self.factor ** taken, MAX_DATA_SCALE)


MAX_DATA_SCALE = 1000.0
"""The escape never weighs the data term more than this many times."""


class BestFit:
    """Keeps the weights with the best data fit, measured every window, and brings them back
    when the fit collapses: a mean relative residual above ``COLLAPSE_FACTOR`` times the best
    restores the best (model, optimizer) state with the learning rate halved (floored at
    ``min_learning_rate``).

    Why: with Adam at the paper's learning rate, a field that is bending around the walls can
    jump within a few steps back to the Euclidean distance with every SoftPlus head
    pre-activation far below zero (measured −11 to −210 on 100 tuples): τ = SoftPlus(·) ≈ 0,
    its gradients vanish, and the field never moves again. The loss of such a dead field is
    flat, so the paper's rule calls it converged."""

    def __init__(self, fit: Callable[[], DataFit], model: torch.nn.Module,
                 optimizer: torch.optim.Optimizer, min_learning_rate: float) -> None:
        self.fit, self.model, self.optimizer = fit, model, optimizer
        self.min_learning_rate = min_learning_rate
        self.best: float = float("inf")
        self.best_state: tuple[dict, dict] | None = None
        self.restores: list[int] = []
        """Iterations at which the best state was brought back."""
        self.progress: tuple[float, int] = (float("inf"), 0)
        """(fit, iteration) of the last improvement by ``PROGRESS`` or more (or escape)."""

    def stalled(self, iteration: int, windows: int, window: int) -> bool:
        """No improvement of the best fit by ``PROGRESS`` for ``windows`` windows."""
        return iteration - self.progress[1] >= windows * window

    def reset_patience(self, iteration: int) -> None:
        self.progress = (self.progress[0], iteration)

    def check(self, iteration: int) -> bool:
        """Measure the fit now; keep the state when it is the best, restore the best when the
        fit has collapsed. True when it restored."""
        now = self.fit().mean_relative
        if now < PROGRESS * self.progress[0]:
            self.progress = (now, iteration)
        if now < self.best:
            self.best = now
            self.best_state = (copy.deepcopy(self.model.state_dict()),
                               copy.deepcopy(self.optimizer.state_dict()))
            return False
        if self.best_state is None or not now > COLLAPSE_FACTOR * self.best:
            return False
        self.model.load_state_dict(self.best_state[0])
        self.optimizer.load_state_dict(self.best_state[1])
        self.restores.append(iteration)
        lr = max(self.min_learning_rate,
                 0.5 ** len(self.restores) * self.best_state[1]["param_groups"][0]["lr"])
        for group in self.optimizer.param_groups:
            group["lr"] = lr
        log.info("iteration %d: data fit collapsed (mean relative residual %.3f, best %.3f); "
                 "best weights restored, learning rate %.2e", iteration, now, self.best, lr)
        return True


COLLAPSE_FACTOR = 1.5
"""A data fit this many times worse than the best so far counts as a collapse."""
PROGRESS = 0.9
"""A fit below this times the last one that counted is progress."""
PATIENCE = 5
"""Windows without progress of the data fit (above the limit) before an escape."""
