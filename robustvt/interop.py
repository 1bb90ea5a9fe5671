"""The designed loop as a python-control system, for the tools a user already has.

:func:`study_system` is the closed loop of a study (its nominal model, its
quantizer and law (17), its static target, its desired state) with the chosen
gains, as a discrete-time ``control.NonlinearIOSystem``: simulate it with
``control.input_output_response``, or, unquantized, linearise it with
``control.linearize`` about a pose where the target is centred. It is the
same loop robustvt simulates (``robustvt.reference``, checked against the
compiled simulator), with the true world equal to the controller's model.
"""

from __future__ import annotations

import control as ct
import numpy as np

from .errors import InputError
from .reference import closed_loop_system
from .studies import Study

__all__ = ["study_system"]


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
    >>> from robustvt.studies import load_study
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
