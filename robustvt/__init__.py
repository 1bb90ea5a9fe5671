"""robustvt: design and robustness analysis of visual tracking controllers.

Implements the image-space controller of Tsai and Song with the robust
quantization law (17), simulated against a 3-D truth plant, and the
analysis of its robustness constants.
"""

import hashlib as _hashlib
import os as _os
import re as _re
import sys as _sys
import tempfile as _tempfile
from importlib.metadata import version as _version
from pathlib import Path as _Path

__version__ = _version("robustvt")


def _sources() -> dict[str, bytes]:
    """Every source file of the package: its path (relative, posix) -> its bytes."""
    package = _Path(__file__).parent
    return {p.relative_to(package).as_posix(): p.read_bytes() for p in package.rglob("*.py")}


def _digest(sources: dict[str, bytes]) -> str:
    """A hash of ``sources`` (each path and its bytes, in order of path), 16 hex digits."""
    digest = _hashlib.sha256()
    for path in sorted(sources):
        digest.update(path.encode() + b"\0" + sources[path])
    return digest.hexdigest()[:16]


#: A line importing numba (a module that says "numba" in a comment holds no kernel)
_NUMBA = _re.compile(rb"^[ \t]*(?:import|from)[ \t]+numba\b", _re.M)
#: ``from robustvt.a.b import c, d`` / ``import robustvt.a.b``: the module and the names
#: after ``import`` (a name may be a submodule; taking a word that is not one is harmless)
_IMPORT = _re.compile(
    rb"^[ \t]*(?:from[ \t]+robustvt((?:\.\w+)*)[ \t]+import[ \t]*(?:\(([^)]*)\)|([\w \t,]+))"
    rb"|import[ \t]+robustvt((?:\.\w+)*))",
    _re.M,
)


def _kernel_sources(sources: dict[str, bytes]) -> dict[str, bytes]:
    """The files of ``sources`` that hold a compiled kernel or that such a file imports.

    What a cached kernel was compiled from: the modules that use numba and every
    robustvt module they import, transitively (a kernel freezes the globals it
    reads, from whichever module they come). An edit elsewhere (the CLI, the
    stages above the analysis) leaves the compiled kernels valid.
    """

    def path(module: str) -> str | None:
        stem = module.strip(".").replace(".", "/")
        for candidate in (f"{stem}.py", f"{stem}/__init__.py" if stem else "__init__.py"):
            if candidate in sources:
                return candidate
        return None

    todo = [p for p, text in sources.items() if _NUMBA.search(text) and p != "__init__.py"]
    kept: set[str] = set()
    while todo:
        here = todo.pop()
        if here in kept:
            continue
        kept.add(here)
        for frm, grouped, names, plain in _IMPORT.findall(sources[here]):
            base = (frm or plain).decode()
            words = (grouped or names).decode().replace(",", " ").split()
            found = [path(base)] + [path(f"{base}.{word}") for word in words]
            todo += [p for p in found if p is not None and p != "__init__.py"]
    return {p: sources[p] for p in kept}


_SOURCE_FILES = _sources()
#: The hash of the package's sources (every file), computed once at import: the code a
#: sweep's manifest records.
SOURCES = _digest(_SOURCE_FILES)
#: The hash of the files the compiled kernels come from (:func:`_kernel_sources`): the key
#: of their cache.
KERNEL_SOURCES = _digest(_kernel_sources(_SOURCE_FILES))
del _SOURCE_FILES


def _kernel_cache_dir() -> str | None:
    """A writable folder for numba's compiled kernels, keyed on the package's sources.

    numba keys a cached kernel on the file of the jitted function alone, not on
    the ``register_jitable`` helpers it inlines from other modules (model/interaction.py,
    model/controller.py, ...): an edit there would run a stale kernel. A folder per hash
    of the files the kernels come from (``KERNEL_SOURCES``) makes any edit of those
    compile afresh. It lives
    in the user's cache directory, so an install nobody may write works too;
    None if no such folder can be made (numba then finds its own, or none).
    """
    key = f"robustvt-{__version__}-{KERNEL_SOURCES}"
    if _sys.platform == "darwin":
        base = _Path.home() / "Library" / "Caches"
    else:
        base = _Path(_os.environ.get("XDG_CACHE_HOME") or _Path.home() / ".cache")
    for root in (base / "robustvt" / "numba", _Path(_tempfile.gettempdir()) / "robustvt-numba"):
        folder = root / key
        try:
            folder.mkdir(parents=True, exist_ok=True)
            probe = folder / f".probe-{_os.getpid()}"
            probe.write_bytes(b"")
            probe.unlink()
        except OSError:
            continue
        return str(folder)
    return None


# before numba is imported: its configuration reads the environment once
if "NUMBA_CACHE_DIR" not in _os.environ:
    _cache = _kernel_cache_dir()
    if _cache is not None:
        _os.environ["NUMBA_CACHE_DIR"] = _cache
        if "numba" in _sys.modules:  # imported before robustvt: tell its configuration too
            _sys.modules["numba"].config.CACHE_DIR = _cache
