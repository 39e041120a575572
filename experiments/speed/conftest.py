"""The speed harness (README.md): torch threads set explicitly (``SPEED_THREADS``, default 1),
the machine recorded in the JSON's machine_info, ``--field`` for the benches that need trained
fields, and beside ``--benchmark-json FILE`` its markdown (speed_table.py) and a provenance
block."""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

import pytest
import torch
from speed_table import markdown

THREADS = int(os.environ.get("SPEED_THREADS", "1"))
ROOT = Path(__file__).resolve().parents[2]
if not hasattr(pytest.Item, "_nodeid"):  # pytest-benchmark 5.3 reads it; pytest 9.2 dropped it
    pytest.Item._nodeid = property(lambda self: self.nodeid)


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--field", action="append", type=Path, default=[],
                     help="a trained field folder (repeatable; default: the module's FIELDS)")
    parser.addoption("--device", default="cpu", help="the network's device (cpu or cuda)")
    parser.addoption("--compile", action="store_true", help="also time the torch.compile variants")


def pytest_configure(config: pytest.Config) -> None:
    torch.set_num_threads(THREADS)
    try:  # a baseline commit's package (README: comparing commits) may predate provenance
        from cspace_geodesic.core.provenance import capture
        capture()
    except ImportError:
        pass


@pytest.fixture
def device(request: pytest.FixtureRequest) -> str:
    return request.config.getoption("--device")


def synced(fn, device: str):
    """``fn`` that waits for queued GPU work (timings on CUDA are otherwise meaningless)."""
    if not device.startswith("cuda"):
        return fn
    return lambda *a: (fn(*a), torch.cuda.synchronize())[0]


def pytest_generate_tests(metafunc: pytest.Metafunc) -> None:
    """``field_dir``: each ``--field``, else each of the module's ``FIELDS`` (relative to the
    repository root, where the commands run) that exists."""
    if "field_dir" in metafunc.fixturenames:
        dirs = metafunc.config.getoption("--field") or [
            Path(f) for f in getattr(metafunc.module, "FIELDS", ())
            if (ROOT / f / "model.pt").is_file()]
        metafunc.parametrize("field_dir", dirs or [pytest.param(None, marks=pytest.mark.skip(
            reason="no trained field: pass --field DIR"))], ids=str)


def pytest_benchmark_update_machine_info(config: pytest.Config, machine_info: dict) -> None:
    machine_info.update(
        cpu_model=next((ln.split(":", 1)[1].strip() for ln in Path("/proc/cpuinfo").read_text()
                        .splitlines() if ln.startswith("model name")), "unknown"),
        cores=os.cpu_count(), load_average=list(os.getloadavg()), torch=torch.__version__,
        torch_capability=torch.backends.cpu.get_cpu_capability(),
        torch_threads=torch.get_num_threads(),
        gpu=torch.cuda.get_device_name() if torch.cuda.is_available() else None,
        package=measured_package())


def measured_package() -> str:
    """The measured package's folder: relative to this checkout when it lies in it, else
    ``<external>/cspace_geodesic`` (a baseline commit's copy; results hold no machine paths)."""
    folder = Path(importlib.util.find_spec("cspace_geodesic").origin).resolve().parent
    return (str(folder.relative_to(ROOT)) if folder.is_relative_to(ROOT.resolve())
            else "<external>/cspace_geodesic")


def pytest_benchmark_update_json(config: pytest.Config, benchmarks: list, output_json: dict
                                 ) -> None:
    """Drop the per-round timings (the stats stay), add provenance, write the markdown."""
    for bench in output_json["benchmarks"]:
        bench["stats"].pop("data", None)
    try:
        from cspace_geodesic.core.provenance import provenance
        args = list(config.invocation_params.args)  # the bench file first, as README.md has it
        output_json["provenance"] = provenance({"args": args, "threads": THREADS}, args)
    except ImportError:
        pass
    out = config.getoption("benchmark_json")
    if out is not None:
        Path(out).with_suffix(".md").write_text(markdown(output_json))
