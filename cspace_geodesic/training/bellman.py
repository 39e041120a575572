"""Bellman consistency over certified local steps: the loss that carries obstacles inward.

Point losses (Eikonal in the interior, Soner at boundary samples) are satisfied by fields
that ignore an obstacle away from its boundary samples. Bellman's principle of optimality
is not: the geodesic distance obeys d(x) = min over free steps x → x′ of ‖x − x′‖ + d(x′),
so a point whose straight way to the goal is blocked must be as far as its best *free*
neighbour plus the step. ``StepPool`` precomputes, for anchor points x drawn from the domain,
K candidate steps x′ of length ρ (random directions and the direction to the goal) and which
segments x → x′ the domain certifies free (``Domain.segment_valid``: exact on polygons, the
collision checker on robots), and whether the straight segment x → goal is free. Each
iteration ``bellman_loss`` regresses d(x) toward the target

    t(x) = ‖x − g‖                                   where x → g is free,
    t(x) = min_{free k} ‖x − x′_k‖ + d̄(x′_k, g)      elsewhere,

with d̄ the current field, detached (a semi-gradient temporal-difference step). Anchors with
no free step are dropped. The pool is drawn from a generator of its own (seed, refresh
index), so a resumed run rebuilds the same pool, and runs without the term are unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from cspace_geodesic.domains.base import Domain


@dataclass(frozen=True)
class StepSet:
    """Anchors and their candidate steps, float32 tensors on the training device."""

    anchors: torch.Tensor
    """x [P, dim]."""
    steps: torch.Tensor
    """x′ [P, K, dim]."""
    free: torch.Tensor
    """Whether each segment x → x′ is certified free, bool [P, K]."""
    visible: torch.Tensor
    """Whether the straight segment x → goal is free, bool [P]."""

    def __len__(self) -> int:
        return len(self.anchors)

    def take(self, index: torch.Tensor) -> StepSet:
        """The anchors ``index`` [n] and their steps."""
        return StepSet(self.anchors[index], self.steps[index], self.free[index],
                       self.visible[index])


def step_length(domain: Domain, fraction: float) -> float:
    """ρ: ``fraction`` of the diagonal of the domain's bounds."""
    return float(fraction * np.linalg.norm(domain.bounds[1] - domain.bounds[0]))


def candidate_steps(anchors: np.ndarray, goal: np.ndarray, rho: float, k: int,
                    rng: np.random.Generator, reach: float | None = None) -> np.ndarray:
    """K candidate ends x′ per anchor, [P, K, dim]: the first toward the goal (the goal itself
    when it is nearer than ρ), the others in uniformly random directions, all at length ρ.
    With ``reach``, the others aim at random other anchors instead, at their distance
    capped at ``reach`` (long steps across free space)."""
    p, dim = anchors.shape
    if reach is not None:
        others = anchors[rng.integers(p, size=(p, k))] - anchors[:, None, :]
        span = np.linalg.norm(others, axis=2, keepdims=True)
        others *= np.minimum(1.0, reach / np.maximum(span, 1e-12))
        first = candidate_steps(anchors, goal, rho, 1, rng)
        return np.concatenate([first, anchors[:, None, :] + others[:, 1:]], axis=1)
    directions = rng.normal(size=(p, k, dim))
    to_goal = goal[None, :] - anchors
    distance = np.linalg.norm(to_goal, axis=1)
    directions[:, 0] = to_goal
    directions /= np.maximum(np.linalg.norm(directions, axis=2, keepdims=True), 1e-12)
    length = np.full((p, k), rho)
    length[:, 0] = np.minimum(rho, distance)
    return anchors[:, None, :] + length[..., None] * directions


class StepPool:
    """The anchors and certified steps the Bellman term trains on; rebuilt every ``refresh``
    iterations from a generator of its own (so rebuilding after a resume gives the same)."""

    def __init__(self, domain: Domain, goal: np.ndarray, size: int, directions: int,
                 fraction: float, refresh: int, seed: int, device: torch.device,
                 reach: float = 0.0) -> None:
        """goal: [dim]; ``fraction``: ρ, ``reach``: the longest step toward another anchor
        (0: none, steps of length ρ), both as fractions of the bounds' diagonal."""
        self.domain, self.goal = domain, np.asarray(goal, dtype=np.float64)
        self.size, self.directions, self.refresh, self.seed = size, directions, refresh, seed
        self.rho = step_length(domain, fraction)
        self.reach = step_length(domain, reach) if reach > 0 else None
        self.device = device
        self.index: int | None = None
        self.current: StepSet | None = None

    def at(self, iteration: int) -> StepSet:
        """The pool in use at ``iteration`` (built when its refresh index changes)."""
        index = iteration // self.refresh
        if index != self.index or self.current is None:
            self.current, self.index = self.build(index), index
        return self.current

    def build(self, index: int) -> StepSet:
        """The pool of refresh ``index``: anchors from ``Domain.sample_interior``."""
        rng = np.random.default_rng(np.random.SeedSequence([self.seed, 8, index]))
        anchors = self.domain.sample_interior(self.size, rng)
        steps = candidate_steps(anchors, self.goal, self.rho, self.directions, rng, self.reach)
        p, k, dim = steps.shape
        starts = np.repeat(anchors, k, axis=0)
        free = self.domain.segment_valid(starts, steps.reshape(p * k, dim)).reshape(p, k)
        visible = self.domain.segment_valid(anchors, np.broadcast_to(self.goal, anchors.shape))

        def tensor(a: np.ndarray) -> torch.Tensor:
            return torch.as_tensor(np.ascontiguousarray(a), device=self.device)

        return StepSet(tensor(anchors).float(), tensor(steps).float(), tensor(free),
                       tensor(visible))


def bellman_targets(model: torch.nn.Module, steps: StepSet, goal: torch.Tensor
                    ) -> tuple[torch.Tensor, torch.Tensor]:
    """t(x) [n] (module docstring) with d̄ the detached ``model``, and which anchors have one
    (a free step or a free segment to the goal), bool [n]. goal: [dim]."""
    n, k, dim = steps.steps.shape
    with torch.no_grad():
        ends = steps.steps.reshape(n * k, dim)
        ahead = model(ends, goal.expand(n * k, dim)).reshape(n, k)
        length = torch.linalg.vector_norm(steps.steps - steps.anchors[:, None, :], dim=2)
        cost = torch.where(steps.free, length + ahead, torch.full_like(ahead, float("inf")))
        target = cost.min(dim=1).values
        direct = torch.linalg.vector_norm(steps.anchors - goal, dim=1)
        target = torch.where(steps.visible, direct, target)
        valid = torch.isfinite(target)
    return torch.where(valid, target, torch.zeros_like(target)), valid


def bellman_loss(distance: torch.Tensor, target: torch.Tensor, valid: torch.Tensor
                 ) -> torch.Tensor:
    """mean (d(x) − t(x))² over the anchors that have a target; distance, target [n]."""
    if not bool(valid.any()):
        return distance.sum() * 0.0
    return ((distance - target)[valid] ** 2).mean()
