"""``python -m robustvt``: the command line."""

from .cli import run

run()
