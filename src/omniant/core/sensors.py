"""Which sensors guard the robot, and where a sensor looks: the two sensor concepts every layer shares.

``SensorSet`` is the one owner of "which sensors does this set use": the LIDAR alone, the RADAR
alone, or the LIDAR's clusters with velocities from the RADAR (``fusion``). It is a ``StrEnum``, so
``SensorSet.FUSION == "fusion"`` and it prints, saves and parses as the plain name; an unknown name
raises :class:`omniant.core.errors.ConfigError` in :meth:`SensorSet.parse` and nowhere else.

``SensorFov`` is an active sensor's field of view in the robot frame (mount and opening), what the
avoidance needs to know about a sensor and what the robot's configuration says of it
(``omniant.robot.sensors``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from omniant.core.errors import ConfigError
from omniant.core.types import BoolArray, FloatArray

__all__ = ["SENSOR_SETS", "SensorFov", "SensorSet", "in_view"]


class SensorSet(StrEnum):
    """The sensor sets of the thesis' trial matrix."""

    LIDAR = "lidar"
    RADAR = "radar"
    FUSION = "fusion"

    @property
    def uses_lidar(self) -> bool:
        """The set's clusters come from LIDAR scans (``lidar`` and ``fusion``)."""
        return self is not SensorSet.RADAR

    @property
    def uses_radar(self) -> bool:
        """The set reads RADAR frames (``radar`` and ``fusion``)."""
        return self is not SensorSet.LIDAR

    @classmethod
    def parse(cls, value: object, where: str = "sensors") -> SensorSet:
        """The set named ``value`` (a ``SensorSet`` or its name); ``ConfigError`` naming ``where``
        and the known names otherwise."""
        if isinstance(value, SensorSet):
            return value
        try:
            return cls(str(value))
        except ValueError:
            known = ", ".join(s.value for s in cls)
            raise ConfigError(where, f"unknown sensor set {value!r}; known: {known}") from None


SENSOR_SETS: tuple[str, ...] = tuple(s.value for s in SensorSet)
"""The names of every sensor set, in the trial matrix's order (for argument choices)."""


@dataclass(frozen=True, slots=True)
class SensorFov:
    """An active sensor's field of view in the robot frame.

    Origin ``(x, y)`` (m), boresight ``yaw`` (rad), half opening ``half_angle_rad`` (URG-04LX: 120°,
    half of its 682 steps of 360°/1024; AWR1642BOOST: 60°) and range ``range_m`` (how far the
    sensor reports).
    """

    x: float
    y: float
    yaw: float
    half_angle_rad: float
    range_m: float


def in_view(position: FloatArray, pose: FloatArray, view: SensorFov) -> BoolArray:
    """Which odometry-frame points ``position`` ``(K, 2)`` lie in ``view`` (a robot-frame field of
    view) from pose ``[x, y, theta]``: within ``view.range_m`` of the sensor and at most
    ``view.half_angle_rad`` off its boresight."""
    th = float(pose[2])
    c, s = math.cos(th), math.sin(th)
    dx, dy = position[:, 0] - float(pose[0]), position[:, 1] - float(pose[1])
    fx, fy = c * dx + s * dy - view.x, -s * dx + c * dy - view.y
    off = np.arctan2(fy, fx) - view.yaw
    off = np.abs((off + math.pi) % (2.0 * math.pi) - math.pi)
    inside: BoolArray = (np.hypot(fx, fy) <= view.range_m) & (off <= view.half_angle_rad)
    return inside
