"""experiments/mbm_compare.py on the committed MotionBenchMaker rows."""

from pathlib import Path

import mbm_compare
import pytest

RESULTS = Path(__file__).resolve().parents[2] / "experiments" / "results" / "mbm"


def test_a_run_against_itself_changes_nothing():
    rows = mbm_compare.load_rows(RESULTS)
    summary, table = mbm_compare.compare(rows, rows)
    assert summary["problems"] == len(rows) > 0
    assert summary["before"] == summary["after"]
    raw = 100 * summary["before"]["random_raw"]
    assert f"**{raw:.1f} → {raw:.1f} %**" in table


def test_only_the_problems_of_both_runs_are_compared():
    rows = mbm_compare.load_rows(RESULTS)
    first = dict(list(rows.items())[:2])
    summary, table = mbm_compare.compare(rows, first)
    assert summary["problems"] == 2 and table.count("\n") == 2 + 2 + 1


def test_bad_folders_are_named(tmp_path, capsys):
    with pytest.raises(SystemExit, match="no problems/\\*.json"):
        mbm_compare.main([str(tmp_path), str(RESULTS)])
    with pytest.raises(mbm_compare.InputError, match="no ok problem in common"):
        mbm_compare.compare({}, mbm_compare.load_rows(RESULTS))
