"""Plan with mplib (C++ OMPL RRTConnect + FCL) in mplib's own environment: a problem file in, a
result file out. Run by ``cspace_geodesic.evaluation.mplib_baseline`` as

    .venv-mplib/bin/python cspace_geodesic/evaluation/mplib_runner.py PROBLEM.json RESULT.json

with nothing of this project imported (mplib 0.2.1 needs numpy < 2, pinocchio's wheel numpy >= 2:
they do not share an environment). The problem holds the URDF (mesh paths relative to it),
SRDF, move group, joint names and held values, the obstacles (box, sphere, cylinder or mesh, with
world poses) and the queries; the result, per query, mplib's status, its seconds and its
trajectory in the problem's joint order.
"""

from __future__ import annotations

import json
import sys
import time

import mplib
import numpy as np
from mplib.collision_detection import fcl


def _geometry(ob: dict):
    shape, params = ob["shape"], ob["params"]
    if shape == "box":
        return fcl.Box(np.asarray(params, dtype=np.float64))
    if shape == "sphere":
        return fcl.Sphere(float(params[0]))
    if shape == "cylinder":
        return fcl.Cylinder(float(params[0]), float(params[1]))
    return fcl.load_mesh_as_BVH(ob["mesh_file"], np.asarray(params, dtype=np.float64))


def main(problem_path: str, result_path: str) -> None:
    with open(problem_path) as f:
        problem = json.load(f)
    mplib.pymp.set_global_seed(int(problem["seed"]))
    planner = mplib.Planner(urdf=problem["urdf"], srdf=problem["srdf"],
                            move_group=problem["move_group"])
    for ob in problem["obstacles"]:
        x, y, z, w = ob["quaternion_xyzw"]
        pose = mplib.Pose(np.asarray(ob["position"], dtype=np.float64), np.array([w, x, y, z]))
        planner.planning_world.add_object(ob["name"], fcl.CollisionObject(_geometry(ob), pose))
    names = list(planner.user_joint_names)
    group = [names[i] for i in planner.move_group_joint_indices]
    active = problem["joints"]
    if sorted(group) != sorted(active):
        raise SystemExit(f"mplib's move group {problem['move_group']!r} moves {group}, the "
                         f"problem's joints are {active}")
    held = problem["held"]
    index = [names.index(j) for j in active]
    to_group = [active.index(j) for j in group]  # problem order -> group order
    to_active = [group.index(j) for j in active]  # group order -> problem order
    out = []
    for query in problem["queries"]:
        qpos = np.array([held.get(j, 0.0) for j in names], dtype=np.float64)
        qpos[index] = query["start"]
        goal = np.asarray(query["goal"], dtype=np.float64)[to_group]
        t0 = time.perf_counter()
        r = planner.plan_qpos([goal], qpos, planning_time=float(problem["planning_time"]),
                              time_step=float(problem["time_step"]))
        seconds = time.perf_counter() - t0
        path = np.asarray(r.get("position", np.zeros((0, len(group)))), dtype=np.float64)
        path = path.reshape(-1, len(group))[:, to_active]
        out.append({"status": str(r["status"]), "seconds": seconds, "path": path.tolist()})
    with open(result_path, "w") as f:
        json.dump({"mplib": mplib.__version__, "joints": names, "queries": out}, f)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
