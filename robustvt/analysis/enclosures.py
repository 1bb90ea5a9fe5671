"""The enclosure of one box: the compiled kernel of :mod:`robustvt.analysis.bounds`.

Over a box of the uncertain quantities and the states, the functions of
:mod:`robustvt.analysis.intervals` enclose the value of one kind (C_M's
ratio, lambda_max(sym M), |c|^2, the Lyapunov excess, the image rates) and
its gradient, operation by operation, rounded outward; the bound of a box is
the tighter of the natural enclosure and the mean-value form about Baumann's
centre. ``_evaluate_parallel`` bounds a batch of boxes on all cores.
Everything here is compiled (numba): the branch and bound that drives it
lives in :mod:`robustvt.analysis.bounds`, so editing the search does not
recompile the kernel.
"""

from __future__ import annotations

from contextlib import contextmanager

import numba
import numpy as np

from robustvt.analysis import intervals as iv
from robustvt.model.quantities import REGISTRY

KINDS = ("ratio", "sym", "c_norm", "excess")
#: The image rate under the law: s X'_i + sum_j |B_ij| e_j, s = +-1, e the command error.
RATE_KINDS = tuple(f"rate{s}[{i}]" for i in range(3) for s in "+-")
#: The image rate of the robot standing (u = 0: before the first frame, at the guard): s X'_i.
STANDING_KINDS = tuple(f"standing{s}[{i}]" for i in range(3) for s in "+-")
ALL_KINDS = KINDS + RATE_KINDS + STANDING_KINDS
_KIND_CODE = {kind: code for code, kind in enumerate(ALL_KINDS)}
_RATE, _STANDING = _KIND_CODE["rate+[0]"], _KIND_CODE["standing+[0]"]


def slot_names(name: str, rel_or_abs: str, width: int) -> list[str]:
    """The slots of an uncertain quantity's error components (a study's name and kind)."""
    if REGISTRY[name].kinds == ("abs",):  # abs only: the slot is the quantity
        return [name] if width == 1 else [f"{name}[{j}]" for j in range(width)]
    if width == 1:
        return [f"{name}.{rel_or_abs}"]
    return [f"{name}.{rel_or_abs}[{j}]" for j in range(width)]


# Slots: every physical input of the enclosure, by name. Each is a constant
# or one coordinate of the box (coord[slot] = its index, or -1). The
# quantities' slots come from the registry; the enclosure acts on those below.
SLOTS = (
    *(
        slot
        for q in REGISTRY.values()
        for kind in (("rel", "abs") if q.enters == "plant" else q.kinds)
        for slot in slot_names(q.name, kind, q.components)
    ),
    "phi", "theta", "speed", "direction", "rho", "n[0]", "n[1]", "m[0]", "m[1]",
)  # fmt: skip
_S = {name: k for k, name in enumerate(SLOTS)}
FX, FY, WW, DY, DD = _S["fx.rel"], _S["fy.rel"], _S["W.rel"], _S["dy.rel"], _S["D.rel"]
TILT, HEAD, WIDTH = _S["tilt_bias"], _S["heading_bias"], _S["width.rel"]
VREL, VABS, DA, DBR, DBA, DC = (
    _S["velocity.rel[0]"], _S["velocity.abs[0]"], _S["dA[0]"], _S["dB.rel[0]"],
    _S["dB.abs[0]"], _S["dC[0]"],
)  # fmt: skip
DELAY0 = _S["delay[0]"]
PHI, THETA, SPEED, DIRECTION, RHO, N0, M0 = (
    _S["phi"], _S["theta"], _S["speed"], _S["direction"], _S["rho"], _S["n[0]"], _S["m[0]"]
)  # fmt: skip


# --- the enclosure of one box -------------------------------------------------


@iv.jit
def _slot(k, zlo, zhi, coord, constv, m):
    j = coord[k]
    if j < 0:
        return iv.const(constv[k], m)
    return iv.var(zlo[j], zhi[j], j, m)


@iv.jit
def _absent(k, coord, constv):
    """Whether slot k is the constant 0 (an error the study does not have)."""
    return coord[k] < 0 and constv[k] == 0.0


@iv.jit
def _plus(x, k, zlo, zhi, coord, constv, m):
    """x + slot k; x itself where the slot is the constant 0 (x + 0 = x exactly)."""
    if _absent(k, coord, constv):
        return x
    return iv.add(x, _slot(k, zlo, zhi, coord, constv, m))


@iv.jit
def _scaled(x, k_rel, k_abs, zlo, zhi, coord, constv, m):
    """x (1 + rel) + abs from the slots k_rel, k_abs, skipping those that are the constant 0."""
    if not _absent(k_rel, coord, constv):
        x = iv.mul(x, iv.add(iv.const(1.0, m), _slot(k_rel, zlo, zhi, coord, constv, m)))
    return _plus(x, k_abs, zlo, zhi, coord, constv, m)


@iv.jit
def _param(k, nominal, zlo, zhi, coord, constv, m):
    """nominal (1 + rel) + abs, from the slots k (rel) and k + 1 (abs)."""
    rel = _slot(k, zlo, zhi, coord, constv, m)
    ab = _slot(k + 1, zlo, zhi, coord, constv, m)
    return iv.add(iv.mul(iv.const(nominal, m), iv.add(iv.const(1.0, m), rel)), ab)


@iv.jit
def _face(f, s1, s2, m):
    """The direction on face f of the cube: axis f // 2 fixed at +1 (f even) or -1."""
    axis = f // 2
    fixed = iv.const(1.0 if f % 2 == 0 else -1.0, m)
    if axis == 0:
        return fixed, s1, s2
    if axis == 1:
        return s1, fixed, s2
    return s1, s2, fixed


@iv.jit
def _image(xi, yi, dx, phi, fx, fy, W, dy):
    """cos phi, sin phi, k_x, k_y and the 9 entries of B: the part of the model without V."""
    c = iv.cos(phi)
    s = iv.sin(phi)
    kx = iv.div(dx, W)
    ky = iv.div(iv.mul(kx, fy), fx)
    Y = iv.add(yi, iv.mul(ky, dy))
    b11 = iv.div(iv.mul(iv.mul(kx, xi), c), fx)
    b12 = iv.sub(
        iv.div(iv.mul(iv.add(iv.sqr(xi), iv.sqr(fx)), c), fx), iv.div(iv.mul(iv.mul(fx, Y), s), fy)
    )
    b13 = iv.neg(iv.div(iv.mul(xi, Y), fy))
    t = iv.add(s, iv.div(iv.mul(yi, c), fy))
    b21 = iv.mul(ky, t)
    b22 = iv.div(iv.mul(iv.mul(fy, xi), t), fx)
    b23 = iv.neg(iv.div(iv.add(iv.add(iv.sqr(yi), iv.sqr(fy)), iv.mul(iv.mul(ky, yi), dy)), fy))
    b31 = iv.div(iv.mul(iv.mul(kx, dx), c), fx)
    b32 = iv.div(iv.mul(iv.mul(xi, dx), c), fx)
    b33 = iv.neg(iv.div(iv.mul(dx, Y), fy))
    return c, s, kx, ky, (b11, b12, b13, b21, b22, b23, b31, b32, b33)


@iv.jit
def _entries(xi, yi, dx, phi, theta, vx, vy, vz, fx, fy, W, dy):
    """The interval extension of model.interaction_entries, operation by operation."""
    c, s, kx, ky, b = _image(xi, yi, dx, phi, fx, fy, W, dy)
    if iv.is_zero(vx) and iv.is_zero(vy) and iv.is_zero(vz):
        # a target at rest (V the exact 0): A and C are exact zeros, theta plays no part
        zero = iv.const(0.0, dx.shape[1])
        return zero, zero, b, zero, zero
    st = iv.sin(theta)
    ct = iv.cos(theta)
    along = iv.add(iv.add(iv.mul(iv.mul(vx, c), st), iv.mul(vy, s)), iv.mul(iv.mul(vz, c), ct))
    A1 = iv.neg(iv.mul(iv.div(kx, fx), along))
    A2 = iv.neg(iv.mul(iv.div(ky, fy), along))
    C1 = iv.mul(kx, iv.sub(iv.mul(vz, st), iv.mul(vx, ct)))
    C2 = iv.mul(
        ky, iv.sub(iv.sub(iv.mul(vy, c), iv.mul(iv.mul(vx, s), st)), iv.mul(iv.mul(vz, s), ct))
    )
    return A1, A2, b, C1, C2


@iv.jit
def _moving_entries(xi, yi, dx, phi, theta, speed, gamma, dV, still, fx, fy, W, dy):
    """:func:`_entries` for V = speed (sin psi, 0, cos psi) + dV seen at heading theta, in
    closed form: gamma = psi - theta, and the rotation by theta done exactly.

    With V_0 = speed (sin psi, 0, cos psi), V_0x sin theta + V_0z cos theta = speed cos gamma
    and V_0z sin theta - V_0x cos theta = -speed sin gamma: theta, which the interval
    extension meets four times in each of A and C (and psi = theta + direction twice
    more), is gone from the true model (dV = 0, gamma = direction) and stays only in the
    controller's error terms dV (gamma = direction - heading_bias). The same reals, far
    narrower intervals on wide boxes. ``still``: V the exact 0 (A = C = 0, as there).
    """
    c, s, kx, ky, b = _image(xi, yi, dx, phi, fx, fy, W, dy)
    if still:
        zero = iv.const(0.0, dx.shape[1])
        return zero, zero, b, zero, zero, (zero, zero, zero)
    p = iv.mul(speed, iv.cos(gamma))  # Vx sin theta + Vz cos theta
    q = iv.neg(iv.mul(speed, iv.sin(gamma)))  # Vz sin theta - Vx cos theta
    if not (iv.is_zero(dV[0]) and iv.is_zero(dV[2])):
        st, ct = iv.sin(theta), iv.cos(theta)
        p = iv.add(p, iv.add(iv.mul(dV[0], st), iv.mul(dV[2], ct)))
        q = iv.add(q, iv.sub(iv.mul(dV[2], st), iv.mul(dV[0], ct)))
    vy = dV[1]
    along = iv.add(iv.mul(c, p), iv.mul(vy, s))
    g = iv.sub(iv.mul(vy, c), iv.mul(s, p))
    A1 = iv.neg(iv.mul(iv.div(kx, fx), along))
    A2 = iv.neg(iv.mul(iv.div(ky, fy), along))
    C1 = iv.mul(kx, q)
    C2 = iv.mul(ky, g)
    return A1, A2, b, C1, C2, (along, q, g)


@iv.jit
def _velocity_error(V, zlo, zhi, coord, constv, m):
    """V^ - V = V rel + abs per component, apart from V (no cancellation against it)."""
    out = []
    for k in range(3):
        d = iv.const(0.0, m)
        if not _absent(VREL + k, coord, constv):
            d = iv.mul(V[k], _slot(VREL + k, zlo, zhi, coord, constv, m))
        out.append(_plus(d, VABS + k, zlo, zhi, coord, constv, m))
    return (out[0], out[1], out[2])


# --- the moving terms' differences: true minus the controller's, apart from each side ----


@iv.jit
def _error_of(k, nominal, zlo, zhi, coord, constv, m):
    """The true parameter minus its nominal, nominal rel + abs, from the slots k, k + 1."""
    d = iv.const(0.0, m)
    if not _absent(k, coord, constv):
        d = iv.mul(iv.const(nominal, m), _slot(k, zlo, zhi, coord, constv, m))
    return _plus(d, k + 1, zlo, zhi, coord, constv, m)


@iv.jit
def _quotient_difference(da, b, ah, bh, db):
    """a / b - ah / bh = da / b - ah db / (b bh), da = a - ah, db = b - bh (no cancellation)."""
    if iv.is_zero(db):
        return iv.div(da, b)
    return iv.sub(iv.div(da, b), iv.div(iv.mul(ah, db), iv.mul(b, bh)))


@iv.jit
def _product_difference(da, b, ah, db):
    """a b - ah bh = da b + ah db, da = a - ah, db = b - bh."""
    return iv.add(iv.mul(da, b), iv.mul(ah, db))


@iv.jit
def _trig_difference(x, dx, m):
    """(cos x - cos xh, sin x - sin xh), dx = x - xh: -2 sin(mid) sin(dx / 2) and
    2 cos(mid) sin(dx / 2), mid = x - dx / 2 = (x + xh) / 2; exact zeros where dx is 0."""
    if iv.is_zero(dx):
        zero = iv.const(0.0, m)
        return zero, zero
    half = iv.mul(dx, iv.const(0.5, m))  # (a power of two: exact)
    mid = iv.sub(x, half)
    s2 = iv.mul(iv.sin(half), iv.const(2.0, m))
    return iv.neg(iv.mul(iv.sin(mid), s2)), iv.mul(iv.cos(mid), s2)


@iv.jit
def _moving_difference(true, est, delta, speed, theta_h, dV, m):
    """A_1 - A^_1, A_2 - A^_2, C_1 - C^_1, C_2 - C^_2 of :func:`_moving_entries` (the
    true model's dV = 0), each written as a difference: a product's a b - a^ b^ =
    (a - a^) b + a^ (b - b^), a cosine's cos x - cos x^ = -2 sin((x + x^) / 2)
    sin((x - x^) / 2), so that each term is of the size of the errors (the tilt's, the
    heading's, the parameters', dV) and not the difference of two wide intervals.

    ``true`` = (phi, gamma, f_x, f_y, W), ``est`` = the controller's (d^, phi^, f_x^,
    f_y^, W^), ``delta`` = true - est of (d_x, phi, gamma, f_x, f_y, W), from the error
    slots (never as a difference of the two); ``dV`` and ``theta_h`` the controller's.
    """
    phi, gamma, fx, fy, W = true
    dm, phi_h, fxn, fyn, Wn = est
    d_dx, d_phi, d_gamma, d_fx, d_fy, d_W = delta
    c, s = iv.cos(phi), iv.sin(phi)
    c_h, s_h = iv.cos(phi_h), iv.sin(phi_h)
    d_c, d_s = _trig_difference(phi, d_phi, m)
    d_cg, d_sg = _trig_difference(gamma, d_gamma, m)
    p = iv.mul(speed, iv.cos(gamma))
    q = iv.neg(iv.mul(speed, iv.sin(gamma)))
    d_p = iv.mul(speed, d_cg)
    d_q = iv.neg(iv.mul(speed, d_sg))
    if not (iv.is_zero(dV[0]) and iv.is_zero(dV[2])):  # the controller's dV: true has none
        st, ct = iv.sin(theta_h), iv.cos(theta_h)
        dVp = iv.add(iv.mul(dV[0], st), iv.mul(dV[2], ct))
        d_p = iv.sub(d_p, dVp)
        d_q = iv.sub(d_q, iv.sub(iv.mul(dV[2], st), iv.mul(dV[0], ct)))
    # along = c p (true), c^ p^ + dV_y s^ (the controller's)
    d_along = iv.sub(_product_difference(d_c, p, c_h, d_p), iv.mul(dV[1], s_h))
    # g = -s p (true), dV_y c^ - s^ p^: C_2 = k_y g
    d_g = iv.neg(iv.add(_product_difference(d_s, p, s_h, d_p), iv.mul(dV[1], c_h)))
    g = iv.neg(iv.mul(s, p))
    kx_h = iv.div(dm, Wn)
    d_kx = _quotient_difference(d_dx, W, dm, Wn, d_W)
    r, r_h = iv.div(fy, fx), iv.div(fyn, fxn)
    d_r = _quotient_difference(d_fy, fx, fyn, fxn, d_fx)
    ky_h = iv.mul(kx_h, r_h)
    d_ky = _product_difference(d_kx, r, kx_h, d_r)
    d_kxf = _quotient_difference(d_kx, fx, kx_h, fxn, d_fx)  # k_x / f_x
    d_kyf = _quotient_difference(d_ky, fy, ky_h, fyn, d_fy)  # k_y / f_y
    along = iv.mul(c, p)
    # A = -(k / f) along: A - A^ = -[d(k / f) along + (k^ / f^) d along]
    dA1 = iv.neg(_product_difference(d_kxf, along, iv.div(kx_h, fxn), d_along))
    dA2 = iv.neg(_product_difference(d_kyf, along, iv.div(ky_h, fyn), d_along))
    dC1 = _product_difference(d_kx, q, kx_h, d_q)
    dC2 = _product_difference(d_ky, g, ky_h, d_g)
    return dA1, dA2, dC1, dC2


@iv.jit
def _quadratic(M, n0, n1, n2, m):
    """n' M n / |n|^2 for a 3 x 3 matrix M given as a tuple of 9 entries (row-major).

    As sum_i M_ii n_i^2 + sum_{i<j} (M_ij + M_ji) n_i n_j: each product of directions
    once, the squares never negative, and (a + b) c inside a c + b c (fewer
    operations, a tighter enclosure of the same value).
    """
    n = (n0, n1, n2)
    sq = (iv.sqr(n0), iv.sqr(n1), iv.sqr(n2))
    q = iv.add(iv.add(iv.mul(M[0], sq[0]), iv.mul(M[4], sq[1])), iv.mul(M[8], sq[2]))
    for i in range(3):
        for j in range(i + 1, 3):
            q = iv.add(q, iv.mul(iv.add(M[3 * i + j], M[3 * j + i]), iv.mul(n[i], n[j])))
    norm2 = iv.add(iv.add(sq[0], sq[1]), sq[2])
    return iv.div(q, norm2)


@iv.jit
def _status(lo, hi, outside_if_below, inside_if_at_least):
    """2 if [lo, hi] >= inside_if_at_least, 0 if hi < outside_if_below, else 1."""
    if hi < outside_if_below:
        return 0
    return 2 if lo >= inside_if_at_least else 1


@iv.jit
def _true_parameters(nom, zlo, zhi, coord, constv, m):
    """The true (fx, fy, W, dy, D) of the box."""
    return (
        _param(FX, nom[0], zlo, zhi, coord, constv, m),
        _param(FY, nom[1], zlo, zhi, coord, constv, m),
        _param(WW, nom[2], zlo, zhi, coord, constv, m),
        _param(DY, nom[3], zlo, zhi, coord, constv, m),
        _param(DD, nom[4], zlo, zhi, coord, constv, m),
    )


@iv.jit
def _true_state(face_n, xbar, zlo, zhi, coord, constv, m):
    """The box's tilt, heading, target velocity V, radius rho, direction n and state X."""
    phi = _slot(PHI, zlo, zhi, coord, constv, m)
    theta = _slot(THETA, zlo, zhi, coord, constv, m)
    speed = _slot(SPEED, zlo, zhi, coord, constv, m)
    psi = iv.add(theta, _slot(DIRECTION, zlo, zhi, coord, constv, m))
    V = (iv.mul(speed, iv.sin(psi)), iv.const(0.0, m), iv.mul(speed, iv.cos(psi)))
    rho = _slot(RHO, zlo, zhi, coord, constv, m)
    n0, n1, n2 = _face(
        face_n,
        _slot(N0, zlo, zhi, coord, constv, m),
        _slot(N0 + 1, zlo, zhi, coord, constv, m),
        m,
    )
    n = (n0, n1, n2)
    X = (
        iv.sub(iv.const(xbar[0], m), iv.mul(rho, n0)),
        iv.sub(iv.const(xbar[1], m), iv.mul(rho, n1)),
        iv.sub(iv.const(xbar[2], m), iv.mul(rho, n2)),
    )
    return phi, theta, V, rho, n, X


@iv.jit
def _delayed(coord, constv):
    """Whether the study has a latency's delay (a slot of it a coordinate or not 0)."""
    delayed = False
    for k in range(DELAY0, DELAY0 + 3):
        delayed = delayed or coord[k] >= 0 or constv[k] != 0.0
    return delayed


@iv.jit
def _measurement(X, delayed, zlo, zhi, coord, constv, m):
    """The measurement error dX and what the controller measures (xm, ym, dm)."""
    # what the controller measures and estimates: the latency's delay, then the width error
    # (docs/model.md §11), X^ = (x + dx, y + dy, (d + dd)(1 + e_rel) + e_abs); the
    # measurement error dX = X^ - X apart from X (no dependency)
    one = iv.const(1.0, m)
    w_rel = _slot(WIDTH, zlo, zhi, coord, constv, m)
    dX2 = iv.const(0.0, m)
    if not _absent(WIDTH, coord, constv):
        dX2 = iv.mul(X[2], w_rel)
    dX2 = _plus(dX2, WIDTH + 1, zlo, zhi, coord, constv, m)
    if delayed:  # (without a delay, not a single operation more: today's bounds, bit for bit)
        dX0 = _slot(DELAY0, zlo, zhi, coord, constv, m)
        dX1 = _slot(DELAY0 + 1, zlo, zhi, coord, constv, m)
        # dX_2 = dd (1 + e_rel) + d e_rel + e_abs
        dX2 = iv.add(dX2, iv.mul(_slot(DELAY0 + 2, zlo, zhi, coord, constv, m), iv.add(one, w_rel)))
        xm, ym = iv.add(X[0], dX0), iv.add(X[1], dX1)
    else:
        dX0 = dX1 = iv.const(0.0, m)
        xm, ym = X[0], X[1]
    dX = (dX0, dX1, dX2)
    dm = X[2] if iv.is_zero(dX2) else iv.add(X[2], dX2)
    return dX, xm, ym, dm


@iv.jit
def _estimates(phi, theta, V, zlo, zhi, coord, constv, m):
    """The controller's tilt, heading and target velocity: with their errors."""
    phi_h = iv.add(phi, _slot(TILT, zlo, zhi, coord, constv, m))
    theta_h = iv.add(theta, _slot(HEAD, zlo, zhi, coord, constv, m))
    Vh = (
        _scaled(V[0], VREL, VABS, zlo, zhi, coord, constv, m),
        _scaled(V[1], VREL + 1, VABS + 1, zlo, zhi, coord, constv, m),
        _scaled(V[2], VREL + 2, VABS + 2, zlo, zhi, coord, constv, m),
    )
    return phi_h, theta_h, Vh


@iv.jit
def _region(rho, n, X, geom):
    """Whether the true state is in the region (the ball, the box): 0, 1 or 2 (values only)."""
    status = 2
    if geom[0] >= 0.0:
        r2 = iv.mul(iv.sqr(rho), iv.add(iv.add(iv.sqr(n[0]), iv.sqr(n[1])), iv.sqr(n[2])))
        status = min(status, _status(-r2[1, 0], -r2[0, 0], -geom[0], -geom[0]))
    for j in range(3):
        status = min(status, _status(X[j][0, 0], X[j][1, 0], geom[1 + j], geom[1 + j]))
        status = min(status, _status(-X[j][1, 0], -X[j][0, 0], -geom[4 + j], -geom[4 + j]))
    return status


@iv.jit
def _sigma_status(sig, smin):
    """2 where |sigma| >= sigma_min over the box, 0 where |sigma| < sigma_min, else 1."""
    if sig[0, 0] >= smin or sig[1, 0] <= -smin:
        return 2
    if sig[0, 0] > -smin and sig[1, 0] < smin:
        return 0
    return 1


@iv.jit
def _true_drift(X, phi, theta, V, params, zlo, zhi, coord, constv, m):
    """The true model's (A_1, A_2, A_1), C and unperturbed B (9 entries), with their errors."""
    fx, fy, W, dy = params[0], params[1], params[2], params[3]
    speed = _slot(SPEED, zlo, zhi, coord, constv, m)
    gamma = _slot(DIRECTION, zlo, zhi, coord, constv, m)  # psi - theta
    zero = iv.const(0.0, m)
    still = iv.is_zero(V[0]) and iv.is_zero(V[1]) and iv.is_zero(V[2])
    A1, A2, b, C1, C2, _ = _moving_entries(
        X[0], X[1], X[2], phi, theta, speed, gamma, (zero, zero, zero), still, fx, fy, W, dy
    )
    a, C = _perturbed(A1, A2, C1, C2, zlo, zhi, coord, constv, m)
    return a, C, b


@iv.jit
def _perturbed(A1, A2, C1, C2, zlo, zhi, coord, constv, m):
    """(A_1, A_2, A_1) and (C_1, C_2, 0) with the direct perturbations dA, dC added (the
    true model's; on differences A - A^, C - C^ the same terms, the estimate has none)."""
    a0 = _plus(A1, DA, zlo, zhi, coord, constv, m)
    a = (a0, _plus(A2, DA + 1, zlo, zhi, coord, constv, m), a0)
    C = (
        _plus(C1, DC, zlo, zhi, coord, constv, m),
        _plus(C2, DC + 1, zlo, zhi, coord, constv, m),
        _slot(DC + 2, zlo, zhi, coord, constv, m),
    )
    return a, C


@iv.jit
def _true_input(b, D, D_nom, zlo, zhi, coord, constv, m):
    """The true B with its errors; the robot turns at w D^ / D (the turn's column)."""
    turn = iv.div(iv.const(D_nom, m), D)
    Bt = []
    for k in range(9):
        e = _scaled(b[k], DBR + k, DBA + k, zlo, zhi, coord, constv, m)
        Bt.append(iv.mul(e, turn) if k % 3 == 1 else e)
    return Bt


@iv.jit
def _mismatch(h, Bt, dm, sig, Wn, fyn):
    """E = I - B B^^-1 = (B^ - B) B^^-1, row-major, from the controller's B^ = h, with
    B^ - B as h - Bt (the kernel's is :func:`_mismatch_difference`, in _mismatch_of)."""
    dB = []
    for k in range(9):
        dB.append(iv.sub(h[k], Bt[k]))
    return _mismatch_of(h, dB, dm, sig, Wn, fyn)


@iv.jit
def _inverse(h, dm, sig, Wn, fyn):
    """B^^-1 = adj(B^) / det B^ as its parts: the adjugate (row-major) and 1 / det B^."""
    h11, h12, h13, h21, h22, h23, h31, h32, h33 = h
    adj = (
        iv.sub(iv.mul(h22, h33), iv.mul(h23, h32)),
        iv.sub(iv.mul(h13, h32), iv.mul(h12, h33)),
        iv.sub(iv.mul(h12, h23), iv.mul(h13, h22)),
        iv.sub(iv.mul(h23, h31), iv.mul(h21, h33)),
        iv.sub(iv.mul(h11, h33), iv.mul(h13, h31)),
        iv.sub(iv.mul(h13, h21), iv.mul(h11, h23)),
        iv.sub(iv.mul(h21, h32), iv.mul(h22, h31)),
        iv.sub(iv.mul(h12, h31), iv.mul(h11, h32)),
        iv.sub(iv.mul(h11, h22), iv.mul(h12, h21)),
    )
    # det B^ in closed form, -(d^2 / (W f_y)) (f_y sigma)^2: far tighter than the cofactors
    inv_det = iv.recip(
        iv.neg(iv.mul(iv.div(iv.sqr(dm), iv.mul(Wn, fyn)), iv.sqr(iv.mul(fyn, sig))))
    )
    return adj, inv_det


@iv.jit
def _mismatch_of(h, dB, dm, sig, Wn, fyn):
    """E = (B^ - B) B^^-1, row-major, from B^ = h and B^ - B = dB (9 entries)."""
    adj, inv_det = _inverse(h, dm, sig, Wn, fyn)
    # E = I - B B^^-1 = (B^ - B) B^^-1: no cancellation against I, so a far tighter enclosure
    E = []
    for i in range(3):
        dB0, dB1, dB2 = dB[3 * i], dB[3 * i + 1], dB[3 * i + 2]
        for j in range(3):
            p = iv.add(
                iv.add(iv.mul(dB0, adj[j]), iv.mul(dB1, adj[3 + j])), iv.mul(dB2, adj[6 + j])
            )
            E.append(iv.mul(p, inv_det))
    return E


@iv.jit
def _rate(kind, rho, n, a, C, ah, Ch, E, Bt, dX, alpha, xbar, geom, m):
    """s X'_i + sum_j |B_ij| e_j, X' = A X + B u + C under the law (the rate kinds)."""
    # B u = (I - E) w, w = K (Xe - dX) - A^ Xbar - C^ (u = B^^-1 w), so X'_i =
    # (A - A^)_i Xbar_i + C_i - C^_i + (K_i - A_i) Xe_i - K_i dX_i - sum_j E_ij w_j:
    # X' = diag(alpha) Xe - M Xe - c, each E_ij met once
    i = (kind - _RATE) // 2
    Xe = (iv.mul(rho, n[0]), iv.mul(rho, n[1]), iv.mul(rho, n[2]))
    ki = iv.add(ah[i], iv.const(alpha[i], m))
    rate = iv.add(iv.mul(iv.sub(a[i], ah[i]), iv.const(xbar[i], m)), iv.sub(C[i], Ch[i]))
    rate = iv.add(rate, iv.mul(iv.sub(ki, a[i]), Xe[i]))
    rate = iv.sub(rate, iv.mul(ki, dX[i]))
    for j in range(3):
        kj = iv.add(ah[j], iv.const(alpha[j], m))
        drift = iv.add(iv.mul(ah[j], iv.const(xbar[j], m)), Ch[j])
        wj = iv.sub(iv.mul(kj, iv.sub(Xe[j], dX[j])), drift)
        rate = iv.sub(rate, iv.mul(E[3 * i + j], wj))
    if (kind - _RATE) % 2 == 1:
        rate = iv.neg(rate)
    for j in range(3):  # what the quantizer's and deadband's command error can add
        if geom[8 + j] > 0.0:
            share = iv.mul(iv.absolute(Bt[3 * i + j]), iv.const(geom[8 + j], m))
            rate = iv.add(rate, share)
    return rate


@iv.jit
def _c_squared(a, C, ah, Ch, E, dX, delayed, alpha, xbar, m):
    """|c|^2, c = -[(A - A^) Xbar + C - C^ + E (A^ Xbar + C^)] + (I - E) K dX, operation
    by operation: the reference form the tests hold :func:`_c_norm` (the kernel's) to."""
    q = iv.const(0.0, m)
    for i in range(3):
        ci = iv.neg(iv.add(iv.mul(iv.sub(a[i], ah[i]), iv.const(xbar[i], m)), iv.sub(C[i], Ch[i])))
        for j in range(3):
            drift = iv.add(iv.mul(ah[j], iv.const(xbar[j], m)), Ch[j])
            ci = iv.sub(ci, iv.mul(E[3 * i + j], drift))
        # (I - E) K dX, K = diag(A^ + alpha); without a delay only column 2 (the width)
        for j in range(0 if delayed else 2, 3):
            kj = iv.add(ah[j], iv.const(alpha[j], m))
            if i == j:
                ci = iv.add(ci, iv.mul(kj, dX[j]))
            ci = iv.sub(ci, iv.mul(iv.mul(E[3 * i + j], kj), dX[j]))
        q = iv.add(q, iv.sqr(ci))
    return q


@iv.jit
def _loop_matrix(kind, a, ah, E, alpha, m):
    """M = (A - A^) + E K, K = diag(A^ + alpha); the excess (kind 3) subtracts diag(alpha)."""
    M = []
    for i in range(3):
        for j in range(3):
            mij = iv.mul(E[3 * i + j], iv.add(ah[j], iv.const(alpha[j], m)))
            if i == j:
                mij = iv.add(mij, iv.sub(a[i], ah[i]))
                if kind == 3:
                    mij = iv.sub(mij, iv.const(alpha[i], m))
            M.append(mij)
    return (M[0], M[1], M[2], M[3], M[4], M[5], M[6], M[7], M[8])


@iv.jit
def _true_side(zlo, zhi, m, face_n, coord, constv, nom, xbar, geom):
    """The true model on the box, what the controller measures, and the region's status.

    Returns ``(params, rho, n, X, delayed, dX, measured, estimates, sig, drift,
    x_status, status)``: ``measured`` = (xm, ym, dm), ``estimates`` = (phi^,
    theta^, V^, V), ``drift`` = (a, C, b) (:func:`_true_drift`); ``x_status`` the
    true state's alone, ``status`` with the guard at X^ too.
    """
    params = _true_parameters(nom, zlo, zhi, coord, constv, m)
    phi, theta, V, rho, n, X = _true_state(face_n, xbar, zlo, zhi, coord, constv, m)
    delayed = _delayed(coord, constv)
    dX, xm, ym, dm = _measurement(X, delayed, zlo, zhi, coord, constv, m)
    phi_h, theta_h, Vh = _estimates(phi, theta, V, zlo, zhi, coord, constv, m)
    estimates = (phi_h, theta_h, Vh, V)  # V too: the velocity error dV is taken apart from it
    fxn, fyn = iv.const(nom[0], m), iv.const(nom[1], m)
    Wn, dyn = iv.const(nom[2], m), iv.const(nom[3], m)
    x_status = _region(rho, n, X, geom)  # the true state alone: where the robot standing may be
    status = min(x_status, _status(dm[0, 0], dm[1, 0], 0.0, 5e-324))
    Yh = iv.add(ym, iv.div(iv.mul(iv.mul(dm, fyn), dyn), iv.mul(fxn, Wn)))
    sig = iv.sub(iv.cos(phi_h), iv.div(iv.mul(Yh, iv.sin(phi_h)), fyn))
    status = min(status, _sigma_status(sig, geom[7]))
    # the value is computed even outside the region: the mean-value form needs it at the midpoint
    # the true model, with the direct perturbations
    drift = _true_drift(X, phi, theta, V, params, zlo, zhi, coord, constv, m)
    return params, rho, n, X, delayed, dX, (xm, ym, dm), estimates, sig, drift, x_status, status


@iv.jit
def _controller_side(params, measured, estimates, sig, b, dB, nom, zlo, zhi, coord, constv, m):
    """The true B (:func:`_true_input`), the controller's A^, C^ and the mismatch E from
    B^ - B = dB (:func:`_mismatch_difference`)."""
    Bt = _true_input(b, params[4], nom[4], zlo, zhi, coord, constv, m)
    ah, h, Ch, _ = _estimated_model(measured, estimates, nom, zlo, zhi, coord, constv, m)
    E = _mismatch_of(h, dB, measured[2], sig, iv.const(nom[2], m), iv.const(nom[1], m))
    return Bt, ah, Ch, E


@iv.jit
def _estimated_model(measured, estimates, nom, zlo, zhi, coord, constv, m):
    """The controller's (A^_1, A^_2, A^_1), B^ (9 entries) and C^, at what it measures
    and estimates, and its motion terms (along^, q^, g^) (:func:`_moving_entries`)."""
    xm, ym, dm = measured
    phi_h, theta_h, Vh, V = estimates
    # V^ = V + dV seen at theta^ = theta + heading_bias: gamma = psi - theta^
    gamma_h = iv.sub(
        _slot(DIRECTION, zlo, zhi, coord, constv, m), _slot(HEAD, zlo, zhi, coord, constv, m)
    )
    still_h = iv.is_zero(Vh[0]) and iv.is_zero(Vh[1]) and iv.is_zero(Vh[2])
    Ah1, Ah2, h, Ch1, Ch2, motion = _moving_entries(
        xm, ym, dm, phi_h, theta_h, _slot(SPEED, zlo, zhi, coord, constv, m), gamma_h,
        _velocity_error(V, zlo, zhi, coord, constv, m), still_h, iv.const(nom[0], m),
        iv.const(nom[1], m), iv.const(nom[2], m), iv.const(nom[3], m),
    )  # fmt: skip
    return (Ah1, Ah2, Ah1), h, (Ch1, Ch2, iv.const(0.0, m)), motion


@iv.jit
def _feed_forward(h, dm, sig, Wn, fyn, z, m):
    """u = B^^-1 z = adj(B^) z / det B^, each u_k once (det B^ in closed form, as in
    :func:`_mismatch`): E z = (B^ - B) u then meets each B^ - B entry once."""
    adj, inv_det = _inverse(h, dm, sig, Wn, fyn)
    u = []
    for k in range(3):
        s = iv.add(iv.mul(adj[3 * k], z[0]), iv.mul(adj[3 * k + 1], z[1]))
        u.append(iv.mul(iv.add(s, iv.mul(adj[3 * k + 2], z[2])), inv_det))
    return u


@iv.jit
def _following(measured, phi_h, motion, sig, nom, xbar, m):
    """u = B^^-1 (A^ Xbar + C^), the command that follows the target as the controller
    models it, in closed form (docs/model.md §8): with N = W f_x f_y sigma^ and the
    controller's along, q, g = v_y c - s p (:func:`_moving_entries`), at its measured
    (x, y, d) and nominal f_x, f_y, W, d_y, u = (v, w, w_t) is

        v N   = along T - W f_y q x - g (W f_x y + d d_y f_y)
        T     = W f_x Xbar_2 y / f_y + W f_y x Xbar_1 / f_x + d d_y Xbar_2 - d_y Xbar_3 y
                - (W Xbar_3 / (d f_x f_y)) (f_x^2 f_y^2 + f_x^2 y^2 + f_y^2 x^2)
        w N   = along (f_y / f_x) (x Xbar_3 - d Xbar_1) + d f_y q
        w_t N = along c (d Xbar_2 - Xbar_3 y) - along f_y s Xbar_3 - c d f_y g

    The same reals as adj(B^) z / det B^ (:func:`_feed_forward`), which meets each
    measured coordinate in every cofactor; zeros where the controller's V^ is 0."""
    along, q, g = motion
    if iv.is_zero(along) and iv.is_zero(q) and iv.is_zero(g):
        zero = iv.const(0.0, m)
        return [zero, zero, zero]
    x, y, d = measured
    fx, fy, W, dy = (iv.const(nom[0], m), iv.const(nom[1], m), iv.const(nom[2], m),
                     iv.const(nom[3], m))  # fmt: skip
    x1, x2, x3 = iv.const(xbar[0], m), iv.const(xbar[1], m), iv.const(xbar[2], m)
    c, s = iv.cos(phi_h), iv.sin(phi_h)
    inv_n = iv.recip(iv.mul(iv.mul(iv.mul(W, fx), fy), sig))
    Wfx, Wfy = iv.mul(W, fx), iv.mul(W, fy)
    fxfy = iv.mul(fx, fy)
    quartic = iv.add(iv.add(iv.sqr(fxfy), iv.sqr(iv.mul(fx, y))), iv.sqr(iv.mul(fy, x)))
    T = iv.add(iv.div(iv.mul(iv.mul(Wfx, x2), y), fy), iv.div(iv.mul(iv.mul(Wfy, x), x1), fx))
    T = iv.add(T, iv.sub(iv.mul(iv.mul(d, dy), x2), iv.mul(iv.mul(dy, x3), y)))
    T = iv.sub(T, iv.div(iv.mul(iv.mul(W, x3), quartic), iv.mul(d, fxfy)))
    n1 = iv.sub(iv.mul(along, T), iv.mul(iv.mul(Wfy, q), x))
    n1 = iv.sub(n1, iv.mul(g, iv.add(iv.mul(Wfx, y), iv.mul(iv.mul(d, dy), fy))))
    n2 = iv.mul(iv.div(fy, fx), iv.sub(iv.mul(x, x3), iv.mul(d, x1)))
    n2 = iv.add(iv.mul(along, n2), iv.mul(iv.mul(d, fy), q))
    n3 = iv.mul(c, iv.sub(iv.mul(d, x2), iv.mul(x3, y)))
    n3 = iv.sub(
        iv.mul(along, iv.sub(n3, iv.mul(iv.mul(fy, s), x3))), iv.mul(iv.mul(c, d), iv.mul(fy, g))
    )
    return [iv.mul(n1, inv_n), iv.mul(n2, inv_n), iv.mul(n3, inv_n)]


@iv.jit
def _drift_difference(t, ah, Ch, zlo, zhi, coord, constv, nom, m):
    """(A - A^, C - C^) with the direct perturbations dA, dC: by
    :func:`_moving_difference` for a moving target seen moving, else a - a^ as is."""
    params, dX, measured, estimates, (a, C, _) = t[0], t[5], t[6], t[7], t[9]
    phi_h, theta_h, Vh, V = estimates
    still = iv.is_zero(V[0]) and iv.is_zero(V[1]) and iv.is_zero(V[2])
    if still or (iv.is_zero(Vh[0]) and iv.is_zero(Vh[1]) and iv.is_zero(Vh[2])):
        # A or A^ the exact 0: nothing cancels
        return (iv.sub(a[0], ah[0]), iv.sub(a[1], ah[1]), iv.sub(a[2], ah[2])), (
            iv.sub(C[0], Ch[0]),
            iv.sub(C[1], Ch[1]),
            iv.sub(C[2], Ch[2]),
        )
    head = _slot(HEAD, zlo, zhi, coord, constv, m)
    direction = _slot(DIRECTION, zlo, zhi, coord, constv, m)
    dA1, dA2, dC1, dC2 = _moving_difference(
        (_slot(PHI, zlo, zhi, coord, constv, m), direction, params[0], params[1], params[2]),
        (measured[2], phi_h, iv.const(nom[0], m), iv.const(nom[1], m), iv.const(nom[2], m)),
        (
            iv.neg(dX[2]),  # d = d^ - dX_2
            iv.neg(_slot(TILT, zlo, zhi, coord, constv, m)),  # phi = phi^ - tilt_bias
            head,  # gamma = gamma^ + heading_bias
            _error_of(FX, nom[0], zlo, zhi, coord, constv, m),
            _error_of(FY, nom[1], zlo, zhi, coord, constv, m),
            _error_of(WW, nom[2], zlo, zhi, coord, constv, m),
        ),
        _slot(SPEED, zlo, zhi, coord, constv, m), theta_h,
        _velocity_error(V, zlo, zhi, coord, constv, m), m,
    )  # fmt: skip
    return _perturbed(dA1, dA2, dC1, dC2, zlo, zhi, coord, constv, m)


@iv.jit
def _image_difference(true, est, delta, m):
    """B - B^ (9 entries, row-major) of :func:`_image`'s B, each as a difference (the
    rules of :func:`_moving_difference`): of the size of the errors, where h - B of the
    two wide intervals is of the size of B (e.g. b_12 ~ f_x).

    ``true`` = (x, y, d_x, phi, f_x, f_y, W, d_y), ``est`` the controller's, ``delta``
    = true - est of each, from the error slots.
    """
    xi, yi, dx, phi, fx, fy, W, dy = true
    xm, ym, dm, phi_h, fxn, fyn, Wn, dyn = est
    d_xi, d_yi, d_dx, d_phi, d_fx, d_fy, d_W, d_dy = delta
    c, s = iv.cos(phi), iv.sin(phi)
    c_h = iv.cos(phi_h)
    d_c, d_s = _trig_difference(phi, d_phi, m)
    kx, kx_h = iv.div(dx, W), iv.div(dm, Wn)
    d_kx = _quotient_difference(d_dx, W, dm, Wn, d_W)
    r, r_h = iv.div(fy, fx), iv.div(fyn, fxn)
    d_r = _quotient_difference(d_fy, fx, fyn, fxn, d_fx)
    ky, ky_h = iv.mul(kx, r), iv.mul(kx_h, r_h)
    d_ky = _product_difference(d_kx, r, kx_h, d_r)
    kxf_h, kyf_h = iv.div(kx_h, fxn), iv.div(ky_h, fyn)
    d_kxf = _quotient_difference(d_kx, fx, kx_h, fxn, d_fx)
    d_kyf = _quotient_difference(d_ky, fy, ky_h, fyn, d_fy)
    Y, Y_h = iv.add(yi, iv.mul(ky, dy)), iv.add(ym, iv.mul(ky_h, dyn))
    d_Y = iv.add(d_yi, _product_difference(d_ky, dy, ky_h, d_dy))
    # b11 = (k_x / f_x) x c
    xc, d_xc = iv.mul(xi, c), _product_difference(d_xi, c, xm, d_c)
    b11 = _product_difference(d_kxf, xc, kxf_h, d_xc)
    # b12 = (x^2 / f_x + f_x) c - (f_x / f_y) Y s
    d_x2 = iv.mul(d_xi, iv.add(xi, xm))  # x^2 - x^2^ = (x - x^)(x + x^)
    Q_h = iv.add(iv.div(iv.sqr(xm), fxn), fxn)
    d_Q = iv.add(_quotient_difference(d_x2, fx, iv.sqr(xm), fxn, d_fx), d_fx)
    Ys, d_Ys = iv.mul(Y, s), _product_difference(d_Y, s, Y_h, d_s)
    R_h = iv.div(fxn, fyn)
    d_R = _quotient_difference(d_fx, fy, fxn, fyn, d_fy)
    b12 = iv.sub(_product_difference(d_Q, c, Q_h, d_c), _product_difference(d_R, Ys, R_h, d_Ys))
    # b13 = -x Y / f_y
    d_xY = _product_difference(d_xi, Y, xm, d_Y)
    b13 = iv.neg(_quotient_difference(d_xY, fy, iv.mul(xm, Y_h), fyn, d_fy))
    # t = s + y c / f_y; b21 = k_y t; b22 = (f_y / f_x) x t
    d_yc = _product_difference(d_yi, c, ym, d_c)
    d_t = iv.add(d_s, _quotient_difference(d_yc, fy, iv.mul(ym, c_h), fyn, d_fy))
    t = iv.add(s, iv.div(iv.mul(yi, c), fy))
    b21 = _product_difference(d_ky, t, ky_h, d_t)
    xt, d_xt = iv.mul(xi, t), _product_difference(d_xi, t, xm, d_t)
    b22 = _product_difference(d_r, xt, r_h, d_xt)
    # b23 = -(y^2 / f_y + f_y + (k_y / f_y) y d_y)
    d_y2 = iv.mul(d_yi, iv.add(yi, ym))
    d_ydy = _product_difference(d_yi, dy, ym, d_dy)
    b23 = iv.neg(
        iv.add(
            iv.add(_quotient_difference(d_y2, fy, iv.sqr(ym), fyn, d_fy), d_fy),
            _product_difference(d_kyf, iv.mul(yi, dy), kyf_h, d_ydy),
        )
    )
    # b31 = (k_x / f_x) d c; b32 = x d c / f_x; b33 = -d Y / f_y
    dc, d_dc = iv.mul(dx, c), _product_difference(d_dx, c, dm, d_c)
    b31 = _product_difference(d_kxf, dc, kxf_h, d_dc)
    d_xdc = _product_difference(d_xi, dc, xm, d_dc)
    b32 = _quotient_difference(d_xdc, fx, iv.mul(xm, iv.mul(dm, c_h)), fxn, d_fx)
    d_dY = _product_difference(d_dx, Y, dm, d_Y)
    b33 = iv.neg(_quotient_difference(d_dY, fy, iv.mul(dm, Y_h), fyn, d_fy))
    return (b11, b12, b13, b21, b22, b23, b31, b32, b33)


@iv.jit
def _input_mismatch(b, d_b, D, D_nom, d_D, zlo, zhi, coord, constv, m):
    """B^ - B (row-major) of :func:`_true_input`'s B: -(b - B^) - (B - b), with B - b =
    b rel + abs, and in the turn's column (b (1 + rel) + abs) tau - b = (b rel + abs) tau
    - b d_D / D (tau = D^ / D, D - D^ = d_D)."""
    tau = iv.div(iv.const(D_nom, m), D)
    out = []
    for k in range(9):
        e = iv.const(0.0, m)
        if not _absent(DBR + k, coord, constv):
            e = iv.mul(b[k], _slot(DBR + k, zlo, zhi, coord, constv, m))
        e = _plus(e, DBA + k, zlo, zhi, coord, constv, m)
        if k % 3 == 1:
            e = iv.sub(iv.mul(e, tau), iv.div(iv.mul(b[k], d_D), D))
        out.append(iv.neg(iv.add(d_b[k], e)))
    return out


@iv.jit
def _mismatch_difference(t, zlo, zhi, coord, constv, nom, m):
    """B^ - B on the box (row-major): :func:`_image_difference` and :func:`_input_mismatch`."""
    params, X, dX, (xm, ym, dm), phi_h = t[0], t[3], t[5], t[6], t[7][0]
    fx, fy, W, dy, D = params
    err = []
    for k, slot in enumerate((FX, FY, WW, DY, DD)):  # true - nominal
        err.append(_error_of(slot, nom[k], zlo, zhi, coord, constv, m))
    d_b = _image_difference(
        (X[0], X[1], X[2], _slot(PHI, zlo, zhi, coord, constv, m), fx, fy, W, dy),
        (xm, ym, dm, phi_h, iv.const(nom[0], m), iv.const(nom[1], m), iv.const(nom[2], m),
         iv.const(nom[3], m)),
        (
            iv.neg(dX[0]), iv.neg(dX[1]), iv.neg(dX[2]),  # X = X^ - dX
            iv.neg(_slot(TILT, zlo, zhi, coord, constv, m)),  # phi = phi^ - tilt_bias
            err[0], err[1], err[2], err[3],
        ),
        m,
    )  # fmt: skip
    return _input_mismatch(t[9][2], d_b, D, nom[4], err[4], zlo, zhi, coord, constv, m)


@iv.jit
def _c_norm(t, zlo, zhi, coord, constv, alpha, nom, xbar, m):
    """|c|^2, c = -[(A - A^) Xbar + C - C^] + K dX - (B^ - B) u, u = B^^-1 (A^ Xbar + C^
    + K dX) (:func:`_feed_forward`): the same reals as :func:`_c_squared`
    (E = (B^ - B) B^^-1), with A - A^ and C - C^ as differences
    (:func:`_drift_difference`) and E met through one u."""
    dX, measured, estimates, sig = t[5], t[6], t[7], t[8]
    ah, h, Ch, motion = _estimated_model(measured, estimates, nom, zlo, zhi, coord, constv, m)
    dB = _mismatch_difference(t, zlo, zhi, coord, constv, nom, m)
    dA, dC = _drift_difference(t, ah, Ch, zlo, zhi, coord, constv, nom, m)
    # u = B^^-1 (A^ Xbar + C^) in closed form, + B^^-1 K dX where there is a dX
    u = _following(measured, estimates[0], motion, sig, nom, xbar, m)
    k, z = [], []
    for j in range(3):
        k.append(iv.add(ah[j], iv.const(alpha[j], m)))
        z.append(iv.mul(k[j], dX[j]))
    if not (iv.is_zero(dX[0]) and iv.is_zero(dX[1]) and iv.is_zero(dX[2])):
        fyn, Wn = iv.const(nom[1], m), iv.const(nom[2], m)
        u_dX = _feed_forward(h, measured[2], sig, Wn, fyn, z, m)
        u = [iv.add(u[0], u_dX[0]), iv.add(u[1], u_dX[1]), iv.add(u[2], u_dX[2])]
    c = []
    for i in range(3):
        ci = iv.neg(iv.add(iv.mul(dA[i], iv.const(xbar[i], m)), dC[i]))
        if not iv.is_zero(dX[i]):
            ci = iv.add(ci, iv.mul(k[i], dX[i]))
        for j in range(3):
            ci = iv.sub(ci, iv.mul(dB[3 * i + j], u[j]))
        c.append(ci)
    q = iv.add(iv.add(iv.sqr(c[0]), iv.sqr(c[1])), iv.sqr(c[2]))
    q[1, 0] = min(q[1, 0], _norm_upper(c, zlo, zhi))  # both sound: the least
    return q


@iv.jit
def _norm_upper(c, zlo, zhi):
    """sup |c|^2 over the box <= sum_i max c_i^2 over c_i's own range (:func:`_range`:
    natural, cut by the slope form): the square of a number meets its natural range, so
    sum c_i^2's enclosure keeps each c_i's dependency that the slope form removes."""
    upper = 0.0
    for i in range(len(c)):
        a, b = _range(c[i], zlo, zhi)
        r = max(abs(a), abs(b))
        upper = iv._up(upper + iv._up_u(r * r))
    return upper


@iv.jit
def _enclose(zlo, zhi, m, face_n, face_m, kind, coord, constv, alpha, nom, xbar, geom):
    """The value of one kind on the box [zlo, zhi], and whether the box is in the region.

    ``nom`` = (fx, fy, W, dy, D) of the controller; ``geom`` = (radius^2 or
    -1, box lower corner (3), box upper corner (3), sigma_min, the command
    error e (3), which only the rate kinds read).
    Returns ``(q, status)``: q of shape (2, m); status 0 (wholly outside the
    region), 1 (partly) or 2 (wholly inside). The ``sym`` kind (1) is bounded by
    :func:`_bound_sym` from :func:`_sym_entries`; here it gives the ratio (the
    value at a direction n, a lower bound of lambda_max(sym M)).
    """
    t = _true_side(zlo, zhi, m, face_n, coord, constv, nom, xbar, geom)
    params, rho, n, X, _, dX, measured, estimates, sig, drift, x_status, status = t
    a, C, b = drift
    if kind >= _STANDING:  # X'_i = A_i X_i + C_i with u = 0; the controller plays no part
        i = (kind - _STANDING) // 2
        rate = iv.add(iv.mul(a[i], X[i]), C[i])
        return (rate if (kind - _STANDING) % 2 == 0 else iv.neg(rate)), x_status
    if kind == 2:
        return _c_norm(t, zlo, zhi, coord, constv, alpha, nom, xbar, m), status
    dB = _mismatch_difference(t, zlo, zhi, coord, constv, nom, m)
    Bt, ah, Ch, E = _controller_side(
        params, measured, estimates, sig, b, dB, nom, zlo, zhi, coord, constv, m
    )
    if kind >= _RATE:
        return _rate(kind, rho, n, a, C, ah, Ch, E, Bt, dX, alpha, xbar, geom, m), status
    M = _loop_matrix(kind, a, ah, E, alpha, m)
    return _quadratic(M, n[0], n[1], n[2], m), status


@iv.jit
def _sym_entries(zlo, zhi, m, face_n, coord, constv, alpha, nom, xbar, geom):
    """The loop matrix M on the box, as 9 entries (row-major), and the box's status.

    sym M has the entries M_ii and (M_ij + M_ji) / 2 (:func:`_sym_matrix`).
    """
    t = _true_side(zlo, zhi, m, face_n, coord, constv, nom, xbar, geom)
    params, measured, estimates, sig, (a, _, b), status = t[0], t[6], t[7], t[8], t[9], t[11]
    dB = _mismatch_difference(t, zlo, zhi, coord, constv, nom, m)
    _, ah, _, E = _controller_side(
        params, measured, estimates, sig, b, dB, nom, zlo, zhi, coord, constv, m
    )
    return _loop_matrix(0, a, ah, E, alpha, m), status


@iv.jit
def _sym_matrix(M, m):
    """sym M = (M + M') / 2 as its 6 entries S_00, S_11, S_22, S_01, S_02, S_12."""
    half = iv.const(0.5, m)
    return (
        M[0], M[4], M[8],
        iv.mul(iv.add(M[1], M[3]), half),
        iv.mul(iv.add(M[2], M[6]), half),
        iv.mul(iv.add(M[5], M[7]), half),
    )  # fmt: skip


@iv.jit
def _mean_value(upper, q, lo, hi, centre):
    """upper + sup grad(box) . (box - centre): the mean-value form's bound about a point
    of the box at which the value is at most ``upper``."""
    for j in range(lo.shape[0]):
        if hi[j] > lo[j]:
            w_lo = iv._dn(lo[j] - centre[j])
            w_hi = iv._up(hi[j] - centre[j])
            upper = iv._up(upper + iv._mul_iv(q[0, 1 + j], q[1, 1 + j], w_lo, w_hi)[1])
    return upper


@iv.jit
def _slope_form(q, lo, hi):
    """f(c) + sup s(box) . (box - c): the slope form's bound about the box's midpoint c
    (rows 2 and 3 of q: :mod:`robustvt.analysis.intervals`); inf where q has none."""
    if q.shape[0] < 4:
        return np.inf
    upper = q[3, 0]
    for j in range(lo.shape[0]):
        if hi[j] > lo[j]:
            c = iv.midpoint(lo[j], hi[j])  # the centre iv.var took
            w_lo = iv._dn(lo[j] - c)
            w_hi = iv._up(hi[j] - c)
            upper = iv._up(upper + iv._mul_iv(q[2, 1 + j], q[3, 1 + j], w_lo, w_hi)[1])
    return upper if upper == upper else np.inf


# --- lambda_max(sym M) over a box: the symmetric interval matrix ------------------


@iv.jit
def _range(q, lo, hi):
    """An enclosure of the number q over the box [lo, hi]: its natural enclosure, cut
    by its slope form's f(c) + s(box) (box - c) about the midpoint c (both sound)."""
    a, b = q[0, 0], q[1, 0]
    if q.shape[0] < 4:
        return a, b
    slo, shi = q[2, 0], q[3, 0]
    for j in range(lo.shape[0]):
        if hi[j] > lo[j]:
            c = iv.midpoint(lo[j], hi[j])  # iv.var's centre
            p_lo, p_hi = iv._mul_iv(q[2, 1 + j], q[3, 1 + j], iv._dn(lo[j] - c), iv._up(hi[j] - c))
            slo, shi = iv._dn(slo + p_lo), iv._up(shi + p_hi)
    if slo == slo:
        a = max(a, slo)
    if shi == shi:
        b = min(b, shi)
    return a, b


@iv.jit
def _top_eigenvalue(s00, s11, s22, s01, s02, s12):
    """The largest eigenvalue of a symmetric 3 x 3 matrix, in floats (Smith's closed form:
    an estimate, made sound by :func:`_lambda_max_upper`)."""
    p1 = s01 * s01 + s02 * s02 + s12 * s12
    q = (s00 + s11 + s22) / 3.0
    p2 = (s00 - q) ** 2 + (s11 - q) ** 2 + (s22 - q) ** 2 + 2.0 * p1
    p = np.sqrt(p2 / 6.0)
    if not p > 0.0:
        return q
    b00, b11, b22 = (s00 - q) / p, (s11 - q) / p, (s22 - q) / p
    b01, b02, b12 = s01 / p, s02 / p, s12 / p
    r = 0.5 * (b00 * (b11 * b22 - b12 * b12) - b01 * (b01 * b22 - b12 * b02)
               + b02 * (b01 * b12 - b11 * b02))  # fmt: skip
    r = min(max(r, -1.0), 1.0)
    # (about half the digits where two eigenvalues meet, r near -1: the margin grows there)
    return q + 2.0 * p * np.cos(np.arccos(r) / 3.0)


@iv.jit
def _top_eigenvector(s00, s11, s22, s01, s02, s12):
    """A float eigenvector of the largest eigenvalue (any vector is sound where it is used:
    a Rayleigh quotient is at most lambda_max)."""
    lam = _top_eigenvalue(s00, s11, s22, s01, s02, s12)
    r = np.array([[s00 - lam, s01, s02], [s01, s11 - lam, s12], [s02, s12, s22 - lam]])
    best, v = 0.0, np.array([1.0, 0.0, 0.0])
    for a, b in ((0, 1), (0, 2), (1, 2)):  # the largest cross product of two rows
        c = np.empty(3)
        c[0] = r[a, 1] * r[b, 2] - r[a, 2] * r[b, 1]
        c[1] = r[a, 2] * r[b, 0] - r[a, 0] * r[b, 2]
        c[2] = r[a, 0] * r[b, 1] - r[a, 1] * r[b, 0]
        size = c[0] * c[0] + c[1] * c[1] + c[2] * c[2]
        if size > best:
            best, v = size, c / np.sqrt(size)
    return v


@iv.jit
def _isub(a, b):
    """a - b for intervals given as (lo, hi), outward."""
    return iv._dn(a[0] - b[1]), iv._up(a[1] - b[0])


@iv.jit
def _imul(a, b):
    """a b for intervals given as (lo, hi), outward."""
    return iv._mul_iv(a[0], a[1], b[0], b[1])


@iv.jit
def _positive_definite(b00, b11, b22, b01, b02, b12):
    """Whether mu I - S is proved positive definite, its entries given as intervals
    (lo, hi): Sylvester's leading minors, outward-rounded, all above 0."""
    if not b00[0] > 0.0:
        return False
    if not iv._dn(_imul(b00, b11)[0] - _imul(b01, b01)[1]) > 0.0:
        return False
    # det = b00 (b11 b22 - b12^2) - b01 (b01 b22 - b12 b02) + b02 (b01 b12 - b11 b02)
    c0 = _isub(_imul(b11, b22), _imul(b12, b12))
    c1 = _isub(_imul(b01, b22), _imul(b12, b02))
    c2 = _isub(_imul(b01, b12), _imul(b11, b02))
    t0, t1, t2 = _imul(b00, c0), _imul(b01, c1), _imul(b02, c2)
    det_lo = iv._dn(iv._dn(t0[0] - t1[1]) + t2[0])
    return det_lo > 0.0


@iv.jit
def _lambda_max_upper(s00, s11, s22, s01, s02, s12):
    """A sound upper bound of lambda_max of a symmetric 3 x 3 matrix of floats.

    mu = the float eigenvalue plus a margin, where mu I - S is proved positive definite
    (:func:`_positive_definite`); else Gershgorin's max_i S_ii + sum_j |S_ij|, rounded up.
    """
    gersh = max(
        iv._up(iv._up(s00 + abs(s01)) + abs(s02)),
        max(iv._up(iv._up(s11 + abs(s01)) + abs(s12)), iv._up(iv._up(s22 + abs(s02)) + abs(s12))),
    )
    if not gersh < np.inf:
        return np.inf
    scale = max(max(abs(s00), abs(s11)), max(max(abs(s22), abs(s01)), max(abs(s02), abs(s12))))
    lam = _top_eigenvalue(s00, s11, s22, s01, s02, s12)
    delta = 1e-10 * scale + 1e-300
    for _ in range(5):  # a margin above the float eigenvalue's error, 10x each try
        mu = iv._up(lam + delta)
        if not mu < gersh:
            break
        off = (-s01, -s01), (-s02, -s02), (-s12, -s12)
        if _positive_definite(
            (iv._dn(mu - s00), iv._up(mu - s00)), (iv._dn(mu - s11), iv._up(mu - s11)),
            (iv._dn(mu - s22), iv._up(mu - s22)), off[0], off[1], off[2],
        ):  # fmt: skip
            return mu
        delta *= 10.0
    return gersh


@iv.jit
def _hertz_upper(lo, hi):
    """A sound upper bound of lambda_max over the symmetric interval matrix [lo, hi]
    (entries S_00, S_11, S_22, S_01, S_02, S_12).

    For a unit v, v' S v <= sum_i hi_ii v_i^2 + 2 sum_{i<j} (hi_ij if v_i v_j >= 0, else
    lo_ij) v_i v_j = v' S_z v, z = sign(v): so lambda_max(S) <= max_z lambda_max(S_z) over
    the 4 sign vectors z = (1, +-1, +-1) (z and -z give the same S_z; Hertz 1992: the
    bound is attained).
    """
    upper = -np.inf
    for z1 in (1.0, -1.0):
        for z2 in (1.0, -1.0):
            s01 = hi[3] if z1 > 0 else lo[3]
            s02 = hi[4] if z2 > 0 else lo[4]
            s12 = hi[5] if z1 * z2 > 0 else lo[5]
            upper = max(upper, _lambda_max_upper(hi[0], hi[1], hi[2], s01, s02, s12))
    return upper


@iv.jit
def _bound_sym(zlo, zhi, m, face_n, coord, constv, alpha, nom, xbar, geom, out, grad, where):
    """One box of ``sym``: out, grad and where as :func:`_evaluate_loop` fills them.

    The upper bound is :func:`_hertz_upper` of sym M's entries over the box (each the
    natural enclosure cut by its slope form); the lower bound the Rayleigh quotient
    v' M v / |v|^2 at the box's midpoint, in intervals (at most lambda_max there), v the
    float top eigenvector. ``grad`` is [-g, g], g_j the largest row sum of |dS / dz_j|
    over the box: lambda_max is Lipschitz with |d lambda_max| <= |dS|_2 <= g |dz_j|, so
    it encloses its generalized gradient; the split rule reads it (never one-signed:
    no monotonicity collapse, a derivative matrix of both signs proves none). (The
    first-order change sum_ik |v_i v_k| |dS_ik / dz_j| at the top vertex matrix's
    eigenvector v split no better: 2% at the same 212,288 boxes on paper_static.)
    """
    M, status = _sym_entries(zlo, zhi, m, face_n, coord, constv, alpha, nom, xbar, geom)
    S = _sym_matrix(M, m)
    d = zlo.shape[0]
    centre = iv.midpoint(zlo, zhi)
    out[2] = status
    where[:] = centre
    if status == 0:
        out[0], out[1], out[3] = -np.inf, -np.inf, 0
        grad[:, :] = 0.0
        return
    lo6, hi6 = np.empty(6), np.empty(6)
    for k in range(6):
        lo6[k], hi6[k] = _range(S[k], zlo, zhi)
    upper = _hertz_upper(lo6, hi6)
    # |d lambda_max / dz_j| <= |dS / dz_j|_2 <= its largest row sum of |entries| (Weyl)
    rows = np.empty(3)
    for j in range(d):
        rows[:] = 0.0
        for k, i, l in ((0, 0, 0), (1, 1, 1), (2, 2, 2), (3, 0, 1), (4, 0, 2), (5, 1, 2)):
            e = max(abs(S[k][0, 1 + j]), abs(S[k][1, 1 + j]))
            rows[i] += e
            if i != l:
                rows[l] += e
        g = rows.max()
        g = g if g == g else np.inf
        grad[0, j], grad[1, j] = -g, g
    Mc, centre_status = _sym_entries(
        centre, centre, 1, face_n, coord, constv, alpha, nom, xbar, geom
    )
    Sc = _sym_matrix(Mc, 1)
    c6 = np.empty(6)
    for k in range(6):
        c6[k] = 0.5 * (Sc[k][0, 0] + Sc[k][1, 0])
    vc = _top_eigenvector(c6[0], c6[1], c6[2], c6[3], c6[4], c6[5])
    lower = _quadratic(Mc, iv.const(vc[0], 1), iv.const(vc[1], 1), iv.const(vc[2], 1), 1)[0, 0]
    out[0] = upper if upper == upper else np.inf
    out[1] = lower if lower == lower else -np.inf
    out[3] = centre_status


@iv.jit
def _baumann_centre(q, lo, hi):
    """The point of the box about which the mean-value form's upper bound is least.

    Per coordinate, sup over g in [g_lo, g_hi], z in [lo, hi] of g (z - c) is
    max(g_hi (hi - c), g_lo (lo - c)) where g_lo < 0 < g_hi, least at
    c = (g_hi hi - g_lo lo) / (g_hi - g_lo) (Baumann's centre, a point of [lo, hi]);
    at hi where g_lo >= 0, at lo where g_hi <= 0; the midpoint where the gradient is
    unbounded. Any point of the box is sound: the choice only makes the bound tighter.
    """
    d = lo.shape[0]
    c = 0.5 * (lo + hi)
    for j in range(d):
        g_lo, g_hi = q[0, 1 + j], q[1, 1 + j]
        if not (np.isfinite(g_lo) and np.isfinite(g_hi)) or not hi[j] > lo[j]:
            continue
        if g_lo >= 0.0:
            c[j] = hi[j]
        elif g_hi <= 0.0:
            c[j] = lo[j]
        else:
            c[j] = min(max((g_hi * hi[j] - g_lo * lo[j]) / (g_hi - g_lo), lo[j]), hi[j])
    return c


def _evaluate_loop(
    lo, hi, face, kind, coord, constv, alpha, nom, xbar, geom, slopes, out, grad, where
):
    """Bound every box: out[:, 0] upper bound, 1 lower bound at the box's centre
    (:func:`_baumann_centre`, written to ``where``; valid only where out[:, 3] is 2),
    2 status of the box, 3 status of the centre; grad[:, 0] and grad[:, 1] enclose
    the gradient over the box. With ``slopes`` the upper bound is also the slope
    form's (:func:`_slope_form`) where that is tighter."""
    d = lo.shape[1]
    m = -(d + 1) if slopes else d + 1  # m < 0: numbers carry the slope form too
    for b in numba.prange(lo.shape[0]):
        if kind == 1:  # lambda_max(sym M): the symmetric interval matrix's bound
            _bound_sym(lo[b], hi[b], m, face[b, 0], coord, constv, alpha, nom, xbar, geom,
                       out[b], grad[b], where[b])  # fmt: skip
            continue
        q, status = _enclose(
            lo[b], hi[b], m, face[b, 0], face[b, 1], kind, coord, constv, alpha, nom, xbar, geom
        )
        out[b, 2] = status
        for j in range(d):
            grad[b, 0, j] = q[0, 1 + j]
            grad[b, 1, j] = q[1, 1 + j]
        if status == 0:
            out[b, 0] = -np.inf
            out[b, 1] = -np.inf
            out[b, 3] = 0
            where[b] = 0.5 * (lo[b] + hi[b])
            continue
        centre = _baumann_centre(q, lo[b], hi[b])
        where[b] = centre
        qc, centre_status = _enclose(
            centre, centre, 1, face[b, 0], face[b, 1], kind, coord, constv, alpha, nom, xbar, geom
        )
        upper = min(q[1, 0], _mean_value(qc[1, 0], q, lo[b], hi[b], centre))
        upper = min(upper, _slope_form(q, lo[b], hi[b]))
        lower = qc[0, 0]
        if kind == 2:  # |c| from |c|^2
            root = np.sqrt(max(upper, 0.0))
            upper = root if root == 0.0 else iv._up_u(root)  # sqrt(0) = 0 exactly
            lower = iv._dn_u(np.sqrt(lower)) if lower > 0 else 0.0
        out[b, 0] = upper if upper == upper else np.inf
        out[b, 1] = lower if lower == lower else -np.inf
        out[b, 3] = centre_status


# One build for every batch: a small one runs it on one thread (:func:`threads`), so that a
# first run compiles this, the largest kernel, once and not again as a serial copy.
_evaluate_parallel = numba.njit(parallel=True, cache=True, error_model="numpy")(_evaluate_loop)
#: Boxes per chunk of the parallel kernel's loop, handed to whichever thread is free.
CHUNK = 16
#: Boxes below which a batch runs on one thread: waking the pool costs milliseconds.
SERIAL_BELOW = 256


@contextmanager
def threads(boxes: int):
    """numba's threads for a batch of ``boxes``: one below :data:`SERIAL_BELOW`, else all.

    The setting is numba's, per calling thread, and is restored on exit.
    """
    before = numba.get_num_threads()
    numba.set_num_threads(1 if boxes < SERIAL_BELOW else before)
    try:
        yield
    finally:
        numba.set_num_threads(before)
