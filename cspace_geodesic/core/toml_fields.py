"""Reading configuration files: a text document (TOML, YAML, GeoJSON, ...) with errors naming
the file, typed TOML values, and a TOML table into a frozen dataclass, naming the field on any
mismatch."""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar, get_type_hints

from cspace_geodesic.core.errors import InputError

T = TypeVar("T")


def read_document(path: Path, kind: str, parse: Callable[[str], Any],
                  invalid: tuple[type[Exception], ...]) -> Any:
    """``parse`` of a text file's content, or an InputError naming the file: missing, a
    directory, unreadable, or (``invalid`` raised, or nested too deeply) not a valid ``kind``
    document."""
    try:
        return parse(path.read_text())
    except FileNotFoundError:
        raise InputError(f"{path}: file not found") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a directory, expected a {kind} file") from None
    except (*invalid, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: not valid {kind} ({exc})") from None
    except RecursionError:
        raise InputError(f"{path}: not valid {kind} (nested too deeply)") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read the file ({exc.strerror})") from None


def read_toml(path: Path) -> dict[str, Any]:
    """Parse a TOML file, or an InputError naming it."""
    return read_document(path, "TOML", tomllib.loads, (tomllib.TOMLDecodeError,))


class _YamlSyntaxError(ValueError):
    """A YAML parse error as one line: where (line, column) and what."""


def read_yaml(path: Path) -> Any:
    """Parse a YAML file (PyYAML's ``safe_load``: no Python objects), or an InputError naming
    it and, for a syntax error, the line and column."""
    import yaml

    def parse(text: str) -> Any:
        try:
            return yaml.safe_load(text)
        except yaml.MarkedYAMLError as exc:
            mark = exc.problem_mark or exc.context_mark
            where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
            raise _YamlSyntaxError(f"{where}{exc.problem or exc.context}") from None

    return read_document(path, "YAML", parse, (_YamlSyntaxError, yaml.YAMLError))

def check_keys(table: dict[str, Any], allowed: set[str], where: str) -> None:
    """Refuse unknown keys (typos) in a table."""
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise InputError(f"{where}: unknown field(s) {unknown}; expected some of {sorted(allowed)}")


def get_str(table: dict[str, Any], key: str, where: str, default: str | None = None) -> str:
    """A string field (required when ``default`` is None)."""
    value = table.get(key, default)
    if value is None:
        raise InputError(f"{where}: missing field {key!r}")
    if not isinstance(value, str) or not value:
        raise InputError(f"{where}: field {key!r} must be a non-empty string, got {value!r}")
    return value


def as_number(value: Any, where: str) -> float:
    """A finite float from an int or float TOML value."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise InputError(f"{where}: expected a finite number, got {value!r}")
    return float(value)


def as_vector(value: Any, n: int | None, where: str) -> tuple[float, ...]:
    """A list of ``n`` finite numbers (any length when n is None)."""
    if not isinstance(value, list) or (n is not None and len(value) != n):
        want = f"a list of {n} numbers" if n is not None else "a list of numbers"
        got = f"{len(value)} values" if isinstance(value, list) else repr(value)
        raise InputError(f"{where}: expected {want}, got {got}")
    return tuple(as_number(v, f"{where}[{i}]") for i, v in enumerate(value))


def get_table(table: dict[str, Any], key: str, where: str) -> dict[str, Any]:
    """An optional sub-table (empty when absent)."""
    value = table.get(key, {})
    if not isinstance(value, dict):
        raise InputError(f"{where}: field {key!r} must be a table, got {value!r}")
    return value


def dataclass_from_mapping(cls: type[T], values: dict[str, Any], source: str) -> T:
    """Build a frozen dataclass from a mapping, naming the source and field on any mismatch."""
    if not isinstance(values, dict):
        raise InputError(f"{source}: expected a table of {cls.__name__} fields, got {values!r}")
    hints = get_type_hints(cls)
    fields = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(values) - fields)
    if unknown:
        raise InputError(f"{source}: unknown field(s) {unknown}; expected some of {sorted(fields)}")
    for name, value in values.items():
        expected = hints[name]
        ok = (isinstance(value, bool) if expected is bool else
              isinstance(value, int) and not isinstance(value, bool) if expected is int else
              isinstance(value, int | float) and not isinstance(value, bool)
              if expected is float else isinstance(value, expected))
        if not ok:
            raise InputError(f"{source}: field {name!r} must be {expected.__name__}, "
                             f"got {value!r}")
    try:
        return cls(**values)
    except InputError as exc:
        raise InputError(f"{source}: {exc}") from None
