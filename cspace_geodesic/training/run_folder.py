"""A saved robot run folder (``RobotRun.save``) read back for fine-tuning, and written again.

``load_run_folder`` checks the folder is a goal-conditioned robot run whose robot's free space
is unchanged (``load_robot_field``) and reads its labelled data (data.npz) and summary
(train.json, whose ``robot_config`` rebuilds the banked training domain: ``training_domain``,
from the cache or deterministically again). ``save_run_folder`` writes a fine-tuned field, its
data and the updated summary, staged and moved in as ``RobotRun.save`` does, into the folder
itself or a new one (which then gets the folder's other run files too).
"""

from __future__ import annotations

import json
import shutil
import tempfile
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cspace_geodesic.core.atomic_io import write_json
from cspace_geodesic.core.dataclass_json import dataclass_from_json
from cspace_geodesic.core.errors import InputError
from cspace_geodesic.data.dataset import Dataset
from cspace_geodesic.field.field import Field
from cspace_geodesic.samples.banked_domain import BankedDomain
from cspace_geodesic.training.robot import RobotDataConfig, load_robot_field, training_domain

DATA_FILE = "data.npz"
SUMMARY_FILE = "train.json"
RUN_FILES = ("paths.npz",)
"""Files of a run that fine-tuning leaves as they are (copied when saving elsewhere)."""


@dataclass(frozen=True)
class RunFolder:
    """A robot run folder as fine-tuning needs it."""

    directory: Path
    field: Field
    """The trained field (its domain the robot's CSpaceDomain)."""
    dataset: Dataset
    """Its labelled data: [N, dof], [N], [N, dof]."""
    config: RobotDataConfig
    """The banks, data and levers it was trained with (train.json's ``robot_config``)."""
    summary: dict[str, Any]
    """train.json (also the metadata ``model.json`` carries beside the field's)."""

    def training_domain(self, cache_dir: str | Path | None = None,
                        progress: bool = True) -> BankedDomain:
        """The banked domain the field was trained on (its banks from the cache, or rebuilt)."""
        return training_domain(self.field.domain, self.config, self.field.goal, cache_dir,
                               progress)


def load_run_folder(directory: str | Path, robot: str | Path | None = None) -> RunFolder:
    """The run in ``directory`` (``robot``: as ``load_robot_field``); InputError naming the
    folder, file or field when it is not a goal-conditioned robot run, its robot's free space
    changed, or data.npz / train.json is missing or corrupt."""
    directory = Path(directory)
    field = load_robot_field(directory, robot)
    if field.all_pairs:
        raise InputError(f"{directory}: an all-pairs field; refinement and learning from "
                         f"repairs fine-tune a goal-conditioned field (trained without "
                         f"--all-pairs)")
    summary = _read_summary(directory / SUMMARY_FILE)
    config = dataclass_from_json(RobotDataConfig, summary.get("robot_config"),
                                 f"{directory / SUMMARY_FILE}: field 'robot_config'")
    dataset = _read_dataset(directory / DATA_FILE, field.dim)
    return RunFolder(directory, field, dataset, config, summary)


def save_run_folder(run: RunFolder, field: Field, dataset: Dataset, summary: dict[str, Any],
                    out: str | Path | None = None, metrics: dict | None = None,
                    figure: Callable[[Path], None] | None = None) -> Path:
    """Write ``field`` (model.pt, model.json with ``summary``), ``dataset`` (data.npz),
    ``summary`` (train.json) and, when given, metrics.json and field.png (``figure(path)``)
    into ``out`` (default: the run's folder; another folder also gets ``RUN_FILES``), staged
    first and moved in at the end. Returns the folder."""
    out = Path(out) if out is not None else run.directory
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out, prefix=".partial-") as tmp:
        staging = Path(tmp)
        field.save(staging, extra=summary, final=out)
        dataset.save(staging / DATA_FILE)
        write_json(staging / SUMMARY_FILE, summary)
        if metrics is not None:
            write_json(staging / "metrics.json", metrics)
        if figure is not None:
            figure(staging / "field.png")
        if out.resolve() != run.directory.resolve():
            for name in RUN_FILES:
                if (run.directory / name).is_file():
                    shutil.copy2(run.directory / name, staging / name)
        for item in staging.iterdir():
            item.replace(out / item.name)
    return out


def _read_summary(path: Path) -> dict[str, Any]:
    try:
        summary = json.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(f"{path}: file not found; is {path.parent} a folder written by "
                         f"'cspace-geodesic train ROBOT.toml'?") from None
    except (json.JSONDecodeError, UnicodeDecodeError, RecursionError, OSError) as exc:
        raise InputError(f"{path}: corrupted ({type(exc).__name__}: {exc})") from None
    if not isinstance(summary, dict):
        raise InputError(f"{path}: corrupted (expected a JSON object)")
    return summary


def _read_dataset(path: Path, dim: int) -> Dataset:
    try:
        data = Dataset.load(path)
    except FileNotFoundError:
        raise InputError(f"{path}: file not found; the run's labelled data are needed to "
                         f"fine-tune its field") from None
    except (KeyError, ValueError, OSError, EOFError, zipfile.BadZipFile) as exc:
        raise InputError(f"{path}: corrupted ({type(exc).__name__}: {exc})") from None
    if data.goals is not None:
        raise InputError(f"{path}: holds per-tuple goals (all-pairs data), expected the data "
                         f"of a goal-conditioned field")
    if data.points.shape[1] != dim:
        raise InputError(f"{path}: points have {data.points.shape[1]} coordinates, the field "
                         f"{dim}")
    arrays = (data.points, data.distance, data.gradient)
    if not all(np.issubdtype(a.dtype, np.floating) for a in arrays) or not (
            np.all(np.isfinite(data.points)) and np.all(np.isfinite(data.distance))):
        raise InputError(f"{path}: points and distance must be finite floats")
    partly = np.isnan(data.gradient).any(axis=1) & ~np.isnan(data.gradient).all(axis=1)
    if np.any(np.isinf(data.gradient)) or partly.any():
        raise InputError(f"{path}: each gradient must be finite, or all NaN (a distance-only "
                         f"label of the goal graph)")
    return data
