"""The designed loop as a python-control system, for the tools a user already has.

:func:`study_system` is the closed loop of a study (its nominal model, its
quantizer and law (17), its static target, its desired state) with the chosen
gains, as a discrete-time ``control.NonlinearIOSystem``: simulate it with
``control.input_output_response``, or, unquantized, linearise it with
``control.linearize`` about a pose where the target is centred. It is the
same loop robustvt simulates (``robustvt.model.reference``, checked against the
compiled simulator), with the true world equal to the controller's model.
"""

from __future__ import annotations

import control as ct
import numpy as np

from robustvt.errors import InputError
from robustvt.model.reference import closed_loop_system
from robustvt.study.schema import Study

__all__ = ["ros2_parameters", "study_system", "study_system_refusal", "write_ros2_parameters"]


def study_system(study: Study, alpha=None, *, quantized: bool = True) -> ct.NonlinearIOSystem:
    """The study's closed loop with gains ``alpha`` as a python-control system.

    Parameters
    ----------
    study : Study
        Its ``nominal`` (controller and world: fx, fy, W, dy, D, T), ``xbar``,
        ``target.start`` (cm), ``quantizer``, ``simulation.sigma_min`` and its
        robot's ``latency`` (the largest of a range, sampling periods: a delay
        line of 3 states per period) and ``deadband``. The target must be
        static, without dropout or noise (:func:`study_system_refusal` says
        why not, in one line).
    alpha : array_like, shape (3,), or str, optional
        Gains, 1/s, e.g. the designed ones; default the study's.
    quantized : bool
        Quantize the commands with the study's quantizer (and law (17));
        False gives the smooth loop, which ``control.linearize`` accepts.

    Returns
    -------
    control.NonlinearIOSystem
        States (x, z, theta, phi) of the robot (cm, cm, rad, rad), then the
        delay line (3 per period of latency, px, NaN before the first frame), no
        inputs, outputs the image error Xbar - X (px); ``dt`` = the study's T.

    Examples
    --------
    >>> import control as ct, numpy as np
    >>> from robustvt.study.schema import load_study
    >>> study = load_study("paper_static")
    >>> loop = study_system(study, [0.14, 0.14, 0.14])
    >>> t = np.arange(600) * loop.dt
    >>> response = ct.input_output_response(loop, t, X0=np.zeros(4))
    """
    refusal = study_system_refusal(study)
    if refusal is not None:
        raise InputError(refusal)
    q = study.quantizer.to_quantizer() if quantized else None
    return closed_loop_system(
        study.gains.alpha if alpha is None else list(np.asarray(alpha, dtype=float)),
        target_start=tuple(study.target.start),
        nominal=study.nominal.to_nominal(),
        quantizer=q,
        sigma_min=study.simulation.sigma_min,
        Xbar=study.xbar,
        latency=study.robot.latency_max,
        deadband=tuple(study.robot.deadband),
    )


def study_system_refusal(study: Study) -> str | None:
    """Why :func:`study_system` cannot model the study, in one line naming the field; None
    where it can (a static target; its latency, the largest of a range, and deadband kept)."""
    if study.target.motion != "static":
        return (
            "target.motion: study_system models a static target only: the moving target's "
            "circle and the controller's velocity feedforward C are not in the python-control "
            "loop (simulate it with robustvt.validation.montecarlo.simulate_worlds)"
        )
    if study.robot.dropout > 0:
        return "robot.dropout: study_system has no lost frames (set dropout = 0 to export)"
    if study.simulation.noise > 0:
        return "simulation.noise: study_system has no measurement noise (set noise = 0)"
    return None


#: The ROS 2 node the parameter file is for, unless the user names another.
ROS_NODE = "visual_tracker"


def valid_node(node) -> bool:
    """A ROS 2 node name, optionally namespaced: letters, digits and '_', parts split by '/'."""
    import re

    pattern = r"/?[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*"
    return isinstance(node, str) and re.fullmatch(pattern, node) is not None


def ros2_parameters(alpha, quantizer, *, node: str = ROS_NODE, study=None, proof=None) -> dict:
    """Gains, quantizer settings and the loop they were designed for, as a ROS 2 parameter
    file's content, in SI units (REP 103: metres, seconds, radians; image quantities in px).

    Parameters
    ----------
    alpha : array_like, shape (3,)
        Gains (alpha_x, alpha_y, alpha_d), 1/s.
    quantizer : robustvt.model.parameters.Quantizer
        Its steps (cm/s, rad/s; written m/s, rad/s), mode, law and the
        saturations it has (``wheel_max`` cm/s, written m/s; ``tilt_range``
        rad; left out where none: a ROS 2 parameter has no null).
    node : str
        The node's name (letters, digits, '_' and '/' namespaces).
    study : Study, optional
        The study designed for: adds ``sampling_period`` (s), ``set_point``
        (x_i, y_i, d_x, px), ``latency_steps``, and ``nominal`` (fx, fy, image
        px; W, dy, D m), the model the gains were sized for.
    proof : dict, optional
        ``status`` ('proved' or 'not proved') and ``basis`` of the gains (see
        :func:`proof_status`); default 'not proved'.

    Returns
    -------
    dict
        ``{node: {'ros__parameters': {...}}}``, for :func:`write_ros2_parameters`.
    """
    from robustvt.model.parameters import gains

    if not valid_node(node):
        raise InputError(f"node: expected a ROS 2 node name (letters, digits, '_'), got {node!r}")
    a = [float(x) for x in gains(alpha)]
    q = {
        "wheel_step": float(quantizer.wheel_step) * CM,
        "tilt_step": float(quantizer.tilt_step),
        "mode": str(quantizer.mode),
        "law": bool(quantizer.law),
    }
    if quantizer.wheel_max is not None:
        q["wheel_max"] = float(quantizer.wheel_max) * CM
    if quantizer.tilt_range is not None:
        q["tilt_range"] = [float(x) for x in quantizer.tilt_range]
    params = {"alpha_x": a[0], "alpha_y": a[1], "alpha_d": a[2], "quantizer": q}
    if study is not None:
        n = study.nominal
        params |= {
            "sampling_period": float(n.T),
            "set_point": [float(x) for x in n.xbar],
            "latency_steps": int(study.robot.latency_max),
            "nominal": {
                "fx": float(n.fx),
                "fy": float(n.fy),
                "W": float(n.W) * CM,
                "dy": float(n.dy) * CM,
                "D": float(n.D) * CM,
                "image": [float(x) for x in n.image],
            },
        }
    proof = proof or {"status": "not proved", "basis": "no proof ran"}
    params["proof"] = {"status": str(proof["status"]), "basis": str(proof["basis"])}
    return {node: {"ros__parameters": params}}


#: Centimetres in a metre's unit: robustvt's lengths are cm, ROS's m.
CM = 0.01


def proof_status(gains_report: dict) -> dict:
    """Whether designed gains are proved, from ``gains.json``: 'proved' only where
    ``robustvt gains --prove`` proved the design's condition; else 'not proved', with what
    the gains rest on (the independent check's margin, at the C_M found)."""
    p = gains_report.get("proof")
    if p is not None and p.get("status") == "proved":
        return {"status": "proved", "basis": f"{p['condition']} condition proved by sound bounds"}
    check = gains_report.get("check") or {}
    margin = check.get("margin")
    basis = "no proof ran" if p is None else f"proof {p.get('status', 'not proved')}"
    if margin is not None:
        basis += f"; independent check: alpha_min / C_M found = {margin:.4g} (not a proof)"
    return {"status": "not proved", "basis": basis}


def write_ros2_parameters(
    path, alpha, quantizer, *, node: str = ROS_NODE, study=None, proof=None
):  # fmt: skip
    """Write :func:`ros2_parameters` as YAML to ``path``, whole (write, then rename)."""
    import yaml

    from robustvt.files import atomic_path

    content = ros2_parameters(alpha, quantizer, node=node, study=study, proof=proof)
    text = (
        "# robustvt gains: load with `ros2 run <package> <executable> --ros-args "
        "--params-file gains.yaml`\n"
        "# SI units: alpha_* 1/s; sampling_period s; quantizer wheel_step, wheel_max m/s, "
        "tilt_step rad/s, tilt_range rad;\n"
        "# nominal W, dy, D m; fx, fy, image, set_point (x_i, y_i, d_x) px; latency_steps in "
        "sampling periods\n" + yaml.safe_dump(content, sort_keys=False, default_flow_style=False)
    )
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return path
