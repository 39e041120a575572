"""Stage 1, a robot arm: its description (the robot TOML: URDF, SRDF, joints, limits, goal,
scene), resource resolution (``example-robot-data:`` and ``package://``), the URDF model
(yourdfpy), batched kinematics (pytorch-kinematics), the scene, FCL collision and its sphere
broad phase, the motion bound and the segment proof. Imports only ``core``."""

from cspace_geodesic.core.lazy import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "RobotDescription": "description", "load_robot_description": "description",
    "Robot": "arm", "Obstacle": "scene", "parse_scene": "scene",
    "Kinematics": "kinematics", "RobotCollision": "collision", "Clearance": "collision",
    "UrdfModel": "urdf_model", "load_urdf_model": "urdf_model",
    "prove_segments_free": "segment_proof", "resolve_resource": "resources",
})
