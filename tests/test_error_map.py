"""evaluation/error_map.py: the error by exact-distance band and the worst points."""

from __future__ import annotations

import numpy as np

from cspace_geodesic.evaluation import error_map


def test_bands_split_by_exact_distance() -> None:
    true = np.array([0.1, 0.4, 0.6, 1.7])
    err = np.array([0.01, -0.03, 0.2, -0.5])
    b = error_map.bands(true, err)
    assert [(x["from"], x["points"]) for x in b] == [(0.0, 2), (0.5, 1), (1.5, 1)]
    assert np.isclose(b[0]["mean_abs"], 0.02) and np.isclose(b[0]["max_abs"], 0.03)
    assert np.isclose(b[2]["max_abs"], 0.5)


def test_worst_points_come_first_with_their_nearest_data_point() -> None:
    points = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 2.0]])
    true = np.array([1.0, 2.0, 3.0])
    err = np.array([0.1, -0.4, 0.2])
    data = np.array([[1.0, 0.5], [0.0, 0.0]])
    w = error_map.worst(points, true, err, np.zeros(2), data, k=2)
    assert [x["point"] for x in w] == [[1.0, 0.0], [0.0, 2.0]]
    assert np.isclose(w[0]["field"], 1.6) and np.isclose(w[0]["nearest_data"], 0.5)
    assert np.isclose(w[1]["euclidean"], 2.0) and np.isclose(w[1]["nearest_data"], np.sqrt(3.25))
