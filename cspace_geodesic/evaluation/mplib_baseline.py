"""mplib (C++ OMPL RRTConnect + FCL, https://github.com/haosulab/MPlib), what a user would pick
instead, as an external baseline whose paths the project's proof certifies.

mplib 0.2.1 needs numpy < 2 and pinocchio's wheel numpy >= 2 (tried: beside numpy 2 mplib
imports, then crashes when a planner is built), so mplib runs in an environment of its own
(``.venv-mplib``, made by the README's set-up) as a subprocess: the problem goes to
``mplib_runner.py`` (beside this module, run by path) as a JSON file, the trajectories come back
as one. The problem is the Domain's own: its URDF rewritten with mesh paths relative to the copy
and every joint's limits set to the configured ones (active joints) or to the held value (the
others), its SRDF, its obstacles. Each returned trajectory is then certified like every other path
(``first_invalid_segment`` with the neural paths' settings): found = mplib's "Success" with a
path from the start to the goal, certified = found and accepted, refused = found, not accepted.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.domains.certification import first_invalid_segment
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.planning.results import DescentConfig
from cspace_geodesic.robot.resources import resolve_mesh_uri

PYTHON_VARIABLE = "CSPACE_GEODESIC_MPLIB_PYTHON"
"""Environment variable naming mplib's Python (default: ``.venv-mplib/bin/python`` beside the
environment this runs in)."""
RUNNER = Path(__file__).resolve().with_name("mplib_runner.py")
"""The script mplib's environment runs (it imports nothing of this package)."""


@dataclass(frozen=True)
class MplibConfig:
    """How mplib plans each query."""

    planning_time: float = 5.0
    """RRTConnect's time (s) per query."""
    time_step: float = 0.1
    """Time step of mplib's time-parameterised trajectory (s)."""
    seed: int = 0
    """mplib's global seed."""
    move_group: str | None = None
    """The link mplib plans for (default: the child link of the last active joint)."""


@dataclass(frozen=True)
class MplibResult:
    """One mplib query, certified by the project's proof."""

    found: bool
    """mplib reported success with a path from the start to the goal."""
    certified: bool
    """Found, and every segment passes the certification."""
    path: np.ndarray
    """Waypoints [K, dof] (mplib's trajectory samples)."""
    seconds: float
    """mplib's planning time (its process; setup excluded)."""
    status: str
    """mplib's status text."""

    @property
    def refused(self) -> bool:
        """Found, but not certified."""
        return self.found and not self.certified


def mplib_python() -> Path | None:
    """mplib's Python: ``$CSPACE_GEODESIC_MPLIB_PYTHON``, else ``.venv-mplib/bin/python`` beside
    this environment's folder; None when it is not there."""
    given = os.environ.get(PYTHON_VARIABLE)
    path = Path(given) if given else Path(sys.prefix).parent / ".venv-mplib" / "bin" / "python"
    return path if path.is_file() else None


def _urdf_copy(domain: CSpaceDomain, folder: Path) -> Path:
    """The Domain's URDF in ``folder`` with mesh paths relative to it and the configured limits
    (held joints: a limit holding their value)."""
    urdf = domain.robot.config.urdf
    tree = ET.parse(urdf)
    for mesh in tree.getroot().iter("mesh"):
        path = resolve_mesh_uri(mesh.get("filename"), urdf)
        mesh.set("filename", os.path.relpath(path, folder))
    limits = {j: (float(lo), float(hi))
              for j, lo, hi in zip(domain.robot.config.joints, *domain.robot.limits, strict=True)}
    limits.update({j: (float(v), float(v)) for j, v in domain.robot.fixed.items()})
    for joint in tree.getroot().iter("joint"):
        name = joint.get("name")
        if name in limits and joint.get("type") in ("revolute", "prismatic"):
            limit = joint.find("limit")
            if limit is None:
                limit = ET.SubElement(joint, "limit", effort="1", velocity="1")
            limit.set("lower", repr(limits[name][0]))
            limit.set("upper", repr(limits[name][1]))
    out = folder / "robot.urdf"
    tree.write(out)
    return out


def plan_with_mplib(domain: CSpaceDomain, starts: np.ndarray, goal: np.ndarray,
                    config: MplibConfig | None = None, python: Path | None = None,
                    descent: DescentConfig | None = None) -> list[MplibResult]:
    """Plan start[i] -> goal with mplib for each start [N, dof]; every path certified (with
    ``descent``'s certification settings, default ``DescentConfig()``'s)."""
    config, descent = config or MplibConfig(), descent or DescentConfig()
    python = python or mplib_python()
    if python is None:
        raise InputError(f"mplib is not installed: no {PYTHON_VARIABLE} and no .venv-mplib "
                         f"beside {Path(sys.prefix)} (the README's set-up makes it)")
    robot = domain.robot
    starts = np.atleast_2d(np.asarray(starts, dtype=np.float64))
    goal = np.asarray(goal, dtype=np.float64)
    chain = {j.name: j.child for j in robot.model.urdf.robot.joints}
    group = config.move_group or chain[robot.config.joints[-1]]
    with tempfile.TemporaryDirectory(prefix="cspace-geodesic-mplib-") as tmp:
        folder = Path(tmp)
        problem = {
            "urdf": str(_urdf_copy(domain, folder)),
            "srdf": None if robot.config.srdf is None else str(robot.config.srdf),
            "move_group": group, "joints": list(robot.config.joints),
            "held": {j: float(v) for j, v in robot.fixed.items()},
            "obstacles": [{"name": ob.name, "shape": ob.shape, "params": list(ob.params),
                           "position": list(ob.position),
                           "quaternion_xyzw": list(ob.quaternion), "mesh_file": ob.mesh_file}
                          for ob in robot.config.obstacles],
            "queries": [{"start": s.tolist(), "goal": goal.tolist()} for s in starts],
            "planning_time": config.planning_time, "time_step": config.time_step,
            "seed": config.seed}
        (folder / "problem.json").write_text(json.dumps(problem))
        done = subprocess.run([str(python), str(RUNNER), str(folder / "problem.json"),
                               str(folder / "result.json")], capture_output=True, text=True)
        if done.returncode != 0:
            raise RuntimeError(f"mplib failed ({python}):\n{done.stderr[-3000:]}")
        answers = json.loads((folder / "result.json").read_text())["queries"]
    out = []
    for start, answer in zip(starts, answers, strict=True):
        path = np.asarray(answer["path"], dtype=np.float64).reshape(-1, domain.dim)
        found = (answer["status"] == "Success" and len(path) > 1
                 and np.allclose(path[0], start, atol=1e-6)
                 and np.allclose(path[-1], goal, atol=1e-6))
        certified = found and first_invalid_segment(
            domain, path, descent.certify_subdivision, descent.certify_proof) is None
        out.append(MplibResult(found=bool(found), certified=bool(certified), path=path,
                               seconds=float(answer["seconds"]), status=answer["status"]))
    return out
