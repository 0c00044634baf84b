"""AWR1642 CLI and data-port drivers with scripted ports and a stepped clock: reply classification,
prompt handling across reads, sync, configure's ordering and error naming, the data-port timeout and
stamps. Each test pins an exact outcome, so that a one-token change to the driver fails here."""

from __future__ import annotations

import sys
import types
from pathlib import Path

import numpy as np
import pytest

from omniant.core.types import RadarPointCloud
from omniant.drivers import awr1642
from omniant.drivers.awr1642 import (
    Awr1642Cli,
    Awr1642Data,
    MmwaveCliError,
    MmwaveTimeoutError,
    read_cfg,
    reply_ok,
)
from omniant.drivers.mmwave import FrameParser, encode_frame

PROMPT = "mmwDemo:/>"


class Clock:
    def __init__(self, step: float = 0.0) -> None:
        self.t, self.step = 0.0, step

    def __call__(self) -> float:
        self.t += self.step
        return self.t


class Cli:
    """A scripted CLI port: each write queues the next reply; reads hand out ``per_read`` bytes."""

    def __init__(self, replies: list[bytes], per_read: int = 256, banner: bytes = b"") -> None:
        self.replies, self.per_read, self.inbox = list(replies), per_read, banner
        self.written: list[bytes] = []
        self.sizes: list[int] = []

    def write(self, data: bytes, /) -> int:
        self.written.append(data)
        if self.replies:
            self.inbox += self.replies.pop(0)
        return len(data)

    def read(self, size: int = 1) -> bytes:
        self.sizes.append(size)
        n = min(size, self.per_read)
        out, self.inbox = self.inbox[:n], self.inbox[n:]
        return out


def done(cmd: str) -> bytes:
    return f"{cmd}\nDone\n{PROMPT}".encode()


def test_reply_ok_accepts_done_ignored_skipped() -> None:
    assert reply_ok("sensorStop", f"sensorStop\nIgnored: Sensor is already stopped\n{PROMPT}") == (
        "sensorStop\nIgnored: Sensor is already stopped\n")
    assert reply_ok("% x", "% x\nSkipped\n") == "% x\nSkipped\n"
    assert reply_ok("a", "a\nnot an Error line\nDone\n") == "a\nnot an Error line\nDone\n"  # Error must lead
    for body, shown in [("a\n  Error -2\nDone\n", "a\n  Error -2\nDone"), ("a\nbusy\n", "a\nbusy"),
                        ("", "(empty reply)"), (PROMPT, "(empty reply)")]:
        with pytest.raises(MmwaveCliError) as e:
            reply_ok("a", body, "f.cfg: line 4")
        assert str(e.value) == f"f.cfg: line 4: AWR1642 CLI rejected 'a': {shown!r}"
        assert e.value.command == "a" and e.value.offset is None
    with pytest.raises(MmwaveCliError) as e:
        reply_ok("x", "'x' is not recognized as a CLI command\n")
    assert str(e.value) == "AWR1642 CLI rejected 'x': \"'x' is not recognized as a CLI command\""


def test_read_cfg_from_a_path_and_from_text(tmp_path: Path) -> None:
    text = "% comment\n\n  sensorStop  \nflushCfg\n%frameCfg 0 1\n"
    path = tmp_path / "my.cfg"
    path.write_text(text)
    assert read_cfg(path) == read_cfg(str(path)) == read_cfg(text) == [(3, "sensorStop"), (4, "flushCfg")]
    assert read_cfg("sensorStart\n") == [(1, "sensorStart")]


def test_prompt_split_across_reads_and_replies_in_one_read() -> None:
    port = Cli([done("flushCfg") + done("sensorStop")], per_read=3)  # both replies arrive after one write
    cli = Awr1642Cli(port)
    assert cli.command("flushCfg") == "flushCfg\nDone\n"
    assert port.written == [b"flushCfg\n"] and set(port.sizes) == {256}
    assert cli.command("sensorStop") == "sensorStop\nDone\n"  # from what the first read kept


def test_cli_timeout_names_the_command_and_what_came() -> None:
    port = Cli([b"sensorStart\nDebug: Init Calibration Status = 0x1fe\n"])
    cli = Awr1642Cli(port, timeout_s=1.0, clock=Clock(0.3))
    with pytest.raises(MmwaveTimeoutError) as e:
        cli.command("sensorStart")
    assert str(e.value) == ("AWR1642 CLI: no prompt 'mmwDemo:/>' within 1.0 s after 'sensorStart'; got "
                            "b'sensorStart\\nDebug: Init Calibration Status = 0x1fe\\n'")
    port.replies = [done("sensorStop")]
    assert cli.command("sensorStop") == "sensorStop\nDone\n"  # the stale half reply was dropped


def test_sync_swallows_the_banner_and_stale_prompts() -> None:
    banner = b"xWR16xx MMW Demo 03.04.00.03\n" + PROMPT.encode() + b"\n" + PROMPT.encode() * 3
    port = Cli([b"\n" + PROMPT.encode() + b"stale"], per_read=8, banner=banner)
    cli = Awr1642Cli(port, clock=Clock(0.001))
    cli.sync()
    assert port.written == [b"\n"] and port.inbox == b""
    port.replies = [done("flushCfg")]
    assert cli.command("flushCfg") == "flushCfg\nDone\n"


def test_sync_stops_at_the_deadline_when_input_never_stops() -> None:
    class Chatty(Cli):
        def read(self, size: int = 1) -> bytes:
            self.sizes.append(size)
            return PROMPT.encode()

    port = Chatty([])
    Awr1642Cli(port, timeout_s=0.5, clock=Clock(0.125)).sync()  # steps exact in binary
    # one read finds the prompt at t = 0.375; the drain's deadline 0.875 is reached after 4 more reads
    assert len(port.sizes) == 5 and port.written == [b"\n"]


def test_configure_order_and_where() -> None:
    lines = [(1, "sensorStop"), (3, "flushCfg"), (4, "sensorStart 0"), (9, "guiMonitor -1 1")]
    replies = [done("sensorStop"), done("flushCfg"), done("guiMonitor -1 1"), done("sensorStart 0")]
    port = Cli(replies)
    out = Awr1642Cli(port).configure(lines, where="my.cfg")
    assert port.written == [b"sensorStop\n", b"flushCfg\n", b"guiMonitor -1 1\n", b"sensorStart 0\n"]
    assert out == [f"{c}\nDone\n" for c in ("sensorStop", "flushCfg", "guiMonitor -1 1", "sensorStart 0")]
    port = Cli([done("sensorStop"), done("a"), done("sensorStart")])
    Awr1642Cli(port).configure(["a"])  # plain strings, no sensorStart in them: a plain one is sent
    assert port.written == [b"sensorStop\n", b"a\n", b"sensorStart\n"]
    port = Cli([done("sensorStop"), done("a"), b"b\nError -1\n" + PROMPT.encode()])
    with pytest.raises(MmwaveCliError) as e:
        Awr1642Cli(port).configure(["a", "b"], where="x.cfg")
    assert str(e.value) == "x.cfg: line 2: AWR1642 CLI rejected 'b': 'b\\nError -1'"
    port = Cli([done("sensorStop"), b"sensorStart\nError -3\n" + PROMPT.encode()])
    with pytest.raises(MmwaveCliError, match=r"^x\.cfg: sensorStart: "):
        Awr1642Cli(port).configure([], where="x.cfg")
    port = Cli([b"sensorStop\nError -1\n" + PROMPT.encode()])
    with pytest.raises(MmwaveCliError, match=r"^cfg: sensorStop: "):
        Awr1642Cli(port).configure(["a"])


# -- data port -------------------------------------------------------------------------------------------
def cloud(k: int, n: int = 2) -> RadarPointCloud:
    rng = np.random.default_rng(k)
    return RadarPointCloud(stamp=0.0, frame_id="radar", points=rng.uniform(-2, 2, (n, 3)),
                           doppler=rng.uniform(-1, 1, n), snr=rng.uniform(5, 30, n), frame_number=k)


class DataPort:
    def __init__(self, chunks: list[bytes]) -> None:
        self.chunks, self.sizes = list(chunks), []

    def read(self, size: int = 1) -> bytes:
        self.sizes.append(size)
        return self.chunks.pop(0) if self.chunks else b""


def test_poll_reads_one_chunk_into_the_given_parser() -> None:
    f1, f2 = encode_frame(cloud(1), 1), encode_frame(cloud(2), 2)
    parser = FrameParser()
    port = DataPort([f1 + f2[:10], f2[10:]])
    data = Awr1642Data(port, parser, chunk=1000)
    assert data.parser is parser
    assert [f.header.frame_number for f in data.poll()] == [1]
    assert [f.header.frame_number for f in data.poll()] == [2]
    assert port.sizes == [1000, 1000] and parser.stats.frames == 2
    assert Awr1642Data(DataPort([])).chunk == 4096


def test_clouds_stamps_and_timeout() -> None:
    frames = [encode_frame(cloud(k), k) for k in (5, 6)]
    port = DataPort([frames[0], b"", frames[1]])
    clock = Clock(0.25)
    it = Awr1642Data(port).clouds(clock=clock, timeout_s=1.0, frame_id="front")
    a = next(it)
    assert (a.frame_number, a.stamp, a.frame_id) == (5, 0.5, "front")  # clock() read at start, then per poll
    np.testing.assert_allclose(a.points, cloud(5).points, rtol=1e-6, atol=1e-6)
    b = next(it)
    assert (b.frame_number, b.stamp) == (6, 1.0)  # one empty poll in between, well within 1 s
    with pytest.raises(MmwaveTimeoutError) as e:
        next(it)
    assert str(e.value) == "AWR1642 data port: no frame for 1.0 s"
    assert clock.t == pytest.approx(2.25)  # gave up at the first poll more than 1 s after frame 6


def test_clouds_without_timeout_keep_polling() -> None:
    port = DataPort([b""] * 50 + [encode_frame(cloud(9), 9)])
    c = next(Awr1642Data(port).clouds(clock=Clock(1.0), timeout_s=None))
    assert c.frame_number == 9 and c.frame_id == "radar" and port.chunks == []


def test_open_serial_passes_device_rate_and_timeout(monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[tuple[str, int, float]] = []

    def fake_serial(device: str, baudrate: int, timeout: float) -> object:
        calls.append((device, baudrate, timeout))
        return object()

    monkeypatch.setitem(sys.modules, "serial", types.SimpleNamespace(Serial=fake_serial))
    awr1642.open_serial("/dev/ttyACM1", awr1642.DATA_BAUD)
    awr1642.open_serial("/dev/ttyACM0", awr1642.CLI_BAUD, timeout_s=0.2)
    assert calls == [("/dev/ttyACM1", 921600, 0.05), ("/dev/ttyACM0", 115200, 0.2)]


def test_cli_error_fields() -> None:
    e = MmwaveCliError("lowPower 0 1", "lowPower 0 1\nError -1\n")
    assert str(e) == "AWR1642 CLI rejected 'lowPower 0 1': 'lowPower 0 1\\nError -1'"
    assert (e.command, e.reply) == ("lowPower 0 1", "lowPower 0 1\nError -1\n")


def test_not_recognized_wins_over_done() -> None:
    with pytest.raises(MmwaveCliError):
        reply_ok("x", "'x' is not recognized as a CLI command\nDone\n")


def test_cli_details() -> None:
    assert Awr1642Cli(Cli([])).timeout_s == 2.0
    port = Cli([b"a" * 100 + b"b" * 200])  # no prompt: the message shows the last 200 bytes
    with pytest.raises(MmwaveTimeoutError) as e:
        Awr1642Cli(port, timeout_s=1.0, clock=Clock(0.5)).command("x")
    assert str(e.value).endswith("after 'x'; got b'" + "b" * 200 + "'")
    assert len(port.sizes) == 2  # reads at t = 1.0 and 1.5 (not past the 1.5 s deadline), gives up at 2.0
    port = Cli([done("a") + done("b")])  # both replies in one read: the first prompt ends the first
    cli = Awr1642Cli(port)
    assert cli.command("a") == "a\nDone\n" and cli.command("b") == "b\nDone\n"
    port = Cli([b"a\n\xc3\xa9\xff Done\n" + PROMPT.encode()])  # not ASCII: replaced byte by byte
    assert Awr1642Cli(port).command("a") == "a\n\ufffd\ufffd\ufffd Done\n"
    port = Cli([b"bad\nError -1\n" + PROMPT.encode()])
    with pytest.raises(MmwaveCliError) as err:
        Awr1642Cli(port).command("bad")
    assert str(err.value) == "AWR1642 CLI rejected 'bad': 'bad\\nError -1'"  # no where: no prefix
    with pytest.raises(MmwaveTimeoutError, match=r"after '\(empty line\)'"):
        Awr1642Cli(Cli([]), timeout_s=0.5, clock=Clock(0.25)).sync()
