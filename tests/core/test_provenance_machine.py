"""Provenance records the machine a result was made on (issue 39): the CPU model and the CPU
capability torch's kernels used, which move float rounding and so the numbers."""

import os
import subprocess
import sys

import torch

from cspace_geodesic.core.provenance import provenance


def test_provenance_names_the_cpu_and_torch_capability():
    machine = provenance({"a": 1})["machine"]
    assert machine["cpu_model"] and machine["cpu_model"] != "unknown"
    assert machine["cpus"] == os.cpu_count()
    assert machine["torch_cpu_capability"] == torch.backends.cpu.get_cpu_capability()
    assert machine["torch_threads"] == torch.get_num_threads()


def test_a_capability_held_by_the_environment_is_the_one_recorded():
    """Under ``ATEN_CPU_CAPABILITY=default`` torch runs its scalar kernels, and the record says
    DEFAULT whatever this CPU could do (a record that read the CPU's flags would not)."""
    code = ("import torch, json; from cspace_geodesic.core.provenance import provenance; "
            "print(provenance()['machine']['torch_cpu_capability'])")
    env = {**os.environ, "ATEN_CPU_CAPABILITY": "default"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "DEFAULT"
