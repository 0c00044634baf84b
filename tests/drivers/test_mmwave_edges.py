"""mmWave data-UART codec at its edges: each test pins one check of ``decode_frame`` / ``FrameParser``
(over 400 lines because it is one table of edge cases per check of one codec, plus its frame builder;
split by check it would scatter that builder)
to an exact outcome, so that a one-token change to that check (an operator, a constant, an offset)
fails here. Also: frame-number gaps and jumps, and linear-time incremental parsing.

Frames are built by ``frame()`` below with ``struct`` (independently of ``encode_frame``), except the
xWR14xx golden frame, which is written field by field.
"""

from __future__ import annotations

import json
import os
import struct
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from omniant.core.types import RadarPointCloud
from omniant.drivers.mmwave import (
    DEFAULT_MAX_FRAME_GAP,
    MAGIC,
    Frame,
    FrameParser,
    MmwaveError,
    MmwaveFormatError,
    MmwaveSyncError,
    MmwaveTruncatedError,
    ParserStats,
    decode_frame,
    encode_frame,
    header_length,
)

SDK3, SDK2, SDK1 = 0x03040003, 0x02010004, 0x01020005
XWR16, XWR14 = 0x000A1642, 0x000A1443


def tlv(ttype: int, payload: bytes, length: int | None = None) -> bytes:
    """A TLV: u32 type, u32 length (payload bytes; ``length`` overrides it), payload."""
    return struct.pack("<II", ttype, len(payload) if length is None else length) + payload


def frame(
    body: bytes, *, nobj: int = 0, ntlv: int = 0, fnum: int = 1, version: int = SDK3,
    platform: int = XWR16, total: int | None = None, pad: int = 0,
) -> bytes:
    """Header + ``body`` (``ntlv`` TLVs) + padding to ``total`` (default: the next multiple of 32)."""
    hlen = 36 if platform == XWR14 else 40
    if total is None:
        total = -(-(hlen + len(body)) // 32) * 32
    head = MAGIC + struct.pack("<8I", version, total, platform, fnum, 0, nobj, ntlv, 0)
    return head[:hlen] + body + bytes([pad]) * max(0, total - hlen - len(body))


def sdk3_points(xyzv: list[tuple[float, float, float, float]]) -> bytes:
    return tlv(1, b"".join(struct.pack("<4f", *p) for p in xyzv))


def side(pairs: list[tuple[int, int]]) -> bytes:
    return tlv(7, b"".join(struct.pack("<2h", *p) for p in pairs))


ONE_POINT = sdk3_points([(1.0, 2.0, 0.0, -0.5)]) + side([(235, 600)])  # 24 + 12 bytes
GOOD = frame(ONE_POINT, nobj=1, ntlv=2)  # 40 + 36 = 76 -> 96


def numbered(numbers: list[int]) -> bytes:
    return b"".join(frame(ONE_POINT, nobj=1, ntlv=2, fnum=k) for k in numbers)


def fmt_error(buf: bytes, offset: int = 0) -> MmwaveFormatError:
    with pytest.raises(MmwaveFormatError) as e:
        decode_frame(buf, offset)
    return e.value


# --- xWR14xx: 36-byte header, no subFrameNumber (PROTOCOLS §2.4, TI-RL DataHandlerClass.cpp) -----------
XWR14XX_FRAME = bytes.fromhex(
    "0201040306050807"  # magic
    "05000201"  # version 0x01020005 (SDK 1.2.0.5)
    "60000000"  # totalPacketLen 96 = 36 + (8 + 16) + (8 + 8) = 76, padded to 96
    "43140a00"  # platform 0x000A1443 (xWR14xx): the header ends here, 36 bytes, no subFrameNumber
    "09000000"  # frameNumber 9
    "10270000"  # timeCpuCycles 10 000
    "01000000"  # numDetectedObj 1
    "02000000"  # numTLVs 2
    "01000000" "10000000"  # TLV 1 DETECTED_POINTS, length 16 = 4 + 12
    "0100" "0800"  # numDetectedObj 1, xyzQFormat 8
    "0500" "ffff" "2c01" "8000" "0002" "c0ff"  # rangeIdx 5, doppler -1, peak 300, x 128, y 512, z -64
    "02000000" "08000000"  # TLV 2 RANGE_PROFILE, length 8
    "0001" "0002" "0003" "0004"  # 4 bins: 256, 512, 768, 1024
    + "0f" * 20  # padding
)


def test_xwr14xx_header_is_36_bytes_without_subframe() -> None:
    assert header_length(XWR14) == 36 and header_length(XWR16) == 40
    assert header_length(0x000B1443) == 36 and header_length(0x00011642) == 40  # the low 16 bits decide
    f = decode_frame(XWR14XX_FRAME, doppler_resolution_mps=0.5)
    h = f.header
    assert (h.version, h.total_packet_len, h.platform, h.frame_number) == (SDK1, 96, XWR14, 9)
    assert (h.time_cpu_cycles, h.num_detected_obj, h.num_tlvs) == (10_000, 1, 2)
    assert h.sub_frame_number is None and h.header_len == 36 and h.sdk_major == 1
    assert f.tlvs == ((1, 16), (2, 8))
    np.testing.assert_array_equal(f.xyz, [[0.5, 2.0, -0.25]])
    np.testing.assert_array_equal(f.velocity, [-0.5])
    assert f.xyz_q_format == 8 and f.sdk2 is not None and f.sdk2["peak_val"].tolist() == [300]
    assert f.other == {2: bytes.fromhex("0001000200030004")}
    p = FrameParser(doppler_resolution_mps=0.5)
    got = p.feed(XWR14XX_FRAME + XWR14XX_FRAME)
    assert len(got) == 2 and p.stats.tlvs_skipped == 2 and p.pending == 0
    np.testing.assert_array_equal(got[1].velocity, [-0.5])  # the parser passes the resolution on


def test_encoder_writes_the_xwr14xx_header() -> None:
    cloud = RadarPointCloud(stamp=0.0, frame_id="radar", points=np.array([[2.0, -1.0, 0.5]]),
                            doppler=np.array([0.25]), snr=np.array([np.nan]), frame_number=3)
    raw = encode_frame(cloud, 3, platform=XWR14, noise_db=12.3)
    assert len(raw) == 96 and raw[36:44] == struct.pack("<II", 1, 16)  # TLV 1 right after 36 bytes
    f = decode_frame(raw)
    assert f.header.sub_frame_number is None and f.header.platform == XWR14
    np.testing.assert_array_equal(f.xyz, [[1.0, 2.0, 0.5]])  # TI axes: x_ti = -y, y_ti = x
    assert f.snr_db.tolist() == [0.0]  # NaN SNR is sent as 0
    np.testing.assert_allclose(f.noise_db, [12.3])


def test_encoder_details() -> None:
    empty = RadarPointCloud(stamp=0.0, frame_id="radar", points=np.zeros((0, 3)), doppler=np.zeros(0),
                            snr=np.zeros(0), frame_number=0)
    raw = encode_frame(empty, -1, time_cpu_cycles=-2, sub_frame_number=5)
    assert len(raw) == 64 and raw[40:] == bytes(24)  # 40-byte header, zero padding to 64
    h = decode_frame(raw).header
    assert (h.frame_number, h.time_cpu_cycles, h.num_tlvs, h.num_detected_obj) == (2**32 - 1, 2**32 - 2, 0, 0)
    assert h.sub_frame_number == 5 and h.version == SDK3
    with pytest.raises(MmwaveError) as e:
        encode_frame(empty, 0, version=SDK2)
    assert str(e.value) == "encode_frame writes SDK 3.x frames only, got version 0x02010004"


def test_encoder_defaults() -> None:
    c = RadarPointCloud(stamp=0.0, frame_id="radar", points=np.array([[1.0, 0.0, 0.0]]), doppler=np.zeros(1),
                        snr=np.array([12.0]), frame_number=5)
    f = decode_frame(encode_frame(c, 5))
    h = f.header
    assert (h.version, h.platform, h.time_cpu_cycles, h.sub_frame_number) == (SDK3, XWR16, 0, 0)
    np.testing.assert_allclose(f.noise_db, [60.0])  # the assumed constant noise


def test_encoder_clips_snr_and_noise_to_int16() -> None:
    pts = np.array([[1.0, 0.0, 0.0], [2.0, 0.0, 0.0]])
    c = RadarPointCloud(stamp=0.0, frame_id="radar", points=pts, doppler=np.zeros(2),
                        snr=np.array([1e6, -1e6]), frame_number=0)
    f = decode_frame(encode_frame(c, 0, noise_db=1e6))
    np.testing.assert_allclose(f.snr_db, [3276.7, -3276.8])  # int16 x 0.1 dB, not wrapped
    np.testing.assert_allclose(f.noise_db, [3276.7, 3276.7])
    np.testing.assert_allclose(decode_frame(encode_frame(c, 0, noise_db=-1e6)).noise_db, [-3276.8] * 2)


def test_signalling_nan_points_decode_quietly() -> None:
    snan = struct.pack("<I", 0x7F800001)  # float32 signalling NaN: casting it warns unless told not to
    raw = bytearray(GOOD)
    raw[48:52] = snan  # x of the only point
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        f = decode_frame(bytes(raw))
    assert np.isnan(f.xyz[0, 0]) and f.xyz[0, 1] == 2.0


# --- header checks -----------------------------------------------------------------------------------
def test_short_buffers_and_offsets() -> None:
    with pytest.raises(MmwaveTruncatedError) as t:
        decode_frame(GOOD[:15])
    assert t.value.what == "frame header needs 16 bytes, 15 left" and t.value.offset == 0
    with pytest.raises(MmwaveTruncatedError) as t:
        decode_frame(GOOD[:16])
    assert t.value.what == "totalPacketLen 96 but only 16 bytes" and t.value.offset == 0
    with pytest.raises(MmwaveTruncatedError) as t:
        decode_frame(b"junk" + GOOD[:95], offset=4)
    assert str(t.value) == "totalPacketLen 96 but only 95 bytes (at byte 4)"
    f = decode_frame(b"junk" + GOOD, offset=4)  # a frame that does not start at byte 0
    assert f.header.total_packet_len == 96 and f.xyz.tolist() == [[1.0, 2.0, 0.0]]
    with pytest.raises(MmwaveSyncError) as s:
        decode_frame(b"junk" + GOOD, offset=3)
    assert s.value.offset == 3 and s.value.what == "no magic word: 6b 02 01 04 03 06 05 08"


@pytest.mark.parametrize("total", [0, 32, 130, 96 + 32 * 8192])
def test_total_packet_len_bounds(total: int) -> None:
    bad = bytearray(GOOD + bytes(32 * 8192))
    bad[12:16] = struct.pack("<I", total)
    e = fmt_error(bytes(bad))
    assert e.offset == 12
    assert e.what == f"totalPacketLen {total} is not a multiple of 32 in [36, 262144]"


def test_total_packet_len_limits_are_inclusive() -> None:
    assert decode_frame(frame(b"")).header.total_packet_len == 64  # the smallest frame
    body = tlv(5, bytes(262144 - 48))  # 40 + 8 + payload = 262144 exactly, no padding
    big = frame(body, ntlv=1)
    assert len(big) == 262144 and decode_frame(big).tlvs == ((5, 262096),)
    with pytest.raises(MmwaveFormatError, match="262144 is not"):
        decode_frame(big, max_packet_len=262112)


@pytest.mark.parametrize(
    ("version", "ok"), [(0x00FFFFFF, False), (SDK1, True), (SDK3, True), (0x04000000, False)]
)
def test_sdk_major_must_be_1_to_3(version: int, ok: bool) -> None:
    raw = frame(b"", version=version)
    if ok:
        assert decode_frame(raw).header.sdk_major == version >> 24
    else:
        e = fmt_error(raw)
        assert (e.what, e.offset) == (f"unsupported SDK version 0x{version:08x}", 8)


def test_num_tlvs_must_fit() -> None:
    seven = frame(tlv(5, b"") * 7, ntlv=7)  # 40 + 7 x 8 = 96: exactly full, no padding
    assert decode_frame(seven).tlvs == ((5, 0),) * 7
    e = fmt_error(frame(tlv(5, b"") * 7, ntlv=8))
    assert (e.what, e.offset) == ("numTLVs 8 cannot fit in totalPacketLen 96", 32)
    # a first TLV that leaves 4 bytes, less than the second TLV's 8-byte header
    e = fmt_error(frame(tlv(5, bytes(44)), ntlv=2, total=96))
    assert (e.what, e.offset) == ("TLV header past totalPacketLen 96", 92)


# --- TLV bodies ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("over", [1, 2, 3, 4])
def test_tlv_length_overrun_by_a_few_bytes(over: int) -> None:
    body = ONE_POINT + tlv(2, bytes(44))  # a 22-bin range profile ending exactly at totalPacketLen 128
    assert len(frame(body, nobj=1, ntlv=3)) == 128
    assert decode_frame(frame(body, nobj=1, ntlv=3)).other[2] == bytes(44)
    bad = ONE_POINT + tlv(2, bytes(44), length=44 + over)
    e = fmt_error(frame(bad, nobj=1, ntlv=3) + bytes(32))  # the bytes after it exist, but are not its
    assert (e.what, e.offset) == (f"TLV 2 length {44 + over} runs past totalPacketLen 128", 40 + 36 + 4)
    p = FrameParser()
    got = p.feed(frame(bad, nobj=1, ntlv=3) + GOOD)
    assert len(got) == 1 and p.stats.inconsistent == 1 and p.stats.bytes_discarded == 128


@pytest.mark.parametrize(("pad", "ok"), [(31, True), (32, False)])
def test_padding_under_32_bytes(pad: int, ok: bool) -> None:
    body = tlv(5, bytes(96 - 40 - 8 - pad))  # TLV ends pad bytes before totalPacketLen 96
    raw = frame(body, ntlv=1, total=96, pad=0xAB)
    if ok:
        assert decode_frame(raw).other[5] == bytes(96 - 48 - pad)
    else:
        e = fmt_error(raw)
        assert (e.what, e.offset) == ("32 bytes after the last TLV (padding must be < 32)", 64)


def test_sdk3_point_and_side_info_rules() -> None:
    two = sdk3_points([(1.0, 2.0, 3.0, 4.0), (5.0, 6.0, 7.0, 8.0)])
    e = fmt_error(frame(two, nobj=1, ntlv=1))
    assert (e.what, e.offset) == ("TLV 1 length 32 != 16 x numDetectedObj 1", 44)
    e = fmt_error(frame(ONE_POINT + sdk3_points([(0.0, 0.0, 0.0, 0.0)]), nobj=1, ntlv=3))
    assert (e.what, e.offset) == ("second DETECTED_POINTS TLV", 76)
    e = fmt_error(frame(side([(1, 2)]) + sdk3_points([(0.0, 0.0, 0.0, 0.0)]), nobj=1, ntlv=2))
    assert (e.what, e.offset) == ("side-info TLV length 4 (SDK 3, numDetectedObj 1) out of place", 40)
    e = fmt_error(frame(ONE_POINT + side([(1, 2)]), nobj=1, ntlv=3))
    assert (e.what, e.offset) == ("side-info TLV length 4 (SDK 3, numDetectedObj 1) out of place", 76)
    e = fmt_error(frame(sdk3_points([(0.0, 0.0, 0.0, 0.0)]) + side([(1, 2), (3, 4)]), nobj=1, ntlv=2))
    assert e.what == "side-info TLV length 8 (SDK 3, numDetectedObj 1) out of place"
    f = decode_frame(frame(sdk3_points([(1.0, 2.0, 3.0, -4.0)]), nobj=1, ntlv=1))  # no TLV 7: NaN SNR
    assert f.velocity.tolist() == [-4.0] and np.isnan(f.snr_db).all() and f.snr_db.shape == (1,)
    assert np.isnan(f.noise_db).all() and f.noise_db.shape == (1,)
    f = decode_frame(GOOD)
    np.testing.assert_allclose(f.snr_db, [23.5])
    np.testing.assert_allclose(f.noise_db, [60.0])


def sdk2_points(n_claim: int, q: int, pts: list[tuple[int, int, int, int, int, int]],
                length: int | None = None) -> bytes:
    return tlv(1, struct.pack("<HH", n_claim, q) + b"".join(struct.pack("<HhHhhh", *p) for p in pts), length)


def test_sdk2_point_rules() -> None:
    pt = (1, -2, 3, 1 << 14, -(1 << 14), 0)  # x, y = +-2**14 at Q15: +-0.5 m
    f = decode_frame(frame(sdk2_points(1, 15, [pt]), nobj=1, ntlv=1, version=SDK2))
    assert f.xyz_q_format == 15 and f.xyz.tolist() == [[0.5, -0.5, 0.0]]
    assert np.isnan(f.velocity).all() and f.velocity.shape == (1,)
    e = fmt_error(frame(sdk2_points(1, 16, [pt]), nobj=1, ntlv=1, version=SDK2))
    assert (e.what, e.offset) == ("SDK 2 TLV 1: numObj 1, xyzQFormat 16, length 16 vs numDetectedObj 1", 48)
    e = fmt_error(frame(sdk2_points(2, 9, [pt]), nobj=1, ntlv=1, version=SDK2))
    assert e.what == "SDK 2 TLV 1: numObj 2, xyzQFormat 9, length 16 vs numDetectedObj 1"
    e = fmt_error(frame(sdk2_points(1, 9, [pt], length=17), nobj=1, ntlv=1, version=SDK2, total=96))
    assert e.what == "SDK 2 TLV 1: numObj 1, xyzQFormat 9, length 17 vs numDetectedObj 1"
    e = fmt_error(frame(tlv(1, b"\x00\x00\x09"), nobj=0, ntlv=1, version=SDK2))
    assert (e.what, e.offset) == ("SDK 2 TLV 1 length 3 < 4", 44)
    f = decode_frame(frame(sdk2_points(0, 9, []), nobj=0, ntlv=1, version=SDK2))  # length 4: no points
    assert f.xyz.shape == (0, 3) and f.tlvs == ((1, 4),)
    e = fmt_error(frame(sdk2_points(1, 9, [pt]) + side([(1, 2)]), nobj=1, ntlv=2, version=SDK2))
    assert e.what == "side-info TLV length 4 (SDK 2, numDetectedObj 1) out of place"


def test_other_tlvs_kept_raw_last_one_wins() -> None:
    body = tlv(2, b"\x01\x02") + tlv(9, b"abcd") + tlv(2, b"\x03\x04")
    f = decode_frame(frame(body, nobj=3, ntlv=3))
    assert f.other == {2: b"\x03\x04", 9: b"abcd"} and f.tlvs == ((2, 2), (9, 4), (2, 2))
    assert f.xyz.shape == (0, 3) and f.snr_db.shape == (0,)  # numDetectedObj 3 but no TLV 1: no points
    assert f.to_point_cloud(1.0, frame_id="awr").frame_id == "awr"


# --- streaming: split magic words, header checks, parameters -------------------------------------------
@pytest.mark.parametrize("k", range(1, 8))
def test_chunk_split_inside_the_magic_word(k: int) -> None:
    garbage = bytes(range(100, 140))
    data = garbage + numbered([5, 6])
    for cut in (len(garbage) + k, len(garbage) + 96 + k):  # inside the first and the second magic word
        p = FrameParser()
        got = p.feed(data[:cut])
        got += p.feed(data[cut:])
        assert [f.header.frame_number for f in got] == [5, 6]
        assert p.stats.bytes_discarded == len(garbage) and p.pending == 0 and p.stats.truncated == 0


def test_garbage_keeps_only_a_possible_magic_prefix() -> None:
    p = FrameParser()
    assert p.feed(bytes(50)) == [] and p.pending == 7 and p.stats.bytes_discarded == 43
    assert p.feed(MAGIC[:7]) == [] and p.pending == 7 and p.stats.bytes_discarded == 50
    assert p.feed(MAGIC[7:] + GOOD[8:15]) == [] and p.pending == 15  # magic found, header incomplete
    assert len(p.feed(GOOD[15:])) == 1 and p.pending == 0 and p.stats.bytes_discarded == 50
    # searched: 50 (garbage), 14 (7 kept + 7 new), 8 (up to the magic at 0), 88 (the frame after it)
    assert p.stats == ParserStats(bytes_in=146, frames=1, frame_bytes=96, bytes_discarded=50,
                                  bytes_scanned=50 + 14 + 8 + 88)


def test_bad_total_is_rejected_as_soon_as_the_header_arrives() -> None:
    for total in (0, 32, 100):  # below the header, or not a multiple of 32
        bad = bytearray(GOOD)
        bad[12:16] = struct.pack("<I", total)
        p = FrameParser()
        assert p.feed(bytes(bad[:16])) == [] and p.stats.inconsistent == 1  # not waiting for more bytes
        assert p.stats.bytes_discarded == 9 and p.pending == 7  # all but a possible magic prefix
        got = p.feed(bytes(bad[16:]) + GOOD)
        assert len(got) == 1 and p.stats.bytes_discarded == 96 and p.stats.inconsistent == 1
    p = FrameParser(max_packet_len=64)
    assert p.feed(GOOD[:16]) == [] and p.stats.inconsistent == 1  # 96 > max_packet_len
    p = FrameParser(max_packet_len=96)
    assert len(p.feed(GOOD)) == 1


def test_stats_count_frames_bytes_and_skipped_tlvs() -> None:
    extra = frame(ONE_POINT + tlv(2, bytes(8)) + tlv(6, bytes(24)), nobj=1, ntlv=4, fnum=2)
    p = FrameParser()
    got = p.feed(numbered([1]) + extra)
    assert len(got) == 2 and p.stats.frames == 2 and p.stats.frame_bytes == 96 + len(extra)
    assert p.stats.tlvs_skipped == 2 and p.stats.frame_gaps == 0 and p.stats.bytes_in == 96 + len(extra)


def test_magic_inside_a_frame_and_rejected_frames() -> None:
    # a magic word inside a frame cuts it short: the frame it starts is decoded
    inner = numbered([7])
    outer = frame(tlv(5, inner, length=len(inner) + 100), ntlv=1, total=160)
    p = FrameParser()
    got = p.feed(outer)
    assert p.stats.truncated == 1 and [f.header.frame_number for f in got] == [7]
    bad = bytearray(GOOD)
    bad[28:32] = struct.pack("<I", 2)  # numDetectedObj 2 but TLV 1 holds 1 point
    p = FrameParser()
    got = p.feed(bytes(bad) + bytes(bad) + GOOD)
    assert len(got) == 1 and p.stats.inconsistent == 2 and p.stats.bytes_discarded == 192


# --- frame-number gaps and jumps -----------------------------------------------------------------------
@pytest.mark.parametrize(
    ("numbers", "gaps", "jumps"),
    [
        ([100, 101, 102, 103], 0, 0),
        ([100, 101, 104], 2, 0),  # two frames lost
        ([100, 101, 102 | 1 << 31, 103], 0, 2),  # one corrupted frameNumber: away and back, no gap
        ([100, 101, 0xFFFFFFF0, 103], 0, 2),
        ([2**32 - 2, 2**32 - 1, 0, 1], 0, 1),  # the u32 wraps (after 13.6 years at 10 Hz): one jump
        ([500, 501, 1, 2], 0, 1),  # the sensor restarted
        ([7, 7, 8], 0, 1),  # a repeat
        ([0, DEFAULT_MAX_FRAME_GAP + 1], DEFAULT_MAX_FRAME_GAP, 0),  # the largest gap counted
        ([0, DEFAULT_MAX_FRAME_GAP + 2], 0, 1),  # one more is a jump
    ],
)
def test_frame_gaps_are_bounded(numbers: list[int], gaps: int, jumps: int) -> None:
    p = FrameParser()
    assert len(p.feed(numbered(numbers))) == len(numbers)
    assert (p.stats.frame_gaps, p.stats.frame_jumps) == (gaps, jumps)


def test_frame_gap_bound_is_a_parameter() -> None:
    p = FrameParser(max_frame_gap=5)
    p.feed(numbered([10, 16, 23]))  # a gap of 5 frames, then 6
    assert (p.stats.frame_gaps, p.stats.frame_jumps) == (5, 1)
    p = FrameParser(max_frame_gap=0)
    p.feed(numbered([1, 3, 4]))
    assert (p.stats.frame_gaps, p.stats.frame_jumps) == (0, 1)
    with pytest.raises(MmwaveError, match=r"^FrameParser: max_frame_gap must be >= 0, got -1$"):
        FrameParser(max_frame_gap=-1)


def shared_data() -> Path:
    env = os.environ.get("OMNIANT_SHARED_DATA")
    return Path(env) if env else Path(__file__).resolve().parents[3] / "shared" / "data"


STATIC = "radar/xwr16xx_processed_stream_2020_06_26T08_39_03_999.dat"


def static_capture() -> tuple[bytes, dict[str, object]]:
    path = shared_data() / STATIC
    if not path.is_file():
        pytest.skip(f"real capture not found at {path} (set OMNIANT_SHARED_DATA)")
    return path.read_bytes(), json.loads(path.with_suffix(".expected.json").read_text())


def test_real_static_capture_and_one_corrupted_frame_number() -> None:
    data, exp = static_capture()
    p = FrameParser()
    frames = p.feed(data)
    ef = exp["frames"]
    assert isinstance(ef, list) and len(frames) == len(ef) == 200
    assert [f.header.frame_number for f in frames] == list(range(9824, 10024))
    assert p.stats.tlvs_skipped == 600 and p.stats.frame_gaps == p.stats.frame_jumps == 0
    last = ef[-1]
    assert p.pending == len(data) - last["offset"] - last["totalPacketLen"]  # the truncated tail waits
    for f, e in zip(frames[:3], ef[:3], strict=True):
        prof = next(t for t in e["tlvs"] if t["type"] == 2)["profile_u16"]
        assert np.frombuffer(f.other[2], dtype="<u2").tolist() == prof
    bad = bytearray(data)
    at = ef[1]["offset"] + 20  # frameNumber of the second frame
    bad[at : at + 4] = struct.pack("<I", 0xFFFFFFF0)  # the corruption that once counted 4 294 957 455 gaps
    p = FrameParser()
    assert len(p.feed(bytes(bad))) == 200
    assert (p.stats.frame_gaps, p.stats.frame_jumps) == (0, 2)


# --- linear time ---------------------------------------------------------------------------------------
def big_frame(payload: int) -> bytes:
    return frame(tlv(5, bytes(payload)), ntlv=1)  # one RANGE_DOPPLER heat map


def bytewise(data: bytes) -> tuple[float, FrameParser]:
    p = FrameParser()
    t0 = time.perf_counter()
    for i in range(len(data)):
        p.feed(data[i : i + 1])
    return time.perf_counter() - t0, p


def test_bytewise_feed_does_linear_work() -> None:
    data = big_frame(40_000) + numbered([1, 2])
    _, p = bytewise(data)
    assert p.stats.frames == 3 and p.pending == 0
    # each feed searches its new byte plus a 7-byte overlap: <= 8 per byte (the old parser re-searched
    # the whole pending frame on every byte: about 40 000**2 / 2 = 8e8)
    assert p.stats.bytes_in == len(data) and p.stats.bytes_scanned <= 8 * len(data)
    p = FrameParser()
    chunks = range(0, len(data), 4096)
    assert len([f for i in chunks for f in p.feed(data[i : i + 4096])]) == 3
    assert p.stats.bytes_scanned <= len(data) + 8 * len(chunks)  # each byte about once


# (The byte counts above are the check of linear work: a test that timed 16 000 against 64 000 bytes,
# fed byte by byte, failed under a loaded machine, and speed is for benchmarks/, not tests.)


# --- any chunking gives the same frames and counters as one feed -------------------------------------
def damaged_stream(seed: int) -> bytes:
    """Frames of varied shapes with garbage, cut frames and bit flips between them (seeded)."""
    rng = np.random.default_rng(seed)
    parts: list[bytes] = []
    for k in range(12):
        n = int(rng.integers(0, 4))
        pts = [tuple(float(v) for v in rng.uniform(-3, 3, 4)) for _ in range(n)]
        body = sdk3_points(pts) + side([(10, 20)] * n) if n else b""
        f = frame(body, nobj=n, ntlv=2 if n else 0, fnum=k)
        kind = int(rng.integers(0, 6))
        if kind == 0:
            f = f[: int(rng.integers(1, len(f)))]  # cut short
        elif kind == 1:
            b = bytearray(f)
            b[int(rng.integers(0, len(b)))] ^= 1 << int(rng.integers(0, 8))
            f = bytes(b)
        elif kind == 2:
            junk = bytes(rng.integers(0, 256, int(rng.integers(1, 40)), dtype=np.uint8))
            f = junk + MAGIC[: int(rng.integers(0, 8))] + f
        parts.append(f)
    return b"".join(parts)


def summary(p: FrameParser, frames: list[object]) -> tuple[object, ...]:
    s = p.stats
    return (frames, s.bytes_in, s.frames, s.frame_bytes, s.bytes_discarded, s.truncated, s.inconsistent,
            s.tlvs_skipped, s.frame_gaps, s.frame_jumps, p.pending)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.lists(st.integers(1, 130), min_size=1, max_size=8))
def test_any_chunking_gives_the_same_result(seed: int, sizes: list[int]) -> None:
    data = damaged_stream(seed)

    def key(fs: list[Frame]) -> list[object]:
        return [(f.header, f.tlvs, f.xyz.tobytes(), f.snr_db.tobytes()) for f in fs]  # NaN-safe

    whole = FrameParser()
    ref = summary(whole, key(whole.feed(data)))
    p, got, i, k = FrameParser(), [], 0, 0
    while i < len(data):
        got += p.feed(data[i : i + sizes[k % len(sizes)]])
        i += sizes[k % len(sizes)]
        k += 1
    assert summary(p, key(got)) == ref
    assert p.stats.bytes_in == p.stats.frame_bytes + p.stats.bytes_discarded + p.pending


def test_counters_add_up_over_several_events() -> None:
    p = FrameParser()
    p.feed(numbered([1, 3, 6]))  # gaps of 1 and 2
    assert p.stats.frame_gaps == 3
    bad = bytearray(GOOD)
    bad[12:16] = struct.pack("<I", 100)  # totalPacketLen not a multiple of 32
    cut = numbered([7])[:50]  # cut short by the next magic word
    p = FrameParser()
    got = p.feed(bytes(bad) + bytes(bad) + cut + cut + GOOD)
    assert len(got) == 1 and (p.stats.inconsistent, p.stats.truncated) == (2, 2)


def test_parser_passes_its_packet_limit_to_the_decoder() -> None:
    big = big_frame(300_000)  # above the default 256 KiB limit
    p = FrameParser()
    assert p.feed(big) == [] and p.stats.inconsistent == 1
    got = FrameParser(max_packet_len=1 << 19).feed(big)  # the decoder must get the raised limit too
    assert len(got) == 1 and got[0].tlvs == ((5, 300_000),)


def test_short_buffer_at_an_offset() -> None:
    with pytest.raises(MmwaveTruncatedError) as t:
        decode_frame(b"junk" + GOOD[:11], offset=4)
    assert (t.value.what, t.value.offset) == ("frame header needs 16 bytes, 11 left", 4)


def test_sdk3_frames_have_no_sdk2_fields() -> None:
    f = decode_frame(GOOD)
    assert f.xyz_q_format is None and f.sdk2 is None
    f = decode_frame(frame(b"", version=SDK2))  # SDK 2 without TLV 1: none either
    assert f.xyz_q_format is None and f.sdk2 is None
