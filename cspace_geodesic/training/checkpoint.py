"""Training checkpoints: everything the loop needs to continue exactly where it stopped.

A checkpoint folder holds ``checkpoint.json`` (JSON: iteration, counters, the numpy Generator
state, what the run was — configuration, goal, domain and data digests — and the name and
SHA-256 of its state file) and ``state-ITER.pt`` (tensors only, ``torch.save``; read back with
``torch.load(weights_only=True)``): model and optimizer, the rollback state, the loss
histories, the torch RNG and the adaptive-sampling pool. The state file is written first, then
the JSON, each atomically, so the JSON always names a complete state file; a run killed at any
instant resumes from the last JSON. Resuming under a different run definition is refused with
the field that differs.
"""

from __future__ import annotations

import hashlib
import json
import logging
from contextlib import suppress
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from cspace_geodesic.core.atomic_io import file_lock, write_atomic, write_json
from cspace_geodesic.core.errors import InputError
from cspace_geodesic.data.sources import DataSource, FixedData
from cspace_geodesic.domains.base import Domain
from cspace_geodesic.field.config import TrainConfig, run_defining
from cspace_geodesic.training.adaptive_sampling import ResidualResampler

log = logging.getLogger(__name__)

CHECKPOINT_FILE = "checkpoint.json"
FORMAT = 2
_NOT_RUN_DEFINING = ("checkpoint_every", "device")
"""Config fields that may change between a run and its resumption."""


@dataclass
class LoopState:
    """The trainer's bookkeeping between iterations."""

    iteration: int
    rollbacks: int
    losses: list[float]
    """The convergence rule's loss history."""
    terms: dict[str, list[float]]
    """Per-term loss logs."""
    good_state: tuple[dict, dict]
    """(model, optimizer) state dicts to roll back to on divergence."""
    seconds: float
    """Training time spent before this checkpoint (all sessions)."""
    paper_stop: int | None = None
    """Where the paper's stopping rule first held (None: not yet)."""
    escapes: list[int] = field(default_factory=list)
    """Iterations of the 'fit' rule's plateau escapes."""
    restores: list[int] = field(default_factory=list)
    """Iterations at which the 'fit' rule brought back the best-fitting weights."""
    best_fit: float = float("inf")
    """The best mean relative data residual measured so far."""
    best_state: tuple[dict, dict] | None = None
    """(model, optimizer) state dicts of that best fit."""
    progress: tuple[float, int] = (float("inf"), 0)
    """The 'fit' rule's last progress of the data fit: (fit, iteration)."""
    selection_scores: list[tuple[int, float]] = field(default_factory=list)
    """The descent selection's checks (training/descent_selection.py): (iteration, score)."""
    selection_best: tuple[float, int] = (-1.0, -1)
    """Its best (score, iteration)."""
    selection_state: dict | None = None
    """The model state dict of that best check."""


def run_identity(domain: Domain, goal: np.ndarray, data: DataSource,
                 config: TrainConfig) -> dict[str, Any]:
    """What defines a run (JSON): a checkpoint resumes only the same run."""
    from cspace_geodesic.domains.hashing import domain_hash
    from cspace_geodesic.samples.banked_domain import BankedDomain

    banked = isinstance(domain, BankedDomain)  # the robot's domain and its bank
    inner, bank = (domain.inner, domain.bank) if banked else (domain, None)
    cfg = {k: v for k, v in run_defining(asdict(config)).items() if k not in _NOT_RUN_DEFINING}
    if not cfg["all_pairs"]:  # goal runs keep the identity they had before all-pairs mode
        del cfg["all_pairs"]
    return {"config": cfg, "goal": [float(v) for v in np.asarray(goal).ravel()],
            "domain": domain_hash(inner),
            "bank": Path(bank.path).name if bank is not None else None,
            "data": _data_digest(data)}


def _data_digest(data: DataSource) -> str:
    """A fixed dataset by its content; any other source (fresh samples) by its type."""
    if not isinstance(data, FixedData):
        return type(data).__name__
    dataset = data.data
    h = hashlib.sha256()
    goals = dataset.goals
    for arr in (dataset.points, dataset.distance, dataset.gradient,
                *(() if goals is None else (goals,))):
        h.update(np.ascontiguousarray(arr, dtype=np.float64).tobytes())
    return f"{type(data).__name__}:{h.hexdigest()[:20]}"


class Checkpointer:
    """Saves and restores one run's training state in ``directory``."""

    def __init__(self, directory: str | Path, identity: dict[str, Any]) -> None:
        self.directory = Path(directory)
        self.identity = json.loads(json.dumps(identity))  # as it reads back from JSON
        self.file = self.directory / CHECKPOINT_FILE

    def save(self, state: LoopState, model: torch.nn.Module, optimizer: torch.optim.Optimizer,
             rng: np.random.Generator, resampler: ResidualResampler | None = None) -> Path:
        """Write the state of iteration ``state.iteration``; returns the JSON file."""
        tensors: dict[str, Any] = {
            "model": _cpu(model.state_dict()), "optimizer": _cpu(optimizer.state_dict()),
            "good_model": _cpu(state.good_state[0]), "good_optimizer": _cpu(state.good_state[1]),
            "losses": torch.tensor(state.losses, dtype=torch.float64),
            "terms": {k: torch.tensor(v, dtype=torch.float64) for k, v in state.terms.items()},
            "torch_rng": torch.get_rng_state(),
        }
        if state.selection_state is not None:
            tensors["selection_model"] = _cpu(state.selection_state)
        if state.best_state is not None:
            tensors["best_model"] = _cpu(state.best_state[0])
            tensors["best_optimizer"] = _cpu(state.best_state[1])
        if resampler is not None and resampler._pool is not None:
            tensors["resampler_pool"] = torch.from_numpy(
                np.asarray(resampler._pool, dtype=np.float64))
            tensors["resampler_prob"] = torch.from_numpy(
                np.asarray(resampler._prob, dtype=np.float64))
        name = f"state-{state.iteration:07d}.pt"
        with file_lock(self.file):
            self._remove_stale_temporaries()
            write_atomic(self.directory / name, lambda tmp: torch.save(tensors, tmp))
            meta = {"format": FORMAT, "iteration": state.iteration,
                    "rollbacks": state.rollbacks, "seconds": state.seconds,
                    "paper_stop": state.paper_stop, "escapes": state.escapes,
                    "restores": state.restores,
                    "best_fit": None if state.best_state is None else state.best_fit,
                    "progress": [None if not np.isfinite(state.progress[0]) else
                                 state.progress[0], state.progress[1]],
                    "selection": {"scores": [list(c) for c in state.selection_scores],
                                  "best": list(state.selection_best)},
                    "state_file": name, "sha256": _sha256(self.directory / name),
                    "rng": rng.bit_generator.state, "run": self.identity}
            write_json(self.file, meta)
            for old in self.directory.glob("state-*.pt"):
                if old.name != name:
                    old.unlink(missing_ok=True)
        return self.file

    def load(self, model: torch.nn.Module, optimizer: torch.optim.Optimizer,
             rng: np.random.Generator,
             resampler: ResidualResampler | None = None) -> LoopState | None:
        """Restore the last checkpoint into ``model``, ``optimizer``, ``rng`` and
        ``resampler``; None when there is none. InputError when it is corrupt or belongs to
        another run."""
        if not self.file.exists():
            return None
        meta = self._read_meta()
        self._check_identity(meta["run"])
        state_path = self.directory / meta["state_file"]
        if not state_path.is_file():
            raise InputError(f"{self.file}: field 'state_file': {state_path} is missing")
        if _sha256(state_path) != meta["sha256"]:
            raise InputError(f"{state_path}: does not match the sha256 in {self.file} "
                             f"(corrupted or replaced)")
        try:
            t = torch.load(state_path, map_location="cpu", weights_only=True)
            model.load_state_dict(t["model"])
            optimizer.load_state_dict(t["optimizer"])
            rng.bit_generator.state = meta["rng"]
            torch.set_rng_state(t["torch_rng"])
            if resampler is not None and "resampler_pool" in t:
                resampler._pool = t["resampler_pool"].numpy().copy()
                resampler._prob = t["resampler_prob"].numpy().copy()
            state = LoopState(
                iteration=int(meta["iteration"]), rollbacks=int(meta["rollbacks"]),
                losses=t["losses"].tolist(), terms={k: v.tolist() for k, v in t["terms"].items()},
                good_state=(t["good_model"], t["good_optimizer"]), seconds=float(meta["seconds"]),
                paper_stop=meta["paper_stop"], escapes=[int(e) for e in meta["escapes"]],
                restores=[int(r) for r in meta["restores"]],
                best_fit=float("inf") if meta["best_fit"] is None else float(meta["best_fit"]),
                best_state=((t["best_model"], t["best_optimizer"]) if "best_model" in t
                            else None),
                progress=(float("inf") if meta["progress"][0] is None
                          else float(meta["progress"][0]), int(meta["progress"][1])),
                selection_scores=[(int(i), float(v)) for i, v in
                                  meta.get("selection", {}).get("scores", [])],
                selection_best=tuple(meta.get("selection", {}).get("best", (-1.0, -1))),
                selection_state=t.get("selection_model"))
        except Exception as exc:  # torch and numpy raise many types for foreign content
            raise InputError(f"{state_path}: corrupted or incompatible checkpoint "
                             f"({type(exc).__name__}: {str(exc)[:200]})") from None
        if len(state.losses) != state.iteration:
            raise InputError(f"{state_path}: {len(state.losses)} losses for iteration "
                             f"{state.iteration} (corrupted)")
        log.info("resumed from %s at iteration %d", self.file, state.iteration)
        return state

    def _read_meta(self) -> dict[str, Any]:
        try:
            meta = json.loads(self.file.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError, OSError) as exc:
            raise InputError(f"{self.file}: not a readable checkpoint ({exc})") from None
        if not isinstance(meta, dict):
            raise InputError(f"{self.file}: expected a JSON object")
        if meta.get("format") != FORMAT:
            raise InputError(f"{self.file}: field 'format' is {meta.get('format')!r}; this "
                             f"version reads format {FORMAT}")
        kinds = {"iteration": int, "rollbacks": int, "seconds": float, "state_file": str,
                 "sha256": str, "rng": dict, "run": dict, "escapes": list, "restores": list,
                 "progress": list}
        for key, kind in kinds.items():
            value = meta.get(key)
            if not isinstance(value, kind) and not (kind is float and isinstance(value, int)):
                raise InputError(f"{self.file}: field {key!r} must be {kind.__name__}, got "
                                 f"{value!r}")
        if meta.get("paper_stop") is not None and not isinstance(meta["paper_stop"], int):
            raise InputError(f"{self.file}: field 'paper_stop' must be int or null, got "
                             f"{meta['paper_stop']!r}")
        if Path(meta["state_file"]).name != meta["state_file"]:
            raise InputError(f"{self.file}: field 'state_file' must be a file name in the "
                             f"checkpoint folder, got {meta['state_file']!r}")
        return meta

    def _check_identity(self, stored: dict[str, Any]) -> None:
        for key in sorted(set(stored) | set(self.identity)):
            a, b = stored.get(key), self.identity.get(key)
            if key == "config" and isinstance(a, dict) and isinstance(b, dict):
                for name in sorted(set(a) | set(b)):
                    if a.get(name) != b.get(name):
                        raise InputError(
                            f"{self.file}: written for another run: config field {name!r} was "
                            f"{a.get(name)!r}, now {b.get(name)!r}; resume with the same "
                            f"settings, or start afresh in another folder")
            elif a != b:
                raise InputError(f"{self.file}: written for another run: field {key!r} was "
                                 f"{a!r}, now {b!r}; resume with the same inputs, or start "
                                 f"afresh in another folder")

    def _remove_stale_temporaries(self) -> None:
        """Temporary files of writers killed mid-write (we hold the lock: none is live)."""
        for pattern in (".state-*.tmp", f".{CHECKPOINT_FILE}.*.tmp"):
            for tmp in self.directory.glob(pattern):
                tmp.unlink(missing_ok=True)

    def remove(self) -> None:
        """Delete the checkpoint (after the run's outputs are safely written)."""
        with file_lock(self.file):
            self.file.unlink(missing_ok=True)
            for old in self.directory.glob("state-*.pt"):
                old.unlink(missing_ok=True)
        with suppress(OSError):  # the folder goes too when nothing else is in it
            self.directory.rmdir()


def _cpu(obj: Any) -> Any:
    """A copy of a (nested) state dict with every tensor on the CPU."""
    if isinstance(obj, torch.Tensor):
        return obj.detach().cpu().clone()
    if isinstance(obj, dict):
        return {k: _cpu(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return type(obj)(_cpu(v) for v in obj)
    return obj


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()
