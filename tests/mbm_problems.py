"""Where tests find the shared MotionBenchMaker problems, and how they skip without them."""

import os
from pathlib import Path

import pytest

SHARED_MBM = Path(__file__).resolve().parents[2] / "shared" / "mbm" / "panda"
"""The shared MotionBenchMaker problems, beside the checkout (where CI puts them)."""

needs_shared_mbm = pytest.mark.skipif(
    not SHARED_MBM.is_dir() and not os.environ.get("CI"),
    reason=f"the shared MBM problems are not beside the checkout ({SHARED_MBM})")
"""Skip a test that reads them where they are absent, except under CI (``CI`` set), where they
are always beside the clone: there a missing folder fails the test instead of skipping it.
Shown (2026-12-23) in a clone under /tmp, where no shared folder is beside it:
tests/cli/test_moveit_cli.py skips its 12 tests naming the folder, and with ``CI=1`` its first
test errors (``/tmp/shared/mbm/panda/box_panda/scene0001.yaml: file not found``)."""
