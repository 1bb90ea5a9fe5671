"""Fuzzed study files through cm, gains and sweep: a clean error or a finite result, always.

Hypothesis draws one to three hostile replacements of the values of a small
valid study (tests/fuzz_cases.py) with a fixed seed (derandomize), so the
cases are the same on every run. ``benchmarks/fuzz.py`` runs thousands.
"""

import collections
import tempfile
from pathlib import Path

import pytest
from fuzz_cases import COMMANDS, apply, classify, mutations, to_toml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

OUTCOMES = collections.Counter()


@pytest.mark.slow
@settings(
    max_examples=40,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(mutations=mutations, command=st.sampled_from(sorted(COMMANDS)))
def test_a_fuzzed_study_ends_in_a_clean_error_or_a_finite_result(mutations, command):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "study.toml"
        path.write_text(to_toml(apply(mutations)))
        OUTCOMES[classify(command, str(path), str(Path(tmp) / "out"))] += 1


@pytest.mark.slow  # with the fuzz test it counts
def test_the_fuzz_reached_both_kinds_of_outcome():
    # runs after the fuzz test (file order): it did meet clean errors and finite results
    print(f"fuzz outcomes: {dict(OUTCOMES)}")  # shown with -s
    assert OUTCOMES["clean"] > 0 and OUTCOMES["finite"] > 0, OUTCOMES
