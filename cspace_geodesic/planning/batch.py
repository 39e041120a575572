"""Many starts at once: batched gradient descent on a field, batched certification.

The same plans as ``NeuralPlanner.plan`` start by start (planning/planner.py), up to float rounding:
every descent step is one field call for all unfinished starts (one forward and closed-form
gradient, field/closed_form.py, evaluated in float64 so that a start's numbers do not depend on
the batch), with each start's own step size, stall counter and stopping rule.
Certification asks the Domain about the segments of every path in waves of ``wave`` segments
per path (one ``segment_valid`` call per wave, all paths together) and stops checking a path at
its first invalid segment; the path is cut there, as in the sequential planner (``segment_valid``
answers per segment, so the first invalid one is the same).
"""

from __future__ import annotations

import time

import numpy as np

from cspace_geodesic.core.errors import InputError, as_points
from cspace_geodesic.domains.base import Domain
from cspace_geodesic.domains.certification import certify_segments
from cspace_geodesic.field.field import Field
from cspace_geodesic.planning.planner import DescentConfig, Failure, PlanResult
from cspace_geodesic.reference.ompl import path_length


def check_starts(domain: Domain, starts: np.ndarray) -> np.ndarray:
    """Starts as [B, dim] float64, or an InputError naming the first one that is not free."""
    arr = np.asarray(starts)
    if arr.ndim != 2 or arr.shape[1] != domain.dim:
        raise InputError(f"starts: expected shape [B, {domain.dim}], got {list(arr.shape)}")
    arr = as_points(arr, domain.dim, "starts")
    free = domain.contains(arr)
    if not free.all():
        k = int(np.flatnonzero(~free)[0])
        robot = getattr(domain, "robot", None)
        why = robot.why_not_free(arr[k]) if robot is not None else "outside the domain"
        raise InputError(f"start {k} {np.round(arr[k], 4).tolist()} is not free: {why}")
    return arr


def descend_batch(field: Field, starts: np.ndarray, goal: np.ndarray, config: DescentConfig
                  ) -> tuple[list[np.ndarray], list[Failure | None]]:
    """Raw descent of every start [B, dim] toward ``goal``: waypoints [K_b, dim] and the
    failure (None: reached the goal) per start, as ``NeuralPlanner``'s descent."""
    c = config
    n = len(starts)
    q = starts.copy()
    best, stall = np.full(n, np.inf), np.zeros(n, dtype=np.int64)
    steps = np.zeros(n, dtype=np.int64)
    joined = np.zeros(n, dtype=bool)  # ended with the straight segment to the goal
    failure: list[Failure | None] = [Failure.STEP_LIMIT] * n
    trajectory = [q.copy()]
    active = np.arange(n)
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
        h = np.clip(c.step_fraction * d, c.min_step, c.step)
        h = np.minimum(h, np.maximum(gap, c.min_step))
        q = q.copy()
        q[active] = q[active] - h[:, None] * g / norm[:, None]
        steps[active] += 1
        trajectory.append(q)
    stacked = np.stack(trajectory)  # [T, B, dim]; a finished start keeps its last waypoint
    paths = []
    for k in range(n):
        path = stacked[:steps[k] + 1, k]
        paths.append(np.concatenate([path, goal[None]]) if joined[k] else path.copy())
    return paths, failure


def first_invalid_segments(domain: Domain, paths: list[np.ndarray], wave: int = 32,
                           subdivision: int = 1, prove: bool = False) -> list[int | None]:
    """Index of the first segment of each path that the certification rejects (None: all
    valid; ``certify_segments`` at the Domain's resolution / ``subdivision``), checking
    ``wave`` segments of every unresolved path per call."""
    if wave < 1:
        raise InputError(f"wave must be >= 1 segment, got {wave}")
    first: list[int | None] = [None] * len(paths)
    todo = [k for k, p in enumerate(paths) if len(p) > 1]
    offset = 0
    while todo:
        parts = [(k, paths[k][offset:offset + wave + 1]) for k in todo]
        a = np.concatenate([p[:-1] for _, p in parts])
        b = np.concatenate([p[1:] for _, p in parts])
        ok = certify_segments(domain, a, b, subdivision, prove)
        at, nxt = 0, []
        for k, p in parts:
            seg = ok[at:at + len(p) - 1]
            at += len(p) - 1
            bad = np.flatnonzero(~seg)
            if len(bad):
                first[k] = offset + int(bad[0])
            elif offset + wave < len(paths[k]) - 1:
                nxt.append(k)
        todo, offset = nxt, offset + wave
    return first


def plan_batch(field: Field, starts: np.ndarray, config: DescentConfig | None = None,
               wave: int = 32) -> list[PlanResult]:
    """Raw descent from every start [B, dim] (each free, else InputError) to the field's goal,
    certified; one PlanResult per start. ``seconds`` is the batch's wall time shared equally
    (the amortised time per query)."""
    t0 = time.perf_counter()
    config = config or DescentConfig()
    starts = check_starts(field.domain, starts)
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
