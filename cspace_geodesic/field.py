"""A trained field: the model plus its domain and goal; answers d and ∇d, saves and loads."""

from __future__ import annotations

import json
import platform
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from .atomic_io import write_atomic, write_json
from .config import TrainConfig, dataclass_from_mapping
from .domain import Domain
from .errors import InputError, as_points
from .model import GeodesicModel

WEIGHTS_FILE = "model.pt"
METADATA_FILE = "model.json"
FORMAT_VERSION = 1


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

    def __call__(self, x: np.ndarray, goal: np.ndarray | None = None,
                 batch: int = 65_536) -> tuple[np.ndarray, np.ndarray]:
        """Distance [N] and gradient [N, dim] at points x [N, dim] (float64 arrays)."""
        x = as_points(x, self.dim)
        y = self.goal if goal is None else as_points(goal, self.dim, "goal")[0]
        device = next(self.model.parameters()).device
        y_t = torch.tensor(y, dtype=torch.float32, device=device)
        dist, grad = np.empty(len(x)), np.empty_like(x)
        for s in range(0, len(x), batch):
            xs = torch.as_tensor(x[s:s + batch], dtype=torch.float32, device=device)
            d, g = self.model.distance_and_gradient(xs, y_t.expand_as(xs))
            dist[s:s + batch] = d.detach().cpu().double().numpy()
            grad[s:s + batch] = g.detach().cpu().double().numpy()
        return dist, grad

    def distance(self, x: np.ndarray) -> np.ndarray:
        """Distance to the goal at x [N, dim] -> [N]."""
        return self(x)[0]

    def gradient(self, x: np.ndarray) -> np.ndarray:
        """Gradient of the distance at x [N, dim] -> [N, dim]."""
        return self(x)[1]

    # --- persistence ---------------------------------------------------------------------
    def save(self, directory: str | Path, extra: dict[str, Any] | None = None) -> None:
        """Write ``model.pt`` (weights only) and ``model.json`` (metadata), each atomically."""
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        state = {k: v.detach().cpu() for k, v in self.model.state_dict().items()}
        write_atomic(directory / WEIGHTS_FILE, lambda tmp: torch.save(state, tmp))
        meta = {
            "format_version": FORMAT_VERSION,
            "domain": self.domain.to_metadata(),
            "goal": self.goal.tolist(),
            "bounds": self.domain.bounds.tolist(),
            "architecture": {"width": self.model.width, "layers": self.model.layers},
            "config": asdict(self.config),
            "versions": {"python": platform.python_version(), "torch": torch.__version__,
                         "numpy": np.__version__, "cspace_geodesic": _package_version()},
            **(extra or {}),
        }
        write_json(directory / METADATA_FILE, meta)

    @classmethod
    def load(cls, directory: str | Path, device: str = "cpu") -> Field:
        """Load a field written by ``save`` (weights with ``weights_only=True``)."""
        from .domain_loading import domain_from_metadata

        directory = Path(directory)
        if not directory.is_dir():
            raise InputError(f"{directory}: not a directory with a trained field")
        weights, meta_path = directory / WEIGHTS_FILE, directory / METADATA_FILE
        for needed in (weights, meta_path):
            if not needed.exists():
                raise InputError(f"{directory}: no {needed.name}; train a field there first "
                                 f"(cspace-geodesic train ... --out {directory})")
        try:
            meta = json.loads(meta_path.read_text())
            arch = meta["architecture"]
            config = dataclass_from_mapping(TrainConfig, meta["config"], str(meta_path))
            domain = domain_from_metadata(meta["domain"])
            goal = np.asarray(meta["goal"], dtype=np.float64)
        except (json.JSONDecodeError, KeyError, TypeError) as exc:
            raise InputError(f"{meta_path}: corrupted metadata ({type(exc).__name__}: "
                             f"{exc})") from None
        model = GeodesicModel(domain.bounds, arch["width"], arch["layers"])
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
