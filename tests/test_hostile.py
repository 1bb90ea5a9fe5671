"""A hostile user's cases (issue 14): races, names as paths, hangs, overflow, bad types.

Each case is one the audit found; each must now end in one clean line with
exit code 2 (or a whole, finite result), never in a mix, a hang or a traceback.
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from robustvt.files import FolderLocked, check_finite, folder_lock, write_json
from robustvt.study.schema import folder_name, load_study

ROOT = Path(__file__).parent.parent

TINY_SWEEP = """
name = "{name}"
seed = {seed}
[simulation]
duration = 1.0
[sweep]
trials = {trials}
chunk = 4
analysis_samples = 200
"""


def robustvt(*args, cwd=None, timeout=300):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run(
        [sys.executable, "-m", "robustvt", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=timeout,
        env=env,
    )


def one_clean_line(run, *words):
    assert run.returncode == 2, (run.returncode, run.stderr)
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in run.stderr, run.stderr
    for word in words:
        assert word in lines[0], lines[0]
    return lines[0]


# --- 1. the lock of an output folder -------------------------------------------------


HOLD = """
import sys, time
from robustvt.files import folder_lock
with folder_lock(sys.argv[1]):
    print("held", flush=True)
    time.sleep(60)
"""


def _holder(folder):
    proc = subprocess.Popen(
        [sys.executable, "-c", HOLD, str(folder)],
        stdout=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    assert proc.stdout.readline().strip() == "held"
    return proc


def test_a_held_folder_is_refused_and_a_dead_holders_lock_is_taken_over(tmp_path):
    proc = _holder(tmp_path)
    try:
        with pytest.raises(FolderLocked, match=f"pid {proc.pid}"), folder_lock(tmp_path):
            pass
    finally:
        proc.send_signal(signal.SIGKILL)  # dies holding it: the lock file stays behind
        proc.wait()
        proc.stdout.close()
    assert (tmp_path / ".robustvt.lock").exists()
    with folder_lock(tmp_path):  # stale: its process is gone
        assert (tmp_path / ".robustvt.lock").read_text().startswith(f"{os.getpid()} ")
    assert not (tmp_path / ".robustvt.lock").exists()


def test_a_sweep_into_a_held_folder_writes_nothing(tmp_path):
    study = tmp_path / "s.toml"
    study.write_text(TINY_SWEEP.format(name="s", seed=1, trials=4))
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    proc = _holder(out)
    try:
        run = robustvt("sweep", str(study), "--out", str(out))
    finally:
        proc.kill()
        proc.wait()
        proc.stdout.close()
    one_clean_line(run, "out:", "in use")
    assert sorted(p.name for p in out.iterdir()) == [".robustvt.lock", "keep.txt"]


def test_two_sweeps_started_together_never_mix(tmp_path):
    out = tmp_path / "out"
    procs = []
    for seed in (1, 2):
        study = tmp_path / f"s{seed}.toml"
        study.write_text(TINY_SWEEP.format(name="s", seed=seed, trials=8))
        procs.append(
            subprocess.Popen(
                [sys.executable, "-m", "robustvt", "sweep", str(study), "--out", str(out)],
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
                env={**os.environ, "PYTHONPATH": str(ROOT)},
            )
        )
    results = [(p.wait(timeout=300), p.communicate()[1]) for p in procs]
    codes = sorted(code for code, _ in results)
    assert codes == [0, 2], results  # one wins; the other is refused (held, or done)
    seed = 1 if results[0][0] == 0 else 2
    manifest = json.loads((out / "manifest.json").read_text())
    summary = json.loads((out / "summary.json").read_text())
    assert manifest["seed"] == seed
    assert summary["provenance"]["seed_entropy"] == seed
    import pyarrow.parquet as pq

    table = pq.read_table(out / "trials.parquet")
    meta = json.loads(table.schema.metadata[b"robustvt"])
    assert meta["seed_entropy"] == seed and table.num_rows == 8
    assert sorted(table.column("trial").to_pylist()) == list(range(8))


def test_run_refuses_another_studys_folder_before_writing(tmp_path):
    from robustvt.pipeline import run_study

    # the old check took a prefix for the same study: seed 1 is a prefix of seed 12
    other = 'name = "a"\nseed = 12\n'
    out = tmp_path / "run"
    (out / "sweep").mkdir(parents=True)
    (out / "sweep" / "study.toml").write_text(
        other + "\n# robustvt run adds the gain axis: sweep.axes.gains = [[1, 1, 1]]\n"
    )
    write_json(out / "cm.json", {"C_M": 1.0, "provenance": {"study_text": other}})
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    with pytest.raises(ValueError, match="another study"):
        run_study(load_study('name = "a"\nseed = 1'), out)
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before


# --- 2. names are labels --------------------------------------------------------------


@pytest.mark.parametrize(
    "name", ["../../../../x", "/tmp/abs", "", ".", "..", "a/b", "a\\b", "\x00", "é" * 200]
)
def test_a_study_name_is_one_folder_under_the_root(tmp_path, name):
    folder = folder_name(name)
    assert folder and "/" not in folder and not folder.startswith(".")
    assert (tmp_path / folder).resolve().parent == tmp_path.resolve()


def test_a_sweep_named_as_a_path_stays_under_the_results_root(tmp_path):
    study = tmp_path / "s.toml"
    study.write_text(TINY_SWEEP.format(name="../../../../escaped", seed=1, trials=2))
    work = tmp_path / "work"
    work.mkdir()
    run = robustvt("sweep", str(study), cwd=work)
    assert run.returncode == 0, run.stderr
    made = [p for p in tmp_path.rglob("summary.json")]
    assert len(made) == 1
    assert made[0].parent.parent == work / "robustvt-results" / "sweep"


# --- 3. validation: types, magnitudes, memory, files ---------------------------------


@pytest.mark.parametrize(
    "text, field",
    [
        ("seed = true", "seed"),
        ('seed = "100"', "seed"),
        ("seed = 1e12", "seed"),
        ("[quantizer]\nlaw = 1", "quantizer.law"),
        ("[analysis]\nsamples = 1e12", "analysis.samples"),
        ("[analysis]\nsamples = 1000000000000", "analysis.samples"),
        ("[design]\nsamples = 1000000000000", "design.samples"),
        ("[sweep]\nanalysis_samples = 1000000000000", "sweep.analysis_samples"),
        ("[sweep]\ntrials = 1000000000000", "sweep.trials"),
        ("[analysis]\nstarts = 1000000000000", "analysis.starts"),
        ("[analysis]\neps = 1e-308", "analysis.eps"),
        ("[nominal]\nfx = 1e308", "nominal.fx"),
        ("[nominal]\nT = 1e-9", "nominal.T"),
        ("[uncertainty]\ndy = { abs = 1e308 }", "uncertainty.dy.abs"),
        ("[uncertainty]\nfx = { rel = 0.1, distribution = 'truncnorm', sigma = 1e300 }", "sigma"),
        ("[region]\nradius = 1e-308\nd_x = [20.0, 60.0]", "region.radius"),
        ("[simulation]\nsigma_min = 10.0", "simulation.sigma_min"),
        ("[gains]\nalpha = [1e308, 1.0, 1.0]", "gains.alpha"),
        ("name = 1979-05-27", "name"),
        ("a = " + "[" * 900 + "]" * 900, "nested too deeply"),
    ],
)
def test_bad_values_and_types_are_refused_by_field(text, field):
    with pytest.raises(ValueError, match=r"^study: ") as info:
        load_study(text + "\n")
    assert field in str(info.value) and "\n" not in str(info.value)


def test_memory_errors_say_how_much_memory(tmp_path):
    with pytest.raises(ValueError, match=r"analysis\.samples: .*GiB of memory"):
        load_study("[analysis]\nsamples = 1000000000000\n")


def test_a_fifo_a_device_and_a_huge_file_are_not_read(tmp_path):
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    big = tmp_path / "big.toml"
    big.write_text("# " + "x" * (1 << 21) + "\n")
    bad = tmp_path / "bad.toml"
    bad.write_bytes(b'name = "\xff"\n')
    for path, words in (
        (fifo, "not a regular file"),
        (Path("/dev/zero"), "not a regular file"),
        (big, "at most"),
        (bad, "not UTF-8"),
    ):
        with pytest.raises(ValueError, match=words) as info:
            load_study(path)
        assert str(path) in str(info.value)


@pytest.mark.parametrize(
    "args, field",
    [
        (["cm", "--samples", "1e12"], "--samples"),
        (["cm", "--samples", "1000000000000"], "analysis.samples"),
        (["cm", "--gains", "1e308,1,1"], "--gains"),
        (["cm", "--gains", "nan,1,1"], "--gains"),
        (["cm", "--eps", "1e-308"], "analysis.eps"),
        (["sweep", "--trials", "1000000000000"], "trials"),
        (["sweep", "--trials", "1e12"], "--trials"),
    ],
)
def test_cli_counts_and_gains_are_checked(tmp_path, capsys, args, field):
    from robustvt.cli import main

    study = str(ROOT / "studies" / "paper_static.toml")
    code = main([args[0], study, *args[1:], "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and field in err[0], err
    assert not (tmp_path / "o").exists()


def test_reproduce_with_a_tiny_period_is_refused(tmp_path, capsys):
    from robustvt.cli import main

    code = main(["reproduce", "exp1", "--param", "T=1e-9", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "T: must be within" in err[0], err


# --- 4. no hang: no valid state found once, before drawing ---------------------------


NO_VALID_STATE = {
    "outside the image": "[region]\nx_i = [500.0, 600.0]\ny_i = [-10.0, 10.0]\nd_x = [20.0, 60.0]",
    # tilted down 86 degrees, |sigma| < 0.9 wherever the target is in the image
    "singular": "[region]\nradius = 40.0\nd_x = [20.0, 60.0]\nphi = [1.5, 1.55]\n"
    "[simulation]\nsigma_min = 0.9\nduration = 1.0",
}


@pytest.mark.parametrize("kind", NO_VALID_STATE)
def test_a_sweep_over_a_region_without_valid_states_stops_in_one_line(tmp_path, kind):
    study = tmp_path / "s.toml"
    study.write_text(f"{NO_VALID_STATE[kind]}\n[sweep]\ntrials = 2\nanalysis_samples = 200\n")
    run = robustvt("sweep", str(study), "--out", str(tmp_path / "o"), timeout=120)
    one_clean_line(run, "region")
    assert not (tmp_path / "o").exists()


# --- 5. no non-finite number in any output -------------------------------------------


def test_a_non_finite_result_is_refused_by_name(tmp_path):
    with pytest.raises(ValueError, match=r"^cells\[1\]\.C_M: not finite"):
        write_json(tmp_path / "x.json", {"cells": [{"C_M": 1.0}, {"C_M": float("inf")}]})
    assert not list(tmp_path.iterdir())  # nothing, not even a temporary file
    check_finite({"a": [1.0, None, "x", 2]})  # None and text are fine
    with pytest.raises(ValueError, match="band"):
        check_finite({"band": np.array([1.0, np.nan])})


def test_a_sweep_whose_chunks_all_fail_says_so_in_one_line(tmp_path, monkeypatch):
    from robustvt.validation import montecarlo

    def broken(*args, **kwargs):
        raise RuntimeError("planted")

    monkeypatch.setattr(montecarlo, "run_chunk", broken)
    study = load_study(TINY_SWEEP.format(name="s", seed=1, trials=2))
    with pytest.raises(ValueError, match=r"every chunk failed .*planted"):
        montecarlo.run_sweep(study, tmp_path / "o")


# --- 8. temporary files never match a result's glob ----------------------------------


def test_a_partial_file_left_by_a_kill_is_not_picked_by_a_glob(tmp_path):
    from robustvt.files import atomic_path

    with atomic_path(tmp_path / "c0001.parquet") as tmp:
        tmp.write_bytes(b"partial")  # a SIGKILL here leaves this file behind
        assert tmp.exists() and list(tmp_path.glob("*.parquet")) == []
    assert list(tmp_path.glob("*.parquet")) == [tmp_path / "c0001.parquet"]


# --- 6. Ctrl-C -------------------------------------------------------------------------


def test_ctrl_c_says_what_is_whole_and_how_to_resume(tmp_path):
    study = tmp_path / "s.toml"
    # many chunks, so that the sweep is still running when the signal comes
    study.write_text(TINY_SWEEP.format(name="s", seed=1, trials=40000).replace("1.0", "20.0", 1))
    out = tmp_path / "o"
    proc = subprocess.Popen(
        [sys.executable, "-m", "robustvt", "sweep", str(study), "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        # a test runner's worker may ignore SIGINT, and an ignored signal stays ignored
        # across exec: give the sweep the terminal's default, as a user's shell does
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.time() + 240
    # interrupted once some chunks are whole, long before the 10,000th
    while time.time() < deadline and len(list(out.glob("chunks/*.parquet"))) < 3:
        time.sleep(0.05)
    assert proc.poll() is None, "the sweep ended before it could be interrupted"
    proc.send_signal(signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=120)
    finally:
        proc.kill()  # never left running, its pipes open, past a failure
        proc.communicate()
    assert proc.returncode == 130
    # the progress bar may have shown (a slow first chunk: kernels compiling); then one line
    lines = [ln for ln in err.strip().splitlines() if not ln.startswith("robustvt sweep:")]
    assert len(lines) == 1 and "Traceback" not in err, err
    assert "interrupted" in lines[0] and "--resume" in lines[0] and "whole" in lines[0]
    assert not (out / ".robustvt.lock").exists()


# --- 9. the API -------------------------------------------------------------------------

NOMINAL = {"fx": 294.0, "fy": 312.0, "W": 12.0, "dy": 5.0}


@pytest.mark.parametrize("dx", [0.0, 1e-200, 1e-320, -3.0])
def test_control_stops_where_det_b_vanishes_with_the_width(dx):
    from robustvt.model.controller import control

    u, stopped = control([[5.0, -3.0, dx]], [0.0], [0.0], [[0.0, 0.0, 0.0]], [1, 1, 1], **NOMINAL)
    assert stopped[0] and np.all(u == 0.0)
    u, stopped = control([[5.0, -3.0, 35.0]], [0.0], [0.0], [[0.0, 0.0, 0.0]], [1, 1, 1], **NOMINAL)
    assert not stopped[0] and np.all(np.isfinite(u)) and np.any(u != 0)


@pytest.mark.parametrize("alpha", [[np.nan, 1, 1], [0.0, 1, 1], [1, -1, 1], [1, 1, np.inf]])
def test_control_refuses_gains_that_are_not_positive_numbers(alpha):
    from robustvt.model.controller import control

    with pytest.raises(ValueError, match="gains"):
        control([[5.0, -3.0, 35.0]], [0.0], [0.0], [[0.0, 0.0, 0.0]], alpha, **NOMINAL)


def test_a_peak_keeps_a_nan_and_simulate_refuses_non_finite_truth():
    from robustvt.model.simulation import TrueParameters, _peak, simulate

    assert np.isnan(_peak(0.0, np.nan)) and np.isnan(_peak(np.nan, 5.0))
    assert _peak(1.0, 2.0) == 2.0 and _peak(2.0, 1.0) == 2.0
    with pytest.raises(ValueError, match=r"dy: .*finite"):
        simulate(TrueParameters(dy=np.nan), n_steps=5)
    with pytest.raises(ValueError, match="velocity_abs"):
        simulate(TrueParameters(velocity_abs=[0.0, np.inf, 0.0]), n_steps=5)


@pytest.mark.parametrize("true_D", [15.0, 30.0, 60.0])
def test_without_quantization_the_true_wheel_base_scales_the_turn_rate(true_D):
    """Wheel speeds v -+ w D^/2 from the controller's D^ = 30 cm turn the robot at
    (v_r - v_l) / D = w D^ / D: read from the plant's own heading, step by step."""
    from robustvt.model.simulation import TrueParameters, simulate

    T = 0.051
    result = simulate(TrueParameters(D=true_D), n_steps=60, quantizer=None)
    heading = result.pose[0, :, 2]
    w_command = result.command[0, :-1, 1]
    turn_rate = np.diff(heading) / T
    assert np.abs(w_command).max() > 0.01  # the robot does turn
    np.testing.assert_allclose(turn_rate, w_command * 30.0 / true_D, rtol=1e-9, atol=1e-12)


def test_an_undecodable_manifest_is_named(tmp_path):
    from robustvt.validation.montecarlo import prepare

    (tmp_path / "manifest.json").write_bytes(b"\xff\xfe{")
    with pytest.raises(ValueError, match=r"manifest\.json: not a manifest"):
        prepare(load_study(TINY_SWEEP.format(name="s", seed=1, trials=2)), tmp_path, resume=True)


def test_an_os_error_without_a_file_names_the_output(monkeypatch, capsys):
    from robustvt import cli

    def full(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(cli, "app", full)
    assert cli.main(["version"]) == 2
    assert capsys.readouterr().err == "robustvt: error: output: No space left on device\n"


@pytest.mark.parametrize(
    "axes, field",
    [
        ("wheel_step = [1e308]", "quantizer.wheel_step"),
        ("gain_scale = [1e300]", "gains.alpha"),
        ("uncertainty_scale = [1e6]", "uncertainty.scale"),
    ],
)
def test_sweep_axis_values_meet_the_same_magnitudes(axes, field):
    from robustvt.validation.montecarlo import cells

    with pytest.raises(ValueError, match=r"sweep\.axes: cell") as info:
        cells(load_study(f"[sweep.axes]\n{axes}\n"))
    assert field in str(info.value) and "\n" not in str(info.value)


def test_run_on_a_region_without_valid_states_leaves_no_file(tmp_path):
    from robustvt.pipeline import run_study

    study = load_study(NO_VALID_STATE["outside the image"] + "\n[analysis]\nsamples = 200\n")
    with pytest.raises(ValueError, match="region"):
        run_study(study, tmp_path / "run")
    assert not (tmp_path / "run").exists()
