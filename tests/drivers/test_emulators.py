"""The URG and MD25 emulators' protocol state machines, driven without their pty threads: each reply
is decoded with the project's own codec and compared with exact values (PROTOCOLS.md §1, §3), so
that a one-token change to an emulator fails here (the pty tests only see what the drivers use)."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from omniant.drivers import scip
from omniant.drivers.md25 import Command, build_command
from omniant.drivers.md25_emulator import Md25Emulator
from omniant.drivers.urg_emulator import PARAMETERS, VERSION_INFO, UrgEmulator, values_from_ranges


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


RANGES = np.linspace(0.5, 5.0, 682)  # step 44 -> 0.5 m ... step 725 -> 5.0 m


@pytest.fixture
def emu() -> Iterator[tuple[UrgEmulator, Clock]]:
    clock = Clock()
    e = UrgEmulator(lambda: RANGES, scan_period_s=0.125, clock=clock)  # steps exact in binary
    yield e, clock
    e._close_pty()


def ask(e: UrgEmulator, line: bytes) -> bytes:
    e._inbuf += line
    e._handle_input()
    out, e._outbuf = e._outbuf, b""
    return out


# --- URG-04LX emulator ----------------------------------------------------------------------------------
def test_urg_info_replies(emu: tuple[UrgEmulator, Clock]) -> None:
    e, clock = emu
    assert scip.parse_simple(ask(e, b"SCIP2.0\n"), scip.CMD_SCIP2, ("0E",)) == "0E"
    assert scip.parse_info(ask(e, b"VV\n"), scip.CMD_VV) == dict(VERSION_INFO)
    assert scip.parse_info(ask(e, b"PP\n"), scip.CMD_PP) == dict(PARAMETERS)
    clock.t += 2.5
    ii = scip.parse_info(ask(e, b"II\n"), scip.CMD_II)
    assert ii == {"MODL": dict(PARAMETERS)["MODL"], "LASR": "OFF", "SCSP": "Initial(600[rpm])",
                  "MESM": "IDLE", "SBPS": "USB Full Speed", "TIME": "0009C4", "STAT": "Sensor works well."}
    assert scip.parse_simple(ask(e, b"BM\n"), scip.CMD_BM) == "00"
    assert scip.parse_simple(ask(e, b"BM\n"), scip.CMD_BM, ("02",)) == "02"  # already on
    assert scip.parse_info(ask(e, b"II\n"), scip.CMD_II)["LASR"] == "ON"
    assert scip.parse_simple(ask(e, b"QT\n"), scip.CMD_QT) == "00"
    assert scip.parse_info(ask(e, b"II\n"), scip.CMD_II)["LASR"] == "OFF"
    assert scip.parse_simple(ask(e, b"RS\n"), scip.CMD_RS) == "00"  # the timer restarts
    clock.t += 0.25
    assert scip.parse_info(ask(e, b"II\n"), scip.CMD_II)["TIME"] == "0000FA"
    for unknown in (b"XX", b"VV1", b"SCIP1.1"):
        assert scip.parse_simple(ask(e, unknown + b"\n"), unknown, ("0E",)) == "0E"
    assert e.commands == [b"SCIP2.0", b"VV", b"PP", b"II", b"BM", b"BM", b"II", b"QT", b"II", b"RS", b"II",
                          b"XX", b"VV1", b"SCIP1.1"]  # fmt: skip


def test_urg_line_endings_and_partial_lines(emu: tuple[UrgEmulator, Clock]) -> None:
    e, _ = emu
    out = ask(e, b"QT\r\nBM\rRS\nPP")  # CRLF, CR, LF; "PP" waits for its end of line
    assert out == b"QT\n00P\n\nBM\n00P\n\nRS\n00P\n\n" and e.commands == [b"QT", b"BM", b"RS"]
    assert scip.parse_info(ask(e, b"\n"), scip.CMD_PP)["AMIN"] == "44"


def test_urg_gd_and_gs_values(emu: tuple[UrgEmulator, Clock]) -> None:
    e, clock = emu
    r = ask(e, b"GD0044072501\n")
    with pytest.raises(scip.ScipStatusError, match="laser is off"):
        scip.parse_scan(r, b"GD0044072501\n")
    ask(e, b"BM\n")
    clock.t += 1.25
    r = scip.parse_scan(ask(e, b"GD0044072501\n"), b"GD0044072501\n")
    np.testing.assert_array_equal(r.values, np.rint(RANGES * 1000).astype(np.int64))
    assert r.timestamp_ms == 1250 and e.last_timestamp_ms == 1250
    np.testing.assert_array_equal(e.last_values, r.values)
    r = scip.parse_scan(ask(e, b"GD0040004601\n"), b"GD0040004601\n")  # steps 40..43 do not measure: 19
    assert r.values.tolist() == [19, 19, 19, 19, 500, 507, 513]
    r = scip.parse_scan(ask(e, b"GD0044005003\n"), b"GD0044005003\n")  # the minimum of each 3 steps
    assert r.values.tolist() == [500, 520, 540]
    r = scip.parse_scan(ask(e, b"GD0044004503\n"), b"GD0044004503\n")  # padded with the last step
    assert r.values.tolist() == [500]
    r = scip.parse_scan(ask(e, b"GS0044004400\n"), b"GS0044004400\n")  # cluster 0 is 1; 2 characters
    assert r.values.tolist() == [500]
    far = UrgEmulator(lambda: np.full(682, 4.5), clock=clock)
    far._laser = True
    assert scip.parse_scan(far._answer(b"GS0044004501"), b"GS0044004501\n").values.tolist() == [4095, 4095]
    far._close_pty()


@pytest.mark.parametrize(("line", "status"), [
    (b"GD0044076901", "04"), (b"GD0045004401", "05"), (b"GD004400450", "0C"), (b"GD00440045x1", "0C"),
    (b"MD00440725010000", "0C"), (b"MD0044072501x00", "0C"), (b"MD0044076901000", "04"),
])
def test_urg_scan_command_errors(emu: tuple[UrgEmulator, Clock], line: bytes, status: str) -> None:
    e, _ = emu
    ask(e, b"BM\n")
    assert scip.split_reply(ask(e, line + b"\n")) == scip.Reply(line, status, (), (0, len(line) + 1))
    assert scip.parse_scan(ask(e, b"GD0044076801\n")).values.size == 725 - 44 + 1 + 43  # end 768 is fine


def test_urg_md_stream_timing_and_counts(emu: tuple[UrgEmulator, Clock]) -> None:
    e, clock = emu
    md = b"MD0044004602103\n"  # steps 44..46, cluster 2, interval 1, 3 scans
    assert scip.parse_simple(ask(e, md), md) == "00"
    assert scip.parse_info(ask(e, b"II\n"), scip.CMD_II)["MESM"] == "Measuring"
    blocks = []
    for _ in range(8):  # every 0.125 s for 0.875 s; a scan every (interval + 1) x 0.125 s
        e._maybe_scan()
        if e._outbuf:
            blocks.append(scip.parse_scan(e._outbuf, b"MD0044004602103\n"))
            e._outbuf = b""
        clock.t += 0.125
    assert [b.remaining for b in blocks] == [2, 1, 0]
    assert [b.values.tolist() for b in blocks] == [[500, 513]] * 3  # cluster 2 over steps 44..46
    assert [b.timestamp_ms for b in blocks] == [0, 250, 500]
    assert scip.parse_info(ask(e, b"II\n"), scip.CMD_II)["LASR"] == "OFF"  # off after the last scan
    ask(e, b"MD0044004401000\n")  # endless: remaining is always 00
    seen = []
    for _ in range(3):
        e._maybe_scan()
        seen.append(scip.parse_scan(e._outbuf, b"MD0044004401000\n").remaining)
        e._outbuf = b""
        clock.t += 0.125
    assert seen == [0, 0, 0]
    ask(e, b"QT\n")
    clock.t += 1.0
    e._maybe_scan()
    assert e._outbuf == b""  # QT stopped it


def test_urg_output_queue_is_bounded(emu: tuple[UrgEmulator, Clock]) -> None:
    e, clock = emu
    ask(e, b"MD0044072501000\n")
    for _ in range(100):  # a host that never reads: about 2.1 kB per scan
        e._maybe_scan()
        clock.t += 0.125
    assert 64 * 1024 <= len(e._outbuf) < 64 * 1024 + 2200


def test_values_from_ranges_table() -> None:
    r = np.array([0.0194, 0.0195, 0.02, 5.6, 5.6004, 5.6006, 9.0, np.inf, -np.inf, np.nan, -1.0])
    assert values_from_ranges(r).tolist() == [19, 20, 20, 5600, 5600, 0, 0, 0, 19, 6, 19]
    assert values_from_ranges(np.array([0.029, 0.03, 4.0, 4.001]), 30, 4000).tolist() == [19, 30, 4000, 0]


# --- MD25 emulator -------------------------------------------------------------------------------------
def feed(e: Md25Emulator, cmd: Command, *data: int) -> bytes:
    return e.feed(build_command(cmd, *data))


@pytest.mark.parametrize(("mode", "s1", "s2", "codes"), [
    (0, 200, 50, (72, -78)),  # unsigned, 128 = stop
    (1, 0xFB, 7, (-5, 7)),  # signed
    (2, 178, 148, (30, 70)),  # speed 50, turn 20, forward: speed - turn, speed + turn
    (2, 78, 148, (-30, -70)),  # speed -50, turn 20, reverse: speed + turn, speed - turn
    (2, 128, 138, (-10, 10)),  # speed 0 counts as forward
    (3, 50, 20, (30, 70)),  # signed speed + turn
    (3, 0xCE, 20, (-30, -70)),
])
def test_md25_motor_codes_per_mode(mode: int, s1: int, s2: int, codes: tuple[int, int]) -> None:
    e = Md25Emulator()
    assert e.motor_codes() == (0, 0) and e.speed == [128, 128] and e.mode == 0  # power-up: stop
    feed(e, Command.SET_MODE, mode)
    assert e.speed == ([0, 0] if mode in (1, 3) else [128, 128])  # SET MODE resets to its stop
    feed(e, Command.SET_SPEED_1, s1)
    feed(e, Command.SET_SPEED_2, s2)
    assert e.motor_codes() == codes
    assert feed(e, Command.GET_SPEED_1) == bytes([s1]) and feed(e, Command.GET_SPEED_2) == bytes([s2])
    assert feed(e, Command.GET_MODE) == bytes([mode])


def test_md25_settings_and_their_limits() -> None:
    clock = Clock()
    e = Md25Emulator(timeout_s=1.5, clock=clock, volts=12.04, version=258)
    feed(e, Command.SET_MODE, 4)  # out of range: ignored
    assert e.mode == 0
    for rate, want in [(0, 5), (1, 1), (10, 10), (11, 10)]:
        feed(e, Command.SET_ACCELERATION, rate)
        assert feed(e, Command.GET_ACCELERATION) == bytes([want])
    assert feed(e, Command.GET_VOLTS) == b"\x78" and feed(e, Command.GET_VERSION) == b"\x02"
    assert feed(e, Command.GET_VI) == b"\x78\x00\x00"
    assert feed(e, Command.GET_CURRENT_1) == b"\x00" and feed(e, Command.GET_CURRENT_2) == b"\x00"
    for volts, byte in [(30.0, 255), (-1.0, 0)]:
        assert Md25Emulator(volts=volts).feed(build_command(Command.GET_VOLTS)) == bytes([byte])
    feed(e, Command.DISABLE_REGULATOR)
    assert not e.regulator_enabled
    feed(e, Command.ENABLE_REGULATOR)
    assert e.regulator_enabled
    feed(e, Command.DISABLE_TIMEOUT)
    assert not e.timeout_enabled
    feed(e, Command.ENABLE_TIMEOUT)
    assert e.timeout_enabled


def test_md25_timeout_boundary_and_restart() -> None:
    clock = Clock()
    e = Md25Emulator(timeout_s=1.5, clock=clock)
    feed(e, Command.SET_MODE, 1)
    feed(e, Command.SET_SPEED_1, 40)
    clock.t += 1.5
    assert e.check_timeout() and e.stopped and e.motor_codes() == (0, 0)  # at exactly 1.5 s
    assert not e.check_timeout()  # already stopped
    feed(e, Command.GET_MODE)
    assert e.stopped  # a GET does not restart the motors
    feed(e, Command.SET_SPEED_2, 3)
    assert not e.stopped and e.motor_codes() == (40, 3)
    assert not e.check_timeout(now=clock.t + 1.49) and e.check_timeout(now=clock.t + 1.5)
    feed(e, Command.DISABLE_TIMEOUT)
    feed(e, Command.SET_SPEED_1, 1)
    assert not e.check_timeout(now=clock.t + 100.0)


def test_md25_encoders_reset_and_wrap() -> None:
    raw = [2**31 - 1, -5]
    e = Md25Emulator(encoder_source=lambda: (raw[0], raw[1]))
    assert feed(e, Command.GET_ENCODERS) == (2**31 - 1).to_bytes(4, "big", signed=True) + (-5).to_bytes(
        4, "big", signed=True)
    raw[0] += 2  # past the int32 top: wraps to the bottom
    assert feed(e, Command.GET_ENCODER_1) == (-(2**31) + 1).to_bytes(4, "big", signed=True)
    feed(e, Command.RESET_ENCODERS)
    raw[1] -= 7
    assert feed(e, Command.GET_ENCODER_1) == bytes(4) and feed(e, Command.GET_ENCODER_2) == (-7).to_bytes(
        4, "big", signed=True)


def test_md25_feed_waits_for_whole_commands_and_skips_unknown() -> None:
    e = Md25Emulator()
    assert e.feed(b"\x00") == b"" and e.feed(b"\x34") == b""  # SET MODE without its data byte yet
    assert e.mode == 0 and e.feed(b"\x01") == b"" and e.mode == 1
    assert e.feed(b"\x00\x7f\x00\x29") == b"\x02"  # unknown 0x7f skipped, then GET VERSION
    assert e.feed(b"\x29\x29") == b"" and e.feed(b"\x00") == b"" and e.feed(b"\x2b") == b"\x01"
