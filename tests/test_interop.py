"""The designed loop as a python-control system matches robustvt's own simulator."""

import control as ct
import numpy as np
import pytest

from robustvt.model.simulation import simulate
from robustvt.output.interop import study_system
from robustvt.study.schema import load_study

OTHER_ROBOT = """
[nominal]
fx = 500.0
fy = 500.0
W = 20.0
image = [640, 480]
xbar = [0.0, 0.0, 60.0]
[target]
start = [20.0, 15.0, 200.0]
"""


@pytest.mark.parametrize("quantized", [True, False])
def test_the_python_control_loop_is_robustvts_loop(quantized):
    study = load_study(OTHER_ROBOT)
    alpha = [0.2, 0.3, 0.15]  # e.g. designed gains
    loop = study_system(study, alpha, quantized=quantized)
    n = 300
    response = ct.input_output_response(loop, np.arange(n + 1) * loop.dt, X0=np.zeros(4))
    ours = simulate(
        alpha=alpha,
        n_steps=n,
        target_start=study.target.start,
        nominal=study.nominal.to_nominal(),
        quantizer=study.quantizer.to_quantizer() if quantized else None,
        Xbar=study.xbar,
    )
    assert loop.dt == study.nominal.T
    # the start: 500 px lenses, a 20 cm target at 200 cm is 50 px wide, 10 px short of 60
    assert np.isclose(response.outputs[2, 0], 60.0 - 500.0 * 20.0 / (200.0 - 0.0), atol=2.0)
    np.testing.assert_allclose(response.outputs.T, ours.error[0], atol=1e-6)


def test_the_smooth_loop_linearises():
    study = load_study(OTHER_ROBOT)
    loop = study_system(study, [0.2, 0.3, 0.15], quantized=False)
    response = ct.input_output_response(loop, np.arange(2000) * loop.dt, X0=np.zeros(4))
    rest = response.states[:, -1]  # the pose where the target sits at xbar
    lin = ct.linearize(loop, rest, [])
    poles = np.abs(np.linalg.eigvals(lin.A))
    assert np.all(poles <= 1.0 + 1e-6)  # a discrete loop that decays (or holds) near rest
