"""Output files and run directories that are whole and load again (lowest floor: stdlib + numpy).

- :func:`check_out_dir` refuses, before anything is written, an output directory that cannot be
  made: ``""``, an existing file, a path under a file, an unwritable parent, or an existing
  directory that holds something other than a run (which a rerun would otherwise overwrite).
- :func:`staged_dir` writes a run directory whole: everything goes into a hidden sibling
  ``.NAME.partial-PID`` that is moved into place at the end (also when a later step fails or the
  run is interrupted, so that nothing flown is lost); an old run directory of the same name is
  replaced, never merged (no stale plots of a previous flight).
- :func:`strict_json` / :func:`write_json` write strict JSON (RFC 8259): a non-finite number is
  written as ``null`` and its place and value are listed under ``"nonfinite"``
  (``{"indices.X.IFAP": "nan"}``); numpy scalars and arrays become numbers and lists, dates
  become ISO strings.
"""

from __future__ import annotations

import contextlib
import datetime
import json
import math
import os
import re
import shutil
from pathlib import Path

import numpy as np

# files that mark a directory as one this package wrote (a rerun may replace it)
RUN_MARKERS = ("scenario.toml", "summary.json", "run.json", "fdd_eval.csv", "flights.json",
               "rows.json", "study.json")  # fmt: skip


def safe_name(name: str) -> str:
    """``name`` reduced to letters, digits, ``.``, ``_`` and ``-`` (a file-name component that
    cannot leave its folder: no ``/``, no ``..``)."""
    cleaned = re.sub(r"[^A-Za-z0-9._-]+", "_", str(name)).strip("._") or "run"
    return cleaned[:80]


def is_run_dir(path: Path) -> bool:
    return any((path / m).exists() for m in RUN_MARKERS)


def _given_path(out, flag: str, what: str) -> Path:
    text = str(os.fspath(out))
    if not text.strip():
        raise ValueError(f"{flag} is empty; give {what}")
    if "\x00" in text:
        raise ValueError(f"{flag} {text!r} contains a NUL byte")
    return Path(text)


def check_out_dir(out, flag: str = "--out", *, replace: bool = True) -> Path:
    """``out`` as a Path, or ValueError (one line) if a run directory cannot be written there.

    With ``replace`` an existing run directory (one holding a file of :data:`RUN_MARKERS`) or
    an empty directory is accepted (the new run replaces it); any other existing directory is
    refused, so that a typo in ``--out`` never deletes a user's files.
    """
    path = _given_path(out, flag, "a directory")
    if path.exists() or path.is_symlink():
        if not path.is_dir():
            raise ValueError(f"{flag} {str(path)!r} is a file, not a directory")
        if not os.access(path, os.W_OK | os.X_OK) or not os.access(
            path.resolve().parent, os.W_OK | os.X_OK
        ):
            raise ValueError(f"{flag} {str(path)!r} is not writable")
        if replace and any(path.iterdir()) and not is_run_dir(path):
            raise ValueError(
                f"{flag} {str(path)!r} exists and holds files that are not a run; "
                "give a new or empty directory"
            )
        return path
    parent = path.absolute().parent
    while not parent.exists():
        if parent.is_symlink():  # a dangling link
            raise ValueError(f"{flag} {str(path)!r}: {str(parent)!r} is a broken link")
        parent = parent.parent
    if not parent.is_dir():
        raise ValueError(f"{flag} {str(path)!r} lies under {str(parent)!r}, which is a file")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ValueError(f"{flag} {str(path)!r}: {str(parent)!r} is not writable")
    return path


def check_out_file(out, flag: str = "--out") -> Path:
    """``out`` as a Path, or ValueError (one line) if a file cannot be written there."""
    path = _given_path(out, flag, "a file name")
    if path.is_dir():
        raise ValueError(f"{flag} {str(path)!r} is a directory, not a file")
    parent = path.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise ValueError(f"{flag} {str(path)!r} lies under {str(parent)!r}, which is a file")
    if not os.access(parent, os.W_OK | os.X_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise ValueError(f"{flag} {str(path)!r} is not writable")
    return path


def _partial_name(out: Path, what: str) -> Path:
    return out.parent / f".{out.name}.{what}-{os.getpid()}"


def publish(tmp: Path, out: Path) -> Path:
    """Move the finished directory ``tmp`` to ``out``, replacing an old run directory there."""
    out.parent.mkdir(parents=True, exist_ok=True)
    old = None
    if out.exists():
        old = _partial_name(out, "old")
        shutil.rmtree(old, ignore_errors=True)
        os.replace(out, old)
    os.replace(tmp, out)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
    return out


@contextlib.contextmanager
def staged_dir(out, *, discard=()):
    """Context manager: a fresh temporary directory beside ``out``, moved to ``out`` on exit.

    It is moved also when the body raises (what was written is kept, and the exception goes
    on), except for an exception of the types ``discard`` (a rejected input found late): then
    the temporary directory is removed and ``out`` is left as it was. Call
    :func:`check_out_dir` first.
    """
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = _partial_name(out, "partial")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    try:
        yield tmp
    except BaseException as err:
        if discard and isinstance(err, discard):
            shutil.rmtree(tmp, ignore_errors=True)
        else:
            publish(tmp, out)
        raise
    publish(tmp, out)


def strict_json(obj, _path: str = "", _bad: dict | None = None):
    """(obj with non-finite numbers as None, {place: "nan" | "inf" | "-inf"})."""
    bad = {} if _bad is None else _bad
    if isinstance(obj, np.ndarray):
        obj = obj.tolist()
    elif isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float):
        if not math.isfinite(obj):
            bad[_path or "."] = "nan" if math.isnan(obj) else ("inf" if obj > 0 else "-inf")
            return None, bad
        return obj, bad
    if obj is None or isinstance(obj, bool | int | str):
        return obj, bad
    if isinstance(obj, dict):
        out = {}
        for k, v in obj.items():
            out[str(k)] = strict_json(v, f"{_path}.{k}" if _path else str(k), bad)[0]
        return out, bad
    if isinstance(obj, list | tuple):
        return [strict_json(v, f"{_path}[{i}]", bad)[0] for i, v in enumerate(obj)], bad
    if isinstance(obj, datetime.datetime | datetime.date | datetime.time):
        return obj.isoformat(), bad
    if isinstance(obj, Path):
        return str(obj), bad
    return str(obj), bad


def json_text(obj, *, indent: int | None = 2) -> str:
    """Strict JSON text of ``obj``; a dict gets a ``"nonfinite"`` entry when it had any."""
    clean, bad = strict_json(obj)
    if bad and isinstance(clean, dict):
        clean["nonfinite"] = {**(clean.get("nonfinite") or {}), **bad}
    return json.dumps(clean, indent=indent, allow_nan=False, ensure_ascii=False) + "\n"


def write_json(path, obj, *, indent: int | None = 2) -> Path:
    """Write ``obj`` as strict JSON (see :func:`json_text`), atomically (temporary + rename)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(json_text(obj, indent=indent), encoding="utf-8")
    os.replace(tmp, path)
    return path


__all__ = [
    "RUN_MARKERS",
    "check_out_dir",
    "check_out_file",
    "is_run_dir",
    "json_text",
    "publish",
    "safe_name",
    "staged_dir",
    "strict_json",
    "write_json",
]
