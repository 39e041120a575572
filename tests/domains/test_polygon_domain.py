import json

import numpy as np
import pytest
import shapely
from scipy.stats import chisquare
from shapely.geometry import box

import cspace_geodesic as cg


def test_canonical_areas(domains):
    assert domains["convex"].polygon.area == pytest.approx(4.0)
    assert domains["non_convex"].polygon.area == pytest.approx(4.0 - 0.2 * 1.6)
    assert domains["non_simply_connected"].polygon.area == pytest.approx(4.0 - 0.64)
    np.testing.assert_allclose(domains["non_convex"].bounds, [[-1, -1], [1, 1]])


def test_membership(domains):
    d = domains["non_convex"]
    assert d.contains(np.array([[0.5, 0.5], [0.0, 0.0], [0.0, -0.8], [1.5, 0.0]])).tolist() == [
        True, False, True, False]
    assert domains["non_simply_connected"].contains(np.array([[0.0, 0.0]])).tolist() == [False]


@pytest.mark.parametrize("name", ["convex", "non_convex", "non_simply_connected"])
def test_boundary_normals_unit_and_inward(domains, rng, name):
    d = domains[name]
    pts, normals = d.sample_boundary(3000, rng)
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-12)
    # stay away from corners, where the normal is not defined
    corner_dist = np.min(np.linalg.norm(pts[:, None] - d.vertices()[None], axis=2), axis=1)
    pts, normals = pts[corner_dist > 0.01], normals[corner_dist > 0.01]
    step = 1e-3
    inward = pts + step * normals
    outward = pts - step * normals
    assert shapely.contains_xy(d.polygon, inward[:, 0], inward[:, 1]).all()
    assert not shapely.intersects_xy(d.polygon, outward[:, 0], outward[:, 1]).any()
    assert np.allclose(shapely.distance(d.polygon.boundary, shapely.points(pts)), 0, atol=1e-12)


@pytest.mark.parametrize("name", ["convex", "non_convex", "non_simply_connected"])
def test_interior_sampling_uniform(domains, rng, name):
    d = domains[name]
    n = 40_000
    pts = d.sample_interior(n, rng)
    assert pts.shape == (n, 2) and d.contains(pts).all()
    edges = np.linspace(-1, 1, 11)
    counts, _, _ = np.histogram2d(pts[:, 0], pts[:, 1], bins=[edges, edges])
    areas = np.array([[d.polygon.intersection(box(edges[i], edges[j], edges[i + 1],
                                                  edges[j + 1])).area
                       for j in range(10)] for i in range(10)])
    keep = areas > 1e-9
    expected = n * areas[keep] / areas.sum()
    assert chisquare(counts[keep], expected).pvalue > 1e-3


def test_interior_sampling_chi_square_detects_bias(domains, rng):
    """The uniformity test above can fail: a sampler biased toward x < 0 is rejected."""
    d = domains["convex"]
    pts = d.sample_interior(40_000, rng)
    pts[:2000, 0] = -np.abs(pts[:2000, 0])
    edges = np.linspace(-1, 1, 11)
    counts, _, _ = np.histogram2d(pts[:, 0], pts[:, 1], bins=[edges, edges])
    assert chisquare(counts.ravel(), np.full(100, 400.0)).pvalue < 1e-3


@pytest.mark.parametrize("name", ["convex", "non_convex", "non_simply_connected"])
def test_boundary_sampling_uniform_in_arc_length(domains, rng, name):
    d = domains[name]
    n = 30_000
    pts, _ = d.sample_boundary(n, rng)
    # which edge each point lies on (distance to the edge's segment is ~0)
    starts = d._edge_start
    ends = starts + d._edge_dir * d._edge_length[:, None]
    segs = shapely.linestrings(np.stack([starts, ends], axis=1))
    dist = shapely.distance(segs[None, :], shapely.points(pts)[:, None])
    edge = np.argmin(dist, axis=1)
    counts = np.bincount(edge, minlength=len(segs))
    expected = n * d._edge_length / d._edge_length.sum()
    assert chisquare(counts, expected).pvalue > 1e-3


def test_segment_validity(domains):
    nc, hole = domains["non_convex"], domains["non_simply_connected"]
    a = np.array([[-0.5, 0.5], [-0.5, -0.8], [0.1, 0.5], [0.5, 0.5]])
    b = np.array([[0.5, 0.5], [0.5, -0.8], [0.1, -0.6], [0.5, 0.5]])
    assert nc.segment_valid(a, b).tolist() == [False, True, True, True]
    assert hole.segment_valid(np.array([[-0.7, 0.0], [-0.7, 0.5]]),
                              np.array([[0.7, 0.0], [0.7, 0.5]])).tolist() == [False, True]


def write(tmp_path, obj, name="d.geojson"):
    path = tmp_path / name
    path.write_text(obj if isinstance(obj, str) else json.dumps(obj))
    return path


@pytest.mark.parametrize("obj, message", [
    ("{not json", "not valid GeoJSON"),
    ([1, 2], "GeoJSON object"),
    ({"type": "Point", "coordinates": [0, 0]}, "'Point'"),
    ({"type": "MultiPolygon", "coordinates": []}, "'MultiPolygon'"),
    ({"type": "Feature", "geometry": None}, "geometry"),
    ({"type": "Feature", "geometry": {"type": "LineString", "coordinates": [[0, 0], [1, 1]]}},
     "'LineString'"),
    ({"type": "Polygon", "coordinates": []}, "non-empty list"),
    ({"type": "Polygon", "coordinates": [[]]}, "coordinates[0]"),
    ({"type": "Polygon", "coordinates": [[[0, 0], [1, 0], [0, 0]]]}, "at least 3 distinct"),
    ({"type": "Polygon", "coordinates": [[["a", 0], [1, 0], [1, 1], ["a", 0]]]},
     "coordinates[0]"),
    ({"type": "Polygon", "coordinates": [[[0, 0], [1, 1], [1, 0], [0, 1], [0, 0]]]},
     "invalid polygon"),
    ({"type": "Polygon", "coordinates": [[[0, 0], [1, 0], [2, 0], [0, 0]]]}, "invalid polygon"),
])
def test_bad_geojson_is_named(tmp_path, obj, message):
    path = write(tmp_path, obj)
    with pytest.raises(cg.InputError) as err:
        cg.load_domain(path)
    assert str(path) in str(err.value)
    assert message in str(err.value)


def test_missing_and_unknown_domain(tmp_path):
    with pytest.raises(cg.InputError, match="file not found"):
        cg.load_domain(tmp_path / "nope.geojson")
    with pytest.raises(cg.InputError, match="not a built-in domain"):
        cg.load_domain("no_such_domain")


def test_feature_and_user_polygon(tmp_path, rng):
    path = write(tmp_path, {"type": "Feature", "properties": {"name": "L"},
                            "geometry": {"type": "Polygon", "coordinates": [
                                [[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2], [0, 0]]]}})
    d = cg.load_domain(path)
    assert d.name == "L" and d.polygon.area == pytest.approx(3.0)
    assert d.contains(d.sample_interior(100, rng)).all()
