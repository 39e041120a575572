"""What descent planning is configured by and what it returns: ``DescentConfig``, ``Failure``
and ``PlanResult`` (shared by the sequential planner, planning/planner.py, and the batched one,
planning/batch.py)."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import TYPE_CHECKING

import numpy as np

from cspace_geodesic.core.errors import InputError

if TYPE_CHECKING:
    from cspace_geodesic.domains.base import Domain
    from cspace_geodesic.planning.trajectory import Trajectory, TrajectoryLimits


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
    """Gradient-descent planning and its repair."""

    step: float = 0.05
    """Largest step (rad) where the descent turns (and its first)."""
    straight_step: float = 0.2
    """Largest step (rad) on straight stretches: while the descent direction turns by less
    than ``straight_angle`` from one step to the next, the cap on the step doubles, up to this;
    a larger turn sets it back to ``step``. At or below ``step``: the fixed cap ``step``."""
    straight_angle: float = 5.0
    """The turn (degrees) between successive descent directions below which a stretch counts
    as straight."""
    min_step: float = 0.005
    """Smallest step (rad)."""
    step_fraction: float = 0.5
    """Step = this fraction of the learned distance, clipped to [min_step, the cap]."""
    goal_tolerance: float = 0.05
    """Within this Euclidean distance (rad) of the goal, connect straight to it."""
    max_steps: int = 2000
    """Give up after this many steps."""
    project_limits: bool = True
    """Project every step onto the domain's bounds (a robot's joint-limit box), so that joint
    limits are enforced exactly rather than learned."""
    slide: bool = False
    """The sliding descent (planning/steps.py, robots only): a step that would end in an
    obstacle slides along its tangent plane. Off: the pure descent, which measures the field."""
    stall_steps: int = 30
    """A local minimum: d has not set a new low for this many steps."""
    repair_roadmap: bool = True
    """The hybrid first repairs through a lazy roadmap rooted at the goal, built on the first
    repair and reused by the later ones (planning/roadmap_repair.py), then with OMPL where the
    roadmap cannot connect."""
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
    fallback_budget: float = 5.0
    """When no repair from the descent's last certified configuration finds a certified path,
    the hybrid plans from the start itself with ``repair_planner`` and this budget (s), as a
    plain OMPL query would (the MotionBenchMaker benchmark gives RRTConnect 5 s), so it plans
    whatever that query plans; 0: never."""
    certify_subdivision: int = 4
    """Reported paths are certified at the Domain's resolution divided by this
    (domains/certification.py); 1 certifies at the Domain's own resolution."""
    certify_proof: bool = True
    """Robot paths must also be proven free by clearance and a motion bound
    (robot/segment_proof.py), which no contact between check points escapes."""

    def __post_init__(self) -> None:
        for name in ("step", "straight_step", "min_step", "step_fraction", "goal_tolerance",
                     "repair_budget"):
            if not getattr(self, name) > 0:
                raise InputError(f"planner field {name!r} must be > 0, got {getattr(self, name)}")
        if not self.fallback_budget >= 0:
            raise InputError(f"planner field 'fallback_budget' must be >= 0 s (0: no fallback), "
                             f"got {self.fallback_budget}")
        if self.min_step > self.step:
            raise InputError(f"planner: min_step {self.min_step} is above step {self.step}")
        if not 0 <= self.straight_angle < 90:
            raise InputError(f"planner field 'straight_angle' must be in [0, 90) degrees, got "
                             f"{self.straight_angle}")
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
    """A repair was tried (hybrid mode, after a failed descent)."""
    descent_failure: Failure | None = None
    """Hybrid mode: why the descent failed before the repair (None when it succeeded)."""
    repair_seconds: float = 0.0
    """Time spent in the repair, its certification and any further attempts."""
    repaired_by: str | None = None
    """What made the repaired part: 'roadmap' or 'ompl' (from the descent's last certified
    configuration), or 'ompl-from-start' (the fallback: the whole path is OMPL's); None: not
    repaired."""

    def trajectory(self, domain: Domain, limits: TrajectoryLimits | None = None,
                   rate: float = 100.0) -> Trajectory:
        """The path time-parameterised under ``limits`` (default: the robot's,
        ``domain_limits``), sampled at ``rate`` Hz and certified like the path
        (planning/trajectory.py). A failed plan's path (start to where it stopped) too."""
        from cspace_geodesic.planning.trajectory import domain_limits, time_parameterise

        if limits is None:
            if getattr(domain, "robot", None) is None:
                raise InputError("a trajectory on a domain without a robot needs its limits "
                                 "(TrajectoryLimits)")
            limits = domain_limits(domain)
        return time_parameterise(domain, self.path, limits, rate)

    def to_json(self) -> dict:
        return {"success": self.success, "path": self.path.tolist(), "length": self.length,
                "seconds": self.seconds, "failure": self.failure.value if self.failure else None,
                "steps": self.steps, "repaired": self.repaired,
                "descent_failure": self.descent_failure.value if self.descent_failure else None,
                "repaired_by": self.repaired_by,
                "repair_seconds": self.repair_seconds}
