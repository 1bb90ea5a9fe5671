"""Bands over named time windows: by hand, and against the simulator's own band."""

import json
from dataclasses import replace

import numpy as np
import pytest

from robustvt.errors import InputError
from robustvt.model.simulation import Outcomes, SimulationResult, TrueParameters, simulate
from robustvt.validation.experiments import (
    EXPERIMENTS,
    band_windows,
    exp2,
    run_summary,
    windowed_band,
)


def hand_made(error, t):
    """A SimulationResult holding only the recorded errors (the rest unused here)."""
    n, k = error.shape[:2]
    empty = np.full((n, k, 3), np.nan)
    nothing = Outcomes(*(np.empty(0) for _ in range(8)))
    return SimulationResult(t, error, empty, empty, empty, empty, empty, nothing)


def test_band_of_a_hand_made_trajectory_in_each_window():
    t = np.arange(11) * 0.5  # 0, 0.5, ..., 5 s
    k = np.arange(11.0)
    # x_e = k, y_e = -2k (the sign must not matter), d_e a spike of 7 px at t = 1.5 s
    error = np.stack([k, -2 * k, np.where(k == 3, -7.0, 0.1)], axis=-1)[None]
    band = windowed_band(hand_made(error, t), [[0.0, 1.5], [1.5, 3.0], [3.25, 5.0]])
    # both ends count: [0, 1.5] s holds k = 0..3, [1.5, 3] s k = 3..6, [3.25, 5] s k = 7..10
    expected = [[3.0, 6.0, 7.0], [6.0, 12.0, 7.0], [10.0, 20.0, 0.1]]
    np.testing.assert_array_equal(band[0], expected)


def test_a_lost_trial_has_no_band_once_lost():
    t = np.arange(10) * 1.0
    error = np.ones((2, 10, 3))
    error[1, 6:] = np.nan  # trial 1 lost after t = 5 s: nothing recorded from then on
    band = windowed_band(hand_made(error, t), [[0.0, 5.0], [4.0, 8.0]])
    np.testing.assert_array_equal(band[:, 0], np.ones((2, 3)))
    assert np.all(band[0, 1] == 1.0) and np.all(np.isnan(band[1, 1]))


def test_consecutive_windows():
    np.testing.assert_allclose(
        band_windows(30.0, 10.0, 70.023), [[30, 40], [40, 50], [50, 60], [60, 70]]
    )
    # a window ending exactly on stop is kept, to rounding
    assert len(band_windows(0.0, 0.1, 0.3)) == 3
    assert band_windows(0.0, 10.0, 5.0).shape == (0, 2)


@pytest.mark.parametrize("band_fraction", [0.25, 0.4, 1.0])
def test_the_experiments_band_window_gives_the_simulators_band(band_fraction):
    # Exp 2 shortened to 12 s: the compiled loop's running max against numpy's over the window
    setting = replace(EXPERIMENTS["exp2"], duration=12.0, band_fraction=band_fraction)
    runs = exp2(setting)
    start, end = setting.band_window
    assert end == pytest.approx(setting.n_steps * setting.nominal.T)
    assert start == pytest.approx(end * (1 - band_fraction), abs=setting.nominal.T)
    for result in runs.values():
        band = windowed_band(result, setting.band_window)[:, 0]
        np.testing.assert_array_equal(band, result.outcomes.band)
    # a window one step shorter holds part of the band's steps: never more
    later = [windowed_band(r, (start + setting.nominal.T, end))[:, 0] for r in runs.values()]
    assert all(np.all(b <= r.outcomes.band) for b, r in zip(later, runs.values(), strict=True))


@pytest.mark.slow
def test_windows_of_a_batch_with_decimation_bound_the_band_from_below(rng):
    n = 6
    truth = TrueParameters(velocity_rel=rng.uniform(-0.2, 0.2, (n, 3)))
    kwargs = dict(
        alpha=rng.uniform(0.1, 0.6, (n, 3)),
        n_steps=400,
        target_start=np.column_stack(
            [rng.uniform(-20, 20, n), rng.uniform(0, 20, n), rng.uniform(120, 160, n)]
        ),
        band_fraction=0.5,
    )
    full = simulate(truth, record="error", **kwargs)
    thinned = simulate(truth, record="error", decimate=7, **kwargs)
    window = (200 * full.t[1], 400 * full.t[1])
    np.testing.assert_array_equal(windowed_band(full, window)[:, 0], full.outcomes.band)
    assert np.all(windowed_band(thinned, window)[:, 0] <= thinned.outcomes.band)
    # brute force over the recorded steps, one trial at a time
    for i in range(n):
        inside = [k for k, t in enumerate(full.t) if 5.0 <= t <= 15.0]
        expected = np.abs(full.error[i, inside]).max(axis=0)
        np.testing.assert_array_equal(windowed_band(full, (5.0, 15.0))[i, 0], expected)


def test_run_summary_names_its_window_and_keeps_its_values():
    setting = replace(EXPERIMENTS["exp2"], duration=6.0)
    result = exp2(setting)["large_gains"]
    plain = run_summary(result)
    named = run_summary(result, setting.band_window)
    assert "band_window_s" not in plain
    assert {k: v for k, v in named.items() if k != "band_window_s"} == plain
    assert named["band_window_s"] == list(setting.band_window)
    json.dumps(named)


def test_reproduce_writes_the_band_window(tmp_path, capsys):
    from robustvt.cli import main

    assert main(["reproduce", "exp1", "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    start, end = EXPERIMENTS["exp1"].band_window
    for entry in summary["exp1"].values():
        assert entry["band_window_s"] == pytest.approx([start, end])
    assert end == pytest.approx(60.0, abs=0.06) and start == pytest.approx(45.0, abs=0.06)
    assert f"over [{start:.2f}, {end:.2f}] s" in capsys.readouterr().out


@pytest.mark.parametrize(
    "windows, field",
    [
        ([[0.0, 1.0, 2.0]], "windows"),
        ([[2.0, 1.0]], "windows"),
        ([[np.nan, 1.0]], "windows"),
        ([[0.1, 0.2]], "no recorded step"),
    ],
)
def test_bad_windows_name_the_field(windows, field):
    result = hand_made(np.zeros((1, 3, 3)), np.array([0.0, 0.5, 1.0]))
    with pytest.raises(InputError, match=field):
        windowed_band(result, windows)


def test_a_run_without_recorded_errors_is_refused():
    result = simulate(n_steps=10, record=False)
    with pytest.raises(InputError, match="result"):
        windowed_band(result, (0.0, 0.5))
    with pytest.raises(InputError, match="width"):
        band_windows(0.0, 0.0, 1.0)
