"""The robot as it is: camera latency, lost frames and deadband in the simulated loop."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from robustvt.parameters import XBAR, Quantizer
from robustvt.reference import run_reference
from robustvt.simulation import dropped_frames, simulate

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
    from robustvt.studies import load_study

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
    from robustvt.studies import load_study

    with pytest.raises(StudyError, match=field):
        load_study(f"name = 'x'\n{line}\n")


def test_sweep_cells_carry_the_robot_and_share_their_worlds():
    from robustvt.montecarlo import cells, run_chunk
    from robustvt.studies import load_study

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
