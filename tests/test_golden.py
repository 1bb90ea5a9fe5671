"""The shipped studies' cm.json, gains.json and summary.json, held to the golden files.

The golden files hold what these commands printed before the results became
typed dataclasses; a refactor must leave every number and word in place.
What is deterministic compares exactly (the study, seeds, counts, statuses,
words); each float within the tolerance of what it is (``commands.tolerance``:
plain arithmetic 1e-9, a searched maximum 1e-5, where it lies not at all), so
that the files mean the same on any machine. ``ROBUSTVT_GOLDEN_EXACT=1`` asks for
the last digit of every float.
"""

import json
import os
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent / "golden"))
from commands import (
    AMPLIFIED,
    ARITHMETIC,
    COMMANDS,
    HERE,
    LIGHT,
    PLACE,
    SEARCHED,
    differences,
    run,
    tolerance,
)

RTOL = 0.0 if os.environ.get("ROBUSTVT_GOLDEN_EXACT") else None


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_the_json_is_the_golden_one(name, tmp_path):
    want = json.loads((HERE / name).read_text())
    got = run(COMMANDS[name], tmp_path)
    assert differences(got, want, rtol=RTOL) == []


PERTURBED = [
    pytest.param(name, marks=() if name == "paper_static.cm.json" else pytest.mark.slow)
    for name in sorted(COMMANDS)
]


@pytest.mark.parametrize("name", PERTURBED)
def test_the_golden_one_holds_with_another_machines_rounding(name, tmp_path):
    """Every value of the analysis a few ulps off (golden/perturbed.py): the searches stop
    elsewhere, as on another processor, and the files still agree (paper_static's C_M and
    its sensitivity rows W and fx are the AMD host's 34 differences)."""
    want = json.loads((HERE / name).read_text())
    got = run(COMMANDS[name], tmp_path, perturbed=True)
    assert differences(got, want) == []


@pytest.mark.slow
def test_the_golden_ones_hold_with_bounds_checked_kernels(tmp_path):
    """Every command again with NUMBA_BOUNDSCHECK=1 (kernels compiled afresh into a
    folder of their own): no kernel reads past an array, and the results are the same."""
    env = {"NUMBA_BOUNDSCHECK": "1", "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    for name in sorted(COMMANDS):
        want = json.loads((HERE / name).read_text())
        folder = tmp_path / name
        folder.mkdir()
        assert differences(run(COMMANDS[name], folder, env=env), want) == [], name


def test_a_changed_number_is_a_difference():
    want = json.loads((HERE / "paper_static.cm.json").read_text())
    got = json.loads(json.dumps(want))
    got["C_M"] *= 1 + 1e-4
    got["C_M_sampled"] *= 1 + 1e-8
    got["verdict"]["status"] = "proved"
    got["samples"] += 1
    assert differences(got, want) == [
        f"/C_M: {got['C_M']!r} != {want['C_M']!r}",
        f"/C_M_sampled: {got['C_M_sampled']!r} != {want['C_M_sampled']!r}",
        f"/samples: {got['samples']!r} != {want['samples']!r}",
        "/verdict/status: 'proved' != 'refuted'",
    ]
    got = json.loads(json.dumps(want))
    got["C_M"] *= 1 + 1e-7  # within what the search can promise
    got["worst_case"]["state"]["X"][0] += 0.5  # where the maximum lies: not promised
    assert differences(got, want) == []
    assert differences(got, want, rtol=0.0) != []


def test_a_search_count_agrees_within_one_and_its_sentence_with_it():
    want = json.loads((HERE / "paper_circle.gains.json").read_text())
    n = want["adversarial_added"]
    said = f"the {n} points the worst-case search added"
    assert said in want["certificate"]["statement"]
    got = json.loads(json.dumps(want))
    got["adversarial_added"] = n - 1
    got["certificate"]["statement"] = want["certificate"]["statement"].replace(
        said, f"the {n - 1} points the worst-case search added"
    )
    assert differences(got, want) == []
    assert len(differences(got, want, rtol=0.0)) == 2
    got["adversarial_added"] = n // 2
    got["certificate"]["statement"] = got["certificate"]["statement"].replace("fresh", "new")
    assert [d.split(":")[0] for d in differences(got, want)] == [
        "/adversarial_added",
        "/certificate/statement",
    ]


def test_each_float_has_the_tolerance_of_what_it_is():
    assert tolerance("/C_M") == SEARCHED and tolerance("/C_M_sampled") == ARITHMETIC
    assert tolerance("/worst_case/state/ratio") == SEARCHED
    assert tolerance("/worst_case/state/X[0]") == PLACE
    assert tolerance("/worst_case/parameters/fx") == PLACE
    assert tolerance("/worst_case_C_N/state/ratio") == PLACE
    assert tolerance("/advice/sensitivity/rows[1]/C_M") == LIGHT
    assert tolerance("/refinement_gain") == AMPLIFIED
    assert tolerance("/cells[3]/band_median") == ARITHMETIC
    assert tolerance("/gains[0]") == SEARCHED


def test_rankings_break_ties_by_name():
    """Values within TIE_RTOL of each other are a tie, ordered by name (case-folded):
    the order of paper_static's fx and W rows does not depend on the processor."""
    from robustvt.design.advice import TIE_RTOL, ranked

    rows = [
        {"quantity": "W", "C_M": 0.06347641934984018},
        {"quantity": "fx", "C_M": 0.06347638723121532},
        {"quantity": "fy", "C_M": 0.05353316007410795},
        {"quantity": "D", "C_M": 0.0819675196},
    ]
    order = [r["quantity"] for r in ranked(rows, "C_M")]
    assert order == ["fy", "fx", "W", "D"]
    swapped = [dict(rows[0], C_M=0.06347638723121532), dict(rows[1], C_M=0.06347641934984018)]
    assert [r["quantity"] for r in ranked(swapped + rows[2:], "C_M")] == order
    apart = [{"quantity": "b", "C_M": 1.0}, {"quantity": "a", "C_M": 1.0 + 10 * TIE_RTOL}]
    assert [r["quantity"] for r in ranked(apart, "C_M")] == ["b", "a"]


def test_a_place_at_zero_is_a_place_too():
    """Where a maximum lies compares for shape only, also where the golden value is 0."""
    want = json.loads((HERE / "paper_static.cm.json").read_text())
    got = json.loads(json.dumps(want))
    assert want["worst_case"]["parameters"]["heading_bias"] == 0.0
    got["worst_case"]["parameters"]["heading_bias"] = 0.03
    assert differences(got, want) == []
    got["worst_case"]["parameters"]["heading_bias"] = float("nan")
    assert differences(got, want) != []
