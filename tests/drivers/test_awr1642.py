"""AWR1642 CLI and data-port drivers against the two-pty emulator (real ptys through pyserial)."""

from __future__ import annotations

import time
from collections.abc import Iterator

import numpy as np
import pytest
import serial

from omniant.core.types import RadarPointCloud
from omniant.drivers.awr1642 import (
    Awr1642Cli,
    Awr1642Data,
    MmwaveCliError,
    MmwaveTimeoutError,
    read_cfg,
    reply_ok,
)
from omniant.drivers.mmwave_emulator import MmwaveEmulator

CFG = """% a demo cfg in the SDK 3 style (written for this test)
sensorStop
flushCfg

dfeDataOutputMode 1
channelCfg 15 3 0
profileCfg 0 77 429 7 57.14 0 0 70 1 256 5209 0 0 30
frameCfg 0 1 16 0 100 1 0
sensorStart
guiMonitor -1 1 1 0 0 0 1
"""


def cloud_for(k: int) -> RadarPointCloud:
    rng = np.random.default_rng(k)
    n = 3 + k % 5
    return RadarPointCloud(
        stamp=0.0, frame_id="radar", points=rng.uniform(-3, 3, (n, 3)), doppler=rng.uniform(-1, 1, n),
        snr=rng.uniform(10, 40, n), frame_number=k,
    )


@pytest.fixture
def emu() -> Iterator[MmwaveEmulator]:
    with MmwaveEmulator(cloud_for, frame_period_s=0.02, first_frame=1, fail_commands={"lowPower"}) as e:
        yield e


def test_read_cfg_skips_comments_and_blanks() -> None:
    lines = read_cfg(CFG)
    assert lines[0] == (2, "sensorStop") and all(not c.startswith("%") and c for _, c in lines)
    assert len(lines) == 8


def test_reply_ok_classifies() -> None:
    assert "Done" in reply_ok("flushCfg", "flushCfg\nDone\nmmwDemo:/>")
    with pytest.raises(MmwaveCliError, match="not recognized"):
        reply_ok("foo", "foo\n'foo' is not recognized as a CLI command\nmmwDemo:/>")
    with pytest.raises(MmwaveCliError, match="Error -1"):
        reply_ok("lowPower 0 1", "lowPower 0 1\nError -1\nmmwDemo:/>")
    with pytest.raises(MmwaveCliError, match="empty"):
        reply_ok("x", "mmwDemo:/>")


def test_cli_configure_against_emulator(emu: MmwaveEmulator) -> None:
    with serial.Serial(emu.cli_path, 115200, timeout=0.05) as port:
        cli = Awr1642Cli(port, timeout_s=2.0)
        cli.sync()
        replies = cli.configure(read_cfg(CFG), where="test.cfg")
        assert len(replies) == 8 and all("Done" in r for r in replies)
        # sensorStop first, sensorStart last, guiMonitor (after sensorStart in the file) moved before it
        assert emu.commands[0] == "sensorStop" and emu.commands[-1] == "sensorStart"
        assert emu.commands[-2].startswith("guiMonitor") and emu.streaming
        with pytest.raises(MmwaveCliError, match="not recognized") as e:
            cli.command("bogusCmd 1 2", where="test.cfg: line 99")
        assert "test.cfg: line 99" in str(e.value) and e.value.command == "bogusCmd 1 2"
        with pytest.raises(MmwaveCliError, match="Error -1"):
            cli.command("lowPower 0 1")
        assert "Done" in cli.command("sensorStop")  # the CLI is still in step after errors
        assert not emu.streaming


def test_cli_timeout_without_device() -> None:
    class Silent:
        def read(self, size: int = 1) -> bytes:
            return b""

        def write(self, data: bytes, /) -> int:
            return len(data)

    t = [0.0]

    def clock() -> float:
        t[0] += 0.1
        return t[0]

    with pytest.raises(MmwaveTimeoutError, match="sensorStop"):
        Awr1642Cli(Silent(), timeout_s=1.0, clock=clock).command("sensorStop")


def test_data_stream_end_to_end(emu: MmwaveEmulator) -> None:
    with serial.Serial(emu.cli_path, 115200, timeout=0.05) as cp, \
            serial.Serial(emu.data_path, 921600, timeout=0.05) as dp:
        cli = Awr1642Cli(cp)
        cli.sync()
        data = Awr1642Data(dp)
        cli.configure(read_cfg(CFG))
        got: list[RadarPointCloud] = []
        deadline = time.monotonic() + 5.0
        for c in data.clouds(timeout_s=2.0):
            got.append(c)
            if len(got) == 5 or time.monotonic() > deadline:
                break
        cli.command("sensorStop")
    assert len(got) == 5
    assert data.parser.stats.inconsistent == 0 and data.parser.stats.truncated == 0
    k0 = got[0].frame_number
    assert [c.frame_number for c in got] == list(range(k0, k0 + 5))
    for c in got:
        want = cloud_for(c.frame_number)
        assert c.frame_id == "radar" and len(c) == len(want)
        np.testing.assert_allclose(c.points, want.points.astype(np.float32), rtol=0, atol=0)
        np.testing.assert_allclose(c.doppler, want.doppler.astype(np.float32), rtol=0, atol=0)
        np.testing.assert_allclose(c.snr, want.snr, atol=0.05 + 1e-9)


def test_a_data_port_that_goes_away_is_an_mmwave_error() -> None:
    import serial

    from omniant.drivers.awr1642 import MmwaveIoError

    class GonePort:
        def read(self, n: int) -> bytes:
            raise serial.SerialException("device reports readiness to read but returned no data")

    with pytest.raises(MmwaveIoError, match="data port: read failed"):
        Awr1642Data(GonePort()).poll()  # type: ignore[arg-type]
