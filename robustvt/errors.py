"""robustvt's errors: bad input, which the command line reports in one line, and the rest.

Bad input (a study, an option or an argument a user got wrong) raises an
:class:`InputError`, a ``ValueError`` whose message names the field and the
problem: the command line prints it as one line and exits with 2. Anything
else that escapes a command is a bug: it shows its traceback and exits with 1.
"""

__all__ = ["Infeasible", "InputError", "OptionError", "RobustvtError", "StudyError"]


class RobustvtError(Exception):
    """Base of the errors robustvt raises on purpose."""


class InputError(RobustvtError, ValueError):
    """Bad input: the message names the field and the problem, in one line."""


class StudyError(InputError):
    """A study that cannot be read, parsed or validated (the file and field named)."""


class OptionError(InputError):
    """A command-line option out of range or malformed (the option named)."""


class Infeasible(RobustvtError):
    """A design requirement cannot be met; the message says which and by how much."""
