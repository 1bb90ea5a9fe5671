"""The robot as it is: camera latency, lost frames and deadband in the simulated loop."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from robustvt.model.parameters import XBAR, Quantizer
from robustvt.model.reference import run_reference
from robustvt.model.simulation import dropped_frames, simulate
from robustvt.output.text.constants import verdict_statement
from robustvt.output.text.latency import latency_statement

sys.path.insert(0, str(Path(__file__).parent / "golden"))
from simulation_cases import HERE, cases, fingerprint


@pytest.mark.parametrize("explicit", [False, True])
def test_latency_0_and_dropout_0_give_the_loop_of_before_bit_for_bit(explicit):
    """Every recorded number of the golden cases, frozen before the delay line existed."""
    want = json.loads((HERE / "simulation.json").read_text())
    robot = dict(latency=0, dropout=0.0, hold="command", deadband=(0.0, 0.0)) if explicit else {}
    for name, kwargs in cases().items():
        got = fingerprint(simulate(**kwargs, **robot))
        assert {k: got[k] for k in want[name]} == want[name], name


@pytest.mark.parametrize("latency", [1, 3])
@pytest.mark.parametrize("quantizer", [None, Quantizer()])
def test_with_latency_d_the_controller_acts_on_the_measurement_of_step_k_minus_d(
    latency, quantizer
):
    n = 300
    _, error, states = run_reference(n, quantizer=quantizer, alpha="paper_large", latency=latency)
    result = simulate(n_steps=n, quantizer=quantizer, alpha="paper_large", latency=latency)
    # the same trajectory as the python-control loop with its own delay line
    np.testing.assert_allclose(result.error[0], error, atol=1e-8)
    np.testing.assert_allclose(result.pose[0], states[:, :4], atol=1e-8)
    # the reference's oldest measurement at step k is its image of step k - d ...
    measured = XBAR - error
    np.testing.assert_allclose(states[latency:, 4:7], measured[:-latency], atol=1e-9)
    # ... and so is the simulator's controller input; before any frame, none and no motion
    np.testing.assert_allclose(result.controller_input[0, latency:], measured[:-latency], atol=1e-8)
    np.testing.assert_array_equal(
        result.controller_input[0, latency:], result.measured[0, :-latency]
    )
    assert np.isnan(result.controller_input[0, :latency]).all()
    assert np.all(result.applied[0, :latency] == 0)
    # and the delay changes the run: it is not the loop without latency
    assert (
        np.abs(
            result.error[0] - simulate(n_steps=n, quantizer=quantizer, alpha="paper_large").error[0]
        ).max()
        > 0.1
    )


def test_a_lost_frame_holds_the_last_measurement_or_the_last_command():
    n, p = 400, 0.3
    seeds = [np.random.SeedSequence(5, spawn_key=(i,)) for i in range(2)]
    start = np.tile([15.0, 10.0, 130.0], (2, 1))
    lost = dropped_frames(seeds, n + 1, p)
    assert 0.2 < lost.mean() < 0.4
    for hold in ("measurement", "command"):
        r = simulate(
            n_steps=n,
            target_start=start,
            quantizer=Quantizer(),
            dropout=p,
            seeds=seeds,
            hold=hold,
            latency=1,
        )
        np.testing.assert_array_equal(r.outcomes.dropped_frames, lost[:, :n].sum(axis=1))
        for i in range(2):
            for k in range(2, n):
                if lost[i, k - 1]:  # the frame due at step k (latency 1) never came
                    np.testing.assert_array_equal(
                        r.controller_input[i, k], r.controller_input[i, k - 1]
                    )
                    if hold == "command":
                        np.testing.assert_array_equal(r.applied[i, k], r.applied[i, k - 1])
                else:
                    np.testing.assert_array_equal(r.controller_input[i, k], r.measured[i, k - 1])
    # dropout depends on each trial's seed alone, and a larger dropout loses a superset
    np.testing.assert_array_equal(dropped_frames(seeds[1:], n + 1, p)[0], lost[1])
    assert np.all(dropped_frames(seeds, n + 1, 0.5) >= lost)
    with pytest.raises(ValueError, match="seeds"):
        simulate(n_steps=10, dropout=0.1)


def test_every_frame_lost_leaves_the_robot_standing():
    r = simulate(n_steps=50, dropout=1.0, seeds=[np.random.SeedSequence(1)])
    assert np.all(r.applied[0, :-1] == 0) and np.all(r.pose[0] == 0)


@pytest.mark.parametrize("quantizer", [None, Quantizer()])
def test_the_deadband_applies_small_commands_as_zero(quantizer):
    deadband = (2.5, 0.05)
    n = 600
    _, error, states = run_reference(n, quantizer=quantizer, deadband=deadband, latency=1)
    r = simulate(n_steps=n, quantizer=quantizer, deadband=deadband, latency=1)
    np.testing.assert_allclose(r.error[0], error, atol=1e-8)
    np.testing.assert_allclose(r.pose[0], states[:, :4], atol=1e-8)
    v, w, wt = r.applied[0, :-1].T
    wheels = np.abs(np.column_stack([v - 15 * w, v + 15 * w]))
    assert np.all((wheels < 1e-9) | (wheels >= deadband[0] - 1e-9))
    assert np.all((np.abs(wt) == 0) | (np.abs(wt) >= deadband[1]))
    assert (wheels < 1e-9).any()  # the deadband did act


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(latency=-1), "latency"),
        (dict(latency=1.5), "latency"),
        (dict(latency=True), "latency"),
        (dict(dropout=1.5), "dropout"),
        (dict(hold="nothing"), "hold"),
        (dict(deadband=(-1.0, 0.0)), "deadband"),
        (dict(deadband=1.0), "deadband"),
    ],
)
def test_bad_robot_arguments_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        simulate(n_steps=10, **kwargs)


# --- the study's [robot] table and the sweep's axes ---------------------------------

ROBOT_STUDY = """
name = "robot"
seed = 3
[simulation]
duration = 5.0
[robot]
latency = [0, 4]
dropout = 0.2
hold = "command"
deadband = [0.5, 0.01]
[sweep]
trials = 6
[sweep.axes]
latency = [0, 2, [1, 3]]
dropout = [0.0, 0.3]
deadband = [[0.0, 0.0], [3.0, 0.05]]
"""


def test_the_robot_table_is_read_with_units_and_defaults():
    from robustvt.study.schema import load_study

    robot = load_study(ROBOT_STUDY).robot
    assert robot.latency_range == (0, 4) and robot.latency_max == 4
    assert (robot.dropout, robot.hold, robot.deadband) == (0.2, "command", (0.5, 0.01))
    default = load_study("name = 'x'\n").robot
    assert (default.latency_max, default.dropout, default.deadband) == (0, 0.0, (0.0, 0.0))


@pytest.mark.parametrize(
    "line, field",
    [
        ("[robot]\nlatency = -1", "robot.latency"),
        ("[robot]\nlatency = 1.5", "robot.latency"),
        ("[robot]\nlatency = [3, 1]", "robot.latency"),
        ("[robot]\ndropout = 1.5", "robot.dropout"),
        ("[robot]\nhold = 'nothing'", "robot.hold"),
        ("[robot]\ndeadband = [-1.0, 0.0]", "robot.deadband"),
        ("[sweep.axes]\nlatency = [1.5]", "latency"),
        ("[sweep.axes]\nlatency = [[2, 1]]", "latency"),
        ("[sweep.axes]\ndropout = [2.0]", "dropout"),
        ("[sweep.axes]\ndeadband = [1.0]", "deadband"),
    ],
)
def test_bad_robot_settings_name_the_field(line, field):
    from robustvt.errors import StudyError
    from robustvt.study.schema import load_study

    with pytest.raises(StudyError, match=field):
        load_study(f"name = 'x'\n{line}\n")


def test_sweep_cells_carry_the_robot_and_share_their_worlds():
    from robustvt.study.schema import load_study
    from robustvt.validation.montecarlo import cells, run_chunk

    study = load_study(ROBOT_STUDY)
    tables = {}
    for cell in cells(study):
        tables[cell.index] = (
            cell.values,
            run_chunk(study.text, cell, 0, 6, study.seed).to_pandas(),
        )
    drawn = ["fx", "W", "tilt_bias", "x_i0", "y_i0", "d_x0", "phi0", "theta0"]
    first = tables[0][1]
    for values, t in tables.values():
        # the worlds are the same in every cell (paired), the robot is the cell's
        np.testing.assert_array_equal(t[drawn].to_numpy(), first[drawn].to_numpy())
        lat = values["latency"]
        lo, hi = (lat, lat) if isinstance(lat, int) else lat
        assert t["latency"].between(lo, hi).all()
        assert (t["dropout"] == values["dropout"]).all()
        assert (t["deadband_wheel"] == values["deadband"][0]).all()
        assert (t["deadband_tilt"] == values["deadband"][1]).all()
        assert (t["dropped_frames"] > 0).all() == (values["dropout"] > 0)
    # a range draws per trial from the trial's seed: both ends occur, and again the same
    ranged = [t for v, t in tables.values() if v["latency"] == [1, 3]]
    assert set(ranged[0]["latency"]) > {1} and len(set(ranged[0]["latency"])) > 1
    for t in ranged[1:]:
        np.testing.assert_array_equal(t["latency"], ranged[0]["latency"])
    # a lost frame on one robot is lost on every robot of the same trial
    lossy = [t for v, t in tables.values() if v["dropout"] > 0 and v["latency"] == 0]
    np.testing.assert_array_equal(lossy[0]["dropped_frames"], lossy[-1]["dropped_frames"])


# --- latency in the analysis, the design and the export --------------------------------

EXACT = """
name = "exact"
[gains]
alpha = "paper_large"
[analysis]
samples = 4000
starts = 4
[design]
samples = 4000
"""


@pytest.mark.parametrize("quantized", [False, True])
def test_the_latency_bound_holds_along_simulated_trajectories(quantized):
    """|X(t - tau) - X(t)| <= tau R per channel, R the analysis's rate bound, on every step."""
    from robustvt.analysis.latency import delay_bound
    from robustvt.study.schema import load_study
    from robustvt.validation.montecarlo import _draw_trials, simulate_worlds

    for latency in (1, 3):
        study = load_study(
            "paper_static",
            robot={"latency": latency},
            gains={"alpha": "paper_large"},
            simulation={"duration": 15.0},
        )
        r = delay_bound(study, samples=5000)
        samples, speed, turn = _draw_trials(study, 0, 0, 24, study.seed)
        result = simulate_worlds(study, samples, speed, turn, quantized=quantized, record=True)
        assert not result.outcomes.lost.any()  # the trajectories stay in view (assumption 1)
        X = study.xbar - result.error  # the true image
        shift = np.nanmax(np.abs(X[:, :-latency] - X[:, latency:]), axis=(0, 1))
        assert np.all(shift <= r), (shift, r)
        assert np.all(shift >= 0.25 * r)  # and the bound is not vacuous


def test_latency_makes_C_N_positive_and_the_ultimate_bound_grow():
    from robustvt.analysis.constants import analyse
    from robustvt.study.schema import load_study

    found = {}
    for latency in (0, 1, 2, 3):
        constants, _ = analyse(load_study(EXACT, robot={"latency": latency}))
        found[latency] = constants
    assert found[0].C_N == 0 and found[0].latency is None
    alpha = np.array(found[0].gains)
    for latency in (1, 2, 3):
        c = found[latency]
        r = np.array(c.latency["delay_bound"])
        # an exact model: c = (I - E) K dX with E small (B^ at the delayed X), so C_N is
        # about |K r|, the box's vertex (the hand formula), and the box is tau R
        np.testing.assert_allclose(c.C_N, np.linalg.norm(alpha * r), rtol=0.1)
        np.testing.assert_allclose(r, latency * 0.051 * np.array(c.latency["rate_found"]))
        assert "delay.abs[0]" in c.coordinates and c.to_dict()["latency"]["steps"] == latency
    bounds = [found[k].verdict.ultimate_bound for k in (1, 2, 3)]
    assert 0 < bounds[0] < bounds[1] < bounds[2]


def test_prove_with_latency_proves_the_box_and_the_constants_over_it():
    from robustvt.analysis.constants import analyse
    from robustvt.study.schema import load_study

    study = load_study(EXACT, robot={"latency": 1})
    # the gap mode: every supremum bounded (decision mode bounds only what a verdict needs)
    c, _ = analyse(study, samples=2000, prove=True, evaluations=20_000, gap=0.02)
    info = c.latency
    assert info["box"] == "proved" and info["proof"]["proved"]
    rate = np.array(info["rate"])
    # the box is tau R0 (R0 the proved trial rate, above the rate found), for the values
    # found and the proofs alike: the hand formula C_N ~ |alpha r| holds with that r
    np.testing.assert_allclose(info["delay_bound"], 0.051 * rate)
    assert np.all(rate > np.array(info["rate_found"]))
    assert np.all(np.array(info["proof"]["rate_upper"]) < rate)
    r = np.array(info["delay_bound"])
    np.testing.assert_allclose(c.C_N, np.linalg.norm(np.array(c.gains) * r), rtol=0.1)
    assert c.C_N_upper >= c.C_N > 0 and c.C_M_upper >= c.C_M
    assert c.verdict.proof_run and c.verdict.delay_box == "proved"
    assert "delay box is proved" in verdict_statement(c.verdict)
    said = latency_statement(info)
    assert "box is proved" in said and "not proved" not in said


def test_a_box_that_is_not_proved_proves_nothing():
    """A saturating quantizer is outside the rate's enclosure: the box stays found."""
    from robustvt.analysis.constants import analyse
    from robustvt.study.schema import load_study

    study = load_study(EXACT, robot={"latency": 1}, quantizer={"wheel_max": 40.0})
    c, _ = analyse(study, samples=1000, prove=True, evaluations=500)
    assert c.latency["box"] == "found" and not c.latency["proof"]["proved"]
    assert "saturated" in c.latency["proof"]["reason"]
    assert c.proof is None and c.C_M_upper is None and not c.verdict.proof_run
    assert c.verdict.status != "proved" and "found, not proved" in verdict_statement(c.verdict)
    assert "found, not proved" in latency_statement(c.latency)
    # without a proof asked, the box is the rate found, and says so
    plain, _ = analyse(study, samples=1000)
    assert plain.latency["box"] == "found" and plain.latency["rate"] == plain.latency["rate_found"]
    assert "lower bound of the supremum" in latency_statement(plain.latency)


def test_the_rate_is_proved_self_consistent_and_bounds_what_sampling_finds():
    """R1 < R0 over the box tau R0, and R1 above every rate sampled over that box."""
    from robustvt.analysis.bounds import Problem
    from robustvt.analysis.deficit import image_rate
    from robustvt.analysis.latency import prove_rate
    from robustvt.errors import InputError
    from robustvt.model.quantization import command_error
    from robustvt.study.schema import load_study
    from robustvt.study.space import Space

    study = load_study(EXACT, robot={"latency": 2})
    proof = prove_rate(study)
    trial, upper = np.array(proof["rate_trial"]), np.array(proof["rate_upper"])
    assert proof["proved"] and np.all(upper < trial)
    derived = proof["study"]
    assert derived._delay_box == "proved" and derived.robot.latency == 0
    tau = 2 * study.nominal.T
    lo, hi = derived.uncertainty.intervals()["delay"]["abs"]
    np.testing.assert_allclose(hi, tau * trial)
    np.testing.assert_allclose(lo, -tau * trial)
    # brute force over the same box: the controller at X + dX, the applied command's share
    space = Space(derived)
    drawn = space.draw(20_000, np.random.SeedSequence(3))
    rate, B = image_rate(drawn, study.gains.values(), space.nominal, space.xbar, with_B=True)
    sampled = np.max(np.abs(rate) + np.abs(B) @ command_error(study), axis=0)
    assert np.all(sampled <= upper)
    assert np.all(sampled >= 0.8 * upper)  # and the bound is not loose
    # the proved box opens the bounds of the constants; a found box does not
    Problem(space, study.gains.values(), "ratio")
    found = prove_rate(study, margin=-0.5, rounds=1)  # a trial under the rate found
    assert not found["proved"] and found["study"]._delay_box == "found"
    assert np.any(np.array(found["rounds"][0]["rate_lower"]) >= found["rate_trial"])
    with pytest.raises(InputError, match="found"):
        Problem(Space(found["study"]), study.gains.values(), "ratio")
    # a budget too small to decide: no point reaches the trial, nor is the bound below it
    undecided = prove_rate(study, evaluations=40, rounds=1)["rounds"][0]
    assert not undecided["proved"]
    assert np.all(np.array(undecided["rate_lower"]) < undecided["rate_trial"])


def test_the_rate_proof_gives_its_first_round_all_of_its_time(monkeypatch):
    """A round's searches stop once decided; a round cut by time says nothing of its
    trial rate. A share kept for rounds to come starved the first round at every limit
    (latency's designed gains: not proved at 20 s, proved in 5.8 s given all of it)."""
    from types import SimpleNamespace

    from robustvt.analysis import bounds
    from robustvt.analysis.latency import prove_rate
    from robustvt.study.schema import load_study

    asked = []

    def undecided(problem, *, time_limit, **_):  # at once, no bound below the trial
        asked.append(time_limit)
        return SimpleNamespace(boxes=1, upper=np.inf, lower=-np.inf)

    monkeypatch.setattr(bounds, "bound_supremum", undecided)
    proof = prove_rate(load_study(EXACT, robot={"latency": 1}), time_limit=12.0, rounds=3)
    assert not proof["proved"] and len(proof["rounds"]) == 3
    # the first of the first round's 12 suprema: 1/12 of the limit (it was 1/36)
    assert asked[0] == pytest.approx(12.0 / 12, rel=0.05)


def test_the_rate_proof_bounds_each_sign_where_one_side_dominates():
    """A region on one side of Xbar: x falls and y rises; a trial between the sides fails."""
    from robustvt.analysis.deficit import image_rate
    from robustvt.analysis.latency import prove_rate
    from robustvt.model.quantization import command_error
    from robustvt.study.schema import load_study
    from robustvt.study.space import Space

    one_sided = EXACT + "[region]\nx_i = [4.0, 20.0]\ny_i = [-16.0, -4.0]\nd_x = [37.0, 45.0]\n"
    study = load_study(one_sided, robot={"latency": 2})
    proof = prove_rate(study)
    assert proof["proved"]
    space = Space(proof["study"])
    drawn = space.draw(20_000, np.random.SeedSequence(4))
    rate, B = image_rate(drawn, study.gains.values(), space.nominal, space.xbar, with_B=True)
    share = np.abs(B) @ command_error(study)
    plus, minus = np.max(rate + share, axis=0), np.max(-rate + share, axis=0)
    assert np.all(np.maximum(plus, minus) <= np.array(proof["rate_upper"]))
    # a trial rate above x's rising side and y's falling side, below the other sides
    # (sampled here): the proof must find each beaten, by a fall in x and a rise in y
    one_round = prove_rate(study, rate_found=[18.0, 15.0, 4.0], rounds=1)["rounds"][0]
    trial = np.array(one_round["rate_trial"])
    assert plus[0] < trial[0] < minus[0] and minus[1] < trial[1] < plus[1]
    assert not one_round["proved"]
    assert np.all(np.array(one_round["rate_lower"])[:2] >= trial[:2])


def test_the_proved_delay_box_holds_along_simulated_trajectories():
    """|X(t - tau) - X(t)| <= tau R0, R0 the proved trial rate, on every step of every trial."""
    from robustvt.analysis.latency import prove_rate
    from robustvt.study.schema import load_study
    from robustvt.validation.montecarlo import _draw_trials, simulate_worlds

    latency = 2
    study = load_study(
        "latency", robot={"latency": latency}, gains={"alpha": "paper_large"},
        simulation={"duration": 15.0},
    )  # fmt: skip
    proof = prove_rate(study)
    assert proof["proved"]
    r = latency * study.nominal.T * np.array(proof["rate_trial"])
    samples, speed, turn = _draw_trials(study, 0, 0, 24, study.seed)
    result = simulate_worlds(study, samples, speed, turn, quantized=True, record=True)
    assert not result.outcomes.lost.any()  # the trajectories stay in view
    X = study.xbar - result.error
    shift = np.nanmax(np.abs(X[:, :-latency] - X[:, latency:]), axis=(0, 1))
    assert np.all(shift <= r), (shift, r)


def test_gains_are_sized_for_the_latency():
    from robustvt.design.synthesis import design
    from robustvt.study.schema import load_study

    plain = design(load_study(EXACT)).design
    late = design(load_study(EXACT, robot={"latency": 2})).design
    # C_M grows with the delay (B^ at the delayed image), so Theorem 1 with margin eta
    # needs larger gains; the check's C_N is that of the delay box
    assert min(late.gains) > min(plain.gains)
    assert plain.check.C_N == 0 and late.check.C_N > 0
    info = late.details.latency
    assert info["steps"] == 2 and info["rounds"] == 2 and len(info["sized_at"]) == 3
    assert "latency" in late.to_dict() and "latency" not in plain.to_dict()


def test_gains_out_writes_a_ros2_parameter_file(tmp_path):
    import subprocess

    import yaml

    study = tmp_path / "exact.toml"
    study.write_text(EXACT + "\n[quantizer]\nwheel_max = 40.0\n")
    out = tmp_path / "out"
    run = subprocess.run(
        [sys.executable, "-m", "robustvt", "gains", str(study), "--out", str(out),
         "--node", "tracker", "--no-pareto"],
        capture_output=True, text=True,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    gains = json.loads((out / "gains.json").read_text())["gains"]
    params = yaml.safe_load((out / "gains.yaml").read_text())
    assert list(params) == ["tracker"]
    p = params["tracker"]["ros__parameters"]
    assert [p["alpha_x"], p["alpha_y"], p["alpha_d"]] == gains
    assert p["quantizer"] == {  # SI units (issue 25): cm/s written as m/s
        "wheel_step": 0.01, "tilt_step": 0.028, "mode": "truncate", "law": True, "wheel_max": 0.4,
    }  # fmt: skip
    assert not list(out.glob(".*.tmp"))  # written whole
    bad = subprocess.run(
        [sys.executable, "-m", "robustvt", "gains", str(study), "--out", str(tmp_path / "b"),
         "--node", "no spaces"],
        capture_output=True, text=True,
    )  # fmt: skip
    assert bad.returncode == 2 and "--node" in bad.stderr and "Traceback" not in bad.stderr
    assert not (tmp_path / "b").exists()


def test_the_reach_in_latency_is_the_last_latency_of_an_unbroken_run_from_zero():
    from types import SimpleNamespace

    from robustvt.output.text.latency import reach_lines
    from robustvt.validation.reach import latency_reach

    def cell(gains, latency, certified, successes, trials=10):
        prediction = SimpleNamespace(certified=certified)
        values = {"gains": gains, "latency": latency}
        return SimpleNamespace(
            values=values, prediction=prediction, successes=successes, trials=trials
        )

    a, b = [0.3, 0.7, 0.2], [0.1, 0.1, 0.1]
    cells = [
        cell(a, 2, False, 10), cell(a, 0, True, 10), cell(a, 1, True, 9), cell(a, 3, True, 10),
        cell(b, 0, False, 10), cell(b, [1, 2], True, 10),
    ]  # fmt: skip
    reach = latency_reach(SimpleNamespace(cells=cells))
    # certified at 3 does not count: 2 is not certified; one failure at 1 breaks from 1 on
    assert reach[json.dumps(a)] == {
        "proved": None, "certified": 1, "not_broken": 0, "latencies": [0, 1, 2, 3],
    }  # fmt: skip
    assert reach[json.dumps(b)]["certified"] is None
    assert reach[json.dumps(b)]["not_broken"] == 2  # a range counts by its largest latency
    lines = reach_lines(SimpleNamespace(cells=cells), label=lambda g: f"gains {g[0]}")
    assert lines[0].startswith("- gains 0.3: proved: no proof ran")
    assert "certified up to latency 1" in lines[0] and "not broken up to latency 0" in lines[0]
    assert "certified up to none of the latencies swept" in lines[1]
    assert reach_lines(SimpleNamespace(cells=[])) == []
    # with proofs: proved up to the last latency of an unbroken run of proved cells
    for row, proved in zip(cells, [False, True, True, True, True, True], strict=True):
        row.prediction.proved = proved
    reach = latency_reach(SimpleNamespace(cells=cells))
    assert reach[json.dumps(a)]["proved"] == 1 and reach[json.dumps(b)]["proved"] == 2
    lines = reach_lines(SimpleNamespace(cells=cells), label=lambda g: f"gains {g[0]}")
    assert lines[0].startswith("- gains 0.3: proved up to latency 1 (sound bounds over a delay")


def test_a_sweep_with_proofs_proves_its_latency_cells_too():
    from robustvt.study.schema import load_study
    from robustvt.validation.montecarlo import _prediction

    study = load_study(
        EXACT,
        sweep={"prove_boxes": 4000, "analysis_samples": 1000, "axes": {"latency": [0, 1]}},
    )
    cache = {}
    for latency in (0, 1):
        prediction = _prediction(study, {"latency": latency}, cache)
        assert prediction.proved is not None  # a proof ran, at latency 1 too
    (plain,) = [c for c in cache.values() if c.latency is None]
    (late,) = [c for c in cache.values() if c.latency is not None]
    assert plain.proof is not None and late.proof is not None
    assert late.latency["box"] == "proved" and late.verdict.delay_box == "proved"


def test_the_cli_says_when_the_latency_leaves_nothing_proved(tmp_path):
    """cm --prove with a box that is not proved: no proof, said in words, exit 0; the
    proof-driven design refuses latency by name."""
    import subprocess

    path = tmp_path / "sat.toml"
    path.write_text(
        EXACT.replace("samples = 4000\nstarts = 4", "samples = 500\nstarts = 1\nprove_boxes = 200")
        + "[robot]\nlatency = 1\n[quantizer]\nwheel_max = 40.0\n"
    )

    def run(*args):
        return subprocess.run(
            [sys.executable, "-m", "robustvt", *args], capture_output=True, text=True
        )

    cm = run("cm", str(path), "--prove")
    assert cm.returncode == 0, cm.stderr
    assert "proof: none (the latency's delay box is not proved" in cm.stdout
    assert "the box is found, not proved" in cm.stdout
    gains = run("gains", str(path), "--prove")
    assert gains.returncode == 2 and "Traceback" not in gains.stderr
    assert gains.stderr.strip().startswith("robustvt: error: robot.latency: the proof-driven")
