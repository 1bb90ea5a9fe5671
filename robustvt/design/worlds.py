"""Worlds found by the stages of a run, carried into the design's constraint set.

A world is a point of a study's uncertainty box and region: the true
parameters (and any direct perturbations, the latency's delay among them) and
the image state, tilt, heading and target velocity. The search's worst case,
the proof's incumbent boxes, falsify's failures and near misses and the
sweep's failed trials are each such a point; :func:`encode` places them in
the unit cube of any study's :class:`robustvt.study.space.Space` (clipped into
its box: a world of a wider box lands on the nearest point of this one), so
that :func:`robustvt.design.synthesis.design` holds its gains to them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robustvt.analysis.worst_case import worst_case
from robustvt.model.quantities import REGISTRY, truth_columns
from robustvt.study.space import Space

__all__ = ["World", "encode", "from_falsification", "from_point", "from_worst_case"]

#: Where a world was found.
SOURCES = ("search", "proof", "falsify", "sweep", "planted")


@dataclass(frozen=True)
class World:
    """One point of the box and region, as the stage that found it saw it.

    Attributes
    ----------
    source : str
        One of :data:`SOURCES`.
    parameters : dict
        Column -> true value (plant quantities) or perturbation (direct ones),
        as in ``worst_case['parameters']``.
    X : tuple of float
        The true image state (x_i, y_i, d_x), px.
    phi, theta : float
        Tilt and heading, rad.
    V : tuple of float or None
        The target's velocity in the robot frame, cm/s (None: static).
    label : str
        What it is ("C_M's worst case", "a proof's box centre", ...).
    """

    source: str
    parameters: dict
    X: tuple
    phi: float
    theta: float
    V: tuple | None = None
    label: str = ""


def from_worst_case(worst: dict, source: str, label: str = "") -> World:
    """A world from a ``worst_case`` dict of :func:`robustvt.analysis.worst_case.worst_case`."""
    s = worst["state"]
    return World(
        source, dict(worst["parameters"]), tuple(s["X"]), float(s["phi"]), float(s["theta"]),
        None if s.get("V") is None else tuple(s["V"]), label,
    )  # fmt: skip


def from_point(space: Space, u, source: str, label: str = "") -> list[World]:
    """The worlds of cube points ``u`` (n, d) of ``space``."""
    u = np.atleast_2d(np.asarray(u, dtype=float))
    alpha = np.ones(3)  # the world does not depend on the gains; worst_case asks for some
    return [from_worst_case(worst_case(space, row, alpha), source, label) for row in u]


def from_falsification(study, world: dict, source: str = "falsify", label: str = "") -> World:
    """A falsification's world (``Falsification.world``: errors, X, phi, theta, speed)."""
    nominal = study.nominal.to_nominal()
    params = {}
    for key, values in world["errors"].items():
        name, kind = key.split(".")
        q = REGISTRY[name]
        if q.enters == "plant":
            base = params.get(name, getattr(nominal, name))
            value = float(values[0])
            params[name] = base * (1 + value) if kind == "rel" else base + value
        else:
            params[q.column_of(kind)] = list(map(float, values))
    speed = world.get("speed")
    V = None if not speed else (0.0, 0.0, float(speed))  # along the heading: direction 0
    return World(
        source, params, tuple(world["X"]), float(world["phi"]), float(world["theta"]), V, label
    )


def _error(world: World, name: str, kind: str, space: Space, both: bool) -> np.ndarray | None:
    """The error of (name, kind) that reproduces the world's value; None where it has none."""
    q = REGISTRY[name]
    p = world.parameters
    if q.enters == "plant":
        if name not in p:
            return None
        true, nom = float(p[name]), float(getattr(space.nominal, name))
        if kind == "rel":
            return np.array([true / nom - 1.0])
        # with both kinds the relative error carries the whole difference
        return np.array([0.0 if both else true - nom])
    column = q.column_of(kind)
    return None if column not in p else np.ravel(np.asarray(p[column], dtype=float))


def _unit(e, bound, centre, half):
    """The inverse of :func:`robustvt.study.space._unit_to_error`, clipped to [0, 1]."""
    safe = np.where(half > 0, half, 1.0)
    y = np.where(half > 0, (e - centre) / safe, 0.0)
    if bound.distribution == "uniform":
        u = 0.5 * (y + 1)
    else:
        from scipy.stats import truncnorm  # here: scipy.stats costs a second of start-up

        s = bound.sigma
        u = truncnorm.cdf(np.clip(y, -1, 1), -1 / s, 1 / s, scale=s)
    return np.clip(u, 0.0, 1.0)


def _state_coordinates(world: World, space: Space, spec) -> np.ndarray:
    kind = spec[0]
    X = np.asarray(world.X, dtype=float)
    if kind == "ball":
        y = (np.asarray(space.xbar) - X) / spec[1]
        inf, two = np.abs(y).max(), np.sqrt(y @ y)
        return 0.5 * (y * two / max(inf, 1e-300) + 1)
    lo, hi = spec[2]
    if kind == "box":
        value = X[spec[1]]
    else:
        V = np.zeros(3) if world.V is None else np.asarray(world.V, dtype=float)
        value = {
            "phi": world.phi,
            "theta": world.theta,
            "speed": float(np.hypot(V[0], V[2])),
            "direction": float(np.arctan2(V[0], V[2]) - world.theta),
        }[spec[1]]
        if spec[1] == "direction":  # the angle into [-pi, pi)
            value = (value + np.pi) % (2 * np.pi) - np.pi
    return np.array([(value - lo) / (hi - lo) if hi > lo else 0.5])


def encode(space: Space, worlds) -> np.ndarray:
    """The worlds as cube points (n, d) of ``space``, clipped into its box.

    A coordinate the world does not give (an uncertain quantity it was not
    found with) takes the centre of its interval.
    """
    kinds: dict[str, list[str]] = {}
    for _, spec in space._decoders:
        if spec[0] not in ("ball", "box", "range", "fixed"):
            kinds.setdefault(spec[0], []).append(spec[1])
    out = np.full((len(worlds), space.dim), 0.5)
    for i, world in enumerate(worlds):
        for sl, spec in space._decoders:
            if spec[0] == "fixed":
                continue
            if spec[0] in ("ball", "box", "range"):
                out[i, sl] = np.clip(_state_coordinates(world, space, spec), 0.0, 1.0)
                continue
            name, kind, bound, centre, half = spec
            e = _error(world, name, kind, space, both=len(kinds[name]) > 1)
            if e is not None and e.size == sl.stop - sl.start:
                out[i, sl] = _unit(e, bound, centre, half)
    return out


def truth_parameters(row: dict) -> dict:
    """The parameters of a trial row of ``trials.parquet`` (its truth columns)."""
    params = {}
    for name, q in truth_columns().items():
        if not q.shape:
            if name in row:
                params[name] = float(row[name])
            continue
        labels = ["_x", "_y", "_z"] if q.shape == (3,) else [f"_{j}" for j in range(q.components)]
        if all(f"{name}{lab}" in row for lab in labels):
            params[name] = [float(row[f"{name}{lab}"]) for lab in labels]
    return params
