"""Study files: the shipped ones load; bad ones fail in one line naming the field."""

from pathlib import Path

import pytest

from robustvt.study.schema import load_study

STUDIES = Path(__file__).parent.parent / "studies"


@pytest.mark.parametrize("path", sorted(STUDIES.glob("*.toml")), ids=lambda p: p.name)
def test_shipped_studies_load(path):
    study = load_study(path)
    assert study.text == path.read_text()
    assert study.gains.values().shape == (3,)


def test_defaults_are_table_I():
    study = load_study("# an empty study\n")
    assert (study.nominal.fx, study.nominal.fy, study.nominal.W, study.nominal.D) == (
        294,
        312,
        12,
        30,
    )
    assert study.nominal.dy == 5.0 and study.nominal.T == 0.051
    assert study.quantizer.mode == "truncate" and study.quantizer.law


GOOD = """
[uncertainty]
fx = { rel = 0.1 }
[region]
radius = 20.0
d_x = [20.0, 50.0]
"""

BAD = [
    ("[nominal]\nzoom = 2.0\n", "nominal.zoom: unknown key"),
    ("[nominal]\nW = -12.0\n", "nominal.W"),
    ("[region]\nx_i = [10.0, -10.0]\ny_i = [-5.0, 5.0]\nd_x = [20.0, 40.0]\n", "region.x_i"),
    ("[region]\nradius = 10.0\nphi = [0.2, 0.1]\n", "region.phi"),
    ("[uncertainty]\nfx = { rel = [0.1, -0.1] }\n", "uncertainty.fx.rel"),
    ("[uncertainty]\nvelocity = { rel = [[0.1, 0.1]] }\n", "velocity.rel"),
    ("[uncertainty]\nW = { rel = [-1.0, 0.0] }\n", "W.rel"),
    ("[nominal]\nfx = nan\n", "nominal.fx"),
    ("[uncertainty]\nW = { rel = 1.0 }\n", "W.rel"),
    ("[uncertainty]\nfx = { rel = -0.1 }\n", "uncertainty.fx.rel"),
    ("[uncertainty]\ntilt_bias = { rel = 0.1 }\n", "tilt_bias.rel"),
    ("[uncertainty]\nfx = { relative = 0.1 }\n", "uncertainty.fx.relative"),
    ("[gains]\nalpha = [0.1, 0.0, 0.1]\n", "gains.alpha"),
    ("[gains]\nalpha = [0.1, -0.2, 0.1]\n", "gains.alpha"),
    ("[gains]\nalpha = 'paper_medium'\n", "gains.alpha"),
    ("[target]\nmotion = 'static'\nspeed = 3.0\n", "target"),
    ("[quantizer]\nwheel_step = 0.0\n", "quantizer.wheel_step"),
    ("[analysis]\nsamples = 5\n", "analysis.samples"),
    ("[region]\nradius = 10.0\nd_x = [0.0, 40.0]\n", "region"),
    ("nominal = 3\n", "nominal"),
    ("[nominal\n", "not valid TOML"),
]


@pytest.mark.parametrize("text, field", BAD)
def test_bad_study_names_the_field(text, field):
    load_study(GOOD)  # the base is fine
    with pytest.raises(ValueError) as info:
        load_study(text)
    message = str(info.value)
    assert field in message and "\n" not in message


def test_missing_file_is_reported(tmp_path):
    with pytest.raises(ValueError, match="cannot read"):
        load_study(tmp_path / "nope.toml")
