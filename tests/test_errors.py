"""Bad input is one line and exit 2; a bug is a traceback and exit 1."""

import subprocess
import sys

import pytest

from robustvt import errors
from robustvt.study.schema import load_study


def run(code):
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)


BUG = """
import sys
import robustvt.analysis.constants as constants
def broken(*args, **kwargs):
    raise ValueError("an internal mistake")  # a ValueError that is no bad input
constants.analyse = broken
from robustvt.cli import main
sys.exit(main(["cm", "paper_static", "--samples", "100"]))
"""


def test_an_unexpected_error_shows_its_traceback_and_exits_1():
    done = run(BUG)
    assert done.returncode == 1
    assert "Traceback" in done.stderr and "an internal mistake" in done.stderr
    assert "robustvt: error:" not in done.stderr


def test_bad_input_through_the_same_path_is_one_line_and_exit_2():
    done = run(BUG.replace("constants.analyse = broken\n", "").replace('"100"', '"3"'))
    assert done.returncode == 2, done.stderr
    last = done.stderr.strip().splitlines()[-1]
    assert last.startswith("robustvt: error: ") and "analysis.samples" in last
    assert "Traceback" not in done.stderr


def test_a_study_error_is_an_input_error_and_a_value_error():
    with pytest.raises(errors.StudyError, match=r"gains\.alpha") as caught:
        load_study("paper_static", gains={"alpha": [0.1, -1.0, 0.1]})
    assert isinstance(caught.value, errors.InputError | ValueError)
    assert not issubclass(errors.Infeasible, ValueError)  # no design is no bad input
