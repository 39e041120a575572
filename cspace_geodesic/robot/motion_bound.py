"""How far any point of a robot's collision object can move when the joints move.

For a collision object on link L and an active joint j, ``R[m, j]`` bounds ‖∂p/∂q_j‖ over every
point p of the object and every configuration: a revolute joint moves p at most by the
distance from p to its axis, bounded by the distance to the joint's origin, which the URDF
chain bounds by the norms of the fixed offsets below the joint plus the object's bounding
sphere; a prismatic joint moves p by |Δq_j|. So along a straight joint-space segment
a → b every point of object m moves at most ``|b − a| @ R[m]`` (metres): the bound that lets
clearance at the endpoints prove a whole segment free (robot/segment_proof.py).
"""

from __future__ import annotations

import numpy as np

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.robot.urdf_model import UrdfModel


def object_motion_radii(model: UrdfModel, active: tuple[str, ...], travel: dict[str, float],
                        links: list[str], origins: np.ndarray, centers: np.ndarray,
                        radii: np.ndarray) -> np.ndarray:
    """``R`` [M, dof] for M collision objects, each on ``links[m]`` with pose ``origins[m]``
    [4, 4] in its link frame and a bounding sphere (``centers[m]`` [3] in the object frame,
    ``radii[m]``). ``travel``: the largest |value| forward kinematics gives each prismatic
    joint (from the configured limits of an active joint, the held value of a fixed one; not
    the URDF's limits, which a config may widen). Joints that are not active are fixed (a
    mimic of an active joint moves with it); planar and floating joints are refused."""
    parent_joint = {j.child: j for j in model.urdf.robot.joints}
    index = {name: k for k, name in enumerate(active)}
    out = np.zeros((len(links), len(active)))
    for m, link in enumerate(links):
        c = origins[m, :3, :3] @ centers[m] + origins[m, :3, 3]
        reach = float(np.linalg.norm(c) + radii[m])  # from the link frame's origin
        while link in parent_joint:
            joint = parent_joint[link]
            if joint.type in ("planar", "floating"):
                raise InputError(f"{model.path}: joint {joint.name!r} is {joint.type}; the "
                                 f"motion bound covers revolute and prismatic joints only")
            rate = reach if joint.type in ("revolute", "continuous") else 1.0
            if joint.type != "fixed":
                if joint.name in index:
                    out[m, index[joint.name]] += rate
                mimic = joint.mimic
                if mimic is not None and mimic.joint in index:
                    out[m, index[mimic.joint]] += abs(float(mimic.multiplier or 1.0)) * rate
            if joint.type == "prismatic":
                if joint.name not in travel:
                    raise InputError(f"{model.path}: no value range for prismatic joint "
                                     f"{joint.name!r}")
                reach += abs(float(travel[joint.name]))
            origin = joint.origin if joint.origin is not None else np.eye(4)
            reach += float(np.linalg.norm(np.asarray(origin)[:3, 3]))
            link = joint.parent
    return out
