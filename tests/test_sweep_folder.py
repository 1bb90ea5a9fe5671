"""A sweep's folder across kills, code versions and full disks (issues 27 and 28).

- A resumed sweep never mixes two codes: a folder another robustvt (version or
  sources) made is refused in one line naming both, unless ``--allow-code-change``,
  which reruns its chunks.
- A finished or resumed command leaves no temporary file, whatever point a kill hit.
- The summary's analyses are kept in the folder: a resume does not make them again.
- A full disk names the file it could not write.
"""

import errno
import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from robustvt import SOURCES, __version__
from robustvt.cli import main
from robustvt.errors import InputError
from robustvt.files import atomic_path, is_temporary, remove_temporaries, write_json
from robustvt.study.schema import load_study
from robustvt.validation import montecarlo

ROOT = Path(__file__).parent.parent

TINY = """
name = "tiny"
seed = 11
[simulation]
duration = 1.0
[sweep]
trials = 6
chunk = 2
analysis_samples = 200
[sweep.axes]
law = [true, false]
"""

OTHER = {"version": "0.0.9", "sources": "0123456789abcdef"}


@pytest.fixture
def study(tmp_path):
    path = tmp_path / "tiny.toml"
    path.write_text(TINY)
    return path


def _chunks(folder):
    return sorted((folder / "chunks").glob("*.parquet"))


def _codes(folder):
    return [montecarlo._chunk_code(p) for p in _chunks(folder)]


def same_trials(a: Path, b: Path) -> bool:
    """Two trials.parquet hold the same rows, value for value (NaN where NaN)."""
    a, b = pq.read_table(a), pq.read_table(b)
    assert a.column_names == b.column_names
    for name in a.column_names:
        x, y = (np.stack(t[name].to_numpy(zero_copy_only=False)) for t in (a, b))
        np.testing.assert_array_equal(x, y, err_msg=name)
    return True


def _other_code(monkeypatch):
    """The sweep made by another robustvt: its code() says so, in manifest and chunks."""
    monkeypatch.setattr(montecarlo, "code", lambda: dict(OTHER))


def test_the_manifest_and_the_chunks_record_the_code(tmp_path, study):
    out = tmp_path / "out"
    montecarlo.run_sweep(load_study(study), out)
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["code"] == {"version": __version__, "sources": SOURCES}
    assert _codes(out) == [manifest["code"]] * 6  # 2 cells x 3 chunks


def test_a_resume_with_other_code_is_refused_naming_both_and_the_flag_reruns_it(
    tmp_path, study, monkeypatch, capsys
):
    out = tmp_path / "out"
    straight = tmp_path / "straight"
    assert main(["sweep", str(study), "--out", str(straight), "--json"]) == 0
    capsys.readouterr()
    with monkeypatch.context() as m:  # an interrupted sweep of another code: 3 chunks of 6
        _other_code(m)
        montecarlo.run_sweep(load_study(study), out)
    for path in _chunks(out)[3:]:
        path.unlink()
    assert main(["sweep", str(study), "--out", str(out), "--resume"]) == 2
    line = capsys.readouterr().err.strip()
    assert len(line.splitlines()) == 1
    assert line == (
        f"robustvt: error: out: {out} was swept by robustvt 0.0.9 (sources 0123456789abcdef), "
        f"this is robustvt {__version__} (sources {SOURCES}): resume refused, its trials "
        "would mix two codes; --resume --allow-code-change reruns its 3 chunk(s) with this code "
        "(robustvt run: --allow-code-change)"
    )
    assert _codes(out) == [OTHER] * 3  # refused before anything was written
    args = ["sweep", str(study), "--out", str(out), "--resume", "--allow-code-change"]
    assert main([*args, "--json"]) == 0
    capsys.readouterr()
    assert _codes(out) == [montecarlo.code()] * 6  # the old chunks rerun, the rest run
    assert same_trials(out / "trials.parquet", straight / "trials.parquet")
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["code"] == montecarlo.code()


def test_a_folder_left_half_rerun_is_still_refused(tmp_path, study, monkeypatch):
    """The manifest says this code, one chunk says another (a rerun killed half way)."""
    out = tmp_path / "out"
    montecarlo.run_sweep(load_study(study), out)
    first = _chunks(out)[0]
    table = pq.read_table(first)
    meta = json.loads(table.schema.metadata[b"robustvt"]) | {"code": OTHER}
    montecarlo._write_parquet(table, first, meta)
    with pytest.raises(InputError, match=r"swept by robustvt 0\.0\.9 .* reruns its 1 chunk"):
        montecarlo.run_sweep(load_study(study), out, resume=True)
    montecarlo.run_sweep(load_study(study), out, resume=True, allow_code_change=True)
    assert _codes(out) == [montecarlo.code()] * 6


def test_allow_code_change_needs_resume(study, capsys):
    assert main(["sweep", str(study), "--allow-code-change"]) == 2
    assert "--allow-code-change: only with --resume" in capsys.readouterr().err


def test_the_summary_is_not_analysed_again_on_resume(tmp_path, study, monkeypatch):
    out = tmp_path / "out"
    first = montecarlo.run_sweep(load_study(study), out).to_dict()
    kept = sorted((out / "predictions").glob("*.json"))
    assert len(kept) == 1  # law on and off: one analysis (the same gains and box)

    def no_analysis(*args, **kwargs):
        raise AssertionError("analysed again")

    monkeypatch.setattr(montecarlo, "analyse", no_analysis)
    again = montecarlo.run_sweep(load_study(study), out, resume=True).to_dict()
    assert again["cells"] == first["cells"]


def test_temporaries_a_kill_left_are_gone_after_the_resume(tmp_path, study):
    out = tmp_path / "out"
    montecarlo.run_sweep(load_study(study), out)
    left = [
        out / "chunks" / ".c0000_t0000000.parquet.k1ll3d.tmp",
        out / ".summary.json.x8y2.tmp",
        out / ".success.png.a1b2c3.tmp",
    ]
    for path in left:
        path.write_bytes(b"partial")
    keep = out / "notes.tmp"  # not one of atomic_path's: left alone
    keep.write_text("mine")
    montecarlo.run_sweep(load_study(study), out, resume=True)
    assert not any(p.exists() for p in left) and keep.exists()
    assert not [p for p in out.rglob("*") if is_temporary(p)]


def test_remove_temporaries_takes_only_atomic_paths_own(tmp_path):
    with atomic_path(tmp_path / "a.json") as tmp:
        name = tmp.name
    assert is_temporary(name) and not is_temporary("a.tmp") and not is_temporary(".a.tmp")
    (tmp_path / name).write_text("x")
    assert remove_temporaries(tmp_path) == [tmp_path / name]


def _sweep_process(study, out, *extra):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.Popen(
        [sys.executable, "-m", "robustvt", "sweep", str(study), "--out", str(out), *extra],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,  # a pipe nobody reads would be left open (ResourceWarning)
        env=env,
    )


@pytest.mark.slow
def test_a_sweep_killed_at_random_points_resumes_whole_and_clean(tmp_path):
    """SIGKILL a chunk-per-trial sweep at random moments while it writes, three times; the
    resumed folder has no temporary file and the trials of a straight run."""
    study = tmp_path / "kill.toml"
    study.write_text(TINY.replace("trials = 6\nchunk = 2", "trials = 40\nchunk = 1"))
    out, straight = tmp_path / "out", tmp_path / "straight"
    assert _sweep_process(study, straight).wait(timeout=600) == 0
    rng = random.Random(20261217)
    kills = 0
    for _ in range(3):
        proc = _sweep_process(study, out, "--resume")
        start = len(_chunks(out)) if (out / "chunks").exists() else 0
        deadline = time.monotonic() + 300
        while len(_chunks(out)) <= start and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)  # until it writes chunks: the kill then lands among writes
        time.sleep(rng.uniform(0.0, 0.5))
        if proc.poll() is None:
            proc.send_signal(signal.SIGKILL)
            kills += 1
        proc.wait(timeout=60)
    assert kills >= 1
    assert _sweep_process(study, out, "--resume").wait(timeout=600) == 0
    assert not [p for p in out.rglob("*") if p.name.endswith(".tmp")]
    assert same_trials(out / "trials.parquet", straight / "trials.parquet")


def test_a_full_disk_names_the_file(tmp_path, study, monkeypatch, capsys):
    """ENOSPC raised with no file name (as a full disk's writes often are): the line names
    the chunk being written, exit 2."""
    real = montecarlo.pq.write_table

    def full(table, where, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(montecarlo.pq, "write_table", full)
    out = tmp_path / "out"
    assert main(["sweep", str(study), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    chunk = out / "chunks" / "c0000_t0000000.parquet"
    assert err == f"robustvt: error: {chunk}: No space left on device"
    monkeypatch.setattr(montecarlo.pq, "write_table", real)

    def full_text(self, *args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(Path, "write_text", full_text)
    with pytest.raises(OSError) as caught:
        write_json(tmp_path / "summary.json", {"a": 1})
    assert caught.value.filename == str(tmp_path / "summary.json")
    assert caught.value.errno == errno.ENOSPC
    assert not [p for p in tmp_path.iterdir() if is_temporary(p)]


TWO_BOXES = TINY.replace(
    "law = [true, false]", "uncertainty_scale = [0.5, 1.0, 1.5]\nlaw = [true, false]"
)


def test_predictions_shared_with_a_second_process_give_the_same_summary(tmp_path):
    """Half the distinct predictions made elsewhere (here: in the wait) and read back: the
    same summary as one process makes, and each of the other half made by this one."""
    study = load_study(TWO_BOXES)
    alone = montecarlo.run_sweep(study, tmp_path / "alone").to_dict()
    assert len(montecarlo.distinct_predictions(study)) == 3
    out, made = tmp_path / "shared", []
    real = montecarlo.analyse

    def counted(cstudy, **kwargs):
        made.append(cstudy.uncertainty.scale)
        return real(cstudy, **kwargs)

    def other_process():
        assert made == [0.5, 1.5]  # this process's share first: predictions 0 and 2
        montecarlo.store_predictions(study, out, 1, 2)
        assert made == [0.5, 1.5, 1.0]  # the other's: prediction 1, into the folder

    montecarlo.analyse = counted
    try:
        shared = montecarlo.run_sweep(study, out, share=(2, other_process)).to_dict()
    finally:
        montecarlo.analyse = real
    assert len(made) == 3  # each once: none made again after the other's share
    assert shared["cells"] == alone["cells"]


def test_no_second_process_for_one_prediction(study):
    from robustvt.pipeline import _second_share

    assert _second_share(load_study(study), "unused") is None  # law on and off: one analysis


def test_a_run_makes_its_sweep_again_where_an_earlier_run_made_it_of_another_size(tmp_path, study):
    """`robustvt run` twice: the second run's share fits another number of trials than the
    first's, so the folder holds a sweep a resume would refuse; the run makes it again."""
    from robustvt import pipeline

    spec = load_study(study)
    settings = pipeline.RunSettings(None, None, None, 16, 600.0, True, None)
    out = tmp_path / "run"
    notes = []
    for per_trial in (1e9, 1e-9):  # first a share of 4 trials a cell, then all 6
        budget = pipeline.Budget(600.0, ["sweep"])
        with budget.stage("sweep") as st:
            own = list(spec.gains.values())
            sweep = pipeline._sweep_within(spec, out, st, own, None, (per_trial, 1e-9), settings)
        notes.append(budget.records[0].note)
    assert json.loads((out / "sweep" / "manifest.json").read_text())["trials"] == 6
    assert all(cell.trials == 6 for cell in sweep.cells)
    assert "made again" not in notes[0] and "made again" in notes[1]
