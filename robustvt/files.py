"""Result files that appear only whole, and the provenance they carry."""

from __future__ import annotations

import contextlib
import fcntl
import json
import math
import os
import platform
import socket
import sys
import tempfile
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np

from robustvt.errors import InputError

__all__ = [
    "FolderLocked",
    "atomic_path",
    "check_finite",
    "folder_lock",
    "is_temporary",
    "provenance",
    "remove_temporaries",
    "write_json",
]

_PACKAGES = ("robustvt", "numpy", "scipy", "numba", "control", "cvxpy", "clarabel", "matplotlib")


@contextlib.contextmanager
def atomic_path(path):
    """Yield a temporary path next to ``path``; rename it to ``path`` on success.

    A reader never sees a partial file, and an old file stays intact if
    writing fails.
    """
    path = Path(path)
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        # suffix .tmp: a glob for the final suffix never picks up a partial file
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        os.close(fd)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # as an ordinary file would be, not mkstemp's 0600
        yield Path(tmp)
        os.replace(tmp, path)
    except OSError as exc:
        # a full disk (ENOSPC) often names no file, or the hidden temporary: name the file
        if exc.filename is None or exc.filename == tmp or str(exc.filename) == str(tmp):
            raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from exc
        raise
    finally:
        if tmp is not None:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)


def is_temporary(path) -> bool:
    """Whether ``path`` is named as :func:`atomic_path`'s temporaries are: ``.NAME.XXXX.tmp``."""
    name = Path(path).name
    return name.startswith(".") and name.endswith(".tmp") and name.count(".") >= 3


def remove_temporaries(folder) -> list[Path]:
    """Remove the temporaries :func:`atomic_path` left in ``folder`` and below; returns them.

    Only a command killed while writing (SIGKILL, power loss) leaves one: call
    this with the folder's lock held (:func:`folder_lock` does), when no
    writer of it can be alive.
    """
    removed = []
    for path in sorted(Path(folder).rglob(".*.tmp")):
        if is_temporary(path) and path.is_file() and not path.is_symlink():
            with contextlib.suppress(FileNotFoundError):
                path.unlink()
                removed.append(path)
    return removed


def check_finite(obj, where: str = "") -> None:
    """Raise ValueError naming the first non-finite number in ``obj`` (nested dicts, lists).

    A result that overflowed must fail in one line naming the quantity, not
    end in ``Infinity`` in a JSON file or in a serialiser's message.
    """
    if isinstance(obj, float | np.floating):
        if not math.isfinite(obj):
            raise InputError(f"{where or 'result'}: not finite ({obj}): the inputs overflow it")
    elif isinstance(obj, dict):
        for key, value in obj.items():
            check_finite(value, f"{where}.{key}" if where else str(key))
    elif isinstance(obj, list | tuple):
        for i, value in enumerate(obj):
            check_finite(value, f"{where}[{i}]")
    elif isinstance(obj, np.ndarray) and obj.dtype.kind == "f" and not np.all(np.isfinite(obj)):
        raise InputError(f"{where or 'result'}: not finite: the inputs overflow it")


def write_json(path, obj) -> Path:
    """Write ``obj`` as indented JSON, atomically; a non-finite number is refused by name."""
    check_finite(obj)
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(obj, indent=2, allow_nan=False) + "\n")
    return Path(path)


def provenance(**extra) -> dict:
    """Versions of Python, the platform and robustvt's dependencies, plus ``extra``."""
    versions: dict[str, str | None] = {}
    for name in _PACKAGES:
        try:
            versions[name] = version(name)
        except PackageNotFoundError:
            versions[name] = None
    return {
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "versions": versions,
        "command": " ".join([Path(sys.argv[0]).name, *sys.argv[1:]]),
        **extra,
    }


LOCK_NAME = ".robustvt.lock"

#: Folders this process holds (real path -> depth): a stage that locks the folder its
#: command holds already nests (flock would refuse a second descriptor of the same process).
_HELD: dict[str, int] = {}


class FolderLocked(InputError):
    """Another live robustvt command holds the output folder."""


@contextlib.contextmanager
def folder_lock(folder, *, field: str = "out"):
    """Hold ``folder`` for one command: an exclusive lock on a lock file holding the pid.

    A second writer is refused with :class:`FolderLocked` (one line, the
    field and the holder's pid) before it writes anything. The lock is the
    kernel's (``flock``): it dies with its process, so a lock file left by a
    killed command is stale by construction and simply taken over, and so
    are the temporaries a killed writer left (:func:`remove_temporaries`): a
    command that finishes leaves none. A folder the lock had to create and
    that stays empty is removed on release. Within one process the lock nests: a
    stage may lock the folder its command holds.

    Parameters
    ----------
    folder : path
        The output folder.
    field : str
        The option named in the refusal; default 'out'.
    """
    folder = Path(folder)
    key = os.path.realpath(folder)
    if _HELD.get(key):  # this process holds it already (a command's stage): nested, not a rival
        _HELD[key] += 1
        try:
            yield folder
        finally:
            _HELD[key] -= 1
        return
    created = not folder.exists()
    folder.mkdir(parents=True, exist_ok=True)
    lock = folder / LOCK_NAME
    while True:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 64, 0).decode(errors="replace").strip() or "unknown"
            os.close(fd)
            raise FolderLocked(
                f"{field}: {folder} is in use by another robustvt command (pid {holder}); "
                f"wait for it to finish or choose another --{field}"
            ) from None
        # the holder before us may have removed the file after we opened it: retry on the new one
        try:
            same = os.stat(lock).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"{os.getpid()} on {socket.gethostname()}\n".encode(), 0)
    _HELD[key] = 1
    try:
        # every writer of the folder holds its lock: a temporary here is a dead one's
        remove_temporaries(folder)
        yield folder
    finally:
        _HELD.pop(key, None)
        with contextlib.suppress(FileNotFoundError):
            lock.unlink()  # still ours: we hold the lock
        os.close(fd)
        if created:
            with contextlib.suppress(OSError):
                folder.rmdir()  # only if it stayed empty
