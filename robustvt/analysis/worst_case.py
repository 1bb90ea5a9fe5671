"""The worst case found, as a world a user can replay, and re-evaluated through the 3-D plant."""

from __future__ import annotations

import numpy as np

from robustvt.analysis.deficit import deficit_terms
from robustvt.model.controller import control
from robustvt.model.quantities import (
    columns,
    truth_columns,
)
from robustvt.study.space import Space

# --- the analysis of a study -------------------------------------------------


def worst_case(space: Space, u, alpha) -> dict:
    """A sample as a user would feed it back into a simulation (like robstab's wcu).

    Returns ``parameters`` (the true values, as for TrueParameters, plus any
    direct perturbations), ``state`` (true X, tilt, heading, target velocity,
    Xe, Delta) and ``simulation`` (``pose0`` and ``target_start`` placing the
    3-D world so that the plant's image is that state).
    """
    from robustvt.model.plant import unproject

    s = space.decode(np.atleast_2d(u), clip=True)
    terms = deficit_terms(s, space.nominal, space.xbar)
    first = s.take(slice(0, 1))
    params = {name: np.asarray(first.values[name])[0].tolist() for name in truth_columns()}
    if first.has_direct:
        params |= {name: np.asarray(first.values[name])[0].tolist() for name in columns("analysis")}
    pose0 = [0.0, 0.0, float(s.theta[0]), float(s.phi[0])]
    target = unproject(s.X[0], pose0[:3], s.phi[0], fx=s.fx[0], fy=s.fy[0], W=s.W[0], dy=s.dy[0])
    return {
        "parameters": params,
        "state": {
            "X": s.X[0].tolist(),
            "phi": float(s.phi[0]),
            "theta": float(s.theta[0]),
            "V": s.V[0].tolist(),
            "Xe": terms.Xe[0].tolist(),
            "delta": float(terms.deficit(alpha)[0]),
            "ratio": float(terms.ratio(alpha)[0]),
        },
        "simulation": {"pose0": pose0, "target_start": target.tolist()},
    }


def plant_deficit(case: dict, alpha, space: Space) -> dict:
    """Delta at a worst case, re-evaluated through the 3-D truth plant.

    The image rate comes from central finite differences of the projection
    while the robot, the tilt and the target move under the controller's
    command for +-1e-5 s: an evaluation independent of the interaction
    model. Returns ``delta``, ``ratio`` (Delta / |Xe|^2) and ``model_delta``
    (the model's value, for comparison).
    """
    from robustvt.model.plant import project

    nominal = space.nominal
    p, sim, state = case["parameters"], case["simulation"], case["state"]
    pose0, P = np.array(sim["pose0"]), np.array(sim["target_start"])
    V = np.array(state["V"])
    true = dict(fx=p["fx"], fy=p["fy"], W=p["W"], dy=p["dy"])
    X = np.asarray(state["X"], dtype=float)
    V_hat = V * (1 + np.asarray(p["velocity_rel"])) + np.asarray(p["velocity_abs"])
    X_hat = X + np.asarray(p.get("delay", 0.0))  # the latency's delay, then the width error
    X_hat[2] = X_hat[2] * (1 + p["width_rel"]) + p["width_abs"]
    u, _ = control(
        X_hat,
        pose0[3] + p["tilt_bias"],
        pose0[2] + p["heading_bias"],
        V_hat,
        np.asarray(alpha, dtype=float),
        fx=nominal.fx,
        fy=nominal.fy,
        W=nominal.W,
        dy=nominal.dy,
    )
    v, w, wt = u[0], u[1] * nominal.D / p["D"], u[2]  # wheel speeds made with D^

    def image(h):
        theta = pose0[2]
        pose = pose0[:3] + h * np.array([v * np.sin(theta), v * np.cos(theta), w])
        return project(P + h * V, pose, pose0[3] + h * wt, **true)[0]

    h = 1e-5
    rate = (image(h) - image(-h)) / (2 * h)
    Xe = space.xbar - X
    delta = float(Xe @ (np.asarray(alpha) * Xe) - Xe @ rate)
    return {
        "delta": delta,
        "ratio": delta / float(Xe @ Xe),
        "model_delta": state["delta"],
        "method": "central finite differences of the 3-D projection (h = 1e-5 s)",
    }
