"""The worst case found, simulated: its world starts where the analysis found it."""

import numpy as np

from robustvt.report import simulate_worst_case
from robustvt.robustness import analyse
from robustvt.studies import load_study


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
