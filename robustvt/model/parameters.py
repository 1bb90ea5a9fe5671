"""Table I of Tsai and Song, and the defaults robustvt adds to it.

Units throughout robustvt: centimetres, seconds, radians, pixels.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import numpy as np

from robustvt.errors import InputError
from robustvt.options import QUANTIZER_MODES

__all__ = [
    "GAIN_SETS",
    "TABLE_I",
    "XBAR",
    "Nominal",
    "Quantizer",
    "gains",
]

#: Desired image state (x_i, y_i, d_x) of Table I, in px.
XBAR = np.array([0.0, 0.0, 35.0])

#: The paper's two gain sets (alpha_1, alpha_2, alpha_3), in 1/s.
GAIN_SETS = {
    "paper_small": (5 / 64, 6 / 16, 4 / 64),
    "paper_large": (5 / 16, 6 / 8, 4 / 16),
}


@dataclass(frozen=True)
class Nominal:
    """Camera, target and robot parameters: the controller's model.

    Parameters
    ----------
    fx, fy : float
        Focal lengths, px. Table I: (294, 312).
    W : float
        Target width, cm. Table I: 12.
    dy : float
        Pivot to optical centre along the camera's y axis, cm. Not in the
        paper; robustvt assumes 5.
    D : float
        Wheel base, cm. Table I: 30.
    T : float
        Sampling period, s. Table I: 0.051.
    image : tuple of float
        Image size (width, height), px. Not in the paper; 320 x 240 assumed.
    """

    fx: float = 294.0
    fy: float = 312.0
    W: float = 12.0
    dy: float = 5.0
    D: float = 30.0
    T: float = 0.051
    image: tuple[float, float] = (320.0, 240.0)

    def __post_init__(self):
        for name in ("fx", "fy", "W", "D", "T"):
            _check_positive(name, getattr(self, name))
        _check_finite("dy", self.dy)
        # the magnitudes a robot and camera can have (as robustvt.study.schema checks them):
        # beyond them the loop's arrays or formulas overflow, not the physics
        _check_range("T", self.T, 1e-4, 10.0, "s")
        for name in ("fx", "fy", "W", "D"):
            _check_range(name, getattr(self, name), 1e-6, 1e6, "")
        _check_range("dy", self.dy, -1e6, 1e6, "cm")
        if np.shape(self.image) != (2,):
            raise InputError(f"image: expected (width, height), got {self.image!r}")
        for value in self.image:
            _check_positive("image", value)

    def replace(self, **changes) -> Nominal:
        """Return a copy with some fields changed (validated)."""
        return replace(self, **changes)

    def asdict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class Quantizer:
    """Uniform quantization of the wheel speeds and the tilt rate.

    Parameters
    ----------
    wheel_step : float
        Step of each wheel speed, cm/s. Table I: 1.
    tilt_step : float
        Step of the tilt rate, rad/s. Table I: 0.028.
    mode : {'truncate', 'round', 'floor'}
        Truncate toward zero (the paper's, sup error one step), round to the
        nearest level, or floor.
    law : bool
        Apply the robust law (17) after quantizing.
    wheel_max : float or None
        Saturation of each wheel speed, cm/s; None for none.
    tilt_range : tuple of float or None
        Limits of the tilt angle, rad; None for none.
    """

    wheel_step: float = 1.0
    tilt_step: float = 0.028
    mode: str = "truncate"
    law: bool = True
    wheel_max: float | None = None
    tilt_range: tuple[float, float] | None = None

    def __post_init__(self):
        _check_positive("wheel_step", self.wheel_step)
        _check_positive("tilt_step", self.tilt_step)
        _check_range("wheel_step", self.wheel_step, 1e-6, 1e6, "cm/s")
        _check_range("tilt_step", self.tilt_step, 1e-6, 100.0, "rad/s")
        if self.mode not in QUANTIZER_MODES:
            known = ", ".join(QUANTIZER_MODES)
            raise InputError(f"mode: expected one of {known}, got {self.mode!r}")
        if self.wheel_max is not None:
            _check_positive("wheel_max", self.wheel_max)
        if self.tilt_range is not None:
            if np.shape(self.tilt_range) != (2,):
                raise InputError(f"tilt_range: expected (lo, hi), got {self.tilt_range!r}")
            lo, hi = self.tilt_range
            _check_finite("tilt_range", lo)
            _check_finite("tilt_range", hi)
            if not lo < hi:
                raise InputError(f"tilt_range: empty or inverted range [{lo}, {hi}]")


def gains(alpha) -> np.ndarray:
    """Gains (alpha_1, alpha_2, alpha_3) from a named set or three numbers.

    Parameters
    ----------
    alpha : str or array_like
        'paper_small', 'paper_large', or positive numbers, shape (..., 3), 1/s.

    Returns
    -------
    ndarray, shape (..., 3)
    """
    if isinstance(alpha, str):
        if alpha not in GAIN_SETS:
            names = ", ".join(GAIN_SETS)
            raise InputError(f"gains: unknown set {alpha!r} (known: {names})")
        return np.array(GAIN_SETS[alpha])
    alpha = np.asarray(alpha, dtype=float)
    if alpha.shape[-1:] != (3,):
        raise InputError(f"gains: expected three values, got shape {alpha.shape}")
    if not np.all(np.isfinite(alpha)) or np.any(alpha <= 0):
        raise InputError(f"gains: must be finite and > 0, got {alpha.tolist()}")
    return alpha


def _check_finite(name, value):
    if not np.all(np.isfinite(value)):
        raise InputError(f"{name}: must be finite, got {value}")


def _check_range(name, value, lo, hi, unit):
    if not np.all((np.asarray(value) >= lo) & (np.asarray(value) <= hi)):
        unit = f" {unit}" if unit else ""
        raise InputError(f"{name}: must be within [{lo:g}, {hi:g}]{unit}, got {value}")


def _check_positive(name, value):
    _check_finite(name, value)
    if np.any(np.asarray(value) <= 0):
        raise InputError(f"{name}: must be > 0, got {value}")


#: Table I of the paper, with robustvt's assumed dy and image size.
TABLE_I = Nominal()
