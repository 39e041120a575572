"""experiments/raw_success_seeds.py: rows found per rule and seed, and their spread."""

from __future__ import annotations

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "experiments"))
import raw_success_seeds as rss  # noqa: E402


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
    result = rss.summary(tmp_path, "shell", [0, 1, 2, 3])
    paper, fit = result["rules"]["paper"], result["rules"]["fit"]
    assert paper["seeds"] == [0, 1, 2] and paper["raw_success"] == [1.0, 0.43, 0.95]
    assert paper["median"] == 0.95 and paper["worst"] == 0.43 and paper["at_target"] == 2
    assert fit["seeds"] == [2] and fit["at_target"] == 0 and fit["train_minutes"] == [2.0]
    text = rss.markdown("planar2", result, "CMD")
    assert "| paper | 3 | 100 / 43 / 95 | 95% | 43% | 2 | 2.0 |" in text
    assert "| fit | 1 | 42 | 42% | 42% | 0 | 2.0 |" in text


def test_reference_is_shared_with_the_rule_that_lacks_it(tmp_path: Path) -> None:
    (tmp_path / "fit").mkdir()
    (tmp_path / "fit" / "ompl_reference.json").write_text('{"starts": [[0.0]]}')
    rss.share_reference(tmp_path)
    assert (tmp_path / "paper" / "ompl_reference.json").read_text() == '{"starts": [[0.0]]}'
