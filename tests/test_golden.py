"""The shipped studies' cm.json, gains.json and summary.json, held to the golden files.

The golden files hold what these commands printed before the results became
typed dataclasses; a refactor must leave every number and word in place.
Floats compare within 1e-9 relative, for another machine's compiled loops
(FMA, vector width); ``ROBUSTVT_GOLDEN_EXACT=1`` asks for the last digit.
"""

import json
import os
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent / "golden"))
from commands import COMMANDS, HERE, differences, run

RTOL = 0.0 if os.environ.get("ROBUSTVT_GOLDEN_EXACT") else 1e-9


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_the_json_is_the_golden_one(name, tmp_path):
    want = json.loads((HERE / name).read_text())
    got = run(COMMANDS[name], tmp_path)
    assert differences(got, want, rtol=RTOL) == []


def test_a_changed_number_is_a_difference():
    want = json.loads((HERE / "paper_static.cm.json").read_text())
    got = json.loads(json.dumps(want))
    got["C_M"] *= 1 + 1e-6
    got["verdict"]["status"] = "proved"
    assert differences(got, want, rtol=1e-9) == [
        f"/C_M: {got['C_M']!r} != {want['C_M']!r}",
        "/verdict/status: 'proved' != 'refuted'",
    ]
