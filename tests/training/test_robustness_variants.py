"""evaluation/robustness.py: a lever's table against the fit rule, from the committed records
(a lever is compared on the seeds both have, nothing else)."""

import json
from pathlib import Path

import numpy as np

from cspace_geodesic.evaluation import robustness as rs

OUT = Path(__file__).resolve().parents[2] / "experiments" / "results" / "robustness"


def test_the_lever_table_counts_the_committed_records():
    jobs = [("maze", 100, s) for s in range(10)]
    both = [j for j in jobs
            if rs.record_path(OUT, *j).exists() and rs.record_path(OUT, *j, "to-max").exists()]
    assert both, "the to-max records are committed"
    table = rs.lever_table(OUT, "to-max", jobs)
    row = next(line for line in table.splitlines() if line.startswith("| maze | 100 |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    errors = {side: np.array([json.loads(rs.record_path(OUT, *j, v).read_text())["fit"]
                              ["metrics"]["e_distance"] for j in both])
              for side, v in (("fit", None), ("variant", "to-max"))}
    assert int(cells[2]) == len(both)
    assert int(cells[3]) == int((errors["fit"] <= rs.GOOD).sum())
    assert int(cells[4]) == int((errors["variant"] <= rs.GOOD).sum())
    assert cells[6].startswith(f"{np.median(errors['variant']):.3f}")


def test_a_seed_without_a_lever_record_is_left_out(tmp_path):
    assert rs.lever_table(tmp_path, "to-max", [("maze", 100, 0)]).count("\n") == 2  # header
    assert set(rs.LEVERS) >= {"to-max"} and rs.LEVERS["to-max"]["min_iterations"] == 10_000


def test_the_polygons_are_found_by_name():
    assert rs.domain_spec("maze").endswith("experiments/paper/domains/maze.geojson")
    assert rs.domain_spec("non_convex") == "non_convex"
