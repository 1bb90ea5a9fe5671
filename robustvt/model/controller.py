"""The feedback-linearising controller (2)/(10) of the paper.

    Xe = Xbar - X,   K = diag(alpha1 + A1^, alpha2 + A2^, alpha3 + A1^),
    u  = B^^-1 (K Xe - A^ Xbar - C^)

computed entirely with the controller's model (a hat: nominal parameters,
measured state, estimated tilt, heading and target velocity). A singularity
guard stops the robot (u = 0) while |sigma| is under ``sigma_min``.
"""

from __future__ import annotations

import numpy as np
from numba.extending import register_jitable

from robustvt.model.interaction import _split, interaction_entries, sigma_entry, solve3
from robustvt.model.parameters import XBAR, gains

__all__ = ["SIGMA_MIN", "control"]

#: Default singularity guard: |sigma| under this stops the robot.
SIGMA_MIN = 0.05


@register_jitable
def control_entries(xi, yi, dx, phi, theta, vx, vy, vz, a1, a2, a3, xb1, xb2, xb3, fx, fy, W, dy):
    """Controller (2) elementwise, without the guard.

    Returns
    -------
    tuple
        ``(v, w, w_t, sigma, gamma1, gamma2, gamma3)``: the command, the
        singularity measure and gamma = B^' Xe, which law (17) needs.
    """
    A1, A2, b11, b12, b13, b21, b22, b23, b31, b32, b33, C1, C2 = interaction_entries(
        xi, yi, dx, phi, theta, vx, vy, vz, fx, fy, W, dy
    )
    e1 = xb1 - xi
    e2 = xb2 - yi
    e3 = xb3 - dx
    r1 = (a1 + A1) * e1 - A1 * xb1 - C1
    r2 = (a2 + A2) * e2 - A2 * xb2 - C2
    r3 = (a3 + A1) * e3 - A1 * xb3
    v, w, wt, _ = solve3(b11, b12, b13, b21, b22, b23, b31, b32, b33, r1, r2, r3)
    sig = sigma_entry(yi, dx, phi, fx, fy, W, dy)
    g1 = b11 * e1 + b21 * e2 + b31 * e3
    g2 = b12 * e1 + b22 * e2 + b32 * e3
    g3 = b13 * e1 + b23 * e2 + b33 * e3
    return v, w, wt, sig, g1, g2, g3


def control(X, phi, theta, V, alpha, *, fx, fy, W, dy, Xbar=XBAR, sigma_min=SIGMA_MIN):
    """The command u = (v, w, w_t) of controller (2), batched.

    Parameters
    ----------
    X : array_like, shape (..., 3)
        Measured image state, px.
    phi, theta : array_like, shape (...)
        Estimated tilt and heading, rad.
    V : array_like, shape (..., 3)
        Estimated target velocity, cm/s.
    alpha : array_like, shape (..., 3)
        Gains, 1/s.
    fx, fy, W, dy : float or array_like
        The controller's (nominal) parameters, px, px, cm, cm.
    Xbar : array_like, shape (3,)
        Desired state, px. Default (0, 0, 35).
    sigma_min : float
        Singularity guard; default 0.05.

    Returns
    -------
    u : ndarray, shape (..., 3)
        (v, w, w_t) in cm/s, rad/s, rad/s; zero where the guard stops.
    stopped : ndarray of bool, shape (...)
        Where the guard stops the robot: |sigma| < sigma_min, d_x <= 0 (det B
        = 0 with d_x), or a command that is not finite.
    """
    xi, yi, dx, vx, vy, vz = _split(X, V)
    alpha = gains(alpha)  # finite and > 0, or a ValueError naming the gains
    Xbar = np.asarray(Xbar, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        v, w, wt, sig, *_ = control_entries(
            xi,
            yi,
            dx,
            phi,
            theta,
            vx,
            vy,
            vz,
            alpha[..., 0],
            alpha[..., 1],
            alpha[..., 2],
            Xbar[0],
            Xbar[1],
            Xbar[2],
            fx,
            fy,
            W,
            dy,
        )
    u = np.stack(np.broadcast_arrays(v, w, wt), axis=-1)
    # det B = -(d_x^2 / (W f_y)) (f_y sigma)^2 vanishes with sigma and with d_x: both stop
    # the robot, as does any command that is not a finite number (NaN fails every test)
    ok = (np.abs(sig) >= sigma_min) & (np.asarray(dx) > 0) & np.all(np.isfinite(u), axis=-1)
    stopped = ~ok
    return np.where(stopped[..., None], 0.0, u), stopped
