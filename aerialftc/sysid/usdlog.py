"""The Crazyflie's SD-card log (the uSD-card deck's binary "cfusdlog" format), read from its layout.

Written from the format as the firmware writes it (``src/deck/drivers/src/usddeck.c`` of
bitcraze/crazyflie-firmware); no code of another reader is used. All integers little-endian:

=========================  ======================================================================
field                      layout
=========================  ======================================================================
magic                      1 byte, 0xBC
version                    uint16: 1 (uint32 timestamps in ms) or 2 (uint64 timestamps in µs)
number of event types      uint16
per event type             uint16 id; NUL-terminated name (``fixedFrequency`` for the periodic
                           logging of ``config.txt``); uint16 number of variables; per variable a
                           NUL-terminated ``group.name(T)``, T one of B b H h I i (8/16/32-bit
                           unsigned/signed), f (float32), e (float16)
records, to the end        uint16 event id; timestamp (uint32 or uint64 per version); the
                           event's variables packed in the order of its header, no padding
CRC-32                     uint32, zlib's CRC-32 of every byte before it
=========================  ======================================================================

:func:`read_usd_log` returns each event type that has records as columns: ``timestamp`` in ms
(float) and each variable under its ``group.name``, as logged (the units are the firmware's; the
name map of :mod:`aerialftc.sysid.logvars` says what each means).
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np

MAGIC = 0xBC
VERSIONS = {1: ("<I", 1.0), 2: ("<Q", 1000.0)}  # timestamp format, units per ms
TYPE_CODES = "BbHhIife"


def is_usd_log(path) -> bool:
    """True when the file starts like an SD-card log (magic 0xBC, then version 1 or 2)."""
    try:
        with Path(path).open("rb") as fh:
            head = fh.read(3)
    except OSError:
        return False
    return len(head) == 3 and head[0] == MAGIC and struct.unpack("<H", head[1:3])[0] in VERSIONS


def _name(data: bytes, i: int, where: str) -> tuple[str, int]:
    end = data.find(b"\0", i)
    if end < 0:
        raise ValueError(f"{where}: unterminated name at byte {i}")
    try:
        return data[i:end].decode("ascii"), end + 1
    except UnicodeDecodeError:
        raise ValueError(f"{where}: name at byte {i} is not ASCII") from None


def _header(data: bytes, where: str):
    """Event types ``{id: (name, variable names, struct of the values)}`` and the records' start."""
    version, n_events = struct.unpack_from("<HH", data, 1)
    if version not in VERSIONS:
        raise ValueError(f"{where}: SD-card log version {version} is not 1 or 2")
    i, events = 5, {}
    for _ in range(n_events):
        if i + 2 > len(data):
            raise ValueError(f"{where}: header ends inside event type {len(events) + 1}")
        (event_id,) = struct.unpack_from("<H", data, i)
        name, i = _name(data, i + 2, where)
        if i + 2 > len(data):
            raise ValueError(f"{where}: header ends inside event type {name!r}")
        (n_vars,) = struct.unpack_from("<H", data, i)
        i += 2
        names, codes = [], "<"
        for _ in range(n_vars):
            var, i = _name(data, i, where)
            if len(var) < 4 or var[-3] != "(" or var[-1] != ")" or var[-2] not in TYPE_CODES:
                raise ValueError(f"{where}: event {name!r}: variable {var!r} is not 'name(T)'")
            names.append(var[:-3])
            codes += var[-2]
        if event_id in events:
            raise ValueError(f"{where}: event id {event_id} is declared twice")
        events[event_id] = (name, names, struct.Struct(codes))
    return version, events, i


def read_usd_log(path) -> dict[str, dict[str, np.ndarray]]:
    """Decode an SD-card log: ``{event name: {"timestamp": ms, "group.name": values}}``.

    Raises ValueError (one line) for a file that is not such a log, a header or record cut short,
    an unknown event id, or a CRC-32 that does not match (a corrupt or truncated file).
    """
    path = Path(path)
    where = f"SD-card log {str(path)!r}"
    data = path.read_bytes()
    if len(data) < 9 or data[0] != MAGIC:
        raise ValueError(f"{where} does not start with the SD-card log header (0xBC)")
    (crc,) = struct.unpack_from("<I", data, len(data) - 4)
    if zlib.crc32(data[:-4]) != crc:
        raise ValueError(f"{where}: CRC-32 does not match (the file is corrupt or truncated)")
    version, events, i = _header(data, where)
    stamp = struct.Struct(VERSIONS[version][0])
    rows: dict[int, list] = {e: [] for e in events}
    stamps: dict[int, list] = {e: [] for e in events}
    end = len(data) - 4
    while i < end:
        if i + 2 + stamp.size > end:
            raise ValueError(f"{where}: record at byte {i} is cut short")
        (event_id,) = struct.unpack_from("<H", data, i)
        if event_id not in events:
            raise ValueError(f"{where}: record at byte {i} has unknown event id {event_id}")
        (t,) = stamp.unpack_from(data, i + 2)
        i += 2 + stamp.size
        values = events[event_id][2]
        if i + values.size > end:
            raise ValueError(f"{where}: record at byte {i} is cut short")
        rows[event_id].append(values.unpack_from(data, i))
        stamps[event_id].append(t)
        i += values.size
    out = {}
    for event_id, (name, names, _) in events.items():
        if not stamps[event_id]:
            continue
        cols = {"timestamp": np.asarray(stamps[event_id], dtype=float) / VERSIONS[version][1]}
        table = np.asarray(rows[event_id], dtype=float).reshape(len(stamps[event_id]), -1)
        for j, var in enumerate(names):
            cols[var] = table[:, j]
        out[name] = cols
    return out


def write_usd_log(path, events: dict[str, dict[str, np.ndarray]], *, version: int = 2) -> Path:
    """Write events (as :func:`read_usd_log` returns them, variables as float32 ``f``) in the
    SD-card format, records interleaved by time; for tests and converters."""
    if version not in VERSIONS:
        raise ValueError(f"version must be 1 or 2, got {version!r}")
    fmt, per_ms = VERSIONS[version]
    out = bytearray([MAGIC]) + struct.pack("<HH", version, len(events))
    records = []
    for event_id, (name, cols) in enumerate(events.items()):
        names = [c for c in cols if c != "timestamp"]
        out += struct.pack("<H", event_id) + name.encode() + b"\0"
        out += struct.pack("<H", len(names))
        for var in names:
            out += f"{var}(f)".encode() + b"\0"
        values = struct.Struct("<" + "f" * len(names))
        for j, t in enumerate(np.asarray(cols["timestamp"], dtype=float)):
            body = values.pack(*(float(cols[v][j]) for v in names))
            records.append((t, event_id, struct.pack(fmt, int(round(t * per_ms))) + body))
    for _, event_id, body in sorted(records, key=lambda r: (r[0], r[1])):
        out += struct.pack("<H", event_id) + body
    out += struct.pack("<I", zlib.crc32(bytes(out)))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(bytes(out))
    return path


__all__ = ["is_usd_log", "read_usd_log", "write_usd_log"]
