"""The analysis' constants: the invariant ball inside the region."""

import numpy as np
import pytest

from robustvt.analysis.constants import inner_radius
from robustvt.study.schema import load_study
from robustvt.study.space import Space

# Xbar = (0, 0, 35) px; the image is 320 x 240 px (half widths 160, 120)
BOX = """
name = "box"
[region]
x_i = [-30.0, 50.0]
y_i = [-40.0, 12.0]
d_x = [20.0, 60.0]
"""


def _space(region: str) -> Space:
    return Space(load_study(f'name = "r"\n[region]\n{region}\n'))


@pytest.mark.parametrize(
    "region, radius",
    [
        # the nearest face: y_i's upper one, 12 px above Xbar (not the farther 40 below)
        ("x_i = [-30.0, 50.0]\ny_i = [-40.0, 12.0]\nd_x = [20.0, 60.0]", 12.0),
        # d_x's lower face, 15 px below 35 px
        ("x_i = [-30.0, 50.0]\ny_i = [-40.0, 40.0]\nd_x = [20.0, 60.0]", 15.0),
        # a ball smaller than the room the box leaves: the ball
        ("radius = 10.0\nd_x = [20.0, 60.0]", 10.0),
        # a ball larger than the room: the room (d_x's 15 px)
        ("radius = 40.0\nd_x = [20.0, 60.0]", 15.0),
        # a ball alone: clipped by the image (its half height 120 px)
        ("radius = 500.0", 35.0 - 1e-9),
        # a region that leaves Xbar out: no ball
        ("x_i = [-30.0, 50.0]\ny_i = [-40.0, 40.0]\nd_x = [40.0, 60.0]", 0.0),
    ],
)
def test_the_inner_radius_is_the_distance_to_the_nearest_face_or_the_ball(region, radius):
    assert inner_radius(_space(region)) == pytest.approx(radius, abs=1e-12)


def test_the_ball_of_the_inner_radius_fits_the_box_and_no_larger_one_does():
    space = Space(load_study(BOX))
    r = inner_radius(space)
    lo, hi = space._box()
    xbar = np.asarray(space.xbar, float)
    rng = np.random.default_rng(3)
    directions = rng.normal(size=(20000, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    sphere = xbar + r * directions
    assert np.all((sphere >= lo - 1e-9) & (sphere <= hi + 1e-9))
    # a slightly larger ball pokes out, along +y_i (the nearest face)
    assert xbar[1] + 1.001 * r > hi[1]
