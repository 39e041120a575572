"""mplib as an external baseline: the problem it gets is the Domain's own, and its paths are
certified by the project's proof (evaluation/mplib_baseline.py)."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest
from robot_fixtures import robot_domain

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.domains.certification import first_invalid_segment
from cspace_geodesic.evaluation.mplib_baseline import (
    MplibConfig,
    _urdf_copy,
    mplib_python,
    plan_with_mplib,
)


def test_the_urdf_copy_holds_the_domain_s_limits_and_finds_its_meshes(tmp_path):
    domain = robot_domain("panda")
    root = ET.parse(_urdf_copy(domain, tmp_path)).getroot()
    limits = {j.get("name"): j.find("limit") for j in root.iter("joint")}
    for k, joint in enumerate(domain.robot.config.joints):
        lo, hi = domain.robot.limits[:, k]
        assert float(limits[joint].get("lower")) == lo and float(limits[joint].get("upper")) == hi
    for joint, value in domain.robot.fixed.items():
        if limits.get(joint) is not None:
            assert float(limits[joint].get("lower")) == float(limits[joint].get("upper")) == value
    meshes = [m.get("filename") for m in root.iter("mesh")]
    assert meshes and all((tmp_path / m).is_file() for m in meshes)


def test_without_mplib_the_error_says_how_to_get_it(monkeypatch, tmp_path):
    monkeypatch.setenv("CSPACE_GEODESIC_MPLIB_PYTHON", str(tmp_path / "none"))
    domain = robot_domain("planar2")
    with pytest.raises(InputError, match="mplib is not installed"):
        plan_with_mplib(domain, domain.robot.goal[None], domain.robot.goal)


def test_mplib_paths_are_certified_by_the_proof():
    """Two panda queries: mplib finds paths; each is counted certified exactly when the
    certification accepts every one of its segments."""
    if mplib_python() is None:
        pytest.skip("mplib's environment (.venv-mplib, made by `make install`) is not here")
    domain = robot_domain("panda")
    starts = domain.sample_interior(2, np.random.default_rng(4))
    results = plan_with_mplib(domain, starts, domain.robot.goal,
                              MplibConfig(planning_time=3.0, seed=1))
    assert len(results) == 2 and any(r.found for r in results)
    for r, s in zip(results, starts, strict=True):
        if r.found:
            np.testing.assert_allclose(r.path[0], s, atol=1e-6)
            np.testing.assert_allclose(r.path[-1], domain.robot.goal, atol=1e-6)
            ok = first_invalid_segment(domain, r.path, 4, prove=True) is None
            assert r.certified == ok and r.refused == (not ok)
        else:
            assert not r.certified


def test_compare_gains_an_mplib_row():
    """``compare(..., CompareConfig(mplib=True))``: the mplib row beside OMPL's, each success a
    certified path, each refusal an mplib success the certification refused."""
    if mplib_python() is None:
        pytest.skip("mplib's environment (.venv-mplib, made by `make install`) is not here")
    from robot_fixtures import planar2_default_run

    from cspace_geodesic.evaluation.comparison import CompareConfig, compare

    run = planar2_default_run(bank_seed=0)
    result = compare(run.field, CompareConfig(queries=3, ompl_budget=0.2, connect_budget=2.0,
                                              mplib=True))
    assert [r.method for r in result.rows][-1] == "mplib"
    assert len(result.records["mplib"]) == 3
    for rec in result.records["mplib"]:
        assert not (rec["success"] and rec["uncertified"])
        assert rec["success"] == np.isfinite(rec["length"])
    assert "mplib RRTConnect" in result.markdown()
