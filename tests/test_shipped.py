"""Shipped studies by name: listed, copied, and accepted by every command from any folder."""

import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from robustvt.study.schema import load_study, shipped_studies

ROOT = Path(__file__).parent.parent
STUDIES = sorted((ROOT / "studies").glob("*.toml"))


def robustvt(*args, cwd):
    return subprocess.run(
        [sys.executable, "-m", "robustvt", *args], capture_output=True, text=True, cwd=cwd
    )


def test_every_study_of_the_source_tree_is_shipped():
    assert sorted(shipped_studies()) == [p.stem for p in STUDIES]


def test_studies_lists_every_shipped_study_with_its_description(tmp_path):
    run = robustvt("studies", cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    for path in STUDIES:
        description = tomllib.loads(path.read_text())["description"]
        assert any(
            line.split()[0] == path.stem and description in line for line in run.stdout.splitlines()
        ), path.stem


@pytest.mark.slow
def test_cm_takes_a_shipped_name_from_an_empty_folder(tmp_path):
    run = robustvt("cm", "paper_static", "--samples", "2000", "--out", "out", cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    assert run.stdout.startswith("study paper_static,")
    assert (tmp_path / "out" / "cm.json").exists()


def test_copy_starts_a_study_of_ones_own(tmp_path):
    run = robustvt("studies", "copy", "paper_static", cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    copied = tmp_path / "paper_static.toml"
    assert copied.read_text() == (ROOT / "studies" / "paper_static.toml").read_text()
    (tmp_path / "mine").mkdir()
    assert robustvt("studies", "copy", "theorem1", "mine", cwd=tmp_path).returncode == 0
    assert (tmp_path / "mine" / "theorem1.toml").exists()
    copied.write_text("# edited\n")
    again = robustvt("studies", "copy", "paper_static", cwd=tmp_path)
    assert again.returncode == 2 and "dest" in again.stderr
    assert copied.read_text() == "# edited\n"  # never overwritten without --force
    unknown = robustvt("studies", "copy", "no_such_study", cwd=tmp_path)
    assert unknown.returncode == 2 and len(unknown.stderr.strip().splitlines()) == 1


def test_a_file_in_the_working_folder_wins_over_a_shipped_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert load_study("paper_static").name == "paper_static"
    (tmp_path / "paper_static.toml").write_text('name = "mine"\n')
    assert load_study("paper_static.toml").name == "mine"


def test_a_missing_study_names_the_shipped_ones(tmp_path):
    run = robustvt("cm", "paper_statik", cwd=tmp_path)
    assert run.returncode == 2
    assert "paper_statik" in run.stderr and "paper_static" in run.stderr
    assert "Traceback" not in run.stderr


def test_the_readme_python_snippet_runs_from_anywhere(tmp_path):
    readme = (ROOT / "README.md").read_text()
    # the library's snippet: the first that calls analyse
    snippets = re.findall(r"```python\n(.*?)```", readme, re.S)
    snippet = next(s for s in snippets if "analyse(" in s)
    snippet = snippet.replace("analyse(", "analyse(samples=2000, study=", 1)
    lines = snippet.strip().splitlines()
    lines[-1] = f"print({lines[-1]})"
    run = subprocess.run(
        [sys.executable, "-c", "\n".join(lines)], capture_output=True, text=True, cwd=tmp_path
    )
    assert run.returncode == 0, run.stderr
    C_M = float(run.stdout.split()[0])
    assert 0 < C_M < 1  # 1/s: paper_static's C_M is of the order of its gains
