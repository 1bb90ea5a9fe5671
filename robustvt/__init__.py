"""robustvt: design and robustness analysis of visual tracking controllers.

Implements the image-space controller of Tsai and Song with the robust
quantization law (17), simulated against a 3-D truth plant, and the
analysis of its robustness constants.
"""

import hashlib as _hashlib
import os as _os
import sys as _sys
import tempfile as _tempfile
from importlib.metadata import version as _version
from pathlib import Path as _Path

__version__ = _version("robustvt")


def _sources_digest() -> str:
    """A hash of every source file of the package (its path and bytes), 16 hex digits.

    The key of the compiled kernels' cache and the code a sweep's manifest
    records: any edit of any module changes it.
    """
    package = _Path(__file__).parent
    digest = _hashlib.sha256()
    for path in sorted(package.rglob("*.py")):
        digest.update(path.relative_to(package).as_posix().encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()[:16]


#: The hash of the package's sources (:func:`_sources_digest`), computed once at import.
SOURCES = _sources_digest()


def _kernel_cache_dir() -> str | None:
    """A writable folder for numba's compiled kernels, keyed on the package's sources.

    numba keys a cached kernel on the file of the jitted function alone, not on
    the ``register_jitable`` helpers it inlines from other modules (model/interaction.py,
    model/controller.py, ...): an edit there would run a stale kernel. A folder per hash
    of every source file of the package makes any edit compile afresh. It lives
    in the user's cache directory, so an install nobody may write works too;
    None if no such folder can be made (numba then finds its own, or none).
    """
    key = f"robustvt-{__version__}-{SOURCES}"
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
