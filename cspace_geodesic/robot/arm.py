"""A robot built from its config: URDF model, kinematics, joint limits, collision geometry."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cspace_geodesic.core.errors import InputError, as_points
from cspace_geodesic.robot.collision import RobotCollision
from cspace_geodesic.robot.description import RobotDescription, load_robot_description
from cspace_geodesic.robot.kinematics import Kinematics
from cspace_geodesic.robot.urdf_model import load_urdf_model, srdf_disabled_pairs


class Robot:
    """An arm in its scene: FK, limits [2, dof], ``in_collision`` and clearance (coal)."""

    def __init__(self, config: RobotDescription) -> None:
        self.config = config
        self.model = load_urdf_model(config.urdf)
        movable = self.model.movable_joints()
        for joint in (*config.joints, *(j for j, _ in config.fixed),
                      *(j for j, _, _ in config.limits)):
            if joint not in movable:
                raise InputError(f"{config.source}: unknown joint {joint!r}; the movable joints "
                                 f"of {config.urdf.name} are {movable}")
        overrides = {j: (lo, hi) for j, lo, hi in config.limits}
        limits = []
        for joint in config.joints:
            lim = overrides.get(joint) or self.model.joint_limits(joint)
            if lim is None:
                raise InputError(f"{config.source}: joint {joint!r} has no limits in the URDF; "
                                 f"give them as limits.{joint} = [lower, upper]")
            limits.append(lim)
        self.limits = np.array(limits, dtype=np.float64).T
        """Joint limits [2, dof]: lower row, upper row."""
        fixed = dict(config.fixed)
        for joint in movable:
            if joint not in config.joints and joint not in fixed:
                lim = self.model.joint_limits(joint)
                fixed[joint] = 0.0 if lim is None else float(np.clip(0.0, *lim))
        mimics = {j.name: j.mimic.joint for j in self.model.urdf.robot.joints if j.mimic}
        followers = sorted(j for j, src in mimics.items()
                           if src in config.joints and j not in config.joints)
        if followers:  # FK would hold them still while the motion bound moves them
            raise InputError(f"{config.source}: joint(s) {followers} of {config.urdf.name} "
                             f"mimic an active joint ({[mimics[j] for j in followers]}); "
                             f"forward kinematics here does not follow <mimic>, so such a "
                             f"robot is refused: hold the followed joint in [fixed], or remove "
                             f"the <mimic> from the URDF")
        for joint, source in mimics.items():  # pytorch-kinematics does not follow <mimic>
            if source in fixed and joint not in config.joints:
                m = self.model.urdf.joint_map[joint].mimic
                fixed[joint] = fixed[source] * (m.multiplier or 1.0) + (m.offset or 0.0)
        self.fixed = fixed
        """Values of every non-active movable joint."""
        self.kinematics = Kinematics(config.urdf, config.joints, fixed)
        links = {link.name for link in self.model.urdf.robot.links}
        disabled = srdf_disabled_pairs(config.srdf, links) if config.srdf else set()
        travel = {j: float(np.abs(self.limits[:, k]).max()) for k, j in enumerate(config.joints)}
        travel.update({j: abs(float(v)) for j, v in fixed.items()})
        self.collision = RobotCollision(self.model, self.kinematics, config.obstacles, disabled,
                                        travel, fixed)
        if self.collision.static_collisions:
            raise InputError(f"{config.source}: the scene collides with links that no active "
                             f"joint moves, in every configuration: "
                             f"{self.collision.static_collisions}")
        self.goal = np.array(config.goal, dtype=np.float64)
        """Default goal [dof]."""
        problem = self.why_not_free(self.goal)
        if problem:
            raise InputError(f"{config.source}: goal {self.goal.tolist()} is not free: {problem}")

    @classmethod
    def from_toml(cls, path: str | Path) -> Robot:
        """Load and build a robot from its TOML config."""
        return cls(load_robot_description(path))

    def resource_files(self) -> list[Path]:
        """Every file the robot is built from: URDF, SRDF, link and obstacle meshes."""
        files = {self.config.urdf, *(s.mesh_file for s in self.model.shapes if s.mesh_file)}
        if self.config.srdf is not None:
            files.add(self.config.srdf)
        files |= {Path(o.mesh_file) for o in self.config.obstacles if o.mesh_file}
        return sorted(Path(f) for f in files)

    @property
    def name(self) -> str:
        return self.config.name

    @property
    def dof(self) -> int:
        return self.config.dof

    def within_limits(self, q: np.ndarray) -> np.ndarray:
        """q [N, dof] -> bool [N]: every joint inside its closed interval."""
        q = as_points(q, self.dof, "configurations")
        return np.all((q >= self.limits[0]) & (q <= self.limits[1]), axis=1)

    def why_not_free(self, q: np.ndarray) -> str | None:
        """None when q [dof] is within limits and collision-free, else a sentence why not."""
        q = as_points(q, self.dof, "configuration")[0]
        for k, joint in enumerate(self.config.joints):
            lo, hi = self.limits[:, k]
            if not lo <= q[k] <= hi:
                return f"joint {joint!r} = {q[k]:g} is outside its limits [{lo:g}, {hi:g}]"
        pairs = self.collision.colliding_pairs(q)
        if pairs:
            return "; ".join(f"link {a!r} collides with "
                             f"{'link' if b in self.collision.links else 'obstacle'} {b!r}"
                             for a, b in pairs)
        return None
