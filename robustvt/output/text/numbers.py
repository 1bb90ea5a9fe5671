"""How a number is written where its direction matters: a sound upper bound rounded up."""

from __future__ import annotations

import decimal
import math


def upper(x: float, digits: int = 4, below: float | None = None) -> str:
    """A sound upper bound in ``digits`` significant digits, rounded up, so that the text
    never claims a bound tighter than the one proved; more digits (up to 9) where ``x <
    below`` and the rounding would hide it (a bound of 14.9998 px inside a 15 px ball).

    >>> upper(0.136512), upper(14.99981, below=15.0)
    ('0.1366', '14.9999')
    """
    if not math.isfinite(x):
        return f"{x:.{digits}g}"
    for d in range(digits, 10):
        up = decimal.Context(prec=d, rounding=decimal.ROUND_CEILING).create_decimal(x)
        text = f"{float(up):.{d}g}"  # the float nearest a d-digit decimal prints as it
        if below is None or x >= below or float(text) < below:
            return text
    return text
