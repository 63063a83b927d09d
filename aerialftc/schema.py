"""Typed key schemas for configuration tables: unknown keys refused, every value checked.

In the spirit of Drake's ``yaml_load_typed``: a table is checked against a mapping
``key → Key`` before anything is built from it. A value of the wrong type (a table where a
number belongs, a string ``"3"``, ``true`` for an integer, a TOML datetime), a non-finite
number, a value out of its range or outside its choices, a list of the wrong length and an
unknown key (with a "did you mean …?" from :mod:`difflib`) are each one line::

    farm.toml: [plant] time_step = '0.001' is a string; allowed: a number, 0 or in [1e-05, 0.05] s

:func:`check_table` returns the checked values with the defaults filled in. The key kinds are
built by :func:`number`, :func:`integer`, :func:`text`, :func:`flag`, :func:`vector`,
:func:`rows`, :func:`texts` and :func:`table`; e.g. ``"time_step": number(0.001, lo=1e-5,
hi=0.05, also=(0.0,), unit="s")``. The scenario schema itself is ``aerialftc.scenario.SCHEMA``.

This module sits at the bottom floor (numpy and the standard library only).
"""

from __future__ import annotations

import datetime
import difflib
import math
from dataclasses import dataclass

import numpy as np

REQUIRED = object()  # the default of a key that must be given
ABSENT = None  # the default of an optional key with no default value (left out of the result)

MAX_LIST = 100_000  # entries of any one list (waypoint rows, samples, …)


class SchemaError(ValueError):
    """A value or key that does not fit its schema; the message is one line."""


@dataclass(frozen=True)
class Key:
    """What one key may hold. Build with :func:`number`, :func:`integer`, … ."""

    kind: str  # number | integer | text | flag | vector | rows | texts | table
    default: object = ABSENT
    lo: float | None = None  # inclusive bounds (numbers, entries of vectors and rows)
    hi: float | None = None
    gt: float | None = None  # exclusive lower bound
    lt: float | None = None  # exclusive upper bound
    also: tuple = ()  # values allowed outside the range (e.g. 0 = continuous)
    unit: str = ""
    choices: tuple = ()
    length: int | None = None  # vector length; row width
    min_len: int = 0  # vectors, rows, texts
    max_len: int = MAX_LIST
    keys: dict | None = None  # a sub-table's schema (None: any keys, values checked by caller)
    doc: str = ""

    def allowed(self) -> str:
        """'what is allowed', in words."""
        if self.kind == "text":
            return "one of " + ", ".join(map(repr, self.choices)) if self.choices else "a string"
        if self.kind == "flag":
            return "true or false"
        if self.kind == "table":
            return "a table"
        if self.kind == "tables":
            return f"an array of tables (at most {self.max_len})"
        if self.kind == "texts":
            what = "a list of strings"
            if self.choices:
                what += " from " + ", ".join(map(repr, self.choices))
            return what + self._count("strings")
        entry = "an integer" if self.kind == "integer" else "a finite number"
        rng = self._range()
        if self.also and rng:
            rng = ": " + ", ".join(_fmt(a) for a in self.also) + " or " + rng.strip()
        if rng:
            entry += rng if rng[0] == ":" else " " + rng
        entry += f" {self.unit}" if self.unit else ""
        if self.kind == "vector":
            n = f"{self.length} " if self.length else ""
            return f"a list of {n}numbers, each {entry}" + ("" if self.length else self._count(""))
        if self.kind == "rows":
            w = f"{self.length} " if self.length else ""
            return f"rows of {w}numbers, each {entry}" + self._count("rows")
        return entry

    def _range(self) -> str:
        lo = hi = None
        if self.lo is not None or self.gt is not None:
            lo = f"[{_fmt(self.lo)}" if self.lo is not None else f"({_fmt(self.gt)}"
        if self.hi is not None or self.lt is not None:
            hi = f"{_fmt(self.hi)}]" if self.hi is not None else f"{_fmt(self.lt)})"
        if lo and hi:
            return f"in {lo}, {hi}"
        if lo:
            return (">= " if lo[0] == "[" else "> ") + lo[1:]
        if hi:
            return ("<= " if hi[-1] == "]" else "< ") + hi[:-1]
        return ""

    def _count(self, what: str) -> str:
        if self.min_len and self.max_len < MAX_LIST:
            return f" ({self.min_len} to {self.max_len} {what})".replace("  ", " ")
        if self.min_len:
            return f" (at least {self.min_len} {what})".replace("  ", " ")
        return f" (at most {self.max_len} {what})".replace("  ", " ")

    def in_range(self, x: float) -> bool:
        if x in self.also:
            return True
        return not (
            (self.lo is not None and x < self.lo)
            or (self.hi is not None and x > self.hi)
            or (self.gt is not None and x <= self.gt)
            or (self.lt is not None and x >= self.lt)
        )


def _fmt(x) -> str:
    return str(x) if isinstance(x, int) else f"{x:g}"


def number(default=ABSENT, *, lo=None, hi=None, gt=None, lt=None, also=(), unit="", doc=""):
    """A finite float (a TOML integer is accepted); ``lo``/``hi`` inclusive, ``gt``/``lt`` not."""
    return Key("number", default, lo, hi, gt, lt, tuple(also), unit, doc=doc)


def integer(default=ABSENT, *, lo=None, hi=None, unit="", doc=""):
    """An integer (not a bool, not a float such as 3.0)."""
    return Key("integer", default, lo, hi, unit=unit, doc=doc)


def text(default=ABSENT, *, choices=(), doc=""):
    """A string, optionally one of ``choices``."""
    return Key("text", default, choices=tuple(choices), doc=doc)


def flag(default=ABSENT, *, doc=""):
    return Key("flag", default, doc=doc)


def vector(default=ABSENT, *, n=None, lo=None, hi=None, gt=None, lt=None, unit="",
           min_len=0, max_len=MAX_LIST, doc=""):  # fmt: skip
    """A list of finite numbers: exactly ``n`` of them, or between ``min_len`` and ``max_len``."""
    return Key("vector", default, lo, hi, gt, lt, (), unit, (), n, min_len, max_len, doc=doc)


def rows(default=ABSENT, *, width, lo=None, hi=None, unit="", min_len=0, max_len=MAX_LIST,
         doc=""):  # fmt: skip
    """A list of rows, each a list of ``width`` finite numbers."""
    return Key("rows", default, lo, hi, unit=unit, length=width, min_len=min_len,
               max_len=max_len, doc=doc)  # fmt: skip


def texts(default=ABSENT, *, choices=(), min_len=0, max_len=1000, doc=""):
    """A list of strings, each optionally one of ``choices``."""
    return Key("texts", default, choices=tuple(choices), min_len=min_len, max_len=max_len, doc=doc)


def tables(default=ABSENT, *, max_len=1000, doc=""):
    """An array of tables (TOML ``[[name]]``); check each with :func:`check_tables`."""
    return Key("tables", default, max_len=max_len, doc=doc)


def table(keys=None, *, default=ABSENT, doc=""):
    """A sub-table: checked against ``keys`` (a schema) when given, else returned as is."""
    return Key("table", default, keys=keys, doc=doc)


def short(value, limit: int = 60) -> str:
    """repr(value), cut to ``limit`` characters."""
    try:
        text_ = repr(value)
    except RecursionError:
        text_ = "<deeply nested value>"
    return text_ if len(text_) <= limit else text_[: limit - 3] + "..."


def _type_name(value) -> str:
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, datetime.datetime | datetime.date | datetime.time):
        return "a TOML date/time"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list | tuple):
        return "a list"
    if isinstance(value, int):
        return "an integer"
    if isinstance(value, float):
        return "a number"
    return f"a {type(value).__name__}"


def did_you_mean(word: str, options) -> str:
    """'; did you mean 'x'?' for the closest of ``options``, or ''."""
    close = difflib.get_close_matches(str(word), [str(o) for o in options], n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""


def unknown_key(where: str, key, options) -> SchemaError:
    opts = sorted(map(str, options))
    return SchemaError(
        f"{where} unknown key {str(key)!r}{did_you_mean(key, opts)} "
        f"(allowed: {', '.join(opts) if opts else 'none'})"
    )


def _scalar(spec: Key, value, where: str, *, entry: bool = False):
    """A number or integer checked against ``spec``'s type and range; returns float / int."""
    bad = None
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, bool) or not isinstance(value, int | float):
        bad = f"is {_type_name(value)}"
    elif spec.kind == "integer" and not isinstance(value, int):
        bad = "is not an integer"
    elif isinstance(value, float) and not math.isfinite(value):
        bad = "is not finite"
    elif not spec.in_range(float(value)):
        bad = "is out of range"
    if bad:
        raise SchemaError(f"{where} = {short(value)} {bad}; allowed: {spec.allowed()}")
    return int(value) if spec.kind == "integer" else float(value)


def check_value(spec: Key, value, where: str):
    """``value`` checked against ``spec``; ``where`` names it (e.g. 'file: [plant] time_step')."""
    kind = spec.kind
    if isinstance(value, np.ndarray | np.generic):  # mappings built in Python
        value = value.tolist()
    if kind in ("number", "integer"):
        return _scalar(spec, value, where)
    if kind == "text":
        if not isinstance(value, str):
            raise SchemaError(
                f"{where} = {short(value)} is {_type_name(value)}; allowed: {spec.allowed()}"
            )
        if spec.choices and value not in spec.choices:
            raise SchemaError(
                f"{where} = {short(value)} is not allowed{did_you_mean(value, spec.choices)}; "
                f"allowed: {spec.allowed()}"
            )
        return value
    if kind == "flag":
        if not isinstance(value, bool):
            raise SchemaError(
                f"{where} = {short(value)} is {_type_name(value)}; allowed: true or false"
            )
        return value
    if kind == "table":
        if not isinstance(value, dict):
            raise SchemaError(
                f"{where} = {short(value)} is {_type_name(value)}; allowed: a table"
            )
        return value if spec.keys is None else check_table(value, spec.keys, where)
    if kind == "tables":
        if not isinstance(value, list) or not all(isinstance(d, dict) for d in value):
            raise SchemaError(
                f"{where} = {short(value)} is {_type_name(value)}; allowed: an array of tables"
            )
        if len(value) > spec.max_len:
            raise SchemaError(f"{where} has {len(value)} tables; allowed: at most {spec.max_len}")
        return value
    # lists
    if not isinstance(value, list | tuple):
        raise SchemaError(
            f"{where} = {short(value)} is {_type_name(value)}; allowed: {spec.allowed()}"
        )
    n = len(value)
    fixed = spec.length if kind == "vector" else None
    if (fixed is not None and n != fixed) or not (spec.min_len <= n <= spec.max_len):
        raise SchemaError(
            f"{where} = {short(value)} has {n} entries; allowed: {spec.allowed()}"
        )
    if kind == "texts":
        out = []
        for i, v in enumerate(value):
            if not isinstance(v, str) or (spec.choices and v not in spec.choices):
                raise SchemaError(
                    f"{where}[{i}] = {short(v)} is not allowed"
                    f"{did_you_mean(v, spec.choices) if isinstance(v, str) else ''}; "
                    f"allowed: {spec.allowed()}"
                )
            out.append(v)
        return out
    entry = Key("number", lo=spec.lo, hi=spec.hi, gt=spec.gt, lt=spec.lt, unit=spec.unit)
    if kind == "vector":
        try:
            return [_scalar(entry, v, f"{where}[{i}]") for i, v in enumerate(value)]
        except SchemaError as err:
            raise SchemaError(f"{err}; {where} must be {spec.allowed()}") from None
    out = []  # rows
    for i, row in enumerate(value):
        if isinstance(row, np.ndarray):
            row = row.tolist()
        if not isinstance(row, list | tuple) or len(row) != spec.length:
            raise SchemaError(
                f"{where}[{i}] = {short(row)} is not a row of {spec.length} numbers; "
                f"allowed: {spec.allowed()}"
            )
        out.append([_scalar(entry, v, f"{where}[{i}][{j}]") for j, v in enumerate(row)])
    return out


def check_table(data, schema: dict, where: str) -> dict:
    """``data`` (a mapping) checked against ``schema`` (key → :class:`Key`).

    Returns a new dict of the checked values with defaults filled in (keys whose default is
    :data:`ABSENT` and that are not given are left out). ``where`` names the table in errors,
    e.g. ``"farm.toml: [plant]"``; a value's error reads ``"farm.toml: [plant] time_step = …"``.
    """
    if not isinstance(data, dict):
        raise SchemaError(f"{where} = {short(data)} is {_type_name(data)}; allowed: a table")
    for key in data:
        if key not in schema:
            raise unknown_key(f"{where}", key, schema)
    out = {}
    for key, spec in schema.items():
        if key in data:
            out[key] = check_value(spec, data[key], f"{where} {key}")
        elif spec.default is REQUIRED:
            raise SchemaError(f"{where} {key} is required; allowed: {spec.allowed()}")
        elif spec.default is not ABSENT:
            out[key] = spec.default
    return out


def check_tables(data, schema: dict, where: str, *, max_len: int = 1000) -> list[dict]:
    """An array of tables (TOML ``[[name]]``), each checked with :func:`check_table`."""
    if not isinstance(data, list) or not all(isinstance(d, dict) for d in data):
        raise SchemaError(
            f"{where} = {short(data)} is {_type_name(data)}; allowed: an array of tables [[...]]"
        )
    if len(data) > max_len:
        raise SchemaError(f"{where} has {len(data)} tables; allowed: at most {max_len}")
    return [check_table(d, schema, f"{where} #{i + 1}") for i, d in enumerate(data)]


__all__ = [
    "ABSENT",
    "REQUIRED",
    "Key",
    "SchemaError",
    "check_table",
    "check_tables",
    "check_value",
    "did_you_mean",
    "flag",
    "integer",
    "number",
    "rows",
    "short",
    "table",
    "tables",
    "text",
    "texts",
    "unknown_key",
    "vector",
]
