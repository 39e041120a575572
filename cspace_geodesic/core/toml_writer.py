"""Writing TOML: the inverse of ``tomllib.loads`` for the values config files hold.

Values: str, int, float (``repr``, so a float reads back bit for bit; inf and nan as TOML's
``inf`` / ``nan``), bool, lists of values (nested lists too), tables (dicts with str keys) and
arrays of tables (non-empty lists of dicts). Plain values of a table come before its
sub-tables, which come before its arrays of tables; insertion order is kept otherwise.
"""

from __future__ import annotations

import math
import re
from typing import Any

_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")
_ESCAPES = {'"': '\\"', "\\": "\\\\", "\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f",
            "\r": "\\r"}


def toml_dumps(table: dict[str, Any], header: str | None = None) -> str:
    """``table`` as TOML text; ``header`` (lines) is written first as ``#`` comments.

    A value of another type, a non-str key or a list mixing tables and values is a TypeError
    (a programming error, not bad user input).
    """
    lines = [f"# {line}".rstrip() for line in header.splitlines()] if header else []
    _table_body(table, [], lines)
    while lines and not lines[0]:
        lines.pop(0)
    return "\n".join(lines) + "\n"


def _is_table_array(value: Any) -> bool:
    if not isinstance(value, list) or not value or not any(isinstance(v, dict) for v in value):
        return False
    if not all(isinstance(v, dict) for v in value):
        raise TypeError(f"a list mixes tables and values: {value!r}")
    return True


def _table_body(table: dict[str, Any], path: list[str], lines: list[str]) -> None:
    """Append the key = value lines of ``table``, then its sub-tables, then its arrays of
    tables (``path``: the keys of ``table`` from the root)."""
    for key in table:
        if not isinstance(key, str):
            raise TypeError(f"TOML keys are strings, got {key!r}")
    plain = [k for k, v in table.items() if not isinstance(v, dict) and not _is_table_array(v)]
    subs = [k for k, v in table.items() if isinstance(v, dict)]
    arrays = [k for k, v in table.items() if _is_table_array(v)]
    lines += [f"{_key(k)} = {_value(table[k])}" for k in plain]
    for k in subs:
        sub = table[k]
        if not sub or any(not isinstance(v, dict) and not _is_table_array(v)
                          for v in sub.values()):  # else its sub-tables define it
            lines += ["", f"[{'.'.join(_key(p) for p in [*path, k])}]"]
        _table_body(sub, [*path, k], lines)
    for k in arrays:
        for item in table[k]:
            lines += ["", f"[[{'.'.join(_key(p) for p in [*path, k])}]]"]
            _table_body(item, [*path, k], lines)


def _key(key: str) -> str:
    return key if _BARE_KEY.fullmatch(key) else _string(key)


def _string(text: str) -> str:
    out = []
    for ch in text:
        if ch in _ESCAPES:
            out.append(_ESCAPES[ch])
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return _string(value)
    if isinstance(value, list | tuple):
        if any(isinstance(v, dict) for v in value):
            raise TypeError(f"a list mixes tables and values, or is nested in a value: "
                            f"{value!r}")
        return "[" + ", ".join(_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {type(value).__name__} {value!r} as a TOML value")
