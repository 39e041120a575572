"""The sweep-2d runner (studies/sweep_2d.py) on a tiny study file: its trials, its
table (the trials' statistics), resuming, rewriting the table from finished trials, and bad
configuration values refused with the field named."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.evaluation.ablation import Trial
from cspace_geodesic.studies.study_file import read_study, run_study
from cspace_geodesic.studies.sweep_2d import Config, trials

ROOT = Path(__file__).resolve().parents[2]
TINY = """runner = "sweep-2d"
out = "{out}"

[config]
study = "quantity"
domains = ["non_convex"]
sizes = [10]
seeds = [0, 1]
max_iterations = 20
min_iterations = 20
paper_tables = "{paper}"
"""


def tiny(tmp_path: Path, extra: str = "") -> Path:
    path = tmp_path / "tiny.toml"
    path.write_text(TINY.format(out=tmp_path / "out",
                                paper=ROOT / "experiments" / "paper" / "paper_tables.json")
                    + extra)
    return path


def test_a_tiny_quantity_study_writes_its_trials_and_table_and_resumes(tmp_path):
    study = read_study(tiny(tmp_path))
    assert run_study(study, workers=2) == 0
    out = tmp_path / "out"
    paths = sorted((out / "trials").glob("*.json"))
    assert len(paths) == 2
    records = [json.loads(p.read_text()) for p in paths]
    assert all(r["status"] == "ok" and r["train"]["iterations"] == 20 for r in records)
    assert {p.stem for p in paths} == {t.id for t in trials(study.config)}
    for name in ("quantity_faithful.md", "quantity_faithful.json", "quantity_faithful.png"):
        assert (out / name).is_file()
    # the table is the trials' statistics, recomputed here from the records: population mean,
    # std, min, max per metric in their cell, printed in the markdown beside the paper's value
    summary = json.loads((out / "quantity_faithful.json").read_text())
    cell = summary["cells"]["non_convex/10"]
    md = (out / "quantity_faithful.md").read_text()
    for metric in ("e_distance", "e_gradient", "e_boundary"):
        values = np.array([r["metrics"][metric] for r in records])
        assert cell[metric]["n"] == 2
        np.testing.assert_allclose([cell[metric][k] for k in ("mean", "std", "min", "max")],
                                   [values.mean(), values.std(), values.min(), values.max()])
        assert f"**ours** {values.mean():.3g} ± {values.std():.3g}" in md
    assert "*paper* 0.565 ± 0.894" in md  # the paper's non-convex 10-point e_distance
    assert sorted(r["seed"] for r in summary["runs"]) == [0, 1]
    assert summary["provenance"]["config"]["max_iterations"] == 20
    stamps = [p.stat().st_mtime_ns for p in paths]
    (out / "quantity_faithful.md").unlink()
    assert run_study(read_study(tiny(tmp_path), ["report_only=true"])) == 0
    assert (out / "quantity_faithful.md").read_text() == md  # rewritten from the trials
    assert run_study(study) == 0
    assert [p.stat().st_mtime_ns for p in paths] == stamps  # finished trials were skipped


def test_the_trials_keep_the_ablation_ids():
    config = Config(study="noise", sizes=(1, "inf"), noises=(0, 0.25), seeds=(3,))
    assert trials(config) == [Trial("non_convex", 1, 0.0, 3), Trial("non_convex", 1, 0.25, 3),
                              Trial("non_convex", None, 0.0, 3),
                              Trial("non_convex", None, 0.25, 3)]
    assert trials(config)[0].id == Trial("non_convex", 1, 0.0, 3).id  # η 0 read as a float


@pytest.mark.parametrize(("line", "field"), [
    ('study = "nope"', "study"), ('sizes = [-1]', "sizes"), ('sizes = ["many"]', "sizes"),
    ('variants = ["best"]', "variants"), ('levers = ["magic"]', "levers"),
    ('noises = [-0.1]', "noises"), ("min_iterations = 0", "min_iterations"),
    ('capabilities = ["sse9"]', "capabilities"), ("colour = 1", "colour"),
])
def test_a_bad_value_is_an_input_error_naming_the_field(tmp_path, line, field):
    text = tiny(tmp_path).read_text()
    key = line.split(" ")[0]
    text = "\n".join(x for x in text.splitlines() if not x.startswith(f"{key} ")) + f"\n{line}\n"
    (tmp_path / "bad.toml").write_text(text)
    with pytest.raises(InputError, match=rf"bad\.toml.*'{field}'"):
        read_study(tmp_path / "bad.toml")


def test_robustness_domains_must_be_sweep_domains():
    with pytest.raises(InputError, match="'domains'"):
        Config(study="robustness", domains=("square",))


def _table_lines(path: Path) -> list[str]:
    return [line for line in path.read_text().splitlines() if line.startswith("|")]


def test_the_committed_robustness_table_is_what_the_runner_writes_from_its_records(tmp_path):
    """report_only over a copy of the committed records: the same summary table (fails if a
    record is dropped, a statistic changed or a row mis-ordered)."""
    committed = ROOT / "experiments" / "results" / "robustness"
    shutil.copytree(committed / "records", tmp_path / "records")
    shutil.copytree(committed / "records-to-max", tmp_path / "records-to-max")
    study = read_study(ROOT / "experiments" / "paper" / "robustness.toml",
                       ["report_only=true", "figure=false"])
    assert run_study(study, tmp_path) == 0
    assert _table_lines(tmp_path / "summary.md") == _table_lines(committed / "summary.md")
    lever = read_study(ROOT / "experiments" / "paper" / "robustness_to_max.toml",
                       ["report_only=true"])
    assert run_study(lever, tmp_path) == 0
    assert (_table_lines(tmp_path / "variant-to-max.md")
            == _table_lines(committed / "variant-to-max.md"))


def test_the_committed_recheck_is_what_the_runner_writes_from_its_trials(tmp_path):
    """report_only over a copy of the committed non-convex 1- and 10-point trials (today's ids,
    with the configuration hash, and the older ones without): the same comparison table."""
    committed = ROOT / "experiments" / "results"
    (tmp_path / "trials").mkdir()
    for n in (1, 10):
        for path in (committed / "trials").glob(f"non_convex-n{n}-eta0-s*-faithful-*.json"):
            shutil.copy(path, tmp_path / "trials")
    study = read_study(ROOT / "experiments" / "paper" / "ablation_recheck.toml",
                       ["report_only=true"])
    assert run_study(study, tmp_path) == 0
    assert (_table_lines(tmp_path / "ablation_recheck.md")
            == _table_lines(committed / "ablation_recheck.md"))
    runs = json.loads((tmp_path / "ablation_recheck.json").read_text())["runs"]
    assert len(runs) == 24 and {r["data"] for r in runs} == {1, 10}
