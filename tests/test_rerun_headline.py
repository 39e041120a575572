"""evaluation/headline_rerun.py (`cspace-geodesic results rerun`): its jobs re-run every result
the README's headline tables quote, with the commands the README writes next to them."""

from __future__ import annotations

import fnmatch
import shlex
from pathlib import Path

from mbm_problems import MBM_PROBLEMS  # noqa: E402

from cspace_geodesic.evaluation import headline_rerun as rerun_headline
from cspace_geodesic.evaluation import results_check as check_results

ROOT = Path(__file__).resolve().parents[1]


def test_every_headline_result_has_a_job_that_writes_it() -> None:
    """Shown to fail by dropping a job (e.g. raw-ur5-seed0) from JOBS."""
    marked = {m for name in check_results.READMES if (ROOT / name).is_file()
              for m in check_results.headline_results((ROOT / name).read_text())}
    assert len(marked) >= 8  # 3 comparisons, 4 raw-success rows, the MBM summary
    globs = [g for job in rerun_headline.JOBS for g in job.results] + list(
        rerun_headline.MBM_SUMMARY)
    missing = [m for m in marked if not any(fnmatch.fnmatch(m, g) for g in globs)]
    assert not missing, f"headline results no job re-runs: {missing}"


def test_each_job_runs_a_command_the_readme_or_docs_write() -> None:
    """The robots-against-OMPL jobs are the README's commands word for word; every job runs a
    study file that reads with its overrides."""
    from cspace_geodesic.studies.study_file import read_study

    readme = "\n".join((ROOT / name).read_text() for name in check_results.READMES
                       if (ROOT / name).is_file())
    for job in rerun_headline.JOBS:
        assert job.command[:2] == [rerun_headline.CLI, "study"], job.name
        overrides = [job.command[k + 1] for k, w in enumerate(job.command) if w == "--set"]
        read_study(ROOT / job.command[2], overrides)
        if job.name.startswith("compare-"):
            words = " ".join(shlex.quote(w) for w in job.command)
            assert words in readme, f"{job.name}: {words!r} is not the README's command"


def test_a_job_missing_a_result_it_must_leave_is_not_current() -> None:
    """A run cut off part way (a scenario with one problem's row not written) must run again.
    Shown to fail by dropping the ``missing`` term from ``state`` (the job then reads
    current and is skipped, as table_under_pick was on 2026-12-23)."""
    kept = "experiments/results/planar2/compare.json"
    gone = "experiments/results/planar2/gone.json"
    job = rerun_headline.Job("x", 1.0, [rerun_headline.CLI, "study", "x.toml"], (kept,),
                             lambda: [kept, gone])
    assert rerun_headline.missing(job) == [gone]
    assert "1 missing" in rerun_headline.state(job, rerun_headline.not_current(job),
                                                rerun_headline.missing(job))


def test_each_mbm_job_expects_a_row_per_shipped_problem() -> None:
    jobs = [j for j in rerun_headline.JOBS if j.name.startswith("mbm-")]
    for job in jobs:
        scenario = job.name.removeprefix("mbm-")
        scenes = sorted((MBM_PROBLEMS / f"{scenario}_panda").glob("scene*.yaml"))
        rows = job.expected()
        assert len(rows) == len(scenes) > 0, job.name
        assert all(fnmatch.fnmatch(r, job.results[0]) for r in rows), job.name
