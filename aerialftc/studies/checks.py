"""The one check of a study, report or limit command's outputs and scheduler, made before anything
is computed, flown or written.

Every ``aerialftc study …``, ``aerialftc report`` and ``aerialftc limit`` calls
:func:`check_outputs` first with its ``--out`` (a directory), ``--csv`` (a file) and
``--scheduler`` (a Dask address): a path that cannot be written or a scheduler that cannot be
reached is a ValueError naming the flag, which the command turns into one line and exit status 2.
The paths are checked by :mod:`aerialftc.outputs`; the scheduler is reached as ``tune`` reaches
it (:func:`aerialftc.tuning.runner._executor`) and let go again.
"""

from __future__ import annotations

from pathlib import Path


def check_scheduler(address: str) -> None:
    """Reach the Dask scheduler at ``address`` and let it go; ValueError (one line) if it cannot
    be reached or dask is not installed."""
    from aerialftc.tuning.runner import _executor

    try:
        executor, client = _executor(1, address)
    except (OSError, TypeError) as err:  # unreachable (a timeout is an OSError), a bad address
        first = (str(err).splitlines() or [""])[0] or type(err).__name__
        raise ValueError(f"--scheduler {address!r} cannot be reached: {first}") from None
    executor.shutdown(wait=False)
    client.close()


def check_outputs(
    *, out=None, default=None, csv=None, scheduler=None, replace: bool = False
) -> Path | None:
    """``--out`` (``default`` when it is not given, None when neither is) as a checked Path,
    after checking ``--csv`` and ``--scheduler``; ValueError (one line, naming the flag) for
    the first that fails. An empty ``--out ""`` is refused, never taken for the default.

    ``replace``: the command replaces ``out`` whole (a staged run directory: an existing
    directory that holds something other than a run is refused); without it the command writes
    into ``out`` or resumes the study there, and any writable directory will do.
    """
    from aerialftc.outputs import check_out_dir, check_out_file

    out = default if out is None else out
    path = None if out is None else check_out_dir(out, "--out", replace=replace)
    if csv is not None:
        check_out_file(csv, "--csv")
    if scheduler is not None:
        check_scheduler(scheduler)
    return path


__all__ = ["check_outputs", "check_scheduler"]
