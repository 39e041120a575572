"""Where tests find the MotionBenchMaker problems: shipped with the repository
(benchmarks/mbm/panda, issue 39), so every MBM test runs from a clone alone and none skips."""

from pathlib import Path

MBM_PROBLEMS = Path(__file__).resolve().parents[1] / "benchmarks" / "mbm" / "panda"
"""The 21 MotionBenchMaker Panda problems (benchmarks/mbm/README.md)."""
