"""evaluation/query_summary.py's time to first plan on the committed MotionBenchMaker rows,
counted here from the rows' own fields."""

import json
from pathlib import Path

import numpy as np
import pytest

from cspace_geodesic.evaluation.query_summary import (
    clearance_quantiles,
    first_plan_seconds,
    markdown,
    summarise,
)

ROWS = Path(__file__).resolve().parents[2] / "experiments" / "results" / "mbm" / "problems"


def _rows() -> list[dict]:
    return [json.loads(f.read_text()) for f in sorted(ROWS.glob("*.json"))]


def test_first_plan_is_data_train_and_the_request_query():
    row = _rows()[0]
    request = row["queries"][0]
    assert request["request"]
    seconds = sum(row["seconds"].get(k, 0.0) for k in ("bank", "data", "train", "refine"))
    assert abs(first_plan_seconds(row) - (seconds + request["hybrid"]["seconds"])) < 1e-9
    assert first_plan_seconds(row) > seconds > 60  # minutes of training, then a query


def test_the_summary_takes_the_median_over_problems_and_rrtconnect_over_its_plans():
    rows = [r for r in _rows() if r["status"] == "ok"]
    overall = summarise(rows)[-1]
    timed = [r for r in rows if not (r["from_cache"]["bank"] or r["from_cache"]["data"])]
    assert overall["first_plan_minutes"] == pytest.approx(
        np.median([first_plan_seconds(r) / 60 for r in timed]))
    certified = [r["queries"][0]["rrtconnect"]["seconds"] for r in rows
                 if r["queries"][0]["rrtconnect"]["ok"]
                 and r["queries"][0]["rrtconnect"]["length"]]
    assert overall["rrtconnect_first_plan_seconds"] == float(np.median(certified))
    text = markdown(summarise(rows), ["CMD"], 10)
    assert f"| {overall['first_plan_minutes']:.1f} / " in text


def test_the_raw_clearance_is_the_certified_raw_paths_in_millimetres():
    qs = [q for r in _rows() if r["status"] == "ok" for q in r["queries"]]
    metres = sorted(q["raw"]["clearance"] for q in qs if q["raw"]["ok"])
    assert len(metres) > 20
    got = clearance_quantiles(qs)
    assert got["median"] == pytest.approx(1000 * float(np.median(metres)))
    assert got["q05"] == pytest.approx(1000 * float(np.percentile(metres, 5)))
    assert got["q05"] <= got["median"]
    assert clearance_quantiles([{**q, "raw": {**q["raw"], "ok": False}} for q in qs]) is None
