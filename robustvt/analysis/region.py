"""The region's reach: the invariant ball, the guard's states, what a proof's model leaves out.

The sublevel sets of V = |Xe|^2 / 2 are balls about Xbar; a proof that V
decreases on the region keeps invariant the largest such ball inside the
region (:func:`inner_radius`), which must avoid the states the singularity
guard stops the robot at, for every tilt of the region's range
(:func:`guard_distance`). :func:`continuous_scope` and :func:`sampled_scope`
are the records of what each verdict covers (:class:`robustvt.results.Scope`).
"""

from __future__ import annotations

import numpy as np

from robustvt.results import Scope
from robustvt.study.space import Space

__all__ = ["continuous_scope", "guard_distance", "inner_radius", "outside_of", "sampled_scope"]


def inner_radius(space: Space, *, guard: bool = True) -> float:
    """Radius of the largest ball |Xe| <= r inside the region's states, px.

    The sublevel sets of V = |Xe|^2 / 2 are these balls: the largest one
    inside the region is the set that V' < 0 on the region keeps invariant.
    The region is the clipping box and the image, the ball ``region.radius``
    and, with ``guard`` (default), the states where the controller's
    singularity guard does not stop the robot at any tilt of the region's
    range (with the tilt bias) and any width or delay error of the study
    (:func:`guard_distance`): the proofs exclude those states, so the ball
    must too. ``guard=False`` gives the radius of the box and ball alone
    (the radius before issue 26).
    """
    lo, hi = space._box()
    xbar = np.asarray(space.xbar, dtype=float)
    room = float(np.min(np.minimum(xbar - lo, hi - xbar)))
    radius = space.study.region.radius
    room = max(0.0, room if radius is None else min(radius, room))
    return min(room, guard_distance(space)) if guard else room


def _guard_band(phi_lo: float, phi_hi: float, fy: float, smin: float) -> list[tuple[float, float]]:
    """The values of L = Y^ (px) the guard stops at some tilt of [phi_lo, phi_hi]: open intervals.

    |sigma| = |cos phi - L sin phi / f_y| < smin is, at one tilt with sin phi > 0,
    f_y (cos phi - smin) / sin phi < L < f_y (cos phi + smin) / sin phi (reversed for
    sin phi < 0). Both ends decrease with phi wherever sin phi != 0 (their derivatives
    are (-1 +- smin cos phi) / sin^2 phi < 0 for smin < 1), so over a range of one sign
    of sin phi the union is (lower end at the range's top, upper end at its bottom);
    an end at sin phi = 0 runs to infinity. Ranges beyond (-pi, pi) give the whole line.
    """
    if phi_lo <= -np.pi or phi_hi >= np.pi:
        return [(-np.inf, np.inf)]
    out = []
    a, b = max(phi_lo, 0.0), phi_hi  # sin phi >= 0
    if b > 0.0 and b >= a:
        lower = fy * (np.cos(b) - smin) / np.sin(b)
        upper = np.inf if a == 0.0 else fy * (np.cos(a) + smin) / np.sin(a)
        out.append((lower, upper))
    a, b = phi_lo, min(phi_hi, 0.0)  # sin phi <= 0
    if a < 0.0 and b >= a:
        lower = -np.inf if b == 0.0 else fy * (np.cos(b) + smin) / np.sin(b)
        upper = fy * (np.cos(a) - smin) / np.sin(a)
        out.append((lower, upper))
    return out


def guard_distance(space: Space) -> float:
    """The smallest |Xe| at which the controller's guard may stop the robot, px (a lower bound).

    The guard looks at the measurement X^ (the delay, then the width error:
    d^ = (d_x + dd)(1 + width.rel) + width.abs, y^ = y_i + dy) and the tilt
    estimate phi + tilt_bias with the nominal model: sigma^ depends on X only
    through L = y^ + kappa d^, kappa = f_y^ dy^ / (f_x^ W^). Over the study's
    errors L at Xbar lies in [L_lo, L_hi] and moves by at most
    sqrt(1 + kappa'^2) |Xe|, kappa' = kappa (1 + width.rel), as X leaves Xbar
    (Cauchy-Schwarz), so no state with |Xe| below dist([L_lo, L_hi], guard band)
    / sqrt(1 + kappa'^2) is stopped, at any tilt of the region's range. The
    result is shrunk by 1e-9 relative against rounding; 0 where Xbar itself
    may be stopped.
    """
    study, nom = space.study, space.nominal
    smin = study.simulation.sigma_min
    if smin <= 0:
        return np.inf
    errors = study.uncertainty.intervals()

    def interval(name, kind, j=0):
        pair = errors.get(name, {}).get(kind)
        return (0.0, 0.0) if pair is None else (float(pair[0][j]), float(pair[1][j]))

    tb = interval("tilt_bias", "abs")
    w_rel, w_abs = interval("width", "rel"), interval("width", "abs")
    dy_delay, dd_delay = interval("delay", "abs", 1), interval("delay", "abs", 2)
    kappa = nom.fy * nom.dy / (nom.fx * nom.W)
    xbar = np.asarray(space.xbar, dtype=float)
    # L at Xbar over the errors' corners (L is monotone in each of them, bilinear in dd, rel)
    corners = [
        xbar[1] + y + kappa * ((xbar[2] + dd) * (1.0 + rel) + ab)
        for y in dy_delay for dd in dd_delay for rel in w_rel for ab in w_abs
    ]  # fmt: skip
    l_lo, l_hi = min(corners), max(corners)
    phi = study.region.phi
    dist = np.inf
    for p, q in _guard_band(phi[0] + tb[0], phi[1] + tb[1], nom.fy, smin):
        dist = min(dist, max(0.0, p - l_hi, l_lo - q))
    slope = np.sqrt(1.0 + (kappa * max(abs(1.0 + w_rel[0]), abs(1.0 + w_rel[1]))) ** 2)
    return float(dist / slope * (1.0 - 1e-9)) if np.isfinite(dist) else np.inf


def continuous_scope(study, latency, radius: float) -> Scope:
    """What the continuous-time verdict covers: the unquantized loop read as continuous."""
    return Scope(
        time="continuous",
        period=None,
        quantizer=None,
        law17=False,
        latency=0 if latency is None else latency.steps,
        hold=False,
        delay_box=None if latency is None else latency.box,
        tilt=(float(study.region.phi[0]), float(study.region.phi[1])),
        sigma_min=float(study.simulation.sigma_min),
        invariant_radius=radius,
        outside=outside_of(study, sampled=False),
    )


def outside_of(study, *, sampled: bool) -> tuple[str, ...]:
    """The parts of the simulated loop that a model leaves out, as short names."""
    out = [] if sampled else ["quantizer", "law17", "sampling", "hold"]
    robot, sim, q = study.robot, study.simulation, study.quantizer
    out += ["rounding"] if sim.rounding else []
    out += ["noise"] if sim.noise > 0 else []
    out += ["cylinder"] if sim.width == "cylinder" else []
    out += ["dropout"] if robot.dropout > 0 else []
    out += ["deadband"] if any(x > 0 for x in robot.deadband) else []
    out += ["saturation"] if q.wheel_max is not None or q.tilt_range is not None else []
    return tuple(out)


def sampled_scope(study, radius: float | None, delay_box: str | None) -> Scope:
    """What the sampled verdict covers: period T, the quantizer and law (17), the delay line."""
    q = study.quantizer
    return Scope(
        time="sampled",
        period=float(study.nominal.T),
        quantizer=q.mode,
        law17=bool(q.law),
        latency=int(study.robot.latency_max),
        hold=True,
        delay_box=delay_box,
        tilt=(float(study.region.phi[0]), float(study.region.phi[1])),
        sigma_min=float(study.simulation.sigma_min),
        invariant_radius=radius,
        outside=outside_of(study, sampled=True),
    )
