"""The levers runner's seeds table (experiments/robots/raw_success_seeds.toml): rows found per
rule and seed, and their spread."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.studies import lever_queries as lq
from cspace_geodesic.studies.study_file import read_study

REPO = Path(__file__).resolve().parents[1]


def _row(folder: Path, name: str, raw: float) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / name).write_text(json.dumps({"raw_success": raw, "self_consistency": raw,
                                           "seconds": {"train": 120.0}}))


def test_summary_reads_each_seeds_row_and_counts_the_target(tmp_path: Path) -> None:
    """Seed 0's row is LEVER.json, others LEVER@seedS.json; a missing row is left out, not
    counted as a failure; 'at_target' counts rows at >= 95 %."""
    _row(tmp_path / "paper", "shell.json", 1.0)
    _row(tmp_path / "paper", "shell@seed1.json", 0.43)
    _row(tmp_path / "paper", "shell@seed2.json", 0.95)
    _row(tmp_path / "fit", "shell@seed2.json", 0.42)
    result = lq.seeds_summary(tmp_path, "shell", [0, 1, 2, 3], ("paper", "fit"))
    paper, fit = result["rules"]["paper"], result["rules"]["fit"]
    assert paper["seeds"] == [0, 1, 2] and paper["raw_success"] == [1.0, 0.43, 0.95]
    assert paper["median"] == 0.95 and paper["worst"] == 0.43 and paper["at_target"] == 2
    assert fit["seeds"] == [2] and fit["at_target"] == 0 and fit["train_minutes"] == [2.0]
    text = lq.seeds_markdown("planar2", result, "CMD")
    assert "| paper | 3 | 100 / 43 / 95 | 95% | 43% | 2 | 2.0 |" in text
    assert "| fit | 1 | 42 | 42% | 42% | 0 | 2.0 |" in text


def test_reference_is_shared_with_the_rule_that_lacks_it(tmp_path: Path) -> None:
    (tmp_path / "fit").mkdir()
    (tmp_path / "fit" / "ompl_reference.json").write_text('{"starts": [[0.0]]}')
    lq.share_reference(tmp_path, ("paper", "fit"))
    assert (tmp_path / "paper" / "ompl_reference.json").read_text() == '{"starts": [[0.0]]}'


def test_the_committed_seeds_table_is_rewritten_from_its_rows(tmp_path: Path) -> None:
    """summary_only over a copy of the committed rows gives the committed table's rows."""
    import shutil

    study = read_study(REPO / "experiments/robots/raw_success_seeds.toml",
                       ["summary_only=true"])
    shutil.copytree(REPO / study.out, tmp_path / "out")
    assert lq.run(study.config, tmp_path / "out") == 0
    table = [line for line in (tmp_path / "out/seeds.md").read_text().splitlines()
             if line.startswith("| paper") or line.startswith("| fit")]
    committed = [line for line in (REPO / study.out / "seeds.md").read_text().splitlines()
                 if line.startswith("| paper") or line.startswith("| fit")]
    assert table == committed and len(table) == 2


def test_bad_lever_settings_are_named() -> None:
    with pytest.raises(InputError, match=r"levers_planar2.toml \[config\]: lever 'shell\+nope'"):
        read_study(REPO / "experiments/robots/levers_planar2.toml", ['levers=["shell+nope"]'])
    with pytest.raises(InputError, match="the seeds table is of one lever"):
        read_study(REPO / "experiments/robots/raw_success_seeds.toml",
                   ['levers=["shell", "region"]'])
    with pytest.raises(InputError, match="convergence 'fast'"):
        read_study(REPO / "experiments/robots/levers_planar2.toml", ["settings.convergence=fast"])
