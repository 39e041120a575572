import numpy as np
import pytest
import yourdfpy
from robot_fixtures import ROBOT_NAMES, robot_domain


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_fk_matches_yourdfpy(name):
    robot = robot_domain(name).robot
    urdf = yourdfpy.URDF.load(str(robot.config.urdf), load_meshes=False,
                              load_collision_meshes=False)
    rng = np.random.default_rng(0)
    q = rng.uniform(robot.limits[0], robot.limits[1], size=(10, robot.dof))
    links = [link.name for link in urdf.robot.links]
    poses = robot.kinematics.link_poses(q, links)  # [N, L, 4, 4]
    for n in range(len(q)):
        cfg = {j: robot.fixed[j] for j in urdf.actuated_joint_names if j in robot.fixed}
        cfg.update(dict(zip(robot.config.joints, q[n], strict=True)))
        urdf.update_cfg(cfg)
        for k, link in enumerate(links):
            expected = urdf.get_transform(link, urdf.base_link)
            # pytorch-kinematics parses the URDF origins in float32 before casting: ~1e-8 m
            np.testing.assert_allclose(poses[n, k], expected, rtol=0, atol=1e-6, err_msg=link)


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_point_jacobian_matches_finite_differences(name):
    robot = robot_domain(name).robot
    kin = robot.kinematics
    rng = np.random.default_rng(1)
    q = rng.uniform(robot.limits[0], robot.limits[1], size=(4, robot.dof))
    link = robot.collision.links[-1]
    local = rng.normal(scale=0.1, size=(4, 3))
    jac = kin.point_jacobian(q, link, local)
    assert jac.shape == (4, 3, robot.dof) and jac.dtype == np.float64

    def world(qq):
        t = kin.link_poses(qq, [link])[:, 0]
        return np.einsum("nij,nj->ni", t[:, :3, :3], local) + t[:, :3, 3]

    h = 1e-6
    for k in range(robot.dof):
        e = np.zeros(robot.dof)
        e[k] = h
        fd = (world(q + e) - world(q - e)) / (2 * h)
        np.testing.assert_allclose(jac[:, :, k], fd, atol=1e-7)
