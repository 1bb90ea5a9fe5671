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

__all__ = ["ros2_parameters", "study_system", "write_ros2_parameters"]


def study_system(study: Study, alpha=None, *, quantized: bool = True) -> ct.NonlinearIOSystem:
    """The study's closed loop with gains ``alpha`` as a python-control system.

    Parameters
    ----------
    study : Study
        Its ``nominal`` (controller and world: fx, fy, W, dy, D, T), ``xbar``,
        ``target.start`` (cm), ``quantizer`` and ``simulation.sigma_min``.
        The target must be static.
    alpha : array_like, shape (3,), or str, optional
        Gains, 1/s, e.g. the designed ones; default the study's.
    quantized : bool
        Quantize the commands with the study's quantizer (and law (17));
        False gives the smooth loop, which ``control.linearize`` accepts.

    Returns
    -------
    control.NonlinearIOSystem
        States (x, z, theta, phi) of the robot (cm, cm, rad, rad), no inputs,
        outputs the image error Xbar - X (px); ``dt`` = the study's T.

    Examples
    --------
    >>> import control as ct, numpy as np
    >>> from robustvt.study.schema import load_study
    >>> study = load_study("paper_static")
    >>> loop = study_system(study, [0.14, 0.14, 0.14])
    >>> t = np.arange(600) * loop.dt
    >>> response = ct.input_output_response(loop, t, X0=np.zeros(4))
    """
    if study.target.motion != "static":
        raise InputError("target.motion: study_system supports a static target only")
    q = study.quantizer.to_quantizer() if quantized else None
    return closed_loop_system(
        study.gains.alpha if alpha is None else list(np.asarray(alpha, dtype=float)),
        target_start=tuple(study.target.start),
        nominal=study.nominal.to_nominal(),
        quantizer=q,
        sigma_min=study.simulation.sigma_min,
        Xbar=study.xbar,
    )


#: The ROS 2 node the parameter file is for, unless the user names another.
ROS_NODE = "visual_tracker"


def valid_node(node) -> bool:
    """A ROS 2 node name, optionally namespaced: letters, digits and '_', parts split by '/'."""
    import re

    pattern = r"/?[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*"
    return isinstance(node, str) and re.fullmatch(pattern, node) is not None


def ros2_parameters(alpha, quantizer, *, node: str = ROS_NODE) -> dict:
    """Gains and quantizer settings as a ROS 2 parameter file's content.

    Parameters
    ----------
    alpha : array_like, shape (3,)
        Gains (alpha_x, alpha_y, alpha_d), 1/s.
    quantizer : robustvt.model.parameters.Quantizer
        Its steps (cm/s, rad/s), mode, law and the saturations it has
        (``wheel_max`` cm/s, ``tilt_range`` rad; left out where none: a ROS 2
        parameter has no null).
    node : str
        The node's name (letters, digits, '_' and '/' namespaces).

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
        "wheel_step": float(quantizer.wheel_step),
        "tilt_step": float(quantizer.tilt_step),
        "mode": str(quantizer.mode),
        "law": bool(quantizer.law),
    }
    if quantizer.wheel_max is not None:
        q["wheel_max"] = float(quantizer.wheel_max)
    if quantizer.tilt_range is not None:
        q["tilt_range"] = [float(x) for x in quantizer.tilt_range]
    params = {"alpha_x": a[0], "alpha_y": a[1], "alpha_d": a[2], "quantizer": q}
    return {node: {"ros__parameters": params}}


def write_ros2_parameters(path, alpha, quantizer, *, node: str = ROS_NODE):
    """Write :func:`ros2_parameters` as YAML to ``path``, whole (write, then rename)."""
    import yaml

    from robustvt.files import atomic_path

    content = ros2_parameters(alpha, quantizer, node=node)
    text = (
        "# robustvt gains: load with `ros2 run <package> <executable> --ros-args "
        "--params-file gains.yaml`\n"
        "# alpha_*: 1/s; quantizer: wheel_step, wheel_max cm/s; tilt_step rad/s; tilt_range rad\n"
        + yaml.safe_dump(content, sort_keys=False, default_flow_style=False)
    )
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return path
