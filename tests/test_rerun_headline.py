"""experiments/rerun_headline.py: its jobs re-run every result the README's headline tables
quote, with the commands the README writes next to them."""

from __future__ import annotations

import fnmatch
import shlex
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "experiments"))
import check_results  # noqa: E402
import rerun_headline  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def test_every_headline_result_has_a_job_that_writes_it() -> None:
    """Shown to fail by dropping a job (e.g. raw-ur5-seed0) from JOBS."""
    marked = check_results.headline_results((ROOT / "README.md").read_text())
    assert len(marked) >= 8  # 3 comparisons, 4 raw-success rows, the MBM summary
    globs = [g for job in rerun_headline.JOBS for g in job.results] + list(
        rerun_headline.MBM_SUMMARY)
    missing = [m for m in marked if not any(fnmatch.fnmatch(m, g) for g in globs)]
    assert not missing, f"headline results no job re-runs: {missing}"


def test_each_job_runs_a_command_the_readme_or_docs_write() -> None:
    """The robots-against-OMPL jobs are the README's commands word for word (bar the
    OMPL parallelism); every job's script exists."""
    readme = (ROOT / "README.md").read_text()
    for job in rerun_headline.JOBS:
        assert (ROOT / job.command[0]).is_file(), job.name
        if job.name.startswith("compare-"):
            words = " ".join(shlex.quote(w) for w in job.command)
            assert words in readme, f"{job.name}: {words!r} is not the README's command"
