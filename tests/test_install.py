"""Compiled kernels from an install nobody may write, and caches that follow the sources."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).parent.parent

PROBE = (
    "from robustvt.model.simulation import simulate; "
    "print(repr(float(simulate(n_steps=40, record='error').error[0, -1, 0])))"
)


def _copy_package(dest: Path) -> Path:
    shutil.copytree(
        ROOT / "robustvt", dest / "robustvt", ignore=shutil.ignore_patterns("__pycache__")
    )
    return dest


def _env(pythonpath, cache_home, **extra):
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
    return {**env, "PYTHONPATH": str(pythonpath), "XDG_CACHE_HOME": str(cache_home), **extra}


def _make_read_only(folder: Path):
    for path in [folder, *folder.rglob("*")]:
        path.chmod(0o555 if path.is_dir() else 0o444)


@pytest.mark.slow
def test_the_cli_runs_from_a_package_directory_nobody_may_write(tmp_path):
    pkg = _copy_package(tmp_path / "site")
    _make_read_only(pkg / "robustvt")
    home = tmp_path / "home"
    home.mkdir()
    prefix = []
    if os.geteuid() == 0:  # root writes anywhere: drop the capability that lets it
        if shutil.which("setpriv") is None:
            pytest.skip("running as root without setpriv: cannot make a folder unwritable")
        prefix = ["setpriv", "--bounding-set=-dac_override,-dac_read_search"]
    target = pkg / "robustvt" / "probe"
    probe = subprocess.run([*prefix, sys.executable, "-c", f"open({str(target)!r}, 'w')"])
    assert probe.returncode != 0 and not target.exists()  # the package is unwritable
    command = [*prefix, sys.executable, "-m", "robustvt", "reproduce", "exp1"]
    command += ["--out", str(home / "out")]
    run = subprocess.run(
        command,
        capture_output=True,
        text=True,
        cwd=home,
        env=_env(pkg, home / ".cache", HOME=str(home)),
        timeout=600,
    )
    assert run.returncode == 0, run.stderr
    assert (home / "out" / "summary.json").exists()
    assert not list((pkg / "robustvt").rglob("*.nbi"))  # nothing cached in the package
    assert list((home / ".cache" / "robustvt" / "numba").rglob("*.nbi"))


def _probe(pkg, cache_home, **extra):
    run = subprocess.run(
        [sys.executable, "-c", PROBE],
        capture_output=True,
        text=True,
        cwd=cache_home.parent,  # not the source tree: '' on sys.path would import it
        env=_env(pkg, cache_home, **extra),
        timeout=600,
    )
    assert run.returncode == 0, run.stderr
    return float(run.stdout)


@pytest.mark.slow
def test_an_edit_of_an_inlined_helper_recompiles_the_kernel(tmp_path):
    pkg = _copy_package(tmp_path / "site")
    cache = tmp_path / "cache"
    before = _probe(pkg, cache)
    control = pkg / "robustvt" / "model" / "controller.py"
    text = control.read_text()
    # controller (2) on half the error: a helper the kernel inlines, in another file
    assert "    e1 = xb1 - xi\n" in text
    control.write_text(text.replace("    e1 = xb1 - xi\n", "    e1 = 0.5 * (xb1 - xi)\n"))
    after = _probe(pkg, cache)
    # a stale kernel would repeat the number; half the x error gives another one
    assert after != before and np.isfinite(after)


def _imports_by_ast(sources):
    """Each file's robustvt imports (as files), from its syntax tree: an independent reading."""
    import ast

    def path(module):
        stem = module.removeprefix("robustvt").strip(".").replace(".", "/")
        for candidate in (f"{stem}.py", f"{stem}/__init__.py"):
            if candidate in sources:
                return candidate
        return None

    found = {}
    for name, text in sources.items():
        found[name] = set()
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("robustvt"):
                modules = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
            elif isinstance(node, ast.Import):
                modules = [a.name for a in node.names if a.name.startswith("robustvt")]
            else:
                continue
            found[name] |= {path(m) for m in modules} - {None, "__init__.py"}
    return found


def _numba_users(sources: dict[str, bytes]) -> set[str]:
    """The modules whose syntax tree imports numba (a mention in a comment is none)."""
    import ast

    users = set()
    for name, text in sources.items():
        for node in ast.walk(ast.parse(text)):
            imported = [a.name for a in node.names] if isinstance(node, ast.Import) else []
            if isinstance(node, ast.ImportFrom):
                imported = [node.module or ""]
            if any(m.split(".")[0] == "numba" for m in imported) and name != "__init__.py":
                users.add(name)
    return users


def test_the_kernels_cache_key_covers_what_they_import_and_nothing_above():
    """The files of KERNEL_SOURCES are those using numba and all they import (by the
    syntax tree); an edit of the CLI changes SOURCES, not the kernels' key."""
    import robustvt

    sources = robustvt._sources()
    graph = _imports_by_ast(sources)
    closure, todo = set(), sorted(_numba_users(sources))
    while todo:
        here = todo.pop()
        if here not in closure:
            closure.add(here)
            todo += graph[here]
    assert set(robustvt._kernel_sources(sources)) == closure
    assert {"model/simulation.py", "model/interaction.py", "analysis/intervals.py"} <= closure
    assert not closure & {"cli.py", "pipeline.py", "validation/montecarlo.py"}
    edited = {**sources, "cli.py": sources["cli.py"] + b"\n# an edit\n"}
    assert robustvt._digest(edited) != robustvt._digest(sources)
    kernels = robustvt._kernel_sources
    assert robustvt._digest(kernels(edited)) == robustvt._digest(kernels(sources))
    inlined = {**sources, "model/controller.py": sources["model/controller.py"] + b"\n#\n"}
    assert robustvt._digest(kernels(inlined)) != robustvt._digest(kernels(sources))


def test_the_kernels_key_follows_a_submodule_imported_by_name():
    import robustvt

    sources = {
        "kernel.py": b"import numba\nfrom robustvt.pkg import sub, other as o\n",
        "pkg/__init__.py": b"",
        "pkg/sub.py": b"from robustvt import deep\n",
        "pkg/other.py": b"",
        "deep.py": b"X = 1\n",
        "cli.py": b"from robustvt import kernel\n",
    }
    assert set(robustvt._kernel_sources(sources)) == {
        "kernel.py",
        "pkg/__init__.py",
        "pkg/sub.py",
        "pkg/other.py",
        "deep.py",
    }
