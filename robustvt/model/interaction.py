"""The visual interaction model X_i' = A X_i + B u + C (docs/model.md §3).

The formulas are written once, entry by entry, in functions that take
scalars or broadcastable arrays alike (``*_entries``). The array functions of
this module stack them; the compiled simulator calls the same functions on
scalars (the loops of :mod:`robustvt.model.simulation` and :mod:`robustvt.analysis.constants`).

State X = (x_i, y_i, d_x) in px; input u = (v, w, w_t) in cm/s, rad/s,
rad/s; target velocity V = (v_x, v_y, v_z) in cm/s, world frame (y up).
"""

from __future__ import annotations

import numpy as np
from numba.extending import register_jitable

from robustvt.errors import InputError

__all__ = ["det_interaction", "interaction", "sigma"]


@register_jitable
def interaction_entries(xi, yi, dx, phi, theta, vx, vy, vz, fx, fy, W, dy):
    """Entries of A, B and C, elementwise.

    Returns
    -------
    tuple
        ``(A1, A2, b11, b12, b13, b21, b22, b23, b31, b32, b33, C1, C2)``;
        A = diag(A1, A2, A1) and C = (C1, C2, 0).
    """
    c = np.cos(phi)
    s = np.sin(phi)
    st = np.sin(theta)
    ct = np.cos(theta)
    kx = dx / W
    ky = kx * fy / fx
    Y = yi + ky * dy  # y of the target seen from the pivot, px
    along = vx * c * st + vy * s + vz * c * ct  # V . z_c
    A1 = -(kx / fx) * along
    A2 = -(ky / fy) * along
    b11 = kx * xi * c / fx
    b12 = (xi * xi + fx * fx) * c / fx - fx * Y * s / fy
    b13 = -xi * Y / fy
    b21 = ky * (s + yi * c / fy)
    b22 = fy * xi * (s + yi * c / fy) / fx
    b23 = -(yi * yi + fy * fy + ky * yi * dy) / fy
    b31 = kx * dx * c / fx
    b32 = xi * dx * c / fx
    b33 = -dx * Y / fy
    C1 = kx * (vz * st - vx * ct)
    C2 = ky * (vy * c - vx * s * st - vz * s * ct)
    return A1, A2, b11, b12, b13, b21, b22, b23, b31, b32, b33, C1, C2


@register_jitable
def sigma_entry(yi, dx, phi, fx, fy, W, dy):
    """Singularity measure sigma = (f_y cos phi - Y sin phi) / f_y, elementwise."""
    Y = yi + dx * fy * dy / (fx * W)
    return np.cos(phi) - Y * np.sin(phi) / fy


@register_jitable
def solve3(b11, b12, b13, b21, b22, b23, b31, b32, b33, r1, r2, r3):
    """Solve B u = r for one 3 x 3 system per element, by Cramer's rule.

    Returns ``(u1, u2, u3, det)``; the caller guards det = 0.
    """
    m11 = b22 * b33 - b23 * b32
    m12 = b21 * b33 - b23 * b31
    m13 = b21 * b32 - b22 * b31
    det = b11 * m11 - b12 * m12 + b13 * m13
    u1 = (r1 * m11 - b12 * (r2 * b33 - b23 * r3) + b13 * (r2 * b32 - b22 * r3)) / det
    u2 = (b11 * (r2 * b33 - b23 * r3) - r1 * m12 + b13 * (b21 * r3 - r2 * b31)) / det
    u3 = (b11 * (b22 * r3 - r2 * b32) - b12 * (b21 * r3 - r2 * b31) + r1 * m13) / det
    return u1, u2, u3, det


def _split(X, V=None):
    X = np.asarray(X, dtype=float)
    if X.shape[-1:] != (3,):
        raise InputError(f"X: expected shape (..., 3), got {X.shape}")
    out = [X[..., 0], X[..., 1], X[..., 2]]
    if V is not None:
        V = np.asarray(V, dtype=float)
        if V.shape[-1:] != (3,):
            raise InputError(f"V: expected shape (..., 3), got {V.shape}")
        out += [V[..., 0], V[..., 1], V[..., 2]]
    return out


def interaction(X, phi, theta, V, *, fx, fy, W, dy):
    """The matrices A, B and the vector C of the interaction model.

    Parameters
    ----------
    X : array_like, shape (..., 3)
        Image state (x_i, y_i, d_x), px.
    phi, theta : array_like, shape (...)
        Camera tilt and robot heading, rad.
    V : array_like, shape (..., 3)
        Target velocity in the world frame, cm/s.
    fx, fy : float or array_like
        Focal lengths, px; broadcastable to (...).
    W : float or array_like
        Target width, cm.
    dy : float or array_like
        Pivot to optical centre, cm.

    Returns
    -------
    A : ndarray, shape (..., 3, 3)
        diag(A1, A2, A1), 1/s.
    B : ndarray, shape (..., 3, 3)
        Input matrix.
    C : ndarray, shape (..., 3)
        Drift from the target's motion, px/s.
    """
    xi, yi, dx, vx, vy, vz = _split(X, V)
    e = interaction_entries(xi, yi, dx, phi, theta, vx, vy, vz, fx, fy, W, dy)
    e = np.broadcast_arrays(*e)
    A1, A2 = e[0], e[1]
    zero = np.zeros_like(A1)
    A = np.stack([A1, zero, zero, zero, A2, zero, zero, zero, A1], axis=-1)
    B = np.stack(e[2:11], axis=-1)
    C = np.stack([e[11], e[12], zero], axis=-1)
    shape = A1.shape
    return A.reshape((*shape, 3, 3)), B.reshape((*shape, 3, 3)), C


def det_interaction(X, phi, *, fx, fy, W, dy):
    """Closed-form det B = -(d_x^2 / (W f_y)) (f_y cos phi - Y sin phi)^2.

    Parameters as for :func:`interaction`; returns shape (...).
    """
    _xi, yi, dx = _split(X)
    s = sigma_entry(yi, dx, phi, fx, fy, W, dy)
    return -(dx * dx / (W * fy)) * (fy * s) ** 2


def sigma(X, phi, *, fx, fy, W, dy):
    """Singularity measure sigma = (f_y cos phi - Y sin phi) / f_y.

    The horizontal distance from the pivot to the target divided by Z_c; B is
    singular exactly where it vanishes (paper eq. (3)). Dimensionless.
    """
    _xi, yi, dx = _split(X)
    return sigma_entry(yi, dx, phi, fx, fy, W, dy)
