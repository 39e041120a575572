"""One complete 2D run: label data exactly, add noise, train, evaluate (used by CLI and sweeps)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cspace_geodesic.core.errors import InputError, as_points
from cspace_geodesic.data.dataset import Dataset, add_noise, sample_dataset
from cspace_geodesic.data.sources import DataSource, FixedData, FreshExactData
from cspace_geodesic.domains.polygon import PolygonDomain
from cspace_geodesic.field.config import TrainConfig
from cspace_geodesic.field.data_fit import FitReport, fit_report
from cspace_geodesic.field.field import Field
from cspace_geodesic.field.metrics import EvaluationSet, Metrics, evaluate, evaluation_set
from cspace_geodesic.field.model import GeodesicModel
from cspace_geodesic.reference.exact_polygon import ExactPolygonReference
from cspace_geodesic.training.trainer import TrainResult, train_field


@dataclass(frozen=True)
class PolygonRun:
    """Everything one 2D training run produced."""

    field: Field
    result: TrainResult
    dataset: Dataset | None
    """The (possibly noisy) training data; None in infinite-data mode."""
    metrics: Metrics
    reference: ExactPolygonReference
    fit: FitReport
    """The fit of the data trained on and of the held-out tuples (``held_out_size``)."""
    held_out: Dataset | None = None
    """Tuples drawn and corrupted like the training data, never trained on."""


def data_rng(seed: int) -> np.random.Generator:
    """The generator that draws a run's data points (shared by every noise level)."""
    return np.random.default_rng(np.random.SeedSequence([seed, 0]))


def noise_rng(seed: int) -> np.random.Generator:
    """The generator that draws a run's noise; the same draws scale with every η."""
    return np.random.default_rng(np.random.SeedSequence([seed, 2]))


def held_out_size(data_size: int) -> int:
    """Held-out tuples for ``data_size`` training tuples: 10 % of them, at least 10 (0 without
    data). They are drawn in addition, from generators of their own, so the training data (and
    the paper's tables) do not change."""
    return 0 if data_size == 0 else max(10, math.ceil(0.1 * data_size))


def train_polygon(domain: PolygonDomain, goal: np.ndarray, data_size: int | None,
                  noise: float, config: TrainConfig, progress: bool = True,
                  evalset: EvaluationSet | None = None, checkpoint_dir: str | Path | None = None,
                  resume: bool = False,
                  on_paper_stop: Callable[[GeodesicModel, int], None] | None = None
                  ) -> PolygonRun:
    """Train on ``domain`` toward ``goal`` with ``data_size`` exact points (None: infinite data,
    physics off) corrupted by noise level ``noise``; evaluate on the fixed evaluation set.
    ``checkpoint_dir`` / ``resume`` / ``on_paper_stop``: as ``train_field``."""
    goal = as_points(goal, 2, "goal")[0]
    if data_size is not None and data_size < 0:
        raise InputError(f"--data must be >= 0 or 'inf', got {data_size}")
    if not np.isfinite(noise) or noise < 0:
        raise InputError(f"--noise must be a finite number >= 0, got {noise}")
    reference = ExactPolygonReference(domain, goal)
    dataset = held_out = None
    source: DataSource
    if data_size is None:
        source = FreshExactData(domain, reference)
        config = config.replace(use_physics=False)
    else:
        dataset = sample_dataset(domain, reference, data_size, data_rng(config.seed),
                                 config.data_placement, goal)
        dataset = add_noise(dataset, noise, noise_rng(config.seed))
        source = FixedData(dataset)
        held = np.random.default_rng(np.random.SeedSequence([config.seed, 5]))
        held_out = add_noise(
            sample_dataset(domain, reference, held_out_size(data_size), held,
                           config.data_placement, goal),
            noise, np.random.default_rng(np.random.SeedSequence([config.seed, 6])))
    field, result = train_field(domain, goal, source, config, progress=progress,
                                checkpoint_dir=checkpoint_dir, resume=resume, label_noise=noise,
                                on_paper_stop=on_paper_stop)
    metrics = evaluate(field, evalset or evaluation_set(domain, reference))
    fit = fit_report(field.model, goal, dataset, held_out, config.fit_tolerance + noise)
    return PolygonRun(field, result, dataset, metrics, reference, fit, held_out)
