"""The deficit Delta of a sample and its split into M and c.

For a sample s (true parameters, true state, what the controller measured),

    Delta = Xe' diag(alpha) Xe - Xe' (A X + B u + C)       (true A, B, C)

so that V' = -Xe' diag(alpha) Xe + Delta (docs/model.md §5). It splits
exactly into Xe' M Xe + c' Xe with, for E = I - B B^^-1 and the measurement
error dX = X^ - X,

    M = (A - A^) + E K,
    c = -[(A - A^) Xbar + (C - C^) + E (A^ Xbar + C^) - (I - E) K dX].

(The paper states the split for model errors alone, dX = 0; the last term
extends it to the width-measurement error.) Both are affine in alpha:
M = M0 + E diag(alpha), c = c0 + (I - E) diag(alpha) dX.
"""

from __future__ import annotations

import types
from dataclasses import dataclass

import numba
import numpy as np
from numba.extending import register_jitable

from robustvt import checks
from robustvt.errors import InputError
from robustvt.model.controller import control
from robustvt.model.interaction import interaction, interaction_entries
from robustvt.model.parameters import Nominal
from robustvt.model.quantities import (
    D_,
    DY,
    FX,
    FY,
    HEADING_BIAS,
    TILT_BIAS,
    W_,
    WIDTH_ABS,
    WIDTH_REL,
    truth_columns,
)
from robustvt.study.space import Samples


def true_model(samples: Samples, nominal: Nominal):
    """True A, B, C at the samples' true states, with the direct perturbations.

    The robot takes wheel speeds made with the nominal wheel base, so its
    turn rate is w D^ / D: the true B acts on (v, w D^ / D, w_t).
    """
    A, B, C = interaction(
        samples.X,
        samples.phi,
        samples.theta,
        samples.V,
        fx=samples.fx,
        fy=samples.fy,
        W=samples.W,
        dy=samples.dy,
    )
    A = A.copy()
    A[:, 0, 0] += samples.dA[:, 0]
    A[:, 2, 2] += samples.dA[:, 0]
    A[:, 1, 1] += samples.dA[:, 1]
    B = B * (1 + samples.dB_rel) + samples.dB_abs
    B[:, :, 1] *= (nominal.D / samples.D)[:, None]
    return A, B, C + samples.dC


def image_rate(samples, alpha, nominal, xbar, *, with_B=False):
    """X' = A X + B u + C per sample (true A, B, C; u the controller's command), px/s.

    Returns shape (n, 3); with ``with_B`` also the true B, shape (n, 3, 3).
    """
    V_hat = samples.V * (1 + samples.velocity_rel) + samples.velocity_abs
    u, _ = control(
        samples.measured,
        samples.phi + samples.tilt_bias,
        samples.theta + samples.heading_bias,
        V_hat,
        np.asarray(alpha, dtype=float),
        fx=nominal.fx,
        fy=nominal.fy,
        W=nominal.W,
        dy=nominal.dy,
        Xbar=xbar,
        sigma_min=0.0,
    )
    A, B, C = true_model(samples, nominal)
    rate = np.einsum("nij,nj->ni", A, samples.X) + np.einsum("nij,nj->ni", B, u) + C
    return (rate, B) if with_B else rate


def deficit(samples: Samples, alpha, nominal: Nominal, xbar) -> np.ndarray:
    """Delta computed directly from the true rates under the controller's command.

    Returns shape (n,).
    """
    alpha = np.asarray(alpha, dtype=float)
    rate = image_rate(samples, alpha, nominal, xbar)
    Xe = xbar - samples.X
    return np.einsum("ni,ni->n", Xe, alpha * Xe) - np.einsum("ni,ni->n", Xe, rate)


@dataclass
class DeficitTerms:
    """Delta = Xe' M Xe + c' Xe per sample, with M and c affine in the gains.

    Attributes
    ----------
    Xe : (n, 3) true error Xbar - X, px.
    M0, E : (n, 3, 3); M(alpha) = M0 + E diag(alpha).
    c0 : (n, 3); c(alpha) = c0 + (I - E) diag(alpha) dX.
    dX : (n, 3) measurement error X^ - X, px.
    """

    Xe: np.ndarray
    M0: np.ndarray
    E: np.ndarray
    c0: np.ndarray
    dX: np.ndarray

    def __len__(self):
        return len(self.Xe)

    def take(self, index) -> DeficitTerms:
        """The terms of the samples at ``index`` (an index array, mask or slice)."""
        return DeficitTerms(**{k: np.asarray(v)[index] for k, v in vars(self).items()})

    @classmethod
    def concatenate(cls, parts) -> DeficitTerms:
        return cls(**{k: np.concatenate([vars(p)[k] for p in parts]) for k in vars(parts[0])})

    def M(self, alpha) -> np.ndarray:
        return self.M0 + self.E * np.asarray(alpha, dtype=float)[..., None, :]

    def c(self, alpha) -> np.ndarray:
        alpha = np.asarray(alpha, dtype=float)
        return self.c0 + self.dX * alpha - np.einsum("nij,nj->ni", self.E, alpha * self.dX)

    def quadratic_coefficients(self) -> tuple[np.ndarray, np.ndarray]:
        """(q0, g) with Xe' M(alpha) Xe = q0 + g . alpha; shapes (n,), (n, 3)."""
        q0 = np.einsum("ni,nij,nj->n", self.Xe, self.M0, self.Xe)
        g = np.einsum("ni,nij->nj", self.Xe, self.E) * self.Xe
        return q0, g

    def quadratic(self, alpha) -> np.ndarray:
        q0, g = self.quadratic_coefficients()
        return q0 + g @ np.asarray(alpha, dtype=float)

    def deficit(self, alpha) -> np.ndarray:
        return self.quadratic(alpha) + np.einsum("ni,ni->n", self.c(alpha), self.Xe)

    def ratio(self, alpha) -> np.ndarray:
        """Xe' M Xe / |Xe|^2, whose supremum is C_M."""
        return self.quadratic(alpha) / np.einsum("ni,ni->n", self.Xe, self.Xe)

    def sym(self, alpha) -> np.ndarray:
        """lambda_max(sym M), whose supremum is C_M^sym."""
        return _sym_lambda_max(self.M(alpha))

    def c_norm(self, alpha) -> np.ndarray:
        """|c|, whose supremum is C_N."""
        return np.linalg.norm(self.c(alpha), axis=-1)

    def excess(self, alpha) -> np.ndarray:
        """Xe' (M - diag(alpha)) Xe / |Xe|^2: minus the decay rate in Xe's direction."""
        Xe2 = self.Xe**2
        return (self.quadratic(alpha) - Xe2 @ np.asarray(alpha, float)) / Xe2.sum(axis=-1)

    def sym_excess(self, alpha) -> np.ndarray:
        """lambda_max(sym M - diag(alpha)): minus the decay rate in every direction."""
        return _sym_lambda_max(self.M(alpha) - np.diag(np.asarray(alpha, dtype=float)))


def deficit_terms(samples: Samples, nominal: Nominal, xbar) -> DeficitTerms:
    """The split of Delta into M and c for a batch of samples (compiled, parallel)."""
    n = len(samples)
    xbar = _check_kernel_inputs(samples, xbar)
    out = {k: np.empty((n, 3, 3)) for k in ("M0", "E")} | {
        k: np.empty((n, 3)) for k in ("Xe", "c0", "dX")
    }
    _terms_kernel(
        samples.X,
        samples.phi,
        samples.theta,
        samples.V,
        _truth_table(samples, nominal),
        samples.velocity_rel,
        samples.velocity_abs,
        samples.dA,
        samples.dB_rel,
        samples.dB_abs,
        samples.dC,
        samples.delay,
        np.array([nominal.fx, nominal.fy, nominal.W, nominal.dy, nominal.D]),
        xbar,
        out["Xe"],
        out["M0"],
        out["E"],
        out["c0"],
        out["dX"],
    )
    return DeficitTerms(**out)


def _truth_table(samples: Samples, nominal: Nominal) -> np.ndarray:
    """``samples.truth().table(n, nominal)``, the same array, made in one step.

    The worst-case search asks for a few dozen points hundreds of times, and
    building the table column by column was a fifth of its time. A table that
    would fail the checks (a value not finite, a plant value <= 0) is made
    the checked way, which names the column.
    """
    n, quantities = len(samples), truth_columns()
    try:
        parts = [
            np.asarray(samples.values[name], dtype=float).reshape(n, q.components)
            for name, q in quantities.items()
        ]
    except (KeyError, ValueError):  # not the shapes a Space decodes to
        return samples.truth().table(n, nominal)
    table = np.concatenate(parts, axis=1) if parts else np.empty((n, 0))
    first = np.cumsum([0] + [q.components for q in quantities.values()])[:-1]
    positive = [j for j, q in zip(first, quantities.values(), strict=True) if q.positive]
    if not (np.isfinite(table).all() and (table[:, positive] > 0).all()):
        return samples.truth().table(n, nominal)
    return table


def _check_kernel_inputs(samples: Samples, xbar) -> np.ndarray:
    """The compiled loop reads rows of three and the set point's three entries: each array's
    shape checked by name (a shorter one would be read past its end), the set point finite."""
    n = len(samples)
    for name, shape in (("X", (n, 3)), ("phi", (n,)), ("theta", (n,)), ("V", (n, 3))):
        if np.shape(getattr(samples, name)) != shape:
            got = np.shape(getattr(samples, name))
            raise InputError(f"samples.{name}: expected shape {shape}, got {got}")
    return np.ascontiguousarray(checks.array(xbar, "xbar", shape=(3,)))


@register_jitable
def _adjugate(h):
    """det B^ and the adjugate of B^ (row-major), B^ the entries h[2:11] (row-major)."""
    h11, h12, h13, h21, h22, h23, h31, h32, h33 = h[2:11]
    det = (
        h11 * (h22 * h33 - h23 * h32)
        - h12 * (h21 * h33 - h23 * h31)
        + h13 * (h21 * h32 - h22 * h31)
    )
    adj = (
        h22 * h33 - h23 * h32,
        h13 * h32 - h12 * h33,
        h12 * h23 - h13 * h22,
        h23 * h31 - h21 * h33,
        h11 * h33 - h13 * h31,
        h13 * h21 - h11 * h23,
        h21 * h32 - h22 * h31,
        h12 * h31 - h11 * h32,
        h11 * h22 - h12 * h21,
    )
    return det, adj


def _terms_loop(
    X, phi, theta, V, p, vrel, vabs, dA, dBr, dBa, dC, delay, nom, xbar, Xe, M0, E, c0, dX
):
    # No allocation in the loop: M0[k] and E[k] serve as scratch for B, B^^-1.
    for k in numba.prange(X.shape[0]):
        x, y, d = X[k, 0], X[k, 1], X[k, 2]
        v1, v2, v3 = V[k, 0], V[k, 1], V[k, 2]
        e = interaction_entries(
            x, y, d, phi[k], theta[k], v1, v2, v3, p[k, FX], p[k, FY], p[k, W_], p[k, DY]
        )
        # the measurement: the latency's delay (docs/model.md §11), then the width error
        xm, ym = x + delay[k, 0], y + delay[k, 1]
        dm = (d + delay[k, 2]) * (1.0 + p[k, WIDTH_REL]) + p[k, WIDTH_ABS]
        h = interaction_entries(
            xm,
            ym,
            dm,
            phi[k] + p[k, TILT_BIAS],
            theta[k] + p[k, HEADING_BIAS],
            V[k, 0] * (1.0 + vrel[k, 0]) + vabs[k, 0],
            V[k, 1] * (1.0 + vrel[k, 1]) + vabs[k, 1],
            V[k, 2] * (1.0 + vrel[k, 2]) + vabs[k, 2],
            nom[0],
            nom[1],
            nom[2],
            nom[3],
        )
        a = (e[0] + dA[k, 0], e[1] + dA[k, 1], e[0] + dA[k, 0])
        C = (e[11] + dC[k, 0], e[12] + dC[k, 1], dC[k, 2])
        ah = (h[0], h[1], h[0])
        Ch = (h[11], h[12], 0.0)
        dx = (xm - x, ym - y, dm - d)
        for i in range(3):
            for j in range(3):
                M0[k, i, j] = e[2 + 3 * i + j] * (1.0 + dBr[k, i, j]) + dBa[k, i, j]
            M0[k, i, 1] *= nom[4] / p[k, D_]  # wheel speeds made with the nominal D
        # B^^-1 by the adjugate
        det, adj = _adjugate(h)
        E[k, 0, 0], E[k, 0, 1], E[k, 0, 2] = adj[0], adj[1], adj[2]
        E[k, 1, 0], E[k, 1, 1], E[k, 1, 2] = adj[3], adj[4], adj[5]
        E[k, 2, 0], E[k, 2, 1], E[k, 2, 2] = adj[6], adj[7], adj[8]
        # E = I - B B^^-1, row by row into M0[k] (row i of B is not needed afterwards)
        for i in range(3):
            r0 = (
                M0[k, i, 0] * E[k, 0, 0] + M0[k, i, 1] * E[k, 1, 0] + M0[k, i, 2] * E[k, 2, 0]
            ) / det
            r1 = (
                M0[k, i, 0] * E[k, 0, 1] + M0[k, i, 1] * E[k, 1, 1] + M0[k, i, 2] * E[k, 2, 1]
            ) / det
            r2 = (
                M0[k, i, 0] * E[k, 0, 2] + M0[k, i, 1] * E[k, 1, 2] + M0[k, i, 2] * E[k, 2, 2]
            ) / det
            M0[k, i, 0], M0[k, i, 1], M0[k, i, 2] = -r0, -r1, -r2
            M0[k, i, i] += 1.0
        for i in range(3):
            Xe[k, i] = xbar[i] - X[k, i]
            dX[k, i] = dx[i]
            Ed = 0.0
            Ea = 0.0
            for j in range(3):
                E[k, i, j] = M0[k, i, j]
                M0[k, i, j] *= ah[j]
                Ed += E[k, i, j] * (ah[j] * xbar[j] + Ch[j])
                Ea += E[k, i, j] * ah[j] * dx[j]
            M0[k, i, i] += a[i] - ah[i]
            c0[k, i] = -((a[i] - ah[i]) * xbar[i] + C[i] - Ch[i] + Ed) + ah[i] * dx[i] - Ea


def _sym_loop(M):
    """Largest eigenvalue of sym(M) per 3 x 3 matrix, in closed form (Smith 1961)."""
    out = np.empty(M.shape[0])
    for k in numba.prange(M.shape[0]):
        a00, a11, a22 = M[k, 0, 0], M[k, 1, 1], M[k, 2, 2]
        a01 = 0.5 * (M[k, 0, 1] + M[k, 1, 0])
        a02 = 0.5 * (M[k, 0, 2] + M[k, 2, 0])
        a12 = 0.5 * (M[k, 1, 2] + M[k, 2, 1])
        p1 = a01 * a01 + a02 * a02 + a12 * a12
        q = (a00 + a11 + a22) / 3.0
        p2 = (a00 - q) ** 2 + (a11 - q) ** 2 + (a22 - q) ** 2 + 2.0 * p1
        if p2 == 0.0:
            out[k] = q
            continue
        p = np.sqrt(p2 / 6.0)
        b00, b11, b22 = (a00 - q) / p, (a11 - q) / p, (a22 - q) / p
        b01, b02, b12 = a01 / p, a02 / p, a12 / p
        r = 0.5 * (
            b00 * (b11 * b22 - b12 * b12)
            - b01 * (b01 * b22 - b12 * b02)
            + b02 * (b01 * b12 - b11 * b02)
        )
        r = min(max(r, -1.0), 1.0)
        out[k] = q + 2.0 * p * np.cos(np.arccos(r) / 3.0)
    return out


def _renamed(fn, suffix):
    """A copy of fn under another name, so that numba caches its builds apart."""
    copy = types.FunctionType(fn.__code__, fn.__globals__, fn.__name__ + suffix)
    copy.__qualname__ = fn.__qualname__ + suffix
    return copy


#: Samples from which a batch runs on the parallel build of a loop.
PARALLEL_FROM = 4096


def _compiled(loop):
    """A serial and a parallel build of a loop over samples; small batches run serially.

    Waking the thread pool costs milliseconds, far more than the local
    searches' batches of a few dozen samples take.
    """
    serial = numba.njit(cache=True, error_model="numpy")(_renamed(loop, "_serial"))
    parallel = numba.njit(parallel=True, cache=True, error_model="numpy")(loop)

    def run(*args):
        return (parallel if len(args[0]) >= PARALLEL_FROM else serial)(*args)

    run.__doc__ = loop.__doc__
    run.builds = (serial, parallel)  # the builds, for the kernels stage and its tests
    return run


_terms_kernel = _compiled(_terms_loop)
_sym_lambda_max = _compiled(_sym_loop)


def warm(samples: Samples, nominal: Nominal, xbar, alpha) -> None:
    """Load both builds of the loops over samples, compiling those not cached.

    A batch of one and one of :data:`PARALLEL_FROM`, repeating ``samples``: what the
    values are does not matter, only that each build is loaded (or compiled, on a
    first run after an install or an edit) before a stage's clock counts on it.
    """
    for n in (1, PARALLEL_FROM):
        deficit_terms(samples.take(np.arange(n) % len(samples)), nominal, xbar).sym(alpha)
