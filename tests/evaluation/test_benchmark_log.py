"""OMPL benchmark logs (evaluation/benchmark_log.py): the venv's own ``ompl_benchmark_statistics``
reads what we write, and the database it makes holds the same counts and medians as our
tables: on a hand-made experiment, and on a committed MotionBenchMaker problem row against the
summary that the robot-queries study (evaluation/query_summary.py) writes of it."""

import json
import sqlite3
from pathlib import Path

import numpy as np
import pytest

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.evaluation.benchmark_log import (
    Experiment,
    PlannerRuns,
    log_name,
    log_text,
    make_database,
    write_log,
)

ROOT = Path(__file__).resolve().parents[2]


def per_planner(db: Path) -> dict[str, tuple]:
    with sqlite3.connect(db) as c:
        rows = c.execute("SELECT p.name, r.time, r.solved, r.certified, r.solution_length, "
                         "r.solution_clearance FROM runs r JOIN plannerConfigs p ON "
                         "r.plannerid = p.id ORDER BY r.id").fetchall()
    out: dict[str, list] = {}
    for name, *values in rows:
        out.setdefault(name, []).append(values)
    return {name: (len(v), sum(r[1] for r in v), sum(r[2] for r in v),
                   float(np.median([r[0] for r in v])),
                   [r[3] for r in v], [r[4] for r in v]) for name, v in out.items()}


def test_a_log_reads_back_through_ompl_benchmark_statistics(tmp_path):
    runs_a = [{"time": 0.5, "solved": True, "certified": True, "solution length": 2.0,
               "solution clearance": 0.01},
              {"time": 1.5, "solved": True, "certified": False, "solution length": None},
              {"time": 5.0, "solved": False, "certified": False}]
    runs_b = [{"time": 0.02, "solved": True, "certified": True, "solution length": 2.5,
               "trajectory duration": 1.25}]
    exp = Experiment("problem-1", [PlannerRuns("geometric_RRTConnect", runs_a,
                                               {"range": 0.5}),
                                   PlannerRuns("neural_raw", runs_b)],
                     time_limit=5.0, seed=3, total_seconds=12.0,
                     properties={"training_time": (321.5, "REAL"), "scenario": ("box", "TEXT")},
                     setup="python x.py --seed 3\nsecond line")
    log = write_log(tmp_path / "p.log", exp)
    db = make_database(tmp_path / "b.db", [log])
    got = per_planner(db)
    assert got["geometric_RRTConnect"][:4] == (3, 2, 1, 1.5)
    assert got["geometric_RRTConnect"][4] == [2.0, None, None]  # nan -> NULL
    assert got["geometric_RRTConnect"][5] == [0.01, None, None]
    assert got["neural_raw"][:4] == (1, 1, 1, 0.02)
    with sqlite3.connect(db) as c:
        name, limit, seed, training, scenario, runs = c.execute(
            "SELECT name, timelimit, seed, training_time, scenario, runcount "
            "FROM experiments").fetchone()
        settings = c.execute("SELECT settings FROM plannerConfigs WHERE name = "
                             "'geometric_RRTConnect'").fetchone()[0]
        duration = c.execute("SELECT trajectory_duration FROM runs WHERE time = 0.02"
                             ).fetchone()[0]
    assert (name, limit, seed, training, scenario) == ("problem-1", 5.0, "3", 321.5, "box")
    assert runs == -1  # the planners ran different counts: no "runs per planner" line
    assert "range = 0.5" in settings and duration == 1.25


def test_bad_names_and_properties_are_refused(tmp_path):
    bad = Experiment("a;b", [], 1.0, 0, 0.0)
    with pytest.raises(InputError, match="experiment name 'a;b'"):
        log_text(bad)
    with pytest.raises(InputError, match="unknown run properties \\['speed'\\]"):
        log_text(Experiment("a", [PlannerRuns("p", [{"speed": 1.0}])], 1.0, 0, 0.0))
    with pytest.raises(InputError, match="must be one word"):  # OMPL keeps the last word
        log_text(Experiment("my arm", [], 1.0, 0, 0.0))
    assert log_name("my arm;x=1") == "my_arm_x_1"
    text = log_text(Experiment("a", [], 1.0, 0, 0.0, properties={
        "iterations": (None, "INTEGER"), "training_time": (3.0, "REAL")}))
    assert "1 experiment properties\ntraining_time REAL = 3.0\n" in text  # None: left out
    with pytest.raises(InputError, match="no benchmark logs"):
        make_database(tmp_path / "x.db", [])
    with pytest.raises(InputError, match="not found"):
        make_database(tmp_path / "x.db", [tmp_path / "missing.log"])
    assert not (tmp_path / "x.db").exists()


def test_the_mbm_database_says_what_the_summary_says(tmp_path):
    """A committed MBM problem row: per planner, the database's run count, solved (found) and
    certified counts and median time equal ``planner_counts``, the summary's table."""
    from cspace_geodesic.evaluation import query_summary as mbm_benchmark

    row = json.loads((ROOT / "experiments/results/mbm/problems/box-0001.json").read_text())
    log = write_log(tmp_path / "box.log", mbm_benchmark.benchmark_experiment(row))
    got = per_planner(make_database(tmp_path / "b.db", [log]))
    counts = mbm_benchmark.summarise([row])[-1]["planners"]
    assert set(got) == {mbm_benchmark.log_planner_name(m, row) for m in counts}
    for method, c in counts.items():
        n, solved, certified, median, *_ = got[mbm_benchmark.log_planner_name(method, row)]
        assert (n, solved, certified) == (c["queries"], c["found"], c["certified"]), method
        assert median == pytest.approx(c["median_seconds"]), method


def test_the_committed_mbm_database_says_what_the_committed_summary_says():
    """experiments/results/mbm/ompl/benchmark.db (made by ompl_benchmark_statistics from the
    committed logs) against experiments/results/mbm/summary.json: per planner the same number
    of runs, solved and certified counts, and median time."""
    from cspace_geodesic.evaluation import query_summary as mbm_benchmark

    results = ROOT / "experiments/results/mbm"
    summary = json.loads((results / "summary.json").read_text())
    counts = summary["scenarios"][-1]["planners"]
    row = json.loads((results / "problems" / "box-0001.json").read_text())
    got = per_planner(results / "ompl" / "benchmark.db")
    assert set(got) == {mbm_benchmark.log_planner_name(m, row) for m in counts}
    assert len(list((results / "ompl").glob("*.log"))) == len(summary["sources"])
    for method, c in counts.items():
        n, solved, certified, median, *_ = got[mbm_benchmark.log_planner_name(method, row)]
        assert (n, solved, certified) == (c["queries"], c["found"], c["certified"]), method
        assert median == pytest.approx(c["median_seconds"]), method
