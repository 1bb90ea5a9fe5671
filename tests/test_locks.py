"""Issue 25: every command that writes holds its folder; a second one into it is refused.

A child process holds the folder (as a running command would) and each writing
command is started into it: it must end in one line naming the folder, exit
code 2, having written nothing. Then two `falsify` runs into one folder, started
together: one writes, the other is refused (the last writer no longer wins).
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from robustvt.cli import main

ROOT = Path(__file__).parent.parent

TINY = """
name = "tiny"
seed = 1
[uncertainty]
fx = { rel = 0.05 }
[simulation]
duration = 1.0
[analysis]
samples = 200
starts = 0
prove_boxes = 0
[design]
samples = 200
[sweep]
trials = 2
chunk = 2
analysis_samples = 200
"""

HOLD = """
import sys, time
from robustvt.files import folder_lock
with folder_lock(sys.argv[1]):
    print("held", flush=True)
    time.sleep(120)
"""


@pytest.fixture
def held(tmp_path):
    """A folder held by another process, as a running command holds it."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    proc = subprocess.Popen(
        [sys.executable, "-c", HOLD, str(out)],
        stdout=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    assert proc.stdout.readline().strip() == "held"
    yield out
    proc.kill()
    proc.wait()
    proc.stdout.close()


def _commands(study, out):
    s, o = str(study), str(out)
    return {
        "reproduce": ["reproduce", "exp1", "--out", o],
        "cm": ["cm", s, "--out", o, "--no-advice"],
        "gains": ["gains", s, "--out", o, "--no-pareto", "--no-advice"],
        "sweep": ["sweep", s, "--out", o],
        "falsify": ["falsify", s, "--budget", "8", "--out", o],
        "falsify --bracket": [
            "falsify",
            s,
            "--bracket",
            "uncertainty_scale",
            "--budget",
            "8",
            "--steps",
            "0",
            "--out",
            o,
        ],
        "run": ["run", s, "--out", o],
        "studies copy": ["studies", "copy", "paper_static", str(out / "copy.toml")],
    }


@pytest.mark.parametrize("name", list(_commands(Path("s"), Path("o"))))
def test_every_writing_command_is_refused_by_a_held_folder(name, held, tmp_path, capsys):
    study = tmp_path / "tiny.toml"
    study.write_text(TINY)
    code = main(_commands(study, held)[name])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2, (name, err)
    assert len(err) == 1 and "is in use by another robustvt command" in err[0], err
    assert sorted(p.name for p in held.iterdir()) == [".robustvt.lock", "keep.txt"]


@pytest.mark.slow
def test_two_falsify_into_one_folder_never_both_write(tmp_path):
    study = tmp_path / "tiny.toml"
    study.write_text(TINY)
    out = tmp_path / "out"
    command = [sys.executable, "-m", "robustvt", "falsify", str(study), "--budget", "400",
               "--out", str(out)]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    procs = [
        subprocess.Popen(
            command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env
        )
        for _ in range(2)
    ]
    results = [(p.wait(timeout=600), p.communicate()[1]) for p in procs]
    codes = sorted(code for code, _ in results)
    refused = [err for code, err in results if code == 2]
    # one writes; the other is refused while the first holds the folder, or, started after
    # it finished, writes alone (waiting is allowed, both writing at once never)
    assert codes in ([0, 2], [0, 0]), results
    if codes == [0, 2]:
        assert "is in use by another robustvt command" in refused[0]
    assert (out / "falsify.json").exists() and not list(out.glob(".*.tmp"))
