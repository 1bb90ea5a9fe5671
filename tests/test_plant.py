"""The truth plant: exact arcs, projection, width models, target motions."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from robustvt.model.plant import Circle, VelocityFunction, advance, camera_axes, project


@pytest.mark.parametrize("w", [0.0, 1e-9, 0.3, -2.0])
def test_arc_matches_integration_of_the_kinematics(w):
    v, T, pose = 12.0, 0.4, np.array([3.0, -2.0, 0.7])

    def rhs(t, s):
        return [v * np.sin(s[2]), v * np.cos(s[2]), w]

    ref = solve_ivp(rhs, (0, T), pose, rtol=1e-12, atol=1e-12).y[:, -1]
    np.testing.assert_allclose(advance(pose, [v, w], T), ref, atol=1e-9)


def test_camera_axes_are_orthonormal_and_y_c_is_up_at_zero_tilt(rng):
    R = camera_axes(rng.uniform(-3, 3, 50), rng.uniform(-1, 1, 50))
    np.testing.assert_allclose(
        R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape), atol=1e-12
    )
    np.testing.assert_allclose(camera_axes(0.4, 0.0)[1], [0, 1, 0])


def test_cylinder_width_on_axis_and_off_axis():
    fx, W = 294.0, 12.0
    # on the optical axis, level camera, dy = 0: the silhouette spans
    # 2 f_x R / sqrt(L^2 - R^2) (the two tangent rays)
    L = 100.0
    X, _ = project([0, 0, L], [0, 0, 0], 0.0, fx=fx, fy=312, W=W, dy=0, width="cylinder")
    R = W / 2
    assert X[2] == pytest.approx(2 * fx * R / np.sqrt(L**2 - R**2), rel=1e-12)
    ideal, _ = project([0, 0, L], [0, 0, 0], 0.0, fx=fx, fy=312, W=W, dy=0)
    assert ideal[2] == pytest.approx(fx * W / L)
    # off axis the image of the cylinder is wider than f_x W / Z_c (Remark 1)
    side = project([-50, 0, L], [0, 0, 0], 0.0, fx=fx, fy=312, W=W, dy=0, width="cylinder")[0]
    side_ideal = project([-50, 0, L], [0, 0, 0], 0.0, fx=fx, fy=312, W=W, dy=0)[0]
    assert side[2] > side_ideal[2] * 1.05
    assert side[0] > 0  # world -x is image right


def test_target_behind_the_camera_has_negative_depth():
    _, Zc = project([0, 10, -50], [0, 0, 0], 0.0, fx=294, fy=312, W=12, dy=5)
    assert Zc < 0


def test_velocity_function_integrates_a_circle_like_the_closed_form():
    circle = Circle(speed=10.5, turn_rate=0.1, heading=np.pi)
    from robustvt.model.plant import circle_entries

    def velocity(t):
        _, _, vx, vz = circle_entries(t, 10.5, 0.1, np.pi)
        return np.column_stack([vx, np.zeros_like(t), vz])

    t = np.arange(0, 400) * 0.051
    table = VelocityFunction(velocity, dt=0.02).table(t)
    dx, dz, vx, _vz = circle_entries(t, *circle.circle())
    np.testing.assert_allclose(table[:, 0], dx, atol=1e-9)
    np.testing.assert_allclose(table[:, 2], dz, atol=1e-9)
    np.testing.assert_allclose(table[:, 3], vx, atol=1e-12)


def test_velocity_function_checks_its_shape():
    with pytest.raises(ValueError, match="velocity: expected shape"):
        VelocityFunction(lambda t: np.zeros(3)).table(np.arange(3.0))
