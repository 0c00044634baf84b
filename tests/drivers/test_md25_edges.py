"""MD25 codec and driver at their edges: every GET's exact decoding, every limit on both sides, the
serial read loop and flush, every I2C register and command byte, and the error paths (PROTOCOLS.md §3).
Each test pins an exact outcome, so that a one-token change to the driver fails here."""

from __future__ import annotations

import sys
import types

import pytest

from omniant.drivers.md25 import (
    Command,
    I2cTransport,
    Md25,
    Md25IoError,
    Md25ReplyError,
    Md25TimeoutError,
    Md25ValueError,
    SerialTransport,
    build_command,
    byte_to_speed,
    open_i2c_bus,
    parse_reply,
    parse_volts,
    speed_to_byte,
)


def test_every_get_decodes_exactly() -> None:
    cases: list[tuple[Command, bytes, object]] = [
        (Command.GET_SPEED_1, b"\x81", 0x81),
        (Command.GET_SPEED_2, b"\x7f", 0x7F),
        (Command.GET_ENCODER_1, bytes.fromhex("ff ff ff fd"), -3),
        (Command.GET_ENCODER_2, bytes.fromhex("00 10 56 32"), 1_070_642),
        (Command.GET_ENCODERS, bytes.fromhex("00 00 01 00 ff ff ff 00"), (256, -256)),
        (Command.GET_VOLTS, b"\x79", 12.1),
        (Command.GET_CURRENT_1, b"\x17", 2.3),
        (Command.GET_CURRENT_2, b"\x05", 0.5),
        (Command.GET_VERSION, b"\x02", 2),
        (Command.GET_ACCELERATION, b"\x0a", 10),
        (Command.GET_MODE, b"\x03", 3),
        (Command.GET_VI, bytes([121, 15, 27]), (12.1, 1.5, 2.7)),
    ]
    for cmd, raw, want in cases:
        assert parse_reply(cmd, raw) == pytest.approx(want), cmd.name
        assert parse_reply(int(cmd), list(raw)) == pytest.approx(want)  # an int and a list work too


def test_reply_errors_name_the_command() -> None:
    with pytest.raises(Md25ReplyError) as e:
        parse_reply(Command.GET_VI, b"\x01\x02")
    assert str(e.value) == "MD25 GET_VI (0x2C): need 3 reply byte(s), got 2 (01 02)"
    with pytest.raises(Md25ReplyError) as e:
        parse_reply(0x99, b"")
    assert str(e.value) == "MD25: unknown command byte 0x99"
    with pytest.raises(Md25ReplyError) as e:
        parse_reply(Command.RESET_ENCODERS, b"")
    assert str(e.value) == "MD25 RESET_ENCODERS (0x35): is a SET and has no reply"
    with pytest.raises(Md25ReplyError) as e:
        parse_volts(b"")
    assert str(e.value) == "MD25 GET_VOLTS: need 1 byte, got 0 ()"


def test_build_command_limits() -> None:
    assert build_command(Command.SET_SPEED_1, 0) == b"\x00\x31\x00"
    assert build_command(Command.SET_SPEED_1, 255) == b"\x00\x31\xff"
    assert build_command(0x21) == b"\x00\x21"  # a plain int is a command too
    for bad in (-1, 256):
        with pytest.raises(Md25ValueError) as e:
            build_command(Command.SET_ACCELERATION, bad)
        assert str(e.value) == f"MD25 SET_ACCELERATION (0x33): data byte {bad} is not in 0..255"
    with pytest.raises(Md25ValueError) as e:
        build_command(Command.GET_VOLTS, 1)
    assert str(e.value) == "MD25 GET_VOLTS (0x26): takes 0 data byte(s), got 1"
    with pytest.raises(Md25ValueError, match=r"^MD25: unknown command byte 0x7E$"):
        build_command(0x17E)  # only the low byte is shown


@pytest.mark.parametrize(("mode", "lo", "hi"), [(0, 0, 255), (1, -128, 127), (2, 0, 255), (3, -128, 127)])
def test_speed_limits_per_mode(mode: int, lo: int, hi: int) -> None:
    assert speed_to_byte(lo, mode) == lo & 0xFF and speed_to_byte(hi, mode) == hi
    for bad in (lo - 1, hi + 1):
        with pytest.raises(Md25ValueError) as e:
            speed_to_byte(bad, mode)
        assert str(e.value) == f"MD25: speed {bad} out of {lo}..{hi} for mode {mode}"
    assert byte_to_speed(0x80, mode) == (-128 if lo else 128)
    assert byte_to_speed(0x17F, mode) == 127  # only the low byte counts


def test_bad_modes() -> None:
    for fn in (lambda: speed_to_byte(0, 4), lambda: byte_to_speed(0, 4), lambda: byte_to_speed(0, -1)):
        with pytest.raises(Md25ValueError) as e:
            fn()
        assert str(e.value).startswith("MD25: mode ") and str(e.value).endswith(" is not 0..3")
    bus = Bus()
    with pytest.raises(Md25ValueError, match=r"^MD25: mode 4 is not 0\.\.3$"):
        Md25(I2cTransport(bus), mode=4)
    md = Md25(I2cTransport(bus), mode=3)
    assert md.mode == 3 and bus.writes == []  # the constructor sends nothing
    with pytest.raises(Md25ValueError, match=r"^MD25: mode 5 is not 0\.\.3$"):
        md.set_mode(5)
    assert md.mode == 3 and bus.writes == []


# -- serial: flush, read loop, errors ------------------------------------------------------------------
class Port:
    """A scripted serial port: ``replies`` answer successive writes, handed out ``per_read`` bytes at a
    time; ``stale`` bytes sit in the input until ``reset_input_buffer``."""

    def __init__(self, replies: list[bytes], per_read: int = 1, stale: bytes = b"") -> None:
        self.replies, self.per_read, self.inbox = list(replies), per_read, stale
        self.written: list[bytes] = []
        self.flushes = 0
        self.sizes: list[int] = []

    def reset_input_buffer(self) -> None:
        self.flushes += 1
        self.inbox = b""

    def write(self, data: bytes, /) -> int:
        self.written.append(data)
        if self.replies:
            self.inbox += self.replies.pop(0)
        return len(data)

    def read(self, size: int = 1, /) -> bytes:
        self.sizes.append(size)
        n = min(size, self.per_read)
        out, self.inbox = self.inbox[:n], self.inbox[n:]
        return out


def test_serial_query_flushes_then_reads_in_pieces() -> None:
    port = Port([bytes.fromhex("00 00 00 05 ff ff ff fb")], per_read=3, stale=b"\x99\x98")
    md = Md25.serial(port)
    assert md.read_encoders() == (5, -5)  # stale bytes dropped, reply assembled from 3 + 3 + 2
    assert port.flushes == 1 and port.written == [b"\x00\x25"] and port.sizes == [8, 5, 2]


def test_serial_short_reply_and_port_errors() -> None:
    port = Port([b"\x01\x02\x03"], per_read=2)
    with pytest.raises(Md25TimeoutError) as e:
        SerialTransport(port).query(Command.GET_ENCODER_2)
    assert str(e.value) == "MD25 GET_ENCODER_2 (0x24): timed out with 3 of 4 reply byte(s) (01 02 03)"

    class NoFlush:  # a port without reset_input_buffer (not every pyserial-like object has one)
        def __init__(self) -> None:
            self.written: list[bytes] = []

        def write(self, data: bytes, /) -> int:
            self.written.append(data)
            return len(data)

        def read(self, size: int = 1, /) -> bytes:
            return b"\x07"[:size]

    nf = NoFlush()
    assert SerialTransport(nf).query(Command.GET_MODE) == b"\x07" and nf.written == [b"\x00\x2b"]

    class Broken(Port):
        def read(self, size: int = 1, /) -> bytes:
            raise OSError(5, "Input/output error")

    with pytest.raises(Md25IoError) as io:
        SerialTransport(Broken([])).query(Command.GET_VERSION)
    assert str(io.value) == "MD25 GET_VERSION (0x29): serial read failed: [Errno 5] Input/output error"


def test_serial_driver_bytes_for_every_setter() -> None:
    port = Port([b"\x80", b"\xfe", b"\x05"])
    md = Md25.serial(port)
    assert md.mode == 0
    assert md.get_speed(1) == 128 and md.get_speed(2) == 254  # mode 0: unsigned
    assert md.get_mode() == 5
    md.set_speeds(255, 0)
    md.set_mode(1)
    md.set_speed(2, -1)
    md.set_acceleration(1)
    md.set_acceleration(10)
    md.enable_regulator()
    md.disable_regulator()
    md.enable_timeout()
    md.disable_timeout()
    md.reset_encoders()
    assert [w.hex(" ") for w in port.written] == [
        "00 21", "00 22", "00 2b",  # GET SPEED 1, GET SPEED 2, GET MODE
        "00 31 ff", "00 32 00",  # set_speeds(255, 0) in mode 0
        "00 34 01",  # SET MODE 1
        "00 32 ff",  # SET SPEED 2 -1 in mode 1
        "00 33 01", "00 33 0a",  # acceleration 1 and 10
        "00 37", "00 36", "00 39", "00 38", "00 35",
    ]


def test_driver_argument_limits_send_nothing() -> None:
    port = Port([])
    md = Md25.serial(port)
    for call, msg in [
        (lambda: md.set_acceleration(0), "MD25: acceleration 0 is not 1..10"),
        (lambda: md.set_acceleration(11), "MD25: acceleration 11 is not 1..10"),
        (lambda: md.set_speed(3, 0), "MD25: motor 3 is not 1 or 2"),
        (lambda: md.set_speed(0, 0), "MD25: motor 0 is not 1 or 2"),
        (lambda: md.get_speed(3), "MD25: motor 3 is not 1 or 2"),
        (lambda: md.set_speeds(128, 256), "MD25: speed 256 out of 0..255 for mode 0"),
        (lambda: md.set_speeds(-1, 128), "MD25: speed -1 out of 0..255 for mode 0"),
    ]:
        with pytest.raises(Md25ValueError) as e:
            call()
        assert str(e.value) == msg
    assert port.written == []  # set_speeds validates both before sending either


# -- I2C -------------------------------------------------------------------------------------------------
class Bus:
    """smbus2-like: registers 0..16 of one board, every call recorded."""

    def __init__(self, regs: list[int] | None = None, short: bool = False, fail: bool = False) -> None:
        self.regs = regs if regs is not None else list(range(100, 117))
        self.short, self.fail = short, fail
        self.writes: list[tuple[int, int, int]] = []
        self.reads: list[tuple[str, int, int, int]] = []

    def write_byte_data(self, addr: int, reg: int, value: int, /) -> None:
        if self.fail:
            raise OSError(121, "Remote I/O error")
        self.writes.append((addr, reg, value))

    def read_byte_data(self, addr: int, reg: int, /) -> int:
        if self.fail:
            raise OSError(121, "Remote I/O error")
        self.reads.append(("byte", addr, reg, 1))
        return self.regs[reg] | 0x100  # a sloppy bus may return more than 8 bits: the driver masks them

    def read_i2c_block_data(self, addr: int, reg: int, length: int, /) -> list[int]:
        self.reads.append(("block", addr, reg, length))
        return [v | 0x100 for v in self.regs[reg : reg + length - (1 if self.short else 0)]]


def test_i2c_reads_every_register() -> None:
    bus = Bus()
    link = I2cTransport(bus, 0x5A)
    want = {
        Command.GET_SPEED_1: (0, 1), Command.GET_SPEED_2: (1, 1), Command.GET_ENCODER_1: (2, 4),
        Command.GET_ENCODER_2: (6, 4), Command.GET_ENCODERS: (2, 8), Command.GET_VOLTS: (10, 1),
        Command.GET_CURRENT_1: (11, 1), Command.GET_CURRENT_2: (12, 1), Command.GET_VERSION: (13, 1),
        Command.GET_ACCELERATION: (14, 1), Command.GET_MODE: (15, 1), Command.GET_VI: (10, 3),
    }
    for cmd, (reg, n) in want.items():
        assert link.query(cmd) == bytes(range(100 + reg, 100 + reg + n)), cmd.name
        assert bus.reads[-1] == ("byte" if n == 1 else "block", 0x5A, reg, n)  # blocks latch encoders


def test_i2c_writes_every_register_and_command() -> None:
    bus = Bus()
    md = Md25(I2cTransport(bus, 0x59), mode=1)
    md.set_speed(1, -128)
    md.set_speed(2, 127)
    md.set_acceleration(7)
    md.set_mode(2)
    md.reset_encoders()
    md.disable_regulator()
    md.enable_regulator()
    md.disable_timeout()
    md.enable_timeout()
    assert bus.writes == [(0x59, 0, 0x80), (0x59, 1, 0x7F), (0x59, 14, 7), (0x59, 15, 2), (0x59, 16, 0x20),
                          (0x59, 16, 0x30), (0x59, 16, 0x31), (0x59, 16, 0x32), (0x59, 16, 0x33)]  # fmt: skip


def test_i2c_addresses_and_errors() -> None:
    assert I2cTransport(Bus(), 0x08).address == 0x08 and I2cTransport(Bus(), 0x77).address == 0x77
    assert I2cTransport(Bus()).address == 0x58  # 0xB0 in Devantech's notation
    for bad in (0x07, 0x78, 0xB0):
        with pytest.raises(Md25ValueError) as e:
            I2cTransport(Bus(), bad)
        assert str(e.value) == f"MD25: I2C address 0x{bad:02X} is not a 7-bit address (0x58..0x5F)"
    with pytest.raises(Md25ValueError):
        I2cTransport(Bus()).send(Command.SET_MODE, 300)  # data checked before the bus is touched
    with pytest.raises(Md25ReplyError) as r:
        I2cTransport(Bus(short=True)).query(Command.GET_ENCODERS)
    assert str(r.value) == "MD25 GET_ENCODERS (0x25): I2C read gave 7 of 8 byte(s)"
    broken = I2cTransport(Bus(fail=True), 0x59)
    with pytest.raises(Md25IoError) as io:
        broken.send(Command.SET_SPEED_1, 1)
    assert str(io.value) == "MD25 SET_SPEED_1 (0x31) at 0x59: I2C write failed: [Errno 121] Remote I/O error"
    with pytest.raises(Md25IoError) as io:
        broken.query(Command.GET_VOLTS)
    assert str(io.value) == "MD25 GET_VOLTS (0x26) at 0x59: I2C read failed: [Errno 121] Remote I/O error"


def test_i2c_bus_by_number(monkeypatch: pytest.MonkeyPatch) -> None:
    opened: list[int] = []

    class SMBus(Bus):
        def __init__(self, number: int) -> None:
            if number == 9:
                raise FileNotFoundError(2, "No such file or directory")
            opened.append(number)
            super().__init__()

    monkeypatch.setitem(sys.modules, "smbus2", types.SimpleNamespace(SMBus=SMBus))
    md = Md25.i2c(3, 0x5B)
    assert opened == [3] and isinstance(md.transport, I2cTransport) and md.transport.address == 0x5B
    assert isinstance(open_i2c_bus(4), SMBus) and opened == [3, 4]
    with pytest.raises(Md25IoError) as e:
        open_i2c_bus(9)
    assert str(e.value) == "MD25: cannot open I2C bus 9: [Errno 2] No such file or directory"


def test_encoder_parsers_name_short_input() -> None:
    from omniant.drivers.md25 import parse_encoder, parse_encoders

    with pytest.raises(Md25ReplyError) as e:
        parse_encoder(b"\x01\x02")
    assert str(e.value) == "MD25 encoder: need 4 bytes, got 2 (01 02)"
    with pytest.raises(Md25ReplyError) as e:
        parse_encoders(b"\x01\x02\x03")
    assert str(e.value) == "MD25 GET_ENCODERS: need 8 bytes, got 3 (01 02 03)"
