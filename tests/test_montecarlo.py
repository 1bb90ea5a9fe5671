"""Monte-Carlo sweeps: reproducible across workers and chunks, resumable, honest."""

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.stats import binomtest

from robustvt.output.text.records import sweep_json
from robustvt.pipeline import run_sweep_stage
from robustvt.study.schema import load_study
from robustvt.validation import montecarlo
from robustvt.validation.montecarlo import clopper_pearson, run_sweep

STUDIES = Path(__file__).parent.parent / "studies"

SMALL = (
    (STUDIES / "theorem1_sweep.toml")
    .read_text()
    .replace("duration = 60.0", "duration = 12.0")
    .replace(
        "uncertainty_scale = [0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0]\nlaw = [true, false]",
        "uncertainty_scale = [0.5, 2.0]\nlaw = [true]",
    )
    .replace("analysis_samples = 20000", "analysis_samples = 2000")
)


def small_study(tmp_path, text=SMALL, name="small.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def trials_of(out):
    return pd.read_parquet(Path(out) / "trials.parquet")


@pytest.mark.slow
def test_same_results_in_process_on_dask_and_with_another_chunk(tmp_path):
    study = load_study(small_study(tmp_path))
    run_sweep(study, tmp_path / "a", trials=12, chunk=5)
    run_sweep(study, tmp_path / "b", trials=12, chunk=3)
    run_sweep(study, tmp_path / "c", trials=12, chunk=4, workers=2)
    a = trials_of(tmp_path / "a")
    assert len(a) == 24 and a["cell"].nunique() == 2
    pd.testing.assert_frame_equal(a, trials_of(tmp_path / "b"), check_exact=True)
    pd.testing.assert_frame_equal(a, trials_of(tmp_path / "c"), check_exact=True)
    # more trials extend the same trials: trial i depends on its seed alone
    run_sweep(study, tmp_path / "d", trials=15, chunk=5)
    d = trials_of(tmp_path / "d")
    pd.testing.assert_frame_equal(d[d["trial"] < 12].reset_index(drop=True), a, check_exact=True)


NOISY = (
    SMALL.replace("duration = 12.0", "duration = 3.0")
    .replace("[simulation]", "[simulation]\nnoise = 0.7")
    .replace("[sweep]\n", "[robot]\nlatency = [0, 2]\ndropout = 0.3\n\n[sweep]\n", 1)
)


@pytest.mark.slow  # six sweeps, two of them on a Dask cluster
def test_noise_dropout_and_latency_do_not_depend_on_chunks_or_workers(tmp_path, monkeypatch):
    """Chunks of 1, 7 and the default (100: one chunk a cell), in process and on 2
    workers: the same trials.parquet row for row, every world drawn from its trial's
    seed alone, its noise, lost frames and latency included."""
    real, analysed = montecarlo._prediction, {}

    def once(study, values, cache, *args, **kwargs):  # the analysis, once a cell for all runs
        key = json.dumps(values, sort_keys=True)
        analysed[key] = analysed.get(key) or real(study, values, cache, *args, **kwargs)
        return analysed[key]

    monkeypatch.setattr(montecarlo, "_prediction", once)
    study = load_study(small_study(tmp_path, NOISY))
    assert study.simulation.noise > 0 and study.robot.dropout > 0 and study.sweep.chunk == 100
    first = None
    for workers in (None, 2):
        for chunk in (1, 7, None):
            out = tmp_path / f"c{chunk}-w{workers}"
            run_sweep(study, out, trials=9, chunk=chunk, workers=workers)
            table = trials_of(out)
            if first is None:
                first = table
                assert len(first) == 18 and first["cell"].nunique() == 2
                # what could depend on the chunk is really drawn, and differs across trials
                assert first["dropped_frames"].gt(0).any() and first["latency"].nunique() > 1
                assert first["band_x"].nunique() == len(first)
            pd.testing.assert_frame_equal(table, first, check_exact=True, obj=f"{chunk}, {workers}")


@pytest.mark.slow
def test_killed_sweep_resumes_to_the_same_results(tmp_path):
    path = small_study(tmp_path)
    cmd = [sys.executable, "-m", "robustvt", "sweep", str(path), "--trials", "60", "--chunk", "1"]
    straight = subprocess.run([*cmd, "--out", str(tmp_path / "straight")], capture_output=True)
    assert straight.returncode == 0, straight.stderr
    out = tmp_path / "killed"
    proc = subprocess.Popen(
        [*cmd, "--out", str(out)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    deadline = time.time() + 120
    while time.time() < deadline and len(list((out / "chunks").glob("*.parquet"))) < 5:
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL
    done = len(list((out / "chunks").glob("*.parquet")))
    assert 5 <= done < 120 and not (out / "trials.parquet").exists()
    resumed = subprocess.run([*cmd, "--out", str(out), "--resume"], capture_output=True)
    assert resumed.returncode == 0, resumed.stderr
    pd.testing.assert_frame_equal(
        trials_of(out), trials_of(tmp_path / "straight"), check_exact=True
    )


def test_changed_study_refuses_to_resume(tmp_path):
    path = small_study(tmp_path)
    run_sweep_stage(load_study(path), tmp_path / "out", trials=4, chunk=2)
    before = (tmp_path / "out" / "summary.json").read_text()
    changed = small_study(
        tmp_path,
        SMALL.replace("tilt_bias = { abs = 0.03 }", "tilt_bias = { abs = 0.04 }"),
        "changed.toml",
    )
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "robustvt",
            "sweep",
            str(changed),
            "--trials",
            "4",
            "--chunk",
            "2",
            "--out",
            str(tmp_path / "out"),
            "--resume",
        ],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 2 and "study text changed" in run.stderr
    assert len(run.stderr.strip().splitlines()) == 1
    assert (tmp_path / "out" / "summary.json").read_text() == before


def test_cells_differing_in_gains_share_their_trials(tmp_path):
    text = SMALL.replace("law = [true]", "law = [true]\ngains = ['paper_small', 'paper_large']")
    run_sweep(load_study(small_study(tmp_path, text)), tmp_path / "out", trials=5, chunk=5)
    t = trials_of(tmp_path / "out")
    drawn = ["fx", "fy", "W", "dy", "D", "tilt_bias", "x_i0", "y_i0", "d_x0", "phi0", "theta0"]
    small = t[t["axis_gains"] == "paper_small"].sort_values(["axis_uncertainty_scale", "trial"])
    large = t[t["axis_gains"] == "paper_large"].sort_values(["axis_uncertainty_scale", "trial"])
    np.testing.assert_array_equal(small[drawn].to_numpy(), large[drawn].to_numpy())
    assert not np.array_equal(small["band_x"].to_numpy(), large["band_x"].to_numpy())


def test_clopper_pearson_agrees_with_binomtest():
    for n in (1, 7, 50, 333):
        for k in sorted({0, 1, n // 3, n - 1, n}):
            ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="exact")
            assert clopper_pearson(k, n) == pytest.approx((ci.low, ci.high), abs=1e-12)


def test_failed_chunk_is_retried_once_then_reported(tmp_path, monkeypatch):
    calls = {}
    real = montecarlo.run_chunk

    def flaky(text, cell, first, count, seed):
        key = (cell.index, first)
        calls[key] = calls.get(key, 0) + 1
        if cell.index == 1 and first == 2:
            raise RuntimeError("simulated worker fault")
        if cell.index == 0 and first == 0 and calls[key] == 1:
            raise RuntimeError("transient fault")
        return real(text, cell, first, count, seed)

    monkeypatch.setattr(montecarlo, "run_chunk", flaky)
    summary = run_sweep(
        load_study(small_study(tmp_path)), tmp_path / "out", trials=4, chunk=2
    ).to_dict()
    assert calls[(1, 2)] == 2 and calls[(0, 0)] == 2
    assert [(f["cell"], f["first_trial"]) for f in summary["failures"]] == [(1, 2)]
    assert "simulated worker fault" in summary["failures"][0]["error"]
    assert summary["failures"][0]["spawn_key"][1] == 2
    trials = trials_of(tmp_path / "out")
    assert len(trials) == 6  # the other chunks finished


def test_theorem1_sweep_certified_cells_meet_the_prediction(tmp_path):
    text = (
        (STUDIES / "theorem1_sweep.toml")
        .read_text()
        .replace("law = [true, false]", "law = [true]")
        .replace("analysis_samples = 20000", "analysis_samples = 20000")
    )
    summary = sweep_json(
        run_sweep_stage(load_study(small_study(tmp_path, text)), tmp_path / "out", trials=25)
    )
    certified = [r for r in summary["cells"] if r["prediction"]["certified"]]
    assert certified, "the sweep should cross the largest certified scale"
    for row in certified:
        assert row["successes"] == row["trials"], row["agreement"]
    assert any(not r["prediction"]["certified"] for r in summary["cells"])
    for name in ("success_rate", "band_vs_bound", "envelopes"):
        assert (tmp_path / "out" / f"{name}.png").read_bytes()[:4] == b"\x89PNG"
    provenance = json.loads((tmp_path / "out" / "summary.json").read_text())["provenance"]
    assert provenance["study_text"] == text and provenance["versions"]["numpy"]
    import pyarrow.parquet as pq

    meta = json.loads(pq.read_schema(tmp_path / "out" / "trials.parquet").metadata[b"robustvt"])
    assert meta["study_text"] == text and meta["seed_entropy"] == 20261214


@pytest.mark.slow
@pytest.mark.parametrize(
    "change, args, field",
    [
        (("law = [true]", "law = [true]\nzoom = [1.0]"), [], "zoom: unknown axis"),
        (("law = [true]", "law = []"), [], "law: empty axis"),
        (("uncertainty_scale = [0.5, 2.0]", "uncertainty_scale = [-0.5]"), [], "uncertainty_scale"),
        (("law = [true]", "law = [true]"), ["--trials", "0"], "trials"),
        (("uncertainty_scale = [0.5, 2.0]", "uncertainty_scale = [20.0]"), [], "sweep.axes"),
    ],
)
def test_bad_sweep_specs_leave_the_folder_untouched(tmp_path, change, args, field):
    good = small_study(tmp_path)
    out = tmp_path / "out"
    run_sweep(load_study(good), out, trials=2, chunk=2)
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    bad = small_study(tmp_path, SMALL.replace(*change), "bad.toml")
    run = subprocess.run(
        [sys.executable, "-m", "robustvt", "sweep", str(bad), "--out", str(out), "--resume", *args],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 2, run.stderr
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and field in lines[0] and "Traceback" not in run.stderr
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before


def test_envelopes_have_the_recorded_length(tmp_path):
    study = load_study(small_study(tmp_path))
    run_sweep(study, tmp_path / "out", trials=3, chunk=3)
    env = trials_of(tmp_path / "out")["envelope"]
    n_steps = round(12.0 / 0.051)
    assert all(len(e) == n_steps // study.sweep.record_every + 1 for e in env)
    assert np.all(np.isfinite(np.stack(env.to_numpy())))


def test_a_sweep_with_proofs_labels_each_cell_proved_or_not(tmp_path):
    text = SMALL.replace("[sweep]\n", "[sweep]\nprove_boxes = 400\n", 1)
    summary = run_sweep_stage(load_study(small_study(tmp_path, text)), tmp_path / "out", trials=3)
    for row in summary.cells:
        p = row.prediction
        assert isinstance(p.proved, bool)  # a proof ran for every cell
        # proved implies Theorem 1's condition proved, and then the proved bound judges
        assert not p.proved or p.status == "proved"
        expected = p.ultimate_bound_proved if p.proved else p.ultimate_bound
        assert row.allowed_band == pytest.approx((expected or 0.0) + 1.5)
    # at uncertainty scale 2 the paper's small gains fail Theorem 1's test: never proved
    assert summary.cells[1].prediction.proved is False
    saved = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert [c["prediction"]["proved"] for c in saved["cells"]] == [
        c.prediction.proved for c in summary.cells
    ]
