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
are always beside the clone: there a missing folder fails the test instead of skipping it."""
