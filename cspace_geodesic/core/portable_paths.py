"""Results that do not leak the machine they were made on: absolute paths written relative.

Every JSON written into the checkout's experiments/results passes through ``portable``
(``atomic_io.write_json`` applies it; a user's run folders elsewhere keep their paths): a path
inside the checkout becomes relative to it (``robots/panda.toml``), one in the declared sibling
``SIBLING`` relative too (``../shared/mbm/...``: that folder sits next to every checkout by
convention), and any other absolute path (a temporary cache, a home folder, another folder
beside the checkout such as ``../.cache``) keeps only its file name behind ``<external>/``. Paths
inside longer strings (messages, commands) are rewritten the same way. Scripts run from the
checkout's root, so a relative path read back from a result resolves as it did.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any

from cspace_geodesic.core.provenance import REPO

ABSOLUTE_PATH = re.compile(r"(?<![\w.:/~\\-])/(?:[\w.+@-]+/)+[\w.+@-]+/?")
"""An absolute POSIX path inside a string: a '/' that does not follow a word, a dot, a
colon or another slash (so not 's/query', '1/3' or a URL), then two or more components (so
not the unit in '300 /s')."""

EXTERNAL = "<external>"

SIBLING = "shared"
"""The one folder beside the checkout that results may name (``../shared``)."""

TEXT_SUFFIXES = (".json", ".md", ".csv", ".txt")
"""Result files read as text, whose paths are checked and rewritten."""

RESULTS = REPO / "experiments" / "results"
"""The committed results, whose JSON files are written portable."""


def is_result_path(path: str | Path, results: Path | None = None) -> bool:
    """Whether ``path`` lies in the committed results folder (default ``RESULTS``)."""
    return Path(os.path.abspath(path)).is_relative_to(results or RESULTS)


def portable_path(path: str, repo: Path = REPO) -> str:
    """``path`` (absolute) relative to ``repo`` when it lies in ``repo`` or in the sibling
    ``../shared``, else ``<external>/NAME``."""
    p = Path(os.path.normpath(path))
    if p.is_relative_to(repo) or p.is_relative_to(repo.parent / SIBLING):
        return os.path.relpath(p, repo)
    return f"{EXTERNAL}/{p.name}" if p.name else EXTERNAL


def portable_text(text: str, repo: Path = REPO) -> str:
    """``text`` with every absolute path in it made portable (``portable_path``)."""
    return ABSOLUTE_PATH.sub(lambda m: portable_path(m.group(0), repo), text)


def portable(obj: Any, repo: Path = REPO) -> Any:
    """``obj`` (JSON values) with every absolute path in its strings and keys made portable."""
    if isinstance(obj, str):
        return portable_text(obj, repo)
    if isinstance(obj, dict):
        return {portable(k, repo): portable(v, repo) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [portable(v, repo) for v in obj]
    return obj
