"""A one-problem smoke run of the robot-queries runner (experiments/mbm/benchmark.toml), and an
infeasible problem reported."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from mbm_problems import MBM_PROBLEMS

from cspace_geodesic.evaluation.mplib_baseline import mplib_python
from cspace_geodesic.evaluation.problem_queries import QueryConfig
from cspace_geodesic.evaluation.query_summary import query_ok
from cspace_geodesic.robot.moveit_import import find_problems
from cspace_geodesic.studies import robot_queries as rq
from cspace_geodesic.studies.robot_queries import Config

REPO = Path(__file__).resolve().parents[2]
SHARED = MBM_PROBLEMS / "box_panda"



def _config(problems: Path, tmp_path: Path, **plan) -> Config:
    """The smoke run's study configuration (tiny banks, data and training)."""
    return Config(problems=str(problems), work=str(tmp_path / "work"),
                  cache_dir=str(tmp_path / "cache"), plan=QueryConfig(**{
                      "queries": 2, "iterations": 30, "free": 500, "boundary": 300, "paths": 2,
                      "roadmap_nodes": 300, "region_free": 200, "connect_budget": 1.0,
                      "ao_budget": 0.5, "no_hybrid": True, **plan}))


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
    config = _config(tmp_path / "problems", tmp_path)
    rq.run(config, out)
    ok = json.loads((out / "problems" / "box-0001.json").read_text())
    assert ok["status"] == "ok" and len(ok["queries"]) == 3 and ok["queries"][0]["request"]
    for q in ok["queries"]:
        for method in ("rrtconnect", "ao"):
            assert set(q[method]) >= {"ok", "length", "seconds"}
        assert q["raw"]["ok"] == (q["raw"]["length"] is not None)
        assert set(q["slide"]) >= {"ok", "length", "failure", "cut_goal_distance"}
        assert q["slide"]["ok"] == (q["slide"]["length"] is not None)
    bad = json.loads((out / "problems" / "box-0002.json").read_text())
    assert bad["status"] == "infeasible"
    assert "panda_joint1" in bad["message"] and "limits" in bad["message"]
    table = (out / "summary.md").read_text()
    assert "| box | 2 (1) |" in table and "box-0002 (infeasible)" in table
    assert (out / "success.png").stat().st_size > 0
    # the summary's rates are the rows' outcomes, counted here independently (shown to fail,
    # 2026-12-23, with the summary's rate patched to count one success more: 0.33 != 0 / 2)
    box = {r["scenario"]: r for r in json.loads((out / "summary.json").read_text())["scenarios"]
           }["box"]
    random = ok["queries"][1:]
    assert (box["problems"], box["fields"], box["random_queries"]) == (2, 1, 2)
    assert box["raw"] == sum(q["raw"]["ok"] for q in random) / 2
    assert box["rrtconnect"] == sum(bool(q["rrtconnect"]["ok"] and q["rrtconnect"]["length"])
                                    for q in random) / 2
    assert box["request_raw"] == int(ok["queries"][0]["raw"]["ok"])
    assert box["slide"] == sum(q["slide"]["ok"] for q in random) / 2
    assert box["slide_raw"] == box["raw"]  # every query has both
    # resumable: a second run reuses both rows (same keys), nothing is trained again
    before = {f.name: f.stat().st_mtime_ns for f in (out / "problems").iterdir()}
    rq.run(config, out)
    assert {f.name: f.stat().st_mtime_ns for f in (out / "problems").iterdir()} == before
    # a stored row without the sliding descent's records gets them from its field, the same
    row_file = out / "problems" / "box-0001.json"
    row_file.write_text(json.dumps({**ok, "queries": [
        {k: v for k, v in q.items() if k != "slide"} for q in ok["queries"]]}))
    rq.run(config, out)
    assert json.loads(row_file.read_text())["queries"] == ok["queries"]
    # ... unless the field no longer re-plans the row's raw records: then it is not the row's
    tampered = [{k: v for k, v in q.items() if k != "slide"} for q in ok["queries"]]
    was_ok = tampered[1]["raw"]["ok"]
    tampered[1]["raw"] = {**tampered[1]["raw"], "ok": not was_ok,
                          "length": None if was_ok else 1.0}
    row_file.write_text(json.dumps({**ok, "queries": tampered}))
    rq.run(config, out)
    refused = json.loads(row_file.read_text())
    assert "re-plans 1 of 3 raw queries otherwise" in refused["slide_unavailable"]
    assert not any("slide" in q for q in refused["queries"])
    row_file.write_text(json.dumps(ok))
    rq.write_summary(out, config.plan.queries)
    # the per-planner table counts found / certified / refused from the rows
    counts = {r["scenario"]: r for r in json.loads((out / "summary.json").read_text())[
        "scenarios"]}["all"]["planners"]
    for method in ("raw", "slide", "rrtconnect", "ao"):
        assert counts[method]["certified"] == sum(query_ok(q, method)
                                                  for q in ok["queries"])
    assert counts["rrtconnect"]["found"] == sum(q["rrtconnect"]["exact"] for q in ok["queries"])
    if mplib_python() is None:  # as tests/evaluation/test_mplib_baseline.py
        pytest.skip("mplib's environment (.venv-mplib, made by `make install`) is not here")
    # --mplib adds mplib's records to the stored row on its own starts; nothing is trained again
    rq.run(_config(tmp_path / "problems", tmp_path, mplib=True), out)
    row = json.loads((out / "problems" / "box-0001.json").read_text())
    assert row["key"] == ok["key"] and row["seconds"] == ok["seconds"]
    assert [q["raw"] for q in row["queries"]] == [q["raw"] for q in ok["queries"]]
    for q in row["queries"]:
        assert set(q["mplib"]) == {"ok", "found", "refused", "seconds"}
        assert q["mplib"]["refused"] == (q["mplib"]["found"] and not q["mplib"]["ok"])
    assert "mplib RRTConnect |" in (out / "summary.md").read_text()
    assert row["mplib_command"]


def test_a_row_made_before_the_default_goal_graph_is_not_reused(monkeypatch):
    """The key names train's default goal graph when --goal-graph is not given: a row made with
    the graph off, or under another default node count, is trained again."""
    from dataclasses import replace

    problem = find_problems(SHARED.parent, ["box"], 1)[0]
    default = rq.problem_key(QueryConfig(queries=10), problem)
    assert default != rq.problem_key(QueryConfig(queries=10, goal_graph=0), problem)
    assert default == rq.problem_key(QueryConfig(queries=10, mplib=True), problem)
    # the selection's patience is keyed only when on (the rows made before it stay valid)
    assert default == rq.problem_key(QueryConfig(queries=10, select_patience=0), problem)
    assert default != rq.problem_key(QueryConfig(queries=10, select_patience=4), problem)
    assert default != rq.problem_key(QueryConfig(queries=10, warm_start=True), problem)
    # the clearance-aware cost is keyed with its settings: new defaults make its rows stale
    cost = rq.problem_key(QueryConfig(queries=10, clearance_cost=True), problem)
    assert cost != default
    assert default == rq.problem_key(QueryConfig(queries=10, clearance_cost=False), problem)
    cost_config = rq.ClearanceCostConfig
    monkeypatch.setattr(rq, "ClearanceCostConfig", lambda: cost_config(quantile=0.2))
    assert rq.problem_key(QueryConfig(queries=10, clearance_cost=True), problem) != cost
    monkeypatch.undo()
    # the default stopping rule is named too: rows made under the paper's default are stale
    assert default != rq.problem_key(QueryConfig(queries=10, convergence="paper"), problem)
    monkeypatch.setattr(rq, "DEFAULT_CONVERGENCE_TAG", "default:paper")
    assert rq.problem_key(QueryConfig(queries=10), problem) != default
    monkeypatch.undo()
    original = rq.GoalGraphConfig
    monkeypatch.setattr(rq, "GoalGraphConfig",
                        lambda **kw: replace(original(**kw), nodes=original().nodes + 1))
    assert rq.problem_key(QueryConfig(queries=10), problem) != default


def test_a_row_key_does_not_depend_on_where_the_checkout_lies(monkeypatch, tmp_path):
    """The same robot file, named by an absolute path in another checkout, gives the same key
    (a worktree or a clean clone reuses the committed rows); another robot file does not."""
    import shutil

    problem = find_problems(SHARED.parent, ["box"], 1)[0]
    here = rq.problem_key(QueryConfig(queries=10, robot=str(REPO / "robots/panda_mbm.toml")),
                          problem)
    other = tmp_path / "checkout"
    (other / "robots").mkdir(parents=True)
    shutil.copy(rq.ROOT / "robots" / "panda_mbm.toml", other / "robots" / "panda_mbm.toml")
    monkeypatch.setattr(rq, "ROOT", other)
    moved = QueryConfig(queries=10, robot=str(other / "robots" / "panda_mbm.toml"))
    assert rq.problem_key(moved, problem) == here
    elsewhere = QueryConfig(queries=10, robot=str(tmp_path / "panda_mbm.toml"))
    shutil.copy(rq.ROOT / "robots" / "panda_mbm.toml", tmp_path / "panda_mbm.toml")
    assert rq.problem_key(elsewhere, problem) != here


def test_the_study_file_keys_every_committed_row_as_it_was_made():
    """experiments/mbm/benchmark.toml gives each of the 21 committed problem rows the key it
    was stored under (so the study resumes them instead of training again); a changed setting
    does not."""
    import json

    from cspace_geodesic.studies.study_file import read_study

    study = read_study(REPO / "experiments/mbm/benchmark.toml")
    problems = find_problems(REPO / study.config.problems, None, None)
    assert len(problems) == 21
    for p in problems:
        row = json.loads((REPO / "experiments/results/mbm/problems" / f"{p['name']}.json")
                         .read_text())
        assert rq.problem_key(study.config.plan, p) == row["key"], p["name"]
    other = read_study(REPO / "experiments/mbm/benchmark.toml", ["plan.queries=11"])
    assert rq.problem_key(other.config.plan, problems[0]) != rq.problem_key(
        study.config.plan, problems[0])


def test_a_bad_study_value_names_the_file_and_field(tmp_path):
    from cspace_geodesic.core.errors import InputError
    from cspace_geodesic.studies.study_file import read_study

    with pytest.raises(InputError, match=r"benchmark.toml \[config\].plan: field 'queries'"):
        read_study(REPO / "experiments/mbm/benchmark.toml", ["plan.queries='ten'"])
    with pytest.raises(InputError, match="queries must be >= 0"):
        read_study(REPO / "experiments/mbm/benchmark.toml", ["plan.queries=-1"])
    bad = tmp_path / "s.toml"
    bad.write_text('runner = "nope"\nout = "x"\n')
    with pytest.raises(InputError, match=r"s.toml: field 'runner': unknown runner 'nope'"):
        read_study(bad)
    bad.write_text('runner = "robot-queries"\nout = "x"\n[config]\nproblem = "y"\n')
    with pytest.raises(InputError, match=r"unknown field\(s\) \['problem'\]"):
        read_study(bad)
