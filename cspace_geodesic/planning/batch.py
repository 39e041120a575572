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
    failure (None: reached the goal) per start, as ``NeuralPlanner``'s descent. The state of
    the unfinished starts is kept compact (their rows only, in start order), so a step costs
    the same few array operations whether one start is left or all are."""
    c = config
    low, high = field.domain.bounds
    n = len(starts)
    failure: list[Failure | None] = [Failure.STEP_LIMIT] * n
    joined = np.zeros(n, dtype=bool)  # ended with the straight segment to the goal
    # the unfinished starts: their index, position, best d, stall count, step cap (grows on
    # straight stretches) and last descent direction
    idx = np.arange(n)
    q = np.array(starts, dtype=np.float64)
    best, stall = np.full(n, np.inf), np.zeros(n, dtype=np.int64)
    cap, heading = np.full(n, c.step), np.zeros_like(q)
    moves: list[tuple[np.ndarray, np.ndarray]] = []  # per step: (starts moved, where to)
    straight = np.cos(np.radians(c.straight_angle))
    top = max(c.step, c.straight_step)
    evaluate = field.evaluator(float64=True)  # a point's answer independent of the batch
    for _ in range(c.max_steps):
        if not len(idx):
            break
        diff = q - goal
        gap = np.sqrt(np.add.reduce(diff * diff, axis=1))  # np.linalg.norm's own expression,
        # without its overhead (a step makes ~20 small array operations beside the field call)
        near = gap <= c.goal_tolerance
        if near.any():
            for k in idx[near]:
                failure[k] = None
            joined[idx[near]] = gap[near] > 0
            far = ~near
            idx, q, best, stall, cap, heading, gap = (v[far] for v in (idx, q, best, stall, cap,
                                                                       heading, gap))
            if not len(idx):
                break
        d, g = evaluate(q)
        norm = np.sqrt(np.add.reduce(g * g, axis=1))
        improved = d < best - 1e-6
        best = np.where(improved, d, best)
        stall = np.where(improved, 0, stall + 1)
        stop = (stall >= c.stall_steps) | ~(norm > 1e-12)
        if stop.any():
            for k in idx[stop]:
                failure[k] = Failure.LOCAL_MINIMUM
            go = ~stop
            idx, q, best, stall, cap, heading, gap, d, g, norm = (
                v[go] for v in (idx, q, best, stall, cap, heading, gap, d, g, norm))
            if not len(idx):
                break
        u = g / norm[:, None]
        on = np.einsum("ij,ij->i", u, heading) >= straight
        cap = np.where(on, np.minimum(2.0 * cap, top), c.step)
        heading = u
        h = np.minimum(np.maximum(c.step_fraction * d, c.min_step), cap)  # np.clip's numbers
        h = np.minimum(h, np.maximum(gap, c.min_step))
        q = next_step(field.domain, q, q - h[:, None] * u, c, low, high)
        moves.append((idx, q))
    paths = [[row] for row in np.asarray(starts, dtype=np.float64)]
    for moved, where in moves:
        for k, row in zip(moved.tolist(), where, strict=True):
            paths[k].append(row)
    return [np.array(p + [goal] if joined[k] else p) for k, p in enumerate(paths)], failure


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
