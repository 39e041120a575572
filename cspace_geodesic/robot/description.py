"""Robot configuration files (TOML): URDF, active joints, limits, SRDF, scene, goal, poses.

::

    name = "panda"
    urdf = "example-robot-data:panda_description/urdf/panda.urdf"   # or a path beside this file
    srdf = "example-robot-data:panda_description/srdf/panda.srdf"   # optional
    joints = ["panda_joint1", ..., "panda_joint7"]                  # active joints, in order
    goal = "in_slot"                                       # a named configuration, or values

    [fixed]            # other movable joints, held at these values (default 0, clipped to limits)
    panda_finger_joint1 = 0.02

    [limits]           # optional overrides of the URDF limits, [lower, upper]
    panda_joint1 = [-2.0, 2.0]
    acceleration = [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0]  # rad/s², one per joint: needed
    velocity = [2.0, ...]   # optional, rad/s, one per joint (default: the URDF's) for trajectories

    [configurations]
    ready = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]

    [scene]            # file = "scene.toml" and/or inline [[scene.obstacles]] (see robot/scene.py)

Whether the limits hold the goal and whether it is collision-free is checked when the robot is
built (``Robot``), since that needs the URDF and FCL.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.core.toml_fields import (
    as_number,
    as_vector,
    check_keys,
    get_str,
    get_table,
    read_toml,
)
from cspace_geodesic.robot.resources import resolve_resource
from cspace_geodesic.robot.scene import Obstacle, parse_scene

_KEYS = {"name", "urdf", "srdf", "joints", "goal", "fixed", "limits", "configurations", "scene"}


@dataclass(frozen=True)
class RobotDescription:
    """Everything that defines a robot's configuration space."""

    name: str
    """Robot name, used in reports and cache keys."""
    urdf: Path
    """Resolved URDF file."""
    srdf: Path | None
    """Resolved SRDF file whose disabled collision pairs are skipped, or None."""
    urdf_ref: str
    """The URDF as the config names it (``example-robot-data:...`` or a path relative to
    ``base_dir``): what metadata stores, resolved again at load."""
    srdf_ref: str | None
    """The SRDF as the config names it, or None."""
    base_dir: Path
    """The folder relative references are relative to (the config file's)."""
    joints: tuple[str, ...]
    """Active joints, in the order of a configuration vector."""
    fixed: tuple[tuple[str, float], ...]
    """Other joints held at a value, as (name, value) pairs."""
    limits: tuple[tuple[str, float, float], ...]
    """Limit overrides as (joint, lower, upper)."""

    goal: tuple[float, ...]
    """Default goal configuration, one value per active joint."""
    configurations: tuple[tuple[str, tuple[float, ...]], ...]
    """Named configurations as (name, values)."""
    obstacles: tuple[Obstacle, ...]
    """The scene."""
    source: str
    """Where the config came from (a path), for messages."""
    acceleration: tuple[float, ...] | None = None
    """Largest |q̈| per active joint (``[limits] acceleration``), for trajectories; None: not
    given (a trajectory is then refused, naming the joint)."""
    velocity: tuple[float, ...] | None = None
    """Largest |q̇| per active joint (``[limits] velocity``); None: the URDF's."""

    @property
    def dof(self) -> int:
        """Number of active joints."""
        return len(self.joints)

    def named(self, name: str) -> tuple[float, ...]:
        """A named configuration, or an InputError listing the names."""
        table = dict(self.configurations)
        if name not in table:
            raise InputError(f"{self.source}: no configuration named {name!r}; known: "
                             f"{sorted(table)}")
        return table[name]

    def to_mapping(self) -> dict[str, Any]:
        """A TOML-shaped mapping that ``robot_description_from_mapping`` reads back with the
        same ``base_dir``: files referred to as the config did (``example-robot-data:...`` or
        relative to ``base_dir``), the scene inline. Stored in checkpoint metadata."""
        out: dict[str, Any] = {
            "name": self.name, "urdf": self.urdf_ref, "joints": list(self.joints),
            "goal": list(self.goal), "fixed": dict(self.fixed),
            "limits": {**{j: [lo, hi] for j, lo, hi in self.limits},
                       **({"acceleration": list(self.acceleration)} if self.acceleration
                          else {}),
                       **({"velocity": list(self.velocity)} if self.velocity else {})},
            "configurations": {k: list(v) for k, v in self.configurations},
            "scene": {"obstacles": [o.to_mapping() for o in self.obstacles]},
        }
        if self.srdf_ref is not None:
            out["srdf"] = self.srdf_ref
        return out


def load_robot_description(path: str | Path) -> RobotDescription:
    """Read and validate a robot TOML; paths inside are relative to its folder."""
    path = Path(path)
    if path.suffix.lower() != ".toml":
        raise InputError(f"{path}: expected a robot config ending in .toml")
    return robot_description_from_mapping(read_toml(path), path.resolve().parent, str(path))


def robot_description_from_mapping(raw: dict[str, Any], base_dir: Path,
                                   source: str) -> RobotDescription:
    """Validate a parsed robot TOML (see the module docstring); relative file references are
    relative to ``base_dir``."""
    check_keys(raw, _KEYS, source)
    name = get_str(raw, "name", source)
    urdf_ref = get_str(raw, "urdf", source)
    srdf_ref = get_str(raw, "srdf", source) if "srdf" in raw else None
    urdf = resolve_resource(urdf_ref, base_dir, f"{source}: urdf")
    srdf = None if srdf_ref is None else resolve_resource(srdf_ref, base_dir, f"{source}: srdf")
    joints = raw.get("joints")
    if not isinstance(joints, list) or not joints or not all(
            isinstance(j, str) and j for j in joints):
        raise InputError(f"{source}: field 'joints' must be a non-empty list of joint names, "
                         f"got {joints!r}")
    if len(set(joints)) != len(joints):
        raise InputError(f"{source}: field 'joints' repeats a joint: {joints}")
    dof = len(joints)
    fixed = tuple((str(k), as_number(v, f"{source}: fixed.{k}"))
                  for k, v in get_table(raw, "fixed", source).items())
    both = sorted(set(joints) & {k for k, _ in fixed})
    if both:
        raise InputError(f"{source}: joint(s) {both} are both active and fixed")
    limits = []
    table = dict(get_table(raw, "limits", source))
    rates = {key: _joint_rates(table.pop(key), joints, f"{source}: limits.{key}")
             for key in ("acceleration", "velocity") if key in table}
    for joint, value in table.items():
        lo, hi = as_vector(value, 2, f"{source}: limits.{joint} [lower, upper]")
        if not lo < hi:
            raise InputError(f"{source}: limits.{joint}: lower {lo} must be below upper {hi}")
        limits.append((str(joint), lo, hi))
    configurations = tuple(
        (str(k), as_vector(v, dof, f"{source}: configurations.{k} (one value per joint in "
                                   f"'joints')"))
        for k, v in get_table(raw, "configurations", source).items())
    cfg_map = dict(configurations)
    goal_raw = raw.get("goal")
    if isinstance(goal_raw, str):
        if goal_raw not in cfg_map:
            raise InputError(f"{source}: goal {goal_raw!r} is not a named configuration; known: "
                             f"{sorted(cfg_map)}")
        goal = cfg_map[goal_raw]
    elif goal_raw is None:
        raise InputError(f"{source}: missing field 'goal' (a configuration name or values)")
    else:
        goal = as_vector(goal_raw, dof, f"{source}: goal (one value per joint in 'joints')")
    obstacles = parse_scene(get_table(raw, "scene", source), base_dir, f"{source}: scene")
    return RobotDescription(name=name, urdf=urdf, srdf=srdf, urdf_ref=urdf_ref,
                            srdf_ref=srdf_ref, base_dir=base_dir, joints=tuple(joints),
                            fixed=fixed, limits=tuple(limits), goal=goal,
                            configurations=configurations, obstacles=obstacles, source=source,
                            acceleration=rates.get("acceleration"),
                            velocity=rates.get("velocity"))


def _joint_rates(value: Any, joints: list[str], where: str) -> tuple[float, ...]:
    """A per-joint limit (``[limits] acceleration`` or ``velocity``): one number > 0 per
    active joint, in the order of ``joints``; an InputError names the joint otherwise."""
    values = as_vector(value, len(joints), f"{where} (one value per joint in 'joints')")
    for joint, v in zip(joints, values, strict=True):
        if not v > 0:
            raise InputError(f"{where}: the limit of joint {joint!r} must be > 0, got {v}")
    return values
