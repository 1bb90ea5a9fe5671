"""Typed results: what each says follows from its numbers, and its dict is the JSON."""

import dataclasses

import pytest

from robustvt.output.text.constants import verdict_statement
from robustvt.output.text.records import cell_json, latency_json, verdict_json
from robustvt.output.text.sweep import agreement, cell_warnings, prediction_basis
from robustvt.results import Bound, CellSummary, Prediction, SlowConvergence, Verdict


class Found:
    """The two fields of Constants that Prediction.of reads."""

    def __init__(self, verdict, proved):
        self.verdict, self.proved = verdict, proved
        self.C_M, self.C_N, self.margin = verdict.C_M, verdict.C_N, verdict.margin


def test_a_verdict_is_proved_only_below_alpha_min_by_a_sound_bound():
    v = Verdict(alpha_min=0.2, C_M=0.1, C_N=1.0, C_M_upper=0.15, C_N_upper=2.0,
                invariant_radius=100.0, proof_run=True)  # fmt: skip
    assert v.status == "proved"
    # by hand: the ultimate bounds C_N / (alpha_min - C_M) of the found and the proved values
    assert v.ultimate_bound == pytest.approx(1.0 / 0.1)
    assert v.ultimate_bound_proved == pytest.approx(2.0 / 0.05)
    assert dataclasses.replace(v, C_M_upper=0.2).status == "undecided"  # = alpha_min: no proof
    assert dataclasses.replace(v, invariant_radius=39.0).ultimate_bound_proved is None
    assert dataclasses.replace(v, C_M=0.2).status == "refuted"
    d = v.to_dict()
    assert d["status"] == v.status and d["holds"] is True and "statement" not in d
    # the words are the text layer's, at the statement's old place in the JSON
    worded = verdict_json(v)
    assert worded["statement"] == verdict_statement(v)
    assert list(worded).index("statement") == list(worded).index("proof_run") + 1


def test_a_prediction_is_proved_only_when_its_bound_is_proved_inside_the_region():
    proved = Verdict(0.2, 0.1, 1.0, C_M_upper=0.15, C_N_upper=2.0, invariant_radius=100.0)
    p = Prediction.of(Found(proved, True))
    assert p.proved and p.claim == "proved" and p.bound == pytest.approx(40.0)
    assert p.to_dict()["ultimate_bound_proved"] == pytest.approx(40.0)
    assert "a proof" in prediction_basis(p) and "basis" not in p.to_dict()
    outside = dataclasses.replace(proved, invariant_radius=30.0)  # proved bound 40 px > 30 px
    q = Prediction.of(Found(outside, True))
    assert q.proved is False and q.claim == "certified" and q.bound == pytest.approx(10.0)
    assert Prediction.of(Found(proved, True), applies=False).claim == "none"
    # no proof ran: the JSON is the prediction's, without the proof's keys
    r = Prediction.of(Found(proved, False))
    assert r.proved is None and "proved" not in r.to_dict() and r.claim == "certified"


def cell(prediction, trials, successes):
    return CellSummary(
        cell=0, values={}, trials=trials, successes=successes, success_rate=successes / trials,
        ci_low=0.0, ci_high=1.0, converged_rate=1.0, lost=0, band_median=1.0, band_q90=1.0,
        band_q99=1.0, band_max=1.0, t_converge_median=1.0, allowed_band=1.5,
        prediction=prediction, failure_kinds={},
    )  # fmt: skip


def test_a_cell_says_whether_its_trials_meet_its_claim():
    verdict = Verdict(0.2, 0.1, 0.0, C_M_upper=0.15, C_N_upper=0.0, invariant_radius=10.0)
    proved, predicted = Prediction.of(Found(verdict, True)), Prediction.of(Found(verdict, False))
    assert agreement(cell(proved, 10, 10)) == "agrees: every trial meets the proof"
    assert agreement(cell(proved, 10, 7)) == "finding: 3 of 10 trials miss the proved bound"
    assert agreement(cell(predicted, 10, 7)) == (
        "finding: 3 of 10 trials miss the certified prediction"
    )
    refuted = Prediction.of(Found(dataclasses.replace(verdict, C_M=0.3), False))
    assert agreement(cell(refuted, 10, 7)) == "no claim (not certified)"
    assert cell(proved, 10, 7).to_dict()["prediction"]["proved"] is True


def test_a_bound_proves_only_as_a_finite_upper_bound():
    assert Bound(0.3, "upper", "branch and bound").proves
    assert not Bound(None, "upper", "branch and bound").proves
    assert not Bound(0.3, "lower", "search").proves


def test_the_words_keep_their_places_in_the_json():
    """The text layer puts each sentence where the results once wrote it (the files stay
    byte for byte): a cell's agreement after its prediction, a basis after its source or
    status, its warnings last; a delay box's statement after its box."""
    verdict = Verdict(0.2, 0.1, 0.0, C_M_upper=0.15, C_N_upper=0.0, invariant_radius=10.0)
    allowance = {"band": 1.5, "source": "proved", "bound": 0.0, "region_radius": 10.0}
    row = dataclasses.replace(
        cell(Prediction.of(Found(verdict, True)), 10, 7),
        allowance=allowance | {"vacuous": False},
        slow=SlowConvergence(float("inf"), 0.8, 60.0),
    )
    data = cell_json(row)
    keys = list(data)
    assert keys[keys.index("prediction") + 1] == "agreement" and keys[-1] == "warnings"
    assert data["agreement"] == agreement(row) and data["warnings"] == cell_warnings(row)
    assert "after the end of the run" in data["warnings"][0]
    assert list(data["allowance"])[:3] == ["band", "source", "basis"]
    assert data["allowance"]["basis"] == "the proved ultimate bound plus the quantization band"
    assert list(data["prediction"])[:4] == ["applies", "certified", "status", "basis"]
    assert "a proof" in data["prediction"]["basis"]
    assert row.to_dict().keys() == data.keys() - {"agreement", "warnings"}
    box = {"steps": 1, "tau": 0.05, "rate": [10.0], "delay_bound": [0.5], "box": "found"}
    worded = latency_json(box | {"proof_asked": False})
    assert list(worded) == [
        "steps",
        "tau",
        "rate",
        "delay_bound",
        "box",
        "statement",
        "proof_asked",
    ]
    assert worded["statement"].startswith("latency 1 periods (tau = 0.05 s)")
    assert "lower bound of the supremum" in worded["statement"]
