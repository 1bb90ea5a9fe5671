"""``python -m robustvt``: the command line."""

from .cli import entry

entry()
