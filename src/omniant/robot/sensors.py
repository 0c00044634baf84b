"""Where the Omni-ANT's sensors sit, what each sees and how often it reports: robot configuration.

The controller needs three facts of each sensor and nothing else of it: its mount in the robot
frame (to put detections in the robot frame), its field of view (the avoidance only considers
obstacles an active sensor can see) and its period (control runs at the rate of the sensor it
waits for). ``SensorLayout`` holds them for the URG-04LX and the AWR1642BOOST; the same object
configures the simulated robot and the real one (``omniant.trials.config.sensor_layout`` derives it
from the sensor sections of a trial configuration, the device settings both the models and the
drivers use).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from omniant.core.errors import ConfigError
from omniant.core.sensors import SensorFov, SensorSet
from omniant.core.types import FloatArray

__all__ = ["SensorLayout"]


def _check_fov(fov: SensorFov, name: str) -> None:
    values = (fov.x, fov.y, fov.yaw, fov.half_angle_rad, fov.range_m)
    if not all(math.isfinite(v) for v in values):
        raise ConfigError(f"SensorLayout.{name}", f"every value must be finite, got {fov!r}")
    if not 0.0 < fov.half_angle_rad <= math.pi:
        raise ConfigError(
            f"SensorLayout.{name}.half_angle_rad", f"must lie in (0, pi], got {fov.half_angle_rad!r}"
        )
    if fov.range_m <= 0.0:
        raise ConfigError(f"SensorLayout.{name}.range_m", f"must be positive, got {fov.range_m!r}")


@dataclass(frozen=True, slots=True)
class SensorLayout:
    """The LIDAR's and the RADAR's mounts and fields of view (robot frame) and their periods (s).

    Defaults are those of the thesis' robot as this project models it, equal to what
    ``omniant.trials.config.sensor_layout`` derives from the default sensor sections (tested): the
    URG-04LX at x = 0.08 m, its field of view spanning steps 44..725 of 1024 (half opening
    681 steps x pi / 1024 = 119.7°) to its 4 m guaranteed range at 10 Hz; the AWR1642BOOST at
    x = 0.10 m seeing ±60° to the 2.398 m its chirp profile can range, at 10 Hz
    (``omniant.sim.params.LidarParams`` and ``omniant.sim.radar.RadarParams`` give the sources).
    """

    lidar: SensorFov = field(default_factory=lambda: SensorFov(0.08, 0.0, 0.0, 681 * math.pi / 1024, 4.0))
    radar: SensorFov = field(
        default_factory=lambda: SensorFov(0.10, 0.0, 0.0, math.radians(60.0), 2.398339664)
    )
    lidar_period_s: float = 0.1
    radar_period_s: float = 0.1

    def __post_init__(self) -> None:
        _check_fov(self.lidar, "lidar")
        _check_fov(self.radar, "radar")
        for name in ("lidar_period_s", "radar_period_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ConfigError(f"SensorLayout.{name}", f"must be a positive number, got {value!r}")

    @property
    def lidar_mount(self) -> FloatArray:
        """``(3,)`` LIDAR pose ``[x, y, yaw]`` in the robot frame."""
        return np.array([self.lidar.x, self.lidar.y, self.lidar.yaw])

    @property
    def radar_mount(self) -> FloatArray:
        """``(3,)`` RADAR pose ``[x, y, yaw]`` in the robot frame."""
        return np.array([self.radar.x, self.radar.y, self.radar.yaw])

    def fovs(self, sensors: SensorSet | str) -> tuple[SensorFov, ...]:
        """The fields of view of the set's active sensors (LIDAR first)."""
        s = SensorSet.parse(sensors)
        return (*((self.lidar,) if s.uses_lidar else ()), *((self.radar,) if s.uses_radar else ()))

    def control_period_s(self, sensors: SensorSet | str) -> float:
        """Control runs at the rate of the sensor it waits for: the LIDAR when used, else the RADAR."""
        return self.lidar_period_s if SensorSet.parse(sensors).uses_lidar else self.radar_period_s
