"""evaluation/path_probe.py (experiments/robots/approach_accuracy.py's probes): the resampling of
reference paths and the room probe."""

from __future__ import annotations

import numpy as np
from robot_fixtures import robot_domain

from cspace_geodesic.evaluation import path_probe


def test_resample_walks_the_path_with_the_length_left() -> None:
    path = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [1.0, 2.0]])  # a repeated vertex
    points, tangent, left = path_probe.resample(path, 0.5)
    np.testing.assert_allclose(left, 3.0 - 0.5 * np.arange(6))
    np.testing.assert_allclose(points[2], [1.0, 0.0])
    np.testing.assert_allclose(points[3], [1.0, 0.5])
    np.testing.assert_allclose(tangent[1], [1.0, 0.0])
    np.testing.assert_allclose(tangent[3], [0.0, 1.0])


def test_room_is_bounded_by_the_nearest_obstacle() -> None:
    """The room of a free configuration is positive; the nearest direction's room is at most
    the median's; a configuration next to an obstacle has less room than one far from it."""
    domain = robot_domain("planar2")
    q = domain.sample_interior(20, np.random.default_rng(0))
    median, nearest = path_probe.room(domain, q, 16, np.random.default_rng(1))
    assert (nearest > 0).all() and (nearest <= median).all()
    clearance = domain.robot.collision.clearance(q).distance
    assert nearest[np.argmin(clearance)] < nearest[np.argmax(clearance)]
