"""Exceptions shared by the command line and the modules below it (lowest floor: imports nothing).

:class:`UsageError` lives here rather than in :mod:`aerialftc.cli` so that the subcommand CLIs
(``tuning.cli``, ``fdd.cli``, ``studies``) can raise it without importing the top-level CLI that
imports them (no import cycle).
"""


class UsageError(Exception):
    """A bad argument or input file: one line, exit status 2."""


__all__ = ["UsageError"]
