"""Reading a study file: ``runner`` picks the runner (studies/__init__.py RUNNERS), ``out`` the
folder its results go to (relative to the current directory, the checkout's root for the
committed studies), and the ``[config]`` table the runner's ``Config`` fields; ``--set
FIELD=VALUE`` (a TOML value) overrides one field, as the CLI overrides a TOML elsewhere."""

from __future__ import annotations

import importlib
import tomllib
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

from cspace_geodesic.core.dataclass_json import dataclass_from_json
from cspace_geodesic.core.errors import InputError
from cspace_geodesic.core.toml_fields import check_keys, get_str, get_table, read_toml
from cspace_geodesic.studies import RUNNERS


@dataclass(frozen=True)
class Study:
    """A study file, read."""

    path: Path
    """The study file."""
    runner: str
    """The runner's name (a key of RUNNERS)."""
    out: Path
    """The folder its results go to."""
    config: Any
    """The runner's ``Config``."""


def runner_module(name: str, where: str) -> ModuleType:
    """The module of runner ``name``, or an InputError naming ``where`` and the runners."""
    if name not in RUNNERS:
        raise InputError(f"{where}: unknown runner {name!r}; expected one of {sorted(RUNNERS)}")
    return importlib.import_module(f"cspace_geodesic.studies.{RUNNERS[name]}")


def parse_override(text: str) -> tuple[list[str], Any]:
    """``a.b=VALUE`` -> (["a", "b"], the TOML value); a bare word is a string."""
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise InputError(f"--set {text!r}: expected FIELD=VALUE (a TOML value)")
    try:
        parsed = tomllib.loads(f"v = {value}")["v"]
    except tomllib.TOMLDecodeError:
        parsed = value
    return key.strip().split("."), parsed


def apply_overrides(table: dict[str, Any], overrides: list[str]) -> dict[str, Any]:
    """A copy of ``table`` with each ``FIELD=VALUE`` set (dotted fields reach nested tables)."""
    out = {k: (dict(v) if isinstance(v, dict) else v) for k, v in table.items()}
    for text in overrides:
        keys, value = parse_override(text)
        node = out
        for k in keys[:-1]:
            node = node.setdefault(k, {})
            if not isinstance(node, dict):
                raise InputError(f"--set {text!r}: {k!r} is not a table")
        node[keys[-1]] = value
    return out


def read_study(path: Path, overrides: list[str] = ()) -> Study:
    """The study at ``path`` with ``overrides`` applied; InputError naming the file and field
    on a missing runner, an unknown field or a value of the wrong type."""
    doc = read_toml(path)
    check_keys(doc, {"runner", "out", "config"}, str(path))
    name = get_str(doc, "runner", str(path))
    module = runner_module(name, f"{path}: field 'runner'")
    out = Path(get_str(doc, "out", str(path)))
    table = apply_overrides(get_table(doc, "config", str(path)), list(overrides))
    config = dataclass_from_json(module.Config, table, f"{path} [config]")
    return Study(path, name, out, config)


def run_study(study: Study, out: Path | None = None, workers: int = 1,
              ray_address: str | None = None) -> int:
    """Run the study's runner; its exit status."""
    module = runner_module(study.runner, str(study.path))
    return module.run(study.config, out or study.out, workers, ray_address)
