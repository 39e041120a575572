"""MoveIt motion-plan requests (YAML, e.g. MotionBenchMaker's ``requestK.yaml``) as a start and
a goal configuration of a robot.

Read: ``start_state.joint_state`` (``name`` and ``position`` lists of equal length) and
``goal_constraints[0].joint_constraints`` (``joint_name``, ``position`` each). Every active
joint must be in both. A joint the robot holds fixed may be there too, at the held value (within
1e-6). Not read: tolerances, ``multi_dof_joint_state`` (the virtual joint), the workspace,
planner and time settings. Several goal constraints (alternative goals) and position or
orientation goals are refused.

Which joints the robot has: the description names its active, fixed and limit-overridden
joints; other joints of the URDF (mimic joints such as the Panda's ``panda_finger_joint2``) are
checked only when ``held`` (``Robot.fixed``: every non-active movable joint and the value it is
held at) is given, since the description does not load the URDF.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.core.toml_fields import read_yaml
from cspace_geodesic.robot.description import RobotDescription
from cspace_geodesic.robot.moveit_scene import yaml_number

HELD_TOLERANCE = 1e-6
"""How far a request's value of a held joint may be from the held value."""


@dataclass(frozen=True)
class MotionRequest:
    """A start and a goal configuration, in the order of the robot's active joints."""

    start: tuple[float, ...]
    """Start configuration [dof]."""
    goal: tuple[float, ...]
    """Goal configuration [dof]."""
    source: str
    """The request file, for messages."""


def load_moveit_request(path: str | Path, description: RobotDescription,
                        held: Mapping[str, float] | None = None) -> MotionRequest:
    """The start and goal of a MoveIt motion-plan request for ``description``'s robot (see the
    module docstring); ``held``: the values of every non-active movable joint (``Robot.fixed``)
    when the URDF is loaded, else only the description's joints are known."""
    path = Path(path)
    source = str(path)
    raw = read_yaml(path)
    if not isinstance(raw, dict):
        raise InputError(f"{source}: expected a MoveIt motion-plan request (a mapping with "
                         f"'start_state' and 'goal_constraints'), got {type(raw).__name__}")
    start = _values(_start_state(raw, source), description, held, source,
                    "start_state.joint_state")
    goal = _values(_goal_constraint(raw, source), description, held, source,
                   "goal_constraints[0].joint_constraints")
    return MotionRequest(start=start, goal=goal, source=source)


def _start_state(raw: dict[str, Any], source: str) -> dict[str, float]:
    """Joint -> value of ``start_state.joint_state``."""
    field = "start_state.joint_state"
    state = raw.get("start_state")
    joints = state.get("joint_state") if isinstance(state, dict) else None
    if not isinstance(joints, dict):
        raise InputError(f"{source}: missing field '{field}' (with 'name' and 'position' "
                         f"lists)")
    names, positions = joints.get("name"), joints.get("position")
    for key, value in (("name", names), ("position", positions)):
        if not isinstance(value, list):
            raise InputError(f"{source}: {field}.{key}: expected a list, got {value!r}")
    if len(names) != len(positions):
        raise InputError(f"{source}: {field}: {len(names)} names but {len(positions)} "
                         f"positions")
    out: dict[str, float] = {}
    for i, (name, value) in enumerate(zip(names, positions, strict=True)):
        _add(out, name, yaml_number(value, f"{source}: {field}.position[{i}]"),
             f"{source}: {field}.name[{i}]")
    return out


def _goal_constraint(raw: dict[str, Any], source: str) -> dict[str, float]:
    """Joint -> value of ``goal_constraints[0].joint_constraints``."""
    goals = raw.get("goal_constraints")
    if not isinstance(goals, list) or not goals:
        raise InputError(f"{source}: missing field 'goal_constraints' (a list with one "
                         f"constraint set)")
    if len(goals) > 1:
        raise InputError(f"{source}: goal_constraints: {len(goals)} alternative goals; only "
                         f"one is supported")
    goal = goals[0]
    field = "goal_constraints[0].joint_constraints"
    if not isinstance(goal, dict) or not isinstance(goal.get("joint_constraints"), list) \
            or not goal["joint_constraints"]:
        raise InputError(f"{source}: missing field '{field}' (a list of joint_name, position)")
    for other in ("position_constraints", "orientation_constraints", "visibility_constraints"):
        if goal.get(other):
            raise InputError(f"{source}: goal_constraints[0].{other}: only joint goals are "
                             f"supported")
    out: dict[str, float] = {}
    for i, item in enumerate(goal["joint_constraints"]):
        where = f"{source}: {field}[{i}]"
        if not isinstance(item, dict) or "joint_name" not in item or "position" not in item:
            raise InputError(f"{where}: expected fields 'joint_name' and 'position', "
                             f"got {item!r}")
        _add(out, item["joint_name"], yaml_number(item["position"], f"{where}.position"),
             f"{where}.joint_name")
    return out


def _add(out: dict[str, float], name: Any, value: float, where: str) -> None:
    if not isinstance(name, str) or not name:
        raise InputError(f"{where}: expected a joint name, got {name!r}")
    if name in out:
        raise InputError(f"{where}: joint {name!r} is given twice")
    out[name] = value


def _values(values: dict[str, float], description: RobotDescription,
            held: Mapping[str, float] | None, source: str, field: str) -> tuple[float, ...]:
    """The active joints' values in order, after checking the other joints named."""
    missing = [j for j in description.joints if j not in values]
    if missing:
        raise InputError(f"{source}: {field}: missing joint(s) {missing} (active joints of "
                         f"{description.source}: {list(description.joints)})")
    fixed = dict(description.fixed) if held is None else {**held, **dict(description.fixed)}
    known = set(description.joints) | set(fixed) | {j for j, _, _ in description.limits}
    for joint, value in values.items():
        if joint in description.joints:
            continue
        if joint not in known:
            if held is None:
                continue  # maybe a joint of the URDF: the caller with the Robot checks it
            raise InputError(f"{source}: {field}: joint {joint!r} is not a joint of "
                             f"{description.source} (active: {list(description.joints)}, "
                             f"held: {sorted(fixed)})")
        if joint in fixed and abs(value - fixed[joint]) > HELD_TOLERANCE:
            raise InputError(f"{source}: {field}: joint {joint!r} = {value!r}, but "
                             f"{description.source} holds it at {fixed[joint]!r}")
    return tuple(values[j] for j in description.joints)
