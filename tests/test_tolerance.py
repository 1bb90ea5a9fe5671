"""Issue 25: a moving target judged against a stated tolerance, the bound in plain sight,
exports a robot can take, units in messages, and the faults a newcomer hit."""

import json

import numpy as np
import pytest
import yaml

from robustvt.cli import main
from robustvt.errors import InputError, StudyError
from robustvt.output.text.tolerance import bracket_judged, ultimate_line
from robustvt.results import Prediction, Verdict
from robustvt.study.schema import load_study
from robustvt.validation.montecarlo import allowance, region_radius

#: A moving target with latency, small enough to simulate in a second.
MOVING = """
name = "moving"
seed = 3
[nominal]
T = 0.05
[gains]
alpha = "paper_large"
[uncertainty]
fx = { rel = 0.05 }
velocity = { rel = 0.10 }
[region]
radius = 20.0
d_x = [20.0, 60.0]
[target]
motion = "circle"
speed = [0.0, 10.0]
turn_rate = [-0.1, 0.1]
start = [0.0, 10.0, 150.0]
[robot]
latency = 1
[simulation]
duration = 4.0
[analysis]
samples = 2000
starts = 1
[sweep]
trials = 6
chunk = 6
analysis_samples = 500
"""


def _prediction(bound, proved_bound=None, radius=20.0):
    return Prediction(
        applies=True,
        certified=bound is not None and bound < radius,
        status="undecided",
        C_M=0.1,
        C_N=1.0,
        margin=2.0,
        ultimate_bound=bound,
        proved=None if proved_bound is None else True,
        ultimate_bound_proved=proved_bound,
        region_radius=radius,
    )


# --- 1. the tolerance the user states --------------------------------------------------


def test_the_allowance_is_the_stated_tolerance_else_proved_else_found_and_flags_vacuous():
    study = load_study(MOVING)
    r = region_radius(study)  # the ball |Xe| <= 20 clipped by d_x in [20, 60] about 35
    assert r == pytest.approx(15.0)
    found = allowance(study, _prediction(8027.0))
    assert (found.source, found.band, found.vacuous) == ("found", 8027.0 + 1.5, True)
    proved = allowance(study, _prediction(8027.0, proved_bound=3.0))
    assert (proved.source, proved.band, proved.vacuous) == ("proved", 4.5, False)
    none = allowance(study, _prediction(None))
    assert (none.source, none.band) == ("quantization", 1.5)
    stated = allowance(load_study(MOVING, sweep={"tolerance": 5.0}), _prediction(8027.0))
    assert (stated.source, stated.band, stated.vacuous, stated.limit) == ("stated", 5.0, False, 5.0)
    # the same band at every scale of a bracket: no prediction needed
    assert allowance(load_study(MOVING, sweep={"tolerance": 5.0})).band == 5.0
    # a band exactly the region's radius is vacuous already; just below it is not
    assert allowance(study, _prediction(r - 1.5)).vacuous
    assert not allowance(study, _prediction(r - 1.5 - 1e-9)).vacuous


def test_tolerance_and_ultimate_bound_are_one_or_the_other():
    with pytest.raises(StudyError, match="sweep: tolerance: give tolerance"):
        load_study(MOVING, sweep={"tolerance": 5.0, "ultimate_bound": 2.0})
    with pytest.raises(StudyError, match=r"sweep.tolerance: 0 px is out of range: above 0 px"):
        load_study(MOVING, sweep={"tolerance": 0.0})


def test_a_sweep_flags_a_vacuous_cell_in_the_cli_and_summary(tmp_path, capsys):
    study = tmp_path / "s.toml"
    study.write_text(MOVING.replace("analysis_samples = 500", "ultimate_bound = 100.0"))
    assert main(["sweep", str(study), "--out", str(tmp_path / "v")]) == 0
    text = capsys.readouterr().out
    assert "VACUOUS" in text and "tolerance" in text
    cell = json.loads((tmp_path / "v" / "summary.json").read_text())["cells"][0]
    assert cell["vacuous"] is True and cell["allowance"]["source"] == "pinned"
    assert cell["allowed_band"] == 101.5 and cell["agreement"].startswith("vacuous")
    assert "vacuous" in (tmp_path / "v" / "summary.csv").read_text().splitlines()[0]
    # stated: judged by 5 px, not vacuous, and the failures are counted against it
    study.write_text(MOVING.replace("analysis_samples = 500", "tolerance = 5.0"))
    assert main(["sweep", str(study), "--out", str(tmp_path / "t")]) == 0
    text = capsys.readouterr().out
    assert "VACUOUS" not in text and "|band| <= 5 px (the study's stated tolerance)" in text
    cell = json.loads((tmp_path / "t" / "summary.json").read_text())["cells"][0]
    assert cell["vacuous"] is False and cell["allowance"]["source"] == "stated"
    assert cell["allowed_band"] == 5.0


def test_falsify_and_its_replay_judge_by_the_stated_tolerance(tmp_path):
    from robustvt.validation.falsify import counterexample_text, falsify, replay

    study = load_study(MOVING, sweep={"tolerance": 0.5})  # tighter than the loop keeps
    result = falsify(study, budget=64, popsize=32)
    assert result.allowance["source"] == "stated" and result.allowed_band == 0.5
    assert result.found and not result.vacuous
    text = counterexample_text(study, result)
    assert "tolerance = 0.5" in text and "ultimate_bound" not in text
    path = tmp_path / "c.toml"
    path.write_text(text)
    _, kind = replay(str(path))
    assert kind == result.failure


def test_a_bracket_with_a_stated_tolerance_judges_every_scale_by_one_band():
    from robustvt.validation.falsify import bracket

    study = load_study(MOVING, sweep={"tolerance": 3.0})
    b = bracket(study, axis="gain_scale", grid=[1.0, 4.0], budget=32).to_dict()
    assert b["allowance"]["same"] and not b["allowance"]["vacuous"]
    assert {s["band"] for s in b["allowance"]["scales"]} == {3.0}
    assert "the boundary is where the loop breaks" in bracket_judged(b)[0]


def test_a_bracket_whose_band_changes_says_so():
    b = {
        "axis": "gain_scale",
        "allowance": {
            "scales": [
                {"scale": 1.0, "band": 1.5, "source": "quantization", "vacuous": False},
                {"scale": 4.0, "band": 8028.5, "source": "found", "vacuous": True},
            ],
            "same": False,
            "vacuous": [4.0],
        },
    }
    lines = bracket_judged(b)
    assert "The band changes along gain_scale" in lines[0] and "tolerance" in lines[0]
    assert "At gain_scale 4 the band is not below the region's radius (vacuous)" in lines[1]


# --- 2. the ultimate bound in plain sight ------------------------------------------------


def test_the_ultimate_bound_says_its_status_and_the_region():
    found = Verdict(alpha_min=0.3, C_M=0.1, C_N=400.0, invariant_radius=20.0)
    u = found.ultimate
    assert u == {"value": pytest.approx(2000.0), "status": "found", "region_radius": 20.0,
                 "inside": False}  # fmt: skip
    line = ultimate_line(u)
    assert "= 2000 px (found" in line and "OUTSIDE the region |Xe| <= 20 px" in line
    proved = Verdict(alpha_min=0.3, C_M=0.1, C_N=0.5, C_M_upper=0.2, C_N_upper=1.0,
                     invariant_radius=20.0)  # fmt: skip
    assert proved.ultimate["status"] == "proved" and proved.ultimate["value"] == pytest.approx(10)
    assert proved.ultimate["inside"] and "inside the region" in ultimate_line(proved.ultimate)
    near = Verdict(alpha_min=0.3, C_M=0.1, C_N=4.0, invariant_radius=20.0).ultimate
    assert near["value"] == pytest.approx(20.0) and near["inside"] is False  # 20 px: not inside
    far = Verdict(alpha_min=0.3, C_M=0.1, C_N=20.0, invariant_radius=20.0).ultimate
    assert far["value"] == pytest.approx(100.0) and far["inside"] is False
    refuted = Verdict(alpha_min=0.1, C_M=0.2, C_N=1.0, invariant_radius=20.0).ultimate
    assert refuted["status"] == "none" and refuted["value"] is None
    assert "ultimate" in found.to_dict()


def test_what_to_do_next_measures_c_ns_drivers():
    from robustvt.design.advice import c_n_sensitivity

    study = load_study(MOVING)
    cn = c_n_sensitivity(study, samples=1000)
    drivers = {r["driver"]: r for r in cn["rows"]}
    assert set(drivers) == {"velocity", "latency"}  # no heading_bias in this study
    # each driver removed lowers C_N below the study's (velocity and delay both feed c)
    assert all(r["C_N"] < cn["C_N_all"] for r in cn["rows"])
    assert drivers["latency"]["apply"] == {"robot": {"latency": 0}}


# --- 3. one delay box per study, in one line -----------------------------------------


def test_the_delay_box_line_says_why_cm_and_cm_prove_differ():
    from robustvt.output.text.latency import box_line

    info = {"delay_bound": [4.0, 1.7, 0.6], "delay_bound_found": [4.0, 1.7, 0.6],
            "proof_asked": False, "box": "found"}  # fmt: skip
    assert "with --prove cm proves a box instead" in box_line(info)
    proved = {**info, "delay_bound": [8.6, 3.4, 1.2], "proof_asked": True, "box": "proved"}
    line = box_line(proved)
    assert "(8.6, 3.4, 1.2) px proved, against (4, 1.7, 0.6) px" in line and "\n" not in line


def test_the_time_limit_covers_the_rate_proof_too():
    import time

    from robustvt.analysis.constants import analyse

    study = load_study(MOVING)
    start = time.perf_counter()
    found, _ = analyse(study, samples=500, prove=True, time_limit=4.0)
    elapsed = time.perf_counter() - start
    box = found.latency["proof"]
    assert box["time_limit"] == 2.0  # the box's proof: half of the whole limit, every round
    if found.proof is not None:  # the constants: what the box's proof left
        assert found.proof["time_limit"] == 4.0
        assert found.proof["time_limit_constants"] <= 4.0 - box["seconds"] + 1e-6
    # wall time: the limit, plus each search's last step and the first compile (a shared
    # machine: loose); before, each of 3 rounds had the whole limit and then the constants
    assert elapsed < 60


# --- 4. the faults ---------------------------------------------------------------------

#: A counterexample's kind of study: one world (zero-width boxes, a one-point region) where
#: the ratio is negative, so C_M < 0 and the margin alpha_min / C_M is None.
ONE_WORLD = """
name = "one_world"
seed = 1
[uncertainty]
fx = { rel = [0.1, 0.1] }
W = { rel = [0.1, 0.1] }
[region]
x_i = [10.0, 10.0]
y_i = [0.0, 0.0]
d_x = [35.0, 35.0]
phi = [0.0, 0.0]
theta = [0.0, 0.0]
[simulation]
duration = 2.0
[sweep]
trials = 1
chunk = 1
analysis_samples = 20
"""


def test_a_sweep_whose_margin_is_none_prints_and_exits_0(tmp_path, capsys):
    # `robustvt sweep counterexample.toml --trials 1` ended in a TypeError on margin None
    study = tmp_path / "one.toml"
    study.write_text(ONE_WORLD)
    assert main(["sweep", str(study), "--out", str(tmp_path / "o")]) == 0
    out = capsys.readouterr().out
    assert "(margin none)" in out
    assert "VACUOUS" not in out  # a one-point region (a replay) has no ball to compare with


def test_min_bound_infeasible_says_by_how_much():
    from robustvt.design.synthesis import Infeasible, design

    study = load_study(
        MOVING,
        uncertainty={"fx": {"rel": 0.3}, "W": {"rel": 0.3}},
        design={"alpha_upper": [0.02] * 3, "alpha_lower": [0.01] * 3, "samples": 2000},
    )
    with pytest.raises(Infeasible, match=r"largest decay rate reachable is -[\d.]+ 1/s \(short"):
        design(study, objective="min-bound")


# --- 5. exports a robot can take -------------------------------------------------------


def test_gains_yaml_is_in_si_units_with_the_loop_and_the_proof_status(tmp_path):
    from robustvt.output.report import write_design

    study = load_study("studies/pioneer.toml")
    report = {"gains": [0.2, 0.3, 0.25], "check": {"margin": 1.3}, "form": "lp",
              "condition": "theorem1"}  # fmt: skip
    write_design(study, report, tmp_path, node="pioneer")
    p = yaml.safe_load((tmp_path / "gains.yaml").read_text())["pioneer"]["ros__parameters"]
    assert p["quantizer"]["wheel_step"] == pytest.approx(0.01)  # 1 cm/s
    assert p["sampling_period"] == pytest.approx(1 / 30)
    assert p["set_point"] == list(study.xbar) and p["latency_steps"] == 2
    assert p["nominal"]["D"] == pytest.approx(0.33) and p["nominal"]["W"] == pytest.approx(0.15)
    assert p["nominal"]["fx"] == 525.0 and p["nominal"]["image"] == [640.0, 480.0]
    assert p["proof"]["status"] == "not proved" and "1.3" in p["proof"]["basis"]
    proved = {**report, "proof": {"status": "proved", "condition": "theorem1"}}
    write_design(study, proved, tmp_path / "p")
    q = yaml.safe_load((tmp_path / "p" / "gains.yaml").read_text())
    assert q["visual_tracker"]["ros__parameters"]["proof"]["status"] == "proved"


def test_study_system_keeps_the_latency_and_refuses_a_moving_target_in_one_line():
    import control as ct

    from robustvt.model.reference import closed_loop_system
    from robustvt.output.interop import study_system

    study = load_study("studies/paper_static.toml", robot={"latency": 2})
    loop = study_system(study, [0.2, 0.3, 0.15])
    assert loop.nstates == 4 + 3 * 2
    ref = closed_loop_system(
        [0.2, 0.3, 0.15],
        target_start=tuple(study.target.start),
        nominal=study.nominal.to_nominal(),
        quantizer=study.quantizer.to_quantizer(),
        Xbar=study.xbar,
        latency=2,
    )
    t = np.arange(40) * loop.dt
    X0 = np.concatenate([np.zeros(4), np.full(6, np.nan)])
    a = ct.input_output_response(loop, t, X0=X0).outputs
    b = ct.input_output_response(ref, t, X0=X0).outputs
    np.testing.assert_array_equal(a, b)
    with pytest.raises(InputError, match=r"^target.motion: study_system models a static") as e:
        study_system(load_study(MOVING))
    assert "\n" not in str(e.value)


# --- 6. units in messages, and a plausibility warning ----------------------------------


def test_a_sampling_period_out_of_range_is_refused_with_its_unit():
    with pytest.raises(StudyError, match=r"nominal.T: 33 s is out of range: at most 10 s \(the "):
        load_study("[nominal]\nT = 33\n")


def test_a_latency_or_period_beyond_a_second_is_warned_with_its_unit(tmp_path, capsys):
    from robustvt.cli import _load

    late = load_study("[nominal]\nT = 0.03333333333333333\n[robot]\nlatency = 67\n")
    (warning,) = late.plausibility()
    assert "robot.latency = 67 sampling periods = 2.23 s" in warning and "not ms" in warning
    assert load_study("[nominal]\nT = 2.0\n").plausibility()[0].startswith("nominal.T = 2 s:")
    assert load_study("studies/pioneer.toml").plausibility() == []
    path = tmp_path / "late.toml"
    path.write_text("[robot]\nlatency = 67\n")
    _load(path)
    assert "robustvt: warning: robot.latency = 67 sampling periods" in capsys.readouterr().err
