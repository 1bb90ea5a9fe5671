"""The command line: outputs, and one-line errors with exit code 2."""

import json
import subprocess
import sys
from pathlib import Path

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
        (["reproduce", "exp1", "--param", "image=400"], "image"),
        (["reproduce", "exp1", "--param", "tilt_range=0.5"], "tilt_range"),
        (["reproduce", "exp1", "--param", "fx=1,2"], "fx"),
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


STUDY = str(Path(__file__).parent.parent / "studies" / "paper_static.toml")


@pytest.mark.slow
def test_cm_json_and_out(tmp_path):
    run = robustvt("cm", STUDY, "--samples", "3000", "--json", "--out", str(tmp_path))
    assert run.returncode == 0, run.stderr
    report = json.loads(run.stdout)
    for key in (
        "C_M",
        "C_M_sampled",
        "C_M_sym",
        "C_N",
        "samples",
        "evt_estimate",
        "margin",
        "verdict",
        "ultimate_bound",
    ):
        assert key in report
    assert set(report["certificate"]) >= {"eps", "beta"}
    assert set(report["worst_case"]) >= {"parameters", "state"}
    assert report["samples"] == 3000 and report["C_M"] >= report["C_M_sampled"]
    assert json.loads((tmp_path / "cm.json").read_text())["C_M"] == report["C_M"]
    assert (tmp_path / "cm.png").read_bytes()[:4] == b"\x89PNG"
    assert "paper_static" in report["provenance"]["study_text"]


@pytest.mark.slow
def test_cm_gains_override_scales_C_M_for_a_static_target():
    def C_M(*extra):
        run = robustvt("cm", STUDY, "--samples", "2000", "--json", *extra)
        assert run.returncode == 0, run.stderr
        return json.loads(run.stdout)

    base, doubled = C_M(), C_M("--gains", "0.15625,0.75,0.125")
    assert doubled["gains"] == [0.15625, 0.75, 0.125]
    assert doubled["C_M_sampled"] == pytest.approx(2 * base["C_M_sampled"], rel=1e-12)


def test_cm_of_given_gains_keeps_no_share_for_the_advice():
    """The advice never runs on gains given: the verdict gets all that the kernels leave."""
    run = robustvt("cm", STUDY, "--samples", "2000", "--gains", "0.2,0.2,0.2")
    assert run.returncode == 0, run.stderr
    assert "(100% of what was left)" in run.stdout and "stage advice" not in run.stdout
    own = robustvt("cm", STUDY, "--samples", "2000", "--no-advice")
    assert "(100% of what was left)" in own.stdout, own.stdout


@pytest.mark.parametrize(
    "text, field",
    [
        ("[nominal]\nzoom = 1.0\n", "nominal.zoom"),
        ("[nominal]\nW = -12.0\n", "nominal.W"),
        ("[region]\nradius = 10.0\nphi = [0.3, -0.3]\n", "region.phi"),
        ("[nominal]\nfy = nan\n", "nominal.fy"),
        ("[uncertainty]\nfx = { rel = 1.5 }\n", "fx.rel"),
        ("[gains]\nalpha = [0.1, 0.0, 0.1]\n", "gains.alpha"),
    ],
)
def test_cm_bad_study_is_one_line_with_exit_code_2(tmp_path, text, field):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    run = robustvt("cm", str(path), "--samples", "100")
    assert run.returncode == 2
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and field in lines[0] and "Traceback" not in run.stderr


@pytest.mark.parametrize(
    "args, field",
    [(["--gains", "1,2"], "--gains"), (["--samples", "3"], "samples"), (["--eps", "2"], "eps")],
)
def test_cm_bad_options(args, field):
    run = robustvt("cm", STUDY, *args)
    assert run.returncode == 2 and field in run.stderr and "Traceback" not in run.stderr


def test_gains_json_and_out(tmp_path):
    study = tmp_path / "small.toml"
    study.write_text(
        Path(STUDY).read_text().replace("samples = 100000", "samples = 5000")
        + "\n[design]\nsamples = 5000\n"
    )
    run = robustvt("gains", str(study), "--json", "--out", str(tmp_path / "out"))
    assert run.returncode == 0, run.stderr
    report = json.loads(run.stdout)
    for key in (
        "gains",
        "eta",
        "certificate",
        "check",
        "status",
        "solve_time_s",
        "rounds",
        "working_set",
        "pareto",
    ):
        assert key in report
    assert report["status"] == "optimal" and report["check"]["alpha_min_above_C_M"]
    assert (tmp_path / "out" / "pareto.png").read_bytes()[:4] == b"\x89PNG"
    header = (tmp_path / "out" / "pareto.csv").read_text().splitlines()[0]
    assert header.startswith("eta,alpha1,alpha2,alpha3")


def test_gains_infeasible_is_exit_code_1(tmp_path):
    study = tmp_path / "hard.toml"
    study.write_text(
        "[design]\nsamples = 2000\neta = 9.0\n[analysis]\nsamples = 2000\n"
        "[uncertainty]\nfx = { rel = 0.1 }\n"
    )
    run = robustvt("gains", str(study))
    assert run.returncode == 1
    lines = run.stderr.strip().splitlines()
    assert lines[-1].startswith("robustvt: infeasible: eta: the required decay rate 9")
    assert "Traceback" not in run.stderr


@pytest.mark.parametrize(
    "args, field",
    [
        (["--objective", "fastest"], "objective"),
        (["--form", "sdp"], "form"),
        (["--eta", "-1"], "design.eta"),
    ],
)
def test_gains_bad_options(args, field):
    run = robustvt("gains", STUDY, *args)
    assert run.returncode == 2 and field in run.stderr and "Traceback" not in run.stderr
