"""Property-based tests (hypothesis) of every user-file loader: malformed GeoJSON, robot TOML,
scene TOML, NPY point files and model.json end in a result or in an InputError that names the
file and the field, never in another exception. And the exact reference on random valid
polygons: symmetric, obeys the triangle inequality, has unit gradients that descend at slope 1."""

from __future__ import annotations

import itertools
import json
import math
import os
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from shapely.geometry import Polygon

import cspace_geodesic as cg
from cspace_geodesic.cli.common import load_points
from cspace_geodesic.core.errors import InputError
from cspace_geodesic.robot.arm import Robot

ROBOTS = Path(__file__).resolve().parents[2] / "robots"
EXAMPLES = int(os.environ.get("LOADER_EXAMPLES", "100"))
"""Examples per property (raise it for a longer hunt: LOADER_EXAMPLES=5000 pytest ...)."""
PROPERTY = settings(max_examples=EXAMPLES, deadline=None, database=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture,
                                           HealthCheck.too_slow])

# --- generic values --------------------------------------------------------------------------
text = st.text(st.characters(exclude_categories=("Cs",)), max_size=8)  # no lone surrogates
scalars = (st.none() | st.booleans() | st.integers(-10**30, 10**30)
           | st.floats(allow_nan=True, allow_infinity=True) | text)
json_values = st.recursive(scalars, lambda kids: st.lists(kids, max_size=4)
                           | st.dictionaries(text, kids, max_size=4),
                           max_leaves=12)
toml_scalars = (st.booleans() | st.integers(-2**63, 2**63 - 1)
                | st.floats(allow_nan=True, allow_infinity=True) | text)
toml_values = st.recursive(toml_scalars, lambda kids: st.lists(kids, max_size=4)
                           | st.dictionaries(text.filter(bool), kids, max_size=3),
                           max_leaves=10)


def paths_into(obj, prefix=()):
    """Every (path, value) inside a nested dict/list."""
    yield prefix, obj
    items = obj.items() if isinstance(obj, dict) else enumerate(obj) \
        if isinstance(obj, list) else ()
    for k, v in items:
        yield from paths_into(v, (*prefix, k))


@st.composite
def mutated(draw, base, values):
    """``base`` with one nested value replaced, deleted or a key added (1-3 times)."""
    obj = json.loads(json.dumps(base))
    for _ in range(draw(st.integers(1, 3))):
        spots = [p for p, _ in paths_into(obj) if p]
        if not spots:
            break
        where = draw(st.sampled_from(spots))
        parent = obj
        for k in where[:-1]:
            parent = parent[k]
        action = draw(st.sampled_from(["replace", "number", "number", "delete", "add"]))
        if action == "number" or (action == "replace" and draw(st.booleans())):
            # near-valid: another number where one was (limits, goals, sizes, poses)
            old = parent[where[-1]]
            if isinstance(old, int | float) and not isinstance(old, bool):
                parent[where[-1]] = draw(st.floats(-4, 4) | st.integers(-3, 3))
                continue
            action = "replace"
        if action == "replace":
            parent[where[-1]] = draw(values)
        elif action == "delete":
            del parent[where[-1]]
        elif isinstance(parent, dict):
            parent[draw(text.filter(bool))] = draw(values)
        else:
            parent.append(draw(values))
    return obj


def check_error(exc: InputError, files: list[Path], fields: set[str]) -> None:
    """The message names one of ``files`` and one of ``fields``."""
    msg = str(exc)
    assert any(str(f) in msg for f in files), msg
    assert any(f in msg for f in fields), msg


# --- GeoJSON ---------------------------------------------------------------------------------
SQUARE = {"type": "Feature", "properties": {"name": "square"},
          "geometry": {"type": "Polygon", "coordinates": [
              [[-1, -1], [1, -1], [1, 1], [-1, 1], [-1, -1]],
              [[-0.5, -0.5], [-0.5, 0.5], [0.5, 0.5], [0.5, -0.5], [-0.5, -0.5]]]}}
GEOJSON_FIELDS = {"JSON", "type", "geometry", "coordinates", "polygon", "Polygon", "directory"}


@PROPERTY
@given(content=st.one_of(mutated(SQUARE, json_values).map(json.dumps),
                         json_values.map(json.dumps), st.binary(max_size=64),
                         st.just("[" * 50_000)))
def test_geojson_loader(tmp_path, content):
    path = tmp_path / "domain.geojson"
    (path.write_bytes if isinstance(content, bytes) else path.write_text)(content)
    try:
        domain = cg.load_domain(path)
    except InputError as exc:
        check_error(exc, [path], GEOJSON_FIELDS)
        return
    assert domain.polygon.is_valid and domain.polygon.area > 0
    assert domain.contains(domain.sample_interior(5, np.random.default_rng(0))).all()


# --- robot and scene TOML --------------------------------------------------------------------
def toml_text(obj, top=True) -> str:
    """A TOML document (top) or inline value for a JSON-like object."""
    if isinstance(obj, dict):
        items = [f"{json.dumps(k, ensure_ascii=False)} = {toml_text(v, False)}"
                 for k, v in obj.items()]
        return "\n".join(items) + "\n" if top else "{" + ", ".join(items) + "}"
    if isinstance(obj, list):
        return "[" + ", ".join(toml_text(v, False) for v in obj) + "]"
    if isinstance(obj, bool):
        return "true" if obj else "false"
    if isinstance(obj, float):
        return "nan" if math.isnan(obj) else repr(obj)
    if isinstance(obj, int):
        return str(obj)
    return json.dumps(obj, ensure_ascii=False)


PLANAR2 = tomllib.loads((ROBOTS / "planar2.toml").read_text())
PLANAR2["urdf"] = str(ROBOTS / "planar2.urdf")
SCENE = {"obstacles": PLANAR2["scene"].pop("obstacles")}
PLANAR2["scene"]["file"] = "scene.toml"
ROBOT_FIELDS = {"TOML", "name", "urdf", "srdf", "joint", "goal", "fixed", "limits",
                "configurations", "scene", "obstacles", "type", "size", "radius", "length",
                "file", "scale", "position", "rpy", "quaternion", "color", "mesh", "field"}


def load_robot(tmp_path: Path, robot_text: str | bytes, scene_text: str | bytes) -> None:
    robot, scene = tmp_path / "robot.toml", tmp_path / "scene.toml"
    for path, text in ((robot, robot_text), (scene, scene_text)):
        (path.write_bytes if isinstance(text, bytes) else path.write_text)(text)
    try:
        built = Robot.from_toml(robot)
    except InputError as exc:
        check_error(exc, [robot, scene, ROBOTS / "planar2.urdf"], ROBOT_FIELDS)
        return
    assert built.dof == len(built.config.joints)
    assert not built.collision.in_collision(built.goal[None])[0]


def test_the_unmutated_configs_load(tmp_path):
    load_robot(tmp_path, toml_text(PLANAR2), toml_text(SCENE))
    assert Robot.from_toml(tmp_path / "robot.toml").config.obstacles


@PROPERTY
@given(robot=st.one_of(mutated(PLANAR2, toml_values).map(toml_text), st.binary(max_size=64),
                       st.just("a = " + "[" * 50_000)))
def test_robot_config_loader(tmp_path, robot):
    load_robot(tmp_path, robot, toml_text(SCENE))


@PROPERTY
@given(scene=st.one_of(mutated(SCENE, toml_values).map(toml_text), st.binary(max_size=64)))
def test_scene_loader(tmp_path, scene):
    load_robot(tmp_path, toml_text(PLANAR2), scene)


# --- NPY point files -------------------------------------------------------------------------
dtypes = (hnp.floating_dtypes() | hnp.integer_dtypes() | hnp.boolean_dtypes()
          | hnp.complex_number_dtypes() | hnp.unicode_string_dtypes(max_len=3)
          | hnp.datetime64_dtypes() | st.just(np.dtype([("x", "f8"), ("y", "f8")])))
arrays = hnp.arrays(dtypes, hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=4))


@st.composite
def npy_files(draw):
    """Bytes of an .npy (valid, truncated, pickled objects, an .npz) or of anything."""
    import io

    kind = draw(st.sampled_from(["points", "points", "array", "array", "truncated", "object",
                                 "npz", "bytes"]))
    buf = io.BytesIO()
    if kind == "bytes":
        return draw(st.binary(max_size=200))
    if kind == "object":
        np.save(buf, np.array([{"a": 1}, None], dtype=object), allow_pickle=True)
    elif kind == "npz":
        np.savez(buf, points=draw(arrays))
    elif kind == "points":  # float [N, 2], sometimes with NaN or inf
        np.save(buf, draw(hnp.arrays(hnp.floating_dtypes(), st.tuples(st.integers(0, 5),
                                                                       st.just(2)))))
    else:
        np.save(buf, draw(arrays), allow_pickle=False)
    data = buf.getvalue()
    return data[:draw(st.integers(0, len(data) - 1))] if kind == "truncated" else data


@PROPERTY
@given(content=npy_files())
def test_npy_point_loader(tmp_path, content):
    path = tmp_path / "points.npy"
    path.write_bytes(content)
    try:
        points = load_points(path, 2)
    except InputError as exc:
        check_error(exc, [path], {"npy", "npz", "dtype", "shape", "point", "NaN"})
        return
    assert points.dtype == np.float64 and points.ndim == 2 and points.shape[1] == 2
    assert len(points) and np.all(np.isfinite(points))


# --- model.json of a trained field -----------------------------------------------------------
COUNTER = itertools.count()


@pytest.fixture(scope="module")
def field_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("field")
    config = cg.TrainConfig(seed=0, max_iterations=2, min_iterations=2, width=8, layers=1,
                            batch_interior=8, batch_boundary=8)
    field, _ = cg.train_field(cg.load_domain("non_convex"), np.array([-0.5, 0.5]),
                              cg.FixedData(cg.Dataset(np.zeros((0, 2)), np.zeros(0),
                                                      np.zeros((0, 2)))), config, progress=False)
    field.save(out)
    return out


@PROPERTY
@given(data=st.data())
def test_model_metadata_loader(field_dir, tmp_path, data):
    meta = json.loads((field_dir / "model.json").read_text())
    folder = tmp_path / f"f{next(COUNTER)}"
    folder.mkdir()
    (folder / "model.pt").write_bytes((field_dir / "model.pt").read_bytes())
    bad = data.draw(mutated(meta, json_values))
    (folder / "model.json").write_text(json.dumps(bad))
    try:
        field = cg.Field.load(folder)
    except InputError as exc:
        check_error(exc, [folder], {"model.json", "model.pt", "metadata", "field", "domain",
                                    "goal", "config", "coordinates", "type", "geometry"})
        return
    d, g = field(np.array([[0.5, 0.5]]))
    assert d.shape == (1,) and g.shape == (1, 2)


# --- exact reference on random valid polygons ------------------------------------------------
@st.composite
def star_polygons(draw):
    """A random simple polygon, star-shaped around the origin (3-12 vertices)."""
    n = draw(st.integers(3, 12))
    gaps = np.array(draw(st.lists(st.floats(0.2, 1.0), min_size=n, max_size=n)))
    angles = 2 * np.pi * np.cumsum(gaps) / gaps.sum()
    radii = np.array(draw(st.lists(st.floats(0.2, 1.0), min_size=n, max_size=n)))
    poly = Polygon(np.stack([radii * np.cos(angles), radii * np.sin(angles)], axis=1))
    assume(poly.is_valid and poly.area > 0.05)
    return cg.PolygonDomain(poly)


@settings(PROPERTY, max_examples=max(EXAMPLES // 2, 1))
@given(domain=star_polygons(), seed=st.integers(0, 2**32 - 1))
def test_exact_reference_is_a_metric_with_unit_gradients(domain, seed):
    rng = np.random.default_rng(seed)
    a, b, c = domain.sample_interior(3, rng)
    ref = {k: cg.ExactPolygonReference(domain, p) for k, p in (("a", a), ("b", b), ("c", c))}
    d = {(x, y): float(ref[y](p[None])[0][0]) for x, p in (("a", a), ("b", b), ("c", c))
         for y in "abc"}
    tol = 1e-9
    for x in "abc":
        assert d[x, x] == pytest.approx(0.0, abs=tol)
        for y in "abc":
            assert d[x, y] == pytest.approx(d[y, x], abs=1e-9)  # symmetric
            p, q = {"a": a, "b": b, "c": c}[x], {"a": a, "b": b, "c": c}[y]
            assert d[x, y] >= np.linalg.norm(p - q) - tol  # never below the straight line
            for z in "abc":
                assert d[x, z] <= d[x, y] + d[y, z] + tol  # triangle inequality
    pts = domain.sample_interior(20, rng)
    dist, grad = ref["c"](pts)
    away = np.linalg.norm(pts - c, axis=1) > 1e-3
    np.testing.assert_allclose(np.linalg.norm(grad[away], axis=1), 1.0, atol=1e-12)
    # a small step against the gradient stays on the shortest path: d drops by the step
    h = 1e-6
    below, _ = ref["c"](pts[away] - h * grad[away])
    np.testing.assert_allclose(below, dist[away] - h, atol=1e-9)
