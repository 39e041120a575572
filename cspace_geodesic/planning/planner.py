"""Plan by gradient descent on a learned field, certify every segment, repair with OMPL if asked.

Raw descent: from the start, step along −∇d/‖∇d‖ by h = clip(step_fraction · d(q), min_step,
step) rad (so steps shrink near the goal) until within ``goal_tolerance`` of the goal, then join
the goal with a straight segment. It stops at ``max_steps`` or when d has not decreased for
``stall_steps`` steps (a local minimum). Every segment is then checked by the Domain at its
resolution; the path is cut at the first invalid one (a collision). Hybrid: when descent fails,
OMPL plans from the last certified configuration to the goal; ``PlanResult.repaired`` says so.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.domains.certification import certify_segments
from cspace_geodesic.field.field import Field
from cspace_geodesic.reference.ompl import OmplConfig, OmplPlanner, path_length


class Failure(StrEnum):
    """Why a plan failed."""

    LOCAL_MINIMUM = "local_minimum"
    """d stopped decreasing away from the goal."""
    COLLISION = "collision"
    """A descent segment left the free space or could not be certified free (the path is cut
    at the last certified configuration)."""
    STEP_LIMIT = "step_limit"
    """``max_steps`` reached before the goal."""
    REPAIR_FAILED = "repair_failed"
    """Hybrid only: OMPL found no exact path from the last certified configuration."""


@dataclass(frozen=True)
class DescentConfig:
    """Gradient-descent planning and its OMPL repair."""

    step: float = 0.05
    """Largest step (rad)."""
    min_step: float = 0.005
    """Smallest step (rad)."""
    step_fraction: float = 0.5
    """Step = this fraction of the learned distance, clipped to [min_step, step]."""
    goal_tolerance: float = 0.05
    """Within this Euclidean distance (rad) of the goal, connect straight to it."""
    max_steps: int = 2000
    """Give up after this many steps."""
    stall_steps: int = 30
    """A local minimum: d has not set a new low for this many steps."""
    repair_planner: str = "RRTConnect"
    """OMPL planner of the hybrid repair."""
    repair_budget: float = 2.0
    """OMPL time budget of the repair (s)."""
    repair_simplify: float = 0.2
    """Simplification time of the repaired part (s)."""
    seed: int = 0
    """Seed of the repair's OMPL random numbers (attempt k uses seed + k)."""
    repair_attempts: int = 3
    """OMPL repairs tried in turn while the found path fails the certification."""
    certify_subdivision: int = 4
    """Reported paths are certified at the Domain's resolution divided by this
    (domains/certification.py); 1 certifies at the Domain's own resolution."""
    certify_proof: bool = True
    """Robot paths must also be proven free by clearance and a motion bound
    (robot/segment_proof.py), which no contact between check points escapes."""

    def __post_init__(self) -> None:
        for name in ("step", "min_step", "step_fraction", "goal_tolerance", "repair_budget"):
            if not getattr(self, name) > 0:
                raise InputError(f"planner field {name!r} must be > 0, got {getattr(self, name)}")
        if self.min_step > self.step:
            raise InputError(f"planner: min_step {self.min_step} is above step {self.step}")
        for name in ("max_steps", "stall_steps", "certify_subdivision", "repair_attempts"):
            if getattr(self, name) < 1:
                raise InputError(f"planner field {name!r} must be >= 1, got {getattr(self, name)}")


@dataclass(frozen=True)
class PlanResult:
    """One neural plan (raw or hybrid)."""

    success: bool
    """A certified path from start to goal."""
    path: np.ndarray
    """Certified waypoints [K, dof], start first (the goal last on success)."""
    length: float
    """Length of ``path`` (rad, Euclidean in joint space)."""
    seconds: float
    """Wall time: descent, certification and any repair."""
    failure: Failure | None
    """Why it failed (None on success)."""
    steps: int
    """Descent steps taken."""
    repaired: bool = False
    """OMPL repair was used (hybrid mode, after a failed descent)."""
    descent_failure: Failure | None = None
    """Hybrid mode: why the descent failed before the repair (None when it succeeded)."""
    repair_seconds: float = 0.0
    """Time spent in the OMPL repair, its certification and any further attempts."""

    def to_json(self) -> dict:
        return {"success": self.success, "path": self.path.tolist(), "length": self.length,
                "seconds": self.seconds, "failure": self.failure.value if self.failure else None,
                "steps": self.steps, "repaired": self.repaired,
                "descent_failure": self.descent_failure.value if self.descent_failure else None,
                "repair_seconds": self.repair_seconds}


class NeuralPlanner:
    """Gradient descent on ``field`` toward its goal, certified by its domain."""

    def __init__(self, field: Field, config: DescentConfig = DescentConfig()) -> None:
        self.field = field
        self.domain = field.domain
        self.config = config
        self._ompl = OmplPlanner(self.domain)

    def check_goal(self, goal: np.ndarray | None) -> np.ndarray:
        """The field's goal; another free goal only for an all-pairs field (a goal-conditioned
        one refuses it)."""
        if goal is None:
            return self.field.goal
        goal = self._ompl.check_endpoint(goal, "goal")
        if not self.field.all_pairs and not np.allclose(goal, self.field.goal, atol=1e-6):
            raise InputError(f"goal {np.round(goal, 4).tolist()}: this field was trained for the "
                             f"goal {np.round(self.field.goal, 4).tolist()} only; train another "
                             f"field for this goal")
        return goal

    def plan(self, start: np.ndarray, goal: np.ndarray | None = None) -> PlanResult:
        """Raw descent from ``start`` [dof] (free, else InputError)."""
        start = self._ompl.check_endpoint(start, "start")
        goal = self.check_goal(goal)
        t0 = time.perf_counter()
        path, failure = self._descend(start, goal)
        steps = len(path) - 1
        ok = certify_segments(self.domain, path[:-1], path[1:], self.config.certify_subdivision,
                              self.config.certify_proof)
        bad = np.flatnonzero(~ok)
        if len(bad):
            path, failure = path[:bad[0] + 1], Failure.COLLISION
        return PlanResult(success=failure is None, path=path, length=path_length(path),
                          seconds=time.perf_counter() - t0, failure=failure, steps=steps)

    def plan_batch(self, starts: np.ndarray, goal: np.ndarray | None = None,
                   wave: int = 32) -> list[PlanResult]:
        """``plan`` for many starts [B, dof] at once (planning/batch.py): the same plans up to
        float rounding, one field call per descent step for all starts, batched certification;
        ``seconds`` is the batch's wall time per start."""
        from cspace_geodesic.planning.batch import plan_batch

        field = self.field.for_goal(self.check_goal(goal))
        return plan_batch(field, starts, self.config, wave)

    def plan_hybrid(self, start: np.ndarray, goal: np.ndarray | None = None,
                    raw: PlanResult | None = None) -> PlanResult:
        """Raw descent; when it fails, OMPL repairs from the last certified configuration.
        ``raw``: this start's raw plan when already computed (it is not planned again)."""
        raw = self.plan(start, goal) if raw is None else raw
        if raw.success:
            return raw
        goal = self.check_goal(goal)
        c = self.config
        t0 = time.perf_counter()
        for attempt in range(c.repair_attempts):
            repair = self._ompl.plan(raw.path[-1], goal, OmplConfig(
                planner=c.repair_planner, budget=c.repair_budget, simplify=c.repair_simplify,
                seed=c.seed + attempt))
            if not repair.exact:
                break
            # OMPL checked its motions at the Domain's resolution, and its shortcuts can graze
            # an obstacle between those checks: certify finer (and prove), else plan again
            if certify_segments(self.domain, repair.path[:-1], repair.path[1:],
                                c.certify_subdivision, c.certify_proof).all():
                path = np.concatenate([raw.path, repair.path[1:]])
                spent = time.perf_counter() - t0
                return PlanResult(True, path, path_length(path), raw.seconds + spent, None,
                                  raw.steps, True, raw.failure, spent)
        spent = time.perf_counter() - t0
        return PlanResult(False, raw.path, raw.length, raw.seconds + spent,
                          Failure.REPAIR_FAILED, raw.steps, True, raw.failure, spent)

    def _descend(self, start: np.ndarray, goal: np.ndarray) -> tuple[np.ndarray, Failure | None]:
        c = self.config
        q = start.copy()
        path = [q.copy()]
        best, stall = np.inf, 0
        for _ in range(c.max_steps):
            if np.linalg.norm(q - goal) <= c.goal_tolerance:
                if np.linalg.norm(q - goal) > 0:
                    path.append(goal.copy())
                return np.array(path), None
            d, g = self.field(q[None], goal, float64=True)  # batch-independent: see plan_batch
            d, g = float(d[0]), g[0]
            norm = np.linalg.norm(g)
            if d < best - 1e-6:
                best, stall = d, 0
            else:
                stall += 1
            if stall >= c.stall_steps or not norm > 1e-12:
                return np.array(path), Failure.LOCAL_MINIMUM
            h = float(np.clip(c.step_fraction * d, c.min_step, c.step))
            h = min(h, max(np.linalg.norm(q - goal), c.min_step))
            q = q - h * g / norm
            path.append(q.copy())
        return np.array(path), Failure.STEP_LIMIT
