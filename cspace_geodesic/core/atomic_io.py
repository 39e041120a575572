"""Write files all-or-nothing, and serialise writers across processes.

``atomic_path`` / ``write_atomic`` / ``write_json`` write to a temporary file with a unique
name (``mkstemp``: unique per process and call) in the target's folder, flush it to disk and
rename it onto the target, so a reader sees the old file or the new one, never a mix, and two
processes writing the same target never interleave. ``file_lock`` is an exclusive advisory lock
(``fcntl.flock``) for read-check-write sequences such as "build this cache entry unless
another process already has", which ``load_or_build`` is. It is not ``filelock.FileLock``
(installed with torch) because that leaves its lock file behind on Unix (filelock 4.7), one
stray ``.lock`` beside every cache entry and checkpoint; removing the file safely after
release needs the inode check below, which filelock does not expose.
"""

from __future__ import annotations

import fcntl
import json
import os
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import Any, TypeVar

from cspace_geodesic.core.portable_paths import is_result_path, portable

T = TypeVar("T")


def _read_umask() -> int:
    """The process umask, read without changing it where /proc allows (threads may be
    creating files meanwhile); else set-and-restore once, at import."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except OSError:
        pass
    mask = os.umask(0)
    os.umask(mask)
    return mask


_UMASK = _read_umask()


@contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it is renamed onto ``path``.

    On an exception the temporary file is removed and ``path`` is left untouched.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes 0600; give the usual permissions
    try:
        yield Path(tmp)
        _fsync(tmp)
        os.replace(tmp, path)
        _fsync_dir(path.parent)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_atomic(path: str | Path, writer: Callable[[Path], None]) -> None:
    """Call ``writer(tmp_path)`` and rename the result onto ``path``."""
    with atomic_path(path) as tmp:
        writer(tmp)


def write_json(path: str | Path, obj: Any) -> None:
    """Write ``obj`` as indented JSON, atomically. Into the checkout's experiments/results
    (committed results) its absolute paths are written portable (core/portable_paths.py);
    anywhere else (a user's run folder) as they are, so its re-run commands keep working."""
    if is_result_path(path):
        obj = portable(obj)
    text = json.dumps(obj, indent=2, sort_keys=False) + "\n"
    write_atomic(path, lambda tmp: tmp.write_text(text))


def lock_path(path: str | Path) -> Path:
    """The lock file that guards ``path``: ``.NAME.lock`` beside it."""
    path = Path(path)
    return path.parent / f".{path.name}.lock"


@contextmanager
def file_lock(path: str | Path) -> Iterator[None]:
    """Hold an exclusive lock guarding ``path`` (blocking) for the ``with`` block.

    Advisory (``flock`` on ``lock_path(path)``): it serialises the processes that ask for it,
    on one machine or a local file system; a process that dies releases it. The lock file is
    removed on release; a waiter that then holds the removed file notices (its inode is no
    longer the path's) and locks afresh, so two holders are never inside at once.
    """
    lock = lock_path(path)
    lock.parent.mkdir(parents=True, exist_ok=True)
    while True:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666 & ~_UMASK)
        fcntl.flock(fd, fcntl.LOCK_EX)
        try:
            current = os.stat(lock)
        except FileNotFoundError:
            current = None
        mine = os.fstat(fd)
        if current is not None and (current.st_ino, current.st_dev) == (mine.st_ino,
                                                                         mine.st_dev):
            break
        os.close(fd)  # the holder before us removed this file: lock the new one
    try:
        yield
    finally:
        with suppress(FileNotFoundError):
            os.unlink(lock)
        fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)


def load_or_build(path: str | Path, load: Callable[[], T | None], build: Callable[[], T]) -> T:
    """``load()`` when it finds ``path``'s content (not None), else ``build()`` under
    ``file_lock(path)``, looking once more inside the lock: another process may have been
    building this very file, and then its result is loaded instead of built twice. ``build``
    writes the file itself."""
    found = load()
    if found is not None:
        return found
    with file_lock(path):
        found = load()
        return found if found is not None else build()


def _fsync(path: str | Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_dir(directory: Path) -> None:
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:  # some file systems refuse fsync on a directory
        pass
    finally:
        os.close(fd)
