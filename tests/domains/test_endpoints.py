"""The one validation of starts and goals (domains/endpoints.py), and that its callers use it."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from cspace_geodesic import CSpaceDomain, InputError, load_domain
from cspace_geodesic.domains.endpoints import check_endpoint, check_endpoints
from cspace_geodesic.reference.exact_polygon import ExactPolygonReference
from cspace_geodesic.reference.fmm import fmm_distance
from cspace_geodesic.reference.ompl import OmplConfig, OmplPlanner

IN_BOX = [0.8, 0.2]
"""planar2: link2 in the box."""


@cache
def robot_domain(name: str) -> CSpaceDomain:
    return CSpaceDomain.from_toml(f"robots/{name}.toml")


def test_a_free_point_comes_back_as_float64() -> None:
    planar2 = robot_domain("planar2")
    q = check_endpoint(planar2, np.array([[0, 0]]), "start")
    assert q.dtype == np.float64 and q.shape == (2,)
    qs = check_endpoints(planar2, np.zeros((3, 2), dtype=np.int64), "start")
    assert qs.dtype == np.float64 and qs.shape == (3, 2)


def test_a_colliding_point_names_the_links() -> None:
    planar2 = robot_domain("planar2")
    with pytest.raises(InputError) as err:
        check_endpoint(planar2, IN_BOX, "goal")
    assert str(err.value) == "goal [0.8, 0.2] is not free: link 'link2' collides with " \
                             "obstacle 'box'"
    with pytest.raises(InputError, match=r"^start 2 \[0.8, 0.2\] is not free: link 'link2' "
                                         r"collides with obstacle 'box'$"):
        check_endpoints(planar2, [[0.0, 0.0], [0.1, 0.0], IN_BOX, [3.5, 0.0]], "start")
    with pytest.raises(InputError, match=r"joint '.*' = 3.5 is outside its limits"):
        check_endpoint(planar2, [3.5, 0.0], "start")


@pytest.mark.parametrize("bad, message", [
    ([0.0, 0.0, 0.0], "start: expected 2 joint values, got 3"),
    (["a", "b"], "start: expected 2 joint values"),
    ([np.nan, 0.0], "start: contains NaN"),
])
def test_one_point_of_the_wrong_shape_or_not_finite(bad, message) -> None:
    with pytest.raises(InputError, match=message):
        check_endpoint(robot_domain("planar2"), bad, "start")


def test_many_points_of_the_wrong_shape() -> None:
    with pytest.raises(InputError, match=r"starts: expected shape \[B, 2\], got \[2\]"):
        check_endpoints(robot_domain("planar2"), [0.0, 0.0], "start")
    with pytest.raises(InputError, match=r"goals: expected shape \[B, 2\], got \[4, 3\]"):
        check_endpoints(robot_domain("planar2"), np.zeros((4, 3)), "goal")


def test_a_polygon_says_outside_the_domain() -> None:
    with pytest.raises(InputError, match=r"goal \[0.0, 0.5\] is not free: outside the domain "
                                         r"'non_convex'"):
        check_endpoint(load_domain("non_convex"), [0.0, 0.5], "goal")


def test_every_caller_refuses_with_the_same_message() -> None:
    planar2 = robot_domain("planar2")
    with pytest.raises(InputError) as direct:
        check_endpoint(planar2, IN_BOX, "goal")
    callers = [lambda: OmplPlanner(planar2).plan([0.0, 0.0], IN_BOX, OmplConfig(budget=0.1)),
               lambda: fmm_distance(planar2, IN_BOX, cells_per_axis=8)]
    for call in callers:
        with pytest.raises(InputError) as err:
            call()
        assert str(err.value) == str(direct.value)
    polygon = load_domain("non_convex")
    with pytest.raises(InputError) as direct:
        check_endpoint(polygon, [0.0, 0.5], "goal")
    for call in (lambda: ExactPolygonReference(polygon, [0.0, 0.5]),
                 lambda: fmm_distance(polygon, [0.0, 0.5], cells_per_axis=8)):
        with pytest.raises(InputError) as err:
            call()
        assert str(err.value) == str(direct.value)
