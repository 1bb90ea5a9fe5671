"""What to do next: relaxations that, applied, work; the per-quantity sensitivity."""

import re
import subprocess
import sys

import pytest

from robustvt.analysis.constants import analyse
from robustvt.design import advice
from robustvt.design.synthesis import Infeasible, design
from robustvt.output import plots
from robustvt.study.schema import load_study

#: Another robot (500 px lenses, 20 cm target, 640 x 480): the paper's large gains fail
#: Theorem 1's test and no min-gain design with eta = 0.02 exists on its box.
OTHER_ROBOT = """
name = "other_robot"
seed = 7
[nominal]
fx = 500.0
fy = 500.0
W = 20.0
image = [640, 480]
xbar = [0.0, 0.0, 60.0]
[gains]
alpha = "paper_large"
[uncertainty]
fx = { rel = 0.20 }
fy = { rel = 0.20 }
W = { rel = 0.20 }
tilt_bias = { abs = 0.05 }
[region]
radius = 40.0
d_x = [30.0, 100.0]
[analysis]
samples = 20000
starts = 2
[design]
samples = 20000
"""


def robustvt(*args, cwd):
    return subprocess.run(
        [sys.executable, "-m", "robustvt", *args], capture_output=True, text=True, cwd=cwd
    )


@pytest.mark.slow
def test_an_infeasible_design_names_a_relaxation_that_designs(tmp_path):
    study = tmp_path / "other_robot.toml"
    study.write_text(OTHER_ROBOT)
    with pytest.raises(Infeasible):
        design(load_study(study))
    run = robustvt("gains", str(study), "--no-pareto", cwd=tmp_path)
    assert run.returncode == 1 and "infeasible" in run.stderr
    assert "what to do next" in run.stdout
    scale = re.search(r"\[uncertainty\] scale = ([0-9.]+)", run.stdout)
    assert scale, run.stdout
    # applied to the study file as a user would, the relaxation designs
    relaxed = tmp_path / "relaxed.toml"
    relaxed.write_text(
        OTHER_ROBOT.replace("[uncertainty]\n", f"[uncertainty]\nscale = {scale[1]}\n")
    )
    again = robustvt("gains", str(relaxed), "--no-pareto", "--no-advice", cwd=tmp_path)
    assert again.returncode == 0, again.stderr
    assert "check (seed" in again.stdout
    assert float(scale[1]) < 1


@pytest.mark.slow
def test_every_offered_relaxation_designs_when_applied():
    study = load_study(OTHER_ROBOT)
    found = advice.design_relaxations(study)
    assert found
    for r in found:
        assert design(load_study(OTHER_ROBOT, **r["apply"])).report["gains"]


def test_removing_the_only_uncertain_quantity_leaves_no_deficit():
    study = load_study(
        "seed = 3\n[uncertainty]\ntilt_bias = { abs = 0.05 }\n[analysis]\nsamples = 2000\n"
    )
    sens = advice.sensitivity(study, samples=2000)
    (row,) = sens["rows"]
    assert row["quantity"] == "tilt_bias"
    assert abs(row["C_M"]) < 1e-9  # the model is exact: M = 0 at every sample
    assert sens["C_M_all"] > 1e-3 and row["passes"]


def test_the_quantity_that_drives_c_m_comes_first():
    study = load_study(
        "seed = 3\n[uncertainty]\nD = { rel = 0.001 }\ntilt_bias = { abs = 0.05 }\n"
        "[analysis]\nsamples = 2000\n"
    )
    sens = advice.sensitivity(study, samples=2000)
    assert [r["quantity"] for r in sens["rows"]] == ["tilt_bias", "D"]
    assert sens["rows"][0]["C_M"] < 0.1 * sens["C_M_all"]
    fig = plots.plot_sensitivity(sens, "two quantities")
    assert not plots.figure_problems(fig)
    assert len(fig.axes[0].patches) == 3  # every quantity, without each of the two


@pytest.mark.slow
def test_the_certified_scale_passes_and_a_larger_box_fails():
    study = load_study("paper_static", analysis={"samples": 20000})
    assert not analyse(study)[0].verdict.holds
    found = advice.certified_scale(study)
    assert 0 < found["scale"] < 1
    inside = load_study(
        "paper_static", analysis={"samples": 20000}, uncertainty={"scale": found["scale"] * 0.9}
    )
    outside = load_study(
        "paper_static",
        analysis={"samples": 20000},
        uncertainty={"scale": min(1.0, found["scale"] * 1.5)},
    )
    assert analyse(inside, seed=99)[0].verdict.holds  # a fresh seed agrees
    assert not analyse(outside, seed=99)[0].verdict.holds


def test_a_bound_outside_the_region_without_a_design_goes_to_c_n(monkeypatch):
    """The study's gains pass, their ultimate bound lies outside the region and no design
    ran (``robustvt cm latency``): the advice measures C_N's drivers; it has no designed
    verdict to word (it once made a 'designed' step of None, and the CLI crashed)."""
    from types import SimpleNamespace

    from robustvt.output.text.advice import worded

    outside = SimpleNamespace(holds=True, ultimate={"inside": False})
    cm = SimpleNamespace(verdict=outside, gains=(0.3, 0.3, 0.3))
    asked = {}

    def measure(study, cm, alpha, budget, need):
        asked.update(need)
        return advice._Measured()

    monkeypatch.setattr(advice, "_measure", measure)
    found = advice.advise(load_study("theorem1"), cm)
    assert asked["outside"] and not asked["fails"]
    assert found.designed is None and all(s.kind != "designed" for s in found.steps)
    worded(found)  # words every step
