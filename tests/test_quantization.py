"""Uniform quantizers and the robust law (17)."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from robustvt.model.quantization import body_velocity, quantize, robust_quantize, wheel_speeds


def test_modes_on_known_values():
    x = np.array([-1.5, -0.4, 0.4, 1.5, 2.0])
    np.testing.assert_array_equal(quantize(x, 1.0, "truncate"), [-1, 0, 0, 1, 2])
    np.testing.assert_array_equal(quantize(x, 1.0, "floor"), [-2, -1, 0, 1, 2])
    np.testing.assert_array_equal(quantize(x, 1.0, "round"), [-2, 0, 0, 2, 2])
    np.testing.assert_allclose(quantize(0.07, 0.028), 0.056)


@pytest.mark.parametrize("bad", [0.0, -1.0, np.nan])
def test_bad_step_names_the_field(bad):
    with pytest.raises(ValueError, match="step"):
        quantize(1.0, bad)


def test_unknown_mode_is_rejected():
    with pytest.raises(ValueError, match="mode"):
        quantize(1.0, 1.0, "ceil")


def test_wheel_speeds_and_body_velocity_are_inverse():
    u = np.array([[3.0, 0.2, 0.0], [-1.0, -0.05, 0.1]])
    np.testing.assert_allclose(body_velocity(wheel_speeds(u, 30.0), 30.0), u[:, :2])


finite = st.floats(-50, 50, allow_nan=False)


@given(
    v=finite,
    w=st.floats(-2, 2),
    wt=st.floats(-1, 1),
    g=st.tuples(finite, finite, finite),
    mode=st.sampled_from(["truncate", "round", "floor"]),
    D=st.floats(10, 50),
    wheel_step=st.floats(0.1, 3),
    tilt_step=st.floats(0.005, 0.1),
)
def test_law_17(v, w, wt, g, mode, D, wheel_step, tilt_step):
    u = np.array([v, w, wt])
    gamma = np.array(g)
    kwargs = dict(D=D, wheel_step=wheel_step, tilt_step=tilt_step, mode=mode)
    law = robust_quantize(u, gamma, law=True, **kwargs)
    plain = robust_quantize(u, gamma, law=False, **kwargs)
    ideal = np.array([v - D * w / 2, v + D * w / 2, wt])
    steps = np.array([wheel_step, wheel_step, tilt_step])
    gamma_channels = np.array([g[0] / 2 - g[1] / D, g[0] / 2 + g[1] / D, g[2]])
    delta = law - ideal
    # SNC: every channel's quantization error now helps the decrease of V
    assert np.all(gamma_channels * delta >= -1e-9 * np.abs(gamma_channels) * steps)
    # on the grid
    levels = law / steps
    np.testing.assert_allclose(levels, np.round(levels), atol=1e-9)
    # at most one step from the plain quantizer, and only where the SNC failed
    moved = np.abs(law - plain)
    assert np.all(moved <= steps * (1 + 1e-9))
    np.testing.assert_array_equal(moved > 0, gamma_channels * (plain - ideal) < 0)
