"""A frozen dataclass read back from the JSON of its ``asdict`` (the metadata a run saved, e.g.
train.json's ``robot_config``): nested tables into their dataclasses, lists into tuples, every
mismatch an InputError naming the source and the field."""

from __future__ import annotations

import dataclasses
from types import UnionType
from typing import Any, TypeVar, Union, get_args, get_origin, get_type_hints

from cspace_geodesic.core.errors import InputError

T = TypeVar("T")


def field_hints(cls: type, values: Any, source: str) -> dict[str, Any]:
    """The type hints of dataclass ``cls``'s fields, after checking that ``values`` is a table
    naming only such fields (InputError naming ``source`` otherwise)."""
    if not isinstance(values, dict):
        raise InputError(f"{source}: expected a table of {cls.__name__} fields, got {values!r}")
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - names)
    if unknown:
        raise InputError(f"{source}: unknown field(s) {unknown}; expected some of {sorted(names)}")
    return get_type_hints(cls)


def dataclass_from_json(cls: type[T], values: Any, source: str) -> T:
    """A (nested) frozen dataclass from the JSON of its ``asdict``: a table becomes the
    dataclass its field is typed with (``X | None`` included), a list a tuple; InputError naming
    ``source`` and the field on any mismatch (a missing field takes its default)."""
    hints = field_hints(cls, values, source)
    kwargs: dict[str, Any] = {}
    for name, value in values.items():
        kinds = get_args(hints[name]) if get_origin(hints[name]) in (Union, UnionType) \
            else (hints[name],)
        nested = [k for k in kinds if dataclasses.is_dataclass(k)]
        if isinstance(value, dict) and nested:
            value = dataclass_from_json(nested[0], value, f"{source}.{name}")
        elif isinstance(value, list) and any(get_origin(k) is tuple for k in kinds):
            value = tuple(value)
        elif not _json_scalar_fits(value, kinds):
            want = " or ".join("null" if k is type(None) else getattr(k, "__name__", str(k))
                               for k in kinds)
            raise InputError(f"{source}: field {name!r} must be {want}, got {value!r}")
        elif (float in kinds and int not in kinds and isinstance(value, int)
              and not isinstance(value, bool)):
            value = float(value)  # 100 in a TOML file is the float field's 100.0
        kwargs[name] = value
    try:
        return cls(**kwargs)
    except InputError as exc:
        raise InputError(f"{source}: {exc}") from None
    except (TypeError, ValueError) as exc:
        raise InputError(f"{source}: {exc}") from None


def _json_scalar_fits(value: Any, kinds: tuple[Any, ...]) -> bool:
    """Whether a JSON scalar (or null) is one of ``kinds`` (an int is a float too)."""
    for kind in kinds:
        if kind is type(None) and value is None:
            return True
        if kind is bool and isinstance(value, bool):
            return True
        if kind is int and isinstance(value, int) and not isinstance(value, bool):
            return True
        if kind is float and isinstance(value, int | float) and not isinstance(value, bool):
            return True
        if kind is str and isinstance(value, str):
            return True
    return False
