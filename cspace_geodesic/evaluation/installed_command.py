"""The installed ``cspace-geodesic`` command, run as a user runs it (a subprocess of this
environment's entry point), for the studies that drive the tool end to end (``view`` for the
meshcat replays the screenshots are taken of, ``train`` for a study of its defaults)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path


def command() -> Path:
    """This environment's ``cspace-geodesic`` entry point (beside its python)."""
    path = Path(sys.executable).with_name("cspace-geodesic")
    if not path.is_file():
        raise RuntimeError(f"{path}: no cspace-geodesic command in this environment "
                           f"(install the package: make install)")
    return path


def run_command(argv: list[str]) -> None:
    """``cspace-geodesic ARGV``, its output passed through; a RuntimeError with the command
    line when it fails."""
    done = subprocess.run([str(command()), *argv], check=False)
    if done.returncode != 0:
        raise RuntimeError(f"cspace-geodesic {' '.join(argv)}: exit status {done.returncode}")
