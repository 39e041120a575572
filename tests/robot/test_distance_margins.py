"""The segment proof's margins are the measured rule of evaluation/distance_margins.py (the
committed run: experiments/trust/distance_margins.py), and coal's distances, measured again live
on a few placed pairs of every shape class, stay within them."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from robot_fixtures import ROBOTS_DIR

from cspace_geodesic.evaluation import distance_bracket as bracket
from cspace_geodesic.evaluation import distance_margins as dm
from cspace_geodesic.robot.segment_proof import CYLINDER_MARGIN, DISTANCE_MARGIN

REPO = Path(__file__).resolve().parents[2]
RESULT = REPO / "experiments" / "results" / "distance_margins.json"


def test_the_proofs_margins_are_the_committed_measurement():
    """The defaults equal the rule applied to the committed worst cases, and the rule applied
    to them again gives the committed margins (a new measurement must move the defaults)."""
    result = json.loads(RESULT.read_text())
    committed = result["margins"]
    measured = (committed["margin"], committed["cylinder_margin"])
    assert measured == (DISTANCE_MARGIN, CYLINDER_MARGIN)
    again = dm.margins(result["classes"])
    assert (again["margin"], again["cylinder_margin"]) == (DISTANCE_MARGIN, CYLINDER_MARGIN)
    assert set(result["classes"]) == {f"{a}–{b}" for i, a in enumerate(dm.KINDS)
                                      for b in dm.KINDS[i:]}
    for name, c in result["classes"].items():
        assert c["samples"] >= 100, name
        limit = CYLINDER_MARGIN if "cylinder" in name else DISTANCE_MARGIN
        assert c["worst"] * committed["safety"] <= limit, name


def test_the_rule_rounds_up_and_keeps_its_floor():
    rule = dm.margin_rule
    assert rule(1.1e-7) == 2e-6 and rule(3e-7) == 5e-6 and rule(4.9e-6) == 5e-5
    assert rule(1e-7) == 1e-6 and rule(1e-12) == dm.FLOOR


@pytest.mark.parametrize("pair", [("box", "cylinder"), ("cylinder", "cylinder"),
                                  ("cylinder", "convex mesh"), ("box", "convex mesh"),
                                  ("sphere", "mesh"), ("box", "mesh")])
def test_coal_stays_within_a_tenth_of_the_margin_live(pair):
    """A few placed pairs measured now (another seed than the committed run): coal's
    overstatement, bounded by the independent bracket, is at most margin / safety."""
    records = dm.measure(*pair, 3, dm.robot_meshes(ROBOTS_DIR), np.random.default_rng(7),
                         progress=False)
    limit = (CYLINDER_MARGIN if "cylinder" in pair else DISTANCE_MARGIN) / dm.SAFETY
    for r in records:
        assert r["lower"] is not None and r["lower"] <= r["upper"] + 1e-12
        assert r["coal"] - r["lower"] <= limit, r


def test_the_bracket_is_tight_and_sees_a_distance_that_is_too_large():
    """The check can fail: a box pair's coal distance with 0.1 mm added overstates it beyond
    the bracket by that much."""
    rng = np.random.default_rng(3)
    a, b = dm.random_shape("box", {}, rng), dm.random_shape("box", {}, rng)
    tb = dm.place(a, b, np.eye(3), np.array([1.0, 0.0, 0.0]), 1e-3)
    lower, upper = bracket.convex_bracket(a, np.eye(4), b, tb)
    assert abs(upper - 1e-3) < 1e-9 and abs(lower - 1e-3) < 1e-9
    assert (dm.coal_distance(a, np.eye(4), b, tb) + 1e-4) - lower > 9e-5
