"""Sphinx configuration of robustvt's documentation.

Build: ``sphinx-build -W -b html docs docs/_build/html``.
"""

import os
import shutil
from pathlib import Path

from robustvt import __version__

HERE = Path(__file__).parent

project = "robustvt"
author = "the robustvt developers"
copyright = "2026, the robustvt developers"
version = release = __version__

extensions = [
    "myst_nb",
    "numpydoc",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
]
source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}
exclude_patterns = ["_build", "jupyter_execute", "**.ipynb_checkpoints"]
html_theme = "pydata_sphinx_theme"
html_title = f"robustvt {__version__}"
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "footer_start": ["copyright"],
    "footer_end": ["sphinx-version"],
}
html_static_path: list[str] = []

myst_enable_extensions = ["dollarmath", "colon_fence"]
myst_heading_anchors = 3
suppress_warnings = ["myst.header"]

# The notebooks live in notebooks/ (jupytext percent files paired with .ipynb, stored
# without outputs); they are copied here and executed at build time in their quick
# setting, so the pages show the figures of the code as it is.
NOTEBOOKS = HERE.parent / "notebooks"
_built = HERE / "notebooks"
_built.mkdir(exist_ok=True)
for nb in sorted(NOTEBOOKS.glob("*.ipynb")):
    shutil.copy2(nb, _built / nb.name)
os.environ.setdefault("ROBUSTVT_QUICK", "1")
# the kernel's figures inline, whatever backend the shell set (CI sets Agg, which shows none)
os.environ["MPLBACKEND"] = "module://matplotlib_inline.backend_inline"
nb_execution_mode = os.environ.get("ROBUSTVT_DOCS_EXECUTE", "cache")
nb_execution_timeout = 600
nb_execution_raise_on_error = True
nb_execution_cache_path = str(HERE / "_build" / ".jupyter_cache")

templates_path = ["_templates"]
autosummary_generate = True
autodoc_default_options = {"members": True, "show-inheritance": False}
autodoc_typehints = "none"
autodoc_member_order = "bysource"
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
numpydoc_validation_checks: set[str] = set()


def _absolute_values(app, what, name, obj, options, lines):
    """Docstrings write norms as |Xe| (plain text for the terminal); in reST a bar opens a
    substitution, so escape it, except in doctests and tables."""
    for i, line in enumerate(lines):
        stripped = line.lstrip()
        table = stripped.startswith("+-") or (stripped.startswith("| ") and stripped.endswith(" |"))
        if table or stripped.startswith((">>>", "...")) or "|" not in line:
            continue
        lines[i] = line.replace("|", "\\|")


def setup(app):
    app.connect("autodoc-process-docstring", _absolute_values, priority=600)
