"""Stage 1, a robot arm: its description (the robot TOML: URDF, SRDF, joints, limits, goal,
scene), MoveIt planning scenes and motion-plan requests (YAML), resource resolution
(``example-robot-data:`` and ``package://``), the URDF model (yourdfpy), batched kinematics
(pytorch-kinematics), the scene, FCL collision and its sphere broad phase, the covering
spheres of every collision shape and their torch checker (certification's level before FCL),
the motion bound and the segment proof. Imports only ``core``."""

from cspace_geodesic.core.lazy import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "RobotDescription": "description", "load_robot_description": "description",
    "Robot": "arm", "Obstacle": "obstacle", "parse_scene": "scene",
    "Kinematics": "kinematics", "RobotCollision": "collision", "Clearance": "collision",
    "UrdfModel": "urdf_model", "load_urdf_model": "urdf_model",
    "prove_segments_free": "segment_proof", "resolve_resource": "resources",
    "load_moveit_scene": "moveit_scene", "obstacles_from_moveit": "moveit_scene",
    "MotionRequest": "moveit_request", "load_moveit_request": "moveit_request",
    "ShapeSpheres": "link_spheres", "shape_spheres": "link_spheres",
    "check_containment": "link_spheres", "SphereChecker": "sphere_checker",
    "ScenePrimitive": "sphere_checker",
})
