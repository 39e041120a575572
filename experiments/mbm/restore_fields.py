"""Train again the fields of stored MotionBenchMaker rows whose field folder is gone, then add
the sliding descent's records to those rows (issue 43, item 3).

A row's field is what its sliding records must come from; the work folders are shared by
studies, so some were overwritten. For each row of the study whose field is gone this takes
the study's ``plan``, refuses it unless it keys the problem as the row says (so it is what made
the row), trains with the row's thread count from the study's cached banks and data
(``train_problem``, the benchmark's own code), and calls ``add_slide``, which adds nothing
unless the new field re-plans the row's raw records exactly. A field that comes out otherwise
(training that does not repeat bit for bit) is reported and its row left as it was.

    OMP_NUM_THREADS=1 .venv/bin/python experiments/mbm/restore_fields.py \
        experiments/mbm/benchmark.toml bookshelf_small-0001 ...
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from cspace_geodesic.core.atomic_io import write_json
from cspace_geodesic.evaluation.problem_queries import add_slide, train_problem
from cspace_geodesic.robot.moveit_import import find_problems
from cspace_geodesic.studies.robot_queries import ROOT, problem_key
from cspace_geodesic.studies.study_file import Study, read_study


def restore(study: Study, name: str) -> str:
    """Re-train the field of the study's row of problem ``name`` where it is gone and add its
    sliding records; what happened."""
    config = study.config
    file = study.out / "problems" / f"{name}.json"
    if not file.is_file():
        return f"{file}: no such row"
    row = json.loads(file.read_text())
    if row.get("status") != "ok" or any("slide" in q for q in row["queries"]):
        return "nothing to do"
    field = ROOT / row["field"]
    if (field / "model.pt").is_file():
        return f"its field is there ({field}): the study run adds the sliding records"
    problem = next((p for p in find_problems(Path(config.problems), None, None)
                    if p["name"] == name), None)
    if problem is None:
        return f"problem {name} not found under {config.problems}"
    if problem_key(config.plan, problem) != row["key"]:
        return f"{study.path} does not key the problem as the row does: not restored"
    torch.set_num_threads(int(row.get("threads", config.threads)))
    cache = Path(config.cache_dir) if config.cache_dir else Path(config.work) / "cache"
    run, status = train_problem(config.plan, problem, field.parent, cache)
    if run is None:
        return f"training failed: {status}"
    added = add_slide({k: v for k, v in row.items() if k != "slide_unavailable"}, field)
    if "slide_unavailable" in added:
        return f"retrained, but not the row's field: {added['slide_unavailable']}"
    write_json(file, added)
    return "retrained; the sliding records added"


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("study", type=Path, help="the robot-queries study file of the rows")
    p.add_argument("problems", nargs="+", help="problem names, e.g. box-0001")
    args = p.parse_args(argv)
    study = read_study(args.study)
    for name in args.problems:
        print(f"{name}: {restore(study, name)}", flush=True)


if __name__ == "__main__":
    main()
