"""The arguments of the public functions, checked once, as the command line checks its options.

Every check takes the value and the argument's name and returns the value in
the form the function uses (an int, a float, an array of the right shape);
a value it refuses raises :class:`~robustvt.errors.InputError` in one line
that names the argument: ``evaluations: must be a whole number >= 1, got 2.5``.
The command line and the study files use the same limits (gains in
(0, 1e4] 1/s, counts within half the machine's memory), so a script and a
command refuse the same input the same way, before any numpy or numba call
can fail on it, read past an array or run without end.
"""

from __future__ import annotations

import math
import numbers
import os

import numpy as np

from robustvt.errors import InputError, StudyError

__all__ = [
    "MAX_BOXES",
    "MAX_GAIN",
    "array",
    "choice",
    "count",
    "finite",
    "gains",
    "gap",
    "instance",
    "memory",
    "memory_budget",
    "probability",
    "seed",
    "time_limit",
    "values_by_name",
    "whole",
]

#: Largest gain, 1/s: alpha T must stay under 2 for the sampled loop, so 1e4 is far beyond
#: use (the study files' and the command line's limit).
MAX_GAIN = 1e4
#: Most boxes a proof may bound per supremum (a study's ``analysis.prove_boxes`` limit):
#: beyond it a proof without a time limit would run for days.
MAX_BOXES = 100_000_000


def _shown(value) -> str:
    text = repr(value.tolist() if isinstance(value, np.ndarray) else value)
    return text if len(text) <= 60 else text[:57] + "..."


def memory_budget() -> int:
    """Bytes a study or a call may plan to use: half the machine's physical memory."""
    try:
        return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE") // 2
    except (ValueError, OSError, AttributeError):  # not POSIX: assume 8 GiB
        return 4 << 30


def _gib(n_bytes: float) -> str:
    return f"{n_bytes / (1 << 30):.3g} GiB"


def memory(name: str | None, number, bytes_each: float, what: str = "samples") -> None:
    """Refuse a count whose estimated memory exceeds :func:`memory_budget`, by name.

    Parameters
    ----------
    name : str or None
        The argument or dotted setting, for the message (None: pydantic adds it).
    number : int
        The count asked for.
    bytes_each : float
        Estimated bytes per unit (measured: see the callers).
    what : str
        What is counted, for the message; default 'samples'.
    """
    need = float(number) * bytes_each
    budget = memory_budget()
    if need > budget:
        raise StudyError(
            f"{name + ': ' if name else ''}{number} {what} would need about {_gib(need)} "
            f"of memory, more than the {_gib(budget)} allowed (half this machine's); lower it"
        )


def whole(value, name: str, *, low: int = 1, high: int | None = None) -> int:
    """A whole number in [low, high]: an int or an integral float (2.0), never a bool.

    Returns
    -------
    int
    """
    ok = isinstance(value, numbers.Integral) and not isinstance(value, bool | np.bool_)
    if not ok and isinstance(value, float | np.floating) and math.isfinite(value):
        ok = float(value).is_integer()
    if not ok:
        raise InputError(f"{name}: must be a whole number >= {low}, got {_shown(value)}")
    number = int(value)
    if number < low or (high is not None and number > high):
        where = f">= {low}" if high is None else f"within [{low}, {high}]"
        raise InputError(f"{name}: must be {where}, got {number}")
    return number


def count(value, name: str, *, low: int = 1, high: int | None = None, bytes_each=None, what=None):
    """A whole number of things >= ``low``, within memory when each costs ``bytes_each`` bytes.

    Returns
    -------
    int
    """
    number = whole(value, name, low=low, high=high)
    if bytes_each is not None:
        memory(name, number, bytes_each, what or name)
    return number


def seed(value, name: str = "seed") -> int:
    """A seed of a SeedSequence: a whole number >= 0."""
    return whole(value, name, low=0)


def _number(value, name: str) -> float:
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise InputError(f"{name}: must be a number, got {_shown(value)}")
    return float(value)


def finite(value, name: str, *, low=-math.inf, high=math.inf, open_low=False, open_high=False):
    """A finite real number in [low, high] (an open end where asked).

    Returns
    -------
    float
    """
    x = _number(value, name)
    below = x <= low if open_low else x < low
    above = x >= high if open_high else x > high
    if not math.isfinite(x) or below or above:
        lo, hi = ("(" if open_low else "[") + f"{low:g}", f"{high:g}" + (")" if open_high else "]")
        where = "finite" if (low, high) == (-math.inf, math.inf) else f"finite, in {lo}, {hi}"
        raise InputError(f"{name}: must be {where}, got {_shown(value)}")
    return x


def probability(value, name: str) -> float:
    """A probability strictly between 0 and 1 (a confidence, an eps)."""
    return finite(value, name, low=0.0, high=1.0, open_low=True, open_high=True)


def time_limit(value, name: str = "time_limit") -> float:
    """Seconds > 0; None or inf for none. Returns a float (inf for none)."""
    if value is None:
        return math.inf
    x = _number(value, name)
    if math.isnan(x) or not x > 0:
        raise InputError(f"{name}: must be > 0 s, got {_shown(value)}")
    return x


def gap(value, name: str = "gap") -> float:
    """A target relative gap: finite, >= 0."""
    return finite(value, name, low=0.0)


def gains(value, name: str = "alpha", *, shape=(3,)) -> np.ndarray:
    """Three gains (or rows of three), 1/s: finite, > 0 and <= MAX_GAIN.

    A named set ('paper_small', 'paper_large') is the model's to read: pass
    its three values here. ``shape`` (3,) asks for exactly three; (-1, 3)
    also takes one row per trial.

    Returns
    -------
    ndarray of float
    """
    alpha = array(value, name, shape=shape if len(shape) == 1 else None)
    if len(shape) > 1 and (alpha.ndim not in (1, 2) or alpha.shape[-1] != 3 or not alpha.size):
        raise InputError(f"{name}: expected three gains or rows of three, got shape {alpha.shape}")
    if not np.all((alpha > 0) & (alpha <= MAX_GAIN)):  # NaN fails too
        raise InputError(
            f"{name}: each gain must be finite and in (0, {MAX_GAIN:g}] 1/s, got {_shown(alpha)}"
        )
    return alpha


def array(value, name: str, *, shape=None, finite_values: bool = True, dtype=float) -> np.ndarray:
    """An array of numbers of the given shape (-1 for any length), not empty, finite.

    Parameters
    ----------
    value : array_like
    name : str
    shape : tuple of int, optional
        The shape asked for; -1 matches any length but 0. Default: any, not empty.
    finite_values : bool
        Refuse NaN and infinities; default True.
    dtype : numpy dtype
        Default float.

    Returns
    -------
    ndarray
    """
    if value is None or isinstance(value, str | bytes | dict):
        raise InputError(f"{name}: expected an array of numbers, got {_shown(value)}")
    try:
        out = np.asarray(value, dtype=dtype)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"{name}: expected an array of numbers, got {_shown(value)}") from None
    if out.size == 0:
        raise InputError(f"{name}: empty, expected shape {_shape_text(shape)}")
    if shape is not None and (
        out.ndim != len(shape)
        or any(s not in (-1, n) for s, n in zip(shape, out.shape, strict=True))
    ):
        raise InputError(f"{name}: expected shape {_shape_text(shape)}, got {out.shape}")
    if finite_values and out.dtype.kind in "fc" and not np.all(np.isfinite(out)):
        raise InputError(f"{name}: must be finite, got {_shown(out)}")
    return out


def _shape_text(shape) -> str:
    if shape is None:
        return "(n, ...) with n >= 1"
    inside = ", ".join("n" if s == -1 else str(s) for s in shape)
    return f"({inside},)" if len(shape) == 1 else f"({inside})"


def choice(value, name: str, known) -> str:
    """One of the names ``known``."""
    if not isinstance(value, str) or value not in known:
        raise InputError(f"{name}: expected one of {', '.join(known)}, got {_shown(value)}")
    return value


def instance(value, name: str, kind, what: str | None = None):
    """``value`` itself, where it is a ``kind``; else a refusal naming what was expected."""
    if not isinstance(value, kind):
        what = what or getattr(kind, "__name__", str(kind))
        raise InputError(f"{name}: expected a {what}, got {type(value).__name__}")
    return value


def values_by_name(value, name: str, known, *, low=-math.inf) -> dict:
    """A mapping of some of the names ``known`` to finite numbers >= ``low`` (or -inf).

    The best values found of a search, to prune a proof with: -inf says none.

    Returns
    -------
    dict of str to float
    """
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise InputError(f"{name}: expected a dict of {', '.join(known)}, got {_shown(value)}")
    out = {}
    for key, x in value.items():
        if key not in known:
            raise InputError(f"{name}: unknown key {key!r} (known: {', '.join(known)})")
        number = _number(x, f"{name}[{key!r}]")
        if number != -math.inf:
            number = finite(number, f"{name}[{key!r}]", low=low)
        out[key] = number
    return out
