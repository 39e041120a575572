import os
from pathlib import Path

import numpy as np
import pytest

import cspace_geodesic as cg


@pytest.fixture(scope="session")
def domains() -> dict[str, cg.PolygonDomain]:
    return {name: cg.load_domain(name) for name in
            ("convex", "non_convex", "non_simply_connected")}


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(1234)


REPRODUCTION = (
    "data/test_clearance_cost.py", "data/test_roadmap_paths.py",
    "evaluation/test_mplib_baseline.py",
    "evaluation/test_paper_rule_unchanged.py", "field/test_data_fit.py",
    "field/test_speed_model.py", "planning/test_batch_planning.py",
    "planning/test_certified_plans.py", "planning/test_planner.py", "planning/test_refine.py",
    "planning/test_steps.py", "robot/test_independent_engine.py",
    "training/test_all_pairs.py", "training/test_checkpoint.py",
    "training/test_descent_selection.py", "training/test_prior.py",
    "training/test_determinism.py", "training/test_moved_field.py",
    "training/test_run_folder.py", "training/test_trainer.py",
)
"""Test files that train a field and compare what it does with a measured number: marked
``reproduction``, and run a second time by ``make test`` with torch held to another CPU
capability (issue 39). tests/layout/test_reproduction_marks.py keeps the list complete."""


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    tests = Path(__file__).parent
    for item in items:
        path = Path(item.fspath)
        if path.is_relative_to(tests) and path.relative_to(tests).as_posix() in REPRODUCTION:
            item.add_marker(pytest.mark.reproduction)


def pytest_configure(config: pytest.Config) -> None:
    """Under ``ATEN_CPU_CAPABILITY`` torch must run that capability: on a CPU without it,
    torch would quietly run another, and a second pass would repeat the first."""
    wanted = os.environ.get("ATEN_CPU_CAPABILITY")
    if wanted:
        import torch

        got = torch.backends.cpu.get_cpu_capability()
        if got.lower() != wanted.lower():
            raise pytest.UsageError(f"ATEN_CPU_CAPABILITY={wanted}, but torch runs {got} "
                                    f"(this CPU does not support {wanted})")


def pytest_report_header(config: pytest.Config) -> str:
    import torch

    return (f"torch {torch.__version__}, CPU capability "
            f"{torch.backends.cpu.get_cpu_capability()}")
