"""A trained field: the model plus its domain and goal; answers d and ∇d, saves and loads."""

from __future__ import annotations

import json
import platform
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from cspace_geodesic.core.atomic_io import write_atomic, write_json
from cspace_geodesic.core.errors import InputError, as_points
from cspace_geodesic.core.toml_fields import dataclass_from_mapping
from cspace_geodesic.domains.base import Domain
from cspace_geodesic.domains.endpoints import check_endpoint
from cspace_geodesic.field.closed_form import (
    distance_and_gradient,
    frozen_goal_distance_and_gradient,
)
from cspace_geodesic.field.config import TrainConfig
from cspace_geodesic.field.fused_inference import fused_goal_evaluator
from cspace_geodesic.field.methods import method_of
from cspace_geodesic.field.model import GeodesicModel

WEIGHTS_FILE = "model.pt"
METADATA_FILE = "model.json"
FORMAT_VERSION = 1
FUSED_MAX_POINTS = 2
"""Float64 calls of at most this many points use the compiled kernel (``Field._answer``)."""


@dataclass
class Field:
    """Learned geodesic distance to ``goal`` in ``domain``."""

    model: GeodesicModel
    domain: Domain
    goal: np.ndarray
    """Shape [dim]."""
    config: TrainConfig

    @property
    def dim(self) -> int:
        return self.domain.dim

    @property
    def all_pairs(self) -> bool:
        """Trained for every pair d(x, y) (``goal`` is then only the default goal)."""
        return self.config.all_pairs

    def for_goal(self, goal: np.ndarray) -> Field:
        """This field as d(·, goal) for ``goal`` [dim]: an all-pairs field answers any goal; a
        goal-conditioned one only its own (else InputError)."""
        goal = as_points(goal, self.dim, "goal")[0]
        if not self.all_pairs and not np.allclose(goal, self.goal, atol=1e-6):
            raise InputError(f"goal {np.round(goal, 4).tolist()}: this field was trained for "
                             f"the goal {np.round(self.goal, 4).tolist()} only; train another "
                             f"field for this goal, or an all-pairs field (--all-pairs)")
        return replace(self, goal=goal)  # keeps a subclass's way of answering

    def __call__(self, x: np.ndarray, goal: np.ndarray | None = None, batch: int = 16_384,
                 float64: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Distance [N] and gradient [N, dim] at points x [N, dim] (float64 arrays).

        ∇d is the closed form of field/closed_form.py, with the goal folded into the first
        layer (``frozen_goal_distance_and_gradient``; autograd for a field method without a closed
        form). ``float64`` evaluates the float32 weights in float64 (closed form only): slower
        for large batches, but a point's answer then does not depend on the batch it comes in
        (float32 matrix products round differently for different batch sizes), which is what
        lets the batched planner repeat the sequential one. On the CPU, float64 answers of the
        paper's model come from the compiled path of field/fused_inference.py, without torch."""
        x = as_points(x, self.dim)
        y = self.goal if goal is None else as_points(goal, self.dim, "goal")[0]
        answer = self._answer(y, float64)
        if len(x) <= batch:  # one chunk (the descent's calls): no copies into preallocated arrays
            return answer(x)
        dist, grad = np.empty(len(x)), np.empty_like(x)
        for s in range(0, len(x), batch):
            dist[s:s + batch], grad[s:s + batch] = answer(x[s:s + batch])
        return dist, grad

    def evaluator(self, float64: bool = False) -> Callable[[np.ndarray], tuple[np.ndarray,
                                                                               np.ndarray]]:
        """``self(x, float64=float64)`` for the field's goal as a function of x [N, dim] (float64
        array, not checked), with the weights as they are now: for a caller's loop of many small
        calls, each of which would otherwise check its input and the weights' cache (a descent
        makes ~35 calls of one point a query). Do not change the weights while it is in use.
        A subclass that answers differently (its own ``__call__``) is asked through it."""
        if type(self).__call__ is not Field.__call__:
            return lambda x: self(x, float64=float64)
        return self._answer(self.goal, float64)

    def _answer(self, goal: np.ndarray, float64: bool
                ) -> Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]:
        """d [N] and ∇d [N, dim] (float64 arrays) to ``goal`` [dim] as a function of x [N, dim]
        (checked by the caller): in float64 on the CPU, calls of at most ``FUSED_MAX_POINTS``
        points (a descent's) go to the compiled kernel of field/fused_inference.py where it
        covers the model, larger ones to ``_torch_answer`` (its batched matrix products win
        there; experiments/speed/bench_inference.py). Both agree to float64 rounding."""
        fused = None
        if float64 and self.model.center.device.type == "cpu" and (
                method_of(self.model).from_tau is not None):
            fused = fused_goal_evaluator(self.model, goal)
        if fused is None:
            return self._torch_answer(goal, float64)
        batched: list[Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]] = []

        def answer(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            if len(x) <= FUSED_MAX_POINTS:
                return fused(x)
            if not batched:  # made on the first large call only
                batched.append(self._torch_answer(goal, float64))
            return batched[0](x)

        return answer

    def _torch_answer(self, goal: np.ndarray, float64: bool
                      ) -> Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]:
        """``_answer`` through torch: the goal-folded closed form, made once
        (``frozen_goal_distance_and_gradient``), or autograd for a method without one."""
        device = self.model.center.device
        closed = method_of(self.model).from_tau is not None
        dtype = torch.float64 if float64 and closed else torch.float32
        y = torch.as_tensor(np.asarray(goal, dtype=np.float64), dtype=dtype, device=device)
        if closed:
            evaluate = frozen_goal_distance_and_gradient(self.model, y, dtype)
        else:
            def evaluate(xt: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
                return distance_and_gradient(self.model, xt, y.expand_as(xt), "autograd")

        def answer(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            with torch.no_grad():
                d, g = evaluate(torch.as_tensor(x, dtype=dtype, device=device))
            return (d.detach().cpu().numpy().astype(np.float64, copy=False),
                    g.detach().cpu().numpy().astype(np.float64, copy=False))

        return answer

    def distance(self, x: np.ndarray) -> np.ndarray:
        """Distance to the goal at x [N, dim] -> [N]."""
        return self(x)[0]

    def gradient(self, x: np.ndarray) -> np.ndarray:
        """Gradient of the distance at x [N, dim] -> [N, dim]."""
        return self(x)[1]

    # --- persistence ---------------------------------------------------------------------
    def save(self, directory: str | Path, extra: dict[str, Any] | None = None,
             final: str | Path | None = None) -> None:
        """Write ``model.pt`` (weights only) and ``model.json`` (metadata), each atomically.
        ``final``: the folder ``directory`` is moved to afterwards (a staging folder), which the
        metadata's file references are relative to; default ``directory``."""
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        state = {k: v.detach().cpu() for k, v in self.model.state_dict().items()}
        write_atomic(directory / WEIGHTS_FILE, lambda tmp: torch.save(state, tmp))
        meta = {
            "format_version": FORMAT_VERSION,
            "domain": self.domain.to_metadata(Path(final or directory)),
            "goal": self.goal.tolist(),
            "all_pairs": self.all_pairs,
            "bounds": self.domain.bounds.tolist(),
            "architecture": {"width": self.model.width, "layers": self.model.layers},
            "config": asdict(self.config),
            "versions": {"python": platform.python_version(), "torch": torch.__version__,
                         "numpy": np.__version__, "cspace_geodesic": _package_version()},
            **(extra or {}),
        }
        write_json(directory / METADATA_FILE, meta)

    @staticmethod
    def load_metadata(directory: str | Path) -> dict[str, Any]:
        """The parsed ``model.json`` of a field folder; InputError when it is missing or not a
        JSON object."""
        directory = Path(directory)
        if not directory.is_dir():
            raise InputError(f"{directory}: not a directory with a trained field")
        meta_path = directory / METADATA_FILE
        if not meta_path.exists():
            raise InputError(f"{directory}: no {METADATA_FILE}; train a field there first "
                             f"(cspace-geodesic train ... --out {directory})")
        try:
            meta = json.loads(meta_path.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError, RecursionError) as exc:
            raise InputError(f"{meta_path}: corrupted metadata ({type(exc).__name__}: "
                             f"{exc})") from None
        if not isinstance(meta, dict):
            raise InputError(f"{meta_path}: corrupted metadata (expected a JSON object)")
        return meta

    @classmethod
    def load(cls, directory: str | Path, device: str = "cpu",
             domain: Domain | None = None) -> Field:
        """Load a field written by ``save`` (weights with ``weights_only=True``); ``domain``
        replaces the one rebuilt from the metadata (the caller checks that it is the same
        free space, e.g. by its ``domain_hash``)."""
        from cspace_geodesic.domains.loading import domain_from_metadata

        directory = Path(directory)
        weights, meta_path = directory / WEIGHTS_FILE, directory / METADATA_FILE
        if directory.is_dir() and not weights.exists():
            raise InputError(f"{directory}: no {weights.name}; train a field there first "
                             f"(cspace-geodesic train ... --out {directory})")
        meta = cls.load_metadata(directory)
        try:
            arch = meta["architecture"]
            width, layers = arch["width"], arch["layers"]
            if not all(isinstance(v, int) and not isinstance(v, bool) and 1 <= v <= 4096
                       for v in (width, layers)):
                raise TypeError(f"architecture width and layers must be integers in [1, 4096], "
                                f"got {width!r}, {layers!r}")
            config = dataclass_from_mapping(TrainConfig, meta["config"], str(meta_path))
            if domain is None:
                domain = domain_from_metadata(meta["domain"], directory)
            goal = check_endpoint(domain, meta["goal"], "field 'goal'")
        except InputError as exc:
            if str(meta_path) in str(exc):
                raise
            raise InputError(f"{meta_path}: {exc}") from None
        except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError, ValueError,
                OverflowError, RecursionError) as exc:
            raise InputError(f"{meta_path}: corrupted metadata ({type(exc).__name__}: "
                             f"{exc})") from None
        model = config.new_model(domain.bounds, width, layers)
        try:
            state = torch.load(weights, map_location="cpu", weights_only=True)
            model.load_state_dict(state)
        except Exception as exc:  # torch raises many types for truncated or foreign files
            raise InputError(f"{weights}: corrupted or incompatible checkpoint "
                             f"({type(exc).__name__}: {str(exc)[:200]})") from None
        model.to(device).eval()
        return cls(model=model, domain=domain, goal=goal, config=config.replace(device=device))


def _package_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("cspace-geodesic")
    except PackageNotFoundError:
        return "unknown"
