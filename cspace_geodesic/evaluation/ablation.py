"""The paper's ablation trials (data quantity and quality) and a resumable sweep over them.

A trial is a seed: the seed draws the goal uniformly from the upper-left region
[-1, 0] × [0, 1] of the domain, the data points uniformly in the domain (the same points at
every noise level), the noise, the batches and the initial weights.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Iterable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from cspace_geodesic.core.atomic_io import file_lock, write_json
from cspace_geodesic.core.parallel import run_parallel
from cspace_geodesic.core.provenance import config_hash, provenance
from cspace_geodesic.domains.loading import load_domain
from cspace_geodesic.field.config import TrainConfig, run_defining
from cspace_geodesic.training.polygon import train_polygon

GOAL_REGION = np.array([[-1.0, 0.0], [0.0, 1.0]])
"""Goals are drawn uniformly from this box (lower corner, upper corner) ∩ the domain."""
VARIANTS = ("faithful", "improved", "speed")


@dataclass(frozen=True)
class Trial:
    """One training run of an ablation."""

    domain: str
    """Built-in domain name."""
    data_size: int | None
    """Exact data points; None is the infinite-data mode."""
    noise: float
    """Noise level η of the data."""
    seed: int
    variant: str = "faithful"
    """'faithful' (the paper's training), 'improved' (ours, see ``variant_config``) or
    'speed' (the NTField speed-model baseline, paper parameters)."""
    max_iterations: int = 10_000
    min_iterations: int = 1000

    @property
    def name(self) -> str:
        """The readable part of the id (what ids held before the configuration hash)."""
        size = "inf" if self.data_size is None else str(self.data_size)
        return (f"{self.domain}-n{size}-eta{self.noise:g}-s{self.seed}-{self.variant}"
                f"-it{self.min_iterations}-{self.max_iterations}")

    @property
    def id(self) -> str:
        """``name`` and the hash of ``trial_config``: a trial whose training configuration
        changed (a TrainConfig default, a variant's options) gets a new id, so a sweep runs
        it again instead of re-tabulating the old record."""
        return f"{self.name}-c{config_hash(trial_config(self))}"


def sample_goal(domain_name: str, seed: int) -> np.ndarray:
    """The trial's goal: uniform in ``GOAL_REGION`` ∩ domain, drawn from the seed. Shape [2]."""
    domain = load_domain(domain_name)
    rng = np.random.default_rng(np.random.SeedSequence([seed, 3]))
    while True:
        cand = rng.uniform(GOAL_REGION[0], GOAL_REGION[1], size=(64, 2))
        inside = cand[domain.contains(cand)]
        if len(inside):
            return inside[0]


def variant_config(trial: Trial) -> TrainConfig:
    """The training configuration of a trial's variant."""
    if trial.variant not in VARIANTS:
        raise ValueError(f"unknown variant {trial.variant!r}; expected one of {VARIANTS}")
    config = TrainConfig(seed=trial.seed, max_iterations=trial.max_iterations,
                         min_iterations=trial.min_iterations, convergence="paper")
    if trial.variant == "improved":
        config = config.replace(**IMPROVED)
    if trial.variant == "speed":
        config = config.replace(method="speed")
    return config


IMPROVED: dict[str, Any] = {"data_placement": "farthest"}
"""TrainConfig changes of the 'improved' variant: data points spread by graph-geodesic
farthest-point placement instead of uniformly (it changes nothing without data)."""


def trial_config(trial: Trial) -> dict[str, Any]:
    """Everything that decides a trial's numbers besides the code: the trial's fields, the
    goal region and the full training configuration."""
    train = asdict(variant_config(trial))
    if train["convergence"] == "paper":  # the paper's rule reads none of the fit rule's
        for name in FIT_RULE_FIELDS:     # fields: trial ids stay those of the records made
            del train[name]              # before the fit rule existed (issue 28)
    if train["weight_bellman"] == 0:     # likewise the Bellman term's, when it is off
        for name in BELLMAN_FIELDS:      # (issue 26)
            del train[name]
    if train["fourier_features"] == 0:   # and the Fourier encoding's, when it is off
        for name in FOURIER_FIELDS:
            del train[name]
    if train["select_every"] == 0:       # and the descent selection's (issue 42)
        for name in SELECTION_FIELDS:
            del train[name]
    return {"trial": asdict(trial), "goal_region": GOAL_REGION.tolist(),
            "train": run_defining(train)}


FIT_RULE_FIELDS = ("convergence", "fit_tolerance", "escape_factor")
"""TrainConfig fields that only the 'fit' stopping rule reads."""
BELLMAN_FIELDS = ("weight_bellman", "bellman_step", "bellman_reach", "bellman_directions",
                  "batch_bellman", "bellman_pool", "bellman_refresh")
"""TrainConfig fields that only the Bellman term (training/bellman.py) reads."""
FOURIER_FIELDS = ("fourier_features", "fourier_scale")
"""TrainConfig fields that only the Fourier-feature input (field/model.py) reads."""
SELECTION_FIELDS = ("select_every", "select_starts", "select_patience")
"""TrainConfig fields that only the descent selection (training/descent_selection.py) reads."""


def train_trial(trial: Trial):
    """Train one trial (training/polygon.py's run: field, dataset, reference, metrics)."""
    return train_polygon(load_domain(trial.domain), sample_goal(trial.domain, trial.seed),
                         trial.data_size, trial.noise, variant_config(trial), progress=False)


def run_trial(trial: Trial) -> dict[str, Any]:
    """Train and evaluate one trial; a JSON-ready record."""
    start = time.perf_counter()
    goal = sample_goal(trial.domain, trial.seed)
    run = train_trial(trial)
    return {"id": trial.id, "status": "ok", "trial": asdict(trial), "goal": goal.tolist(),
            "metrics": run.metrics.to_json(), "train": run.result.to_json(),
            "seconds": time.perf_counter() - start,
            "provenance": provenance(trial_config(trial))}


def trial_path(out_dir: Path, trial: Trial) -> Path:
    return out_dir / "trials" / f"{trial.id}.json"


def load_record(path: Path) -> dict[str, Any] | None:
    """A finished trial's record, or None when missing, unreadable or failed."""
    try:
        record = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError, UnicodeDecodeError):
        return None
    return record if isinstance(record, dict) and record.get("status") == "ok" else None


def write_record(path: Path, record: dict[str, Any]) -> dict[str, Any]:
    """Write a trial's record (atomically, under the trial's lock) and return what the file
    holds: a failure never replaces a finished record that another sweep wrote meanwhile."""
    with file_lock(path):
        if record.get("status") != "ok":
            finished = load_record(path)
            if finished is not None:
                return finished
        write_json(path, record)
    return record


def run_sweep(trials: Iterable[Trial], out_dir: str | Path, workers: int = 1,
              ray_address: str | None = None, progress: bool = True) -> list[dict[str, Any]]:
    """Run every trial not already finished under ``out_dir``; return all records in order.

    Each outcome is written to ``out_dir/trials/ID.json`` as soon as it arrives (atomically);
    a trial that raised is recorded with ``status: failed`` and its traceback, and is tried
    again by the next sweep. Two sweeps over the same folder at once never corrupt a record
    (``write_record``); a trial both run is written twice with the same numbers.
    """
    out_dir = Path(out_dir)
    trials = list(dict.fromkeys(trials))
    records: dict[str, dict[str, Any]] = {}
    todo = []
    for t in trials:
        rec = load_record(trial_path(out_dir, t))
        if rec is None or _recorded_hash(rec) not in (None, config_hash(trial_config(t))):
            todo.append(t)
        else:
            records[t.id] = rec
    bar = tqdm(total=len(trials), initial=len(records), disable=not progress, unit="trial",
               desc="sweep", smoothing=0.0)
    failed = 0
    for outcome in run_parallel(run_trial, todo, workers=workers, ray_address=ray_address):
        t = outcome.task
        if outcome.ok:
            rec = outcome.value
        else:
            failed += 1
            rec = {"id": t.id, "status": "failed", "trial": asdict(t), "error": outcome.error}
        records[t.id] = write_record(trial_path(out_dir, t), rec)
        bar.update(1)
        bar.set_postfix(failed=failed)
    bar.close()
    return [records[t.id] for t in trials]


def _recorded_hash(record: dict[str, Any]) -> str | None:
    return (record.get("provenance") or {}).get("config_hash")


def statistics(values: Iterable[float]) -> dict[str, float]:
    """mean, std (population, ddof=0), min, max and count of finite values."""
    arr = np.array([v for v in values if v is not None and math.isfinite(v)], dtype=np.float64)
    if len(arr) == 0:
        return {"mean": math.nan, "std": math.nan, "min": math.nan, "max": math.nan, "n": 0}
    return {"mean": float(arr.mean()), "std": float(arr.std()), "min": float(arr.min()),
            "max": float(arr.max()), "n": int(len(arr))}
