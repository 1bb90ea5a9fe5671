"""The 3-D truth plant (docs/model.md §1 and §7).

World frame y up, ground plane x-z. The robot's pivot sits at (x, 0, z) with
heading (sin theta, 0, cos theta); the optical centre is at pivot + dy * y_c.
Target positions are world points relative to the pivot's height. The robot
and the target move exactly over each sampling period (arcs under a held
command); the image is the projection of the target's centre and width.

Elementwise ``*_entries`` functions serve both the array functions here and
the compiled simulator.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numba.extending import register_jitable

from robustvt.errors import InputError

__all__ = [
    "Circle",
    "Static",
    "VelocityFunction",
    "advance",
    "camera_axes",
    "project",
    "unproject",
]

WIDTHS = {"ideal": 0, "cylinder": 1}


def camera_axes(theta, phi):
    """Camera axes x_c (image right), y_c (image up), z_c (optical axis).

    Returns
    -------
    ndarray, shape (..., 3, 3)
        Rows x_c, y_c, z_c in world coordinates.
    """
    theta, phi = np.broadcast_arrays(np.asarray(theta, float), np.asarray(phi, float))
    st, ct, s, c = np.sin(theta), np.cos(theta), np.sin(phi), np.cos(phi)
    zero = np.zeros_like(st)
    rows = [
        [-ct, zero, st],
        [-s * st, c, -s * ct],
        [c * st, s, c * ct],
    ]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


@register_jitable
def _camera_coordinates(ex, ey, ez, st, ct, s, c):
    """Camera coordinates (X_c, Y_c, Z_c) of a world offset from the optical centre."""
    Xc = -ex * ct + ez * st
    Yc = -ex * s * st + ey * c - ez * s * ct
    Zc = ex * c * st + ey * s + ez * c * ct
    return Xc, Yc, Zc


@register_jitable
def project_entries(px, py, pz, x, z, theta, phi, fx, fy, W, dy, width):
    """Image of the target, elementwise.

    Parameters
    ----------
    px, py, pz : target centre, world, cm (py above the pivot).
    x, z, theta, phi : robot pose and tilt, cm, cm, rad, rad.
    fx, fy, W, dy : true camera and target parameters.
    width : int
        0 for the ideal width f_x W / Z_c, 1 for a vertical cylinder of
        diameter W (distance between the silhouette generators' images at the
        centre's height).

    Returns
    -------
    tuple
        ``(x_i, y_i, d_x, Z_c)``; Z_c <= 0 means the target is behind the
        camera (and a cylinder around the camera gives Z_c = -1).
    """
    st, ct, s, c = np.sin(theta), np.cos(theta), np.sin(phi), np.cos(phi)
    # offset from the optical centre, pivot + dy * y_c
    ex = px - x + dy * s * st
    ey = py - dy * c
    ez = pz - z + dy * s * ct
    Xc, Yc, Zc = _camera_coordinates(ex, ey, ez, st, ct, s, c)
    xi = fx * Xc / Zc
    yi = fy * Yc / Zc
    if width == 0:
        return xi, yi, fx * W / Zc, Zc
    # silhouette generators: tangent points from the optical centre's
    # horizontal projection to the circle of radius W / 2 around the centre
    R = 0.5 * W
    L = np.sqrt(ex * ex + ez * ez)
    ux = -ex / L
    uz = -ez / L
    ca = R / L
    sa = np.sqrt(np.maximum(1.0 - ca * ca, 0.0))
    Xa, _, Za = _camera_coordinates(
        ex + R * (ca * ux - sa * uz), ey, ez + R * (ca * uz + sa * ux), st, ct, s, c
    )
    Xb, _, Zb = _camera_coordinates(
        ex + R * (ca * ux + sa * uz), ey, ez + R * (ca * uz - sa * ux), st, ct, s, c
    )
    dx = np.abs(fx * Xa / Za - fx * Xb / Zb)
    inside = L <= R
    return xi, yi, dx, Zc - inside * (Zc + 1.0)


@register_jitable
def advance_entries(x, z, theta, v, w, T):
    """Exact unicycle arc over T under a held (v, w), elementwise.

    Uses sin(wT/2) / (wT/2), so that w = 0 gives the straight line.
    """
    half = 0.5 * w * T
    chord = v * T * np.sinc(half / np.pi)
    return (
        x + chord * np.sin(theta + half),
        z + chord * np.cos(theta + half),
        theta + w * T,
    )


@register_jitable
def circle_entries(t, speed, turn_rate, heading):
    """Displacement (dx, dz) and velocity (vx, vz) of a target on a circle.

    The target starts with ``heading`` (rad; pi comes toward a tracker at the
    origin looking along +z) and turns at ``turn_rate`` (rad/s) with
    ``speed`` (cm/s). speed = 0 is a static target.
    """
    dx, dz, _ = advance_entries(0.0, 0.0, heading, speed, turn_rate, t)
    psi = heading + turn_rate * t
    return dx, dz, speed * np.sin(psi), speed * np.cos(psi)


def project(P, pose, phi, *, fx, fy, W, dy, width="ideal"):
    """Project a target into the robot's camera.

    Parameters
    ----------
    P : array_like, shape (..., 3)
        Target centre, world, cm.
    pose : array_like, shape (..., 3)
        Robot pose (x, z, theta), cm, cm, rad.
    phi : array_like, shape (...)
        Tilt, rad.
    fx, fy, W, dy : float or array_like
        True camera and target parameters.
    width : {'ideal', 'cylinder'}
        How the target's image width is formed.

    Returns
    -------
    X : ndarray, shape (..., 3)
        (x_i, y_i, d_x), px.
    Zc : ndarray, shape (...)
        Depth along the optical axis, cm.
    """
    if width not in WIDTHS:
        raise InputError(f"width: expected 'ideal' or 'cylinder', got {width!r}")
    P = np.asarray(P, dtype=float)
    pose = np.asarray(pose, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        xi, yi, dx, Zc = project_entries(
            P[..., 0],
            P[..., 1],
            P[..., 2],
            pose[..., 0],
            pose[..., 1],
            pose[..., 2],
            phi,
            fx,
            fy,
            W,
            dy,
            WIDTHS[width],
        )
    return np.stack(np.broadcast_arrays(xi, yi, dx), axis=-1), Zc


def unproject(X, pose, phi, *, fx, fy, W, dy):
    """The target centre that images at X (ideal width): the inverse of :func:`project`.

    Parameters as for :func:`project`; returns the world point, shape (..., 3), cm.
    """
    X = np.asarray(X, dtype=float)
    pose = np.asarray(pose, dtype=float)
    axes = camera_axes(pose[..., 2], phi)
    Zc = fx * W / X[..., 2]
    ray = (X[..., 0] / fx)[..., None] * axes[..., 0, :] + (X[..., 1] / fy)[..., None] * axes[
        ..., 1, :
    ]
    ground = np.stack([pose[..., 0], np.zeros_like(pose[..., 0]), pose[..., 1]], axis=-1)
    centre = ground + np.asarray(dy)[..., None] * axes[..., 1, :]
    return centre + Zc[..., None] * (ray + axes[..., 2, :])


def advance(pose, u, T):
    """Advance the pose (x, z, theta), shape (..., 3), over T under u = (v, w, ...)."""
    pose = np.asarray(pose, dtype=float)
    u = np.asarray(u, dtype=float)
    out = advance_entries(pose[..., 0], pose[..., 1], pose[..., 2], u[..., 0], u[..., 1], T)
    return np.stack(np.broadcast_arrays(*out), axis=-1)


# --- target motions -------------------------------------------------------


@dataclass(frozen=True)
class Static:
    """A target that does not move."""

    def circle(self):
        return 0.0, 0.0, 0.0

    def table(self, t):
        return None


@dataclass(frozen=True)
class Circle:
    """A target on a circle (the paper's Exp 2).

    Parameters
    ----------
    speed : float or array_like
        cm/s; per trial if an array of shape (N,). Paper: 10.5.
    turn_rate : float or array_like
        rad/s. Paper: 0.1.
    heading : float or array_like
        Initial heading, rad. Paper: pi (toward the tracker).
    """

    speed: float = 10.5
    turn_rate: float = 0.1
    heading: float = np.pi

    def circle(self):
        return self.speed, self.turn_rate, self.heading

    def table(self, t):
        return None


@dataclass(frozen=True)
class VelocityFunction:
    """A target moved by a user-supplied velocity V(t), the same for every trial.

    Parameters
    ----------
    velocity : callable
        ``velocity(t)`` with t of shape (n,) returns shape (n, 3), cm/s.
    dt : float
        Panel width of the Gauss-Legendre integration of the position, s.
    """

    velocity: Callable[[np.ndarray], np.ndarray]
    dt: float = 0.01

    def circle(self):
        return 0.0, 0.0, 0.0

    def table(self, t):
        """Displacement and velocity at times t, shape (n, 6)."""
        t = np.asarray(t, dtype=float)
        nodes, weights = np.polynomial.legendre.leggauss(5)
        n_full = np.floor(t / self.dt).astype(int)
        panels = np.arange(n_full.max() + 1)[:, None] * self.dt
        tq = panels + 0.5 * self.dt * (nodes + 1)
        vq = self._velocity(tq.ravel()).reshape((*tq.shape, 3))
        full = 0.5 * self.dt * np.einsum("q,pqk->pk", weights, vq)
        cum = np.concatenate([np.zeros((1, 3)), np.cumsum(full, axis=0)])
        # the partial panel from the last full panel to t
        t0 = n_full * self.dt
        h = t - t0
        tp = t0[:, None] + 0.5 * h[:, None] * (nodes + 1)
        vp = self._velocity(tp.ravel()).reshape((*tp.shape, 3))
        part = 0.5 * h[:, None] * np.einsum("q,nqk->nk", weights, vp)
        return np.concatenate([cum[n_full] + part, self._velocity(t)], axis=1)

    def _velocity(self, t):
        out = np.asarray(self.velocity(t), dtype=float)
        if out.shape != (*t.shape, 3):
            raise InputError(
                f"velocity: expected shape {(*t.shape, 3)} for t of shape {t.shape}, "
                f"got {out.shape}"
            )
        return out
