"""Sweep failures explained: by kind, adding up, with a warning when runs are too short."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from robustvt.output.text.sweep import slow_words
from robustvt.validation.montecarlo import cell_label, failure_kinds, slow_convergence

STUDIES = Path(__file__).parent.parent / "studies"


def frame(rows):
    return pd.DataFrame(
        {
            "lost": [r[0] for r in rows],
            "singular_stops": [r[1] for r in rows],
            "envelope": [np.array(r[2], dtype=float) for r in rows],
            "t_converge": [r[3] for r in rows],
        }
    )


def test_each_failure_is_counted_once_by_its_kind():
    trials = frame(
        [
            (False, 0, [10, 5, 1, 0.1], 3.0),  # succeeded: not a failure
            (True, 0, [10, 20, np.nan, np.nan], np.nan),  # lost
            (True, 3, [10, 20, np.nan, np.nan], np.nan),  # lost and stopped: lost first
            (False, 2, [10, 9, 8, 8], np.nan),  # singular stop
            (False, 0, [10, 8, 6, 4], np.nan),  # 4 < 0.8 * 6: still falling at the end
            (False, 0, [10, 5, 3, 3], np.nan),  # settled at 3 px above the bound
            (False, 0, [10, 3, 2, 2.9], np.nan),  # up again at the end: oscillating
        ]
    )
    success = [True, False, False, False, False, False, False]
    kinds = failure_kinds(trials, success, band_fraction=0.5)
    assert kinds == {"lost": 2, "singular_stop": 1, "not_converged": 1, "band_above_bound": 2}


def test_slow_convergence_warns_above_80_percent_of_the_duration():
    quick = frame([(False, 0, [1, 0], t) for t in (10.0, 20.0, 30.0)])
    slow = frame([(False, 0, [1, 0], t) for t in (10.0, 50.0, np.nan)])  # median 50 > 48
    assert slow_convergence(quick, 60.0) is None
    assert "50 s" in slow_words(slow_convergence(slow, 60.0))


def test_a_cell_without_axes_has_a_label():
    assert cell_label({})
    assert cell_label({"law": True}) == "law = True"


def test_a_too_short_sweep_says_why_its_trials_failed(tmp_path):
    text = (STUDIES / "paper_static.toml").read_text().replace(
        "duration = 60.0", "duration = 4.0"
    ) + "\n[sweep]\ntrials = 20\nanalysis_samples = 2000\n"
    (tmp_path / "short.toml").write_text(text)
    run = subprocess.run(
        [sys.executable, "-m", "robustvt", "sweep", "short.toml", "--out", "out"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert run.returncode == 0, run.stderr
    (row,) = json.loads((tmp_path / "out" / "summary.json").read_text())["cells"]
    failed = row["trials"] - row["successes"]
    assert failed > 0  # 4 s is far too short for gains of 1/16 1/s
    assert sum(row["failure_kinds"].values()) == failed
    assert row["warnings"] and "duration" in row["warnings"][0]
    line = next(x for x in run.stdout.splitlines() if "success" in x)
    assert line.lstrip().startswith("every trial") and "failed:" in line
    assert "warning: median convergence time" in run.stdout


def test_a_wrong_scheduler_address_names_the_option(tmp_path):
    text = (STUDIES / "paper_static.toml").read_text() + "\n[sweep]\ntrials = 2\n"
    (tmp_path / "s.toml").write_text(text)
    run = subprocess.run(
        [sys.executable, "-m", "robustvt", "sweep", "s.toml", "--scheduler", "tcp://127.0.0.1:9"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert run.returncode == 2
    errors = [x for x in run.stderr.splitlines() if x.startswith("robustvt: error")]
    assert len(errors) == 1 and "--scheduler" in errors[0] and "Traceback" not in run.stderr
