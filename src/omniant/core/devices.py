"""What the controller's loop needs of each device: small protocols that drivers, emulators and the
simulator can all implement, so the runtime and the node graph depend on the shape, not on a driver.

- :class:`ScanSource`: the newest LIDAR scan (``omniant.runtime.robot.UrgStream`` over the
  URG-04LX driver; a fake in tests).
- :class:`CloudSource`: the newest RADAR frame (``omniant.runtime.robot.RadarSource`` over the
  AWR1642 driver).
- :class:`Motors`: the three-wheel base (``omniant.drivers.base.MotorBase`` over two MD25 boards; a
  simulated plant's motors in ``omniant.graph.nodes.GraphController``).

Units are the project's: wheel speeds in rad/s, encoder counts cumulative per wheel.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

from omniant.core.types import FloatArray, IntArray, LaserScan, RadarPointCloud

__all__ = ["CloudSource", "Motors", "ScanSource"]


class ScanSource(Protocol):
    """Newest LIDAR scan: ``poll()`` returns a scan that arrived since the last call, or None."""

    def poll(self) -> LaserScan | None: ...


class CloudSource(Protocol):
    """Newest RADAR frame: ``poll()`` returns a cloud that arrived since the last call, or None."""

    def poll(self) -> RadarPointCloud | None: ...


class Motors(Protocol):
    """A three-wheel base: cumulative encoder counts ``(3,)`` in, wheel speeds ``(3,)`` rad/s out.

    ``set_wheel_speeds`` returns the speed codes actually sent (the MD25's register values)."""

    def read_counts(self) -> IntArray: ...

    def set_wheel_speeds(self, omega: FloatArray | Sequence[float]) -> IntArray: ...

    def stop(self) -> None: ...
