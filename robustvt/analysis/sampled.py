"""A proof for the loop as the simulator runs it: sampled, quantized, delayed (docs/model.md §12).

The simulator measures at t_k = k T, computes the law's command from the
frame of step k - d (the delay line), quantizes it (with law (17)) and holds
it over [t_k, t_k + T]. At an instant s of that period the command therefore
rests on the image X(t_{k-d}) = X(s) + dX with

    |dX_i| <= (d + 1) T R_i        (R a proved bound of |X_i'| along the loop),

the latency's delay box with the hold's period in it, and the applied command
is the law's plus the quantization error delta, |delta_j| <= q_j per wheel
and the tilt. With gamma = B^' Xe^ the controller's (at its own image and
model), law (17) leaves g_j delta_j >= 0 on each channel j (g_r = gamma_1 / 2
+ gamma_2 / D^, g_l = gamma_1 / 2 - gamma_2 / D^, g_t = gamma_3). The true
channels G (the same map of B' Xe, the true B at the true image, made with
the nominal wheel base as the robot's wheel speeds are) differ from g, and

    -Xe' B delta = -sum_j G_j delta_j <= sum_j q_j max(0, |G_j - g_j| - |g_j|)  =: Q

(-G_j delta_j = -|g_j| |delta_j| - (G_j - g_j) delta_j). So at every instant

    V' <= -(alpha_min - C_M) |Xe|^2 + C_N |Xe| + Q_max

with C_M and C_N the sound bounds over the delay box (latency + 1 periods)
and Q_max a sound bound of Q over the same box (this module's enclosure,
:class:`QuantizationProblem`, through :func:`robustvt.analysis.bounds.bound_supremum`).
V decreases wherever |Xe| exceeds the positive root b of the right-hand side,
and the image moves continuously, so the ball |Xe| <= b is invariant and every
trajectory that stays in the region enters any larger ball: V(k + 1) < V(k)
along every step that stays outside it. It holds only where the study has
no deadband, no lost frames and no saturation, like every proof here along
trajectories that keep the tilt in its range and the image in the region.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numba
import numpy as np

from robustvt.analysis import bounds as bb
from robustvt.analysis import enclosures as en
from robustvt.analysis import intervals as iv
from robustvt.analysis.latency import with_latency
from robustvt.analysis.region import inner_radius, sampled_scope
from robustvt.results import SampledReason, SampledVerdict

__all__ = ["QuantizationProblem", "SampledSettings", "prove_sampled", "quantization_term"]


@iv.jit
def _positive(a):
    """max(0, a), with the gradient a' where a > 0, 0 where a < 0, their hull between."""
    m = a.shape[1]
    r = a.copy()
    if a[1, 0] <= 0.0:
        r[:, :] = 0.0
        return r
    if a[0, 0] >= 0.0:
        return r
    r[0, 0] = 0.0
    for k in range(1, m):
        r[0, k] = min(a[0, k], 0.0)
        r[1, k] = max(a[1, k], 0.0)
    return r


@iv.jit
def _enclose_q(zlo, zhi, m, face_n, coord, constv, nom, xbar, geom):
    """Q = sum_j q_j max(0, |G_j - g_j| - |g_j|) on the box [zlo, zhi], and the box's status.

    ``geom`` = (radius^2 or -1, box lower corner (3), upper corner (3), sigma_min,
    q_wheel, q_tilt). The region's test is :func:`robustvt.analysis.bounds`' own: the
    ball, the clipping box and the image, a positive measured width, the guard at the
    controller's measurement.
    """
    S = en
    fx = S._param(S.FX, nom[0], zlo, zhi, coord, constv, m)
    fy = S._param(S.FY, nom[1], zlo, zhi, coord, constv, m)
    W = S._param(S.WW, nom[2], zlo, zhi, coord, constv, m)
    dy = S._param(S.DY, nom[3], zlo, zhi, coord, constv, m)
    phi = S._slot(S.PHI, zlo, zhi, coord, constv, m)
    rho = S._slot(S.RHO, zlo, zhi, coord, constv, m)
    n0, n1, n2 = S._face(
        face_n,
        S._slot(S.N0, zlo, zhi, coord, constv, m),
        S._slot(S.N0 + 1, zlo, zhi, coord, constv, m),
        m,
    )
    Xe = (iv.mul(rho, n0), iv.mul(rho, n1), iv.mul(rho, n2))
    X = (
        iv.sub(iv.const(xbar[0], m), Xe[0]),
        iv.sub(iv.const(xbar[1], m), Xe[1]),
        iv.sub(iv.const(xbar[2], m), Xe[2]),
    )
    # the controller's image: the delay (the latency and the hold), then the width error
    w_rel = S._slot(S.WIDTH, zlo, zhi, coord, constv, m)
    dX0 = S._slot(S.DELAY0, zlo, zhi, coord, constv, m)
    dX1 = S._slot(S.DELAY0 + 1, zlo, zhi, coord, constv, m)
    dd = S._slot(S.DELAY0 + 2, zlo, zhi, coord, constv, m)
    dm = iv.mul(iv.add(X[2], dd), iv.add(iv.const(1.0, m), w_rel))
    dm = S._plus(dm, S.WIDTH + 1, zlo, zhi, coord, constv, m)
    xm, ym = iv.add(X[0], dX0), iv.add(X[1], dX1)
    phi_h = iv.add(phi, S._slot(S.TILT, zlo, zhi, coord, constv, m))
    fxn, fyn = iv.const(nom[0], m), iv.const(nom[1], m)
    Wn, dyn = iv.const(nom[2], m), iv.const(nom[3], m)

    # as bounds._enclose: the ball, the box, d^ > 0, the guard at X^
    status = S._region(rho, (n0, n1, n2), X, geom)
    status = min(status, S._status(dm[0, 0], dm[1, 0], 0.0, 5e-324))
    Yh = iv.add(ym, iv.div(iv.mul(iv.mul(dm, fyn), dyn), iv.mul(fxn, Wn)))
    sig = iv.sub(iv.cos(phi_h), iv.div(iv.mul(Yh, iv.sin(phi_h)), fyn))
    status = min(status, S._sigma_status(sig, geom[7]))
    Bt = _true_input(X, phi, (fx, fy, W, dy), nom, zlo, zhi, coord, constv, m)
    zero = iv.const(0.0, m)
    _, _, h, _, _ = S._entries(xm, ym, dm, phi_h, zero, zero, zero, zero, fxn, fyn, Wn, dyn)
    Xh = (iv.sub(Xe[0], dX0), iv.sub(Xe[1], dX1), iv.sub(iv.const(xbar[2], m), dm))
    return _q_sum(Bt, h, Xe, Xh, nom, geom, m), status


@iv.jit
def _true_input(X, phi, params, nom, zlo, zhi, coord, constv, m):
    """The true B (with its direct perturbations) at the true image, row-major."""
    S = en
    fx, fy, W, dy = params
    zero = iv.const(0.0, m)
    # true B (with its direct perturbations) at the true image; its turn column made with
    # D^ / D, so that B' Xe in the nominal wheel map is the true channels' G
    _, _, b, _, _ = S._entries(X[0], X[1], X[2], phi, zero, zero, zero, zero, fx, fy, W, dy)
    D = S._param(S.DD, nom[4], zlo, zhi, coord, constv, m)
    turn = iv.div(iv.const(nom[4], m), D)
    Bt = []
    for k in range(9):
        e = S._scaled(b[k], S.DBR + k, S.DBA + k, zlo, zhi, coord, constv, m)
        Bt.append(iv.mul(e, turn) if k % 3 == 1 else e)
    return Bt


@iv.jit
def _q_sum(Bt, h, Xe, Xh, nom, geom, m):
    """Q from the true B and Xe, and the controller's B^ = h and its Xe^ = Xh."""
    G = []
    g = []
    for j in range(3):  # gamma_j = sum_i B_ij Xe_i, true and the controller's
        G.append(
            iv.add(iv.add(iv.mul(Bt[j], Xe[0]), iv.mul(Bt[3 + j], Xe[1])), iv.mul(Bt[6 + j], Xe[2]))
        )
        g.append(
            iv.add(iv.add(iv.mul(h[j], Xh[0]), iv.mul(h[3 + j], Xh[1])), iv.mul(h[6 + j], Xh[2]))
        )
    half, per_d = iv.const(0.5, m), iv.recip(iv.const(nom[4], m))
    q = iv.const(0.0, m)
    for j in range(3):  # the channels r, l, t: (1/2, 1/D^, 0), (1/2, -1/D^, 0), (0, 0, 1)
        if j == 2:
            Gj, gj, step = G[2], g[2], geom[9]
        else:
            turn_j = iv.mul(per_d, iv.const(1.0 if j == 0 else -1.0, m))
            Gj = iv.add(iv.mul(half, G[0]), iv.mul(turn_j, G[1]))
            gj = iv.add(iv.mul(half, g[0]), iv.mul(turn_j, g[1]))
            step = geom[8]
        term = _positive(iv.sub(iv.absolute(iv.sub(Gj, gj)), iv.absolute(gj)))
        q = iv.add(q, iv.mul(iv.const(step, m), term))
    return q


def _evaluate_loop(lo, hi, face, coord, constv, nom, xbar, geom, out, grad, where):
    """As :func:`robustvt.analysis.bounds._evaluate_loop`, for Q."""
    d = lo.shape[1]
    for b in numba.prange(lo.shape[0]):
        q, status = _enclose_q(lo[b], hi[b], d + 1, face[b, 0], coord, constv, nom, xbar, geom)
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
        centre = en._baumann_centre(q, lo[b], hi[b])
        where[b] = centre
        qc, centre_status = _enclose_q(
            centre, centre, 1, face[b, 0], coord, constv, nom, xbar, geom
        )
        upper = min(q[1, 0], en._mean_value(qc[1, 0], q, lo[b], hi[b], centre))
        out[b, 0] = upper if upper == upper else np.inf
        out[b, 1] = qc[0, 0] if qc[0, 0] == qc[0, 0] else -np.inf
        out[b, 3] = centre_status


# one build: bounds.Problem.evaluate runs a small batch on one thread
_evaluate_parallel = numba.njit(parallel=True, cache=True, error_model="numpy")(_evaluate_loop)


class QuantizationProblem(bb.Problem):
    """sup Q over a study's region and uncertainty (its delay box included), px^2/s.

    The box, faces and region are :class:`robustvt.analysis.bounds.Problem`'s (of the
    ``ratio`` kind: the same coordinates); only the enclosure is Q's, so
    :func:`robustvt.analysis.bounds.bound_supremum` brackets it as any supremum.
    """

    def __init__(self, space, alpha):
        super().__init__(space, alpha, "ratio")
        q = space.study.quantizer
        geom = np.array([*self.geom[:8], q.wheel_step, q.tilt_step])
        object.__setattr__(self, "geom", geom)
        object.__setattr__(self, "kind", "quantization")

    def _kernel(self, kernel, lo, hi, face, out, grad, where):
        # bounds.Problem.evaluate checks the boxes and calls this: Q's kernel, not the kind's
        _evaluate_parallel(
            lo, hi, face, self.coord, self.constv, self.nominal_vector(),
            np.asarray(self.space.xbar, dtype=float), self.geom, out, grad, where,
        )  # fmt: skip


def quantization_term(study, samples, delay=None) -> np.ndarray:
    """Q at sample points, in plain floating point (the enclosure's reference).

    ``samples`` are :class:`robustvt.study.space.Samples` of ``study`` (true
    image X, tilt, parameters); ``delay`` (n, 3) the delay dX of the
    controller's image (default 0). Returns shape (n,), px^2/s.
    """
    from robustvt.model.interaction import interaction

    nom = study.nominal.to_nominal()
    xbar = np.asarray(study.xbar, dtype=float)
    X = samples.X
    n = len(X)
    dX = np.zeros((n, 3)) if delay is None else np.asarray(delay, dtype=float)
    val = samples.values
    Xh = X + dX
    Xh[:, 2] = Xh[:, 2] * (1 + val["width_rel"]) + val["width_abs"]
    zero = np.zeros((n, 3))
    _, B, _ = interaction(X, samples.phi, 0.0 * samples.phi, zero, fx=val["fx"], fy=val["fy"],
                          W=val["W"], dy=val["dy"])  # fmt: skip
    B = B * (1 + val["dB_rel"]) + val["dB_abs"]
    B[:, :, 1] *= (nom.D / val["D"])[:, None]
    _, Bh, _ = interaction(Xh, samples.phi + val["tilt_bias"], 0.0 * samples.phi, zero,
                           fx=nom.fx, fy=nom.fy, W=nom.W, dy=nom.dy)  # fmt: skip
    G = np.einsum("nij,ni->nj", B, xbar - X)
    g = np.einsum("nij,ni->nj", Bh, xbar - Xh)
    wheel = np.array([[0.5, 1 / nom.D, 0.0], [0.5, -1 / nom.D, 0.0], [0.0, 0.0, 1.0]])
    Gc, gc = G @ wheel.T, g @ wheel.T
    steps = np.array([study.quantizer.wheel_step, study.quantizer.wheel_step,
                      study.quantizer.tilt_step])  # fmt: skip
    return (steps * np.maximum(0.0, np.abs(Gc - gc) - np.abs(gc))).sum(axis=1)


@dataclass(frozen=True)
class SampledSettings:
    """The budget of the sampled proof.

    Attributes
    ----------
    evaluations : int or None
        Boxes per supremum (C_M, C_N, Q; the rate proof 10 times as many).
    time_limit : float or None
        Seconds per supremum; none by default.
    gap : float
        Target relative gap, default 0.02.
    """

    evaluations: int | None = None
    time_limit: float | None = None
    gap: float = 0.02


def _not_covered(study, radius, why, alpha_min) -> SampledVerdict:
    return SampledVerdict(
        sampled_scope(study, radius, None), "not covered", "not covered", alpha_min,
        not_covering=tuple(why),
    )  # fmt: skip


def prove_sampled(study, alpha, settings: SampledSettings, *, seed=None, progress=None):
    """The sampled loop's band, proved (docs/model.md §12).

    Parameters
    ----------
    study : Study
        The study as given (its own latency d, quantizer, law (17)).
    alpha : array_like, shape (3,)
        Gains, 1/s.
    settings : SampledSettings
    seed : int, optional
        The rate bound's seed (default the study's).
    progress : callable, optional
        Called as progress(kind, lower, upper, boxes, boxes_left).

    Returns
    -------
    SampledVerdict
    """
    from robustvt.study.space import Space

    alpha = np.asarray(alpha, dtype=float)
    a_min = float(np.min(alpha))
    robot, q = study.robot, study.quantizer
    radius = inner_radius(Space(study))
    why = _not_covering(robot, q)
    if why:
        return _not_covered(study, radius, why, a_min)
    start = time.perf_counter()
    held = study.model_copy(
        update={"robot": robot.model_copy(update={"latency": robot.latency_max + 1})}
    )
    held._text = study.text
    boxes = settings.evaluations
    derived, info = with_latency(
        held, alpha, seed=seed, prove=True, time_limit=settings.time_limit, progress=progress,
        evaluations=None if boxes is None else 10 * boxes,
    )  # fmt: skip
    scope = sampled_scope(study, radius, info["box"])
    if info["box"] != "proved":
        return SampledVerdict(scope, "undecided", "box not proved", a_min, rate=tuple(info["rate"]))
    found = _suprema(Space(derived), alpha, settings, progress)
    upper = {k: bb.finite_or_none(b.upper) for k, b in found.items()}
    verdict = SampledVerdict(
        scope,
        "undecided",
        None,
        a_min,
        C_M_upper=upper["ratio"],
        C_N_upper=upper["c_norm"],
        Q_upper=upper["quantization"],
        rate=tuple(info["rate"]),
        delay_bound=tuple(info["delay_bound"]),
        boxes=int(sum(b.boxes for b in found.values())),
        seconds=time.perf_counter() - start,
        C_M_found=bb.finite_or_none(found["ratio"].lower),
        C_N_found=bb.finite_or_none(found["c_norm"].lower),
        Q_found=bb.finite_or_none(found["quantization"].lower),
    )
    if verdict.inside:
        return _with(verdict, "proved", None)
    return _with(verdict, "undecided", _undecided(verdict))


def _not_covering(robot, q) -> list[str]:
    """What of the robot and its quantizer the sampled proof does not cover."""
    why = []
    why += ["deadband"] if any(x > 0 for x in robot.deadband) else []
    why += ["dropout"] if robot.dropout > 0 else []
    why += ["saturation"] if q.wheel_max is not None or q.tilt_range is not None else []
    why += ["no law"] if not q.law else []
    return why


def _suprema(space, alpha, settings: SampledSettings, progress) -> dict:
    """The SupremumBound of C_M's ratio, |c| and Q over the space, by kind."""
    limit = np.inf if settings.time_limit is None else float(settings.time_limit)
    found = {}
    for kind, problem in (
        ("ratio", bb.Problem(space, alpha, "ratio")),
        ("c_norm", bb.Problem(space, alpha, "c_norm")),
        ("quantization", QuantizationProblem(space, alpha)),
    ):
        tick = None if progress is None else (lambda *a, k=kind: progress(f"sampled {k}", *a))
        found[kind] = bb.bound_supremum(
            problem,
            time_limit=limit,
            gap=settings.gap,
            evaluations=settings.evaluations,
            progress=tick,
        )
    return found


def _undecided(verdict: SampledVerdict) -> SampledReason:
    """Why a band was not proved inside the invariant ball (a key of
    :data:`robustvt.results.SAMPLED_REASONS`)."""
    reach = verdict.band_reach
    r = verdict.scope.invariant_radius
    if reach is not None and r is not None and reach >= r:
        return "band beyond reach"
    if verdict.band is None:
        return "not above"
    return "outside ball"


def _with(verdict: SampledVerdict, status: str, reason: SampledReason | None) -> SampledVerdict:
    from dataclasses import replace

    return replace(verdict, status=status, reason=reason)
