"""Planning scenes: obstacles as primitives or meshes with poses, read from TOML (or a MoveIt
YAML scene: ``robot/moveit_scene.py``), built as coal geometry.

One obstacle table (inline as ``[[scene.obstacles]]`` in a robot config, or ``[[obstacles]]`` in a
separate scene file)::

    name = "table"
    type = "box"                 # box | sphere | cylinder | mesh
    size = [1.2, 1.6, 0.05]      # box: full extents; sphere: radius; cylinder: radius, length
    position = [0.3, 0.0, -0.03]
    rpy = [0.0, 0.0, 0.0]        # or quaternion = [x, y, z, w]; default: no rotation

A mesh has ``file`` (STL/OBJ, relative to the TOML file) and ``scale`` (a number or 3 numbers).
Any obstacle may have ``color = [r, g, b]`` or ``[r, g, b, a]`` (0..1) for the viewers; colour is
cosmetic and not part of the free space (``domain_hash`` ignores it).
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path
from typing import Any

import coal
import numpy as np
from scipy.spatial.transform import Rotation

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.core.toml_fields import (
    as_number,
    as_vector,
    check_keys,
    get_str,
    read_toml,
    read_yaml,
)
from cspace_geodesic.robot.moveit_scene import obstacles_from_moveit
from cspace_geodesic.robot.obstacle import SHAPES, Obstacle

_KEYS = {"name", "type", "size", "radius", "length", "file", "scale", "position", "rpy",
         "quaternion", "color"}


def parse_obstacle(table: Any, base_dir: Path, where: str, prefix: str = "") -> Obstacle:
    """Validate one obstacle table; mesh paths are relative to ``base_dir``, which is the folder
    ``prefix`` (relative) inside the robot config's folder."""
    if not isinstance(table, dict):
        raise InputError(f"{where}: expected a table, got {table!r}")
    check_keys(table, _KEYS, where)
    name = get_str(table, "name", where)
    where = f"{where} ({name!r})"
    shape = get_str(table, "type", where)
    if shape not in SHAPES:
        raise InputError(f"{where}: field 'type' is {shape!r}; expected one of {list(SHAPES)}")
    needed = {"box": {"size"}, "sphere": {"radius"}, "cylinder": {"radius", "length"},
              "mesh": {"file"}}[shape]
    optional = {"mesh": {"scale"}}.get(shape, set())
    missing = sorted(needed - set(table))
    extra = sorted(set(table) & ({"size", "radius", "length", "file", "scale"} - needed - optional))
    if missing:
        raise InputError(f"{where}: a {shape} needs field(s) {missing}")
    if extra:
        raise InputError(f"{where}: field(s) {extra} do not apply to a {shape}")
    mesh_file = mesh_ref = None
    if shape == "box":
        params = as_vector(table["size"], 3, f"{where}: size")
    elif shape == "sphere":
        params = (as_number(table["radius"], f"{where}: radius"),)
    elif shape == "cylinder":
        params = (as_number(table["radius"], f"{where}: radius"),
                  as_number(table["length"], f"{where}: length"))
    else:
        scale = table.get("scale", 1.0)
        params = (as_vector(scale, 3, f"{where}: scale") if isinstance(scale, list)
                  else (as_number(scale, f"{where}: scale"),) * 3)
        file = Path(get_str(table, "file", where)).expanduser()
        path = file if file.is_absolute() else base_dir / file
        if not path.is_file():
            raise InputError(f"{where}: mesh file not found: {path}")
        mesh_file = str(path.resolve())
        mesh_ref = str(file) if file.is_absolute() else os.path.normpath(Path(prefix) / file)
    if any(p <= 0 for p in params):
        label = "scale" if shape == "mesh" else "size"
        raise InputError(f"{where}: every {label} value must be > 0, got {list(params)}")
    position = as_vector(table.get("position", [0.0, 0.0, 0.0]), 3, f"{where}: position")
    if "rpy" in table and "quaternion" in table:
        raise InputError(f"{where}: give either 'rpy' or 'quaternion', not both")
    if "quaternion" in table:
        quat = np.array(as_vector(table["quaternion"], 4, f"{where}: quaternion [x, y, z, w]"))
        quat = quat / np.max(np.abs(quat)) if np.any(quat) else quat  # no overflow in the norm
        if not np.linalg.norm(quat) > 1e-9:
            raise InputError(f"{where}: quaternion must be non-zero")
        quat = quat / np.linalg.norm(quat)
    else:
        rpy = as_vector(table.get("rpy", [0.0, 0.0, 0.0]), 3, f"{where}: rpy")
        quat = Rotation.from_euler("xyz", rpy).as_quat()  # URDF convention: fixed-axis x, y, z
    return Obstacle(name=name, shape=shape, params=tuple(params),
                    position=position,  # type: ignore[arg-type]
                    quaternion=tuple(float(v) for v in quat),  # type: ignore[arg-type]
                    mesh_file=mesh_file, mesh_ref=mesh_ref, color=_color(table, where))


def _color(table: dict[str, Any], where: str) -> tuple[float, float, float, float] | None:
    """The optional ``color`` field: [r, g, b] or [r, g, b, a], each in [0, 1]."""
    if "color" not in table:
        return None
    raw = table["color"]
    n = len(raw) if isinstance(raw, list) else 0
    if n not in (3, 4):
        raise InputError(f"{where}: color: expected [r, g, b] or [r, g, b, a] in [0, 1], "
                         f"got {raw!r}")
    rgba = as_vector(raw, n, f"{where}: color [r, g, b(, a)]")
    if not all(0.0 <= c <= 1.0 for c in rgba):
        raise InputError(f"{where}: color: every value must be in [0, 1], got {list(rgba)}")
    return (*rgba, 1.0) if n == 3 else tuple(rgba)  # type: ignore[return-value]


def parse_scene(scene: dict[str, Any], base_dir: Path, where: str) -> tuple[Obstacle, ...]:
    """The ``[scene]`` table: ``file`` (a scene TOML with ``[[obstacles]]``, or a MoveIt
    planning scene ending in .yaml / .yml: ``robot/moveit_scene.py``) and/or inline
    ``obstacles``; the file's obstacles come first."""
    check_keys(scene, {"file", "obstacles"}, where)
    obstacles: list[Obstacle] = []
    if "file" in scene:
        spec = Path(get_str(scene, "file", where)).expanduser()
        path = spec if spec.is_absolute() else base_dir / spec
        if not path.is_file():
            raise InputError(f"{where}: field 'file': scene file not found: {path}")
        if path.suffix.lower() in (".yaml", ".yml"):
            obstacles += obstacles_from_moveit(read_yaml(path), path.resolve().parent,
                                               str(path), str(spec.parent))
        else:
            raw = read_toml(path)
            check_keys(raw, {"obstacles"}, str(path))
            obstacles += _obstacle_list(raw.get("obstacles", []), path.parent, str(path),
                                        str(spec.parent))
    obstacles += _obstacle_list(scene.get("obstacles", []), base_dir, where, "")
    names = [o.name for o in obstacles]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise InputError(f"{where}: obstacle names must be unique; repeated: {dupes}")
    return tuple(obstacles)


def _obstacle_list(items: Any, base_dir: Path, where: str, prefix: str) -> list[Obstacle]:
    if not isinstance(items, list):
        raise InputError(f"{where}: 'obstacles' must be an array of tables")
    return [parse_obstacle(t, base_dir, f"{where}: obstacles[{i}]", prefix)
            for i, t in enumerate(items)]


def coal_geometry(shape: str, params: tuple[float, ...], mesh: Any = None, where: str = "mesh"
                  ) -> coal.CollisionGeometry:
    """A coal geometry: primitives directly (a cylinder along z, centred); a mesh (trimesh,
    already scaled) that is its own convex hull (closed, the hull at most ``CONVEX_DEPTH``
    beyond it on average: the Panda's collision meshes) as a coal ``Convex`` of its
    vertices, the solid hull, whose GJK distance is about 10x cheaper than the triangle
    hierarchy's and which reads a shape inside it as overlapping (the hull contains the mesh:
    distances to it are never larger, collisions never fewer); any other closed mesh as an
    OBBRSS bounding-volume hierarchy of its triangles (a surface, made solid by
    robot/containment.py); a mesh that is not closed (it has no inside) as its convex hull, a
    solid that contains it, with a warning naming it (``where``)."""
    if shape == "box":
        return coal.Box(*params)
    if shape == "sphere":
        return coal.Sphere(params[0])
    if shape == "cylinder":
        return coal.Cylinder(params[0], params[1])
    verts = np.asarray(mesh.vertices, dtype=np.float64)
    closed = bool(mesh.is_watertight)
    if not closed:
        warnings.warn(f"{where}: the mesh is not closed ({len(mesh.faces)} triangles, "
                      "not watertight), so it has no inside: it is checked as its convex hull, "
                      "a solid containing it (close the mesh to check its own shape)",
                      OpenMeshWarning, stacklevel=2)
    if not closed or is_own_hull(mesh):
        return convex_hull_geometry(verts)
    model = coal.BVHModelOBBRSS()
    faces = np.asarray(mesh.faces, dtype=np.int64)
    model.beginModel(len(faces), len(verts))
    model.addVertices(verts)
    model.addTriangles(faces)
    model.endModel()
    return model


def convex_hull_geometry(vertices: np.ndarray) -> coal.Convex:
    """The convex hull of points [K, 3] as a coal solid: a new ``Convex`` that owns its points
    (not a BVH's, which would die), its bounding box computed (``convexHull`` does not; broad
    phases test that box)."""
    points = coal.StdVec_Vec3s()
    points.extend(list(np.asarray(vertices, dtype=np.float64)))
    hull = coal.Convex.convexHull(points, True, "Qt")
    hull.computeLocalAABB()
    return hull


class OpenMeshWarning(UserWarning):
    """A collision mesh is not closed and is checked as its convex hull."""


def checked_mesh(mesh: Any) -> Any:
    """The surface coal's geometry of ``mesh`` has (``coal_geometry``): its convex hull where
    coal holds a ``Convex`` (an open mesh, or one that is its own hull, whose hull can stand out
    of its triangles by a fraction of a millimetre), else the mesh: what bounding and covering
    spheres must contain."""
    return mesh.convex_hull if not mesh.is_watertight or is_own_hull(mesh) else mesh


def is_hollow(mesh: Any) -> bool:
    """Whether coal tests this mesh by its surface (closed, not its own convex hull): the
    shapes robot/containment.py makes solid."""
    return bool(mesh.is_watertight) and not is_own_hull(mesh)


CONVEX_DEPTH = 1e-5
"""A closed mesh counts as convex when its convex hull exceeds it by at most this mean depth (m):
(hull volume − mesh volume) / hull area (the Panda's meshes: about 1 µm)."""


def is_own_hull(mesh: Any) -> bool:
    """Whether a trimesh is closed and fills its convex hull (to ``CONVEX_DEPTH``)."""
    if not mesh.is_watertight:
        return False
    hull = mesh.convex_hull
    return bool(hull.area > 0 and hull.volume - abs(mesh.volume) <= CONVEX_DEPTH * hull.area)


def load_mesh(path: str | Path, scale: tuple[float, ...], where: str) -> Any:
    """A triangle mesh (trimesh) from an STL/OBJ/DAE file, scaled per axis."""
    import trimesh

    try:
        mesh = trimesh.load(str(path), force="mesh")
    except Exception as exc:  # trimesh raises many types for unreadable files
        raise InputError(f"{where}: cannot read mesh {path} ({type(exc).__name__}: {exc})") \
            from None
    if not hasattr(mesh, "faces") or len(mesh.faces) == 0:
        raise InputError(f"{where}: mesh {path} has no triangles")
    mesh = mesh.copy()
    mesh.apply_scale(np.asarray(scale, dtype=np.float64))
    return mesh


def obstacle_meshes(obstacles: tuple[Obstacle, ...]) -> list[Any]:
    """The trimesh of each mesh obstacle (scaled, its own frame), None for primitives."""
    return [load_mesh(ob.mesh_file, ob.params, f"obstacle {ob.name!r}")
            if ob.shape == "mesh" else None for ob in obstacles]


def scene_geometries(obstacles: tuple[Obstacle, ...], meshes: list[Any] | None = None
                     ) -> list[coal.CollisionGeometry]:
    """One coal geometry per obstacle, in its own frame (``Obstacle.pose`` places it);
    ``meshes``: ``obstacle_meshes(obstacles)`` where already loaded."""
    meshes = obstacle_meshes(obstacles) if meshes is None else meshes
    return [coal_geometry(ob.shape, ob.params, m, f"{ob.mesh_file} (obstacle {ob.name!r})")
            for ob, m in zip(obstacles, meshes, strict=True)]
