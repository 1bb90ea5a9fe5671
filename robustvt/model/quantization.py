"""Uniform velocity quantization and the robust law (17) (docs/model.md §6).

The robot accepts quantized wheel speeds (v_l, v_r) and a quantized tilt
rate w_t. With delta = quantized - ideal and gamma = B^' Xe,

    gamma_r = gamma_1 / 2 + gamma_2 / D,  gamma_l = gamma_1 / 2 - gamma_2 / D,
    gamma_t = gamma_3,

law (17) moves every channel with gamma_j delta_j < 0 one level toward
sign(gamma_j), so that afterwards gamma_j delta_j >= 0 on every channel and the
quantization never slows the decrease of V.
"""

from __future__ import annotations

import numpy as np
from numba.extending import register_jitable

from robustvt.errors import InputError
from robustvt.options import QUANTIZER_MODES

__all__ = [
    "MODES",
    "body_velocity",
    "quantize",
    "robust_quantize",
    "wheel_speeds",
]

#: Quantizer modes and their codes in the compiled simulator.
MODES = {mode: code for code, mode in enumerate(QUANTIZER_MODES)}


@register_jitable
def quantize_entry(x, step, mode):
    """Uniform quantizer, elementwise; ``mode`` is a code of :data:`MODES`."""
    if mode == 0:
        return step * np.trunc(x / step)
    if mode == 1:
        return step * np.round(x / step)
    return step * np.floor(x / step)


@register_jitable
def law_entry(q, x, gamma, step):
    """Law (17) on one channel: one level toward sign(gamma) if gamma delta < 0."""
    return q + step * np.sign(gamma) * (gamma * (q - x) < 0.0)


@register_jitable
def robust_quantize_entries(v, w, wt, g1, g2, g3, D, wheel_step, tilt_step, mode, law):
    """Quantize (v, w, w_t) to wheel speeds and tilt rate, optionally with law (17).

    Returns ``(v_l, v_r, w_t)`` on their grids.
    """
    vl = v - 0.5 * D * w
    vr = v + 0.5 * D * w
    ql = quantize_entry(vl, wheel_step, mode)
    qr = quantize_entry(vr, wheel_step, mode)
    qt = quantize_entry(wt, tilt_step, mode)
    if law:
        ql = law_entry(ql, vl, 0.5 * g1 - g2 / D, wheel_step)
        qr = law_entry(qr, vr, 0.5 * g1 + g2 / D, wheel_step)
        qt = law_entry(qt, wt, g3, tilt_step)
    return ql, qr, qt


def _mode_code(mode):
    if mode not in MODES:
        raise InputError(f"mode: expected one of {sorted(MODES)}, got {mode!r}")
    return MODES[mode]


def quantize(x, step, mode="truncate"):
    """Uniform quantizer.

    Parameters
    ----------
    x : array_like
        Values to quantize.
    step : float
        Quantization step, > 0, in the unit of ``x``.
    mode : {'truncate', 'round', 'floor'}
        Toward zero (the paper's; default), to nearest, or down.
    """
    if not np.isfinite(step) or step <= 0:
        raise InputError(f"step: must be finite and > 0, got {step}")
    return quantize_entry(np.asarray(x, dtype=float), step, _mode_code(mode))


def wheel_speeds(u, D):
    """Wheel speeds (v_l, v_r) = (v - D w / 2, v + D w / 2), shape (..., 2), cm/s."""
    u = np.asarray(u, dtype=float)
    v, w = u[..., 0], u[..., 1]
    return np.stack([v - 0.5 * D * w, v + 0.5 * D * w], axis=-1)


def body_velocity(wheels, D):
    """(v, w) = ((v_l + v_r) / 2, (v_r - v_l) / D) from wheel speeds (..., 2)."""
    wheels = np.asarray(wheels, dtype=float)
    vl, vr = wheels[..., 0], wheels[..., 1]
    return np.stack([0.5 * (vl + vr), (vr - vl) / D], axis=-1)


def robust_quantize(u, gamma, *, D, wheel_step=1.0, tilt_step=0.028, mode="truncate", law=True):
    """Quantized wheel speeds and tilt rate, with the robust law (17).

    Parameters
    ----------
    u : array_like, shape (..., 3)
        Ideal command (v, w, w_t), cm/s, rad/s, rad/s.
    gamma : array_like, shape (..., 3)
        gamma = B^' Xe from the controller's model (see
        :func:`robustvt.model.controller.control_entries`).
    D : float
        The controller's wheel base, cm.
    wheel_step, tilt_step : float
        Steps, cm/s and rad/s. Table I: 1 and 0.028.
    mode : {'truncate', 'round', 'floor'}
    law : bool
        Apply law (17); False gives the plain quantizer.

    Returns
    -------
    ndarray, shape (..., 3)
        (v_l, v_r, w_t) on their quantization grids.
    """
    for name, value in (("D", D), ("wheel_step", wheel_step), ("tilt_step", tilt_step)):
        if not np.isfinite(value) or value <= 0:
            raise InputError(f"{name}: must be finite and > 0, got {value}")
    u = np.asarray(u, dtype=float)
    gamma = np.asarray(gamma, dtype=float)
    q = robust_quantize_entries(
        u[..., 0],
        u[..., 1],
        u[..., 2],
        gamma[..., 0],
        gamma[..., 1],
        gamma[..., 2],
        D,
        wheel_step,
        tilt_step,
        _mode_code(mode),
        law,
    )
    return np.stack(np.broadcast_arrays(*q), axis=-1)


def command_error(study) -> np.ndarray:
    """Largest |applied - ideal| of (v, w, w_t) the quantizer and deadband allow.

    Truncation, rounding and floor, with or without law (17), leave each
    wheel speed within one step of the ideal one (law (17) moves a level
    only toward the ideal side of zero error), the deadband adds its width:
    e_wheel = step + deadband per wheel, so |dv| <= e_wheel,
    |dw| <= 2 e_wheel / D^, |dw_t| <= tilt step + tilt deadband.
    """
    q, (db_wheel, db_tilt) = study.quantizer, study.robot.deadband
    wheel = q.wheel_step + db_wheel
    return np.array([wheel, 2 * wheel / study.nominal.D, q.tilt_step + db_tilt])
