"""The paired-runs runner (experiments/mbm/compare_paper_rule.toml) on the committed
MotionBenchMaker rows."""

from pathlib import Path

import pytest

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.studies import paired_runs
from cspace_geodesic.studies.study_file import read_study, run_study

REPO = Path(__file__).resolve().parents[2]
RESULTS = REPO / "experiments" / "results" / "mbm"


def test_a_run_against_itself_changes_nothing():
    rows = paired_runs.load_rows(RESULTS)
    summary, table = paired_runs.compare(rows, rows)
    assert summary["problems"] == len(rows) > 0
    assert summary["before"] == summary["after"]
    raw = 100 * summary["before"]["random_raw"]
    assert f"**{raw:.1f} → {raw:.1f} %**" in table


def test_only_the_problems_of_both_runs_are_compared():
    rows = paired_runs.load_rows(RESULTS)
    first = dict(list(rows.items())[:2])
    summary, table = paired_runs.compare(rows, first)
    assert summary["problems"] == 2 and table.count("\n") == 2 + 2 + 1


def test_the_study_writes_the_committed_table(tmp_path):
    study = read_study(REPO / "experiments/mbm/compare_paper_rule.toml")
    assert run_study(study, tmp_path / "c.md") == 0
    mine = (tmp_path / "c.md").read_text().split("\n", 3)[3]
    committed = (REPO / study.out).read_text().split("\n", 3)[3]
    assert mine == committed


def test_bad_folders_are_named(tmp_path):
    with pytest.raises(InputError, match="no problems/\\*.json"):
        paired_runs.load_rows(tmp_path)
    with pytest.raises(InputError, match="no ok problem in common"):
        paired_runs.compare({}, paired_runs.load_rows(RESULTS))
