"""Read an MCAP file record by record with every check MCAP offers, and tell a cut-short file from a
damaged one.

:func:`scan` walks the file with mcap's record-level ``StreamReader`` (``emit_chunks=True``,
``validate_crcs=True``) and checks, besides each record's own structure:

- every chunk's CRC of its uncompressed records (``breakup_chunk(validate_crc=True)``);
- the data section's CRC (``DataEnd.data_section_crc``, from the start of the file to ``DataEnd``;
  ``StreamReader`` checks it, when the writer stored one: omniant's recorder does, files written
  before it may not);
- the summary's CRC (``Footer.summary_crc``, from the summary's start through the footer's
  ``summary_offset_start``), which mcap's reader does not check;
- every attachment's CRC (re-serialised with mcap's own ``Attachment.write`` and compared byte for
  byte with the file, since mcap's reader skips it).

A file that ends with a footer and the closing magic was closed by its writer: any damage in it is
refused. A file that does not was cut short (process killed, disk full): the records that are
complete and whose CRCs check are kept, and :attr:`Scan.loss` says where the file ends and what is
lost. A damaged record that the file still holds whole is refused either way, so the prefix kept is
never a corrupt one. The summary section is read for its checks only: channels, schemas, messages and
metadata come from the data section.

Errors are ``error(text)`` (an ``OmniantError`` subclass given by the caller), one line naming the
file, the byte offset of the record and what is wrong.
"""

from __future__ import annotations

import io
import struct
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Final

from mcap.data_stream import RecordBuilder
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import Attachment, Channel, Chunk, DataEnd, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import MAGIC_SIZE, CRCValidationError, StreamReader, breakup_chunk

from omniant.core.errors import OmniantError

__all__ = ["Scan", "scan"]

_MAGIC: Final = b"\x89MCAP0\r\n"
_RECORD_HEAD: Final = struct.Struct("<BQ")  # opcode, record length
_FOOTER_SIZE: Final = _RECORD_HEAD.size + 8 + 8 + 4  # opcode, length, summary_start, offset start, crc
_FOOTER_CRC_SPAN: Final = _RECORD_HEAD.size + 8 + 8  # what summary_crc covers of the footer itself


def _parse_errors() -> tuple[type[BaseException], ...]:
    """What mcap and its decompressors raise on bytes that are not what a record says they are."""
    errors: list[type[BaseException]] = [
        McapError, ValueError, struct.error, EOFError, LookupError, ArithmeticError, MemoryError,
        RuntimeError,  # lz4.frame's decompression errors
    ]  # fmt: skip
    try:
        import zstandard

        errors.append(zstandard.ZstdError)
    except ImportError:  # pragma: no cover - mcap's zstd support is optional
        pass
    return tuple(errors)


_PARSE_ERRORS: Final = _parse_errors()


@dataclass
class Scan:
    """What a file holds, data section only, in file order.

    ``messages`` are ``(byte offset of their record or chunk, Message)``; ``loss`` is None for a
    closed file, else one sentence on where the file ends and what is lost."""

    header: Header | None = None
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    messages: list[tuple[int, Message]] = field(default_factory=list)
    metadata: list[Metadata] = field(default_factory=list)
    data_end: DataEnd | None = None
    footer: Footer | None = None
    loss: str | None = None


def _name(opcode: int) -> str:
    try:
        return Opcode(opcode).name.lower().replace("_", " ")
    except ValueError:
        return f"unknown (opcode 0x{opcode:02x})"


def _head(f: IO[bytes], at: int) -> tuple[int, int] | None:
    """``(opcode, length)`` of the record at byte ``at``, None if the file has fewer than 9 bytes there."""
    f.seek(at)
    raw = f.read(_RECORD_HEAD.size)
    return _RECORD_HEAD.unpack(raw) if len(raw) == _RECORD_HEAD.size else None


def _closed(f: IO[bytes], size: int) -> bool:
    """The file ends with a footer record and the closing magic: its writer finished it."""
    if size < 2 * MAGIC_SIZE + _FOOTER_SIZE:
        return False
    f.seek(size - MAGIC_SIZE - _FOOTER_SIZE)
    tail = f.read(MAGIC_SIZE + _FOOTER_SIZE)
    opcode, length = _RECORD_HEAD.unpack_from(tail)
    return tail[-MAGIC_SIZE:] == _MAGIC and opcode == Opcode.FOOTER and length == _FOOTER_SIZE - 9


def _check_attachment(f: IO[bytes], at: int, rec: Attachment) -> bool:
    """The attachment's bytes in the file are what mcap writes for its fields (its CRC included)."""
    builder = RecordBuilder()
    rec.write(builder)
    expected: bytes = builder.end()  # type: ignore[no-untyped-call]
    here = f.tell()
    f.seek(at)
    ok = bool(f.read(len(expected)) == expected)
    f.seek(here)
    return ok


def _check_summary_crc(f: IO[bytes], size: int, footer: Footer) -> tuple[int, int] | None:
    """``(stored, computed)`` if the footer's summary CRC does not match the file, else None."""
    if footer.summary_crc == 0:
        return None
    footer_at = size - MAGIC_SIZE - _FOOTER_SIZE
    start = footer.summary_start or footer_at
    if not MAGIC_SIZE <= start <= footer_at:
        return footer.summary_crc, -1
    f.seek(start)
    computed = zlib.crc32(f.read(footer_at + _FOOTER_CRC_SPAN - start))
    return None if computed == footer.summary_crc else (footer.summary_crc, computed)


def _describe_time(scan_: Scan) -> str:
    if not scan_.messages:
        return ""
    t = max(m.log_time for _, m in scan_.messages) * 1e-9
    return f" up to log time {t:.3f} s"


def scan(path: Path, error: Callable[[str], OmniantError], noun: str = "recording") -> Scan:
    """Read ``path`` (module docstring). Raises ``error(text)`` for a damaged file and lets
    ``OSError`` through for one that cannot be read at all."""
    with path.open("rb") as f:
        size = f.seek(0, io.SEEK_END)
        closed = _closed(f, size)
        f.seek(0)
        return _scan(f, size, closed, path, error, noun)


def _scan(
    f: IO[bytes], size: int, closed: bool, p: Path, error: Callable[[str], OmniantError], noun: str
) -> Scan:
    out = Scan()
    reader = StreamReader(f, emit_chunks=True, validate_crcs=True, record_size_limit=size)
    start = MAGIC_SIZE  # the byte where the record being read begins
    records = reader.records
    try:
        if size < MAGIC_SIZE or f.read(MAGIC_SIZE) != _MAGIC:
            raise error(f"{p}: not an MCAP {noun} (it does not start with the MCAP magic)")
        f.seek(0)
        for rec in records:
            _take(out, rec, start, f, p, error, noun)
            start = f.tell()
    except CRCValidationError as exc:
        if not isinstance(exc.record, DataEnd):
            raise error(f"{p}: damaged {noun}: the record at byte {start} fails its CRC check") from None
        raise error(
            f"{p}: damaged {noun}: the data section (bytes 0-{start}) fails its CRC check (stored "
            f"{exc.expected:#010x}, computed {exc.actual:#010x}): a byte in it was altered"
        ) from None
    except _PARSE_ERRORS as exc:
        cut = _truncation(f, size, closed, start, out)
        if cut is None:
            what = "the closing magic" if out.footer is not None else "the record"
            raise error(f"{p}: damaged {noun}: {what} at byte {start} is unreadable ({_why(exc)})") from None
        out.loss = cut
        return out
    if out.footer is None or out.data_end is None:  # pragma: no cover - StreamReader stops at the footer
        raise error(f"{p}: damaged {noun}: no footer")
    bad = _check_summary_crc(f, size, out.footer)
    if bad is not None:
        raise error(
            f"{p}: damaged {noun}: the summary fails its CRC check (stored {bad[0]:#010x}, "
            f"computed {bad[1]:#010x}; summary from byte {out.footer.summary_start})"
        )
    return out


def _why(exc: BaseException) -> str:
    text = str(exc).splitlines()[0] if str(exc) else ""
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _take(
    out: Scan, rec: object, at: int, f: IO[bytes], p: Path, error: Callable[[str], OmniantError], noun: str
) -> None:
    """Add one top-level record read at byte ``at`` to ``out``, with its checks."""
    if out.header is None and not isinstance(rec, Header):
        raise error(f"{p}: damaged {noun}: the first record (byte {at}) is not a header")
    if isinstance(rec, Footer):
        if out.data_end is None:
            raise error(f"{p}: damaged {noun}: a footer at byte {at} before the data end record")
        out.footer = rec
        return
    if out.data_end is not None:  # the summary: read for its CRC only
        return
    if isinstance(rec, Header):
        if out.header is not None:
            raise error(f"{p}: damaged {noun}: a second header at byte {at}")
        out.header = rec
    elif isinstance(rec, DataEnd):
        out.data_end = rec  # StreamReader has checked the data section's CRC against it
    elif isinstance(rec, Chunk):
        try:
            inner = breakup_chunk(rec, validate_crc=True)
        except _PARSE_ERRORS as exc:
            t0, t1 = rec.message_start_time * 1e-9, rec.message_end_time * 1e-9
            what = (
                f"fails its CRC check (stored {exc.expected:#010x}, computed {exc.actual:#010x})"
                if isinstance(exc, CRCValidationError)
                else f"is unreadable ({_why(exc)})"
            )
            raise error(
                f"{p}: damaged {noun}: the chunk at byte {at} (messages logged {t0:.3f}-{t1:.3f} s) {what}"
            ) from None
        for r in inner:
            _take(out, r, at, f, p, error, noun)
    elif isinstance(rec, Schema):
        out.schemas[rec.id] = rec
    elif isinstance(rec, Channel):
        if rec.schema_id != 0 and rec.schema_id not in out.schemas:
            raise error(f"{p}: damaged {noun}: channel {rec.topic!r} (byte {at}) names no known schema")
        out.channels[rec.id] = rec
    elif isinstance(rec, Message):
        if rec.channel_id not in out.channels:
            raise error(f"{p}: damaged {noun}: a message at byte {at} is on no known channel")
        out.messages.append((at, rec))
    elif isinstance(rec, Metadata):
        out.metadata.append(rec)
    elif isinstance(rec, Attachment) and not _check_attachment(f, at, rec):
        raise error(f"{p}: damaged {noun}: the attachment {rec.name!r} at byte {at} fails its CRC check")


def _truncation(f: IO[bytes], size: int, closed: bool, start: int, out: Scan) -> str | None:
    """Why reading stopped at byte ``start`` if the file was cut short there (it was never closed and
    the record there runs past its end), else None: the record is damaged."""
    if closed:
        return None
    n = len(out.messages)
    if out.footer is not None:  # only the closing magic is missing
        if size - start >= MAGIC_SIZE:
            return None
        return f"read {n} messages; the file ends in its closing magic at byte {size}: nothing is lost"
    head = _head(f, start)
    if head is not None and start + _RECORD_HEAD.size + head[1] <= size:
        return None  # the record is all there, and unreadable: damage, not a cut
    if out.data_end is not None:
        return (
            f"read {n} messages; the file ends in its summary at byte {size}: every message is there"
            + (" (the data section's CRC checks)" if out.data_end.data_section_crc else "")
        )
    where = (
        f"after a complete record at byte {size}"
        if start >= size
        else f"mid-record at byte {size} (a {_name(head[0])} record from byte {start} of "
        f"{_RECORD_HEAD.size + head[1]} bytes)"
        if head is not None
        else f"mid-record at byte {size} (a record header at byte {start})"
    )
    return (
        f"read {n} messages{_describe_time(out)}; the file ends {where} and has no summary "
        "(its writer did not close it): anything recorded after that is lost"
    )
