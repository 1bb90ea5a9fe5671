import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from robustvt.cli import main
from robustvt.model.parameters import XBAR
from robustvt.model.simulation import TrueParameters, simulate
from robustvt.output.text.falsify import finding_lines
from robustvt.pipeline import write_counterexample
from robustvt.results import Prediction
from robustvt.study.schema import load_study
from robustvt.study.space import Space
from robustvt.validation.falsify import (
    _boundary,
    _on_grid,
    bracket,
    counterexample_text,
    falsify,
    random_search,
    replay,
)
from robustvt.validation.montecarlo import failure_kind, trial_success

STATIC = "studies/paper_static.toml"


@pytest.fixture(scope="module")
def scale4():
    return load_study(STATIC, uncertainty={"scale": 4.0}, sweep={"analysis_samples": 2000})


@pytest.fixture(scope="module")
def found(scale4):
    result = falsify(scale4, budget=300)
    assert result.found, "paper_static at scale 4 breaks within 300 simulations"
    return result


def test_counterexample_replays_through_the_sweep_with_zero_successes(scale4, found, tmp_path):
    result = write_counterexample(scale4, found, tmp_path)
    path = result.counterexample
    assert path == str(tmp_path / "counterexample.toml")
    assert (tmp_path / "counterexample.png").stat().st_size > 0
    out = tmp_path / "sweep"
    assert main(["sweep", path, "--trials", "1", "--out", str(out), "--json"]) == 0
    row = json.loads((out / "summary.json").read_text())["cells"][0]
    assert (row["trials"], row["successes"]) == (1, 0)
    trial = pd.read_parquet(out / "trials.parquet").iloc[0]
    # the very world searched: true values from the errors by hand, the outcome bit for bit
    errors = found.world["errors"]
    assert trial["fx"] == 294.0 + 294.0 * errors["fx.rel"][0]
    assert trial["dy"] == 5.0 + errors["dy.abs"][0]
    assert [trial["x_i0"], trial["y_i0"], trial["d_x0"]] == found.world["X"]
    assert [trial["band_x"], trial["band_y"], trial["band_d"]] == found.outcome["band"]
    kind = failure_kind(
        [trial["lost"]],
        [trial["converged"]],
        [[trial["band_x"], trial["band_y"], trial["band_d"]]],
        [trial["singular_stops"]],
        row["allowed_band"],
        0.0,
    )[0]
    assert kind == found.failure
    _, replayed = replay(path)
    assert replayed == found.failure


def test_a_seed_gives_the_same_search(scale4, found):
    again = falsify(scale4, budget=300)
    assert again.simulations == found.simulations
    assert again.world == found.world and again.failure == found.failure


def test_random_search_is_the_sweeps_trials(scale4, tmp_path):
    result = random_search(scale4, budget=200)
    assert result.found
    out = tmp_path / "sweep"
    text = scale4.text.replace("[uncertainty]", "[uncertainty]\nscale = 4.0", 1)
    (tmp_path / "s.toml").write_text(text + "\n[sweep]\nanalysis_samples = 2000\n")
    assert main(["sweep", str(tmp_path / "s.toml"), "--trials", "200", "--out", str(out)]) == 0
    trials = pd.read_parquet(out / "trials.parquet").sort_values("trial")
    allowed = json.loads((out / "summary.json").read_text())["cells"][0]["allowed_band"]
    ok = trial_success(
        trials["lost"].to_numpy(),
        trials["converged"].to_numpy(),
        trials[["band_x", "band_y", "band_d"]].to_numpy(),
        allowed,
    )
    assert result.simulations == int(np.argmin(ok)) + 1  # the first failing trial, 1-based


def test_zero_width_and_asymmetric_boxes_decode_by_hand():
    text = """
[uncertainty]
fx = { rel = [0.05, 0.05] }
W = { rel = [0.0, 0.1] }
velocity = { abs = [[1.0, 1.0], [-2.0, -2.0], [0.0, 3.0]] }
[region]
x_i = [3.0, 3.0]
y_i = [-4.0, -4.0]
d_x = [30.0, 30.0]
phi = [0.1, 0.1]
theta = [0.2, 0.2]
"""
    space = Space(load_study(text))
    # fx fixed: no coordinate; W and the velocity are moving; the region is fixed
    assert "fx.rel" not in space.names and "W.rel" in space.names
    u = np.zeros((2, space.dim))
    u[1] = 1.0
    s = space.decode(u)
    assert np.all(s.fx == 294.0 + 294.0 * 0.05)
    assert s.W.tolist() == [12.0, 12.0 + 12.0 * 0.1]
    assert s.velocity_abs.tolist() == [[1.0, -2.0, 0.0], [1.0, -2.0, 3.0]]
    assert s.X.tolist() == [[3.0, -4.0, 30.0]] * 2
    assert s.phi.tolist() == [0.1, 0.1] and s.theta.tolist() == [0.2, 0.2]


def test_symmetric_boxes_decode_as_half_widths():
    study = load_study(STATIC)
    space = Space(study)
    u = np.random.default_rng(3).random((5, space.dim))
    j = space.names.index("fx.rel")
    assert np.array_equal(space.decode(u).fx, 294.0 + 294.0 * (0.1 * (2 * u[:, j] - 1)))


def test_reach_is_the_farthest_recorded_image_and_skips_the_run_after_a_loss():
    # reach is kept by the kernel at every step; the recorded error series gives it
    # independently (Xbar - error is the true image, NaN from the loss on). Focal
    # lengths up to 4x the model's with high gains: the sampled loop goes unstable
    # and the last runs lose the target half-way.
    fx = np.linspace(200.0, 1200.0, 16)
    result = simulate(
        TrueParameters(fx=fx, fy=fx), alpha=[12.0] * 3, n_steps=300, target_start=(5, 3, 130)
    )
    lost = result.outcomes.lost
    assert lost.any() and not lost.all() and np.all(result.outcomes.t_lost[lost] > 1.0)
    image = XBAR[:2] - result.error[..., :2]
    for i in range(16):
        for j in range(2):
            seen = [abs(e) for e in image[i, :, j].tolist() if not math.isnan(e)]
            assert result.outcomes.reach[i, j] == max(seen)


def test_success_test_and_failure_kinds_by_hand():
    lost = [True, False, False, False, False]
    converged = [False, True, False, False, False]
    band = [[np.nan] * 3, [0.5, 0.5, 0.5], [1.0, 0.0, 0.0], [3.0, 4.0, 0.0], [3.0, 4.0, 0.0]]
    stops = [0, 0, 0, 0, 2]
    assert trial_success(lost, converged, band, 1.5).tolist() == [False, True, True, False, False]
    kinds = failure_kind(lost, converged, band, stops, 1.5, 0.0).tolist()
    assert kinds == ["lost", None, None, "no_convergence", "singular_stop"]
    assert failure_kind(lost, converged, band, stops, 6.0, 4.5)[4] is None  # |band| = 5 <= 6
    assert failure_kind(lost, converged, band, stops, 4.5, 3.0)[3] == "band_above_bound"


def test_bisection_brackets_a_known_threshold():
    calls = []

    def passes(s):
        calls.append(s)
        return s < 1.7

    good, bad = _boundary(passes, 0.25, 4.0, 6, severe_up=True)
    # geometric halving: the ratio 16 of the ends shrinks to 16 ** (1 / 2**6)
    assert good < 1.7 <= bad and bad / good <= 16.0 ** (1 / 2**6) * (1 + 1e-12)
    assert len(calls) == 8
    good, bad = _boundary(lambda s: s > 1.7, 0.25, 8.0, 5, severe_up=False)  # gains
    assert bad <= 1.7 < good
    assert _boundary(lambda s: True, 0.25, 4.0, 3, True) == (4.0, None)
    assert _boundary(lambda s: False, 0.25, 4.0, 3, True) == (None, 0.25)
    assert _on_grid(lambda s: s < 1.7, [0.5, 1.0, 2.0, 3.0], True) == (1.0, 2.0)
    assert _on_grid(lambda s: s > 1.7, [0.5, 1.0, 2.0, 3.0], False) == (2.0, 1.0)


def test_a_proved_scale_that_falsify_breaks_is_a_finding():
    study = load_study(STATIC, sweep={"analysis_samples": 2000})
    made = Prediction(
        applies=True, certified=False, status="refuted", C_M=1.0, C_N=0.0, margin=0.1,
        ultimate_bound=None,
    )  # fmt: skip
    result = bracket(
        study,
        grid=[1.0, 4.0],
        budget=200,
        predictions={1.0: made, 4.0: made},
        prove=lambda s: {"theorem1": "proved", "decay": "undecided"},
    )
    assert result.broken[1] is not None
    assert result.proved["theorem1"] == (4.0, None) and result.proved["decay"] == (None, 1.0)
    assert any("PROVED" in f and "theorem1" in f for f in finding_lines(result))
    without = bracket(study, grid=[1.0, 4.0], budget=50, predictions={1.0: made, 4.0: made})
    assert without.proved is None


def test_counterexample_text_loads_and_pins_the_bound(scale4, found):
    text = counterexample_text(scale4, found)
    study = load_study(text)
    assert study.sweep.ultimate_bound == (found.bound or 0.0)
    assert study.sweep.trials == 1 and study.sweep.axes == {}
    assert Space(study).dim == 5  # the region's five fixed coordinates, nothing uncertain


def test_cli_json_has_the_issue_keys(tmp_path):
    text = Path(STATIC).read_text().replace("[uncertainty]", "[uncertainty]\nscale = 4.0", 1)
    path = tmp_path / "s.toml"
    path.write_text(text + "\n[sweep]\nanalysis_samples = 2000\n")
    out = tmp_path / "out"
    assert main(["falsify", str(path), "--budget", "300", "--out", str(out), "--json"]) == 0
    report = json.loads((out / "falsify.json").read_text())
    assert {"found", "simulations", "seconds", "failure", "counterexample"} <= set(report)
    assert report["found"] and report["counterexample"] == str(out / "counterexample.toml")
    assert 1 <= report["simulations"] <= 300 and math.isfinite(report["seconds"])


@pytest.mark.parametrize(
    "args, field",
    [
        (["--budget", "0"], "--budget"),
        (["--bracket", "motion"], "axis"),
        (["--objective", "worst"], "--objective"),
        (["--bracket", "gain_scale", "--range", "2,1"], "range"),
    ],
)
def test_bad_input_is_one_line_exit_2(tmp_path, capsys, args, field):
    out = tmp_path / "out"
    assert main(["falsify", STATIC, *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert field in err and "\n" not in err and "Traceback" not in err
    assert not out.exists()


def test_an_axis_the_study_lacks_and_an_empty_box_exit_2(tmp_path, capsys):
    bare = tmp_path / "bare.toml"
    bare.write_text('name = "bare"\n')
    assert main(["falsify", str(bare), "--bracket", "uncertainty_scale"]) == 2
    assert "uncertainty_scale" in capsys.readouterr().err
    empty = tmp_path / "empty.toml"  # one state, outside the 320 px wide image
    empty.write_text(
        "[region]\nx_i = [200.0, 200.0]\ny_i = [0.0, 0.0]\nd_x = [30.0, 30.0]\n"
        "[sweep]\nanalysis_samples = 100\n"
    )
    assert main(["falsify", str(empty), "--budget", "10", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert "region" in err and "\n" not in err


def test_a_moving_target_counterexample_replays_its_speed_and_band():
    study = load_study(
        "studies/paper_circle.toml",
        target={"speed": [8.0, 12.0]},
        sweep={"analysis_samples": 2000},
    )
    result = falsify(study, budget=200)
    assert result.found
    assert 8.0 <= result.world["speed"] <= 12.0 and result.world["turn_rate"] == 0.1
    sim, kind = replay(counterexample_text(study, result))
    assert kind == result.failure
    assert sim.outcomes.band[0].tolist() == result.outcome["band"]


# --- a counterexample replays whole -------------------------------------------------

#: robot settings that change a world: a latency range (its largest runs), lost frames
#: (their seed is the study's), a deadband and holding the last command
ROBOT = {"latency": [0, 2], "dropout": 0.1, "deadband": [0.5, 0.01], "hold": "command"}


@pytest.mark.slow  # two searches of 200 simulations, each with its analysis
@pytest.mark.parametrize(
    "name, overrides",
    [
        (STATIC, {"uncertainty": {"scale": 4.0}}),
        (
            "studies/paper_circle.toml",
            {"target": {"speed": [8.0, 12.0], "turn_rate": [0.05, 0.2]}},
        ),
    ],
    ids=["static", "moving"],
)
def test_a_counterexample_re_read_from_its_toml_is_the_failing_world_whole(name, overrides):
    """Every quantity, the initial state, the target's motion (speed and turn rate),
    the robot and the seed of its lost frames: the world re-read from the TOML is
    the one searched, and its outcome the failing trial's, field for field."""
    from robustvt.model.quantities import truth_columns
    from robustvt.validation.falsify import _outcome
    from robustvt.validation.montecarlo import _draw_trials, draw_key

    study = load_study(name, robot=ROBOT, sweep={"analysis_samples": 2000}, **overrides)
    result = falsify(study, budget=200)
    assert result.found
    w = result.world
    searched = Space(study).decode(np.array([w["u"]]), clip=True)  # the world falsify ran
    again = load_study(counterexample_text(study, result))
    samples, speed, turn = _draw_trials(again, draw_key({}), 0, 1, again.seed)
    assert (speed[0], turn[0]) == (w["speed"], w["turn_rate"])
    for column in truth_columns():
        np.testing.assert_array_equal(samples.values[column], searched.values[column], column)
    for state in ("X", "phi", "theta"):
        np.testing.assert_array_equal(getattr(samples, state), getattr(searched, state), state)
    # the target's motion and the robot, as written
    moving = study.target.motion == "circle"
    assert again.target.motion == study.target.motion
    assert (again.target.start, again.target.heading) == (study.target.start, study.target.heading)
    assert again.target.speed_range == ((w["speed"],) * 2 if moving else (0.0, 0.0))
    assert again.target.turn_rate_range == (
        (w["turn_rate"],) * 2 if moving else study.target.turn_rate_range
    )
    if moving:  # the searched turn rate is not the range's first value: it must be written
        assert w["turn_rate"] != study.target.turn_rate_range[0]
    assert again.robot.latency_range == (2, 2) and again.seed == study.seed
    for setting in ("dropout", "deadband", "hold"):
        assert getattr(again.robot, setting) == getattr(study.robot, setting), setting
    # and the outcome, field for field
    sim, kind = replay(counterexample_text(study, result))
    assert kind == result.failure
    assert _outcome(sim.outcomes, 0) == result.outcome
    assert sim.outcomes.dropped_frames[0] > 0 or sim.outcomes.lost[0]
