"""SCIP 2.0 codec for the Hokuyo URG-04LX(-UG01): pure bytes in, values out (no I/O, no clock).

Wire format (Hokuyo C-42-03320B "SCIP2.0 standard" §6–§9; project notes ``PROTOCOLS.md`` §1):

- A reply is ``echo LF status sum LF [data sum LF]* LF``: it always ends with two LFs.
- ``sum`` = ``(sum of the line's bytes before the sum char) & 0x3F) + 0x30``. Status lines sum the two
  status characters; ``KEY:value;sum`` lines of VV/PP/II sum the text before the ``;`` (URG_C also
  accepts a sum that includes the ``;``; so does :func:`parse_info`); data lines sum their payload.
- Values are 6-bit characters ``ch - 0x30``, most significant first: 2 chars (max 4095), 3 chars
  (max 262143, GD/MD), 4 chars (time stamps, 24-bit milliseconds). One value can span two
  64-character data lines, so payloads are concatenated before decoding.
- The ``SCIP2.0`` switch answers a single-character status ``0`` without a sum (SCIP 1.1 style), or
  ``0Ee`` on a UG01 already in SCIP 2.0 (observed, rtf_urg); both are accepted.

Validation is strict so that a corrupted line never yields a distance: every line is length-checked,
every data character must lie in ``0x30..0x6F`` and every sum must match. Because a sum only sees
the low 6 bits, a byte changed by 64 or 128 would escape it, but such a byte always falls outside
``0x30..0x6F``; so any single corrupted byte of a scan reply raises :class:`ScipError`. The same
blind spot is closed elsewhere: status characters must be ``0-9`` / ``A-Z`` (a ``0`` turned ``p``
keeps the sum, and is a framing error, not a sensor status), and the numeric fields of PP (decimal)
and II ``TIME`` (hex) must be numbers. Free text of VV/PP/II (``MODL``, ``FIRM``...) cannot be
checked beyond its sum and ASCII.

Ranges (:func:`ranges_from_mm`, REP 117 as in :class:`omniant.core.types.LaserScan`): a value in
``[dmin, dmax]`` mm is a distance; ``0`` ("possibly an object at 22 m", SCIP-SPEC Table 3: no return)
is ``+inf``; any other value (error codes 1..19, or above ``dmax``) is ``nan``. Never a distance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from omniant.core.errors import OmniantError
from omniant.core.types import FloatArray, IntArray

LF = b"\n"
DATA_LINE_CHARS = 64  # SCIP-SPEC §7: data are split into lines of at most 64 characters
CHAR_MIN, CHAR_MAX = 0x30, 0x6F  # 0x30 + 0..63
STATUS_CHARS = frozenset(b"0123456789ABCDEFGHIJKLMNOPQRSTUVWXYZ")  # every code of SCIP-SPEC §8-§9
_DEC, _HEX = "0123456789", "0123456789ABCDEFabcdef"
NUMERIC_INFO: dict[bytes, dict[str, str]] = {  # VV/PP/II fields that are numbers: key -> their digits
    b"PP": dict.fromkeys(("DMIN", "DMAX", "ARES", "AMIN", "AMAX", "AFRT", "SCAN"), _DEC),
    b"II": {"TIME": _HEX},  # hex milliseconds, e.g. 081615 (PROTOCOLS.md §1.5)
}

COMMON_ERRORS = {
    "0A": "cannot create reply internally",
    "0B": "buffer shortage or command repeated",
    "0C": "insufficient parameters 1",
    "0D": "undefined command 1",
    "0E": "undefined command 2",
    "0F": "insufficient parameters 2",
    "0G": "string longer than 16 characters",
    "0H": "invalid characters in string",
    "0I": "firmware-update mode",
}
_SCAN_ERRORS = {
    "01": "bad start step",
    "02": "bad end step",
    "03": "bad cluster count",
    "04": "end step out of range",
    "05": "end step before start step",
}
COMMAND_ERRORS: dict[str, dict[str, str]] = {
    "MD": {**_SCAN_ERRORS, "06": "bad scan interval", "07": "bad number of scans"},
    "GD": {**_SCAN_ERRORS, "10": "laser is off (send BM first)"},
    "BM": {"01": "laser malfunction", "02": "laser already on"},
    "TM": {"01": "bad control code", "02": "already in adjust mode", "03": "already out of adjust mode",
           "04": "not in adjust mode"},
}
COMMAND_ERRORS["MS"] = COMMAND_ERRORS["MD"]
COMMAND_ERRORS["GS"] = COMMAND_ERRORS["GD"]


class ScipError(OmniantError):
    """A SCIP 2.0 reply or value is invalid. ``what`` says why; ``line`` (0 = echo) and ``offset``
    (byte offset in the reply) say where, when known."""

    def __init__(self, what: str, line: int | None = None, offset: int | None = None) -> None:
        self.what, self.line, self.offset = what, line, offset
        where = "" if line is None else f" (line {line}, byte {offset})"
        super().__init__(f"SCIP: {what}{where}")


class ScipFramingError(ScipError):
    """Truncated reply, wrong line count or length, or a character outside the encoding."""


class ScipChecksumError(ScipError):
    """A line's sum character does not match its content."""


class ScipEchoError(ScipError):
    """The reply's echo is not the command that was sent."""


class ScipStatusError(ScipError):
    """The sensor answered with an error status; ``status`` is the 2-character code."""

    def __init__(self, command: str, status: str, line: int | None = None, offset: int | None = None):
        self.command, self.status = command, status
        meaning = COMMAND_ERRORS.get(command, {}).get(status) or COMMON_ERRORS.get(status, "error")
        super().__init__(f"{command} answered status {status!r}: {meaning}", line, offset)


def status_meaning(command: str, status: str) -> str:
    """Human text for ``status`` answered to ``command`` (SCIP-SPEC §8–§9)."""
    if status in ("00", "99"):
        return "ok" if status == "00" else "scan data follow"
    return COMMAND_ERRORS.get(command, {}).get(status) or COMMON_ERRORS.get(status, "unknown error")


# ----------------------------------------------------------------------------- characters and sums
def checksum(line: bytes) -> int:
    """The sum character (as a byte value) of ``line``: ``(sum(line) & 0x3F) + 0x30``."""
    return (sum(line) & 0x3F) + 0x30


def encode(value: int, width: int) -> bytes:
    """``value`` as ``width`` 6-bit characters, most significant first (``encode(1234, 2) == b"CB"``)."""
    if not 0 <= value < 1 << (6 * width):
        raise ScipError(f"value {value} does not fit in {width} SCIP characters")
    return bytes(((value >> (6 * (width - 1 - k))) & 0x3F) + 0x30 for k in range(width))


def decode(chars: bytes) -> int:
    """The integer of 6-bit characters ``chars`` (``decode(b"1Dh") == 5432``)."""
    value = 0
    for pos, ch in enumerate(chars):
        if not CHAR_MIN <= ch <= CHAR_MAX:
            raise ScipFramingError(f"byte 0x{ch:02x} at position {pos} is not a SCIP character", None, pos)
        value = (value << 6) | (ch - 0x30)
    return value


def encode_array(values: IntArray, width: int) -> bytes:
    """``(N,)`` non-negative integers as ``N * width`` characters (vectorised :func:`encode`)."""
    v = np.asarray(values, dtype=np.int64).reshape(-1)
    if v.size and (v.min() < 0 or v.max() >= 1 << (6 * width)):
        raise ScipError(f"values outside 0..{(1 << (6 * width)) - 1} for {width}-character encoding")
    shifts = 6 * np.arange(width - 1, -1, -1, dtype=np.int64)  # (width,)
    chars = ((v[:, None] >> shifts[None, :]) & 0x3F) + 0x30  # (N, width)
    return chars.astype(np.uint8).tobytes()


def decode_array(payload: bytes, width: int) -> IntArray:
    """``len(payload) / width`` values from concatenated characters, shape ``(N,)`` int64.

    ``c = frombuffer(payload) - 0x30`` reshaped ``(N, width)``; ``value = sum_k c[:, k] << 6 (width-1-k)``.
    Raises :class:`ScipFramingError` naming the first character outside ``0x30..0x6F`` (its
    position in ``payload`` is the error's ``offset``).
    """
    if len(payload) % width:
        raise ScipFramingError(f"{len(payload)} data characters is not a multiple of {width}")
    raw = np.frombuffer(payload, dtype=np.uint8)
    c = raw.astype(np.int64) - 0x30
    bad = (c < 0) | (c > 0x3F)
    if bad.any():
        pos = int(np.argmax(bad))
        what = f"byte 0x{raw[pos]:02x} at data position {pos} is not a SCIP character"
        raise ScipFramingError(what, None, pos)
    c = c.reshape(-1, width)
    out = c[:, 0].copy()
    for k in range(1, width):
        out <<= 6
        out |= c[:, k]
    return out


def data_lines(payload: bytes) -> bytes:
    """``payload`` split into 64-character lines, each followed by its sum and LF (no final LF)."""
    parts = []
    for i in range(0, len(payload), DATA_LINE_CHARS):
        chunk = payload[i : i + DATA_LINE_CHARS]
        parts.append(chunk + bytes([checksum(chunk)]) + LF)
    return b"".join(parts)


def status_line(status: str) -> bytes:
    """``status`` (2 characters) with its sum and LF, e.g. ``b"00P\\n"``."""
    s = status.encode("ascii")
    return s + bytes([checksum(s)]) + LF


# ----------------------------------------------------------------------------- command builders
def _check_step(name: str, value: int, width: int) -> None:
    if not 0 <= value < 10**width:
        raise ScipError(f"{name} {value} does not fit in {width} decimal digits")


def cmd_gd(start: int, end: int, cluster: int = 1) -> bytes:
    """``GD<start:4><end:4><cluster:2>LF``: one 3-character scan of the latest data (SCIP-SPEC §8.1)."""
    for name, v, w in (("start", start, 4), ("end", end, 4), ("cluster", cluster, 2)):
        _check_step(name, v, w)
    return b"GD%04d%04d%02d\n" % (start, end, cluster)


def cmd_md(start: int, end: int, cluster: int = 1, interval: int = 0, scans: int = 0) -> bytes:
    """``MD<start:4><end:4><cluster:2><interval:1><scans:2>LF``; ``scans = 0`` streams until QT/RS."""
    for name, v, w in (("start", start, 4), ("end", end, 4), ("cluster", cluster, 2),
                       ("interval", interval, 1), ("scans", scans, 2)):
        _check_step(name, v, w)
    return b"MD%04d%04d%02d%01d%02d\n" % (start, end, cluster, interval, scans)


CMD_SCIP2 = b"SCIP2.0\n"
CMD_VV, CMD_PP, CMD_II = b"VV\n", b"PP\n", b"II\n"
CMD_BM, CMD_QT, CMD_RS = b"BM\n", b"QT\n", b"RS\n"


# ----------------------------------------------------------------------------- reply framing
@dataclass(frozen=True, slots=True)
class Reply:
    """One framed reply: ``echo`` text, 2-character ``status`` (``"0"`` for a SCIP 1.1 style status)
    and the data ``lines`` (without LF); ``offsets[i]`` is the byte offset of line ``i`` (0 = echo)."""

    echo: bytes
    status: str
    lines: tuple[bytes, ...]
    offsets: tuple[int, ...]


def split_reply(data: bytes) -> Reply:
    """Frame one complete reply (ending with LF LF) and check the status line's sum.

    Data lines are returned unchecked (their sum rule depends on the command).
    """
    if len(data) < 2 or not data.endswith(b"\n\n"):
        raise ScipFramingError("reply truncated: it does not end with LF LF", None, len(data))
    lines = data[:-2].split(LF)
    offsets = [0]
    for ln in lines[:-1]:
        offsets.append(offsets[-1] + len(ln) + 1)
    if b"" in lines:
        i = lines.index(b"")
        raise ScipFramingError("empty line inside a reply", i, offsets[i])
    if len(lines) < 2:
        raise ScipFramingError("reply has no status line", 1, offsets[-1] + len(lines[-1]))
    echo, st = lines[0], lines[1]
    if len(st) == 1 and st == b"0":  # SCIP 1.1-style status of the SCIP2.0 switch
        status = "0"
    elif len(st) == 3:
        if st[2] != checksum(st[:2]):
            raise ScipChecksumError(f"status line {st!r} has a bad sum", 1, offsets[1])
        if not all(ch in STATUS_CHARS for ch in st[:2]):  # e.g. '0' -> 'p': a change of 64 the sum misses
            raise ScipFramingError(f"status line {st!r} is not a status code (0-9, A-Z)", 1, offsets[1])
        status = st[:2].decode("ascii")
    else:
        raise ScipFramingError(f"status line {st!r} is not 2 characters and a sum", 1, offsets[1])
    return Reply(echo, status, tuple(lines[2:]), tuple(offsets))


def _check_echo(reply: Reply, expected: bytes | None) -> None:
    if expected is not None:
        want = expected.rstrip(b"\r\n")
        if reply.echo != want:
            raise ScipEchoError(f"echo {reply.echo!r} is not the command {want!r}", 0, 0)


def parse_simple(data: bytes, expected: bytes, ok: tuple[str, ...] = ("00",)) -> str:
    """Check a data-less reply (BM, QT, RS, SCIP2.0, the first MD reply) and return its status.

    Raises :class:`ScipStatusError` for a status not in ``ok``.
    """
    r = split_reply(data)
    _check_echo(r, expected)
    if r.lines:
        raise ScipFramingError("unexpected data lines", 2, r.offsets[2])
    if r.status not in ok:
        raise ScipStatusError(r.echo[:2].decode("ascii", "replace"), r.status, 1, r.offsets[1])
    return r.status


def parse_info(data: bytes, expected: bytes) -> dict[str, str]:
    """VV / PP / II reply as ``{KEY: value}`` from its ``KEY:value;sum`` lines; the values in
    :data:`NUMERIC_INFO` (PP's DMIN..SCAN, II's TIME) must be numbers (:class:`ScipFramingError`)."""
    r = split_reply(data)
    _check_echo(r, expected)
    if r.status != "00":
        raise ScipStatusError(r.echo[:2].decode("ascii", "replace"), r.status, 1, r.offsets[1])
    info: dict[str, str] = {}
    for i, ln in enumerate(r.lines, start=2):
        off = r.offsets[i]
        if len(ln) < 4 or ln[-2] != 0x3B or 0x3A not in ln[:-2]:  # ';' and ':'
            raise ScipFramingError(f"line {ln!r} is not KEY:value;sum", i, off)
        if ln[-1] not in (checksum(ln[:-2]), checksum(ln[:-1])):
            raise ScipChecksumError(f"line {ln!r} has a bad sum", i, off)
        try:
            key, value = ln[:-2].decode("ascii").split(":", 1)
        except UnicodeDecodeError:
            raise ScipFramingError(f"line {ln!r} is not ASCII", i, off) from None
        digits = NUMERIC_INFO.get(r.echo, {}).get(key)
        if digits is not None and not (value and all(ch in digits for ch in value)):
            raise ScipFramingError(f"line {ln!r}: {key} {value!r} is not a number", i, off)
        info[key] = value
    return info


@dataclass(frozen=True, slots=True)
class ScanReply:
    """A GD/GS or MD/MS scan block: ``values`` ``(N,)`` raw sensor values (mm or error codes <
    DMIN), ``timestamp_ms`` the sensor's 24-bit clock, the request's ``start``, ``end``, ``cluster``,
    and for MD/MS the ``remaining`` scans announced in the echo (``None`` for GD/GS)."""

    command: str
    start: int
    end: int
    cluster: int
    remaining: int | None
    timestamp_ms: int
    values: IntArray


def _echo_fields(echo: bytes) -> tuple[str, int, int, int, int | None]:
    cmd = echo[:2].decode("ascii", "replace")
    n = {"GD": 12, "GS": 12, "MD": 15, "MS": 15}.get(cmd)
    if n is None or len(echo) != n or not echo[2:].isdigit():
        raise ScipFramingError(f"echo {echo!r} is not a GD/GS/MD/MS command", 0, 0)
    start, end, cluster = int(echo[2:6]), int(echo[6:10]), int(echo[10:12])
    remaining = int(echo[13:15]) if n == 15 else None
    return cmd, start, end, cluster, remaining


def parse_scan(data: bytes, expected: bytes | None = None) -> ScanReply:
    """A GD/GS reply or an MD/MS scan block (status ``99``) with every line checked.

    ``expected`` is the command sent; for MD/MS the echo's last two digits (remaining scans) may
    differ from it. Values are 3 characters for GD/MD, 2 for GS/MS; their count must be
    ``ceil((end - start + 1) / max(cluster, 1))``.
    """
    r = split_reply(data)
    if expected is not None:  # first: a reply to another command (QT, BM...) is foreign, not corrupt
        want = expected.rstrip(b"\r\n")
        if want[:2] in (b"MD", b"MS"):
            same = len(r.echo) == len(want) and r.echo[:-2] == want[:-2]
        else:
            same = r.echo == want
        if not same:
            raise ScipEchoError(f"echo {r.echo!r} does not answer {want!r}", 0, 0)
    cmd, start, end, cluster, remaining = _echo_fields(r.echo)
    ok = "99" if remaining is not None else "00"
    if r.status != ok:
        raise ScipStatusError(cmd, r.status, 1, r.offsets[1])
    if end < start:
        raise ScipFramingError(f"echo {r.echo!r} has end < start", 0, 0)
    if not r.lines or len(r.lines[0]) != 5:
        raise ScipFramingError("missing or malformed time-stamp line", 2,
                               r.offsets[2] if r.lines else len(data) - 1)
    ts = r.lines[0]
    if ts[4] != checksum(ts[:4]):
        raise ScipChecksumError(f"time-stamp line {ts!r} has a bad sum", 2, r.offsets[2])
    try:
        timestamp = decode(ts[:4])
    except ScipFramingError as e:  # a character changed by 64: the sum cannot see it
        raise ScipFramingError(e.what, 2, r.offsets[2] + (e.offset or 0)) from None
    body = r.lines[1:]
    for j, ln in enumerate(body):
        i = j + 3
        full = len(ln) == DATA_LINE_CHARS + 1
        if not (full or (j == len(body) - 1 and 2 <= len(ln) <= DATA_LINE_CHARS + 1)):
            raise ScipFramingError(f"data line of {len(ln)} bytes", i, r.offsets[i])
        if ln[-1] != checksum(ln[:-1]):
            raise ScipChecksumError("data line has a bad sum", i, r.offsets[i])
    width = 3 if cmd[1] == "D" else 2
    count = -(-(end - start + 1) // max(cluster, 1))
    payload = b"".join(ln[:-1] for ln in body)
    if len(payload) != count * width:
        raise ScipFramingError(f"{len(payload)} data characters, expected {count * width}", 3,
                               r.offsets[3] if body else len(data) - 1)
    try:
        values = decode_array(payload, width)
    except ScipFramingError as e:  # name the line and byte of the bad character
        line, col = divmod(e.offset or 0, DATA_LINE_CHARS)  # every line but the last holds 64
        raise ScipFramingError(e.what, 3 + line, r.offsets[3 + line] + col) from None
    return ScanReply(cmd, start, end, cluster, remaining, timestamp, values)


def ranges_from_mm(values: IntArray, dmin_mm: int = 20, dmax_mm: int = 5600) -> FloatArray:
    """Raw values ``(N,)`` to REP 117 ranges in metres ``(N,)``: ``v / 1000`` for ``dmin <= v <=
    dmax``, ``+inf`` for ``v == 0`` (no return), ``nan`` for error codes and values above ``dmax``."""
    v = np.asarray(values, dtype=np.int64)
    out = np.where((v >= dmin_mm) & (v <= dmax_mm), v / 1000.0, np.nan)
    out[v == 0] = np.inf
    return out
