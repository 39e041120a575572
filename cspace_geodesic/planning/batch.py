"""Many starts at once: batched gradient descent on a field, batched certification.

The same plans as ``NeuralPlanner.plan`` start by start (planning/planner.py), up to float rounding:
every descent step is one field call for all unfinished starts (one forward and closed-form
gradient, field/closed_form.py, evaluated in float64 so that a start's numbers do not depend on
the batch), with each start's own step size, step cap, stall counter and stopping rule. The
sequential planner runs this same descent with one start.
Certification (``first_invalid_segments``, domains/certification.py) checks the segments of
every path in waves of ``wave`` segments per path (one certification call per wave, all paths
together) and stops checking a path at its first invalid segment; the path is cut there, as in
the sequential planner (certification answers per segment, so the first invalid one is the
same). Starts are checked by ``check_endpoints`` (domains/endpoints.py).
"""

from __future__ import annotations

import time

import numpy as np

from cspace_geodesic.domains.certification import first_invalid_segments
from cspace_geodesic.domains.endpoints import check_endpoints
from cspace_geodesic.field.field import Field
from cspace_geodesic.planning.results import DescentConfig, Failure, PlanResult
from cspace_geodesic.planning.steps import next_step
from cspace_geodesic.reference.ompl import path_length


def descend_batch(field: Field, starts: np.ndarray, goal: np.ndarray, config: DescentConfig
                  ) -> tuple[list[np.ndarray], list[Failure | None]]:
    """Raw descent of every start [B, dim] toward ``goal``: waypoints [K_b, dim] and the
    failure (None: reached the goal) per start, as ``NeuralPlanner``'s descent."""
    c = config
    low, high = field.domain.bounds
    n = len(starts)
    q = starts.copy()
    best, stall = np.full(n, np.inf), np.zeros(n, dtype=np.int64)
    steps = np.zeros(n, dtype=np.int64)
    joined = np.zeros(n, dtype=bool)  # ended with the straight segment to the goal
    failure: list[Failure | None] = [Failure.STEP_LIMIT] * n
    trajectory = [q.copy()]
    active = np.arange(n)
    cap = np.full(n, c.step)  # each start's largest step: grows on straight stretches
    heading = np.zeros_like(q)  # each start's last descent direction
    straight = np.cos(np.radians(c.straight_angle))
    top = max(c.step, c.straight_step)
    for _ in range(c.max_steps):
        if not len(active):
            break
        gap = np.linalg.norm(q[active] - goal, axis=1)
        near = gap <= c.goal_tolerance
        for k in active[near]:
            failure[k] = None
        joined[active[near]] = gap[near] > 0
        active, gap = active[~near], gap[~near]
        if not len(active):
            break
        d, g = field(q[active], float64=True)  # a point's answer independent of the batch
        norm = np.linalg.norm(g, axis=1)
        improved = d < best[active] - 1e-6
        best[active[improved]] = d[improved]
        stall[active] = np.where(improved, 0, stall[active] + 1)
        stop = (stall[active] >= c.stall_steps) | ~(norm > 1e-12)
        for k in active[stop]:
            failure[k] = Failure.LOCAL_MINIMUM
        keep = ~stop
        active, gap, d, g, norm = active[keep], gap[keep], d[keep], g[keep], norm[keep]
        u = g / norm[:, None]
        on = np.einsum("ij,ij->i", u, heading[active]) >= straight
        cap[active] = np.where(on, np.minimum(2.0 * cap[active], top), c.step)
        heading[active] = u
        h = np.clip(c.step_fraction * d, c.min_step, cap[active])
        h = np.minimum(h, np.maximum(gap, c.min_step))
        q = q.copy()
        q[active] = next_step(field.domain, q[active], q[active] - h[:, None] * u, c, low, high)
        steps[active] += 1
        trajectory.append(q)
    stacked = np.stack(trajectory)  # [T, B, dim]; a finished start keeps its last waypoint
    paths = []
    for k in range(n):
        path = stacked[:steps[k] + 1, k]
        paths.append(np.concatenate([path, goal[None]]) if joined[k] else path.copy())
    return paths, failure


def plan_batch(field: Field, starts: np.ndarray, config: DescentConfig | None = None,
               wave: int = 32) -> list[PlanResult]:
    """Raw descent from every start [B, dim] (each free, else InputError) to the field's goal,
    certified; one PlanResult per start. ``seconds`` is the batch's wall time shared equally
    (the amortised time per query)."""
    t0 = time.perf_counter()
    config = config or DescentConfig()
    starts = check_endpoints(field.domain, starts, "start")
    goal = np.asarray(field.goal, dtype=np.float64)
    paths, failures = descend_batch(field, starts, goal, config)
    steps = [len(p) - 1 for p in paths]
    for k, bad in enumerate(first_invalid_segments(field.domain, paths, wave,
                                                   config.certify_subdivision,
                                                   config.certify_proof)):
        if bad is not None:
            paths[k], failures[k] = paths[k][:bad + 1], Failure.COLLISION
    seconds = (time.perf_counter() - t0) / max(len(starts), 1)
    return [PlanResult(success=f is None, path=p, length=path_length(p), seconds=seconds,
                       failure=f, steps=s) for p, f, s in zip(paths, failures, steps, strict=True)]
