"""A one-problem smoke run of experiments/mbm_benchmark.py, and an infeasible problem reported."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from mbm_problems import MBM_PROBLEMS

from cspace_geodesic.evaluation.mplib_baseline import mplib_python

REPO = Path(__file__).resolve().parents[2]
SHARED = MBM_PROBLEMS / "box_panda"



def _benchmark():
    import mbm_benchmark  # experiments/ is on the tests' path (pyproject.toml)

    return mbm_benchmark


def test_one_problem_smoke_run_and_an_infeasible_request(tmp_path):
    problems = tmp_path / "problems" / "box_panda"
    problems.mkdir(parents=True)
    for name in ("scene0001.yaml", "request0001.yaml"):
        shutil.copy(SHARED / name, problems / name)
    # problem 2: the same scene, its goal's first joint outside the Panda's limits
    shutil.copy(SHARED / "scene0001.yaml", problems / "scene0002.yaml")
    text = (SHARED / "request0001.yaml").read_text()
    assert "position: 0.4534448383669427" in text
    (problems / "request0002.yaml").write_text(
        text.replace("position: 0.4534448383669427", "position: 3.5"))
    out = tmp_path / "out"
    argv = ["--problems", str(tmp_path / "problems"), "--queries", "2", "--iterations", "30",
            "--free", "500", "--boundary", "300", "--paths", "2", "--roadmap-nodes", "300",
            "--region-free", "200", "--connect-budget", "1", "--ao-budget", "0.5",
            "--no-hybrid", "--out", str(out), "--work", str(tmp_path / "work"),
            "--cache-dir", str(tmp_path / "cache")]
    _benchmark().main(argv)
    ok = json.loads((out / "problems" / "box-0001.json").read_text())
    assert ok["status"] == "ok" and len(ok["queries"]) == 3 and ok["queries"][0]["request"]
    for q in ok["queries"]:
        for method in ("rrtconnect", "ao"):
            assert set(q[method]) >= {"ok", "length", "seconds"}
        assert q["raw"]["ok"] == (q["raw"]["length"] is not None)
    bad = json.loads((out / "problems" / "box-0002.json").read_text())
    assert bad["status"] == "infeasible"
    assert "panda_joint1" in bad["message"] and "limits" in bad["message"]
    table = (out / "summary.md").read_text()
    assert "| box | 2 (1) |" in table and "box-0002 (infeasible)" in table
    assert (out / "success.png").stat().st_size > 0
    # the summary's rates are the rows' outcomes, counted here independently (shown to fail,
    # 2026-12-23, with mbm_benchmark._rate patched to count one success more: 0.33 != 0 / 2)
    box = {r["scenario"]: r for r in json.loads((out / "summary.json").read_text())["scenarios"]
           }["box"]
    random = ok["queries"][1:]
    assert (box["problems"], box["fields"], box["random_queries"]) == (2, 1, 2)
    assert box["raw"] == sum(q["raw"]["ok"] for q in random) / 2
    assert box["rrtconnect"] == sum(bool(q["rrtconnect"]["ok"] and q["rrtconnect"]["length"])
                                    for q in random) / 2
    assert box["request_raw"] == int(ok["queries"][0]["raw"]["ok"])
    # resumable: a second run reuses both rows (same keys), nothing is trained again
    before = {f.name: f.stat().st_mtime_ns for f in (out / "problems").iterdir()}
    _benchmark().main(argv)
    assert {f.name: f.stat().st_mtime_ns for f in (out / "problems").iterdir()} == before
    # the per-planner table counts found / certified / refused from the rows
    counts = {r["scenario"]: r for r in json.loads((out / "summary.json").read_text())[
        "scenarios"]}["all"]["planners"]
    for method in ("raw", "rrtconnect", "ao"):
        assert counts[method]["certified"] == sum(_benchmark()._ok(q, method)
                                                  for q in ok["queries"])
    assert counts["rrtconnect"]["found"] == sum(q["rrtconnect"]["exact"] for q in ok["queries"])
    if mplib_python() is None:  # as tests/evaluation/test_mplib_baseline.py
        pytest.skip("mplib's environment (.venv-mplib, made by `make install`) is not here")
    # --mplib adds mplib's records to the stored row on its own starts; nothing is trained again
    _benchmark().main([*argv, "--mplib"])
    row = json.loads((out / "problems" / "box-0001.json").read_text())
    assert row["key"] == ok["key"] and row["seconds"] == ok["seconds"]
    assert [q["raw"] for q in row["queries"]] == [q["raw"] for q in ok["queries"]]
    for q in row["queries"]:
        assert set(q["mplib"]) == {"ok", "found", "refused", "seconds"}
        assert q["mplib"]["refused"] == (q["mplib"]["found"] and not q["mplib"]["ok"])
    assert "mplib RRTConnect |" in (out / "summary.md").read_text()
    assert "--mplib" in row["mplib_command"]


def test_a_row_made_before_the_default_goal_graph_is_not_reused(monkeypatch):
    """The key names train's default goal graph when --goal-graph is not given: a row made with
    the graph off, or under another default node count, is trained again."""
    from dataclasses import replace

    mb = _benchmark()
    problem = mb.find_problems(SHARED.parent, ["box"], 1)[0]
    default = mb.problem_key(mb.parse_args(["--queries", "10"]), problem)
    assert default != mb.problem_key(mb.parse_args(["--queries", "10", "--goal-graph", "0"]),
                                     problem)
    assert default == mb.problem_key(mb.parse_args(["--queries", "10", "--workers", "2"]),
                                     problem)
    # the default stopping rule is named too: rows made under the paper's default are stale
    assert default != mb.problem_key(mb.parse_args(["--queries", "10", "--convergence",
                                                    "paper"]), problem)
    monkeypatch.setattr(mb, "DEFAULT_CONVERGENCE_TAG", "default:paper")
    assert mb.problem_key(mb.parse_args(["--queries", "10"]), problem) != default
    monkeypatch.undo()
    original = mb.GoalGraphConfig
    monkeypatch.setattr(mb, "GoalGraphConfig",
                        lambda **kw: replace(original(**kw), nodes=original().nodes + 1))
    assert mb.problem_key(mb.parse_args(["--queries", "10"]), problem) != default


def test_a_row_key_does_not_depend_on_where_the_checkout_lies(monkeypatch, tmp_path):
    """The same robot file, named by an absolute path in another checkout, gives the same key
    (a worktree or a clean clone reuses the committed rows); another robot file does not."""
    import shutil

    mb = _benchmark()
    problem = mb.find_problems(SHARED.parent, ["box"], 1)[0]
    here = mb.problem_key(mb.parse_args(["--queries", "10"]), problem)
    other = tmp_path / "checkout"
    (other / "robots").mkdir(parents=True)
    shutil.copy(mb.ROOT / "robots" / "panda_mbm.toml", other / "robots" / "panda_mbm.toml")
    monkeypatch.setattr(mb, "ROOT", other)
    moved = mb.parse_args(["--queries", "10", "--robot", str(other / "robots" / "panda_mbm.toml")])
    assert mb.problem_key(moved, problem) == here
    elsewhere = mb.parse_args(["--queries", "10", "--robot", str(tmp_path / "panda_mbm.toml")])
    shutil.copy(mb.ROOT / "robots" / "panda_mbm.toml", tmp_path / "panda_mbm.toml")
    assert mb.problem_key(elsewhere, problem) != here
