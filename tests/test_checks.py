"""The public functions called as a script would (issue 27): hostile arguments end in one
line naming the argument (an InputError), or in a finite, sane result; never in a numpy
error, a read past an array, a hang or a NaN.

Each property draws arguments from a mix of valid values and hostile ones (NaN, inf,
negative, huge, wrong shapes and types, empty arrays) with small settings and few
examples; ``deadline`` is the hang check.
"""

import math
import tempfile

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robustvt import checks
from robustvt.errors import Infeasible, InputError
from robustvt.study.schema import load_study

# --- hostile values ----------------------------------------------------------------

SPECIAL = st.sampled_from([math.nan, math.inf, -math.inf, -1.0, 0.0, 1e300, -1e300, 2.5])
HOSTILE = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**18), 10**18),
    SPECIAL,
    st.text(max_size=4),
    st.just([]),
    st.just({}),
    st.lists(st.one_of(SPECIAL, st.floats(-10, 10)), min_size=0, max_size=5),
    st.just(np.array([[math.nan]])),
)
GAINS = st.one_of(
    st.lists(st.floats(0.01, 2.0), min_size=3, max_size=3),
    st.lists(st.one_of(SPECIAL, st.floats(0.01, 2.0)), min_size=0, max_size=5),
    HOSTILE,
)
# the deadlines catch a hang (minutes), not a slow call: an example whose arrays are of
# another type compiles a kernel's new specialisation, 40 s on a busy 2-core machine
FAST = settings(
    max_examples=25,
    deadline=120_000,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
SLOWER = settings(FAST, max_examples=10, deadline=240_000)

#: Cases run by each property (asserted at the end: the closing note counts them).
CASES = {}


def outcome(name, call, arguments):
    """The call's result, or None after an InputError that names one of ``arguments``."""
    CASES.setdefault(name, {"refused": 0, "ran": 0})
    try:
        result = call()
    except InputError as exc:
        message = str(exc)
        assert "\n" not in message, message
        field = message.split(":", 1)[0].split("[", 1)[0].split(".", 1)[0]
        assert field in arguments, message
        CASES[name]["refused"] += 1
        return None
    CASES[name]["ran"] += 1
    return result


def draw(data, valid: dict, hostile: dict) -> dict:
    """Valid arguments, one of them (or none, a fifth of the time) replaced by a hostile one."""
    kwargs = {name: data.draw(strategy, label=name) for name, strategy in valid.items()}
    which = data.draw(st.sampled_from([None, *valid]), label="hostile")
    if which is not None:
        kwargs[which] = data.draw(hostile.get(which, HOSTILE), label=which)
    return kwargs


def finite(*values):
    return all(v is None or math.isfinite(v) for v in values)


# --- the checks themselves ----------------------------------------------------------


@pytest.mark.parametrize(
    "value, message",
    [
        (2.5, "evaluations: must be a whole number >= 1, got 2.5"),
        (math.nan, "evaluations: must be a whole number >= 1, got nan"),
        (True, "evaluations: must be a whole number >= 1, got True"),
        (0, "evaluations: must be within [1, 100000000], got 0"),
        (10**15, "evaluations: must be within [1, 100000000], got 1000000000000000"),
    ],
)
def test_a_count_is_a_whole_number_in_range(value, message):
    with pytest.raises(InputError) as caught:
        checks.count(value, "evaluations", high=checks.MAX_BOXES)
    assert str(caught.value) == message
    assert checks.count(3.0, "evaluations") == 3 and type(checks.count(3.0, "n")) is int


def test_gains_are_three_finite_positive_numbers():
    assert checks.gains([0.1, 0.2, 0.3]).tolist() == [0.1, 0.2, 0.3]
    for bad, words in [
        ([0.3, 0.5], "expected shape (3,), got (2,)"),
        ([], "empty"),
        ([math.nan, 0.5, 0.2], "must be finite"),
        ([-1, 0.5, 0.2], "each gain must be finite and in (0, 10000]"),
        ([0.0, 0.5, 0.2], "each gain must be finite and in (0, 10000]"),
        ([0.1, 0.2, 2e4], "each gain"),
        ("fast", "expected an array of numbers"),
        (None, "expected an array of numbers"),
    ]:
        with pytest.raises(InputError, match=r"^alpha: ") as caught:
            checks.gains(bad)
        assert words in str(caught.value)


def test_named_values_refuse_unknown_keys_and_nan_and_keep_minus_infinity():
    known = ("ratio", "sym")
    assert checks.values_by_name({"ratio": -math.inf}, "lowers", known) == {"ratio": -math.inf}
    with pytest.raises(InputError, match=r"^lowers: unknown key 'x'"):
        checks.values_by_name({"x": 1.0}, "lowers", known)
    with pytest.raises(InputError, match=r"^lowers\['ratio'\]: must be finite"):
        checks.values_by_name({"ratio": math.nan}, "lowers", known)
    with pytest.raises(InputError, match=r"^lowers\['sym'\]: must be a number"):
        checks.values_by_name({"sym": "1"}, "lowers", known)


def test_memory_is_the_studys_budget():
    with pytest.raises(InputError, match=r"^n_trials: 1000000000 trials would need about"):
        checks.count(10**9, "n_trials", bytes_each=1e6, what="trials")


# --- bounds.prove ------------------------------------------------------------------


@pytest.fixture(scope="module")
def space():
    from robustvt.analysis import bounds
    from robustvt.model.simulation import simulate
    from robustvt.study.space import Space

    space = Space(load_study("paper_static"))
    bounds.prove(space, [0.3, 0.5, 0.2], {}, evaluations=1)  # compiled (or loaded) off the clock
    simulate(n_steps=2)
    return space


@FAST
@given(data=st.data())
def test_prove_refuses_by_name_or_bounds_soundly(space, data):
    valid = {
        "alpha": st.lists(st.floats(0.01, 2.0), min_size=3, max_size=3),
        "lowers": st.dictionaries(
            st.sampled_from(["ratio", "sym", "c_norm", "excess"]), st.floats(-1, 0.01), max_size=2
        ),
        "time_limit": st.one_of(st.floats(0.05, 0.3), st.none()),
        "gap": st.floats(0, 1),
        "evaluations": st.integers(1, 40),
    }
    hostile = {
        "alpha": GAINS,
        "lowers": st.one_of(
            st.dictionaries(
                st.sampled_from(["ratio", "bogus"]),
                st.one_of(SPECIAL, st.text(max_size=2)),
                min_size=1,
                max_size=2,
            ),
            HOSTILE,
        ),
    }
    kwargs = draw(data, valid, hostile)
    alpha, lowers = kwargs.pop("alpha"), kwargs.pop("lowers")
    time_limit, gap, evaluations = kwargs["time_limit"], kwargs["gap"], kwargs["evaluations"]
    from robustvt.analysis import bounds

    if evaluations is None and not (isinstance(time_limit, float) and 0 < time_limit < 1):
        evaluations = 40  # no budget and no short clock: a full proof, not a property test
    result = outcome(
        "prove",
        lambda: bounds.prove(
            space, alpha, lowers, time_limit=time_limit, gap=gap, evaluations=evaluations
        ),
        {"alpha", "lowers", "time_limit", "gap", "evaluations"},
    )
    for b in (result or {}).values():
        assert not math.isnan(b.lower) and not math.isnan(b.upper)
        assert b.lower <= b.upper and b.boxes >= 1


def test_prove_refuses_what_is_not_a_space():
    from robustvt.analysis import bounds

    with pytest.raises(InputError, match=r"^space: expected a Space"):
        bounds.prove(None, [0.3, 0.5, 0.2], {}, evaluations=200)


# --- simulate ----------------------------------------------------------------------


@FAST
@given(data=st.data())
def test_simulate_refuses_by_name_or_simulates_finitely(space, data):
    valid = {
        "alpha": st.one_of(
            st.sampled_from(["paper_small", "paper_large"]),
            st.lists(st.floats(0.01, 2.0), min_size=3, max_size=3),
        ),
        "n_steps": st.integers(1, 30),
        "n_trials": st.one_of(st.none(), st.integers(1, 3)),
        "Xbar": st.tuples(st.floats(-50, 50), st.floats(-50, 50), st.floats(10, 60)),
        "sigma_min": st.floats(0, 0.5),
        "target_start": st.tuples(st.floats(-20, 20), st.floats(-20, 20), st.floats(80, 200)),
        "tol": st.floats(0.1, 3),
        "noise": st.just(0.0),
        "decimate": st.integers(1, 5),
        "band_fraction": st.floats(0.05, 1),
    }
    hostile = {
        "alpha": st.one_of(st.just("nope"), GAINS),
        "n_trials": st.one_of(st.just(10**9), HOSTILE),
        # (a valid long run is a long run, not a hang: only counts out of range here)
        "n_steps": st.one_of(
            st.integers(max_value=0), st.integers(min_value=10**8 + 1), SPECIAL, st.text(max_size=2)
        ),
        "decimate": st.one_of(st.integers(max_value=0), SPECIAL, st.text(max_size=2)),
        "Xbar": st.one_of(
            st.lists(st.one_of(SPECIAL, st.floats(-500, 500)), min_size=0, max_size=4), HOSTILE
        ),
    }
    kwargs = draw(data, valid, hostile)
    from robustvt.model.simulation import simulate

    result = outcome(
        "simulate", lambda: simulate(**kwargs), set(kwargs) | {"truth", "motion", "seeds"}
    )
    if result is None:
        return
    o = result.outcomes
    n = len(o.lost)
    assert o.final_error.shape == (n, 3) and o.band.shape == (n, 3)
    assert np.all(np.isfinite(o.final_error[~o.lost])) and np.all(np.isfinite(o.peak_command))
    assert np.all((o.singular_stops >= 0) & (o.singular_stops <= kwargs["n_steps"] + 1))


def test_the_two_reads_past_an_array_are_refused():
    """Issue 28: two set-point entries, a guard of NaN or -1: refused by name."""
    from robustvt.model.simulation import simulate

    for kwargs, words in [
        ({"Xbar": [0.0, 0.0]}, "Xbar: expected shape (3,), got (2,)"),
        ({"Xbar": []}, "Xbar: empty"),
        ({"sigma_min": math.nan}, "sigma_min: must be finite, in [0, 1), got nan"),
        ({"sigma_min": -1.0}, "sigma_min: must be finite, in [0, 1), got -1.0"),
        ({"n_trials": -1}, "n_trials: must be >= 1, got -1"),
        ({"n_trials": 10**9}, "n_trials: 1000000000 trials would need about"),
    ]:
        with pytest.raises(InputError) as caught:
            simulate(n_steps=5, **kwargs)
        assert str(caught.value).startswith(words), caught.value


# --- analyse, design -----------------------------------------------------------------


@pytest.fixture(scope="module")
def light(space):  # (space: the kernels compiled or loaded off the properties' clocks)
    from robustvt.analysis.constants import analyse

    study = load_study(
        "theorem1",
        analysis={"samples": 200, "starts": 1, "blocks": 10},
        design={"samples": 300, "working_set": 64, "add": 64, "max_rounds": 5},
    )
    analyse(study, samples=10)  # the deficit's kernels, off the clock too
    return study


@SLOWER
@given(data=st.data())
def test_analyse_refuses_by_name_or_gives_finite_constants(light, data):
    valid = {
        "alpha": st.one_of(st.none(), st.lists(st.floats(0.05, 2.0), min_size=3, max_size=3)),
        "samples": st.one_of(st.none(), st.integers(10, 300)),
        "seed": st.one_of(st.none(), st.integers(0, 99)),
        "eps": st.one_of(st.none(), st.floats(0.001, 0.5)),
        "beta": st.one_of(st.none(), st.floats(0.001, 0.5)),
        "evaluations": st.integers(1, 30),
        "gap": st.one_of(st.none(), st.floats(0, 1)),
    }
    hostile = {"alpha": GAINS, "samples": st.one_of(st.just(10**12), HOSTILE)}
    kwargs = draw(data, valid, hostile)
    prove, evaluations = data.draw(st.booleans(), label="prove"), kwargs.pop("evaluations")
    from robustvt.analysis.constants import analyse

    names = set(kwargs) | {"evaluations", "time_limit"}
    result = outcome(
        "analyse",
        lambda: analyse(light, prove=prove, evaluations=evaluations, **kwargs),
        names,
    )
    if result is None:
        return
    found, values = result
    assert finite(found.C_M, found.C_N, found.C_M_sym, found.margin, found.excess)
    assert found.C_M >= found.C_M_sampled and found.C_N >= 0 and np.all(np.isfinite(values))
    if found.C_M_upper is not None:
        assert found.C_M_upper >= found.C_M


@SLOWER
@given(data=st.data())
def test_design_refuses_by_name_or_designs_finite_gains(light, data):
    valid = {
        "objective": st.one_of(st.none(), st.sampled_from(["min-gain", "max-decay"])),
        "form": st.one_of(st.none(), st.just("lp")),
        "condition": st.one_of(st.none(), st.sampled_from(["theorem1", "decay"])),
        "seed": st.one_of(st.none(), st.integers(0, 99)),
        "extra": st.one_of(st.none(), st.just(np.full((2, 11), 0.5))),
    }
    hostile = {
        "form": st.one_of(st.just("qp"), HOSTILE),
        "objective": st.one_of(st.just("x"), HOSTILE),
    }
    kwargs = draw(data, valid, hostile)
    from robustvt.design.synthesis import design

    try:
        result = outcome("design", lambda: design(light, **kwargs), set(kwargs))
    except Infeasible:  # a requirement that cannot be met, said by how much: an answer
        return
    if result is not None:
        gains = np.asarray(result.design.gains)
        assert np.all(np.isfinite(gains)) and np.all(gains > 0)


# --- run_sweep, falsify -----------------------------------------------------------------

TINY = """
name = "tiny"
seed = 7
[simulation]
duration = 1.0
[sweep]
trials = 4
chunk = 2
analysis_samples = 200
"""


@pytest.fixture(scope="module")
def tiny(space):
    return load_study(TINY)


@SLOWER
@given(data=st.data())
def test_run_sweep_refuses_by_name_or_sums_its_trials(tiny, data):
    valid = {
        "trials": st.one_of(st.none(), st.integers(1, 5)),
        "chunk": st.one_of(st.none(), st.integers(1, 3)),
        "workers": st.none(),
        "resume": st.booleans(),
    }
    hostile = {
        "trials": st.one_of(st.just(10**12), HOSTILE),
        "workers": st.sampled_from([0, -1, 2.5, "two", math.nan]),  # (no cluster started)
        "resume": st.sampled_from([None, "yes", 1.5]),
    }
    kwargs = draw(data, valid, hostile)
    from robustvt.validation.montecarlo import run_sweep

    with tempfile.TemporaryDirectory() as folder:
        summary = outcome(
            "run_sweep", lambda: run_sweep(tiny, f"{folder}/out", **kwargs), set(kwargs)
        )
    if summary is None:
        return
    trials = kwargs["trials"] or tiny.sweep.trials
    assert sum(c.trials for c in summary.cells) == trials * len(summary.cells)
    for c in summary.cells:
        assert 0 <= c.successes <= c.trials and 0 <= c.ci_low <= c.ci_high <= 1


@SLOWER
@given(data=st.data())
def test_falsify_refuses_by_name_or_searches_within_its_budget(tiny, data):
    valid = {
        "budget": st.integers(1, 6),
        "popsize": st.integers(4, 6),
        "runs": st.integers(1, 2),
        "seed": st.one_of(st.none(), st.integers(0, 99)),
        "objective": st.sampled_from(["combined", "band", "edge"]),
    }
    hostile = {
        "popsize": st.one_of(st.just(10**12), HOSTILE),
        "objective": st.one_of(st.just("worst"), HOSTILE),
    }
    kwargs = draw(data, valid, hostile)
    from robustvt.validation.falsify import falsify

    result = outcome("falsify", lambda: falsify(tiny, **kwargs), set(kwargs))
    if result is not None:
        assert 1 <= result.simulations <= kwargs["budget"] + kwargs["popsize"] * kwargs["runs"]
        assert math.isfinite(result.robustness)


def test_the_properties_ran_both_ways():
    """Each property met refused and accepted arguments (run last in this file)."""
    for name in ("prove", "simulate", "analyse", "design", "run_sweep", "falsify"):
        if name in CASES:  # (absent when its test was deselected)
            assert CASES[name]["refused"] > 0 and CASES[name]["ran"] > 0, (name, CASES[name])
    print("cases:", CASES)
