"""Plan by gradient descent on a learned field, certify every segment, repair with OMPL if asked.

Raw descent: from the start, step along −∇d/‖∇d‖ by h = clip(step_fraction · d(q), min_step,
cap) rad (so steps shrink near the goal; the cap is ``step`` where the descent turns and
doubles up to ``straight_step`` while it runs straight), projected onto the joint-limit box,
until within ``goal_tolerance`` of the goal, then join the goal with a straight segment. It stops at
``max_steps`` or when d has not decreased for ``stall_steps`` steps (a local minimum). The path
is then certified (domains/certification.py, at the Domain's resolution /
``certify_subdivision`` and, with ``certify_proof``, proven) and cut at its first invalid
segment (a collision). Hybrid: when descent fails, the last certified configuration is joined
to the goal through a lazy roadmap rooted there (planning/roadmap_repair.py, built on the first
repair and reused), else by OMPL, and the joined path passes the same certification; when no
repair finds one, OMPL plans from the start itself with ``fallback_budget`` (what a plain OMPL
query would do, so the hybrid plans what that query plans). ``PlanResult.repaired`` and
``repaired_by`` say so. Starts and goals are checked by domains/endpoints.py.
"""

from __future__ import annotations

import time

import numpy as np

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.domains.certification import first_invalid_segment
from cspace_geodesic.domains.endpoints import check_endpoint
from cspace_geodesic.field.field import Field
from cspace_geodesic.planning.batch import descend_batch, plan_batch
from cspace_geodesic.planning.results import DescentConfig, Failure, PlanResult
from cspace_geodesic.planning.roadmap_repair import RoadmapRepair
from cspace_geodesic.reference.ompl import OmplConfig, OmplPlanner, path_length


class NeuralPlanner:
    """Gradient descent on ``field`` toward its goal, certified by its domain."""

    def __init__(self, field: Field, config: DescentConfig | None = None,
                 repairs: NeuralPlanner | None = None) -> None:
        """``repairs``: a planner on the same domain whose repair roadmaps (and the edges they
        checked) this one reuses, e.g. the planner of the field before fine-tuning."""
        self.field = field
        self.domain = field.domain
        self.config = config if config is not None else DescentConfig()
        self._ompl = OmplPlanner(self.domain)
        self._roadmaps: dict[tuple[float, ...], RoadmapRepair] = (
            {} if repairs is None else repairs._roadmaps)

    def roadmap_repair(self, goal: np.ndarray) -> RoadmapRepair:
        """The repair roadmap toward ``goal``, built on its first use."""
        key = tuple(np.round(goal, 12))
        if key not in self._roadmaps:
            c = self.config
            self._roadmaps[key] = RoadmapRepair(self.domain, goal, c.seed,
                                                subdivision=c.certify_subdivision,
                                                prove=c.certify_proof)
        return self._roadmaps[key]

    def check_goal(self, goal: np.ndarray | None) -> np.ndarray:
        """The field's goal; another free goal only for an all-pairs field (a goal-conditioned
        one refuses it)."""
        if goal is None:
            return self.field.goal
        goal = check_endpoint(self.domain, goal, "goal")
        if not self.field.all_pairs and not np.allclose(goal, self.field.goal, atol=1e-6):
            raise InputError(f"goal {np.round(goal, 4).tolist()}: this field was trained for the "
                             f"goal {np.round(self.field.goal, 4).tolist()} only; train another "
                             f"field for this goal")
        return goal

    def plan(self, start: np.ndarray, goal: np.ndarray | None = None) -> PlanResult:
        """Raw descent from ``start`` [dof] (free, else InputError)."""
        start = check_endpoint(self.domain, start, "start")
        goal = self.check_goal(goal)
        t0 = time.perf_counter()
        path, failure = self._descend(start, goal)
        steps = len(path) - 1
        bad = first_invalid_segment(self.domain, path, self.config.certify_subdivision,
                                    self.config.certify_proof)
        if bad is not None:
            path, failure = path[:bad + 1], Failure.COLLISION
        return PlanResult(success=failure is None, path=path, length=path_length(path),
                          seconds=time.perf_counter() - t0, failure=failure, steps=steps)

    def plan_batch(self, starts: np.ndarray, goal: np.ndarray | None = None,
                   wave: int = 32) -> list[PlanResult]:
        """``plan`` for many starts [B, dof] at once (planning/batch.py): the same plans up to
        float rounding, one field call per descent step for all starts, batched certification;
        ``seconds`` is the batch's wall time per start."""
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
        if c.repair_roadmap:
            repaired = self.roadmap_repair(goal).repair(raw.path[-1])
            if repaired is not None:
                path = np.concatenate([raw.path, repaired[1:]])
                spent = time.perf_counter() - t0
                return PlanResult(True, path, path_length(path), raw.seconds + spent, None,
                                  raw.steps, True, raw.failure, spent, "roadmap")
        for attempt in range(c.repair_attempts):
            repair = self._ompl.plan(raw.path[-1], goal, OmplConfig(
                planner=c.repair_planner, budget=c.repair_budget, simplify=c.repair_simplify,
                seed=c.seed + attempt))
            if not repair.exact:
                break
            # OMPL checked its motions at the Domain's resolution, and its shortcuts can graze
            # an obstacle between those checks: certify finer (and prove), else plan again
            if first_invalid_segment(self.domain, repair.path, c.certify_subdivision,
                                     c.certify_proof) is None:
                path = np.concatenate([raw.path, repair.path[1:]])
                spent = time.perf_counter() - t0
                return PlanResult(True, path, path_length(path), raw.seconds + spent, None,
                                  raw.steps, True, raw.failure, spent, "ompl")
        if c.fallback_budget > 0:  # as a plain OMPL query from the start would
            fallback = self._ompl.plan(raw.path[0], goal, OmplConfig(
                planner=c.repair_planner, budget=c.fallback_budget, simplify=c.repair_simplify,
                seed=c.seed + c.repair_attempts))
            if fallback.exact and first_invalid_segment(
                    self.domain, fallback.path, c.certify_subdivision, c.certify_proof) is None:
                spent = time.perf_counter() - t0
                return PlanResult(True, fallback.path, path_length(fallback.path),
                                  raw.seconds + spent, None, raw.steps, True, raw.failure, spent,
                                  "ompl-from-start")
        spent = time.perf_counter() - t0
        return PlanResult(False, raw.path, raw.length, raw.seconds + spent,
                          Failure.REPAIR_FAILED, raw.steps, True, raw.failure, spent)

    def _descend(self, start: np.ndarray, goal: np.ndarray) -> tuple[np.ndarray, Failure | None]:
        """The raw descent from ``start`` [dof]: waypoints [K, dof] and the failure (None:
        reached the goal); ``descend_batch`` with one start (the same rule, the same numbers)."""
        paths, failures = descend_batch(self.field.for_goal(goal), start[None], goal,
                                        self.config)
        return paths[0], failures[0]
