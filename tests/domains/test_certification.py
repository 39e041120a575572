"""Certification finer than the Domain's resolution is the Domain's check at that resolution."""

from __future__ import annotations

import numpy as np
import pytest

from cspace_geodesic import CSpaceDomain, InputError, load_domain
from cspace_geodesic.domains.certification import certify_segments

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
