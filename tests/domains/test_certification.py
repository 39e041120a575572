"""The one certification (domains/certification.py): finer than the Domain's resolution it is
the Domain's check at that resolution; a Domain without a resolution is certified exactly; a
Domain's proof refuses what the points miss; paths are cut at their first refused segment."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cspace_geodesic import CSpaceDomain, InputError, load_domain
from cspace_geodesic.domains.base import Domain, rejection_sample, sampled_segment_valid
from cspace_geodesic.domains.certification import (
    certify_segments,
    first_invalid_segment,
    first_invalid_segments,
)
from cspace_geodesic.samples.bank import SampleBank
from cspace_geodesic.samples.banked_domain import BankedDomain

ROBOTS = "robots"


@pytest.fixture(scope="module")
def planar2() -> CSpaceDomain:
    return CSpaceDomain.from_toml(f"{ROBOTS}/planar2.toml")


def test_subdivision_equals_a_finer_domain(planar2) -> None:
    rng = np.random.default_rng(0)
    a = planar2.sample_interior(300, rng)
    b = a + rng.normal(scale=0.4, size=a.shape)
    b = np.clip(b, *planar2.bounds)
    fine = CSpaceDomain(planar2.robot, resolution=planar2.resolution / 4)
    np.testing.assert_array_equal(certify_segments(planar2, a, b, 1), planar2.segment_valid(a, b))
    cert = certify_segments(planar2, a, b, 4)
    # a segment cut into pieces <= resolution/4 is checked at least as densely as the finer
    # domain checks it: nothing the finer domain rejects is certified
    assert not np.any(cert & ~fine.segment_valid(a, b))
    assert np.any(~cert) and np.any(cert)


def test_polygons_use_their_exact_check_and_bad_subdivision() -> None:
    domain = load_domain("non_convex")
    a = np.array([[-0.5, 0.5], [0.5, 0.5]])
    b = np.array([[0.5, 0.5], [0.5, -0.5]])
    np.testing.assert_array_equal(certify_segments(domain, a, b), domain.segment_valid(a, b))
    with pytest.raises(InputError, match="subdivision"):
        certify_segments(domain, a, b, 0)


class Walled(Domain):
    """The square [-1, 1]² minus a wall 1e-4 thick (x in [0, 1e-4], |y| <= 0.5); segments are
    checked exactly (no resolution): a segment is refused when it meets the wall's box."""

    name = "walled"
    wall = np.array([[0.0, -0.5], [1e-4, 0.5]])

    @property
    def dim(self) -> int:
        return 2

    @property
    def bounds(self) -> np.ndarray:
        return np.array([[-1.0, -1.0], [1.0, 1.0]])

    def contains(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=np.float64)
        in_box = np.all(np.abs(x) <= 1.0, axis=1)
        return in_box & ~np.all((x >= self.wall[0]) & (x <= self.wall[1]), axis=1)

    def segment_valid(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        # Liang–Barsky: clip each segment a + t (b - a), t in [0, 1], to the wall's box
        d = b - a
        lo, hi = np.zeros(len(a)), np.ones(len(a))
        with np.errstate(divide="ignore", invalid="ignore"):
            for k in range(2):
                low = (self.wall[0, k] - a[:, k]) / d[:, k]
                high = (self.wall[1, k] - a[:, k]) / d[:, k]
                along = d[:, k] == 0  # parallel to this side: inside its slab or never
                inside = (a[:, k] >= self.wall[0, k]) & (a[:, k] <= self.wall[1, k])
                lo = np.maximum(lo, np.where(along, np.where(inside, 0.0, 2.0),
                                             np.minimum(low, high)))
                hi = np.minimum(hi, np.where(along, 1.0, np.maximum(low, high)))
        return (lo > hi) & self.contains(a) & self.contains(b)

    def sample_interior(self, n: int, rng: np.random.Generator) -> np.ndarray:
        return rejection_sample(self, n, rng)

    def sample_boundary(self, n: int, rng: np.random.Generator):
        raise NotImplementedError

    @property
    def resolution(self) -> float | None:
        return None  # segment_valid is exact

    def prove_segments(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return np.ones(len(a), dtype=bool)  # nothing to prove after an exact check

    def to_metadata(self, folder=None) -> dict:
        return {"kind": "walled"}


class SampledWalled(Walled):
    """The same space, but checked at points ``resolution`` apart (and proven only if
    ``proves``: then by the exact check)."""

    def __init__(self, proves: bool) -> None:
        self.proves = proves

    @property
    def resolution(self) -> float:
        return 0.01

    def segment_valid(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return sampled_segment_valid(self, a, b, self.resolution)

    def prove_segments(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return Walled.segment_valid(self, a, b) if self.proves else super().prove_segments(a, b)


# through the wall, with points 0.0025 apart at x = -0.1003 + 0.0025 k: none lands on the wall
THROUGH = (np.array([[-0.1003, 0.0]]), np.array([[0.0997, 0.0]]))
BESIDE = (np.array([[-0.1003, 0.7]]), np.array([[0.0997, 0.7]]))


def test_a_domain_without_resolution_is_certified_exactly() -> None:
    dom = Walled()
    assert dom.resolution is None
    a, b = np.concatenate([THROUGH[0], BESIDE[0]]), np.concatenate([THROUGH[1], BESIDE[1]])
    for subdivision in (1, 4, 64):
        for prove in (False, True):
            assert certify_segments(dom, a, b, subdivision, prove).tolist() == [False, True]
    path = np.array([[-0.5, 0.7], [-0.1003, 0.0], [0.0997, 0.0], [0.5, 0.0]])
    assert first_invalid_segment(dom, path) == 1
    assert first_invalid_segment(dom, path[2:]) is None and first_invalid_segment(dom, path[:1]) \
        is None


def test_a_sampled_domain_is_certified_at_its_resolution_and_by_its_proof() -> None:
    unproven, proven = SampledWalled(proves=False), SampledWalled(proves=True)
    for dom in (unproven, proven):
        # the points (0.01 apart, then 0.0025) miss the wall
        assert certify_segments(dom, *THROUGH, subdivision=1)[0]
        assert certify_segments(dom, *THROUGH, subdivision=4)[0]
        assert certify_segments(dom, *BESIDE, subdivision=4, prove=True)[0]
    assert certify_segments(unproven, *THROUGH, subdivision=4, prove=True)[0]  # nothing proves
    assert not certify_segments(proven, *THROUGH, subdivision=4, prove=True)[0]
    # a path certified in waves gives the path-by-path answer
    paths = [np.array([[-0.5, 0.0], *THROUGH[0], *THROUGH[1]]), np.array([*BESIDE[0], *BESIDE[1]]),
             np.array([[0.5, 0.5]])]
    for wave in (1, 2, 32):
        assert first_invalid_segments(proven, paths, wave, 4, True) == [1, None, None]
        assert first_invalid_segments(unproven, paths, wave, 4, True) == [None, None, None]
    with pytest.raises(InputError, match="wave"):
        first_invalid_segments(proven, paths, 0)


def test_a_path_through_an_obstacle_is_refused(planar2) -> None:
    # a straight joint-space line through the box (the start of test_robot_collision's q)
    path = np.array([[0.0, 0.0], [0.4, 0.1], [0.8, 0.2], [1.2, 0.3]])
    assert not planar2.contains(path[2:3])[0]
    for subdivision, prove in ((1, False), (4, False), (4, True)):
        bad = first_invalid_segment(planar2, path, subdivision, prove)
        assert bad == 1, (subdivision, prove)
        assert first_invalid_segments(planar2, [path, path[:2]], 1, subdivision, prove) == \
            [1, first_invalid_segment(planar2, path[:2], subdivision, prove)]
    polygon = load_domain("non_convex")
    assert first_invalid_segment(polygon, np.array([[-0.5, 0.5], [0.5, 0.5], [0.5, -0.5]])) == \
        int(np.flatnonzero(~polygon.segment_valid(np.array([[-0.5, 0.5], [0.5, 0.5]]),
                                                  np.array([[0.5, 0.5], [0.5, -0.5]])))[0])


def test_banked_domain_certifies_as_its_robot(planar2) -> None:
    bank = SampleBank(free=planar2.sample_interior(4, np.random.default_rng(0)),
                      boundary=np.zeros((1, 2)), normals=np.ones((1, 2)),
                      on_limits=np.zeros(1, bool), rates=np.zeros(1), path=Path("unused.npz"),
                      from_cache=False,
                      seconds_free=0.0, seconds_boundary=0.0)
    banked = BankedDomain(planar2, bank)
    assert banked.resolution == planar2.resolution
    rng = np.random.default_rng(1)
    a = planar2.sample_interior(50, rng)
    b = np.clip(a + rng.normal(scale=0.3, size=a.shape), *planar2.bounds)
    np.testing.assert_array_equal(certify_segments(banked, a, b, 4, True),
                                  certify_segments(planar2, a, b, 4, True))
    assert banked.why_not_free([0.8, 0.2]) == planar2.why_not_free([0.8, 0.2])
    assert banked.proof_suffices and planar2.proof_suffices


def test_a_proof_that_suffices_replaces_the_points(planar2, monkeypatch) -> None:
    """A robot's proof checks every pair the points do: with ``prove`` the certification
    checks the ends and the proof only, and accepts exactly what points then proof accept."""
    import cspace_geodesic.domains.certification as certification

    rng = np.random.default_rng(5)
    a = planar2.sample_interior(300, rng)
    b = np.clip(a + rng.normal(scale=0.3, size=a.shape), *planar2.bounds)
    a[:20] = b[20:40]  # some segments start in collision
    ends = planar2.contains(a) & planar2.contains(b)
    points = sampled_segment_valid(planar2, a, b, planar2.resolution / 4)
    both = points.copy()
    both[points] = planar2.prove_segments(a[points], b[points])
    assert (~ends).any() and both.any() and not both.all()
    paths = [np.concatenate([a[k:k + 1], np.clip(a[k] + np.cumsum(
        rng.normal(scale=0.08, size=(n, 2)), axis=0), *planar2.bounds)])
        for k, n in enumerate((1, 5, 20, 40, 40, 60))]
    expected = []
    for p in paths:
        ok = sampled_segment_valid(planar2, p[:-1], p[1:], planar2.resolution / 4)
        ok[ok] = planar2.prove_segments(p[:-1][ok], p[1:][ok])
        expected.append(int(np.flatnonzero(~ok)[0]) if (~ok).any() else None)
    assert None in expected and any(e is not None and e > 0 for e in expected)

    def no_points(*args, **kwargs):
        raise AssertionError("the points were checked")

    monkeypatch.setattr(certification, "sampled_segment_valid", no_points)
    np.testing.assert_array_equal(certify_segments(planar2, a, b, 4, True), both)
    assert [first_invalid_segment(planar2, p, 4, True) for p in paths] == expected
    assert first_invalid_segments(planar2, paths, 7, 4, True) == expected
    with pytest.raises(AssertionError, match="points"):
        certify_segments(planar2, a, b, 4, False)


def test_a_domain_that_does_not_say_what_it_certifies_cannot_be_built() -> None:
    """A view that forgets to forward ``resolution`` or ``prove_segments`` would be certified
    exactly (1x point checks) or unproven without a word; it is a TypeError instead."""

    class NoResolution(Walled):
        resolution = Domain.resolution

    class NoProof(Walled):
        prove_segments = Domain.prove_segments

    for cls in (NoResolution, NoProof):
        with pytest.raises(TypeError, match="abstract"):
            cls()


def test_screened_points_and_first_refused_segment_are_the_unscreened_ones(planar2) -> None:
    """Every ``screen``-th point first, then the others: the same answers as all points at
    once; and the first refused segment of a path (which skips the proof of the segments
    after the first one the points refuse) is the first False of ``certify_segments``."""
    rng = np.random.default_rng(3)
    a = planar2.sample_interior(200, rng)
    b = np.clip(a + rng.normal(scale=0.3, size=a.shape), *planar2.bounds)
    every = sampled_segment_valid(planar2, a, b, planar2.resolution / 4)
    assert every.any() and not every.all()
    for screen in (2, 4, 7, 1000):
        np.testing.assert_array_equal(
            sampled_segment_valid(planar2, a, b, planar2.resolution / 4, screen), every)
        for prove in (False, True):
            np.testing.assert_array_equal(certify_segments(planar2, a, b, 4, prove, screen),
                                          certify_segments(planar2, a, b, 4, prove, 1))
    with pytest.raises(InputError, match="screen"):
        sampled_segment_valid(planar2, a, b, 0.01, 0)
    at_resolution = planar2.segment_valid(a, b)  # segment_screen: every 8th point first
    plain = CSpaceDomain(planar2.robot, resolution=planar2.resolution)
    plain.segment_screen = 1
    assert planar2.segment_screen > 1
    np.testing.assert_array_equal(at_resolution, plain.segment_valid(a, b))
    paths = [np.concatenate([a[k:k + 1], np.clip(a[k] + np.cumsum(
        rng.normal(scale=0.08, size=(n, 2)), axis=0), *planar2.bounds)])
        for k, n in enumerate((1, 5, 20, 40, 40, 60))]
    expected = []
    for p in paths:
        bad = np.flatnonzero(~certify_segments(planar2, p[:-1], p[1:], 4, True, 1))
        expected.append(int(bad[0]) if len(bad) else None)
    assert any(e is None for e in expected) and any(e is not None and e > 0 for e in expected)
    assert [first_invalid_segment(planar2, p, 4, True) for p in paths] == expected
    assert first_invalid_segments(planar2, paths, 7, 4, True) == expected
