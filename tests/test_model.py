"""The interaction model against the 3-D projection of the truth plant."""

import numpy as np
import pytest
from conftest import random_configurations

from robustvt.model.interaction import det_interaction, interaction, sigma
from robustvt.model.plant import project


def test_interaction_matches_finite_differences_of_the_projection(rng):
    n = 2000
    fx, fy = rng.uniform(250, 350, n), rng.uniform(250, 350, n)
    W, dy = rng.uniform(8, 16, n), rng.uniform(-10, 10, n)
    pose, phi, P = random_configurations(rng, n, dy=dy[:, None])
    V = rng.normal(0, 15, (n, 3))
    u = np.column_stack([rng.normal(0, 15, n), rng.normal(0, 0.5, n), rng.normal(0, 0.3, n)])
    theta = pose[:, 2]

    def image(h):
        # first-order motion of robot, tilt and target over time h
        moved = pose + h * np.column_stack(
            [u[:, 0] * np.sin(theta), u[:, 0] * np.cos(theta), u[:, 1]]
        )
        X, _ = project(P + h * V, moved, phi + h * u[:, 2], fx=fx, fy=fy, W=W, dy=dy)
        return X

    h = 1e-4
    rate_fd = (image(h) - image(-h)) / (2 * h)
    X = image(0.0)
    A, B, C = interaction(X, phi, theta, V, fx=fx, fy=fy, W=W, dy=dy)
    rate = np.einsum("nij,nj->ni", A, X) + np.einsum("nij,nj->ni", B, u) + C
    mismatch = np.abs(rate - rate_fd).max(axis=-1) / np.abs(rate_fd).max(axis=-1)
    assert mismatch.max() < 1e-6


def test_interaction_broadcasts_and_keeps_its_shapes(rng):
    X = rng.normal([0, 0, 35], 5, (4, 5, 3))
    A, B, C = interaction(X, 0.1, rng.normal(size=(4, 5)), np.zeros(3), fx=294, fy=312, W=12, dy=5)
    assert A.shape == (4, 5, 3, 3) and B.shape == (4, 5, 3, 3) and C.shape == (4, 5, 3)
    assert np.all(A == 0) and np.all(C == 0)  # a static target has no drift
    _, B1, _ = interaction(X[1, 2], 0.1, 0.0, np.zeros(3), fx=294, fy=312, W=12, dy=5)
    _, Bb, _ = interaction(X, 0.1, 0.0, np.zeros(3), fx=294, fy=312, W=12, dy=5)
    np.testing.assert_array_equal(Bb[1, 2], B1)


def test_closed_form_determinant_equals_the_numerical_one(rng):
    pose, phi, P = random_configurations(rng, 1000)
    X, _ = project(P, pose, phi, fx=294, fy=312, W=12, dy=5)
    _, B, _ = interaction(X, phi, pose[:, 2], np.zeros(3), fx=294, fy=312, W=12, dy=5)
    det = det_interaction(X, phi, fx=294, fy=312, W=12, dy=5)
    np.testing.assert_allclose(det, np.linalg.det(B), rtol=1e-9)
    # det B = -(d_x^2 fy / W) sigma^2: singular exactly where sigma = 0
    s = sigma(X, phi, fx=294, fy=312, W=12, dy=5)
    np.testing.assert_allclose(det, -(X[:, 2] ** 2 * 312 / 12) * s**2, rtol=1e-9)


@pytest.mark.parametrize("above", [True, False])
def test_B_is_singular_when_the_target_is_above_or_below_the_pivot(above):
    # target straight above (or below) the pivot, seen by a camera tilted toward it
    P = np.array([0.0, 120.0 if above else -120.0, 0.0])
    phi = 1.3 if above else -1.3
    X, Zc = project(P, np.zeros(3), phi, fx=294, fy=312, W=12, dy=5)
    assert Zc > 0
    _, B, _ = interaction(X, phi, 0.0, np.zeros(3), fx=294, fy=312, W=12, dy=5)
    assert abs(sigma(X, phi, fx=294, fy=312, W=12, dy=5)) < 1e-12
    assert abs(np.linalg.det(B)) < 1e-9 * np.abs(B).max() ** 3
    # and the singular value vanishes: a direction the input cannot move
    assert np.linalg.svd(B, compute_uv=False)[-1] < 1e-9 * np.abs(B).max()


def test_sigma_is_the_horizontal_distance_ahead_of_the_pivot_over_depth(rng):
    pose, phi, P = random_configurations(rng, 500)
    X, Zc = project(P, pose, phi, fx=294, fy=312, W=12, dy=5)
    heading = np.column_stack([np.sin(pose[:, 2]), np.zeros(500), np.cos(pose[:, 2])])
    ahead = np.einsum("ni,ni->n", P - np.column_stack([pose[:, 0], 0 * phi, pose[:, 1]]), heading)
    np.testing.assert_allclose(sigma(X, phi, fx=294, fy=312, W=12, dy=5), ahead / Zc, rtol=1e-9)


def test_bad_shapes_are_rejected():
    with pytest.raises(ValueError, match="X: expected shape"):
        interaction(np.zeros(2), 0.0, 0.0, np.zeros(3), fx=294, fy=312, W=12, dy=5)
