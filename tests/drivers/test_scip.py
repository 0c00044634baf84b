"""SCIP 2.0 codec: golden bytes from the protocol notes, round trips, every error path, fuzzing."""

from __future__ import annotations

import contextlib
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from omniant.core.errors import OmniantError
from omniant.drivers import scip
from omniant.drivers.scip import (
    ScipChecksumError,
    ScipEchoError,
    ScipError,
    ScipFramingError,
    ScipStatusError,
)

# A 3-step GD reply, written byte by byte (PROTOCOLS.md §1.2, §1.3, §1.5):
GD_CMD = b"GD0044004601\n"  # GD, start 0044, end 0046, cluster 01, LF
GD_REPLY = (
    b"GD0044004601\n"  # echo: the command without its LF
    b"00P\n"  # status 00 (ok) + sum: (0x30 + 0x30) & 0x3F = 0x20 -> 0x50 'P'
    b"m2@0?\n"  # time stamp 16 000 000 ms (spec example 'm2@0') + sum 271 & 0x3F = 0x0F -> '?'
    b"1Dh00D000A\n"  # 3-char values 5432 ('1Dh', spec), 20 ('00D' = DMIN), 0 ('000', no return) + sum 'A'
    b"\n"  # the reply's closing LF
)
# One MS scan block of 2 steps, 2-char encoding; the echo's last field is the remaining scans (00).
MS_CMD = b"MS0044004501001\n"  # MS, 0044..0045, cluster 01, interval 0, 1 scan
MS_BLOCK = (
    b"MS0044004501000\n"  # echo with remaining scans 00
    b"99b\n"  # status 99 (scan data follow) + sum 'b'
    b"00000\n"  # time stamp 0 ('0000') + sum 4*0x30 & 0x3F = 0 -> '0'
    b"CBCB:\n"  # 1234 ('CB', spec example) twice + sum ':'
    b"\n"
)
# PP reply of a UG01: model line sum 'N', numeric lines' sums as printed in SCIP-SPEC / URG wiki.
PP_REPLY = (
    b"PP\n00P\n"
    b"MODL:URG-04LX-UG01(Simple-URG)(Hokuyo Automatic Co.,Ltd.);N\n"
    b"DMIN:20;4\nDMAX:5600;_\nARES:1024;\\\nAMIN:44;7\nAMAX:725;o\nAFRT:384;6\nSCAN:600;e\n\n"
)


def test_checksum_and_character_examples_from_the_spec() -> None:
    assert chr(scip.checksum(b"Hokuyo")) == "o"  # 0x27F & 0x3F = 0x3F -> 'o'
    assert [chr(scip.checksum(s)) for s in (b"00", b"99", b"02", b"0E")] == ["P", "b", "R", "e"]
    assert scip.decode(b"CB") == 1234 and scip.encode(1234, 2) == b"CB"
    assert scip.decode(b"1Dh") == 5432 and scip.encode(5432, 3) == b"1Dh"
    assert scip.decode(b"m2@0") == 16_000_000 and scip.encode(16_000_000, 4) == b"m2@0"


def test_golden_gd_reply() -> None:
    r = scip.parse_scan(GD_REPLY, GD_CMD)
    assert (r.command, r.start, r.end, r.cluster, r.remaining) == ("GD", 44, 46, 1, None)
    assert r.timestamp_ms == 16_000_000
    assert r.values.tolist() == [5432, 20, 0]
    rng = scip.ranges_from_mm(r.values)
    assert rng[0] == pytest.approx(5.432) and rng[1] == pytest.approx(0.02) and rng[2] == math.inf


def test_golden_ms_block() -> None:
    r = scip.parse_scan(MS_BLOCK, MS_CMD)
    assert (r.command, r.remaining, r.timestamp_ms, r.values.tolist()) == ("MS", 0, 0, [1234, 1234])


def test_golden_info_and_simple_replies() -> None:
    pp = scip.parse_info(PP_REPLY, scip.CMD_PP)
    assert pp["MODL"].startswith("URG-04LX-UG01") and pp["AMIN"] == "44" and pp["AMAX"] == "725"
    assert pp["ARES"] == "1024" and pp["AFRT"] == "384" and pp["SCAN"] == "600"
    # a sum that includes the ';' (URG_C accepts it too): 'DMIN:20;' sums to 0x1FF -> 0x3F -> 'o'
    assert scip.parse_info(b"PP\n00P\nDMIN:20;o\n\n", scip.CMD_PP) == {"DMIN": "20"}
    assert scip.parse_simple(b"BM\n00P\n\n", scip.CMD_BM) == "00"
    assert scip.parse_simple(b"BM\n02R\n\n", scip.CMD_BM, ("00", "02")) == "02"
    assert scip.parse_simple(b"SCIP2.0\n0\n\n", scip.CMD_SCIP2, ("0", "0E")) == "0"  # classic switch
    assert scip.parse_simple(b"SCIP2.0\n0Ee\n\n", scip.CMD_SCIP2, ("0", "0E")) == "0E"  # UG01 already
    for cmd in (scip.CMD_QT, scip.CMD_RS):
        assert scip.parse_simple(cmd + b"00P\n\n", cmd) == "00"


def test_command_builders() -> None:
    assert scip.cmd_gd(44, 725) == b"GD0044072501\n"
    assert scip.cmd_md(44, 725, 1, 0, 0) == b"MD0044072501000\n"
    assert scip.cmd_md(0, 768, 3, 1, 12) == b"MD0000076803112\n"
    with pytest.raises(ScipError, match="start"):
        scip.cmd_gd(10000, 725)
    with pytest.raises(ScipError, match="scans"):
        scip.cmd_md(44, 725, scans=100)


def _full_reply(values: np.ndarray, ts: int = 11_149_560, cmd: bytes = b"GD0044072501") -> bytes:
    stamp = scip.encode(ts, 4)
    return (cmd + b"\n" + scip.status_line("00") + stamp + bytes([scip.checksum(stamp)]) + b"\n"
            + scip.data_lines(scip.encode_array(values, 3)) + b"\n")


FULL_VALUES = np.random.default_rng(7).integers(0, 6000, 682)
FULL_REPLY = _full_reply(FULL_VALUES)


def test_full_scan_spans_lines_like_the_real_capture() -> None:
    lines = FULL_REPLY.split(b"\n")
    data = lines[3:-2]
    assert len(data) == 32 and all(len(x) == 65 for x in data[:31]) and len(data[31]) == 63  # 31*64 + 62
    assert lines[2] == b"ZR3h" + bytes([scip.checksum(b"ZR3h")])  # the capture's stamp 11 149 560 ms
    r = scip.parse_scan(FULL_REPLY, b"GD0044072501\n")
    assert np.array_equal(r.values, FULL_VALUES)


def _slow_decode(payload: bytes, width: int) -> list[int]:
    out = []
    for i in range(0, len(payload), width):
        v = 0
        for ch in payload[i : i + width]:
            v = v * 64 + (ch - 48)
        out.append(v)
    return out


@settings(max_examples=60, deadline=None)
@given(st.integers(2, 4), st.lists(st.integers(0, 63), max_size=120))
def test_vector_decoder_matches_slow_reference(width: int, sixbits: list[int]) -> None:
    payload = bytes(c + 0x30 for c in sixbits[: len(sixbits) - len(sixbits) % width])
    assert scip.decode_array(payload, width).tolist() == _slow_decode(payload, width)
    assert scip.encode_array(scip.decode_array(payload, width), width) == payload


@settings(max_examples=60, deadline=None)
@given(st.integers(2, 4), st.data())
def test_encode_decode_round_trip(width: int, data: st.DataObject) -> None:
    value = data.draw(st.integers(0, (1 << (6 * width)) - 1))
    assert scip.decode(scip.encode(value, width)) == value


def test_ranges_convention() -> None:
    r = scip.ranges_from_mm(np.array([0, 1, 7, 19, 20, 1234, 5600, 5601]))
    assert r[0] == math.inf  # 0: "possibly an object at 22 m", no return
    assert np.isnan(r[1:4]).all() and np.isnan(r[7])  # error codes and above DMAX: never a distance
    assert r[4:7].tolist() == pytest.approx([0.02, 1.234, 5.6])


def test_status_meanings() -> None:
    assert scip.status_meaning("GD", "10").startswith("laser is off")
    assert scip.status_meaning("MD", "07") == "bad number of scans"
    assert scip.status_meaning("XX", "0E") == "undefined command 2"


# ----------------------------------------------------------------------------- error paths
@pytest.mark.parametrize(
    ("reply", "error", "line"),
    [
        (GD_REPLY[:-1], ScipFramingError, None),  # truncated: no LF LF
        (b"GD0044004601\n\n00P\n\n", ScipFramingError, 1),  # empty line inside
        (b"GD0044004601\n\n", ScipFramingError, 1),  # no status line
        (GD_REPLY.replace(b"00P", b"00Q"), ScipChecksumError, 1),
        (GD_REPLY.replace(b"00P", b"00PP"), ScipFramingError, 1),
        (GD_REPLY.replace(b"00P", b"10" + bytes([scip.checksum(b"10")])), ScipStatusError, 1),
        (GD_REPLY.replace(b"m2@0?", b"m2@0@"), ScipChecksumError, 2),
        (GD_REPLY.replace(b"m2@0?", b"m2@?"), ScipFramingError, 2),
        (GD_REPLY.replace(b"000A", b"000B"), ScipChecksumError, 3),
        (GD_REPLY.replace(b"1Dh00D000A", b"1Dh00D00Q"), ScipFramingError, 3),  # 8 chars (sum right), not 9
        (GD_REPLY.replace(b"GD0044004601", b"GD00440046x1"), ScipEchoError, 0),  # not what was sent
        (GD_REPLY.replace(b"GD0044004601", b"GD0046004401"), ScipEchoError, 0),
    ],
)
def test_scan_error_paths(reply: bytes, error: type[ScipError], line: int | None) -> None:
    with pytest.raises(error) as exc:
        scip.parse_scan(reply, GD_CMD)
    assert exc.value.line == line and isinstance(exc.value, OmniantError)


def test_character_outside_encoding_is_caught_even_when_the_sum_matches() -> None:
    # 'h' (0x68) -> '(' (0x28) changes the byte by 64: the 6-bit sum cannot see it, the range check does.
    bad = GD_REPLY.replace(b"1Dh00D000A", b"1D(00D000A")
    with pytest.raises(ScipFramingError, match="0x28") as exc:
        scip.parse_scan(bad, GD_CMD)
    assert exc.value.line == 3 and exc.value.offset == GD_REPLY.index(b"1Dh") + 2  # the bad byte itself


def test_status_error_names_command_and_meaning() -> None:
    with pytest.raises(ScipStatusError, match="laser is off") as exc:
        scip.parse_scan(b"GD0044004601\n10" + bytes([scip.checksum(b"10")]) + b"\n\n", GD_CMD)
    assert exc.value.command == "GD" and exc.value.status == "10"


def test_info_and_simple_error_paths() -> None:
    with pytest.raises(ScipChecksumError):
        scip.parse_info(b"PP\n00P\nDMIN:20;5\n\n", scip.CMD_PP)
    with pytest.raises(ScipFramingError):
        scip.parse_info(b"PP\n00P\nDMIN20;4\n\n", scip.CMD_PP)
    with pytest.raises(ScipFramingError):
        scip.parse_info(b"PP\n00P\nDM\xffN:;" + bytes([scip.checksum(b"DM\xffN:")]) + b"\n\n", scip.CMD_PP)
    with pytest.raises(ScipEchoError):
        scip.parse_info(PP_REPLY, scip.CMD_VV)
    with pytest.raises(ScipStatusError):
        scip.parse_info(b"PP\n0Ee\n\n", scip.CMD_PP)
    with pytest.raises(ScipStatusError, match="already on"):
        scip.parse_simple(b"BM\n02R\n\n", scip.CMD_BM)
    with pytest.raises(ScipFramingError):
        scip.parse_simple(b"BM\n00P\nxx\n\n", scip.CMD_BM)


def test_codec_error_paths() -> None:
    with pytest.raises(ScipError):
        scip.encode(4096, 2)
    with pytest.raises(ScipError):
        scip.encode_array(np.array([-1]), 3)
    with pytest.raises(ScipFramingError):
        scip.decode(b"1D\x7f")
    with pytest.raises(ScipFramingError):
        scip.decode_array(b"1Dh0", 3)
    with pytest.raises(ScipFramingError):
        scip.decode_array(b"1D ", 3)


# ----------------------------------------------------------------------------- fuzzing
@settings(max_examples=200, deadline=None)
@given(st.integers(0, len(FULL_REPLY) - 1), st.integers(1, 255))
def test_any_single_byte_corruption_is_rejected(pos: int, xor: int) -> None:
    bad = bytearray(FULL_REPLY)
    bad[pos] ^= xor  # covers every bit flip and every substitution
    with pytest.raises(ScipError):
        scip.parse_scan(bytes(bad), b"GD0044072501\n")
    try:  # without the expected echo: an error, or (a harmless echo change) the very same values
        r = scip.parse_scan(bytes(bad))
    except ScipError:
        return
    assert np.array_equal(r.values, FULL_VALUES)


@settings(max_examples=100, deadline=None)
@given(st.integers(0, len(FULL_REPLY) - 1))
def test_truncations_are_rejected(n: int) -> None:
    with pytest.raises(ScipFramingError):
        scip.parse_scan(FULL_REPLY[:n], b"GD0044072501\n")


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 31), st.integers(0, 255))
def test_bad_data_sums_are_rejected(line: int, value: int) -> None:
    lines = FULL_REPLY.split(b"\n")
    i = 3 + line
    if value == lines[i][-1]:
        value ^= 1
    lines[i] = lines[i][:-1] + bytes([value])
    with pytest.raises((ScipChecksumError, ScipFramingError)):
        scip.parse_scan(b"\n".join(lines), b"GD0044072501\n")


@settings(max_examples=150, deadline=None)
@given(st.binary(max_size=300), st.sampled_from([b"", b"\n\n", b"GD0044004601\n00P\n"]))
def test_garbage_raises_only_scip_errors(garbage: bytes, prefix: bytes) -> None:
    for fn in (
        lambda d: scip.parse_scan(d, GD_CMD),
        lambda d: scip.parse_scan(d),
        lambda d: scip.parse_info(d, scip.CMD_PP),
        lambda d: scip.parse_simple(d, scip.CMD_BM),
    ):
        with contextlib.suppress(ScipError):
            fn(prefix + garbage)
