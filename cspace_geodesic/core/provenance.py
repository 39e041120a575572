"""What produced a result: package version, git commit (and which tracked files were dirty),
the command line and a hash of the configuration.

Every results JSON of ``experiments/`` and every ablation trial carries ``provenance(config)``
under the key ``"provenance"``; ``cspace-geodesic results check`` reads it back to tell whether
the current code would reproduce the result. The git state is read once per process (at the
first call, or at ``capture()``, which a script calls when it starts so that files edited while
it runs do not count).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import os
import platform
import shlex
import subprocess
import sys
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[2]
"""The checkout the package runs from (where ``git`` is asked)."""
MAX_DIRTY_FILES = 50
"""At most this many dirty tracked files are listed (the flag counts them all)."""


def canonical(obj: Any) -> Any:
    """``obj`` as plain JSON values: dataclasses as dicts, paths and other objects as strings,
    tuples as lists, dict keys as strings (sorted when dumped)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: canonical(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, dict):
        return {str(k): canonical(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [canonical(v) for v in obj]
    if obj is None or isinstance(obj, bool | int | float | str):
        return obj
    if hasattr(obj, "tolist"):  # numpy arrays and scalars
        return canonical(obj.tolist())
    return str(obj)


def config_hash(config: Any) -> str:
    """12 hex digits of the SHA-256 of the configuration's canonical JSON (sorted keys)."""
    text = json.dumps(canonical(config), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def _git(*args: str) -> str | None:
    try:
        done = subprocess.run(["git", "-C", str(REPO), *args], capture_output=True, text=True,
                              timeout=30, check=False)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return done.stdout if done.returncode == 0 else None


@functools.lru_cache(maxsize=1)
def git_state() -> dict[str, Any]:
    """{"git_commit": HEAD or None outside a checkout, "git_dirty": bool,
    "git_dirty_files": tracked files that differ from HEAD (at most ``MAX_DIRTY_FILES``)}."""
    head = _git("rev-parse", "HEAD")
    if head is None:
        return {"git_commit": None, "git_dirty": None, "git_dirty_files": []}
    status = _git("status", "--porcelain", "--untracked-files=no") or ""
    dirty = sorted(line[3:].strip() for line in status.splitlines() if line.strip())
    return {"git_commit": head.strip(), "git_dirty": bool(dirty),
            "git_dirty_files": dirty[:MAX_DIRTY_FILES]}


def capture() -> dict[str, Any]:
    """Read the git state now (once per process); later ``provenance`` calls reuse it."""
    return git_state()


def package_version() -> str:
    from cspace_geodesic import __version__

    return __version__


def command_line() -> list[str]:
    """The command that runs: the script (relative to the checkout when inside it) and its
    arguments."""
    argv = list(sys.argv)
    if argv:
        path = Path(argv[0]).resolve()
        if path.is_relative_to(REPO):
            argv[0] = str(path.relative_to(REPO))
    return argv


def rerun_command(script: str | Path, argv: list[str] | None = None) -> str:
    """The shell command that re-runs ``script`` (an experiments/ file, e.g. its ``__file__``)
    with ``argv`` (default: this process's arguments), as the results tables print it."""
    path = Path(script).resolve()
    name = path.relative_to(REPO) if path.is_relative_to(REPO) else path
    args = sys.argv[1:] if argv is None else argv
    return f"OMP_NUM_THREADS=1 .venv/bin/python {name} " + " ".join(shlex.quote(a) for a in args)


def cli_rerun_command(drop: tuple[str, ...] = ()) -> str:
    """The shell command that re-runs this ``cspace-geodesic`` invocation (a study file run by
    ``cspace-geodesic study``), as the results tables print it, without the ``--set FIELD=...``
    overrides of the fields in ``drop`` (say ``report_only``, which re-made no row); from
    Python (a test), the process's own command line."""
    args = list(sys.argv[1:])
    gone = {k for k, a in enumerate(args) if a == "--set" and k + 1 < len(args)
            and args[k + 1].split("=", 1)[0] in drop}
    args = [shlex.quote(a) for k, a in enumerate(args) if k not in gone and k - 1 not in gone]
    if sys.argv and Path(sys.argv[0]).name == "cspace-geodesic":
        return "OMP_NUM_THREADS=1 .venv/bin/cspace-geodesic " + " ".join(args)
    return " ".join([Path(sys.argv[0]).name if sys.argv else "python", *args])


@functools.lru_cache(maxsize=1)
def _cpuinfo() -> dict[str, str]:
    """The first processor's fields of Linux ``/proc/cpuinfo``, keys lower-cased ({} where
    there is none)."""
    fields: dict[str, str] = {}
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return fields
    for line in text.splitlines():
        key, sep, value = line.partition(":")
        if sep:
            fields.setdefault(key.strip().lower(), value.strip())
    return fields


def cpu_model() -> str:
    """The CPU's model name (Linux ``/proc/cpuinfo``; else ``platform.processor()``)."""
    return (_cpuinfo().get("model name") or platform.processor() or platform.machine()
            or "unknown")


def cpu_flags_hash() -> str | None:
    """12 hex digits of the SHA-256 of the CPU's sorted feature flags (Linux), or None: two
    CPUs with the same model name and flags run the same kernels the same way."""
    info = _cpuinfo()
    flags = info.get("flags", info.get("features"))
    if flags is None:
        return None
    return hashlib.sha256(" ".join(sorted(flags.split())).encode()).hexdigest()[:12]


def machine() -> dict[str, Any]:
    """Where a result was made, as far as it moves the numbers: {"cpu_model", "cpu_flags" (a
    hash of the feature flags), "machine" (the architecture), "cpus", and, once torch is
    imported, "torch_version", "torch_cpu_capability" (the kernels torch chose: DEFAULT, AVX2,
    AVX512, ...; ``ATEN_CPU_CAPABILITY`` holds it to another) and "torch_threads"}. torch is
    not imported here (provenance stays cheap)."""
    info: dict[str, Any] = {"cpu_model": cpu_model(), "cpu_flags": cpu_flags_hash(),
                            "machine": platform.machine(), "cpus": os.cpu_count()}
    torch = sys.modules.get("torch")
    if torch is not None:
        info["torch_version"] = torch.__version__
        info["torch_cpu_capability"] = torch.backends.cpu.get_cpu_capability()
        info["torch_threads"] = torch.get_num_threads()
    return info


def provenance(config: Any = None, command: list[str] | None = None) -> dict[str, Any]:
    """The provenance block of a result: package version, git commit / dirty state, the machine
    (``machine``: CPU model, torch's CPU capability), command (default: this process's
    ``sys.argv``), the configuration and its hash."""
    cfg = canonical(config)
    return {"package_version": package_version(), **git_state(), "machine": machine(),
            "command": command if command is not None else command_line(),
            "config_hash": config_hash(cfg), "config": cfg}


def stamped(result: dict[str, Any], config: Any = None) -> dict[str, Any]:
    """``result`` with its ``"provenance"`` block (the form every results JSON is written in);
    a dict of argparse arguments, a dataclass or any JSON-able value as ``config``. Written
    into experiments/results, its absolute paths become portable (``atomic_io.write_json``)."""
    return {**result, "provenance": provenance(config)}
