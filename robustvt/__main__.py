"""``python -m robustvt``: the command line."""

from robustvt.cli import entry

entry()
