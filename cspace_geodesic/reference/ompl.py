"""OMPL on a Domain: a RealVectorStateSpace over its bounds, validity and motions from the Domain.

States are checked with ``domain.contains`` and motions with the one certification, proof
included (``checked_segments(prove=True)``, domains/certification.py: a coarse screen of points
that refuses most colliding motions cheaply, then the ends and the Domain's proof; a robot's
proof is robot/segment_proof.py), so every motion OMPL accepts is certified the way neural paths
are, and an exact OMPL path is certified by construction; starts and goals with
``check_endpoint`` (domains/endpoints.py). The objective is path length; the solution is
simplified, optionally interpolated, and reported as a typed result that tells exact solutions
from approximate ones.
"""

from __future__ import annotations

import json
import time
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
import ompl.base as ob
import ompl.geometric as og
import ompl.util as ou

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.domains.base import Domain
from cspace_geodesic.domains.certification import checked_segments
from cspace_geodesic.domains.endpoints import check_endpoint
from cspace_geodesic.domains.loading import domain_from_metadata

PLANNERS = {
    "RRTConnect": og.RRTConnect, "RRTstar": og.RRTstar, "InformedRRTstar": og.InformedRRTstar,
    "BITstar": og.BITstar, "PRMstar": og.PRMstar, "FMT": og.FMT, "AORRTC": og.AORRTC,
}
"""Planners of the pip ``ompl`` 2.x bindings usable here (AIT*, ABIT*, EIT*, LazyPRM* are not
bound)."""

LOG_LEVELS = {"none": ou.LOG_NONE, "error": ou.LOG_ERROR, "warn": ou.LOG_WARN,
              "info": ou.LOG_INFO, "debug": ou.LOG_DEBUG}


def set_ompl_log_level(level: str = "warn") -> None:
    """OMPL's console output: 'none', 'error', 'warn', 'info' or 'debug'."""
    if level not in LOG_LEVELS:
        raise InputError(f"OMPL log level {level!r}: expected one of {sorted(LOG_LEVELS)}")
    ou.setLogLevel(LOG_LEVELS[level])


set_ompl_log_level("warn")  # OMPL's default prints every planner step; callers may change it


@contextmanager
def _quiet_ompl():
    previous = ou.getLogLevel()
    ou.setLogLevel(ou.LOG_NONE)
    try:
        yield
    finally:
        ou.setLogLevel(previous)


def seed_ompl(seed: int) -> None:
    """Seed OMPL's global seed generator; planners built afterwards draw from it.

    OMPL logs an error when reseeding after its first draw; that message is suppressed here
    (reseeding still takes effect). Time-budgeted planners remain timing-dependent.
    """
    with _quiet_ompl():
        ou.RNG.setSeed(int(seed) % (2**31 - 1) + 1)  # 0 is rejected by OMPL


@dataclass(frozen=True)
class OmplConfig:
    """How OMPL plans one query."""

    planner: str = "RRTstar"
    """One of ``PLANNERS``."""
    budget: float = 1.0
    """Planning time budget (s); RRTConnect stops at its first solution."""
    simplify: float = 0.5
    """Time for OMPL's path simplifier (s); 0 turns simplification off."""
    interpolate: bool = False
    """Insert states so consecutive ones are at most the domain resolution apart."""
    range: float = 0.0
    """Planner's maximum extension (rad); 0 keeps OMPL's default."""
    first_solution: bool = False
    """Stop at the first exact solution (or at the budget, whichever comes first). Planners that
    hand their solution over only at the end (RRT*) still run the whole budget."""
    seed: int = 0
    """Seed of OMPL's random numbers for this query."""
    prove_motions: bool = True
    """Motions certified by the proof, so an exact path is certified (False: checked at points
    the Domain's resolution apart, OMPL's usual discrete check, whose exact paths the
    certification may refuse; kept for comparison)."""

    def __post_init__(self) -> None:
        if self.planner not in PLANNERS:
            raise InputError(f"OMPL planner {self.planner!r}: expected one of {sorted(PLANNERS)}")
        if not (np.isfinite(self.budget) and self.budget > 0):
            raise InputError(f"OMPL budget must be a number of seconds > 0, got {self.budget}")
        if not (np.isfinite(self.simplify) and self.simplify >= 0):
            raise InputError(f"OMPL simplification time must be >= 0, got {self.simplify}")
        if self.range < 0:
            raise InputError(f"OMPL range must be >= 0, got {self.range}")


@dataclass(frozen=True)
class OmplResult:
    """One OMPL query."""

    exact: bool
    """OMPL reached the goal (an exact solution)."""
    approximate: bool
    """OMPL returned a path that stops short of the goal."""
    path: np.ndarray
    """Waypoints [K, dim] (K = 0 without any path), start first."""
    length: float
    """Euclidean joint-space length of ``path`` (inf without an exact solution)."""
    seconds: float
    """Planning plus simplification time."""
    status: str
    """OMPL's planner status text, for reports."""
    planner: str

    def to_json(self) -> dict:
        return {"exact": self.exact, "approximate": self.approximate, "path": self.path.tolist(),
                "length": self.length, "seconds": self.seconds, "status": self.status,
                "planner": self.planner}


def path_length(path: np.ndarray) -> float:
    """Sum of Euclidean segment lengths of a polyline [K, dim]."""
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum()) if len(path) > 1 else 0.0


class _DomainMotionValidator(ob.MotionValidator):
    """A motion is valid when the certification accepts it: ``checked_segments`` with the
    proof (for robots: the ends free and the segment proven free by clearance and the motion
    bound; points at the Domain's resolution only screen)."""

    def __init__(self, si: ob.SpaceInformation, domain: Domain, prove: bool = True) -> None:
        super().__init__(si)
        self._domain, self._dim, self._prove = domain, domain.dim, prove

    def checkMotion(self, a: ob.State, b: ob.State) -> bool:  # noqa: N802 (OMPL's name)
        qa = np.array([a[i] for i in range(self._dim)])
        qb = np.array([b[i] for i in range(self._dim)])
        return bool(checked_segments(self._domain, qa[None], qb[None], prove=self._prove)[0])


class OmplPlanner:
    """Plans on one Domain; build once, call ``plan`` for each query."""

    def __init__(self, domain: Domain, resolution: float | None = None) -> None:
        self.domain = domain
        self.dim = domain.dim
        self.resolution = float(resolution or domain.resolution or 0.01)
        """OMPL's longest valid segment (interpolation); 0.01 for a domain without one."""

    def _setup(self, config: OmplConfig) -> tuple[og.SimpleSetup, ob.RealVectorStateSpace,
                                                   tuple]:
        space = ob.RealVectorStateSpace(self.dim)
        bounds = ob.RealVectorBounds(self.dim)
        low, high = self.domain.bounds
        for i in range(self.dim):
            bounds.setLow(i, float(low[i]))
            bounds.setHigh(i, float(high[i]))
        space.setBounds(bounds)
        space.setLongestValidSegmentFraction(min(1.0, self.resolution / space.getMaximumExtent()))
        si = ob.SpaceInformation(space)
        dim, domain = self.dim, self.domain
        si.setStateValidityChecker(
            lambda s: bool(domain.contains(np.array([[s[i] for i in range(dim)]]))[0]))
        validator = _DomainMotionValidator(si, domain, config.prove_motions)
        si.setMotionValidator(validator)
        si.setup()
        setup = og.SimpleSetup(si)
        setup.setOptimizationObjective(ob.PathLengthOptimizationObjective(si))
        planner = PLANNERS[config.planner](si)
        if config.range > 0 and hasattr(planner, "setRange"):
            planner.setRange(config.range)
        setup.setPlanner(planner)
        return setup, space, (validator, bounds, si, planner)  # keep the Python side alive

    def _state(self, space: ob.RealVectorStateSpace, q: np.ndarray) -> ob.State:
        s = space.allocState()
        for i in range(self.dim):
            s[i] = float(q[i])
        return s

    def plan(self, start: np.ndarray, goal: np.ndarray, config: OmplConfig) -> OmplResult:
        """Plan start [dim] -> goal [dim]; both must be free (InputError otherwise)."""
        start = check_endpoint(self.domain, start, "start")
        goal = check_endpoint(self.domain, goal, "goal")
        seed_ompl(config.seed)
        t0 = time.perf_counter()
        setup, space, keep = self._setup(config)
        setup.setStartAndGoalStates(self._state(space, start), self._state(space, goal))
        if config.first_solution:
            ptc = ob.plannerOrTerminationCondition(
                ob.timedPlannerTerminationCondition(config.budget),
                ob.exactSolnPlannerTerminationCondition(setup.getProblemDefinition()))
            status = setup.solve(ptc)
        else:
            status = setup.solve(config.budget)
        exact = bool(setup.haveExactSolutionPath())
        has_path = bool(setup.haveSolutionPath())
        path = np.zeros((0, self.dim))
        if has_path:
            if exact and config.simplify > 0:
                setup.simplifySolution(config.simplify)
            sol = setup.getSolutionPath()
            if config.interpolate:
                sol.interpolate()
            path = np.array([[s[i] for i in range(self.dim)] for s in sol.getStates()])
        if exact and not (len(path) and np.allclose(path[0], start, atol=1e-9)
                          and np.allclose(path[-1], goal, atol=1e-9)):
            # AORRTC can report an exact zero-length path made of the goal alone ("Zero-length
            # path found"): a path that does not join start and goal is not a solution
            exact = False
        seconds = time.perf_counter() - t0
        text = status.asString()
        del setup, space, status, keep
        return OmplResult(exact=exact, approximate=has_path and not exact, path=path,
                          length=path_length(path) if exact else float("inf"), seconds=seconds,
                          status=text, planner=config.planner)


_DOMAINS: dict[str, Domain] = {}


def plan_task(task: tuple[int, dict, np.ndarray, np.ndarray, OmplConfig]) -> OmplResult:
    """``(index, domain metadata, start, goal, config)`` -> one OMPL query; for process pools
    (``run_parallel``). The domain is rebuilt from its metadata once per process."""
    _, meta, start, goal, config = task
    key = json.dumps(meta, sort_keys=True)
    if key not in _DOMAINS:
        _DOMAINS[key] = domain_from_metadata(meta)
    return OmplPlanner(_DOMAINS[key]).plan(start, goal, config)
