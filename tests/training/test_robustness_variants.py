"""experiments/robustness_sweep.py --variant: its table against the fit rule, from the committed
records (a variant is compared on the seeds both have, nothing else)."""

import json

import numpy as np
import robustness_sweep as rs


def test_the_variant_table_counts_the_committed_records():
    jobs = [("maze", 100, s) for s in range(10)]
    both = [j for j in jobs
            if rs.record_path(*j).exists() and rs.record_path(*j, "to-max").exists()]
    assert both, "the to-max records are committed"
    table = rs.variant_table("to-max", jobs)
    row = next(line for line in table.splitlines() if line.startswith("| maze | 100 |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    errors = {side: np.array([json.loads(rs.record_path(*j, v).read_text())["fit"]["metrics"]
                              ["e_distance"] for j in both])
              for side, v in (("fit", None), ("variant", "to-max"))}
    assert int(cells[2]) == len(both)
    assert int(cells[3]) == int((errors["fit"] <= rs.GOOD).sum())
    assert int(cells[4]) == int((errors["variant"] <= rs.GOOD).sum())
    assert cells[6].startswith(f"{np.median(errors['variant']):.3f}")


def test_a_seed_without_a_variant_record_is_left_out(tmp_path, monkeypatch):
    monkeypatch.setattr(rs, "OUT", tmp_path)
    assert rs.variant_table("to-max", [("maze", 100, 0)]).count("\n") == 2  # the header only
    assert set(rs.VARIANTS) >= {"to-max"} and rs.VARIANTS["to-max"]["min_iterations"] == 10_000
