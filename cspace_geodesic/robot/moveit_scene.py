"""MoveIt planning scenes (YAML, e.g. MotionBenchMaker's ``sceneK.yaml``) as obstacles.

Read: ``world.collision_objects``, each with ``id``, ``primitives`` (``type`` box / sphere /
cylinder with MoveIt's ``dimensions``: box [x, y, z] full sizes, sphere [radius], cylinder
[height, radius], axis along local z as ours) and one ``primitive_poses`` entry per primitive,
``meshes`` with ``mesh_poses``, and an optional object ``pose`` composed in front of every shape
pose (world_T_shape = pose · shape_pose). A pose is ``position`` [x, y, z] or {x:, y:, z:} and
``orientation`` as a quaternion [x, y, z, w] or {x:, y:, z:, w:}, both required. Frames are the
robot's base frame (``header.frame_id`` is not interpreted).

A mesh is MoveIt's inline shape_msgs/Mesh (``vertices`` [{x, y, z}, ...] or [[x, y, z], ...],
``triangles`` [{vertex_indices: [a, b, c]}, ...] or [[a, b, c], ...]), written as a binary STL
(float32 vertices) named by its content hash into ``mesh_dir`` (default
``default_cache_dir() / "moveit-meshes"``), so the same mesh always gives the same file; or a
``resource`` / ``filename`` / ``file`` (a path relative to the YAML, or a ``file://`` URI) that
must exist.

Obstacle names: ``<id>`` for an object with one shape, ``<id>_<k>`` (k = 0, 1, ... over its
primitives, then its meshes) for several; names must be unique. Objects with ``operation:
remove`` (MoveIt's REMOVE, also as 1) are skipped; ``append`` and ``move`` are refused (not
meaningful in a whole scene). Not read: ``allowed_collision_matrix`` (self-collision pairs come
from the robot's SRDF), ``robot_state``, ``object_colors``, subframes and the object ``type``.
Planes and octomaps cannot be represented and are refused. Numbers that PyYAML reads as strings
(``1e-05``: YAML 1.1 floats need a dot) are accepted.
"""

from __future__ import annotations

import hashlib
import math
import os
import re
import struct
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from cspace_geodesic.core.atomic_io import write_atomic
from cspace_geodesic.core.cache import default_cache_dir
from cspace_geodesic.core.errors import InputError
from cspace_geodesic.core.toml_fields import read_yaml
from cspace_geodesic.robot.obstacle import Obstacle

_OBJECT_KEYS = {"id", "header", "pose", "type", "primitives", "primitive_poses", "meshes",
                "mesh_poses", "planes", "plane_poses", "subframe_names", "subframe_poses",
                "operation"}
_PRIMITIVES = {"box": 3, "sphere": 1, "cylinder": 2}
"""MoveIt primitive type -> number of dimensions."""
_PRIMITIVE_CODES = {1: "box", 2: "sphere", 3: "cylinder", 4: "cone"}
"""shape_msgs/SolidPrimitive's type constants."""
_MESH_FILE_KEYS = ("resource", "filename", "file")
_NUMBER = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?")


def default_mesh_dir() -> Path:
    """Where inline meshes are written: ``default_cache_dir() / "moveit-meshes"``."""
    return default_cache_dir() / "moveit-meshes"


def load_moveit_scene(path: str | Path, mesh_dir: Path | None = None) -> tuple[Obstacle, ...]:
    """The obstacles of a MoveIt planning-scene YAML (see the module docstring); an empty world
    gives none."""
    path = Path(path)
    return obstacles_from_moveit(read_yaml(path), path.resolve().parent, str(path),
                                 mesh_dir=mesh_dir)


def obstacles_from_moveit(raw: Any, base_dir: Path, source: str, prefix: str = "",
                          mesh_dir: Path | None = None) -> tuple[Obstacle, ...]:
    """The obstacles of a parsed planning scene; mesh files are relative to ``base_dir``, which
    is the folder ``prefix`` (relative) inside the robot config's folder (for ``mesh_ref``)."""
    if not isinstance(raw, dict):
        raise InputError(f"{source}: expected a MoveIt planning scene (a mapping with "
                         f"'world'), got {type(raw).__name__}")
    world = raw.get("world")
    if not isinstance(world, dict) or "collision_objects" not in world:
        raise InputError(f"{source}: missing field 'world.collision_objects' (a list of "
                         f"collision objects; [] for an empty world)")
    octomap = world.get("octomap")
    if isinstance(octomap, dict) and (octomap.get("octomap") or {}).get("data"):
        raise InputError(f"{source}: world.octomap: octomaps are not supported; give the "
                         f"obstacles as collision objects")
    objects = world["collision_objects"]
    if not isinstance(objects, list):
        raise InputError(f"{source}: world.collision_objects: expected a list, got {objects!r}")
    mesh_dir = default_mesh_dir() if mesh_dir is None else Path(mesh_dir)
    obstacles: list[Obstacle] = []
    for i, obj in enumerate(objects):
        obstacles += _collision_object(obj, f"{source}: world.collision_objects[{i}]",
                                       base_dir, prefix, mesh_dir)
    names = [o.name for o in obstacles]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise InputError(f"{source}: world.collision_objects: obstacle names must be unique "
                         f"(from 'id'); repeated: {dupes}")
    return tuple(obstacles)


def _collision_object(obj: Any, where: str, base_dir: Path, prefix: str,
                      mesh_dir: Path) -> list[Obstacle]:
    """The obstacles of one collision object (none when it is a REMOVE)."""
    if not isinstance(obj, dict):
        raise InputError(f"{where}: expected a mapping, got {obj!r}")
    unknown = sorted(set(obj) - _OBJECT_KEYS)
    if unknown:
        raise InputError(f"{where}: unknown field(s) {unknown}; expected some of "
                         f"{sorted(_OBJECT_KEYS)}")
    ident = obj.get("id")
    if isinstance(ident, int) and not isinstance(ident, bool):
        ident = str(ident)
    if not isinstance(ident, str) or not ident:
        raise InputError(f"{where}: field 'id' must be a non-empty string, got {ident!r}")
    where = f"{where} ({ident!r})"
    if _operation(obj.get("operation", "add"), where) == "remove":
        return []
    if obj.get("planes"):
        raise InputError(f"{where}: planes: infinite planes are not supported; use a thin box")
    frame = _pose(obj["pose"], f"{where}: pose") if obj.get("pose") is not None else None
    prims = _list(obj, "primitives", where)
    prim_poses = _list(obj, "primitive_poses", where)
    meshes = _list(obj, "meshes", where)
    mesh_poses = _list(obj, "mesh_poses", where)
    if len(prims) != len(prim_poses):
        raise InputError(f"{where}: primitive_poses: {len(prim_poses)} poses for "
                         f"{len(prims)} primitives (one pose per primitive)")
    if len(meshes) != len(mesh_poses):
        raise InputError(f"{where}: mesh_poses: {len(mesh_poses)} poses for {len(meshes)} "
                         f"meshes (one pose per mesh)")
    if not prims and not meshes:
        raise InputError(f"{where}: no primitives and no meshes (an object needs a shape)")
    shapes: list[tuple[str, tuple[float, ...], str | None, str | None, Any, str]] = []
    for k, prim in enumerate(prims):
        shape, params = _primitive(prim, f"{where}: primitives[{k}]")
        shapes.append((shape, params, None, None, prim_poses[k], f"{where}: primitive_poses[{k}]"))
    for k, mesh in enumerate(meshes):
        file, ref = _mesh(mesh, f"{where}: meshes[{k}]", base_dir, prefix, mesh_dir)
        shapes.append(("mesh", (1.0, 1.0, 1.0), file, ref, mesh_poses[k],
                       f"{where}: mesh_poses[{k}]"))
    out = []
    for k, (shape, params, file, ref, pose_raw, pose_where) in enumerate(shapes):
        position, quat = _pose(pose_raw, pose_where)
        if frame is not None:
            position, quat = _compose(frame, (position, quat))
        out.append(Obstacle(name=ident if len(shapes) == 1 else f"{ident}_{k}", shape=shape,
                            params=params, position=position, quaternion=quat,
                            mesh_file=file, mesh_ref=ref))
    return out


def _operation(value: Any, where: str) -> str:
    """'add' or 'remove' from MoveIt's operation (a name or its byte code, 0 ADD, 1 REMOVE)."""
    if isinstance(value, bytes) and len(value) == 1:
        value = value[0]
    names = {0: "add", 1: "remove", 2: "append", 3: "move"}
    op = names.get(value) if isinstance(value, int) and not isinstance(value, bool) else (
        value.lower() if isinstance(value, str) else None)
    if op not in ("add", "remove"):
        raise InputError(f"{where}: operation: expected 'add' or 'remove' (0 or 1; append and "
                         f"move do not apply to a whole scene), got {value!r}")
    return op


def _list(obj: dict[str, Any], key: str, where: str) -> list[Any]:
    value = obj.get(key)
    if value is None:
        return []
    if not isinstance(value, list):
        raise InputError(f"{where}: {key}: expected a list, got {value!r}")
    return value


def yaml_number(value: Any, where: str) -> float:
    """A finite float from a YAML number (or a string PyYAML left unparsed, like '1e-05')."""
    number = float(value) if isinstance(value, str) and _NUMBER.fullmatch(value.strip()) \
        else value
    if isinstance(number, int) and not isinstance(number, bool):
        number = float(number) if abs(number) < 2**1023 else math.inf
    if not isinstance(number, float) or not math.isfinite(number):
        raise InputError(f"{where}: expected a finite number, got {value!r}")
    return number


def _vector(value: Any, keys: str, where: str) -> tuple[float, ...]:
    """A list of len(keys) numbers, or a mapping with exactly ``keys`` ('xyz', 'xyzw')."""
    if isinstance(value, dict):
        if set(value) != set(keys):
            raise InputError(f"{where}: expected the fields {list(keys)}, got {sorted(value)}")
        return tuple(yaml_number(value[k], f"{where}.{k}") for k in keys)
    if not isinstance(value, list) or len(value) != len(keys):
        got = f"{len(value)} values" if isinstance(value, list) else repr(value)
        raise InputError(f"{where}: expected [{', '.join(keys)}] or {{{', '.join(keys)}}}, "
                         f"got {got}")
    return tuple(yaml_number(v, f"{where}[{i}]") for i, v in enumerate(value))


Pose = tuple[tuple[float, float, float], tuple[float, float, float, float]]
"""(position, quaternion x, y, z, w unit)."""


def _pose(raw: Any, where: str) -> Pose:
    """A geometry_msgs/Pose: ``position`` and ``orientation`` (normalised; zero refused)."""
    if not isinstance(raw, dict) or set(raw) != {"position", "orientation"}:
        got = sorted(raw) if isinstance(raw, dict) else repr(raw)
        raise InputError(f"{where}: expected a pose with fields 'position' and 'orientation', "
                         f"got {got}")
    position = _vector(raw["position"], "xyz", f"{where}.position")
    quat = np.array(_vector(raw["orientation"], "xyzw", f"{where}.orientation [x, y, z, w]"))
    scale = np.max(np.abs(quat))
    if not scale > 0:  # MoveIt would warn and use no rotation; here it is an error
        raise InputError(f"{where}.orientation: the quaternion is zero; no rotation is "
                         f"[0, 0, 0, 1]")
    quat = quat / scale  # no overflow in the norm
    quat = quat / np.linalg.norm(quat)
    return position, tuple(float(v) for v in quat)  # type: ignore[return-value]


def _compose(a: Pose, b: Pose) -> Pose:
    """The pose a · b (b expressed in a's frame, given in the world frame)."""
    ra = Rotation.from_quat(a[1])
    position = np.asarray(a[0]) + ra.apply(b[0])
    quat = (ra * Rotation.from_quat(b[1])).as_quat()
    return (tuple(float(v) for v in position),  # type: ignore[return-value]
            tuple(float(v) for v in quat))


def _primitive(prim: Any, where: str) -> tuple[str, tuple[float, ...]]:
    """(our shape, our params) of a shape_msgs/SolidPrimitive."""
    if not isinstance(prim, dict) or "type" not in prim or "dimensions" not in prim:
        raise InputError(f"{where}: expected fields 'type' and 'dimensions', got {prim!r}")
    kind = prim["type"]
    if isinstance(kind, int) and not isinstance(kind, bool):
        kind = _PRIMITIVE_CODES.get(kind, kind)
    if isinstance(kind, str):
        kind = kind.lower()
    if kind not in _PRIMITIVES:
        raise InputError(f"{where}: type: expected one of {list(_PRIMITIVES)}, got "
                         f"{prim['type']!r}")
    dims = prim["dimensions"]
    n = _PRIMITIVES[kind]
    layout = {"box": "[x, y, z]", "sphere": "[radius]", "cylinder": "[height, radius]"}[kind]
    if not isinstance(dims, list) or len(dims) != n:
        got = f"{len(dims)} values" if isinstance(dims, list) else repr(dims)
        raise InputError(f"{where}: dimensions: a {kind} needs {n} value(s) {layout}, got {got}")
    values = tuple(yaml_number(v, f"{where}: dimensions[{i}]") for i, v in enumerate(dims))
    if not all(v > 0 for v in values):
        raise InputError(f"{where}: dimensions: every value of {layout} must be > 0, got "
                         f"{list(values)}")
    if kind == "cylinder":
        height, radius = values
        return "cylinder", (radius, height)
    return kind, values


def _mesh(mesh: Any, where: str, base_dir: Path, prefix: str,
          mesh_dir: Path) -> tuple[str, str]:
    """(absolute file, reference as a config would give it) of one mesh."""
    if not isinstance(mesh, dict):
        raise InputError(f"{where}: expected a mapping, got {mesh!r}")
    refs = [k for k in _MESH_FILE_KEYS if k in mesh]
    inline = [k for k in ("vertices", "triangles") if k in mesh]
    if refs and inline or len(refs) > 1 or not refs and not inline:
        raise InputError(f"{where}: expected either 'vertices' and 'triangles' (an inline "
                         f"mesh) or one of {list(_MESH_FILE_KEYS)} (a file), got {sorted(mesh)}")
    if refs:
        spec = mesh[refs[0]]
        if not isinstance(spec, str) or not spec:
            raise InputError(f"{where}: {refs[0]}: expected a file path, got {spec!r}")
        file = Path(spec.removeprefix("file://")).expanduser()
        path = file if file.is_absolute() else base_dir / file
        if not path.is_file():
            raise InputError(f"{where}: {refs[0]}: mesh file not found: {path}")
        ref = str(file) if file.is_absolute() else os.path.normpath(Path(prefix) / file)
        return str(path.resolve()), ref
    vertices, triangles = _inline_mesh(mesh, where)
    path = write_stl(vertices, triangles, mesh_dir)
    return str(path), str(path)


def _inline_mesh(mesh: dict[str, Any], where: str) -> tuple[np.ndarray, np.ndarray]:
    """Vertices [V, 3] float64 and triangles [T, 3] int64 of a shape_msgs/Mesh."""
    raw_v, raw_t = mesh.get("vertices"), mesh.get("triangles")
    if not isinstance(raw_v, list) or not raw_v:
        raise InputError(f"{where}: vertices: expected a non-empty list of points, got "
                         f"{raw_v!r}")
    if not isinstance(raw_t, list) or not raw_t:
        raise InputError(f"{where}: triangles: the mesh has no triangles")
    vertices = np.array([_vector(v, "xyz", f"{where}: vertices[{i}]")
                         for i, v in enumerate(raw_v)], dtype=np.float64)
    triangles = np.empty((len(raw_t), 3), dtype=np.int64)
    for i, tri in enumerate(raw_t):
        idx = tri.get("vertex_indices") if isinstance(tri, dict) and set(tri) == {
            "vertex_indices"} else tri
        if not isinstance(idx, list) or len(idx) != 3 or not all(
                isinstance(j, int) and not isinstance(j, bool) for j in idx):
            raise InputError(f"{where}: triangles[{i}]: expected 3 vertex indices [a, b, c] "
                             f"or {{vertex_indices: [a, b, c]}}, got {tri!r}")
        bad = [j for j in idx if not 0 <= j < len(vertices)]
        if bad:
            raise InputError(f"{where}: triangles[{i}]: vertex index {bad[0]} is out of range "
                             f"(the mesh has {len(vertices)} vertices, 0..{len(vertices) - 1})")
        triangles[i] = idx
    return vertices, triangles


def stl_bytes(vertices: np.ndarray, triangles: np.ndarray) -> bytes:
    """A binary STL of vertices [V, 3] and triangles [T, 3] (float32, unit face normals)."""
    corners = vertices[triangles]  # [T, 3, 3]
    normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.divide(normals, length, out=np.zeros_like(normals), where=length > 0)
    record = np.zeros(len(triangles), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)),
                                             ("attr", "<u2")])
    record["n"], record["v"] = normals, corners
    header = b"cspace-geodesic: a MoveIt inline mesh".ljust(80, b" ")
    return header + struct.pack("<I", len(triangles)) + record.tobytes()


def write_stl(vertices: np.ndarray, triangles: np.ndarray, folder: Path) -> Path:
    """Write the mesh as ``folder/mesh-<sha256[:16]>.stl`` (atomically, unless that file is
    already there) and return its path: the same mesh always gives the same file."""
    data = stl_bytes(vertices, triangles)
    path = Path(folder).resolve() / f"mesh-{hashlib.sha256(data).hexdigest()[:16]}.stl"
    if not (path.is_file() and path.read_bytes() == data):
        write_atomic(path, lambda tmp: tmp.write_bytes(data))
    return path
