import numpy as np
import pytest
from robot_fixtures import CACHE_DIR, robot_domain

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.data.goal_paths import PathDataConfig, label_path, ompl_path_data


def test_label_path_exact_on_an_l_shape():
    path = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.5]])  # length 1.5, goal at the end
    data = label_path(path, 0.25)
    np.testing.assert_allclose(data.distance, [1.5, 1.25, 1.0, 0.75, 0.5, 0.25])
    np.testing.assert_allclose(data.points[:, 0], [0, 0.25, 0.5, 0.75, 1.0, 1.0])
    np.testing.assert_allclose(data.points[:, 1], [0, 0, 0, 0, 0, 0.25])
    # away from the goal: against the direction of travel
    np.testing.assert_allclose(data.gradient[:4], [[-1, 0]] * 4)
    np.testing.assert_allclose(data.gradient[4:], [[0, -1]] * 2)


@pytest.fixture(scope="module")
def planar_data():
    domain = robot_domain("planar2")
    config = PathDataConfig(paths=3, planner="RRTConnect", budget=30.0, simplify=0.0,
                            spacing=0.05, seed=7, first_solution=True)
    return domain, config, ompl_path_data(domain, None, config, cache_dir=CACHE_DIR)


def test_data_gradients_are_unit_and_point_away_from_goal(planar_data):
    domain, config, data = planar_data
    goal = domain.robot.goal
    assert data.n_paths == 3 and data.n_points == len(data.dataset) > 3
    assert np.all(domain.contains(data.dataset.points))
    g = data.dataset.gradient
    np.testing.assert_allclose(np.linalg.norm(g, axis=1), 1.0, atol=1e-12)
    for path in data.paths:
        np.testing.assert_allclose(path[-1], goal)
        d = label_path(path, config.spacing)
        # one step along -∇d is one step along the path toward the goal: d drops by the step
        np.testing.assert_allclose(-np.diff(d.distance), config.spacing, atol=1e-9)
        # and where no vertex of the path lies between two labelled points, the step to the
        # next is exactly -spacing·∇d (a step across a vertex turns with the path: these paths
        # are RRTConnect's first solutions, not simplified, whose corners can be hairpins)
        ahead = d.points[1:] - d.points[:-1]
        straight = np.all(np.isclose(ahead, -config.spacing * d.gradient[:-1], atol=1e-9),
                          axis=1)
        assert (~straight).sum() <= len(path) - 2, ((~straight).sum(), len(path))
        # the last point lies on the final straight segment into the goal
        away = (d.points[-1] - goal) / np.linalg.norm(d.points[-1] - goal)
        assert away @ d.gradient[-1] == pytest.approx(1.0, abs=1e-9)
        np.testing.assert_allclose(d.distance[0], np.linalg.norm(np.diff(path, axis=0),
                                                                  axis=1).sum())


def test_data_cache_round_trip(planar_data):
    domain, config, data = planar_data
    again = ompl_path_data(domain, None, config, cache_dir=CACHE_DIR)
    assert again.from_cache and not data.from_cache and again.path == data.path
    np.testing.assert_array_equal(again.dataset.points, data.dataset.points)
    np.testing.assert_array_equal(again.dataset.gradient, data.dataset.gradient)


def test_parallel_generation(tmp_path):
    domain = robot_domain("planar2")
    config = PathDataConfig(paths=2, planner="RRTConnect", budget=30.0, simplify=0.0, seed=3,
                            first_solution=True)
    data = ompl_path_data(domain, None, config, workers=2, cache_dir=tmp_path)
    assert data.n_paths == 2 and data.summary()["paths"] == 2
    assert all(domain.segment_valid(p[:-1], p[1:]).all() for p in data.paths)


def test_goal_unreachable_within_budget_says_so(tmp_path):
    domain = robot_domain("planar2")
    config = PathDataConfig(paths=2, planner="RRTstar", budget=1e-6, simplify=0.0, max_failures=2)
    with pytest.raises(InputError, match="no exact path to the goal .* within 1e-06 s"):
        ompl_path_data(domain, None, config, cache_dir=tmp_path)
    assert not list(tmp_path.iterdir())


def test_bad_data_config():
    with pytest.raises(InputError, match="paths"):
        PathDataConfig(paths=-1)
    with pytest.raises(InputError, match="spacing"):
        PathDataConfig(spacing=0)
