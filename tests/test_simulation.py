"""The batched closed-loop simulator against itself, theory and python-control."""

import numpy as np
import pytest

from robustvt.model.parameters import GAIN_SETS, Quantizer
from robustvt.model.plant import Circle, VelocityFunction
from robustvt.model.reference import run_reference
from robustvt.model.simulation import TrueParameters, dropped_frames, simulate
from robustvt.validation.experiments import EXPERIMENTS, exp1, exp2


def random_batch(rng, n):
    truth = TrueParameters(
        fx=rng.uniform(270, 320, n),
        fy=rng.uniform(290, 340, n),
        W=rng.uniform(11, 13, n),
        dy=rng.uniform(3, 7, n),
        D=rng.uniform(28, 32, n),
        tilt_bias=rng.uniform(-0.03, 0.03, n),
        heading_bias=rng.uniform(-0.03, 0.03, n),
        velocity_rel=rng.uniform(-0.2, 0.2, (n, 3)),
        velocity_abs=rng.uniform(-1, 1, (n, 3)),
        width_rel=rng.uniform(-0.05, 0.05, n),
    )
    kwargs = dict(
        alpha=rng.uniform(0.05, 0.8, (n, 3)),
        target_start=np.column_stack(
            [rng.uniform(-20, 20, n), rng.uniform(0, 20, n), rng.uniform(120, 160, n)]
        ),
        motion=Circle(
            speed=rng.uniform(0, 12, n),
            turn_rate=rng.uniform(-0.2, 0.2, n),
            heading=rng.uniform(2, 4, n),
        ),
        pose0=np.column_stack([rng.normal(0, 5, (n, 2)), rng.normal(0, 0.1, (n, 2))]),
    )
    return truth, kwargs


def take(value, i):
    return value[i] if np.ndim(value) >= 1 else value


def test_batch_equals_single_trials(rng):
    n = 12
    truth, kwargs = random_batch(rng, n)
    common = dict(n_steps=400, quantizer=Quantizer(), width="cylinder", rounding=True)
    batch = simulate(truth, **kwargs, **common)
    assert not batch.outcomes.lost.all()
    for i in range(n):
        truth_i = TrueParameters(**{k: take(v, i) for k, v in truth.items()})
        motion = Circle(*(take(v, i) for v in kwargs["motion"].circle()))
        single = simulate(
            truth_i,
            alpha=kwargs["alpha"][i],
            target_start=kwargs["target_start"][i],
            motion=motion,
            pose0=kwargs["pose0"][i],
            **common,
        )
        for name in ("error", "pose", "applied", "command"):
            np.testing.assert_allclose(
                getattr(single, name)[0],
                getattr(batch, name)[i],
                rtol=0,
                atol=1e-12,
                equal_nan=True,
            )
        np.testing.assert_array_equal(single.outcomes.lost[0], batch.outcomes.lost[i])


def test_one_build_of_the_loop_serves_one_trial_and_many(rng):
    """A single trial's inputs are broadcast views (readonly), a batch's are copies: the
    loop gets writable arrays either way, so the build the kernels stage compiles is the
    one every later call uses (a second one compiled inside a stage's share, 40 s)."""
    from robustvt.model.simulation import _closed_loop

    truth, kwargs = random_batch(rng, 3)
    simulate(truth, **kwargs, n_steps=20)
    simulate(TrueParameters(), alpha=(0.1, 0.1, 0.1), n_steps=20, record=False)
    assert len(_closed_loop.signatures) == 1, _closed_loop.signatures


@pytest.mark.parametrize("quantizer", [None, Quantizer(law=False), Quantizer(mode="round")])
def test_one_trial_agrees_with_python_control(quantizer):
    t, error, states = run_reference(600, quantizer=quantizer, alpha="paper_large")
    result = simulate(n_steps=600, quantizer=quantizer, alpha="paper_large")
    np.testing.assert_allclose(result.t, t, rtol=1e-12)
    np.testing.assert_allclose(result.error[0], error, atol=1e-8)
    np.testing.assert_allclose(result.pose[0], states, atol=1e-8)


def decay_mismatch(T):
    from robustvt.model.parameters import TABLE_I

    nominal = TABLE_I.replace(T=T)
    alpha = np.array(GAIN_SETS["paper_large"])
    n = round(20.0 / T)
    r = simulate(n_steps=n, nominal=nominal, alpha=alpha, quantizer=None)
    e0 = r.error[0, 0]
    theory = e0 * np.exp(-alpha * r.t[:, None])
    return np.abs(r.error[0] - theory).max(axis=0) / np.abs(e0)


def test_perfect_model_decays_as_exp_minus_alpha_t():
    at_T = decay_mismatch(0.051)
    assert np.all(at_T < 0.03)  # within the discretisation error of T = 51 ms
    # and the mismatch is that error: it halves with the period
    at_half = decay_mismatch(0.0255)
    np.testing.assert_allclose(at_T / at_half, 2.0, rtol=0.1)


def test_exp1_law_17_removes_the_stall():
    runs = exp1()
    without = runs["without_law"].outcomes.final_error[0]
    with_law = runs["with_law"].outcomes.final_error[0]
    assert np.abs(without).max() > 2.0  # some channel stalls (paper Fig. 6)
    assert np.all(np.abs(with_law) < 1.0)  # every channel ends under 1 px
    # faster than the unquantized theory on the slowest channel (paper Fig. 7)
    theory = runs["theory"].outcomes.final_error[0]
    assert np.abs(with_law[0]) < np.abs(theory[0])


def test_exp2_larger_gains_shrink_the_bands():
    runs = exp2()
    small, large = runs["small_gains"].outcomes, runs["large_gains"].outcomes
    assert not small.lost[0] and not large.lost[0]
    assert large.band[0, 2] < 0.5 * small.band[0, 2]  # d_e
    # without quantization the velocity error shows in x_e, and gains shrink it;
    # with law (17) x_e stays inside its one-step chatter for both gain sets
    unq_small = runs["small_gains_unquantized"].outcomes.band[0]
    unq_large = runs["large_gains_unquantized"].outcomes.band[0]
    assert unq_large[0] < 0.5 * unq_small[0]
    assert small.band[0, 0] < 1.5 and large.band[0, 0] < 1.5


def test_lost_target_is_reported_and_the_robot_stops():
    # a fast lateral target the controller believes static leaves the image
    motion = VelocityFunction(lambda t: np.column_stack([-80 + 0 * t, 0 * t, 0 * t]))
    r = simulate(
        TrueParameters(velocity_rel=-1.0), n_steps=200, motion=motion, quantizer=Quantizer()
    )
    o = r.outcomes
    assert o.lost[0] and not o.converged[0] and np.isnan(o.final_error[0]).all()
    k = round(o.t_lost[0] / 0.051)
    assert 0 < k < 200
    assert np.isnan(r.error[0, k:]).all() and np.all(r.applied[0, k:-1] == 0)
    assert np.isfinite(r.error[0, :k]).all()


def test_singular_guard_stops_the_robot():
    # target almost straight above the pivot: |sigma| < sigma_min
    r = simulate(
        n_steps=20,
        target_start=(0.0, 150.0, 3.0),
        pose0=(0, 0, 0, 1.45),
        quantizer=None,
        Xbar=(0.0, 0.0, 35.0),
    )
    assert r.outcomes.singular_stops[0] == 20
    assert np.all(r.applied[0, :-1] == 0)


def test_noise_needs_seeds_and_is_reproducible():
    with pytest.raises(ValueError, match="seeds"):
        simulate(n_steps=10, noise=0.5)
    seeds = np.random.SeedSequence(7).spawn(3)
    a = simulate(n_steps=50, noise=0.5, seeds=seeds, target_start=np.tile([15, 10, 130], (3, 1)))
    b = simulate(n_steps=50, noise=0.5, seeds=seeds[1:2])
    np.testing.assert_array_equal(a.error[1], b.error[0])
    assert not np.array_equal(a.error[0], a.error[1])


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(n_steps=0), "n_steps"),
        (dict(alpha=(0.1, -1, 0.1)), "alpha"),  # the argument by its name (issue 27)
        (dict(truth=TrueParameters(fx=-3.0)), "fx"),
        (dict(truth=TrueParameters(W=np.nan)), "W"),
        (dict(width="square"), "width"),
        (dict(tol=0), "tol"),
        (dict(target_start=(0, np.nan, 100)), "target_start"),
    ],
)
def test_bad_arguments_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        simulate(**kwargs)


def test_paper_experiment_settings():
    assert EXPERIMENTS["exp1"].n_steps == 1176
    assert EXPERIMENTS["exp2"].velocity_rel == pytest.approx(-0.1)


# --- the delay line: latency and lost frames ------------------------------------------


@pytest.mark.parametrize("latency", [1, 3])
def test_the_delay_line_hands_the_controller_the_frame_of_latency_steps_ago(latency):
    """Noise makes every frame distinct: the input at step k is the measurement of
    step k - latency exactly, and nothing before the first frame arrives."""
    n = 40
    seeds = [np.random.SeedSequence(11)]
    r = simulate(n_steps=n, latency=latency, noise=0.5, seeds=seeds)
    measured, used = r.measured[0], r.controller_input[0]
    assert not r.outcomes.lost[0]
    assert np.isnan(used[:latency]).all()
    np.testing.assert_array_equal(used[latency:], measured[: n + 1 - latency])
    assert np.unique(measured[:, 0]).size == n + 1


@pytest.mark.parametrize("latency", [0, 2])
def test_a_lost_frame_leaves_the_controller_the_last_one_that_arrived(latency):
    """Frame j (taken at step j, due at step j + latency) is lost where its dropout
    draw says so; the controller then keeps the latest frame that arrived."""
    n, p = 60, 0.3
    seeds = [np.random.SeedSequence(12)]
    r = simulate(n_steps=n, latency=latency, dropout=p, noise=0.5, seeds=seeds)
    lost = dropped_frames(seeds, n + 1, p)[0]
    measured, used = r.measured[0], r.controller_input[0]
    arrived = -1
    for k in range(n + 1):
        j = k - latency
        if j >= 0 and not lost[j]:
            arrived = j
        if arrived < 0:
            assert np.isnan(used[k]).all(), k
        else:
            np.testing.assert_array_equal(used[k], measured[arrived], str(k))
    due = lost[: n + 1 - latency]
    assert 0 < due.sum() < due.size and r.outcomes.dropped_frames[0] == due.sum()
