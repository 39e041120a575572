"""Every test file that trains a field and is not a command-line test is in the list that
make test runs a second time under another torch CPU capability (tests/conftest.py)."""

import re
from pathlib import Path

from conftest import REPRODUCTION

TESTS = Path(__file__).resolve().parents[1]
TRAINS = re.compile(r"\b(train_robot|train_polygon|planar2_run|planar2_default_run|run_trial|"
                    r"Trainer)\(")


def test_every_training_test_file_is_marked_reproduction():
    training = {p.relative_to(TESTS).as_posix() for p in TESTS.rglob("test_*.py")
                if TRAINS.search(p.read_text()) and p.parent.name != "cli"
                and p.name != "test_docs.py"}
    assert training, "no training test found: the pattern is broken"
    assert sorted(training - set(REPRODUCTION)) == []
    assert all((TESTS / f).is_file() for f in REPRODUCTION), REPRODUCTION
