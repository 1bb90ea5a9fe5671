"""The command line: outputs, and one-line errors with exit code 2."""

import json
import subprocess
import sys

import pytest


def robustvt(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "robustvt", *args], capture_output=True, text=True, cwd=cwd
    )


def test_reproduce_writes_the_summary_and_figures(tmp_path):
    run = robustvt("reproduce", "--out", str(tmp_path))
    assert run.returncode == 0, run.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert set(summary["exp1"]) == {"without_law", "with_law", "theory"}
    assert set(summary["exp2"]) == {"small_gains", "large_gains"}
    for runs in (summary["exp1"], summary["exp2"]):
        for entry in runs.values():
            assert len(entry["final_error"]) == 3 and len(entry["band"]) == 3
            assert isinstance(entry["converged"], bool) and isinstance(entry["lost"], bool)
    assert max(abs(x) for x in summary["exp1"]["with_law"]["final_error"]) < 1.0
    assert summary["provenance"]["versions"]["numpy"]
    for name in ("exp1_without_law", "exp1_with_law", "exp2_small_gains", "exp2_large_gains"):
        assert (tmp_path / f"{name}.png").read_bytes()[:4] == b"\x89PNG"
    assert str(tmp_path / "exp1_with_law.png") in run.stdout


@pytest.mark.parametrize(
    "args, field",
    [
        (["reproduce", "exp3"], "experiment"),
        (["reproduce", "exp1", "--param", "fx=-294"], "fx"),
        (["reproduce", "exp1", "--param", "W=0"], "W"),
        (["reproduce", "exp1", "--param", "wheel_step=0"], "wheel_step"),
        (["reproduce", "exp1", "--param", "fy=nan"], "fy"),
        (["reproduce", "exp1", "--param", "tilt_range=0.5,-0.5"], "tilt_range"),
        (["reproduce", "exp1", "--param", "tilt_range=0.5,0.5"], "tilt_range"),
        (["reproduce", "exp1", "--param", "zoom=2"], "--param"),
        (["reproduce", "--no-such-option"], "--no-such-option"),
    ],
)
def test_bad_input_is_one_line_with_exit_code_2(tmp_path, args, field):
    (tmp_path / "summary.json").write_text("{}")
    run = robustvt(*args, "--out", str(tmp_path))
    assert run.returncode == 2
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and field in lines[0] and "Traceback" not in run.stderr
    assert (tmp_path / "summary.json").read_text() == "{}"  # nothing lost
