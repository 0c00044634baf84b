"""AWR1642BOOST running the mmWave SDK out-of-box demo: CLI configuration and data-port streaming.

Two USB CDC ports (``/work/shared/PROTOCOLS.md`` §2.1-2.2): the CLI UART (115200 8N1) takes one
command per ``\\n``-terminated line, echoes it, answers ``Done`` (success), ``Error <n>`` (handler
failed) or ``'<tok>' is not recognized as a CLI command`` (unknown), and prints the prompt
``mmwDemo:/>`` before every read (TI ``cli.c`` ``CLI_task``; TI-RL ``mmWaveCommSrv.cpp`` reads until
``":/>"``). SDK 3.x may answer ``Ignored: ...`` (e.g. ``sensorStop`` while stopped) and ``Skipped`` for
``%`` lines; both count as success here. The data UART (921600 8N1) carries the frames that
:mod:`omniant.drivers.mmwave` decodes.

Both classes take pyserial-like port objects (:class:`SerialPort`: ``read(size)`` returning at most
``size`` bytes, possibly none after the port's own timeout, and ``write(data)``), so tests hand them
pseudo-terminals opened with pyserial, or fakes. :func:`open_serial` opens a real device.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Protocol

from omniant.core.types import RadarPointCloud
from omniant.drivers.mmwave import Frame, FrameParser, MmwaveError

PROMPT = b"mmwDemo:/>"
CLI_BAUD = 115200
DATA_BAUD = 921600


class SerialPort(Protocol):
    """The part of ``serial.Serial`` the drivers use."""

    def read(self, size: int = 1) -> bytes: ...

    def write(self, data: bytes, /) -> int | None: ...


class MmwaveCliError(MmwaveError):
    """The demo refused a CLI command (``Error <n>`` or ``not recognized``): ``command`` and ``reply``."""

    def __init__(self, command: str, reply: str, where: str = "") -> None:
        self.command = command
        self.reply = reply
        prefix = f"{where}: " if where else ""
        super().__init__(f"{prefix}AWR1642 CLI rejected {command!r}: {reply.strip()!r}")


class MmwaveIoError(MmwaveError):
    """The data or CLI port failed (unplugged, closed under us)."""


class MmwaveTimeoutError(MmwaveError):
    """No prompt (or no data) arrived within the timeout."""


def open_serial(device: str, baudrate: int, timeout_s: float = 0.05) -> SerialPort:
    """Open ``device`` with pyserial at ``baudrate`` 8N1 (the CLI at 115200, the data port at 921600)."""
    import serial

    port: SerialPort = serial.Serial(device, baudrate=baudrate, timeout=timeout_s)
    return port


def read_cfg(source: str | Path) -> list[tuple[int, str]]:
    """The command lines of a demo ``.cfg`` (a path, or the text itself when it holds a newline):
    ``(line_number, command)`` with ``%`` comments, blank lines and surrounding white space dropped."""
    text = source if isinstance(source, str) and "\n" in source else Path(source).read_text()
    out = []
    for k, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if line and not line.startswith("%"):
            out.append((k, line))
    return out


def reply_ok(command: str, reply: str, where: str = "") -> str:
    """Check one reply (echo, result lines, prompt removed or not) and return it; raise
    :class:`MmwaveCliError` on ``Error``/``not recognized``, or when no ``Done``/``Ignored``/``Skipped``."""
    body = reply.replace(PROMPT.decode(), "")
    if "not recognized" in body or any(ln.strip().startswith("Error") for ln in body.splitlines()):
        raise MmwaveCliError(command, body, where)
    if not any(tok in body for tok in ("Done", "Ignored", "Skipped")):
        raise MmwaveCliError(command, body or "(empty reply)", where)
    return body


class Awr1642Cli:
    """The CLI port: send commands, wait for the prompt, check the result."""

    def __init__(
        self, port: SerialPort, timeout_s: float = 2.0, clock: Callable[[], float] = time.monotonic
    ) -> None:
        self.port = port
        self.timeout_s = timeout_s
        self._clock = clock
        self._pending = b""

    def _read_until_prompt(self, what: str) -> str:
        deadline = self._clock() + self.timeout_s
        buf = self._pending
        while PROMPT not in buf:
            if self._clock() > deadline:
                self._pending = b""
                raise MmwaveTimeoutError(
                    f"AWR1642 CLI: no prompt {PROMPT.decode()!r} within {self.timeout_s} s after {what!r}; "
                    f"got {buf[-200:]!r}"
                )
            buf += self.port.read(256)
        i = buf.index(PROMPT) + len(PROMPT)
        self._pending = buf[i:]
        return buf[:i].decode("ascii", errors="replace")

    def command(self, line: str, where: str = "") -> str:
        """Send ``line`` + ``\\n``; return the reply text up to and including the prompt, checked."""
        self.port.write(line.encode("ascii") + b"\n")
        return reply_ok(line, self._read_until_prompt(line), where)

    def sync(self) -> None:
        """Send an empty line, wait for a prompt, then discard input until a read returns nothing (the
        port's timeout passes quietly): swallows the boot banner and any stale prompts."""
        self.port.write(b"\n")
        self._read_until_prompt("(empty line)")
        deadline = self._clock() + self.timeout_s
        while self.port.read(256) and self._clock() < deadline:
            pass
        self._pending = b""

    def configure(self, lines: Iterable[tuple[int, str]] | Iterable[str], where: str = "cfg") -> list[str]:
        """Send a configuration: ``sensorStop`` first, every other line in order, the file's own
        ``sensorStart`` (or a plain one) last; each reply checked. Returns the replies."""
        numbered: list[tuple[int, str]] = []
        for k, x in enumerate(lines, start=1):
            numbered.append((k, x) if isinstance(x, str) else (int(x[0]), str(x[1])))
        start = "sensorStart"
        body: list[tuple[int, str]] = []
        for k, cmd in numbered:
            head = cmd.split()[0]
            if head == "sensorStart":
                start = cmd
            elif head != "sensorStop":
                body.append((k, cmd))
        replies = [self.command("sensorStop", f"{where}: sensorStop")]
        replies += [self.command(cmd, f"{where}: line {k}") for k, cmd in body]
        replies.append(self.command(start, f"{where}: {start}"))
        return replies


class Awr1642Data:
    """The data port: bytes in, decoded frames and point clouds out."""

    def __init__(self, port: SerialPort, parser: FrameParser | None = None, chunk: int = 4096) -> None:
        self.port = port
        self.parser = parser if parser is not None else FrameParser()
        self.chunk = chunk

    def poll(self) -> list[Frame]:
        """One ``read`` of the port fed to the parser: the frames it completed (possibly none).

        A failing port (``OSError``, which ``serial.SerialException`` is: the USB device went away)
        raises :class:`MmwaveIoError`, so a loop counts it like any other device error."""
        try:
            data = self.port.read(self.chunk)
        except OSError as e:
            raise MmwaveIoError(f"AWR1642 data port: read failed: {e}") from e
        return self.parser.feed(data)

    def clouds(
        self,
        clock: Callable[[], float] = time.monotonic,
        timeout_s: float | None = None,
        frame_id: str = "radar",
    ) -> Iterator[RadarPointCloud]:
        """Yield each frame as a :class:`RadarPointCloud` stamped with ``clock()`` when its last byte was
        read (assumption: host receive time; the sensor's timeCpuCycles is not a wall clock). Stops by
        raising :class:`MmwaveTimeoutError` after ``timeout_s`` without a frame (``None``: never)."""
        last = clock()
        while True:
            frames = self.poll()
            now = clock()
            if frames:
                last = now
            elif timeout_s is not None and now - last > timeout_s:
                raise MmwaveTimeoutError(f"AWR1642 data port: no frame for {timeout_s} s")
            for f in frames:
                yield f.to_point_cloud(now, frame_id)
