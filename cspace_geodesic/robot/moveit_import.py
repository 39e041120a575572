"""A MoveIt planning scene (and motion-plan request) as a robot TOML that ``train`` reads:
``import_moveit`` (the ``import-moveit`` command's work, cli/moveit_commands.py, and what the
MotionBenchMaker benchmark calls per problem); ``find_problems``: the sceneK.yaml /
requestK.yaml pairs of a problem set laid out as MotionBenchMaker's (benchmarks/mbm)."""

from __future__ import annotations

import os
import re
import tempfile
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from cspace_geodesic.core.atomic_io import write_atomic
from cspace_geodesic.core.errors import InputError
from cspace_geodesic.core.toml_fields import read_toml
from cspace_geodesic.robot.description import (
    RobotDescription,
    load_robot_description,
    robot_description_from_mapping,
)
from cspace_geodesic.robot.moveit_request import MotionRequest, load_moveit_request
from cspace_geodesic.robot.moveit_scene import load_moveit_scene
from cspace_geodesic.robot.obstacle import Obstacle
from cspace_geodesic.robot.resources import ERD_PREFIX


def import_moveit(scene: Path, request: Path | None, robot: Path, out: Path,
                  name: str | None = None) -> str:
    """Write OUT.toml (``robot``'s arm with the MoveIt ``scene`` as its whole scene, and the
    ``request``'s start and goal as its configurations ``start`` and ``goal``) and its inline
    meshes (STL beside it), after checking the result (limits, collisions of start and goal) by
    building the Robot in memory; on any error (an InputError naming the file) nothing is
    written. Returns the one-line report ``import-moveit`` prints."""
    if out.suffix.lower() != ".toml":
        raise InputError(f"--out: expected a robot config path ending in .toml, got {out}")
    name = out.stem if name is None else name
    if not name.strip():
        raise InputError("--name: expected a non-empty robot name")
    base = load_robot_description(robot)
    if base.obstacles:
        raise InputError(f"{robot}: has a scene of its own ({len(base.obstacles)} "
                         f"obstacles); import-moveit writes the MoveIt scene as the whole "
                         f"scene: give a robot config without [scene]")
    out_dir = out.resolve().parent
    with tempfile.TemporaryDirectory(prefix="cspace-geodesic-import-") as tmp:
        obstacles = load_moveit_scene(scene, mesh_dir=Path(tmp))
        motion = load_moveit_request(request, base) if request else None
        goal = "goal" if motion else read_toml(robot)["goal"]
        mapping = robot_mapping(base, name, out_dir, motion, goal)
        source = f"{scene} with {request or robot}"
        arm = _checked_robot(mapping, base, obstacles, out_dir, source)
        if motion is not None:
            load_moveit_request(request, base, held=arm.fixed)  # every joint, with URDF limits
            problem = arm.why_not_free(np.array(motion.start))
            if problem:
                raise InputError(f"{request}: start {np.round(motion.start, 4).tolist()} "
                                 f"is not free: {problem}")
        inline = Path(tmp).resolve()
        copies = {o.mesh_file: out_dir / f"{out.stem}-{Path(o.mesh_file).name}"
                  for o in obstacles if o.mesh_file and Path(o.mesh_file).parent == inline}
        mapping["scene"] = {"obstacles": [_relative_mesh(o, copies, out_dir).to_mapping()
                                          for o in obstacles]}
        header = "\n".join([f"Written by cspace-geodesic import-moveit from {scene}",
                            *([f"with the request {request}"] if request else []),
                            f"on the robot {robot}."])
        _write(out, "".join(f"# {line}\n" for line in header.splitlines())
               + tomli_w.dumps(mapping), copies)
    what = (f"start {np.round(motion.start, 4).tolist()}, goal "
            f"{np.round(motion.goal, 4).tolist()} from {request}" if motion
            else f"goal {goal!r} of {robot}")
    meshes = f", {len(copies)} mesh file(s) beside it" if copies else ""
    return f"{out}: robot {name!r}, {len(obstacles)} obstacles from {scene}{meshes}; {what}"


def robot_mapping(base: RobotDescription, name: str, out_dir: Path,
                  request: MotionRequest | None, goal: Any) -> dict[str, Any]:
    """The robot TOML (without its scene) of ``base`` written into ``out_dir``: references
    rewritten to resolve from there, ``start`` and ``goal`` of ``request`` added to the named
    configurations (replacing any of those names), ``goal`` as given."""
    mapping = {"name": name, "urdf": _reference(base.urdf_ref, base.urdf, out_dir)}
    if base.srdf_ref is not None and base.srdf is not None:
        mapping["srdf"] = _reference(base.srdf_ref, base.srdf, out_dir)
    mapping |= {k: v for k, v in base.to_mapping().items() if k not in mapping}
    mapping["goal"] = goal
    if request is not None:
        mapping["configurations"].update(start=list(request.start), goal=list(request.goal))
    del mapping["scene"]
    return mapping


def _checked_robot(mapping: dict[str, Any], base: RobotDescription,
                   obstacles: tuple[Obstacle, ...], out_dir: Path, source: str):
    """The Robot of ``mapping`` and ``obstacles``, every file absolute (OUT's folder may not
    exist yet): building it checks the scene and the goal (limits, collisions)."""
    from cspace_geodesic.robot.arm import Robot

    files = {key: str(path) for key, ref, path in (("urdf", base.urdf_ref, base.urdf),
                                                   ("srdf", base.srdf_ref, base.srdf))
             if ref is not None and not ref.startswith(ERD_PREFIX)}
    scene = {"obstacles": [replace(o, mesh_ref=o.mesh_file).to_mapping() for o in obstacles]}
    return Robot(robot_description_from_mapping({**mapping, **files, "scene": scene}, out_dir,
                                                source))


def _reference(ref: str, resolved: Path, out_dir: Path) -> str:
    """``ref`` as a config in ``out_dir`` names the same file."""
    return ref if ref.startswith(ERD_PREFIX) else os.path.relpath(resolved, out_dir)


def _relative_mesh(ob: Obstacle, copies: dict[str, Path], out_dir: Path) -> Obstacle:
    """``ob`` with its mesh referred to from ``out_dir`` (a copy beside OUT, or the file)."""
    if ob.mesh_file is None:
        return ob
    target = copies.get(ob.mesh_file, Path(ob.mesh_file))
    return replace(ob, mesh_ref=os.path.relpath(target, out_dir))


def _write(out: Path, text: str, copies: dict[str, Path]) -> None:
    """The mesh copies, then OUT (each atomically); a failure removes the copies made."""
    made = []
    try:
        for src, dst in copies.items():
            data = Path(src).read_bytes()
            if not (dst.is_file() and dst.read_bytes() == data):
                write_atomic(dst, lambda tmp, data=data: tmp.write_bytes(data))
                made.append(dst)
        write_atomic(out, lambda tmp: tmp.write_text(text))
    except BaseException:
        for path in made:
            path.unlink(missing_ok=True)
        raise


def find_problems(folder: Path, scenarios: list[str] | None, limit: int | None
                  ) -> list[dict]:
    """Every sceneK.yaml with its requestK.yaml under ``folder``: [{name, scenario, scene,
    request}], sorted; a scene without its request is an InputError naming both files."""
    wanted = None if scenarios is None else {s.removesuffix("_panda") for s in scenarios}
    problems, per = [], {}
    for scene in sorted(folder.rglob("scene*.yaml")):
        m = re.fullmatch(r"scene(\d+)\.yaml", scene.name)
        if not m:
            continue
        request = scene.with_name(f"request{m.group(1)}.yaml")
        if not request.is_file():
            raise InputError(f"{scene}: no request file {request.name} beside it")
        scenario = scene.parent.name.removesuffix("_panda")
        if wanted is not None and scenario not in wanted:
            continue
        per[scenario] = per.get(scenario, 0) + 1
        if limit is not None and per[scenario] > limit:
            continue
        problems.append({"name": f"{scenario}-{m.group(1)}", "scenario": scenario,
                         "scene": scene, "request": request})
    if not problems:
        raise InputError(f"{folder}: no sceneK.yaml / requestK.yaml pairs"
                         + ("" if wanted is None else f" for scenarios {sorted(wanted)}"))
    return problems
