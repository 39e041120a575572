"""The robot TOML's trajectory limits: ``[limits] acceleration`` (and an optional ``velocity``)
per joint, read with the URDF's velocities by ``robot_limits``; a missing or non-positive value
is refused naming the joint."""

import pytest
from robot_fixtures import ROBOTS_DIR

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.core.toml_fields import read_toml
from cspace_geodesic.planning.trajectory import robot_limits
from cspace_geodesic.robot.arm import Robot
from cspace_geodesic.robot.description import robot_description_from_mapping


def planar2(limits: dict) -> dict:
    raw = read_toml(ROBOTS_DIR / "planar2.toml")
    return {**raw, "limits": limits}


@pytest.mark.parametrize("name", ["planar2", "panda", "panda_mbm", "ur5"])
def test_every_shipped_robot_states_its_limits(name):
    robot = Robot.from_toml(ROBOTS_DIR / f"{name}.toml")
    limits = robot_limits(robot)
    assert limits.joints == robot.config.joints
    urdf = [robot.model.urdf.joint_map[j].limit.velocity for j in robot.config.joints]
    assert limits.velocity == tuple(urdf)  # the URDF's, none overridden
    assert all(a > 0 for a in limits.acceleration)


def test_velocity_override_and_round_trip():
    d = robot_description_from_mapping(planar2({"acceleration": [3.0, 4.0],
                                                "velocity": [0.5, 0.25]}), ROBOTS_DIR, "x.toml")
    assert d.acceleration == (3.0, 4.0) and d.velocity == (0.5, 0.25)
    again = robot_description_from_mapping(d.to_mapping(), ROBOTS_DIR, "x.toml")
    assert again.acceleration == d.acceleration and again.velocity == d.velocity
    limits = robot_limits(Robot(d))
    assert limits.velocity == (0.5, 0.25) and limits.acceleration == (3.0, 4.0)


@pytest.mark.parametrize(("limits", "message"), [
    ({"acceleration": [2.0, 0.0]}, "limit of joint 'joint2' must be > 0"),
    ({"acceleration": [2.0, -1.0]}, "limit of joint 'joint2' must be > 0"),
    ({"acceleration": [2.0]}, "limits.acceleration (one value per joint in 'joints'): "
                              "expected a list of 2 numbers"),
    ({"velocity": [0.0, 1.0], "acceleration": [1.0, 1.0]}, "limit of joint 'joint1' must be > 0"),
    ({"acceleration": "fast"}, "limits.acceleration"),
])
def test_bad_limits_are_refused_naming_the_joint(limits, message):
    with pytest.raises(InputError, match=None) as err:
        robot_description_from_mapping(planar2(limits), ROBOTS_DIR, "x.toml")
    assert message in str(err.value)


def test_a_missing_acceleration_is_refused_when_a_trajectory_is_asked_for():
    robot = Robot(robot_description_from_mapping(planar2({}), ROBOTS_DIR, "x.toml"))
    with pytest.raises(InputError, match="x.toml: no acceleration limit for joint 'joint1'"):
        robot_limits(robot)


def test_a_checkpoint_without_limits_takes_them_from_its_toml():
    """A field saved before ``[limits] acceleration`` existed has none in its robot: the limits
    come from the TOML it was built from while that describes the same free space; without one,
    the error says to pass --robot."""
    from cspace_geodesic.domains.cspace import CSpaceDomain
    from cspace_geodesic.planning.trajectory import domain_limits

    old = Robot(robot_description_from_mapping(planar2({}), ROBOTS_DIR, "checkpoint"))
    limits = domain_limits(CSpaceDomain(old, config_path=str(ROBOTS_DIR / "planar2.toml")))
    assert limits.acceleration == (2.0, 2.0) and limits.velocity == (1.0, 1.0)
    with pytest.raises(InputError, match="--robot ROBOT.toml"):
        domain_limits(CSpaceDomain(old))
    with pytest.raises(InputError, match="--robot ROBOT.toml"):  # another free space
        domain_limits(CSpaceDomain(old, config_path=str(ROBOTS_DIR / "ur5.toml")))
