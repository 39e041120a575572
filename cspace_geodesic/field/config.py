"""Training configuration: a frozen dataclass, loaded from TOML, overridden field by field."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.core.toml_fields import dataclass_from_mapping, read_toml
from cspace_geodesic.field.methods import METHODS, field_method
from cspace_geodesic.field.model import GeodesicModel


@dataclass(frozen=True)
class TrainConfig:
    """How one field is trained (the paper's defaults)."""

    min_iterations: int = 1000
    """Never stop before this many iterations."""
    max_iterations: int = 10_000
    """Stop here even if the loss has not converged."""
    window: int = 100
    """Convergence window: compare the mean loss of the last two windows."""
    tolerance: float = 1e-4
    """Converged when the two window means differ by less than this."""
    learning_rate: float = 1e-3
    """Adam learning rate."""
    convergence: str = "fit"
    """The stopping rule (training/convergence.py): 'fit' (settled in every loss term *and*
    the data tuples fit to ``fit_tolerance`` plus their noise level; a settled, unfit field
    has its data weight raised and trains on; a collapsed fit brings back the best weights)
    or 'paper' (the paper's:
    the total loss settled; the reproduction tables use it)."""
    fit_tolerance: float = 0.02
    """'fit' rule: the data is fit when the mean relative residual |d − d_label| / d_label
    of its tuples is at most this plus the labels' noise level."""
    escape_factor: float = 4.0
    """'fit' rule: each settled, unfit plateau multiplies the data term's weight by this."""
    weight_bellman: float = 0.0
    """Weight of the Bellman-consistency loss over certified local steps
    (training/bellman.py); 0: off (the paper's losses only)."""
    bellman_step: float = 0.02
    """Bellman: the step length ρ as a fraction of the diagonal of the domain's bounds."""
    bellman_reach: float = 0.0
    """Bellman: 0 for steps of length ρ in random directions; > 0 for steps toward random
    other anchors of the pool, capped at this fraction of the bounds' diagonal."""
    bellman_directions: int = 16
    """Bellman: candidate steps per anchor (one toward the goal, the rest random)."""
    batch_bellman: int = 256
    """Bellman: anchors per iteration, drawn from the step pool."""
    bellman_pool: int = 4096
    """Bellman: anchors in the step pool (their steps are certified once per refresh)."""
    bellman_refresh: int = 1000
    """Bellman: draw a new step pool every this many iterations."""
    batch_interior: int = 256
    """Interior points per iteration (Eikonal loss)."""
    batch_boundary: int = 256
    """Boundary points per iteration (Soner loss)."""
    batch_data: int = 256
    """Data tuples per iteration; the whole dataset when it is smaller."""
    weight_eikonal: float = 1.0
    """Weight of the Eikonal loss."""
    weight_soner: float = 1.0
    """Weight of the Soner boundary loss."""
    weight_data: float = 1.0
    """Weight of the data loss."""
    use_physics: bool = True
    """Eikonal and Soner losses on; the paper's infinite-data mode turns them off."""
    curriculum_iterations: int = 0
    """Grow the physics region outward from the goal over this many steps (0: off)."""
    curriculum_metric: str = "graph"
    """How the growing region measures distance to the goal: 'graph' or 'euclidean'."""
    adaptive_fraction: float = 0.0
    """Share of interior points drawn where the Eikonal residual is high (RAR-D; 0: off)."""
    data_placement: str = "uniform"
    """Where data points go: 'uniform' in the domain, or 'farthest' (graph-geodesic
    farthest-point placement from the goal)."""
    method: str = "soner"
    """How the boundary is encoded, a name in field/methods.py's METHODS: 'soner' (the Soner
    condition, the paper's field), 'additive' (the same with d = r + (1 − exp(−r/ℓ))τ,
    field/additive_model.py) or 'speed' (the NTField speed-model baseline: ‖∇T‖ = 1/S*,
    no Soner term)."""
    speed_s_const: float = 1.0
    """Speed model: s_const of S* = s_const / d_max · clip(obstacle distance, d_min, d_max)."""
    speed_d_min: float = 0.1
    """Speed model: obstacle distance below which the speed stops falling."""
    speed_d_max: float = 0.2
    """Speed model: obstacle distance beyond which the speed is s_const."""
    width: int = 128
    """Hidden units per ResMLP layer."""
    layers: int = 5
    """Hidden ResMLP layers."""
    fourier_features: int = 0
    """Random Fourier features of each input point (field/model.py ``FourierEncoding``), for
    domains whose distance changes fast across thin walls; 0: the paper's network on the
    bound-normalised coordinates."""
    fourier_scale: float = 2.0
    """Spread σ of the Fourier features' frequencies, in cycles per unit of the normalised
    coordinates (the domain spans 2)."""
    divergence_factor: float = 100.0
    """A loss above this factor times the recent mean counts as divergence."""
    max_rollbacks: int = 10
    """Give up after this many divergence rollbacks."""
    checkpoint_every: int = 500
    """Save the training state every this many iterations when a checkpoint folder is given
    (the CLI's OUT/checkpoint); 0: never."""
    seed: int = 0
    """Seed of every random draw (data, batches, initial weights)."""
    device: str = "cpu"
    """Torch device for training, e.g. 'cpu' or 'cuda'."""
    training_step: str = "closed_form"
    """How a step gets ∇d and its weight gradients (field/closed_form.py): 'closed_form' (the
    input gradient written out, one batch, first-order backward), 'compiled' (the same under
    torch.compile) or 'autograd' (double backward per loss term, the baseline); a method
    without a closed form (``FieldMethod.from_tau``) implements 'autograd' only."""
    select_every: int = 0
    """Descent selection (training/descent_selection.py): every this many iterations and at the
    end, score the model by the raw success of descents from ``select_starts`` fixed random
    validation starts, and keep the best-scoring state instead of the last; 0: off (the last
    state is the field)."""
    select_starts: int = 50
    """Descent selection: validation starts (their own random stream of ``seed``)."""
    select_patience: int = 0
    """Descent selection: stop training after this many checks in a row without a new best
    (the best state is kept); 0: train to the stopping rule or the cap. Like
    ``select_starts``, read only while ``select_every`` > 0."""
    cost_c_max: float = 0.0
    """Clearance-aware cost (data/clearance_cost.py), for the Soner methods: with c_max > 0 (m)
    the Eikonal term is ‖∇T‖ = 1/S, S = clip(clearance / c_max, cost_s_min, 1) at each
    interior point; 0: the paper's ‖∇d‖ = 1."""
    cost_s_min: float = 0.2
    """Clearance-aware cost: the speed at contact (read only while ``cost_c_max`` > 0)."""
    all_pairs: bool = False
    """Learn d(x, y) for every pair: y drawn per point from the free samples, each data tuple
    carrying its own goal (False: goal-conditioned, y = the goal)."""

    def new_model(self, bounds: np.ndarray, width: int | None = None,
                  layers: int | None = None) -> GeodesicModel:
        """A fresh model of this configuration's method and network (its Fourier features;
        its width and layers unless given, as a checkpoint's metadata gives them); bounds
        [2, dim]. Weights and frequencies come from torch's generator as it stands
        (training/trainer.py ``seeded_model`` seeds it)."""
        return field_method(self.method).model_class(
            bounds, self.width if width is None else width,
            self.layers if layers is None else layers, self.fourier_features,
            self.fourier_scale)

    def __post_init__(self) -> None:
        positive = ("min_iterations", "max_iterations", "window", "batch_interior",
                    "batch_boundary", "batch_data", "width", "layers", "bellman_directions",
                    "batch_bellman", "bellman_pool", "bellman_refresh", "select_starts")
        for name in positive:
            if getattr(self, name) < 1:
                raise InputError(f"config field {name!r} must be >= 1, got {getattr(self, name)}")
        for name in ("tolerance", "learning_rate", "divergence_factor", "bellman_step",
                     "fourier_scale"):
            if not getattr(self, name) > 0:
                raise InputError(f"config field {name!r} must be > 0, got {getattr(self, name)}")
        for name in ("checkpoint_every", "curriculum_iterations", "fit_tolerance",
                     "fourier_features", "select_every", "select_patience"):
            if not getattr(self, name) >= 0:  # NaN fails too
                raise InputError(f"config field {name!r} must be >= 0, got {getattr(self, name)}")
        if self.convergence not in ("fit", "paper"):
            raise InputError(f"config field 'convergence' must be 'fit' or 'paper', got "
                             f"{self.convergence!r}")
        if not self.escape_factor > 1:
            raise InputError(f"config field 'escape_factor' must be > 1, got "
                             f"{self.escape_factor}")
        if self.curriculum_metric not in ("graph", "euclidean"):
            raise InputError(f"config field 'curriculum_metric' must be 'graph' or "
                             f"'euclidean', got {self.curriculum_metric!r}")
        if self.data_placement not in ("uniform", "farthest"):
            raise InputError(f"config field 'data_placement' must be 'uniform' or 'farthest', "
                             f"got {self.data_placement!r}")
        if self.method not in METHODS:
            raise InputError(f"config field 'method' must be one of {sorted(METHODS)}, got "
                             f"{self.method!r}")
        steps = METHODS[self.method].training_steps
        if self.training_step not in steps:
            raise InputError(f"config field 'training_step' must be one of {list(steps)} for "
                             f"method {self.method!r}, got {self.training_step!r}")
        if not (self.speed_s_const > 0 and 0 < self.speed_d_min < self.speed_d_max):
            raise InputError(f"config fields speed_s_const > 0 and 0 < speed_d_min < "
                             f"speed_d_max expected, got {self.speed_s_const}, "
                             f"{self.speed_d_min}, {self.speed_d_max}")
        if not (np.isfinite(self.cost_c_max) and self.cost_c_max >= 0
                and 0 < self.cost_s_min < 1):
            raise InputError(f"config fields cost_c_max >= 0 (m) and 0 < cost_s_min < 1 "
                             f"expected, got {self.cost_c_max}, {self.cost_s_min}")
        if self.cost_c_max > 0 and METHODS[self.method].uses_speed:
            raise InputError(f"config field 'cost_c_max' is for the Soner methods; method "
                             f"{self.method!r} has its own speed")
        if not 0.0 <= self.adaptive_fraction <= 1.0:
            raise InputError(f"config field 'adaptive_fraction' must be in [0, 1], got "
                             f"{self.adaptive_fraction}")
        for name in ("weight_eikonal", "weight_soner", "weight_data", "weight_bellman",
                     "bellman_reach"):
            if getattr(self, name) < 0:
                raise InputError(f"config field {name!r} must be >= 0, got {getattr(self, name)}")
        if self.all_pairs and (self.curriculum_iterations or self.adaptive_fraction):
            raise InputError("config field 'all_pairs' cannot be combined with "
                             "'curriculum_iterations' or 'adaptive_fraction' (both grow from "
                             "one goal)")
        if self.all_pairs and self.weight_bellman:
            raise InputError("config field 'weight_bellman' cannot be combined with "
                             "'all_pairs' (the Bellman targets are toward one goal)")
        if self.max_iterations < self.min_iterations:
            raise InputError(f"config: max_iterations ({self.max_iterations}) is below "
                             f"min_iterations ({self.min_iterations})")

    def replace(self, **changes: Any) -> TrainConfig:
        """A copy with the given fields changed (validated like the original)."""
        return dataclasses.replace(self, **changes)


def load_train_config(path: str | Path) -> TrainConfig:
    """Read a TrainConfig from a TOML file (a ``[train]`` table, or top-level fields)."""
    path = Path(path)
    raw = read_toml(path)
    table = raw.get("train", raw)
    if not isinstance(table, dict):
        raise InputError(f"{path}: [train] must be a table")
    return dataclass_from_mapping(TrainConfig, table, str(path))


COST_FIELDS = ("cost_c_max", "cost_s_min")
"""TrainConfig fields that only the clearance-aware cost reads."""


def run_defining(config: dict) -> dict:
    """A TrainConfig's ``asdict`` without the fields of options that are off and were added
    after records were keyed by it (the clearance-aware cost's), so those keys stay valid."""
    if config.get("cost_c_max", 0.0) == 0.0:
        config = {k: v for k, v in config.items() if k not in COST_FIELDS}
    return config
