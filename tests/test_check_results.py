"""evaluation/results_check.py (`cspace-geodesic results check`): every committed result is
listed (CI runs the report mode), and a result is stale exactly when code it depends on
changed, when it ran on uncommitted changes to it, or when its configuration differs."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from cspace_geodesic.evaluation import results_check as check_results

REPO = Path(__file__).resolve().parents[1]


def git(root: Path, *args: str) -> str:
    return subprocess.run(["git", "-C", str(root), *args], check=True, capture_output=True,
                          text=True).stdout.strip()


@pytest.fixture
def checkout(tmp_path):
    """A tiny checkout: a script importing a package module, one result of the script."""
    root = tmp_path / "repo"
    (root / "cspace_geodesic").mkdir(parents=True)
    (root / "experiments" / "results").mkdir(parents=True)
    (root / "cspace_geodesic" / "__init__.py").write_text("")
    (root / "cspace_geodesic" / "m.py").write_text('"""Doc."""\n\n\ndef f():\n    return 1\n')
    (root / "cspace_geodesic" / "other.py").write_text("X = 1\n")
    (root / "experiments" / "s.py").write_text("def main():\n    from cspace_geodesic.m import f"
                                               "\n    return f()\n")
    git(tmp_path, "init", "-q", str(root))
    git(root, "config", "user.email", "t@t")
    git(root, "config", "user.name", "t")
    git(root, "add", ".")
    git(root, "commit", "-q", "-m", "code")
    commit = git(root, "rev-parse", "HEAD")
    result = {"value": 1, "provenance": {"git_commit": commit, "git_dirty_files": [],
                                         "command": ["experiments/s.py"], "config_hash": "x"}}
    (root / "experiments" / "results" / "r.json").write_text(json.dumps(result))
    (root / "experiments" / "results" / "old.json").write_text("{}")
    git(root, "add", ".")
    git(root, "commit", "-q", "-m", "results")
    check_results.reset(root)
    yield root
    check_results.reset(REPO)


def status(root: Path, name: str) -> check_results.Report:
    check_results.reset(root)
    return check_results.judge(f"experiments/results/{name}", set())


def commit_all(root: Path, message: str) -> None:
    git(root, "commit", "-q", "-am", message)


def test_a_code_change_in_a_dependency_makes_a_result_stale(checkout) -> None:
    assert status(checkout, "r.json").status == "current"
    (checkout / "cspace_geodesic" / "other.py").write_text("X = 2\n")  # not a dependency
    commit_all(checkout, "other")
    assert status(checkout, "r.json").status == "current"
    m = checkout / "cspace_geodesic" / "m.py"
    m.write_text('"""Another docstring."""\n\n\ndef f():  # a comment\n    return 1\n')
    commit_all(checkout, "docs only")
    assert status(checkout, "r.json").status == "current"
    m.write_text('"""Doc."""\n\n\ndef f():\n    return 2\n')
    assert status(checkout, "r.json").status == "stale"  # uncommitted counts: current code
    commit_all(checkout, "code")
    report = status(checkout, "r.json")
    assert report.status == "stale" and "cspace_geodesic/m.py" in report.reason


def test_a_result_run_on_uncommitted_changes_is_stale(checkout) -> None:
    path = checkout / "experiments" / "results" / "r.json"
    obj = json.loads(path.read_text())
    obj["provenance"]["git_dirty_files"] = ["cspace_geodesic/m.py"]
    path.write_text(json.dumps(obj))
    report = status(checkout, "r.json")
    assert report.status == "stale" and "uncommitted" in report.reason


def test_a_commit_missing_from_the_clone_is_reported_not_a_crash(checkout) -> None:
    """A result made on a branch that a clean clone of main lacks: reported, never current."""
    path = checkout / "experiments" / "results" / "r.json"
    obj = json.loads(path.read_text())
    obj["provenance"]["git_commit"] = "0123456789abcdef0123456789abcdef01234567"
    path.write_text(json.dumps(obj))
    commit_all(checkout, "unknown commit")
    r = status(checkout, "r.json")
    assert r.status == "unknown commit"
    assert "0123456" in r.reason


def test_a_result_without_provenance_names_its_last_commit(checkout) -> None:
    check_results.PRODUCERS.insert(0, ("old.json", "experiments/s.py"))
    try:
        report = status(checkout, "old.json")
    finally:
        check_results.PRODUCERS.pop(0)
    assert report.status == "no provenance"
    assert report.commit == git(checkout, "rev-parse", "HEAD")


def test_a_trial_with_another_configuration_is_stale() -> None:
    from cspace_geodesic.evaluation.ablation import Trial, trial_config

    trial = Trial("convex", 0, 0.0, 0)
    record = {"trial": trial.__dict__}
    prov = {"config_hash": check_results.config_hash(trial_config(trial))}
    assert not check_results.trial_config_differs(record, prov)
    assert check_results.trial_config_differs(record, {"config_hash": "0" * 12})
    assert trial.id.endswith(prov["config_hash"])


def test_quotes_count_unless_they_name_the_commit() -> None:
    text = ("See `results/a.md`: 1.5 s.\n\nAt commit abcdef1 `results/b.json` said 2.\n\n"
            "| `x.py` | `results/c.{md,json}` |\n")
    assert check_results.quote_state(text, "a.md", "abcdef1234") == "quoted"
    assert check_results.quote_state(text, "b.json", "abcdef1234") == "labelled"
    assert check_results.quote_state(text, "c.json", "abcdef1234") == "quoted"
    assert check_results.quote_state(text, "d.json", "abcdef1234") is None


def test_report_mode_lists_every_committed_result() -> None:
    done = subprocess.run([str(Path(sys.executable).with_name("cspace-geodesic")), "results",
                           "check"], cwd=REPO,
                          capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    listed = done.stdout.strip().splitlines()
    tracked = git(REPO, "ls-files", "experiments/results").splitlines()
    assert len(listed) == len(tracked) + 1
    assert listed[-1].startswith(f"{len(tracked)} results: ")


def test_headline_mode_fails_on_a_stale_or_missing_headline_result(checkout, capsys) -> None:
    """``--headline``: exit 0 while the results a README's headline marks name are current;
    exit 1, naming the result and why, once code they depend on changed or a mark names a
    file that is not a committed result."""
    readme = checkout / "README.md"
    readme.write_text("# x\n\n<!-- headline: experiments/results/r.json -->\n| a |\n|---|\n")
    git(checkout, "add", "README.md")
    commit_all(checkout, "readme")
    check_results.reset(checkout)
    assert check_results.main(["--headline"]) == 0
    listed = capsys.readouterr().out
    assert "r.json" in listed and "old.json" not in listed  # alone: the headline results only
    check_results.reset(checkout)
    assert check_results.main(["--headline", "--strict", "--quoted"]) == 0
    assert "old.json" in capsys.readouterr().out  # with another option: every result
    (checkout / "cspace_geodesic" / "m.py").write_text('"""Doc."""\n\n\ndef f():\n    return 2\n')
    commit_all(checkout, "code")
    check_results.reset(checkout)
    assert check_results.main(["--headline"]) == 1
    assert "headline result experiments/results/r.json is stale" in capsys.readouterr().out
    readme.write_text("<!-- headline: experiments/results/{gone,r}.json -->\n")
    assert check_results.headline_results(readme.read_text()) == [
        "experiments/results/gone.json", "experiments/results/r.json"]
    commit_all(checkout, "missing")
    check_results.reset(checkout)
    assert check_results.main(["--headline"]) == 1
    assert "gone.json is not a committed result" in capsys.readouterr().out


def test_a_summary_is_stale_when_a_row_it_sums_is(checkout) -> None:
    """A result listing ``sources`` (a summary over rows) is current only while each row is:
    its own provenance says only when it was summed. Shown to fail by dropping the
    ``stale_sources`` call from ``judge`` (the summary then reads current)."""
    results = checkout / "experiments" / "results"
    summary = json.loads((results / "r.json").read_text())
    summary["sources"] = ["experiments/results/r.json", "experiments/results/row.json"]
    row = json.loads((results / "r.json").read_text())
    (results / "row.json").write_text(json.dumps(row))
    (results / "summary.json").write_text(json.dumps(summary))
    git(checkout, "add", ".")
    commit_all(checkout, "summary")
    assert status(checkout, "summary.json").status == "current"
    dirty = {**row["provenance"], "git_dirty_files": ["cspace_geodesic/m.py"]}
    stale = {**row, "provenance": dirty}
    (results / "row.json").write_text(json.dumps(stale))
    commit_all(checkout, "a row made on uncommitted code")
    report = status(checkout, "summary.json")
    assert report.status == "stale" and "experiments/results/row.json (stale)" in report.reason
    (results / "row.json").unlink()
    commit_all(checkout, "a row removed")
    assert "row.json (missing)" in status(checkout, "summary.json").reason


def test_a_summary_over_a_folder_of_rows_is_stale_while_it_leaves_one_out(checkout) -> None:
    """Rows filling a folder of their own (mbm/problems/) must all be summed: a row written
    after the summary (a scenario re-run, or a run cut off before its summary) makes it stale.
    Shown to fail by dropping the ``rows_left_out`` call from ``stale_sources`` (the summary of
    one row then reads current beside two)."""
    results = checkout / "experiments" / "results"
    row = json.loads((results / "r.json").read_text())
    (results / "rows").mkdir()
    for name in ("a", "b"):
        (results / "rows" / f"{name}.json").write_text(json.dumps(row))
    summary = {**row, "sources": ["experiments/results/rows/a.json",
                                  "experiments/results/rows/b.json"]}
    (results / "summary.json").write_text(json.dumps(summary))
    git(checkout, "add", ".")
    commit_all(checkout, "summary over two rows")
    assert status(checkout, "summary.json").status == "current"
    (results / "rows" / "c.json").write_text(json.dumps(row))
    git(checkout, "add", ".")
    commit_all(checkout, "a row the summary does not sum")
    report = status(checkout, "summary.json")
    assert report.status == "stale"
    assert "leaves out 1 row(s) beside its sources: experiments/results/rows/c.json" in (
        report.reason)


def test_a_stale_headline_table_passes_only_while_it_says_so(checkout, capsys) -> None:
    """A stale headline result passes ``--headline`` only under a notice naming its commit
    (``--stamp`` writes it); ``--fresh`` refuses it anyway; once the result is current again a
    left-over notice fails, and ``--stamp`` removes it, restoring the README byte for byte."""
    readme = checkout / "README.md"
    original = "# x\n\n<!-- headline: experiments/results/r.json -->\n| a |\n|---|\n"
    readme.write_text(original)
    git(checkout, "add", "README.md")
    commit_all(checkout, "readme")
    result_commit = json.loads((checkout / "experiments/results/r.json").read_text())[
        "provenance"]["git_commit"]
    (checkout / "cspace_geodesic" / "m.py").write_text('"""Doc."""\n\n\ndef f():\n    return 2\n')
    commit_all(checkout, "code")
    check_results.reset(checkout)
    assert check_results.main(["--headline"]) == 1
    check_results.reset(checkout)
    assert check_results.main(["--stamp"]) == 0
    stamped = readme.read_text()
    assert f"> **Measured at {result_commit[:7]}; the code it depends on has changed since**" \
        in stamped
    assert "cspace_geodesic/m.py" in stamped and "\n\n| a |" in stamped  # a blank line: a table
    commit_all(checkout, "stamped")
    capsys.readouterr()
    check_results.reset(checkout)
    assert check_results.main(["--headline"]) == 0
    check_results.reset(checkout)
    assert check_results.main(["--headline", "--fresh"]) == 1
    readme.write_text(stamped.replace(result_commit[:7], "0000000"))  # a notice naming another
    check_results.reset(checkout)
    assert check_results.main(["--headline"]) == 1
    readme.write_text(stamped)
    (checkout / "cspace_geodesic" / "m.py").write_text('"""Doc."""\n\n\ndef f():\n    return 1\n')
    commit_all(checkout, "code back")  # the result's code is its commit's again: current
    check_results.reset(checkout)
    assert check_results.main(["--headline"]) == 1
    assert "remove the notice" in capsys.readouterr().out
    check_results.reset(checkout)
    check_results.main(["--stamp"])
    assert readme.read_text() == original


def test_stamp_keeps_stacked_marks_apart_and_removes_a_wrapped_notice(checkout, capsys) -> None:
    """Two headline tables, one stale and one current, each under its own mark: ``--stamp``
    notices only the stale one, and ``--headline --only`` still judges both; a notice wrapped
    over several blockquote lines is removed whole; a mark with no table under it fails."""
    (checkout / "experiments" / "s2.py").write_text("import cspace_geodesic.other\n")
    git(checkout, "add", ".")
    commit_all(checkout, "second script")
    commit = git(checkout, "rev-parse", "HEAD")
    result = {"value": 2, "provenance": {"git_commit": commit, "git_dirty_files": [],
                                         "command": ["experiments/s2.py"], "config_hash": "y"}}
    (checkout / "experiments" / "results" / "r2.json").write_text(json.dumps(result))
    readme = checkout / "README.md"
    original = ("# x\n\n<!-- headline: experiments/results/r2.json -->\n| b |\n|---|\n\n"
                "<!-- headline: experiments/results/r.json -->\n| a |\n|---|\n")
    readme.write_text(original)
    git(checkout, "add", ".")
    commit_all(checkout, "readme")
    (checkout / "cspace_geodesic" / "m.py").write_text('"""Doc."""\n\n\ndef f():\n    return 2\n')
    commit_all(checkout, "code")  # r.json stale, r2.json current
    check_results.reset(checkout)
    assert check_results.main(["--stamp", "--only", "r2.json"]) == 0
    stamped = readme.read_text()
    assert stamped.count("> **Measured at") == 1
    assert stamped.index("> **Measured at") > stamped.index("results/r.json -->")
    commit_all(checkout, "stamped")
    check_results.reset(checkout)
    assert check_results.main(["--headline", "--only", "r2.json"]) == 0
    capsys.readouterr()
    wrapped = stamped.replace(" These numbers", "\n> These numbers")  # a notice over 2 lines
    readme.write_text(wrapped)
    (checkout / "cspace_geodesic" / "m.py").write_text('"""Doc."""\n\n\ndef f():\n    return 1\n')
    commit_all(checkout, "code back")
    check_results.reset(checkout)
    check_results.main(["--stamp"])
    assert readme.read_text() == original
    readme.write_text(original + "\n<!-- headline: experiments/results/r.json -->\n")
    check_results.reset(checkout)
    assert check_results.main(["--headline"]) == 1
    assert "has no table under it" in capsys.readouterr().out
