"""Batched closed-loop simulation against the 3-D truth plant.

N trials share one time grid t_k = k T (k = 0..n_steps); each has its own
true parameters, gains, initial pose, target start and motion. At every
step the plant's image is measured (with the width model, width-measurement
error, optional noise and pixel rounding), controller (2) computes u from
the controller's model, the command is quantized (with or without law
(17)) and held over the period while robot and target move exactly.

The robot as it is (docs/model.md §11): the controller sees the frame of
``latency`` steps ago (a delay line inside the compiled loop), a frame may
be lost (``dropout``; the controller then holds its last measurement or its
last command), and a motor ignores commands under its ``deadband``.

The loop is compiled with numba and runs trials in parallel; a trial's
result does not depend on which other trials share the call.
"""

from __future__ import annotations

import math
import types
from dataclasses import dataclass, field, fields
from typing import NamedTuple

import numba
import numpy as np
from numba.extending import register_jitable

from robustvt import checks
from robustvt.errors import InputError
from robustvt.model.controller import SIGMA_MIN, control_entries
from robustvt.model.parameters import TABLE_I, XBAR, Nominal, Quantizer, gains
from robustvt.model.plant import WIDTHS, Static, advance_entries, circle_entries, project_entries
from robustvt.model.quantities import (
    D_,
    DY,
    FX,
    FY,
    HEADING_BIAS,
    TILT_BIAS,
    VELOCITY_ABS,
    VELOCITY_REL,
    W_,
    WIDTH_ABS,
    WIDTH_REL,
    TrueParameters,
)
from robustvt.model.quantization import MODES, robust_quantize_entries

__all__ = ["Outcomes", "SimulationResult", "TrueParameters", "simulate"]


@dataclass
class Outcomes:
    """Per-trial outcomes of a simulation, each with the trial as leading axis.

    Attributes
    ----------
    final_error : (N, 3) image error Xbar - X at the end, px (NaN if lost).
    band : (N, 3) max |error| per channel over the last ``band_fraction``, px.
    converged : (N,) every channel within ``tol`` from ``t_converge`` on.
    t_converge : (N,) s; NaN where not converged.
    lost : (N,) target left the image or went behind the camera.
    t_lost : (N,) s; NaN where not lost.
    singular_stops : (N,) steps on which the guard stopped the robot.
    peak_command : (N, 3) max |applied (v, w, w_t)|.
    reach : (N, 2) farthest the true image of the target got from the image centre
        along x and y over the run (until lost), px: the margin to losing it is
        ``image / 2 - reach`` (None where an Outcomes is made by hand).
    dropped_frames : (N,) frames lost to dropout among those the controller was due to see
        (None where an Outcomes is made by hand).
    """

    final_error: np.ndarray
    band: np.ndarray
    converged: np.ndarray
    t_converge: np.ndarray
    lost: np.ndarray
    t_lost: np.ndarray
    singular_stops: np.ndarray
    peak_command: np.ndarray
    dropped_frames: np.ndarray | None = None  # last, with a default: positional callers
    reach: np.ndarray | None = None

    def as_columns(self) -> dict:
        """Flat columns (``final_error_x`` ...) for tables."""
        out = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if value is None:
                continue
            if value.ndim == 2:
                names: tuple[str, ...] = (
                    ("v", "w", "wt") if f.name == "peak_command" else ("x", "y", "d")
                )
                names = names[: value.shape[1]]
                out.update({f"{f.name}_{s}": value[:, j] for j, s in enumerate(names)})
            else:
                out[f.name] = value
        return out


@dataclass
class SimulationResult:
    """Time series (optionally decimated) and outcomes of a batched simulation.

    Attributes
    ----------
    t : (K,) recorded times, s.
    error : (N, K, 3) image error Xbar - X (true image, before noise), px.
    measured : (N, K, 3) the controller's measurement X, px.
    pose : (N, K, 4) robot (x, z, theta) and tilt phi.
    target : (N, K, 3) target centre, world, cm.
    command : (N, K, 3) ideal (v, w, w_t) of controller (2).
    applied : (N, K, 3) applied (v, w, w_t) after quantization; NaN at the end.
    outcomes : Outcomes
    controller_input : (N, K, 3) the measurement controller (2) used at that step (the
        frame of ``latency`` steps ago, or the one held over a lost frame), px; NaN
        while no frame has arrived.
    """

    t: np.ndarray
    error: np.ndarray
    measured: np.ndarray
    pose: np.ndarray
    target: np.ndarray
    command: np.ndarray
    applied: np.ndarray
    outcomes: Outcomes = field(repr=False)
    controller_input: np.ndarray | None = None  # last, with a default: positional callers


@register_jitable
def _peak(peak, value):
    """max(peak, value) in which a NaN, once seen, stays: max() would drop it."""
    if np.isnan(peak) or value <= peak:
        return peak
    return value


@register_jitable
def _same(a, b):
    """a and b are the same number, the sign of a zero included (sin(-0.0) is -0.0)."""
    return a == b and math.copysign(1.0, a) == math.copysign(1.0, b)


@register_jitable
def _dead(command, width):
    """A motor's deadband: a command under ``width`` in magnitude is applied as 0."""
    return 0.0 if abs(command) < width else command


class _Settings(NamedTuple):
    """The loop's scalars, one typed object (numba reads a NamedTuple as a struct)."""

    n_steps: int
    T: float  # sampling period, s
    k_band: int  # first step of the steady-state band
    decimate: int
    half_w: float  # half the image, px
    half_h: float
    wheel_step: float
    tilt_step: float
    wheel_max: float
    tilt_lo: float
    tilt_hi: float
    sigma_min: float
    tol_x: float  # px
    tol_y: float
    tol_d: float
    deadband_left: float  # cm/s
    deadband_right: float
    deadband_tilt: float  # rad/s
    has_deadband: bool
    quantize: bool
    mode: int  # MODES
    law: int
    width: int  # WIDTHS
    rounding: int
    hold_command: bool  # on a lost frame reapply the last command
    fx: float  # the controller's model
    fy: float
    W: float
    dy: float
    D: float
    xbar_x: float  # px
    xbar_y: float
    xbar_d: float


class _World(NamedTuple):
    """The trials' inputs, trial first; ``frames`` is each trial's delay line (scratch)."""

    pose0: np.ndarray  # (N, 4)
    target0: np.ndarray  # (N, 3)
    circle: np.ndarray  # (N, 3)
    table: np.ndarray  # (n_steps + 1, 6)
    truth: np.ndarray  # (N, parameters)
    alpha: np.ndarray  # (N, 3)
    noise: np.ndarray  # (N, n_steps + 1, 3) or (N, 0, 3)
    delay: np.ndarray  # (N,) latency, steps
    dropped: np.ndarray  # (N, n_steps + 1) or (N, 0): frame lost
    frames: np.ndarray  # (N, max delay + 1, 3)


class _Records(NamedTuple):
    """The recorded series, (N, K, width); K is 0 for those not recorded."""

    error: np.ndarray
    measured: np.ndarray
    pose: np.ndarray
    target: np.ndarray
    controller_input: np.ndarray
    command: np.ndarray
    applied: np.ndarray


class _Tallies(NamedTuple):
    """The per-trial outcomes the loop writes."""

    final_error: np.ndarray  # (N, 3)
    band: np.ndarray  # (N, 3)
    last_out: np.ndarray  # (N,) last step out of tolerance
    lost_step: np.ndarray  # (N,)
    singular: np.ndarray  # (N,)
    peak: np.ndarray  # (N, 3)
    n_dropped: np.ndarray  # (N,)
    reach: np.ndarray  # (N, 2)


# The loop's seams, inlined into it (numba IR): the kernel compiles to the one loop it was.
# A step's helpers take and return numbers alone, and the arrays are bound once a trial:
# an array handed on at every step costs its reference counts (the loop ran a third slower).
def _inline(fn):
    """Inline ``fn`` into its callers (numba IR).

    A fresh ``register_jitable(inline="always")`` for each function: numba's
    wrapper pops "inline" from its keywords on first use, so one decorator
    shared by all inlined the first function alone (the others stayed calls).
    """
    return register_jitable(inline="always")(fn)


def _inlined_copy(fn):
    """A copy of the model's entry function ``fn`` that the loop inlines (numba IR).

    The model's own stays an ordinary call for every other kernel. Inlined, the
    projection's and the controller's sines and cosines of the same angles are
    computed once (LLVM did not inline these two: the loop ran 10-20 % slower).
    """
    copy = types.FunctionType(
        fn.__code__, fn.__globals__, fn.__name__, fn.__defaults__, fn.__closure__
    )
    copy.__doc__, copy.__qualname__ = fn.__doc__, f"{fn.__qualname__} (inlined copy)"
    return _inline(copy)


_project = _inlined_copy(project_entries)
_control_entries = _inlined_copy(control_entries)


@_inline
def _constants(world, i):
    """Trial i's constants: the target's path (circle, start), the true plant's
    (fx, fy, W, dy, D), the controller's estimate errors and gains, its latency."""
    circle, start, truth, alpha = world.circle, world.target0, world.truth, world.alpha
    path = (circle[i, 0], circle[i, 1], circle[i, 2], start[i, 0], start[i, 1], start[i, 2])
    plant = (truth[i, FX], truth[i, FY], truth[i, W_], truth[i, DY], truth[i, D_])
    estimate = (
        truth[i, TILT_BIAS],
        truth[i, HEADING_BIAS],
        truth[i, VELOCITY_REL],
        truth[i, VELOCITY_REL + 1],
        truth[i, VELOCITY_REL + 2],
        truth[i, VELOCITY_ABS],
        truth[i, VELOCITY_ABS + 1],
        truth[i, VELOCITY_ABS + 2],
        truth[i, WIDTH_REL],
        truth[i, WIDTH_ABS],
        alpha[i, 0],
        alpha[i, 1],
        alpha[i, 2],
    )
    return path, plant, estimate, world.delay[i]


@_inline
def _target_at(t, path, row):
    """The target's centre and velocity at time t (``row``: the motion table's), cm, cm/s."""
    dxc, dzc, vxc, vzc = 0.0, 0.0, 0.0, 0.0
    if path[0] != 0.0:  # moving on a circle
        dxc, dzc, vxc, vzc = circle_entries(t, path[0], path[1], path[2])
    px = path[3] + dxc + row[0]
    py = path[4] + row[1]
    pz = path[5] + dzc + row[2]
    return px, py, pz, vxc + row[3], row[4], vzc + row[5]


@_inline
def _score(cfg, k, xi, yi, dx, tally):
    """The image error at step k, and the tally (reach x, y; band x, y, d; last step out
    of tolerance) with it."""
    reach_x, reach_y, b1, b2, b3, last_out = tally
    reach_x, reach_y = max(reach_x, abs(xi)), max(reach_y, abs(yi))
    e1, e2, e3 = cfg.xbar_x - xi, cfg.xbar_y - yi, cfg.xbar_d - dx
    if abs(e1) > cfg.tol_x or abs(e2) > cfg.tol_y or abs(e3) > cfg.tol_d:
        last_out = k
    if k >= cfg.k_band:
        b1 = max(b1, abs(e1))
        b2 = max(b2, abs(e2))
        b3 = max(b3, abs(e3))
    return (e1, e2, e3), (reach_x, reach_y, b1, b2, b3, last_out)


@_inline
def _measure(cfg, estimate, xi, yi, dx, has_noise, draw):
    """What the controller measures and estimates: width error, noise, rounding."""
    mx, my, md = xi, yi, dx * (1.0 + estimate[8]) + estimate[9]
    if has_noise:
        mx += draw[0]
        my += draw[1]
        md += draw[2]
    if cfg.rounding:
        mx, my, md = np.round(mx), np.round(my), np.round(md)
    return mx, my, md


@_inline
def _delay_line(frames, dropped, i, k, d, m, seen, c):
    """Through trial i's delay line: (fresh, seen, c, lost) at step k.

    The frame of step k - d reaches the controller; a lost frame leaves the
    last one that arrived (or none).
    """
    slot = k % (d + 1)
    frames[i, slot, 0], frames[i, slot, 1], frames[i, slot, 2] = m[0], m[1], m[2]
    fresh = k >= d
    lost = 0
    if fresh and dropped.shape[1] > 0 and dropped[i, k - d]:
        fresh = False
        lost = 1
    if fresh:
        slot = (k - d) % (d + 1)
        c = (frames[i, slot, 0], frames[i, slot, 1], frames[i, slot, 2])
        seen = True
    return fresh, seen, c, lost


@_inline
def _record_state(rec, i, r, m, seen, c, pose, p):
    """Record step r's measurement, controller input, pose and target."""
    rec.measured[i, r, 0], rec.measured[i, r, 1], rec.measured[i, r, 2] = m[0], m[1], m[2]
    if seen:
        rec_input = rec.controller_input
        rec_input[i, r, 0], rec_input[i, r, 1], rec_input[i, r, 2] = c[0], c[1], c[2]
    rec.pose[i, r, 0], rec.pose[i, r, 1] = pose[0], pose[1]
    rec.pose[i, r, 2], rec.pose[i, r, 3] = pose[2], pose[3]
    rec.target[i, r, 0], rec.target[i, r, 1], rec.target[i, r, 2] = p[0], p[1], p[2]


@_inline
def _record_command(rec, i, r, u, applied):
    """Record step r's ideal and applied commands."""
    rec.command[i, r, 0], rec.command[i, r, 1], rec.command[i, r, 2] = u[0], u[1], u[2]
    a = applied
    rec.applied[i, r, 0], rec.applied[i, r, 1], rec.applied[i, r, 2] = a[0], a[1], a[2]


@_inline
def _law(cfg, e, c, phi, th, vel):
    """Controller (2) on the input c at the controller's angles phi, th and the estimates."""
    return _control_entries(
        c[0],
        c[1],
        c[2],
        phi,
        th,
        vel[0] * (1.0 + e[2]) + e[5],
        vel[1] * (1.0 + e[3]) + e[6],
        vel[2] * (1.0 + e[4]) + e[7],
        e[10],
        e[11],
        e[12],
        cfg.xbar_x,
        cfg.xbar_y,
        cfg.xbar_d,
        cfg.fx,
        cfg.fy,
        cfg.W,
        cfg.dy,
    )


@_inline
def _control(cfg, estimate, c, phi, th, vel):
    """Controller (2) on the input c with the estimates, and the guard: (v, w, wt, g, stop)."""
    e = estimate
    phi_c, th_c = phi + e[0], th + e[1]  # the controller's estimates
    if _same(phi_c, phi) and _same(th_c, th):
        # no tilt or heading error: a call on the projection's own angles (the same
        # numbers), so that their sines and cosines are computed once a step
        v, w, wt, sig, g1, g2, g3 = _law(cfg, e, c, phi, th, vel)
    else:
        v, w, wt, sig, g1, g2, g3 = _law(cfg, e, c, phi_c, th_c, vel)
    # the guard: |sigma| small, or det B = -(d_x^2/(W f_y)) (f_y sigma)^2 gone with
    # d_x (a target infinitely far), or a command that is not a number
    finite = np.isfinite(v) and np.isfinite(w) and np.isfinite(wt)
    if not (abs(sig) >= cfg.sigma_min and c[2] > 0.0 and finite):
        return 0.0, 0.0, 0.0, (g1, g2, g3), 1
    return v, w, wt, (g1, g2, g3), 0


@_inline
def _apply(cfg, v, w, wt, g, D):
    """The applied (v, w, w_t): quantizer and law (17), wheel limit, deadband."""
    Dn, db_l, db_r, db_t = cfg.D, cfg.deadband_left, cfg.deadband_right, cfg.deadband_tilt
    if cfg.quantize:
        ql, qr, qt = robust_quantize_entries(
            v, w, wt, g[0], g[1], g[2], Dn, cfg.wheel_step, cfg.tilt_step, cfg.mode, cfg.law
        )
        ql = min(max(ql, -cfg.wheel_max), cfg.wheel_max)
        qr = min(max(qr, -cfg.wheel_max), cfg.wheel_max)
        if cfg.has_deadband:  # after the quantizer and law (17): the motors' own
            ql, qr, qt = _dead(ql, db_l), _dead(qr, db_r), _dead(qt, db_t)
        return 0.5 * (ql + qr), (qr - ql) / D, qt
    if cfg.has_deadband:
        vl, vr = _dead(v - 0.5 * w * Dn, db_l), _dead(v + 0.5 * w * Dn, db_r)
        return 0.5 * (vl + vr), (vr - vl) / D, _dead(wt, db_t)
    # ideal wheel speeds v -+ w D^/2 from the controller's wheel base: the
    # robot turns at (v_r - v_l) / D = w D^ / D with its true one
    # (docs/model.md §4)
    va, wa, wta = v, w * Dn / D, wt
    return va, wa, wta


@_inline
def _peaks(peaks, a):
    """The peaks of |applied (v, w, w_t)| with this step's."""
    return _peak(peaks[0], abs(a[0])), _peak(peaks[1], abs(a[1])), _peak(peaks[2], abs(a[2]))


@_inline
def _write_tally(out, i, tally, peaks, counts):
    """Trial i's tallies into the outcomes (counts: lost step, guard stops, dropped)."""
    out.reach[i, 0], out.reach[i, 1] = tally[0], tally[1]
    out.band[i, 0], out.band[i, 1], out.band[i, 2] = tally[2], tally[3], tally[4]
    out.last_out[i] = tally[5]
    out.peak[i, 0], out.peak[i, 1], out.peak[i, 2] = peaks[0], peaks[1], peaks[2]
    out.lost_step[i], out.singular[i], out.n_dropped[i] = counts[0], counts[1], counts[2]


@_inline
def _after_loss(cfg, world, rec, out, i, pose):
    """A lost trial's final error, and its records after the loss: the robot stands,
    nothing is seen."""
    decimate, n_rec, n_steps = cfg.decimate, rec.error.shape[1], cfg.n_steps
    full = rec.pose.shape[1] == n_rec
    for j in range(3):
        out.final_error[i, j] = np.nan
    for r in range((out.lost_step[i] + decimate - 1) // decimate, n_rec):
        for j in range(3):
            rec.error[i, r, j] = np.nan
        if not full:
            continue
        for j in range(3):
            rec.measured[i, r, j] = np.nan
            if r * decimate < n_steps:
                rec.command[i, r, j] = 0.0
                rec.applied[i, r, j] = 0.0
        rec.pose[i, r, 0], rec.pose[i, r, 1] = pose[0], pose[1]
        rec.pose[i, r, 2], rec.pose[i, r, 3] = pose[2], pose[3]
        # the target keeps moving, unseen
        tr, kr, circle, table = r * decimate * cfg.T, r * decimate, world.circle, world.table
        dxc, dzc, _, _ = circle_entries(tr, circle[i, 0], circle[i, 1], circle[i, 2])
        rec.target[i, r, 0] = world.target0[i, 0] + dxc + table[kr, 0]
        rec.target[i, r, 1] = world.target0[i, 1] + table[kr, 1]
        rec.target[i, r, 2] = world.target0[i, 2] + dzc + table[kr, 2]


@numba.njit(error_model="numpy")  # compiled on its own, not inlined: it measured faster
def _trial(cfg, world, rec, out, i):
    """Trial i, step by step until the end or the loss of the target."""
    table, noise, frames, dropped, rec_error = (
        world.table, world.noise, world.frames, world.dropped, rec.error
    )  # fmt: skip
    path, (fx, fy, W, dy, D), estimate, d = _constants(world, i)
    x, z, th, phi = world.pose0[i, 0], world.pose0[i, 1], world.pose0[i, 2], world.pose0[i, 3]
    T, n_steps, decimate, n_rec = cfg.T, cfg.n_steps, cfg.decimate, rec_error.shape[1]
    full = rec.pose.shape[1] == n_rec  # every series, or the errors alone
    has_noise = noise.shape[1] > 0
    direct = d == 0 and dropped.shape[1] == 0  # the paper's loop: no delay line, no loss
    seen = False  # has a frame reached the controller yet
    c, draw = (
        (0.0, 0.0, 0.0),
        (0.0, 0.0, 0.0),
    )  # the measurement it uses (the last one that arrived)
    v, w, wt, va, wa, wta = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0  # last commands
    tally, peaks = (0.0, 0.0, 0.0, 0.0, 0.0, -1), (0.0, 0.0, 0.0)
    lost_step, singular, n_dropped = -1, 0, 0
    for k in range(n_steps + 1):
        row = (table[k, 0], table[k, 1], table[k, 2], table[k, 3], table[k, 4], table[k, 5])
        px, py, pz, vx, vy, vz = _target_at(k * T, path, row)
        xi, yi, dx, Zc = _project(px, py, pz, x, z, th, phi, fx, fy, W, dy, cfg.width)
        if not (Zc > 0.0 and abs(xi) <= cfg.half_w and abs(yi) <= cfg.half_h):
            lost_step = k
            break
        (e1, e2, e3), tally = _score(cfg, k, xi, yi, dx, tally)
        if has_noise:
            draw = (noise[i, k, 0], noise[i, k, 1], noise[i, k, 2])
        m = _measure(cfg, estimate, xi, yi, dx, has_noise, draw)
        fresh = True
        if direct:
            seen, c = True, m
        else:
            fresh, seen, c, lost = _delay_line(frames, dropped, i, k, d, m, seen, c)
            n_dropped += lost
        record = k % decimate == 0 and k // decimate < n_rec
        r = k // decimate
        if record:
            rec_error[i, r, 0], rec_error[i, r, 1], rec_error[i, r, 2] = e1, e2, e3
        if record and full:
            _record_state(rec, i, r, m, seen, c, (x, z, th, phi), (px, py, pz))
        if k == n_steps:
            out.final_error[i, 0], out.final_error[i, 1], out.final_error[i, 2] = e1, e2, e3
            break
        if not seen:  # no frame yet: the robot stands
            v, w, wt, va, wa, wta = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        elif fresh or not cfg.hold_command:  # a frame arrived, or hold the last measurement
            v, w, wt, g, stop = _control(cfg, estimate, c, phi, th, (vx, vy, vz))
            singular += stop
            va, wa, wta = _apply(cfg, v, w, wt, g, D)
        if record and full:
            _record_command(rec, i, r, (v, w, wt), (va, wa, wta))
        peaks = _peaks(peaks, (va, wa, wta))
        x, z, th = advance_entries(x, z, th, va, wa, T)
        phi = min(max(phi + wta * T, cfg.tilt_lo), cfg.tilt_hi)
    _write_tally(out, i, tally, peaks, (lost_step, singular, n_dropped))
    if lost_step >= 0:
        _after_loss(cfg, world, rec, out, i, (x, z, th, phi))


@numba.njit(parallel=True, cache=True, error_model="numpy")
def _closed_loop(cfg, world, rec, out):
    """Run every trial (in parallel): settings, inputs, records, tallies (module NamedTuples)."""
    for i in numba.prange(world.pose0.shape[0]):
        _trial(cfg, world, rec, out, i)


def _checked(args: dict) -> dict:
    """simulate's arguments checked by name (robustvt.checks), before any array is made.

    Returns the scalars (n_steps, decimate, band_fraction, sigma_min) and the
    arrays (alpha, target_start, pose0, Xbar, tol, noise) in the forms the
    loop reads; every refusal an InputError naming the argument.
    """
    checks.instance(args["truth"], "truth", TrueParameters)
    checks.instance(args["nominal"], "nominal", Nominal)
    if args["quantizer"] is not None:
        checks.instance(args["quantizer"], "quantizer", Quantizer, "Quantizer or None")
    for name in ("circle", "table"):
        if not callable(getattr(args["motion"], name, None)):
            raise InputError("motion: expected Static, Circle or a VelocityFunction")
    record = args["record"]
    if not (isinstance(record, bool | np.bool_) or (isinstance(record, str) and record == "error")):
        raise InputError(f"record: expected True, False or 'error', got {record!r}")
    if args["n_trials"] is not None:
        checks.count(args["n_trials"], "n_trials")
    scalars = (
        checks.count(args["n_steps"], "n_steps", high=MAX_STEPS),
        checks.count(args["decimate"], "decimate"),
        checks.finite(args["band_fraction"], "band_fraction", low=0, high=1, open_low=True),
        # as a study's simulation.sigma_min: a NaN stops the robot at every step, a
        # negative value disables the guard; neither is a guard
        checks.finite(args["sigma_min"], "sigma_min", low=0, high=1, open_high=True),
    )
    alpha = args["alpha"]
    alpha = gains(alpha) if isinstance(alpha, str) else checks.gains(alpha, shape=(-1, 3))
    pose0 = args["pose0"]

    def triple(name):  # one value for every channel, or one a channel
        value = checks.array(args[name], name)
        try:
            return np.broadcast_to(value, (3,))
        except ValueError:
            raise InputError(
                f"{name}: expected one value or three, got shape {value.shape}"
            ) from None

    arrays = (
        alpha,
        checks.array(args["target_start"], "target_start"),
        None if pose0 is None else checks.array(pose0, "pose0"),
        # the loop indexes three entries of Xbar: two would read past the array
        np.ascontiguousarray(checks.array(args["Xbar"], "Xbar", shape=(3,))),
        triple("tol"),
        triple("noise"),
    )
    half_w, half_h = 0.5 * np.asarray(args["nominal"].image, dtype=float)
    x, y, d = arrays[3]
    if not (abs(x) <= half_w and abs(y) <= half_h and 0 < d <= MAX_PIXELS):
        raise InputError(
            f"Xbar: the desired (x_i, y_i, d_x) must lie in the image (|x_i| <= {half_w:g}, "
            f"|y_i| <= {half_h:g} px) with 0 < d_x <= {MAX_PIXELS:g} px, got {arrays[3].tolist()}"
        )
    return {"scalars": scalars, "arrays": arrays}


#: Most sampling periods of one run (a study's simulation.duration / T limit).
MAX_STEPS = 100_000_000
#: Largest pixel count a set point may have (a study's magnitude limit).
MAX_PIXELS = 1e6


def _bytes_per_trial(n_steps: int, n_rec: int, noise, dropout) -> float:
    """Bytes a trial of simulate holds: its recorded series (at most 22 numbers a record),
    its noise draws and lost frames, and its outcomes (measured with margin)."""
    full = 8 * 22 * n_rec
    draws = 8 * 3 * (n_steps + 1) if np.any(np.asarray(noise) > 0) else 0
    lost = (n_steps + 1) if isinstance(dropout, int | float) and dropout > 0 else 0
    return full + draws + lost + 1024


def simulate(
    truth: TrueParameters | None = None,
    *,
    alpha="paper_small",
    n_steps: int = 1000,
    target_start=(15.0, 10.0, 130.0),
    motion=None,
    pose0=None,
    nominal: Nominal = TABLE_I,
    quantizer: Quantizer | None = None,
    width: str = "ideal",
    rounding: bool = False,
    noise=0.0,
    seeds=None,
    sigma_min: float = SIGMA_MIN,
    tol=1.0,
    band_fraction: float = 0.25,
    decimate: int = 1,
    record: bool | str = True,
    Xbar=XBAR,
    n_trials: int | None = None,
    latency=0,
    dropout: float = 0.0,
    hold: str = "measurement",
    deadband=(0.0, 0.0),
) -> SimulationResult:
    """Simulate N closed-loop trials against the truth plant.

    Parameters
    ----------
    truth : TrueParameters, optional
        True parameters per trial; default: the nominal model is exact.
    alpha : str or array_like, shape (3,) or (N, 3)
        Gains, 1/s, or a named set. Default 'paper_small'.
    n_steps : int
        Number of sampling periods; the run lasts n_steps * nominal.T s.
    target_start : array_like, shape (3,) or (N, 3)
        Target centre at t = 0, world, cm. Default (15, 10, 130) (Exp 1).
    motion : Static, Circle or VelocityFunction, optional
        The target's motion; default static.
    pose0 : array_like, shape (4,) or (N, 4), optional
        Initial (x, z, theta, phi); default zeros (Table I).
    nominal : Nominal
        The controller's model and T, image size. Default Table I.
    quantizer : Quantizer or None
        Quantization (and law (17)) of the commands; None applies the ideal
        commands (the unquantized theory).
    width : {'ideal', 'cylinder'}
        Target width model of the plant's image.
    rounding : bool
        Round measured pixels to integers.
    noise : float or array_like, shape (3,)
        Standard deviation of Gaussian measurement noise per channel, px.
    seeds : sequence of numpy.random.SeedSequence, optional
        One per trial; required when noise > 0.
    sigma_min : float
        Singularity guard threshold on |sigma|. Default 0.05.
    tol : float or array_like, shape (3,)
        Convergence tolerance per channel, px. Default 1.
    band_fraction : float
        Last fraction of the run over which the steady-state band is taken.
    decimate : int
        Record every ``decimate``-th step.
    record : bool or 'error'
        Record every time series, none (outcomes only), or the errors alone.
    Xbar : array_like, shape (3,)
        Desired state, px.
    n_trials : int, optional
        Number of trials; default from the shapes of the other arguments.
    latency : int or array_like of int, shape (N,)
        Camera latency, sampling periods: the controller's input at step k is
        the measurement of step k - latency (none before: the robot stands).
        Default 0 (the paper's loop).
    dropout : float
        Probability in [0, 1] that a frame is lost, drawn per trial from the
        child (1,) of its seed (``seeds`` required when > 0). Default 0.
    hold : {'measurement', 'command'}
        On a lost frame the controller recomputes its command from the last
        measurement that arrived (with the current tilt, heading and target
        velocity estimates), or reapplies its last command.
    deadband : array_like, shape (2,)
        Deadband of each wheel (cm/s) and of the tilt rate (rad/s): a command
        under it in magnitude, after the quantizer and law (17) (or the ideal
        wheel speeds), is applied as 0. Default (0, 0).

    Returns
    -------
    SimulationResult
    """
    truth = TrueParameters() if truth is None else truth
    motion = Static() if motion is None else motion
    # the compiled loop reads what it is given: every argument checked first, by name
    args = dict(locals())
    checked = _checked(args)
    if width not in WIDTHS:
        raise InputError(f"width: expected 'ideal' or 'cylinder', got {width!r}")
    n_steps, decimate = checked["scalars"][:2]
    n, n_rec, inputs, t_grid = _inputs(args, checked)
    delay, dropped, frames, wheel_tilt, hold_command = _robot(
        n, n_steps, latency, dropout, hold, deadband, seeds
    )
    noise = _noise_draws(checked["arrays"][5], seeds, n, n_steps)
    world = _World(**inputs, noise=noise, delay=delay, dropped=dropped, frames=frames)
    # writable C arrays always: numba compiles a readonly array (a broadcast view, one
    # trial) as another type, so the kernel's first build would not serve every call
    world = _World(*(np.require(a, requirements=("C", "W")) for a in world))
    cfg = _settings(args, checked, wheel_tilt, hold_command)
    rec, out = _records(n, n_rec, record), _tallies(n)
    _closed_loop(cfg, world, rec, out)
    outcomes = _outcomes(out, n_steps, nominal.T)
    return SimulationResult(t=t_grid[::decimate][:n_rec], outcomes=outcomes, **rec._asdict())


def _inputs(args: dict, checked: dict) -> tuple[int, int, dict, np.ndarray]:
    """The trials' count, records' length, per-trial inputs (fields of _World) and time grid."""
    truth, motion, nominal = args["truth"], args["motion"], args["nominal"]
    n_steps, decimate = checked["scalars"][:2]
    alpha, target_start, pose0, _, tol, noise = checked["arrays"]
    alpha = np.atleast_2d(alpha)
    target_start = np.atleast_2d(target_start)
    pose0 = np.zeros((1, 4)) if pose0 is None else np.atleast_2d(pose0)
    circle = np.stack(np.broadcast_arrays(*map(np.asarray, motion.circle())), axis=-1)
    circle = np.atleast_2d(circle.astype(float))
    n = args["n_trials"] or max(
        truth.n_trials(), len(alpha), len(target_start), len(pose0), len(circle)
    )
    n_rec = (n_steps // decimate + 1) if args["record"] else 0
    per = _bytes_per_trial(n_steps, n_rec, noise, args["dropout"])
    checks.memory("n_trials", n, per, "trials")
    params = truth.table(n, nominal)

    def per_trial(name, value, width_):
        try:
            return np.ascontiguousarray(np.broadcast_to(value, (n, width_)), dtype=float)
        except ValueError:
            raise InputError(f"{name}: expected shape ({width_},) or ({n}, {width_})") from None

    inputs = {
        "alpha": per_trial("alpha", alpha, 3),
        "target0": per_trial("target_start", target_start, 3),
        "pose0": per_trial("pose0", pose0, 4),
        "circle": per_trial("motion", circle, 3),
        "truth": params,
    }
    for name, key in (("target_start", "target0"), ("pose0", "pose0"), ("motion", "circle")):
        if not np.all(np.isfinite(inputs[key])):
            raise InputError(f"{name}: must be finite")
    t_grid = np.arange(n_steps + 1) * nominal.T
    table = motion.table(t_grid)
    table = np.zeros((n_steps + 1, 6)) if table is None else np.ascontiguousarray(table, float)
    if not np.all(tol > 0):
        raise InputError(f"tol: must be > 0, got {tol.tolist()}")
    return n, n_rec, {**inputs, "table": table}, t_grid


def _settings(args: dict, checked: dict, wheel_tilt, hold_command: int) -> _Settings:
    """The loop's settings from simulate's checked arguments and the robot's deadband."""
    q, nominal = args["quantizer"], args["nominal"]
    n_steps, decimate, band_fraction, sigma_min = checked["scalars"]
    Xbar, tol = checked["arrays"][3], checked["arrays"][4]
    tilt_lo, tilt_hi = (-np.inf, np.inf) if q is None or q.tilt_range is None else q.tilt_range
    image = np.asarray(nominal.image, dtype=float)
    deadband = [float(b) for b in wheel_tilt]
    return _Settings(
        n_steps=int(n_steps),
        T=float(nominal.T),
        k_band=int(np.ceil((1.0 - band_fraction) * n_steps)),
        decimate=int(decimate),
        half_w=float(0.5 * image[0]),
        half_h=float(0.5 * image[1]),
        wheel_step=float(q.wheel_step if q else 1.0),
        tilt_step=float(q.tilt_step if q else 1.0),
        wheel_max=float(q.wheel_max if q and q.wheel_max is not None else np.inf),
        tilt_lo=float(tilt_lo),
        tilt_hi=float(tilt_hi),
        sigma_min=float(sigma_min),
        **dict(zip(("tol_x", "tol_y", "tol_d"), map(float, tol), strict=True)),
        **dict(zip(("deadband_left", "deadband_right", "deadband_tilt"), deadband, strict=True)),
        has_deadband=any(b > 0.0 for b in deadband),
        quantize=q is not None,
        mode=int(MODES[q.mode] if q else 0),
        law=int(bool(q and q.law)),
        width=int(WIDTHS[args["width"]]),
        rounding=int(args["rounding"]),
        hold_command=bool(hold_command),
        **{k: float(getattr(nominal, k)) for k in ("fx", "fy", "W", "dy", "D")},
        **dict(zip(("xbar_x", "xbar_y", "xbar_d"), map(float, Xbar), strict=True)),
    )


def _noise_draws(noise: np.ndarray, seeds, n: int, n_steps: int) -> np.ndarray:
    """Measurement noise per trial and step, px: (n, n_steps + 1, 3), or (n, 0, 3) without."""
    if np.any(noise < 0) or not np.all(np.isfinite(noise)):
        raise InputError(f"noise: must be finite and >= 0, got {noise.tolist()}")
    if not np.any(noise > 0):
        return np.zeros((n, 0, 3))
    if seeds is None or len(seeds) != n:
        raise InputError(f"seeds: {n} SeedSequences needed for measurement noise")
    return (
        np.stack([np.random.default_rng(s).standard_normal((n_steps + 1, 3)) for s in seeds])
        * noise
    )


def _records(n: int, n_rec: int, record) -> _Records:
    """The series to record, NaN until written: the errors alone where ``record`` is 'error'."""
    widths = {name: 4 if name == "pose" else 3 for name in _Records._fields}
    return _Records(
        **{
            name: np.full((n, n_rec if record is True or name == "error" else 0, d), np.nan)
            for name, d in widths.items()
        }
    )


def _tallies(n: int) -> _Tallies:
    """The loop's per-trial outcomes, before it writes them."""
    counts = ("last_out", "lost_step", "singular", "n_dropped")
    widths = {"final_error": 3, "band": 3, "peak": 3, "reach": 2}
    return _Tallies(
        **{name: np.empty(n, dtype=np.int64) for name in counts},
        **{name: np.empty((n, d)) for name, d in widths.items()},
    )


def _outcomes(out: _Tallies, n_steps: int, T: float) -> Outcomes:
    """The outcomes from the loop's tallies (times in s; a lost trial has no band)."""
    lost = out.lost_step >= 0
    converged = ~lost & (out.last_out < n_steps)
    out.band[lost] = np.nan
    return Outcomes(
        final_error=out.final_error,
        band=out.band,
        converged=converged,
        t_converge=np.where(converged, (out.last_out + 1) * T, np.nan),
        lost=lost,
        t_lost=np.where(lost, out.lost_step * T, np.nan),
        singular_stops=out.singular,
        peak_command=out.peak,
        dropped_frames=out.n_dropped,
        reach=out.reach,
    )


#: Largest latency, sampling periods (a second or more of frames at any usual rate).
MAX_LATENCY = 1000
HOLDS = ("measurement", "command")


def dropout_seed(seed: np.random.SeedSequence) -> np.random.SeedSequence:
    """The SeedSequence of a trial's lost frames: child (1,) of its seed (noise uses the seed)."""
    return np.random.SeedSequence(seed.entropy, spawn_key=(*seed.spawn_key, 1))


def dropped_frames(seeds, n_frames: int, dropout: float) -> np.ndarray:
    """Which frames are lost, per trial: (N, n_frames) bool, from each trial's seed alone.

    Frame k is lost when the k-th uniform draw of :func:`dropout_seed` is under
    ``dropout``, so a trial loses the same frames at every dropout below a
    larger one's (the sweep's cells compare paired).
    """
    return np.stack(
        [np.random.default_rng(dropout_seed(s)).random(n_frames) < dropout for s in seeds]
    )


def _robot(n, n_steps, latency, dropout, hold, deadband, seeds):
    """The kernel's arrays for latency and dropout, its deadband (left, right, tilt) and
    whether it holds the command on a lost frame, checked by name."""
    latency = np.asarray(latency)
    if latency.dtype == bool or not np.issubdtype(latency.dtype, np.integer):
        raise InputError(f"latency: expected whole sampling periods, got {latency.tolist()}")
    if np.any(latency < 0) or np.any(latency > MAX_LATENCY):
        raise InputError(f"latency: must be within [0, {MAX_LATENCY}] steps")
    try:
        delay = np.ascontiguousarray(np.broadcast_to(latency, (n,)), dtype=np.int64)
    except ValueError:
        raise InputError(f"latency: expected a whole number or {n} of them") from None
    if not (isinstance(dropout, int | float | np.floating) and 0.0 <= dropout <= 1.0):
        raise InputError(f"dropout: expected a probability in [0, 1], got {dropout!r}")
    if hold not in HOLDS:
        raise InputError(f"hold: expected 'measurement' or 'command', got {hold!r}")
    deadband = np.asarray(deadband, dtype=float)
    if deadband.shape != (2,) or not np.all(np.isfinite(deadband)) or np.any(deadband < 0):
        raise InputError(f"deadband: expected (wheel, tilt) >= 0, got {deadband.tolist()}")
    if dropout > 0:
        if seeds is None or len(seeds) != n:
            raise InputError(f"seeds: {n} SeedSequences needed for dropout")
        dropped = dropped_frames(seeds, n_steps + 1, float(dropout))
    else:
        dropped = np.zeros((n, 0), dtype=bool)
    frames = np.zeros((n, int(delay.max(initial=0)) + 1, 3))
    wheel, tilt = deadband
    return delay, dropped, frames, (wheel, wheel, tilt), int(hold == "command")
