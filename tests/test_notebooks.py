"""The notebooks run top to bottom in a fresh kernel, quickly, show their figures, labelled."""

import os
from pathlib import Path

import jupytext
import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOKS = sorted((Path(__file__).parent.parent / "notebooks").glob("*.py"))

CHECK = """
import matplotlib.pyplot as _plt
from robustvt.output.plots import figure_problems as _problems
_found = [p for n in _plt.get_fignums() for p in _problems(_plt.figure(n))]
assert not _found, _found
assert _plt.get_fignums(), "no figure"
"""


def _draws(source: str) -> bool:
    return "plots.plot_" in source or "plt.subplots" in source


def _images(cell) -> list:
    return [
        o
        for o in cell.get("outputs", [])
        if o.get("output_type") in ("display_data", "execute_result")
        and "image/png" in o.get("data", {})
    ]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_runs_shows_and_labels_its_figures(path, monkeypatch):
    monkeypatch.setenv("ROBUSTVT_QUICK", "1")
    # the kernel as Jupyter starts it: no backend forced (CI sets MPLBACKEND=Agg)
    monkeypatch.delenv("MPLBACKEND", raising=False)
    nb = jupytext.read(path)
    nb.cells.insert(0, nbformat.v4.new_code_cell("%config InlineBackend.close_figures = False"))
    nb.cells.append(nbformat.v4.new_code_cell(CHECK))
    NotebookClient(
        nb, timeout=900, kernel_name="python3", resources={"metadata": {"path": str(path.parent)}}
    ).execute()
    errors = [
        o
        for c in nb.cells
        if c.cell_type == "code"
        for o in c.get("outputs", [])
        if o.get("output_type") == "error"
    ]
    assert not errors
    drawing = [c for c in nb.cells if c.cell_type == "code" and _draws(c.source)]
    blank = [c.source.splitlines()[0] for c in drawing if not _images(c)]
    assert drawing, "no cell draws a figure"
    assert not blank, f"cells that draw and show no image: {blank}"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_ipynb_is_in_step_with_its_source(path):
    paired = jupytext.read(path.with_suffix(".ipynb"))
    source = jupytext.read(path)
    assert [c.source for c in paired.cells] == [c.source for c in source.cells]
    assert os.path.getsize(path.with_suffix(".ipynb")) < 200_000  # stored without outputs
