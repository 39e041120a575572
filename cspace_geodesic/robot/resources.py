"""Resolve file references in robot configs: repo-relative paths and example-robot-data paths."""

from __future__ import annotations

from functools import lru_cache
from importlib.metadata import PackageNotFoundError, distribution
from pathlib import Path

from cspace_geodesic.core.errors import InputError

ERD_PREFIX = "example-robot-data:"
"""Config paths starting with this are inside the installed example-robot-data package."""
ERD_PACKAGE_URI = "package://example-robot-data/"
"""URDF mesh URIs starting with this point into the same package."""


@lru_cache(maxsize=1)
def example_robot_data_root() -> Path:
    """The installed ``share/example-robot-data`` folder (holds ``robots/``)."""
    try:
        dist = distribution("example-robot-data")
    except PackageNotFoundError:
        raise InputError("example-robot-data is not installed; pip install example-robot-data") \
            from None
    root = Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data")))
    if not (root / "robots").is_dir():
        raise InputError(f"example-robot-data is installed but {root / 'robots'} is missing")
    return root


def resolve_resource(spec: str, base_dir: Path, field: str) -> Path:
    """A config path: ``example-robot-data:ROBOT/...`` or a path relative to ``base_dir``."""
    if spec.startswith(ERD_PREFIX):
        rel = spec[len(ERD_PREFIX):].lstrip("/")
        path = example_robot_data_root() / "robots" / rel
        if not path.is_file():
            raise InputError(f"{field}: {spec!r} is not a file of example-robot-data "
                             f"(looked for {path})")
        return path
    path = Path(spec).expanduser()
    path = path if path.is_absolute() else base_dir / path
    if not path.is_file():
        raise InputError(f"{field}: file not found: {path}")
    return path.resolve()


def resolve_mesh_uri(uri: str, urdf_path: Path) -> Path:
    """A URDF mesh filename (``package://example-robot-data/...``, ``file://`` or relative)."""
    if uri.startswith(ERD_PACKAGE_URI):
        path = example_robot_data_root() / uri[len(ERD_PACKAGE_URI):]
    elif uri.startswith("package://"):
        raise InputError(f"{urdf_path}: mesh {uri!r}: only package://example-robot-data/ "
                         f"URIs can be resolved; use a path relative to the URDF")
    elif uri.startswith("file://"):
        path = Path(uri[len("file://"):])
    else:
        path = Path(uri) if Path(uri).is_absolute() else urdf_path.parent / uri
    if not path.is_file():
        raise InputError(f"{urdf_path}: mesh file not found: {uri!r} (looked for {path})")
    return path
