"""`robustvt run`: the report's numbers are the individual commands' numbers."""

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

STUDIES = Path(__file__).parent.parent / "studies"


def small_theorem1(tmp_path):
    text = (STUDIES / "theorem1.toml").read_text()
    # the full 60 s: the prediction is an ultimate bound, and with gains of 0.06 1/s a
    # 12 s run is still in its transient, so certified cells would "miss" it
    for old, new in [
        ("[analysis]\nsamples = 100000", "[analysis]\nsamples = 5000"),
        ("eta = 0.02\nsamples = 100000", "eta = 0.02\nsamples = 5000"),
        ("trials = 200", "trials = 10"),
        ("analysis_samples = 20000", "analysis_samples = 2000"),
        ("uncertainty_scale = [0.5, 1.0, 1.5, 2.0, 3.0]", "uncertainty_scale = [0.5, 2.0]"),
        ("law = [true, false]", "law = [true]"),
    ]:
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / "small.toml"
    path.write_text(text)
    return path


def robustvt(*args):
    run = subprocess.run([sys.executable, "-m", "robustvt", *args], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    return run.stdout


def untimed(value):
    """value without its wall-clock timings (keys named seconds), recursively."""
    if isinstance(value, dict):
        return {k: untimed(v) for k, v in value.items() if k != "seconds"}
    if isinstance(value, list):
        return [untimed(v) for v in value]
    return value


@pytest.mark.slow
@pytest.mark.xfail(
    strict=False,
    reason="issues 21/23, open: run's design now takes the worlds its stages found, gains does not",
)
def test_report_matches_the_individual_commands(tmp_path):
    study = small_theorem1(tmp_path)
    # a budget that cuts nothing: every stage as its own command makes it
    robustvt("run", str(study), "--out", str(tmp_path / "run"), "--budget", "5000")
    report = json.loads((tmp_path / "run" / "report.json").read_text())
    cm = json.loads(robustvt("cm", str(study), "--json", "--prove", "--budget", "5000"))
    for key in ("C_M", "C_M_sampled", "C_M_sym", "C_N", "margin", "C_M_upper", "excess_upper"):
        assert report["cm"][key] == cm[key], key
    gains = json.loads(robustvt("gains", str(study), "--json", "--no-pareto"))
    # run's design holds its gains to the worlds its stages found too (issue 23): the
    # same design as the command's where none joined, else one that meets more points
    if not report["gains"].get("worlds_added"):
        assert report["gains"]["gains"] == gains["gains"]
        assert report["gains"]["check"]["C_M"] == gains["check"]["C_M"]
    else:
        assert report["gains"]["eta"] == gains["eta"]  # min-gain: the required rate
        assert sum(report["gains"]["gains"]) >= sum(gains["gains"]) * (1 - 1e-9)
    assert report["designed_verdict"]["evidence"] in ("proved", "refuted", "found")
    assert [s["name"] for s in report["stages"]][:3] == ["kernels", "verdict", "design"]
    assert not any(s["cut"] for s in report["stages"])
    sweep = json.loads(robustvt("sweep", str(study), "--json", "--out", str(tmp_path / "sweep")))
    own = report["own_gains"]
    mine = [r for r in report["sweep"]["cells"] if r["values"]["gains"] == own]
    assert len(mine) == len(sweep["cells"]) == 2
    for a, b in zip(mine, sweep["cells"], strict=True):
        assert {k: v for k, v in a["values"].items() if k != "gains"} == b["values"]
        for key in ("successes", "band_max", "band_median", "lost"):
            assert a[key] == b[key], key
    html = (tmp_path / "run" / "report.html").read_text()
    assert html.count("data:image/png;base64,") >= 5
    md = (tmp_path / "run" / "report.md").read_text()
    for heading in (
        "## What is proved, and what is found",
        "## Designed gains",
        "## What the sweep observed",
        "## The bracket: proved, certified, not broken, broken",
        "## Where the analysis and the sweep agree and disagree",
    ):
        assert heading in md
    assert report["findings"]
    # the bracket walks the sweep's scales; its certified column is the sweep's prediction
    b = report["bracket"]
    assert [e["scale"] for e in b["trials"]] == [0.5, 2.0] and set(b["proved"]) == {
        "theorem1",
        "decay",
    }
    for e in b["trials"]:
        cell = next(r for r in mine if r["values"]["uncertainty_scale"] == e["scale"])
        assert e["certified"] == cell["prediction"]["certified"]
        assert e["falsify"]["budget"] == 200 and e["falsify"]["simulations"] <= 200
    assert (tmp_path / "run" / "bracket" / "bracket.png").exists()
    if b["broken"][1] is not None:
        assert Path(b["counterexample_path"]).exists()
    # the report holds its own claims to the sweep: every trial of a certified cell meets
    # the prediction, and it says so, with no disagreement
    certified = [r for r in report["sweep"]["cells"] if r["prediction"]["certified"]]
    assert certified and all(r["successes"] == r["trials"] for r in certified)
    assert not any(f.startswith("Disagreement") for f in report["findings"])
    # a second run into the folder is the same report; another study's run is refused
    robustvt("run", str(study), "--out", str(tmp_path / "run"), "--budget", "5000")
    again = json.loads((tmp_path / "run" / "report.json").read_text())
    assert untimed(again["cm"]) == untimed(report["cm"])  # wall time is not a result
    assert again["sweep"]["cells"] == report["sweep"]["cells"]
    other = tmp_path / "other.toml"
    other.write_text(study.read_text().replace("seed = 20261214", "seed = 7"))
    before = (tmp_path / "run" / "cm.json").read_text()
    refused = subprocess.run(
        [sys.executable, "-m", "robustvt", "run", str(other), "--out", str(tmp_path / "run")],
        capture_output=True,
        text=True,
    )
    assert refused.returncode == 2 and "another study" in refused.stderr
    assert (tmp_path / "run" / "cm.json").read_text() == before


@given(st.floats(min_value=-1e12, max_value=1e12, allow_nan=False, allow_subnormal=False))
def test_an_upper_bound_is_written_rounded_up(x):
    """The text never shows a bound below the one proved: the decimal written is at or
    above x, and the 4-digit decimal one step below it is under x."""
    from fractions import Fraction

    from robustvt.output.text.numbers import upper

    text = upper(x)
    assert Fraction(text) >= Fraction(x)
    if x != 0:
        step = Fraction(10) ** (math.floor(math.log10(abs(float(text)))) - 3)
        assert Fraction(text) - step < Fraction(x)


def test_an_upper_bound_shows_the_digits_that_keep_it_below_its_limit():
    from robustvt.output.text.numbers import upper

    assert upper(14.99981, below=15.0) == "14.9999" and upper(14.62, below=15.0) == "14.62"
    assert upper(0.136512) == "0.1366" and upper(16.0, below=15.0) == "16"
