"""The descent selection's validator: raw certified success from fixed random starts.

Training keeps its best state by this score (training/descent_selection.py,
``TrainConfig.select_every``). The starts are free configurations drawn uniformly
(``domain.sample_interior``) from a stream of the training seed of their own
(``SeedSequence([seed, 16])``, the validation stream of experiments/mbm/iterations_curve.py), so
they are neither the data's starts nor a benchmark's queries. Each check plans them all as one
batch (planning/batch.py) and counts the descents that reach the goal certified: ~0.35 s for
50 starts on an MBM Panda field (box-0001); no OMPL.
"""

from __future__ import annotations

import numpy as np

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.domains.base import Domain
from cspace_geodesic.field.config import TrainConfig
from cspace_geodesic.field.field import Field
from cspace_geodesic.field.model import GeodesicModel
from cspace_geodesic.planning.planner import NeuralPlanner
from cspace_geodesic.training.descent_selection import Validator


def validation_starts(domain: Domain, n: int, seed: int) -> np.ndarray:
    """The ``n`` validation starts [n, dim] of ``seed``."""
    if n < 1:
        raise InputError(f"validation starts: expected a count >= 1, got {n}")
    return domain.sample_interior(n, np.random.default_rng(np.random.SeedSequence([seed, 16])))


def descent_validator(domain: Domain, goal: np.ndarray, config: TrainConfig) -> Validator:
    """The share of descents from ``config.select_starts`` validation starts that reach
    ``goal`` [dim] certified, as a function of the model (the field is ``domain``'s)."""
    starts = validation_starts(domain, config.select_starts, config.seed)
    goal = np.asarray(goal, dtype=np.float64)

    def score(model: GeodesicModel) -> float:
        field = Field(model=model, domain=domain, goal=goal, config=config)
        return float(np.mean([r.success for r in NeuralPlanner(field).plan_batch(starts)]))

    return score


def validator_for(domain: Domain, goal: np.ndarray, config: TrainConfig) -> Validator | None:
    """``descent_validator`` where ``config`` selects by descents, else None."""
    return descent_validator(domain, goal, config) if config.select_every else None
