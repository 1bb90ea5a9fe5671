"""The worst case found, simulated: its world starts where the analysis found it."""

import numpy as np

from robustvt.analysis.constants import analyse
from robustvt.pipeline import simulate_worst_case
from robustvt.study.schema import load_study


def test_the_simulated_worst_case_starts_at_its_image_state():
    study = load_study("paper_static", analysis={"samples": 3000, "starts": 1})
    cm, _ = analyse(study)
    worst = cm.worst_case
    runs = simulate_worst_case(study, worst, {"a": [0.1, 0.2, 0.1], "b": [0.2, 0.4, 0.2]})
    for result in runs.values():
        # the plant's true image at t = 0 is the worst case's state X (ideal width)
        assert np.allclose(result.error[0, 0], study.xbar - np.array(worst["state"]["X"]))
        assert np.allclose(result.pose[0, 0], worst["simulation"]["pose0"])
    a, b = runs["a"], runs["b"]
    assert not np.allclose(a.error[0, 10], b.error[0, 10])  # the gains make a difference


def test_the_simulated_worst_case_runs_on_the_studys_robot():
    study = load_study("paper_static", analysis={"samples": 3000, "starts": 1})
    cm, _ = analyse(study)
    late = load_study("paper_static", robot={"latency": 2, "deadband": [2.5, 0.0]})
    (run,) = simulate_worst_case(late, cm.worst_case, {"a": [0.2, 0.4, 0.2]}).values()
    (now,) = simulate_worst_case(study, cm.worst_case, {"a": [0.2, 0.4, 0.2]}).values()
    # two frames late: no input before step 2, then the measurement of step k - 2
    assert np.all(np.isnan(run.controller_input[0, :2]))
    np.testing.assert_array_equal(run.controller_input[0, 2:], run.measured[0, :-2])
    assert np.array_equal(now.controller_input[0], now.measured[0])
    # the deadband: no applied wheel speed under 2.5 cm/s in magnitude (the robot turns
    # at (v_r - v_l) / D with its true wheel base), where without it the quantizer's
    # levels of 1 and 2 cm/s are applied
    D = cm.worst_case["parameters"].get("D", late.nominal.D)

    def wheels(result):
        v, w = result.applied[0, :-1, 0], result.applied[0, :-1, 1]
        return np.abs(np.stack([v - 0.5 * w * D, v + 0.5 * w * D]))

    def under_the_deadband(result):
        return np.any((wheels(result) > 1e-9) & (wheels(result) < 2.5 - 1e-9))

    assert under_the_deadband(now) and not under_the_deadband(run)
