"""Sound upper bounds of C_M, C_M^sym, C_N and the Lyapunov excess, by branch and bound.

The analysis of :mod:`robustvt.analysis.constants` finds *lower* bounds of each
supremum (the best value sampled or searched). This module proves the other
side: an upper bound that no point of the study's region exceeds, whatever
the floating-point rounding. Over a box of the uncertain quantities and the
states, :mod:`robustvt.analysis.intervals` encloses the value and its gradient; the
bound of a box is the tighter of the natural enclosure and the mean-value
form f(c) + grad f(box) . (box - c), taken about Baumann's centre c (the
point of the box that makes its linear term least: the corner where a
monotone coordinate is largest), where the box's lower bound is evaluated
too. Boxes are processed best first, in
batches, compiled and parallel: a box whose bound cannot beat the best lower
bound is pruned; a box wholly inside the region on which the value is
monotone in a coordinate collapses to the face where it is largest; any
other is split in two along the coordinate that contributes most to its
overestimate. The upper bound at any moment is the largest bound of the
boxes left (or the pruning threshold), so the result is anytime.

States are written as X = Xbar - rho n with n on a face of the cube
[-1, 1]^3 (|n|_inf = 1) and rho >= 0: every state of the ball |Xe| <= radius
has such a form, and the ratio Xe' M Xe / |Xe|^2 = n' M n / |n|^2 has no 0/0
at Xe = 0. lambda_max(sym M) is the supremum of m' M m / |m|^2 over a second
direction m, which joins the box. Boxes that leave the region (the ball, the
clipping box and the image, the singularity guard) are dropped when wholly
outside and bounded whole otherwise: a superset, so still sound.

Kinds (as :class:`robustvt.analysis.constants.DeficitTerms` computes them):

- ``ratio``: Xe' M Xe / |Xe|^2, supremum C_M;
- ``sym``: lambda_max(sym M), supremum C_M^sym;
- ``c_norm``: |c|, supremum C_N;
- ``excess``: Xe' (M - diag(alpha)) Xe / |Xe|^2, whose supremum below 0
  proves V' <= excess |Xe|^2 < 0 (wherever c = 0), the direct decay condition;
- ``rate+[i]``, ``rate-[i]``: +-X_i' + sum_j |B_ij| e_j under the law (e the
  quantizer's and deadband's command error), and ``standing+[i]``,
  ``standing-[i]``: +-X_i' with u = 0, which prove a latency's delay box
  (:func:`robustvt.analysis.latency.prove_rate`, docs/model.md §11).

The controller measures X^ = (x + dx, y + dy, (d_x + dd)(1 + width.rel) +
width.abs), dX the latency's ``delay`` (zero without latency), and computes
its model at X^; the region is the true X's. A delay box from a rate found
(not proved) admits no bound of the constants: :class:`Problem` refuses it.
"""

from __future__ import annotations

import time
import types
from dataclasses import dataclass, field

import numba
import numpy as np

from robustvt.analysis import intervals as iv
from robustvt.errors import InputError
from robustvt.model.quantities import REGISTRY, columns
from robustvt.study.space import Samples, Space

__all__ = [
    "ALL_KINDS", "KINDS", "RATE_KINDS", "STANDING_KINDS", "Problem", "SupremumBound",
    "bound_supremum", "prove",
]  # fmt: skip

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
def _entries(xi, yi, dx, phi, theta, vx, vy, vz, fx, fy, W, dy):
    """The interval extension of model.interaction_entries, operation by operation."""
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
    b = (b11, b12, b13, b21, b22, b23, b31, b32, b33)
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
def _enclose(zlo, zhi, m, face_n, face_m, kind, coord, constv, alpha, nom, xbar, geom):
    """The value of one kind on the box [zlo, zhi], and whether the box is in the region.

    ``nom`` = (fx, fy, W, dy, D) of the controller; ``geom`` = (radius^2 or
    -1, box lower corner (3), box upper corner (3), sigma_min, the command
    error e (3), which only the rate kinds read).
    Returns ``(q, status)``: q of shape (2, m); status 0 (wholly outside the
    region), 1 (partly) or 2 (wholly inside).
    """
    one = iv.const(1.0, m)
    fx = _param(FX, nom[0], zlo, zhi, coord, constv, m)
    fy = _param(FY, nom[1], zlo, zhi, coord, constv, m)
    W = _param(WW, nom[2], zlo, zhi, coord, constv, m)
    dy = _param(DY, nom[3], zlo, zhi, coord, constv, m)
    D = _param(DD, nom[4], zlo, zhi, coord, constv, m)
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
    # what the controller measures and estimates: the latency's delay, then the width error
    # (docs/model.md §11), X^ = (x + dx, y + dy, (d + dd)(1 + e_rel) + e_abs); the
    # measurement error dX = X^ - X apart from X (no dependency)
    w_rel = _slot(WIDTH, zlo, zhi, coord, constv, m)
    dX2 = iv.const(0.0, m)
    if not _absent(WIDTH, coord, constv):
        dX2 = iv.mul(X[2], w_rel)
    dX2 = _plus(dX2, WIDTH + 1, zlo, zhi, coord, constv, m)
    delayed = False
    for k in range(DELAY0, DELAY0 + 3):
        delayed = delayed or coord[k] >= 0 or constv[k] != 0.0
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
    phi_h = iv.add(phi, _slot(TILT, zlo, zhi, coord, constv, m))
    theta_h = iv.add(theta, _slot(HEAD, zlo, zhi, coord, constv, m))
    Vh = (
        _scaled(V[0], VREL, VABS, zlo, zhi, coord, constv, m),
        _scaled(V[1], VREL + 1, VABS + 1, zlo, zhi, coord, constv, m),
        _scaled(V[2], VREL + 2, VABS + 2, zlo, zhi, coord, constv, m),
    )
    fxn, fyn = iv.const(nom[0], m), iv.const(nom[1], m)
    Wn, dyn = iv.const(nom[2], m), iv.const(nom[3], m)

    # is the box in the region? (values only)
    status = 2
    if geom[0] >= 0.0:
        r2 = iv.mul(iv.sqr(rho), iv.add(iv.add(iv.sqr(n0), iv.sqr(n1)), iv.sqr(n2)))
        status = min(status, _status(-r2[1, 0], -r2[0, 0], -geom[0], -geom[0]))
    for j in range(3):
        status = min(status, _status(X[j][0, 0], X[j][1, 0], geom[1 + j], geom[1 + j]))
        status = min(status, _status(-X[j][1, 0], -X[j][0, 0], -geom[4 + j], -geom[4 + j]))
    x_status = status  # the true state alone: where the robot standing may be
    status = min(status, _status(dm[0, 0], dm[1, 0], 0.0, 5e-324))
    Yh = iv.add(ym, iv.div(iv.mul(iv.mul(dm, fyn), dyn), iv.mul(fxn, Wn)))
    sig = iv.sub(iv.cos(phi_h), iv.div(iv.mul(Yh, iv.sin(phi_h)), fyn))
    smin = geom[7]
    if sig[0, 0] >= smin or sig[1, 0] <= -smin:
        s_status = 2
    elif sig[0, 0] > -smin and sig[1, 0] < smin:
        s_status = 0
    else:
        s_status = 1
    status = min(status, s_status)
    # the value is computed even outside the region: the mean-value form needs it at the midpoint

    # the true model, with the direct perturbations; the robot turns at w D^ / D
    A1, A2, b, C1, C2 = _entries(X[0], X[1], X[2], phi, theta, V[0], V[1], V[2], fx, fy, W, dy)
    a0 = _plus(A1, DA, zlo, zhi, coord, constv, m)
    a = (a0, _plus(A2, DA + 1, zlo, zhi, coord, constv, m), a0)
    C = (
        _plus(C1, DC, zlo, zhi, coord, constv, m),
        _plus(C2, DC + 1, zlo, zhi, coord, constv, m),
        _slot(DC + 2, zlo, zhi, coord, constv, m),
    )
    if kind >= _STANDING:  # X'_i = A_i X_i + C_i with u = 0; the controller plays no part
        i = (kind - _STANDING) // 2
        rate = iv.add(iv.mul(a[i], X[i]), C[i])
        return (rate if (kind - _STANDING) % 2 == 0 else iv.neg(rate)), x_status
    turn = iv.div(iv.const(nom[4], m), D)
    Bt = []
    for k in range(9):
        e = _scaled(b[k], DBR + k, DBA + k, zlo, zhi, coord, constv, m)
        Bt.append(iv.mul(e, turn) if k % 3 == 1 else e)
    # the controller's model
    Ah1, Ah2, h, Ch1, Ch2 = _entries(
        xm, ym, dm, phi_h, theta_h, Vh[0], Vh[1], Vh[2], fxn, fyn, Wn, dyn
    )
    ah = (Ah1, Ah2, Ah1)
    Ch = (Ch1, Ch2, iv.const(0.0, m))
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
    # E = I - B B^^-1 = (B^ - B) B^^-1: no cancellation against I, so a far tighter enclosure
    E = []
    for i in range(3):
        dB0 = iv.sub(h[3 * i], Bt[3 * i])
        dB1 = iv.sub(h[3 * i + 1], Bt[3 * i + 1])
        dB2 = iv.sub(h[3 * i + 2], Bt[3 * i + 2])
        for j in range(3):
            p = iv.add(
                iv.add(iv.mul(dB0, adj[j]), iv.mul(dB1, adj[3 + j])), iv.mul(dB2, adj[6 + j])
            )
            E.append(iv.mul(p, inv_det))

    if kind >= _RATE:  # s X'_i + sum_j |B_ij| e_j, X' = A X + B u + C under the law
        # B u = (I - E) w, w = K (Xe - dX) - A^ Xbar - C^ (u = B^^-1 w), so X'_i =
        # (A - A^)_i Xbar_i + C_i - C^_i + (K_i - A_i) Xe_i - K_i dX_i - sum_j E_ij w_j:
        # X' = diag(alpha) Xe - M Xe - c, each E_ij met once
        i = (kind - _RATE) // 2
        Xe = (iv.mul(rho, n0), iv.mul(rho, n1), iv.mul(rho, n2))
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
        return rate, status

    if kind == 2:  # |c|^2, c = -[(A - A^) Xbar + C - C^ + E (A^ Xbar + C^)] + (I - E) K dX
        q = iv.const(0.0, m)
        for i in range(3):
            ci = iv.neg(
                iv.add(iv.mul(iv.sub(a[i], ah[i]), iv.const(xbar[i], m)), iv.sub(C[i], Ch[i]))
            )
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
        return q, status

    # M = (A - A^) + E K, K = diag(A^ + alpha); the excess subtracts diag(alpha)
    M = []
    for i in range(3):
        for j in range(3):
            mij = iv.mul(E[3 * i + j], iv.add(ah[j], iv.const(alpha[j], m)))
            if i == j:
                mij = iv.add(mij, iv.sub(a[i], ah[i]))
                if kind == 3:
                    mij = iv.sub(mij, iv.const(alpha[i], m))
            M.append(mij)
    M = (M[0], M[1], M[2], M[3], M[4], M[5], M[6], M[7], M[8])
    if kind == 1:
        m0, m1, m2 = _face(
            face_m,
            _slot(M0, zlo, zhi, coord, constv, m),
            _slot(M0 + 1, zlo, zhi, coord, constv, m),
            m,
        )
        return _quadratic(M, m0, m1, m2, m), status
    return _quadratic(M, n[0], n[1], n[2], m), status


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


def _evaluate_loop(lo, hi, face, kind, coord, constv, alpha, nom, xbar, geom, out, grad, where):
    """Bound every box: out[:, 0] upper bound, 1 lower bound at the box's centre
    (:func:`_baumann_centre`, written to ``where``; valid only where out[:, 3] is 2),
    2 status of the box, 3 status of the centre; grad[:, 0] and grad[:, 1] enclose
    the gradient over the box."""
    d = lo.shape[1]
    for b in numba.prange(lo.shape[0]):
        q, status = _enclose(
            lo[b], hi[b], d + 1, face[b, 0], face[b, 1], kind, coord, constv, alpha, nom, xbar, geom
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
        lower = qc[0, 0]
        if kind == 2:  # |c| from |c|^2
            root = np.sqrt(max(upper, 0.0))
            upper = root if root == 0.0 else iv._up_u(root)  # sqrt(0) = 0 exactly
            lower = iv._dn_u(np.sqrt(lower)) if lower > 0 else 0.0
        out[b, 0] = upper if upper == upper else np.inf
        out[b, 1] = lower if lower == lower else -np.inf
        out[b, 3] = centre_status


_evaluate_parallel = numba.njit(parallel=True, cache=True, error_model="numpy")(_evaluate_loop)
# waking the thread pool costs milliseconds: small batches run serially
_evaluate_serial = numba.njit(cache=True, error_model="numpy")(
    types.FunctionType(_evaluate_loop.__code__, _evaluate_loop.__globals__, "_evaluate_serial")
)


# --- the problem --------------------------------------------------------------


@dataclass(frozen=True)
class Problem:
    """One supremum over a study's region, as a box of named coordinates.

    Parameters
    ----------
    space : Space
        The study's uncertain quantities and states.
    alpha : array_like, shape (3,)
        Gains, 1/s.
    kind : str
        One of :data:`KINDS` (the constants), :data:`RATE_KINDS` (``rate+[i]``,
        ``rate-[i]``: +-X'_i + sum_j |B_ij| e_j under the law, px/s, e the
        command error of :func:`robustvt.analysis.latency.command_error`) or
        :data:`STANDING_KINDS` (``standing+[i]``, ``standing-[i]``: +-X'_i with
        u = 0, the region the true state's alone).

    Attributes
    ----------
    names : tuple of str
        Coordinate names: uncertain quantities as in :class:`Space`
        (``fx.rel``, ``velocity.rel[0]``, ...), then ``phi``, ``theta`` (only
        where the target moves or V^ has an absolute error: else it changes
        nothing), ``speed``, ``direction``, ``rho`` (|Xe|_inf, px), ``n[0]``, ``n[1]``
        (the direction of Xe on a cube face), and for ``sym`` ``m[0]``, ``m[1]``.
    lower, upper : ndarray, shape (d,)
        The box.
    faces : ndarray of int, shape (k, 2)
        The cube faces (of n, and of m for ``sym``) the box is split into at the start.
    """

    space: Space
    alpha: np.ndarray
    kind: str
    names: tuple = field(init=False)
    lower: np.ndarray = field(init=False)
    upper: np.ndarray = field(init=False)
    faces: np.ndarray = field(init=False)
    coord: np.ndarray = field(init=False, repr=False)
    constv: np.ndarray = field(init=False, repr=False)
    geom: np.ndarray = field(init=False, repr=False)
    rho_cap: np.ndarray = field(init=False, repr=False)
    state_axes: np.ndarray = field(init=False, repr=False)
    free_axes: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        if self.kind not in ALL_KINDS:
            raise InputError(f"kind: expected one of {', '.join(ALL_KINDS)}, got {self.kind!r}")
        space = self.space
        study = space.study
        if study.robot.latency_max > 0:
            # the latency enters as a delay box sized by its rate (latency.with_latency)
            raise InputError(
                "robot.latency: a proof covers the latency through its delay box; analyse the "
                "study (analysis.constants.analyse, prove=True), which sizes and proves the box"
            )
        if study._delay_box == "found" and self.kind in KINDS:  # (the rate kinds prove it)
            # a box from a sampled rate: a bound over it would rest on a value found
            raise InputError(
                "robot.latency: its delay box rests on a rate found (a lower bound of the "
                "supremum), not proved, so there is no proof over it; drop --prove (set "
                "analysis.prove_boxes = 0 for robustvt run): the values found stand, as lower "
                "bounds"
            )
        coord = np.full(len(SLOTS), -1, dtype=np.int64)
        constv = np.zeros(len(SLOTS))
        names, lo, hi = [], [], []

        def add(slot, a, b):
            if b > a:
                coord[_S[slot]] = len(names)
                names.append(slot)
                lo.append(float(a))
                hi.append(float(b))
            else:
                constv[_S[slot]] = a

        for name, kinds in study.uncertainty.intervals().items():
            for rel_or_abs, (err_lo, err_hi) in kinds.items():
                for slot, lo_j, hi_j in zip(
                    slot_names(name, rel_or_abs, len(err_lo)), err_lo, err_hi, strict=True
                ):
                    add(slot, lo_j, hi_j)  # an interval of zero width: a constant
        region = study.region
        box_lo, box_hi = space._box()
        xbar = np.asarray(space.xbar, dtype=float)
        if region.radius is not None:
            radius2, rho_max = region.radius**2, region.radius
        else:
            if not np.all(np.isfinite(box_hi)):
                raise InputError("region: unbounded; give d_x (and x_i, y_i) ranges for a proof")
            radius2 = -1.0
            rho_max = float(np.max(np.maximum(xbar - box_lo, box_hi - xbar)))
        add("phi", *region.phi)
        target = study.target
        # theta (and the heading bias) enter only through the target's velocity V and
        # the controller's V^ = V (1 + rel) + abs: with a static target and no absolute
        # velocity error both are exact zeros and theta no coordinate (a constant)
        velocity_abs = [_S[f"velocity.abs[{k}]"] for k in range(3)]
        moves = target.motion != "static" or any(
            coord[k] >= 0 or constv[k] != 0.0 for k in velocity_abs
        )
        if moves:
            add("theta", *region.theta)
        else:
            constv[_S["theta"]] = 0.5 * (region.theta[0] + region.theta[1])
        if target.motion != "static":
            add("speed", *target.speed_range)
            add("direction", *target.direction)
        add("rho", 0.0, rho_max)
        add("n[0]", -1.0, 1.0)
        add("n[1]", -1.0, 1.0)
        faces_m = [0]
        if self.kind == "sym":
            add("m[0]", -1.0, 1.0)
            add("m[1]", -1.0, 1.0)
            faces_m = [0, 2, 4]  # n' M n is even in n: three faces suffice for m
        object.__setattr__(self, "alpha", np.asarray(self.alpha, dtype=float))
        object.__setattr__(self, "names", tuple(names))
        object.__setattr__(self, "lower", np.array(lo))
        object.__setattr__(self, "upper", np.array(hi))
        faces = np.array([(f, g) for f in range(6) for g in faces_m], dtype=np.int64)
        # on face f, X_k = xbar_k - rho n_k with n_k = +-1 fixed: the clipping box caps rho
        rho_cap = np.empty(6)
        for f in range(6):
            k = f // 2
            room = xbar[k] - box_lo[k] if f % 2 == 0 else box_hi[k] - xbar[k]
            rho_cap[f] = min(rho_max, max(room, 0.0))
        object.__setattr__(self, "faces", faces)
        object.__setattr__(self, "coord", coord)
        object.__setattr__(self, "constv", constv)
        from robustvt.model.quantization import command_error

        error = command_error(study) if self.kind in RATE_KINDS else np.zeros(3)
        geom = np.array([radius2, *box_lo, *box_hi, study.simulation.sigma_min, *error])
        object.__setattr__(self, "geom", geom)
        object.__setattr__(self, "rho_cap", rho_cap)
        state = [j for j, n in enumerate(names) if n in ("rho", "n[0]", "n[1]", "phi")]
        object.__setattr__(self, "state_axes", np.array(state, dtype=np.int64))
        # the region does not depend on these: monotone in one, the box may collapse
        # even where it is partly outside the region
        constrained = ("rho", "n[0]", "n[1]", "phi", "tilt_bias", "width.rel", "width.abs")
        constrained += ("delay[1]", "delay[2]")  # the measured y and d_x: the guard
        free = np.array([n not in constrained for n in names])
        object.__setattr__(self, "free_axes", free)

    def initial_boxes(self):
        """The starting boxes, one per face: (lower, upper, faces)."""
        k = len(self.faces)
        lo = np.tile(self.lower, (k, 1))
        hi = np.tile(self.upper, (k, 1))
        j = self.names.index("rho")
        hi[:, j] = np.maximum(lo[:, j], np.minimum(hi[:, j], self.rho_cap[self.faces[:, 0]]))
        return lo, hi, self.faces.copy()

    @property
    def dim(self) -> int:
        return len(self.names)

    def nominal_vector(self) -> np.ndarray:
        nom = self.space.nominal
        return np.array([nom.fx, nom.fy, nom.W, nom.dy, nom.D])

    def evaluate(self, lo, hi, face, *, centres=False):
        """Bounds of the boxes [lo, hi] on their faces.

        Parameters
        ----------
        lo, hi : ndarray, shape (n, d)
        face : ndarray of int, shape (n, 2)
        centres : bool
            Also return each box's centre, the point of the box about which the
            mean-value form is taken (Baumann's centre) and the lower bound is
            evaluated; default False.

        Returns
        -------
        out : ndarray, shape (n, 4)
            Upper bound, lower bound at the centre, status of the box and of
            its centre (0 outside the region, 1 partly, 2 inside).
        grad : ndarray, shape (n, 2, d)
            Enclosure of the gradient over each box.
        centre : ndarray, shape (n, d)
            Only with ``centres``.
        """
        lo, hi = np.ascontiguousarray(lo, float), np.ascontiguousarray(hi, float)
        out = np.empty((len(lo), 4))
        grad = np.zeros((len(lo), 2, self.dim))
        where = np.empty_like(lo)
        kernel = _evaluate_parallel if len(lo) >= 256 else _evaluate_serial
        kernel(
            lo,
            hi,
            np.ascontiguousarray(face, dtype=np.int64),
            _KIND_CODE[self.kind],
            self.coord,
            self.constv,
            self.alpha,
            self.nominal_vector(),
            np.asarray(self.space.xbar, dtype=float),
            self.geom,
            out,
            grad,
            where,
        )
        return (out, grad, where) if centres else (out, grad)

    def restrict(self, faces=None, **ranges) -> Problem:
        """A copy with some coordinates narrowed to ``(lo, hi)`` or fixed to a value (a slice),
        and optionally fewer starting faces (an array of shape (k, 2))."""
        lower, upper = self.lower.copy(), self.upper.copy()
        for name, value in ranges.items():
            j = self.names.index(name)
            lo, hi = (value, value) if np.isscalar(value) else value
            if not self.lower[j] <= lo <= hi <= self.upper[j]:
                raise InputError(f"{name}: [{lo}, {hi}] is not inside [{lower[j]}, {upper[j]}]")
            lower[j], upper[j] = lo, hi
        copy = object.__new__(Problem)
        faces = self.faces if faces is None else np.atleast_2d(np.asarray(faces, dtype=np.int64))
        copy.__dict__.update(self.__dict__, lower=lower, upper=upper, faces=faces)
        return copy

    def samples(self, z, faces) -> Samples:
        """The points z (n, d) on their faces (n, 2) as :class:`Samples`, for the float path."""
        z = np.atleast_2d(np.asarray(z, dtype=float))
        faces = np.atleast_2d(faces)
        n = len(z)
        slot = np.tile(self.constv, (n, 1))
        used = self.coord >= 0
        slot[:, used] = z[:, self.coord[used]]
        nom = self.space.nominal

        def value(name):
            return slot[:, _S[name]]

        def physical(name):
            base = getattr(nom, name)
            return base * (1 + value(f"{name}.rel")) + value(f"{name}.abs")

        axis, sign = faces[:, 0] // 2, np.where(faces[:, 0] % 2 == 0, 1.0, -1.0)
        direction = np.empty((n, 3))
        free = np.column_stack([value("n[0]"), value("n[1]")])
        for k in range(3):
            at = axis == k
            others = [j for j in range(3) if j != k]
            direction[at, k] = sign[at]
            direction[np.ix_(at, others)] = free[at]
        X = np.asarray(self.space.xbar, dtype=float) - value("rho")[:, None] * direction
        psi = value("theta") + value("direction")
        V = value("speed")[:, None] * np.column_stack([np.sin(psi), np.zeros(n), np.cos(psi)])
        values = {}
        for c, q in columns().items():
            if q.enters == "plant":
                values[c] = physical(c)
                continue
            kind = "abs" if c == q.name else c.rsplit("_", 1)[1]
            index = [_S[k] for k in slot_names(q.name, kind, q.components)]
            values[c] = slot[:, index].reshape(n, *q.shape)
        return Samples(u=z, X=X, phi=value("phi"), theta=value("theta"), V=V, values=values)

    def cube(self, z, faces) -> np.ndarray:
        """The points z (n, d) on their faces as points of the study's unit cube
        (:meth:`Space.decode` maps them back), for the worst-case searches."""
        from scipy.stats import truncnorm

        samples = self.samples(z, faces)
        z = np.atleast_2d(z)
        slot = np.tile(self.constv, (len(z), 1))
        used = self.coord >= 0
        slot[:, used] = z[:, self.coord[used]]
        u = np.full((len(z), self.space.dim), 0.5)
        for sl, spec in self.space._decoders:
            kind = spec[0]
            if kind == "ball":
                y = (np.asarray(self.space.xbar) - samples.X) / spec[1]
                inf = np.abs(y).max(axis=1, keepdims=True)
                two = np.sqrt((y * y).sum(axis=1, keepdims=True))
                u[:, sl] = 0.5 * (y * two / np.maximum(inf, 1e-300) + 1)
            elif kind == "box":
                lo, hi = spec[2]
                u[:, sl] = ((samples.X[:, spec[1]] - lo) / (hi - lo))[:, None] if hi > lo else 0.5
            elif kind == "range":
                lo, hi = spec[2]
                u[:, sl] = ((slot[:, _S[spec[1]]] - lo) / (hi - lo))[:, None] if hi > lo else 0.5
            elif kind != "fixed":
                name, rel_or_abs, bound, centre, half = spec
                names = slot_names(name, rel_or_abs, sl.stop - sl.start)
                t = (slot[:, [_S[n] for n in names]] - centre) / np.where(half > 0, half, 1.0)
                if bound.distribution == "uniform":
                    u[:, sl] = 0.5 * (t + 1)
                else:
                    sig = bound.sigma
                    u[:, sl] = truncnorm.cdf(t, -1 / sig, 1 / sig, scale=sig)
        return np.clip(u, 0.0, 1.0)


# --- branch and bound ---------------------------------------------------------


@dataclass(frozen=True)
class SupremumBound:
    """A supremum bracketed: lower <= sup <= upper, the upper bound sound.

    Attributes
    ----------
    kind : str
    lower : float
        Best value found (a lower bound of the supremum).
    upper : float
        Sound upper bound of the supremum over the whole region.
    gap : float
        (upper - lower) / |lower| (upper / lower - 1 for a positive lower); 0
        where both are 0, inf where only the lower is.
    reached : bool
        Whether the target gap was reached (else the time or box limit stopped it).
    boxes : int
        Boxes bounded.
    boxes_left : int
        Boxes whose bound is still above the lower bound.
    seconds : float
    where : list of dict
        The boxes with the largest bounds left, as named coordinate ranges.
    history : list of (seconds, lower, upper)
    target : float or None
        The threshold the search was asked to prove the supremum under.
    below_target : bool or None
        Whether it did (upper < target); None without a target.
    """

    kind: str
    lower: float
    upper: float
    gap: float
    reached: bool
    boxes: int
    boxes_left: int
    seconds: float
    time_limit: float
    target_gap: float
    where: list = field(default_factory=list)
    history: list = field(default_factory=list)
    target: float | None = None
    below_target: bool | None = None
    method: str = (
        "branch and bound, interval and mean-value enclosures (outward-rounded, the "
        "mean-value form about Baumann's centre), monotonicity collapse"
    )

    def to_dict(self) -> dict:
        """JSON-ready; an infinite bound or gap (none proved yet) is None."""
        return {
            "kind": self.kind,
            "lower": finite_or_none(self.lower),
            "upper": finite_or_none(self.upper),
            "gap": finite_or_none(self.gap),
            "reached": self.reached,
            "boxes": self.boxes,
            "boxes_left": self.boxes_left,
            "seconds": self.seconds,
            "time_limit": finite_or_none(self.time_limit),
            "target_gap": self.target_gap,
            "target": self.target,
            "below_target": self.below_target,
            "method": self.method,
            "label": "upper: a proof (sound bound); lower: the best value found",
            "where": [w | {"upper": finite_or_none(w["upper"])} for w in self.where],
        }


def finite_or_none(x):
    """x as a float, or None where it is infinite or NaN (JSON has no infinities)."""
    return float(x) if x is not None and np.isfinite(x) else None


def relative_gap(lower: float, upper: float) -> float:
    """(upper - lower) / |lower|; 0 where they are equal, inf where lower is 0 < upper."""
    if upper <= lower:
        return 0.0
    if lower == 0:
        return float("inf")
    return (upper - lower) / abs(lower)


def bound_supremum(
    problem: Problem,
    *,
    lower: float = -np.inf,
    time_limit: float = 60.0,
    gap: float = 0.01,
    evaluations: int | None = None,
    batch: int = 2048,
    max_boxes: int = 4_000_000,
    target: float | None = None,
    progress=None,
) -> SupremumBound:
    """Bracket the supremum of ``problem`` by branch and bound, anytime.

    Parameters
    ----------
    problem : Problem
    lower : float
        A known lower bound (e.g. the worst-case search's value); boxes whose
        bound is at most max(lower, best found) are pruned.
    time_limit : float
        Seconds, default 60 (inf for none); it stops at the time limit, the
        gap or the evaluations, whichever comes first.
    gap : float
        Target relative gap (upper - lower) / |lower|, default 0.01.
    evaluations : int, optional
        Most boxes to bound: a budget that, unlike time, gives the same result
        on any machine.
    batch : int
        Boxes split per step, default 2048.
    max_boxes : int
        Most boxes kept at once (memory); the search stops there.
    target : float, optional
        A threshold to prove the supremum under: the search also stops as soon
        as the upper bound is below it (then ``below_target``) or a point
        reaches it (the best value found is at least the target).
    progress : callable, optional
        Called as progress(lower, upper, boxes, boxes_left) after each step.

    Returns
    -------
    SupremumBound
    """
    if not time_limit > 0:
        raise InputError(f"time_limit: must be > 0, got {time_limit}")
    if not gap >= 0:
        raise InputError(f"gap: must be >= 0, got {gap}")
    if evaluations is not None and evaluations < 1:
        raise InputError(f"evaluations: must be >= 1, got {evaluations}")
    budget = np.inf if evaluations is None else evaluations
    start = time.perf_counter()
    d = problem.dim
    scale = np.where(problem.upper > problem.lower, problem.upper - problem.lower, 1.0)
    lo, hi, face = problem.initial_boxes()
    out, grad = problem.evaluate(lo, hi, face)
    boxes = len(lo)
    best = float(lower)
    history = []

    def keep(lo, hi, face, out, grad):
        nonlocal best
        valid_mid = out[:, 3] == 2
        if valid_mid.any():
            best = max(best, float(out[valid_mid, 1].max()))
        alive = (out[:, 2] > 0) & (out[:, 0] > best)
        return lo[alive], hi[alive], face[alive], out[alive], grad[alive]

    lo, hi, face, out, grad = keep(lo, hi, face, out, grad)
    while True:
        # prune what the improved lower bound now beats
        alive = out[:, 0] > best
        lo, hi, face, out, grad = lo[alive], hi[alive], face[alive], out[alive], grad[alive]
        upper = max(best, float(out[:, 0].max())) if len(out) else best
        elapsed = time.perf_counter() - start
        history.append((elapsed, best, upper))
        if progress is not None:
            progress(best, upper, boxes, len(out))
        reached = relative_gap(best, upper) <= gap
        # a target decided either way: below it (proved) or reached by a point (refuted)
        decided = target is not None and (upper < target or best >= target)
        stop = decided or elapsed >= time_limit or boxes >= budget or len(out) >= max_boxes
        if reached or not len(out) or stop:
            break
        # at most half the budget left (each split makes two boxes); inf // 2 is nan
        room = batch if budget == np.inf else max(1, int(budget - boxes) // 2)
        size = min(batch, len(out), room)
        take = np.argpartition(-out[:, 0], size - 1)[:size]
        rest = np.ones(len(out), bool)
        rest[take] = False
        plo, phi_, pface, pout, pgrad = lo[take], hi[take], face[take], out[take], grad[take]
        plo, phi_ = plo.copy(), phi_.copy()
        # monotone in a coordinate the region allows whole: the face where it is largest
        may = (pout[:, 2] == 2)[:, None] | problem.free_axes[None, :]
        up = may & (pgrad[:, 0] > 0) & (phi_ > plo)
        down = may & (pgrad[:, 1] < 0) & (phi_ > plo)
        plo[up] = phi_[up]
        phi_[down] = plo[down]
        collapsed = (up | down).any(axis=1)
        # split the others where the gradient times the width is largest
        split = ~collapsed
        width = phi_ - plo
        smear = np.maximum(np.abs(pgrad[:, 0]), np.abs(pgrad[:, 1])) * width
        smear = np.where(np.isfinite(smear), smear, np.inf)
        relative = width / scale
        # an unbounded smear: the widest of those coordinates; none at all: the widest
        # (on a box partly outside the region, the widest state coordinate: the
        # region's boundary runs through the states, and the unbounded values lie outside)
        unbounded = np.isinf(smear).any(axis=1, keepdims=True)
        flat = smear.max(axis=1, keepdims=True) <= 0
        partly = (pout[:, 2] == 1)[:, None]
        in_state = np.zeros(d, bool)
        in_state[problem.state_axes] = True
        fallback = np.where(partly & ~in_state, 0.0, relative)
        fallback = np.where((fallback > 0).any(axis=1, keepdims=True), fallback, relative)
        score = np.where(unbounded | flat, fallback, smear)
        # (splitting along several axes at once when few boxes are alive measured worse:
        # the bound tightens fastest one best axis at a time)
        s_axis = np.argmax(np.where(width > 0, score, -np.inf), axis=1)[split]
        s_lo, s_hi, s_face = plo[split], phi_[split], pface[split]
        rows = np.arange(len(s_lo))
        middle = 0.5 * (s_lo[rows, s_axis] + s_hi[rows, s_axis])
        left_hi = s_hi.copy()
        left_hi[rows, s_axis] = middle
        right_lo = s_lo.copy()
        right_lo[rows, s_axis] = middle
        s_lo, s_hi = np.vstack([s_lo, right_lo]), np.vstack([left_hi, s_hi])
        s_face = np.vstack([s_face, s_face])
        new_lo = np.vstack([plo[collapsed], s_lo])
        new_hi = np.vstack([phi_[collapsed], s_hi])
        new_face = np.vstack([pface[collapsed], s_face])
        n_out, n_grad = problem.evaluate(new_lo, new_hi, new_face)
        boxes += len(new_lo)
        n_lo, n_hi, n_face, n_out, n_grad = keep(new_lo, new_hi, new_face, n_out, n_grad)
        lo = np.vstack([lo[rest], n_lo])
        hi = np.vstack([hi[rest], n_hi])
        face = np.vstack([face[rest], n_face])
        out = np.vstack([out[rest], n_out])
        grad = np.concatenate([grad[rest], n_grad])
    order = np.argsort(-out[:, 0])[:5] if len(out) else []
    where = [
        {
            "upper": float(out[i, 0]),
            "face": face[i].tolist(),
            "box": {n: [float(lo[i, j]), float(hi[i, j])] for j, n in enumerate(problem.names)},
        }
        for i in order
    ]
    return SupremumBound(
        kind=problem.kind,
        lower=best,
        upper=upper,
        gap=relative_gap(best, upper),
        reached=bool(reached),
        boxes=int(boxes),
        boxes_left=len(out),
        seconds=time.perf_counter() - start,
        time_limit=float(time_limit),
        target_gap=float(gap),
        where=where,
        history=history,
        target=None if target is None else float(target),
        below_target=None if target is None else bool(upper < target),
    )


def prove(
    space: Space, alpha, lowers: dict, *, time_limit=np.inf, gap=0.02, evaluations=None,
    progress=None,
):  # fmt: skip
    """Sound upper bounds of the four suprema, sharing one time limit.

    Parameters
    ----------
    space : Space
    alpha : array_like, shape (3,)
        Gains, 1/s.
    lowers : dict
        kind -> best value found (the worst-case search's), to prune with.
    time_limit : float
        Seconds for all four, default none (inf); a kind that finishes early
        leaves its time to the next.
    gap : float
        Target relative gap of each, default 0.02.
    evaluations : int, optional
        Most boxes bounded for each supremum (a budget that gives the same
        result on any machine).
    progress : callable, optional
        Called as progress(kind, lower, upper, boxes, boxes_left).

    Returns
    -------
    dict
        kind -> :class:`SupremumBound`.
    """
    order = ("c_norm", "ratio", "excess", "sym")  # C_N is often 0 at once
    warm = Problem(space, alpha, "ratio")
    warm.evaluate(*warm.initial_boxes())  # compile (or load) the kernel outside the clock
    start = time.perf_counter()
    result = {}
    for i, kind in enumerate(order):
        left = time_limit - (time.perf_counter() - start)
        share = max(left / (len(order) - i), 1e-3)
        tick = None if progress is None else (lambda *a, k=kind: progress(k, *a))
        result[kind] = bound_supremum(
            Problem(space, alpha, kind),
            lower=lowers.get(kind, -np.inf),
            time_limit=share,
            gap=gap,
            evaluations=evaluations,
            progress=tick,
        )
    return {kind: result[kind] for kind in KINDS}
