"""The clearance proof of segments: its motion bound holds, and no contact between check points
escapes it."""

from __future__ import annotations

import numpy as np
import pytest
from robot_fixtures import ROBOTS_DIR, robot_domain

from cspace_geodesic import CSpaceDomain, InputError
from cspace_geodesic.domains.certification import certify_segments
from cspace_geodesic.robot.segment_proof import prove_segments_free


@pytest.mark.parametrize("name", ["planar2", "panda"])
def test_no_point_of_the_arm_moves_farther_than_the_bound(name) -> None:
    domain = robot_domain(name)
    col = domain.robot.collision
    rng = np.random.default_rng(0)
    a = domain.sample_interior(40, rng)
    delta = rng.normal(scale=0.3, size=a.shape)
    # points on each object's bounding sphere (the bound covers the whole sphere)
    dirs = rng.normal(size=(col.motion_radii.shape[0], 8, 3))
    dirs /= np.linalg.norm(dirs, axis=2, keepdims=True)
    filt = col._filter
    local = filt.centers[:, None, :] + (filt.radii[:, None, None] - 1e-6) * dirs  # [M, 8, 3]

    def world(poses: np.ndarray) -> np.ndarray:  # [N, M, 8, 3]
        return np.einsum("nmij,mkj->nmki", poses[..., :3, :3], local) + poses[:, :, None, :3, 3]

    start = world(col.object_poses(a))
    bound = np.abs(delta) @ col.motion_radii.T  # [N, M]
    worst = 0.0
    for t in np.linspace(0.05, 1.0, 20):
        moved = np.linalg.norm(world(col.object_poses(a + t * delta)) - start, axis=3).max(2)
        assert np.all(moved <= t * bound + 1e-9)
        worst = max(worst, float((moved / np.maximum(t * bound, 1e-12)).max()))
    assert worst > 0.3  # the bound is not vacuous: some point comes near it


def _grazed_planar2(tmp_path) -> CSpaceDomain:
    """planar2 with one small sphere that the corners of link 2 just reach at joint 2 = 0: two
    C-space obstacles far thinner than the check resolution, near joint 1 = ±0.022."""
    corner = float(np.hypot(1.8, 0.04))
    radius, depth = 0.005, 1e-4
    (tmp_path / "grazed.toml").write_text(f"""
name = "planar2_grazed"
urdf = "{ROBOTS_DIR / 'planar2.urdf'}"
joints = ["joint1", "joint2"]
goal = "home"
[configurations]
home = [1.5, 0.0]
[[scene.obstacles]]
name = "bead"
type = "sphere"
radius = {radius}
position = [{corner + radius - depth}, 0.0, 0.0]
""")
    return CSpaceDomain.from_toml(tmp_path / "grazed.toml")


def test_a_contact_between_check_points_is_not_certified(tmp_path) -> None:
    domain = _grazed_planar2(tmp_path)
    theta = np.arange(-0.05, 0.05, 1e-5)
    hit = ~domain.contains(np.stack([theta, np.zeros_like(theta)], 1))
    assert hit.any()
    band = theta[hit]
    lower = band[band < 0]
    width = lower.max() - lower.min()
    assert width < 0.5 * domain.resolution, "the sliver must be thinner than the checks"
    # a segment shorter than the resolution whose ends straddle the sliver
    centre = 0.5 * (lower.max() + lower.min())
    a = np.array([[centre - 0.45 * domain.resolution, 0.0]])
    b = np.array([[centre + 0.45 * domain.resolution, 0.0]])
    assert domain.contains(np.concatenate([a, b])).all()
    assert certify_segments(domain, a, b, subdivision=1)[0]  # the points miss it
    assert not certify_segments(domain, a, b, subdivision=64)[0]  # it is there
    assert not prove_segments_free(domain.robot.collision, a, b).free[0]
    assert not certify_segments(domain, a, b, subdivision=1, prove=True)[0]
    # far from the bead the same kind of segment is proven
    far = np.array([[1.0, 0.0]])
    assert prove_segments_free(domain.robot.collision, far, far + [[0.009, 0.0]]).free[0]


@pytest.mark.parametrize("name", ["planar2", "panda"])
def test_proven_segments_are_free_at_a_fine_resolution(name) -> None:
    domain = robot_domain(name)
    rng = np.random.default_rng(1)
    a = domain.sample_interior(150, rng)
    step = rng.normal(size=a.shape)
    b = np.clip(a + 0.1 * step / np.linalg.norm(step, axis=1, keepdims=True), *domain.bounds)
    sampled = certify_segments(domain, a, b, subdivision=1)
    proof = prove_segments_free(domain.robot.collision, a[sampled], b[sampled])
    fine = certify_segments(domain, a[sampled], b[sampled], subdivision=64)
    assert not np.any(proof.free & ~fine)
    assert proof.free.mean() > 0.8  # open space is proven, not refused wholesale
    assert proof.distances > 0 and proof.configurations >= 2 * sampled.sum()


def test_bad_proof_parameters() -> None:
    col = robot_domain("planar2").robot.collision
    with pytest.raises(InputError, match="margin"):
        prove_segments_free(col, np.zeros((1, 2)), np.ones((1, 2)), margin=-1.0)


SLIDE_URDF = """<?xml version="1.0"?>
<robot name="slide">
  <link name="base_link"/>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/><child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/>
  </joint>
  <link name="link1"/>
  <joint name="joint2" type="prismatic">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="0.1 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="0.1" effort="1" velocity="1"/>
  </joint>
  <link name="link2">
    <collision><origin xyz="0 0 0"/><geometry><box size="0.1 0.001 0.01"/></geometry></collision>
  </link>
</robot>
"""


def test_the_bound_uses_the_joint_values_forward_kinematics_uses(tmp_path) -> None:
    """A prismatic joint held at 3.0 (beyond its URDF limit of 0.1) puts the link 3.1 m out:
    the bound must follow the held value, and a thin plate the link sweeps past between two
    check points must not be proven free (found in review: the URDF limit was used)."""
    (tmp_path / "slide.urdf").write_text(SLIDE_URDF)
    (tmp_path / "slide.toml").write_text("""
name = "slide"
urdf = "slide.urdf"
joints = ["joint1"]
goal = "home"
[fixed]
joint2 = 3.0
[configurations]
home = [1.5]
[[scene.obstacles]]
name = "plate"
type = "box"
size = [0.02, 0.001, 0.02]
position = [3.1, 0.0, 0.0]
""")
    domain = CSpaceDomain.from_toml(tmp_path / "slide.toml")
    reach = domain.robot.collision.motion_radii.max()
    assert reach >= 3.1
    a, b = np.array([[-0.0012]]), np.array([[0.0012]])
    assert domain.contains(np.concatenate([a, b])).all()
    assert not domain.contains(np.zeros((1, 1)))[0]
    assert not certify_segments(domain, a, b, subdivision=4, prove=True)[0]
    assert not prove_segments_free(domain.robot.collision, a, b).free[0]


def test_cylinder_pairs_get_the_wider_margin() -> None:
    """A planar2 configuration whose closest pair is link 2 against a post (a cylinder) at
    0.5 mm, every other pair over 1 cm away (found by bisecting from a free configuration
    toward a contact): the proof refuses a segment there with a cylinder margin of 1 mm (the
    one before issue 27's measurement) and proves it with the cylinder margin at 0.1 mm, so
    the cylinder margin is applied, to that pair only; the measured defaults (1 µm) prove it.
    Fails if ``pair_margin`` ignores the cylinders."""
    collision = robot_domain("planar2").robot.collision
    cylinder = collision.pair_has_cylinder()
    assert cylinder.any()  # its posts
    assert not robot_domain("panda").robot.collision.pair_has_cylinder().any()  # meshes, boxes
    q = np.array([[-1.3614298491266532, -0.5358162362010186]])
    n_pair = len(cylinder)
    d = collision.pair_distances(q, np.zeros(n_pair, dtype=int), np.arange(n_pair))
    closest = np.argmin(d)
    assert cylinder[closest] and 4e-4 < d[closest] < 6e-4
    assert np.delete(d, closest).min() > 0.01
    b = q + 1e-9
    assert not prove_segments_free(collision, q, b, margin=1e-4, cylinder_margin=1e-3).free[0]
    assert prove_segments_free(collision, q, b, margin=1e-4, cylinder_margin=1e-4).free[0]
    assert not prove_segments_free(collision, q, b, margin=6e-4, cylinder_margin=0.0).free[0]
    assert prove_segments_free(collision, q, b).free[0]


def test_a_link_origin_is_refused(tmp_path) -> None:
    (tmp_path / "odd.urdf").write_text(SLIDE_URDF.replace(
        '<link name="link1"/>', '<link name="link1"><origin xyz="1 0 0"/></link>'))
    (tmp_path / "odd.toml").write_text('name = "odd"\nurdf = "odd.urdf"\njoints = ["joint1"]\n'
                                       'goal = "home"\n[fixed]\njoint2 = 0.05\n'
                                       '[configurations]\nhome = [1.5]\n')
    with pytest.raises(InputError, match="link 'link1' has an <origin>"):
        CSpaceDomain.from_toml(tmp_path / "odd.toml")


@pytest.mark.parametrize("exact", [True, False])
def test_a_path_s_shared_ends_are_evaluated_once(exact) -> None:
    """Consecutive segments of a path (b[s] = a[s + 1]) share the configuration of their common
    end: the same proof as the segments given in another order, with fewer configurations."""
    domain = robot_domain("planar2")
    rng = np.random.default_rng(7)
    path = np.clip(domain.sample_interior(1, rng) + np.cumsum(
        rng.normal(scale=0.15, size=(60, 2)), axis=0), *domain.bounds)
    a, b = path[:-1], path[1:]
    col = domain.robot.collision
    along = prove_segments_free(col, a, b, exact=exact)
    order = rng.permutation(len(a))
    shuffled = prove_segments_free(col, a[order], b[order], exact=exact)
    np.testing.assert_array_equal(along.free[order], shuffled.free)
    assert 0 < along.free.sum() < len(a)
    assert along.configurations < shuffled.configurations


@pytest.mark.parametrize("name", ["planar2", "panda"])
def test_pieces_cut_into_several_parts_prove_what_halving_proves_in_fewer_rounds(
        name, monkeypatch) -> None:
    """An unproven piece is cut into as many parts as its worst pair needs (up to
    ``MAX_SPLIT``): the same segments proven as by halving (``MAX_SPLIT = 2``), with fewer
    rounds (FK calls) on segments near obstacles, and within the point budget."""
    import cspace_geodesic.robot.segment_proof as proof

    domain = robot_domain(name)
    col = domain.robot.collision
    rng = np.random.default_rng(7)
    near = domain.sample_boundary(300, rng)[0]
    a = np.clip(near + rng.normal(scale=0.03, size=near.shape), *domain.bounds)
    a = a[domain.contains(a)][:150]
    step = rng.normal(size=a.shape)
    b = np.clip(a + step * rng.uniform(0.05, 0.3, (len(a), 1)) / np.linalg.norm(
        step, axis=1, keepdims=True), *domain.bounds)
    calls = []
    poses = type(col).object_poses

    def counted(self, q):
        calls.append(len(q))
        return poses(self, q)

    monkeypatch.setattr(type(col), "object_poses", counted)
    cut = prove_segments_free(col, a, b)
    rounds_cut = len(calls)
    calls.clear()
    monkeypatch.setattr(proof, "MAX_SPLIT", 2)
    halved = prove_segments_free(col, a, b)
    np.testing.assert_array_equal(cut.free, halved.free)
    assert cut.free.any() and not cut.free.all()
    assert rounds_cut < len(calls)
    fast = prove_segments_free(col, a, b, max_halvings=16, exact=False)
    monkeypatch.setattr(proof, "MAX_SPLIT", 8)
    cut_fast = prove_segments_free(col, a, b, max_halvings=16, exact=False).free
    # within a budget of 16 points, cutting into parts proves what halving proves, and may
    # prove a segment that halving runs out of points on (panda: one of 150)
    assert np.all(cut_fast[fast.free])
    monkeypatch.setattr(proof, "MAX_SPLIT", 2)
    more = prove_segments_free(col, a, b, max_halvings=4096, exact=False).free
    assert np.all(more[cut_fast])  # what the cut proved, halving proves with more points
