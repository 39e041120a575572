"""The registry of field methods (``TrainConfig.method``): one ``FieldMethod`` per name holds
everything that differs between them — the model class, the closed form of its factorisation
that the fast training steps need (or none: 'autograd' only), whether its batches carry the
speed target S*, and its physics loss terms. ``TrainConfig`` takes its choices from here and
field/closed_form.py dispatches a step through it; an unknown method, or a training step a
method does not implement, is an InputError naming the choices.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Protocol

import torch

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.field.additive_model import AdditiveModel, additive_from_tau
from cspace_geodesic.field.losses import TrainingBatch, eikonal_loss, soner_loss
from cspace_geodesic.field.model import GeodesicModel, soner_from_tau
from cspace_geodesic.field.speed_model import SpeedModel, speed_eikonal_loss, speed_from_tau

TRAINING_STEPS = ("closed_form", "compiled", "autograd")
"""Every implementation of a training step's d and ∇ₓd (field/closed_form.py)."""

FromTau = Callable[[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor],
                   tuple[torch.Tensor, torch.Tensor]]
"""(x [N, dim], y [N, dim], τ [N], ∇ₓτ [N, dim]) -> (d [N], ∇ₓd [N, dim])."""
Fields = Mapping[str, tuple[torch.Tensor, torch.Tensor]]
"""Batch part name -> (d [N_i], ∇ₓd [N_i, dim])."""


class LossWeights(Protocol):
    """The loss weights a method's terms read (``TrainConfig`` has them)."""

    weight_eikonal: float
    weight_soner: float


PhysicsTerms = Callable[[Fields, TrainingBatch, LossWeights], dict[str, torch.Tensor]]
"""(fields, batch, config) -> weighted physics loss terms by name ('eikonal', 'soner')."""


@dataclass(frozen=True)
class FieldMethod:
    """One way to learn the field: what the model, the training step and the losses do."""

    name: str
    """The ``TrainConfig.method`` value."""
    summary: str
    """One line for documentation and error messages."""
    model_class: type[GeodesicModel]
    """The network (constructor: bounds [2, dim], width, layers)."""
    from_tau: FromTau | None
    """The model's d and ∇ₓd from τ = ½(f([x̂, ŷ]) + f([ŷ, x̂])) and ∇ₓτ, which the
    'closed_form' and 'compiled' steps need; None: the method trains with 'autograd' only."""
    uses_speed: bool
    """Its batches carry S* at the interior and boundary points (``TrainingBatch.speed``)."""
    physics_terms: PhysicsTerms
    """Its Eikonal / boundary loss terms from the batch's d and ∇d (the data term is shared)."""

    @property
    def training_steps(self) -> tuple[str, ...]:
        """The ``TrainConfig.training_step`` values this method implements."""
        return TRAINING_STEPS if self.from_tau is not None else ("autograd",)

    def check_step(self, step: str) -> str:
        """``step`` if this method implements it, else an InputError naming the choices."""
        if step not in self.training_steps:
            raise InputError(f"training step {step!r}: field method {self.name!r} implements "
                             f"{list(self.training_steps)}")
        return step


def _soner_terms(fields: Fields, batch: TrainingBatch, config: LossWeights
                 ) -> dict[str, torch.Tensor]:
    """Eikonal ‖∇d‖ = 1 at the interior points (‖∇T‖ = 1/S where the batch carries the
    clearance-aware cost's speed S: ``TrainConfig.cost_c_max``), Soner ReLU(∇d · n) = 0 at the
    boundary ones."""
    terms = {}
    if "interior" in fields:
        grad = fields["interior"][1]
        terms["eikonal"] = config.weight_eikonal * (
            eikonal_loss(grad) if batch.speed is None
            else speed_eikonal_loss(grad, batch.speed[:len(grad)]))
    if "boundary" in fields:
        terms["soner"] = config.weight_soner * soner_loss(fields["boundary"][1], batch.normals)
    return terms


def _speed_terms(fields: Fields, batch: TrainingBatch, config: LossWeights
                 ) -> dict[str, torch.Tensor]:
    """‖∇T‖ = 1/S* at the interior and the boundary points together; no Soner term."""
    if "interior" not in fields:
        return {}
    grads = torch.cat([fields["interior"][1]]
                      + ([fields["boundary"][1]] if "boundary" in fields else []))
    return {"eikonal": config.weight_eikonal * speed_eikonal_loss(grads, batch.speed)}


METHODS: dict[str, FieldMethod] = {m.name: m for m in (
    FieldMethod("soner", "the Soner boundary condition (the paper's field)", GeodesicModel,
                soner_from_tau, uses_speed=False, physics_terms=_soner_terms),
    FieldMethod("additive", "the Soner boundary condition with the additive factorisation "
                "d = r + (1 − exp(−r/ℓ))τ (field/additive_model.py)", AdditiveModel,
                additive_from_tau, uses_speed=False, physics_terms=_soner_terms),
    FieldMethod("speed", "the NTField speed-model baseline: ‖∇T‖ = 1/S*, no Soner term",
                SpeedModel, speed_from_tau, uses_speed=True, physics_terms=_speed_terms),
)}
"""Method name -> everything that differs per method."""


def field_method(name: str) -> FieldMethod:
    """The registered method ``name``, or an InputError naming the choices."""
    try:
        return METHODS[name]
    except KeyError:
        raise InputError(f"unknown field method {name!r}; expected one of "
                         f"{sorted(METHODS)}") from None


def method_of(model: torch.nn.Module) -> FieldMethod:
    """The registered method whose model class ``model`` is (exactly), or an InputError."""
    for method in METHODS.values():
        if type(model) is method.model_class:
            return method
    raise InputError(f"model of type {type(model).__name__} is no registered field method; "
                     f"expected one of {[m.model_class.__name__ for m in METHODS.values()]}")
