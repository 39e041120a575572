"""Import cost of ``cspace_geodesic``, each in a fresh interpreter: ``import cspace_geodesic``
alone and the 2D start (``cg.load_domain("non_convex")``) beside the interpreter's own start
(``pass``), with the heavy libraries each loaded. The package is the one on ``PYTHONPATH``
(else the installed one; ``-P``: never the working directory's): a baseline commit's is
compared by saving one run and comparing the other (README.md)."""

from __future__ import annotations

import subprocess
import sys

import pytest

HEAVY = ("torch", "ompl", "pinocchio", "coal", "fcl", "pytorch_kinematics", "matplotlib",
         "shapely")
CASES = {"python alone": "pass", "import cspace_geodesic": "import cspace_geodesic as cg",
         "2D start (load_domain)": "import cspace_geodesic as cg; cg.load_domain('non_convex')"}


@pytest.mark.parametrize("name", list(CASES))
def bench_import(benchmark, name: str) -> None:
    benchmark.group = "a fresh interpreter"
    probe = (f"import sys; {CASES[name]}; "
             f"print(','.join(m for m in {HEAVY!r} if m in sys.modules) or '-')")
    # -P: the package on PYTHONPATH (or installed), never the working directory's
    run = lambda: subprocess.run([sys.executable, "-P", "-c", probe],  # noqa: E731
                                 capture_output=True, text=True, check=True).stdout.strip()
    benchmark.extra_info["heavy modules loaded"] = benchmark.pedantic(run, rounds=5)
