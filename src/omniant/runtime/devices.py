"""Opening the robot's devices for the runtime, and building its controller.

The same functions open the real devices and the emulators' pseudo-terminals: the runtime never
knows which it talks to. Ports (see docs/drivers.md): the URG on a CDC-ACM node, the AWR1642's CLI
(115200) and data (921600) UARTs, the MD25s on two UARTs (38400 8N2) or one I2C bus (addresses
0x58 and 0x59, an assumption matching the wiring notes).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from omniant.core.errors import ConfigError
from omniant.core.sensors import SensorSet
from omniant.drivers.awr1642 import CLI_BAUD, DATA_BAUD, Awr1642Cli, Awr1642Data
from omniant.drivers.awr1642 import open_serial as open_radar_serial
from omniant.drivers.base import MotorBase
from omniant.drivers.md25 import Md25
from omniant.drivers.urg import Urg
from omniant.drivers.urg import open_serial as open_urg_serial
from omniant.robot.params import MotorParams
from omniant.runtime.robot import RadarSource, UrgStream

__all__ = [
    "I2C_ADDRESSES",
    "MINIMAL_CFG",
    "Devices",
    "open_devices",
    "open_lidar",
    "open_motors",
    "open_radar",
    "parse_md25",
]

I2C_ADDRESSES = (0x58, 0x59)
MD25_BAUD = 38400

MINIMAL_CFG = """\
% minimal OOB-demo configuration for the emulator (the emulator only checks command names)
sensorStop
flushCfg
dfeDataOutputMode 1
channelCfg 15 3 0
adcCfg 2 1
frameCfg 0 1 16 0 100 1 0
guiMonitor -1 1 0 0 0 0 1
sensorStart
"""


def parse_md25(spec: str, where: str = "--md25") -> tuple[str, str] | int:
    """``PORT_A,PORT_B`` (two UARTs) or ``i2c:BUS`` (one bus number)."""
    if spec.startswith("i2c:"):
        try:
            return int(spec[4:])
        except ValueError:
            raise ConfigError(where, f"expected i2c:BUS with an integer bus, got {spec!r}") from None
    parts = [p.strip() for p in spec.split(",")]
    if len(parts) != 2 or not all(parts):
        raise ConfigError(where, f"expected PORT_A,PORT_B or i2c:BUS, got {spec!r}")
    return parts[0], parts[1]


@dataclass
class Devices:
    """The opened devices; ``close()`` stops the LIDAR stream and closes every port (idempotent)."""

    motors: MotorBase
    lidar: UrgStream | None = None
    radar: RadarSource | None = None
    closers: list[Callable[[], None]] = field(default_factory=list)

    def close(self) -> None:
        while self.closers:
            with contextlib.suppress(Exception):
                self.closers.pop()()


def _open_motors(
    spec: tuple[str, str] | int, motor: MotorParams, closers: list[Callable[[], None]]
) -> MotorBase:
    if isinstance(spec, int):
        a, b = (Md25.i2c(spec, addr) for addr in I2C_ADDRESSES)
    else:
        import serial

        ports = []
        for name in spec:
            try:
                port = serial.Serial(name, MD25_BAUD, stopbits=2, timeout=0.1)
            except (OSError, ValueError) as e:
                raise ConfigError("--md25", f"cannot open {name!r}: {e}") from None
            closers.append(port.close)
            ports.append(port)
        a, b = Md25.serial(ports[0]), Md25.serial(ports[1])
    return MotorBase(a, b, motor)


def open_motors(
    md25: tuple[str, str] | int, motor: MotorParams
) -> tuple[MotorBase, list[Callable[[], None]]]:
    """The MD25 base on two UARTs or an I2C bus, and its closers, run last to first (the last
    appended stops the motors before the ports close)."""
    closers: list[Callable[[], None]] = []
    try:
        motors = _open_motors(md25, motor, closers)
    except BaseException:
        _close_all(closers)
        raise
    closers.append(motors.stop)
    return motors, closers


def open_lidar(port: str) -> tuple[UrgStream, list[Callable[[], None]]]:
    """The URG-04LX on ``port``, streaming (MD) into a :class:`UrgStream`, and its closers."""
    closers: list[Callable[[], None]] = []
    try:
        urg = Urg(lambda: open_urg_serial(port))
        urg.open()
        closers.append(urg.close)
        closers.append(lambda: _quiet(urg.stop))  # QT, after the stream thread has ended
        stream = UrgStream(urg).start()
        closers.append(stream.stop)
    except BaseException:
        _close_all(closers)
        raise
    return stream, closers


def open_radar(
    radar_cli: str, radar_data: str, radar_cfg: Sequence[tuple[int, str]], cfg_name: str = "cfg"
) -> tuple[RadarSource, list[Callable[[], None]]]:
    """The AWR1642 configured with ``radar_cfg`` over its CLI port, read from its data port."""
    closers: list[Callable[[], None]] = []
    try:
        cli_port = open_radar_serial(radar_cli, CLI_BAUD, 0.05)
        closers.append(getattr(cli_port, "close", lambda: None))
        data_port = open_radar_serial(radar_data, DATA_BAUD, 0.0)  # non-blocking reads
        closers.append(getattr(data_port, "close", lambda: None))
        cli = Awr1642Cli(cli_port)
        cli.sync()
        cli.configure(radar_cfg, where=cfg_name)
        closers.append(lambda: _quiet(lambda: cli.command("sensorStop")))
    except BaseException:
        _close_all(closers)
        raise
    return RadarSource(Awr1642Data(data_port, chunk=65536)), closers


def open_devices(
    *,
    sensors: SensorSet | str,
    md25: tuple[str, str] | int,
    motor: MotorParams,
    lidar_port: str | None = None,
    radar_cli: str | None = None,
    radar_data: str | None = None,
    radar_cfg: Sequence[tuple[int, str]] | None = None,
    cfg_name: str = "cfg",
) -> Devices:
    """Open the motors and the sensors ``sensors`` uses; configure the RADAR, start the LIDAR stream."""
    closers: list[Callable[[], None]] = []
    try:
        motors, more = open_motors(md25, motor)
        closers += more
        dev = Devices(motors, closers=closers)
        sensor_set = SensorSet.parse(sensors, "--sensors")
        if sensor_set.uses_lidar:
            if not lidar_port:
                raise ConfigError("--lidar", f"sensor set {sensors!r} needs the LIDAR port")
            dev.lidar, more = open_lidar(lidar_port)
            closers += more
        if sensor_set.uses_radar:
            if not (radar_cli and radar_data and radar_cfg is not None):
                raise ConfigError(
                    "--radar-cli", f"sensor set {sensors!r} needs --radar-cli, --radar-data, --radar-cfg"
                )
            dev.radar, more = open_radar(radar_cli, radar_data, radar_cfg, cfg_name)
            closers += more
        return dev
    except BaseException:
        _close_all(closers)
        raise


def _close_all(closers: list[Callable[[], None]]) -> None:
    while closers:
        with contextlib.suppress(Exception):
            closers.pop()()


def _quiet(fn: Callable[[], object]) -> None:
    with contextlib.suppress(Exception):
        fn()
