"""The same discrete closed loop as a python-control system: an independent reference.

One trial, written step by step with the public array functions and plain
vector geometry (camera axes as a rotation, ``numpy.linalg.solve`` for the
controller, ``numpy`` quantizers), as a ``control.NonlinearIOSystem`` in
discrete time. It checks the compiled simulator and is the baseline of
``benchmarks/closed_loop.py``; it is far too slow for real work.
"""

from __future__ import annotations

from dataclasses import dataclass

import control as ct
import numpy as np

from robustvt.model.interaction import interaction
from robustvt.model.parameters import TABLE_I, XBAR, Nominal, Quantizer, gains
from robustvt.model.plant import camera_axes

__all__ = ["closed_loop_system", "run_reference"]


def _image(P, x, z, theta, phi, fx, fy, W, dy):
    R = camera_axes(theta, phi)
    optical_centre = np.array([x, 0.0, z]) + dy * R[1]
    Xc, Yc, Zc = R @ (P - optical_centre)
    return np.array([fx * Xc / Zc, fy * Yc / Zc, fx * W / Zc]), Zc


def _quantize(x, step, mode):
    rounder = {"truncate": np.trunc, "round": np.round, "floor": np.floor}[mode]
    return step * rounder(x / step)


def closed_loop_system(
    alpha="paper_small",
    *,
    target_start=(15.0, 10.0, 130.0),
    nominal: Nominal = TABLE_I,
    quantizer: Quantizer | None = None,
    sigma_min: float = 0.05,
    Xbar=XBAR,
    latency: int = 0,
    deadband=(0.0, 0.0),
) -> ct.NonlinearIOSystem:
    """Controller, quantizer and truth plant of one trial with a static target.

    States (x, z, theta, phi), then the delay line: the measurements of the
    last ``latency`` steps, oldest first (NaN before the first frame); no
    inputs; outputs the image error Xbar - X (px). The controller acts on the
    oldest measurement of the line (none yet: the robot stands); each wheel
    speed and the tilt rate under ``deadband`` (cm/s, rad/s) in magnitude
    is applied as 0. The true parameters are the nominal ones (ideal width).
    """
    ref = _Reference(
        gains(alpha),
        np.asarray(Xbar, dtype=float),
        nominal,
        quantizer,
        sigma_min,
        np.array([deadband[0], deadband[0], deadband[1]], dtype=float),
    )
    P = np.asarray(target_start, dtype=float)
    fx, fy, W, dy, T = nominal.fx, nominal.fy, nominal.W, nominal.dy, nominal.T

    def update(t, state, u, params):
        x, z, theta, phi = state[:4]
        X, _ = _image(P, x, z, theta, phi, fx, fy, W, dy)
        line = np.concatenate([state[4:], X])  # this frame joins the delay line
        v, w, wt = ref.command(line[:3], phi, theta)
        return np.concatenate([_advance(x, z, theta, phi, v, w, wt, T), line[3:]])

    def output(t, state, u, params):
        return ref.Xbar - _image(P, *state[:4], fx, fy, W, dy)[0]

    return ct.NonlinearIOSystem(
        update,
        output,
        states=4 + 3 * latency,
        inputs=0,
        outputs=3,
        dt=T,
        name="robustvt_reference",
    )


def _advance(x, z, theta, phi, v, w, wt, T):
    """The pose after a period T under (v, w, w_t) held: an arc (a line where w = 0)."""
    if w == 0.0:
        return [x + v * T * np.sin(theta), z + v * T * np.cos(theta), theta, phi + wt * T]
    return [
        x + v / w * (np.cos(theta) - np.cos(theta + w * T)),
        z + v / w * (np.sin(theta + w * T) - np.sin(theta)),
        theta + w * T,
        phi + wt * T,
    ]


@dataclass(frozen=True)
class _Reference:
    """The reference loop's controller: gains, set point, model, quantizer, guard, deadband."""

    alpha: np.ndarray
    Xbar: np.ndarray
    nominal: Nominal
    quantizer: Quantizer | None
    sigma_min: float
    dead: np.ndarray  # left wheel, right wheel, tilt

    def motors(self, q):
        """Wheel speeds and tilt rate (left, right, tilt) through the deadband, as (v, w, w_t)."""
        q = np.where(np.abs(q) < self.dead, 0.0, q)
        return np.array([(q[0] + q[1]) / 2, (q[1] - q[0]) / self.nominal.D, q[2]])

    def command(self, X, phi, theta):
        """The applied (v, w, w_t) on the measurement X: controller (2), guard, quantizer."""
        if np.isnan(X).any():  # no frame has arrived yet
            return np.zeros(3)
        nom, quantizer, D = self.nominal, self.quantizer, self.nominal.D
        fx, fy, W, dy = nom.fx, nom.fy, nom.W, nom.dy
        Xe = self.Xbar - X
        _, B, _ = interaction(X, phi, theta, np.zeros(3), fx=fx, fy=fy, W=W, dy=dy)
        # sigma: horizontal distance ahead of the pivot over Z_c
        Y = X[1] + X[2] * fy * dy / (fx * W)
        if abs(np.cos(phi) - Y * np.sin(phi) / fy) < self.sigma_min:
            return np.zeros(3)
        u = np.linalg.solve(B, self.alpha * Xe)  # static target: A = 0, C = 0
        v, w, wt = u
        ideal = np.array([v - D * w / 2, v + D * w / 2, wt])
        if quantizer is None:
            return self.motors(ideal) if self.dead.any() else u
        steps = np.array([quantizer.wheel_step, quantizer.wheel_step, quantizer.tilt_step])
        q = _quantize(ideal, steps, quantizer.mode)
        if quantizer.law:
            g = B.T @ Xe
            gamma = np.array([g[0] / 2 - g[1] / D, g[0] / 2 + g[1] / D, g[2]])
            q = q + steps * np.sign(gamma) * (gamma * (q - ideal) < 0)
        return self.motors(q)


def run_reference(n_steps: int, pose0=(0.0, 0.0, 0.0, 0.0), **kwargs):
    """Run :func:`closed_loop_system` for ``n_steps`` periods.

    Returns
    -------
    t : ndarray, shape (n_steps + 1,)
    error : ndarray, shape (n_steps + 1, 3), px
    states : ndarray, shape (n_steps + 1, 4 + 3 latency)
        The pose, then the delay line (oldest measurement first, px).
    """
    system = closed_loop_system(**kwargs)
    t = np.arange(n_steps + 1) * system.dt
    line = np.full(system.nstates - 4, np.nan)  # no frame in the delay line yet
    X0 = np.concatenate([np.asarray(pose0, float), line])
    response = ct.input_output_response(system, t, X0=X0)
    return response.time, response.outputs.T, response.states.T
