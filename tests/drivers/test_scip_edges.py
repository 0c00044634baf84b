"""SCIP 2.0 codec at its edges: the corruptions the 6-bit sum cannot see, line-length rules, MD echoes
with a non-zero interval, clusters, and every limit pinned to an exact outcome (class, message, line,
byte), so that a one-token change to a check fails here."""

from __future__ import annotations

import math

import numpy as np
import pytest

from omniant.drivers import scip
from omniant.drivers.scip import (
    ScipChecksumError,
    ScipEchoError,
    ScipError,
    ScipFramingError,
    ScipStatusError,
)

GD_CMD = b"GD0044004601\n"
GD_REPLY = b"GD0044004601\n00P\nm2@0?\n1Dh00D000A\n\n"  # as in test_scip.py: 5432, 20, 0 at 16 000 000 ms


def sum_of(line: bytes) -> bytes:
    return line + bytes([scip.checksum(line)])


def reply(echo: bytes, status: bytes, *lines: bytes) -> bytes:
    """``echo LF status+sum LF [line+sum LF]* LF`` (sums computed here)."""
    return echo + b"\n" + sum_of(status) + b"\n" + b"".join(sum_of(ln) + b"\n" for ln in lines) + b"\n"


def scan_reply(cmd: bytes, values: list[int], width: int = 3, ts: int = 1234, status: bytes = b"00") -> bytes:
    payload = scip.encode_array(np.array(values, dtype=np.int64), width)
    return (cmd + b"\n" + sum_of(status) + b"\n" + sum_of(scip.encode(ts, 4)) + b"\n"
            + scip.data_lines(payload) + b"\n")


def error_of(fn: object, *args: object) -> ScipError:
    with pytest.raises(ScipError) as e:
        fn(*args)  # type: ignore[operator]
    return e.value


# --- what the sum cannot see: a byte changed by 64 ('0' 0x30 -> 'p' 0x70) ------------------------------
def test_the_premise_a_change_of_64_keeps_the_sum() -> None:
    assert scip.checksum(b"p0") == scip.checksum(b"00") == ord("P")
    assert scip.checksum(b"m2@p") == scip.checksum(b"m2@0")


@pytest.mark.parametrize("status", [b"p0P", b"0pP", b"pEe"])
def test_status_changed_by_64_is_framing_not_a_sensor_status(status: bytes) -> None:
    data = b"BM\n" + status + b"\n\n"
    e = error_of(scip.split_reply, data)
    assert type(e) is ScipFramingError and (e.line, e.offset) == (1, 3)
    assert e.what == f"status line {status!r} is not a status code (0-9, A-Z)"
    e = error_of(scip.parse_simple, data, scip.CMD_BM, ("00", "02"))
    assert type(e) is ScipFramingError
    e = error_of(scip.parse_simple, b"SCIP2.0\np\n\n", scip.CMD_SCIP2, ("0", "0E"))  # SCIP 1.1 style '0'
    assert type(e) is ScipFramingError


def test_every_status_code_of_the_spec_is_accepted() -> None:
    for code in ["00", "99", "0A", "0I", "0Z", "10", "98", "Z9", "02"]:
        assert scip.split_reply(reply(b"BM", code.encode())).status == code


def test_time_stamp_changed_by_64_names_line_and_byte() -> None:
    bad = GD_REPLY.replace(b"m2@0?", b"m2@p?")
    e = error_of(scip.parse_scan, bad, GD_CMD)
    assert type(e) is ScipFramingError
    assert (e.what, e.line, e.offset) == ("byte 0x70 at position 3 is not a SCIP character", 2, 17 + 3)


def test_data_changed_by_64_names_line_and_byte() -> None:
    bad = GD_REPLY.replace(b"1Dh00D000A", b"1Dh00D00pA")  # the last value's '0' -> 'p': 64 (> 63)
    e = error_of(scip.parse_scan, bad, GD_CMD)
    assert type(e) is ScipFramingError and e.what == "byte 0x70 at data position 8 is not a SCIP character"
    assert (e.line, e.offset) == (3, GD_REPLY.index(b"1Dh") + 8)
    # on the fourth line of a full scan: the error names that line and the byte in it
    full = scan_reply(b"GD0044072501", list(range(682)))
    lines = full.split(b"\n")
    ln = bytearray(lines[5])
    ln[10] = ln[10] + 64 if ln[10] < 0x40 else ln[10] - 64  # invisible to the line's sum
    lines[5] = bytes(ln)
    e = error_of(scip.parse_scan, b"\n".join(lines), b"GD0044072501\n")
    assert (type(e), e.line) == (ScipFramingError, 5)
    assert e.offset == sum(len(x) + 1 for x in lines[:5]) + 10


def test_numeric_info_fields_changed_by_64_are_rejected() -> None:
    pp = b"PP\n00P\nDMIN:2p;4\n\n"  # 'DMIN:20;4' with '0' -> 'p': same sum
    e = error_of(scip.parse_info, pp, scip.CMD_PP)
    assert type(e) is ScipFramingError and (e.line, e.offset) == (2, 7)
    assert e.what == "line b'DMIN:2p;4': DMIN '2p' is not a number"
    ii = b"II\n00P\nTIME:p81615;N\n\n"  # II's TIME is hex: '081615' with '0' -> 'p'
    assert type(error_of(scip.parse_info, ii, scip.CMD_II)) is ScipFramingError
    assert scip.parse_info(b"II\n00P\nTIME:081615;N\n\n", scip.CMD_II) == {"TIME": "081615"}
    hexa = b"II\n00P\nTIME:aBf9;" + bytes([scip.checksum(b"TIME:aBf9")]) + b"\n\n"
    assert scip.parse_info(hexa, scip.CMD_II) == {"TIME": "aBf9"}  # hex digits of either case
    ln = b"SCAN:;" + bytes([scip.checksum(b"SCAN:")])
    e = error_of(scip.parse_info, b"PP\n00P\n" + ln + b"\n\n", scip.CMD_PP)
    assert e.what == f"line {ln!r}: SCAN '' is not a number"  # an empty number
    # the same field in a reply that is not PP is text: VV has no numeric fields
    assert scip.parse_info(b"VV\n00P\nDMIN:2p;4\n\n", scip.CMD_VV) == {"DMIN": "2p"}
    # free text cannot be checked beyond its sum: the limit, as documented
    assert scip.parse_info(b"PP\n00P\nMODL:URG-p4LX;" + bytes([scip.checksum(b"MODL:URG-04LX")]) + b"\n\n",
                           scip.CMD_PP) == {"MODL": "URG-p4LX"}


@pytest.mark.parametrize("delta", [64, -64, 128, -128])
def test_every_sum_invisible_byte_change_is_rejected_and_never_a_status(delta: int) -> None:
    full = scan_reply(b"GD0044072501", [int(v) for v in np.random.default_rng(5).integers(0, 6000, 682)])
    for pos, byte in enumerate(full):
        if not 0 <= byte + delta <= 255:
            continue
        bad = bytearray(full)
        bad[pos] = byte + delta
        with pytest.raises(ScipError) as e:
            scip.parse_scan(bytes(bad), b"GD0044072501\n")
        assert not isinstance(e.value, ScipStatusError), (pos, e.value)


# --- data line lengths -------------------------------------------------------------------------------
def test_only_the_last_data_line_may_be_short() -> None:
    values = list(range(100, 122))  # 22 values x 3 = 66 characters: lines of 64 and 2
    payload = scip.encode_array(np.array(values), 3)
    echo = b"GD0044006501"
    good = reply(echo, b"00", scip.encode(7, 4), payload[:64], payload[64:])
    assert scip.parse_scan(good).values.tolist() == values
    bad = reply(echo, b"00", scip.encode(7, 4), payload[:2], payload[2:])  # 2 then 64: sums fine
    e = error_of(scip.parse_scan, bad)
    assert (type(e), e.what, e.line, e.offset) == (ScipFramingError, "data line of 3 bytes", 3, 23)
    e = error_of(scip.parse_scan, reply(echo, b"00", scip.encode(7, 4), payload[:64], payload[64:65],
                                        payload[65:]))
    assert (e.what, e.line) == ("data line of 2 bytes", 4)  # full, short, short
    e = error_of(scip.parse_scan, good.replace(sum_of(payload[64:]) + b"\n\n", b"0\n\n"))
    assert (e.what, e.line) == ("data line of 1 bytes", 4)  # a last line holding only a sum
    long = reply(echo, b"00", scip.encode(7, 4), payload[:65], payload[65:])  # 65 characters + sum
    assert error_of(scip.parse_scan, long).what == "data line of 66 bytes"


def test_data_lines_split_at_64() -> None:
    assert scip.data_lines(b"0" * 64) == b"0" * 64 + b"0\n"  # 64 x 0x30 = 0xC00: & 0x3F = 0, + 0x30
    assert scip.data_lines(b"0" * 65).split(b"\n")[:2] == [b"0" * 64 + bytes([scip.checksum(b"0" * 64)]),
                                                          b"0" + bytes([scip.checksum(b"0")])]
    assert scip.data_lines(b"") == b""


# --- MD echoes with a non-zero interval, clusters ---------------------------------------------------------
def test_md_echo_with_a_non_zero_interval() -> None:
    cmd = scip.cmd_md(44, 45, cluster=1, interval=2, scans=3)
    assert cmd == b"MD0044004501203\n"  # start, end, cluster 01, interval 2, scans 03
    r = scip.parse_scan(scan_reply(b"MD0044004501202", [20, 30], status=b"99"), cmd)
    assert (r.command, r.remaining, r.values.tolist()) == ("MD", 2, [20, 30])  # remaining 02, not 202
    r = scip.parse_scan(scan_reply(b"MD0044004501299", [20, 30], status=b"99"), cmd)
    assert r.remaining == 99
    e = error_of(scip.parse_scan, scan_reply(b"MD0044004501102", [20, 30], status=b"99"), cmd)
    assert type(e) is ScipEchoError and (e.line, e.offset) == (0, 0)  # another interval: not our stream
    assert "does not answer" in e.what
    e = error_of(scip.parse_scan, scan_reply(b"MD0044004501202", [20, 30], status=b"00"), cmd)
    assert type(e) is ScipStatusError and e.status == "00"  # an MD block must say 99
    e = error_of(scip.parse_scan, scan_reply(b"GD0044004501", [20, 30], status=b"99"), b"GD0044004501\n")
    assert type(e) is ScipStatusError and e.status == "99"  # a GD reply must say 00


@pytest.mark.parametrize(("cluster", "count"), [(0, 7), (1, 7), (2, 4), (3, 3), (7, 1), (8, 1)])
def test_cluster_sets_the_value_count(cluster: int, count: int) -> None:
    echo = b"GD00440050%02d" % cluster  # steps 44..50: 7 steps
    r = scip.parse_scan(scan_reply(echo, list(range(100, 100 + count))), echo + b"\n")
    assert (r.start, r.end, r.cluster, r.values.size) == (44, 50, cluster, count)
    e = error_of(scip.parse_scan, scan_reply(echo, list(range(100, 101 + count))))
    assert e.what == f"{3 * count + 3} data characters, expected {3 * count}"


def test_echo_shapes() -> None:
    assert scip.parse_scan(scan_reply(b"GD0044004401", [5])).values.tolist() == [5]  # end == start
    e = error_of(scip.parse_scan, scan_reply(b"GD0045004401", [5]))
    assert (type(e), e.what) == (ScipFramingError, "echo b'GD0045004401' has end < start")
    for echo in (b"GD00440044011", b"GD004400440", b"MD00440044010000", b"MD00440044010", b"QT0044004401"):
        e = error_of(scip.parse_scan, scan_reply(echo, [5]))
        want = f"echo {echo!r} is not a GD/GS/MD/MS command"
        assert (type(e), e.line, e.what) == (ScipFramingError, 0, want)
    r = scip.parse_scan(scan_reply(b"GS0044004501", [4095, 0], width=2))
    assert (r.command, r.values.tolist(), r.remaining) == ("GS", [4095, 0], None)


def test_missing_time_stamp_and_data_name_where() -> None:
    e = error_of(scip.parse_scan, b"GD0044004601\n00P\n\n")
    assert (e.what, e.line, e.offset) == ("missing or malformed time-stamp line", 2, 17)
    e = error_of(scip.parse_scan, b"GD0044004601\n00P\nm2@0?\n\n")
    assert (e.what, e.line, e.offset) == ("0 data characters, expected 9", 3, 23)
    for ts in (b"m2@?", b"m2@0??"):
        e = error_of(scip.parse_scan, GD_REPLY.replace(b"m2@0?", ts))
        assert (e.what, e.line, e.offset) == ("missing or malformed time-stamp line", 2, 17)
    e = error_of(scip.parse_scan, GD_REPLY.replace(b"000A", b"000B"))
    assert (type(e), e.line, e.offset) == (ScipChecksumError, 3, 23)


# --- small parts ----------------------------------------------------------------------------------------
def test_character_range_limits() -> None:
    assert scip.decode(b"o") == 63 and scip.decode(b"0") == 0 and scip.decode(b"") == 0
    assert scip.decode_array(b"o0", 2).tolist() == [63 * 64]
    for bad in (b"/", b"p"):
        e = error_of(scip.decode, b"1" + bad)
        assert (e.what, e.offset) == (f"byte 0x{bad[0]:02x} at position 1 is not a SCIP character", 1)
        e = error_of(scip.decode_array, b"12" + bad, 3)
        assert (e.what, e.offset) == (f"byte 0x{bad[0]:02x} at data position 2 is not a SCIP character", 2)
    assert error_of(scip.decode_array, b"1234", 3).what == "4 data characters is not a multiple of 3"


def test_encode_limits() -> None:
    assert scip.encode(4095, 2) == b"oo" and scip.encode(0, 3) == b"000"
    assert scip.encode_array(np.array([4095, 0]), 2) == b"oo00"
    assert scip.encode_array(np.array([], dtype=np.int64), 3) == b""
    assert error_of(scip.encode, 4096, 2).what == "value 4096 does not fit in 2 SCIP characters"
    assert error_of(scip.encode, -1, 3).what == "value -1 does not fit in 3 SCIP characters"
    for bad in ([4096], [0, -1]):
        e = error_of(scip.encode_array, np.array(bad), 2)
        assert e.what == "values outside 0..4095 for 2-character encoding"


def test_command_builder_limits() -> None:
    assert scip.cmd_gd(0, 9999, 99) == b"GD0000999999\n"
    assert scip.cmd_md(0, 9999, 99, 9, 99) == b"MD" b"0000" b"9999" b"99" b"9" b"99" b"\n"  # field by field
    for kwargs, name in [({"start": -1}, "start"), ({"end": 10000}, "end"), ({"cluster": 100}, "cluster"),
                         ({"interval": 10}, "interval"), ({"scans": -1}, "scans")]:
        args = {"start": 0, "end": 1, "cluster": 1, "interval": 0, "scans": 0, **kwargs}
        e = error_of(lambda a=args: scip.cmd_md(**a))
        assert e.what.startswith(f"{name} {kwargs[name]} does not fit in ")
    assert error_of(scip.cmd_gd, 0, 1, 100).what == "cluster 100 does not fit in 2 decimal digits"


def test_ranges_use_the_given_limits() -> None:
    r = scip.ranges_from_mm(np.array([0, 29, 30, 4000, 4001]), dmin_mm=30, dmax_mm=4000)
    assert r[0] == math.inf and np.isnan(r[1]) and np.isnan(r[4]) and r[2:4].tolist() == [0.03, 4.0]


def test_status_meanings_and_messages() -> None:
    assert scip.status_meaning("GD", "00") == "ok" and scip.status_meaning("MD", "99") == "scan data follow"
    assert scip.status_meaning("GD", "7Z") == "unknown error"
    assert scip.status_meaning("MS", "06") == "bad scan interval"
    assert scip.status_meaning("GS", "10") == "laser is off (send BM first)"
    assert scip.status_meaning("TM", "04") == "not in adjust mode"
    e = ScipStatusError("GD", "7Z", 1, 13)
    assert str(e) == "SCIP: GD answered status '7Z': error (line 1, byte 13)"
    want = "SCIP: BM answered status '0B': buffer shortage or command repeated"
    assert str(ScipStatusError("BM", "0B")) == want


def test_split_reply_edges() -> None:
    for data, what, line in [
        (b"\n", "reply truncated: it does not end with LF LF", None),
        (b"\n\n", "empty line inside a reply", 0),
        (b"BM\n\n", "reply has no status line", 1),
        (b"BM\n00\n\n", "status line b'00' is not 2 characters and a sum", 1),
    ]:
        e = error_of(scip.split_reply, data)
        assert (type(e), e.what, e.line) == (ScipFramingError, what, line)
    r = scip.split_reply(b"VV\n00P\nA:b;x\nC:d;y\n\n")
    assert (r.echo, r.status, r.lines, r.offsets) == (b"VV", "00", (b"A:b;x", b"C:d;y"), (0, 3, 7, 13))


def test_info_line_shapes() -> None:
    assert scip.parse_info(b"VV\n00P\n" + b"K:;" + bytes([scip.checksum(b"K:")]) + b"\n\n", scip.CMD_VV) == {
        "K": ""}  # 4 bytes, the shortest line
    for ln in (b":;" + bytes([scip.checksum(b":")]), b"KV;" + bytes([scip.checksum(b"KV")]),
               b"K:v" + bytes([scip.checksum(b"K:v")]) + b"x"):
        e = error_of(scip.parse_info, b"VV\n00P\n" + ln + b"\n\n", scip.CMD_VV)
        assert (type(e), e.line, e.offset) == (ScipFramingError, 2, 7)
    e = error_of(scip.parse_info, b"PP\n0B" + bytes([scip.checksum(b"0B")]) + b"\n\n", scip.CMD_PP)
    assert type(e) is ScipStatusError and (e.command, e.status) == ("PP", "0B")
    e = error_of(scip.parse_simple, b"QT\n00P\n\n", scip.CMD_BM)
    assert type(e) is ScipEchoError and e.what == "echo b'QT' is not the command b'BM'"
    e = error_of(scip.parse_simple, b"BM\n01" + bytes([scip.checksum(b"01")]) + b"\n\n", scip.CMD_BM)
    assert type(e) is ScipStatusError
    assert str(e) == "SCIP: BM answered status '01': laser malfunction (line 1, byte 3)"


def test_a_reply_to_another_command_is_an_echo_error() -> None:
    for data in (b"QT\n00P\n\n", b"BM\n02R\n\n", GD_REPLY.replace(b"GD0044004601", b"GD0044004602")):
        e = error_of(scip.parse_scan, data, GD_CMD)
        assert type(e) is ScipEchoError and (e.line, e.offset) == (0, 0)
    md = b"MD0044004601003\n"
    for echo in (b"MD004400460100", b"MD00440046010021", b"MS0044004601002", b"QT"):
        e = error_of(scip.parse_scan, scan_reply(echo, [1, 2, 3], status=b"99"), md)
        assert type(e) is ScipEchoError, echo
    assert scip.parse_scan(scan_reply(b"MD0044004601002", [1, 2, 3], status=b"99"), md).remaining == 2


def test_gd_builder_names_the_field() -> None:
    assert scip.cmd_gd(44, 725) == b"GD0044072501\n"  # cluster 1 by default
    assert scip.cmd_md(44, 725) == b"MD0044072501000\n"  # cluster 1, interval 0, endless
    for args, what in [((-1, 0), "start -1 does not fit in 4 decimal digits"),
                       ((0, 10000), "end 10000 does not fit in 4 decimal digits"),
                       ((0, 1, -1), "cluster -1 does not fit in 2 decimal digits")]:
        assert error_of(scip.cmd_gd, *args).what == what


def test_every_error_names_its_line_and_byte() -> None:
    """(class, what, line, offset) of each error path, on small replies whose offsets are easy to count."""
    cases: list[tuple[object, tuple[object, ...], type[ScipError], str, int | None, int | None]] = [
        (scip.parse_simple, (b"BM\n00P\nxx\n\n", scip.CMD_BM), ScipFramingError, "unexpected data lines",
         2, 7),
        (scip.parse_simple, (b"BM\n00P\n\n", scip.CMD_QT), ScipEchoError,
         "echo b'BM' is not the command b'QT'", 0, 0),
        (scip.parse_info, (b"PP\n0B" + bytes([scip.checksum(b"0B")]) + b"\n\n", scip.CMD_PP), ScipStatusError,
         "PP answered status '0B': buffer shortage or command repeated", 1, 3),
        (scip.parse_info, (b"VV\n00P\n" + sum_of(b"A:b")[:-1] + b";" + sum_of(b"A:b")[-1:] + b"\nAB;x\n\n",
                           scip.CMD_VV), ScipFramingError,
         "line b'AB;x' is not KEY:value;sum", 3, 13),
        (scip.parse_info, (b"VV\n00P\nA:b;x\n\n", scip.CMD_VV), ScipChecksumError,
         "line b'A:b;x' has a bad sum", 2, 7),
        (scip.parse_info, (b"VV\n00P\nA:\xff;" + bytes([scip.checksum(b"A:\xff")]) + b"\n\n", scip.CMD_VV),
         ScipFramingError, "line b'A:\\xff;j' is not ASCII", 2, 7),
        (scip.parse_scan, (b"GD0045004401\n00P\nm2@0?\n00D?\n\n",), ScipFramingError,
         "echo b'GD0045004401' has end < start", 0, 0),
        (scip.parse_scan, (GD_REPLY.replace(b"m2@0?", b"m2@0@"),), ScipChecksumError,
         "time-stamp line b'm2@0@' has a bad sum", 2, 17),
        (scip.parse_scan, (GD_REPLY.replace(b"000A", b"000B"),), ScipChecksumError, "data line has a bad sum",
         3, 23),
        (scip.parse_scan, (b"GD00440046x1\n00P\n\n",), ScipFramingError,
         "echo b'GD00440046x1' is not a GD/GS/MD/MS command", 0, 0),
        (scip.parse_simple, (b"MD0044072501000\n0A" + bytes([scip.checksum(b"0A")]) + b"\n\n",
                             b"MD0044072501000\n"), ScipStatusError,
         "MD answered status '0A': cannot create reply internally", 1, 16),
    ]
    for fn, args, cls, what, line, offset in cases:
        e = error_of(fn, *args)
        assert (type(e), e.what, e.line, e.offset) == (cls, what, line, offset), what


def test_info_value_may_hold_a_colon() -> None:
    ln = b"STAT:Error: 12"
    data = b"II\n00P\n" + ln + b";" + bytes([scip.checksum(ln)]) + b"\n\n"
    assert scip.parse_info(data, scip.CMD_II) == {"STAT": "Error: 12"}


def test_four_digit_steps_and_two_digit_clusters() -> None:
    echo = b"GD1000107910"  # steps 1000..1079 (a 1080-step sensor), cluster 10: 8 values
    r = scip.parse_scan(scan_reply(echo, list(range(8))), echo + b"\n")
    assert (r.start, r.end, r.cluster, r.values.size) == (1000, 1079, 10, 8)


def test_last_data_line_limits() -> None:
    values = list(range(43))  # 129 characters: lines of 64, 64 and 1 (a 2-byte last line)
    echo = b"GD0044008601"
    r = scip.parse_scan(scan_reply(echo, values))
    assert r.values.tolist() == values
    payload = scip.encode_array(np.array(values[:22]), 3)  # 66 characters
    one = reply(b"GD0044006501", b"00", scip.encode(7, 4), payload[:65])  # last line of 65 chars + sum
    assert error_of(scip.parse_scan, one).what == "data line of 66 bytes"


def test_encode_array_flattens() -> None:
    assert scip.encode_array(np.array([[1, 2], [3, 4]]), 2) == scip.encode_array(np.array([1, 2, 3, 4]), 2)


def test_split_reply_errors_name_the_byte() -> None:
    for data, cls, what, line, offset in [
        (b"BM\n00P\n", ScipFramingError, "reply truncated: it does not end with LF LF", None, 7),
        (b"BM\n\n00P\n\n", ScipFramingError, "empty line inside a reply", 1, 3),
        (b"BM\n\n", ScipFramingError, "reply has no status line", 1, 2),
        (b"BM\n00Q\n\n", ScipChecksumError, "status line b'00Q' has a bad sum", 1, 3),
        (b"BM\n00\n\n", ScipFramingError, "status line b'00' is not 2 characters and a sum", 1, 3),
    ]:
        e = error_of(scip.split_reply, data)
        assert (type(e), e.what, e.line, e.offset) == (cls, what, line, offset), what
    assert error_of(scip.cmd_md, 10000, 10001).what == "start 10000 does not fit in 4 decimal digits"


def test_first_digit_of_the_echo_and_first_stamp_character_are_checked() -> None:
    e = error_of(scip.parse_scan, scan_reply(b"GDx044004601", [5]))  # 12 characters, x at 2
    assert (type(e), e.line) == (ScipFramingError, 0)
    e = error_of(scip.parse_scan, GD_REPLY.replace(b"m2@0?", b"-2@0?"), GD_CMD)  # '-' is 0x2D: below '0'
    assert (e.what, e.line, e.offset) == ("byte 0x2d at position 0 is not a SCIP character", 2, 17)
