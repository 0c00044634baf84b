"""The Omni-ANT robot's nominal parameters: the model the controller and the odometry know.

Sources:
- Wheel radius 0.029 m: the platform's 58 mm omni wheels (thesis, section on the Omni-ANT).
- Encoder resolution 360 counts per wheel revolution: EMG30 datasheet (Devantech), 360 counts per
  output-shaft turn as read by the MD25.
- Drive directions 0°, 240°, 120° of wheels 1, 2, 3 in the robot frame: chosen to match the signs
  of the thesis' eq. 5 (see docs/architecture.md, "Kinematics").
- ``center_to_wheel_m`` (L) and ``body_radius_m``: **assumptions**. The thesis gives no figure we
  can cite; 0.10 m and 0.15 m fit a base carrying the URG-04LX, the AWR1642BOOST and a Raspberry Pi
  on 58 mm wheels. Override them in a course or config file (``robot:`` section).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from omniant.core.config import check_fields, check_order, field_error

SINGULAR_DRIVES = 1e-9
"""``|drive_determinant|`` below this: two wheels drive along one line and the base cannot be
steered (the bound ``robot.kinematics`` applies to its wheel matrix, divided by ``L``)."""


def drive_determinant(angles_deg: Sequence[float]) -> float:
    """``det W / L`` of the wheel matrix ``W`` (rows ``[cos a_i, sin a_i, L]``) for drive directions
    ``a_i`` (degrees): ``sin(a2 - a1) + sin(a3 - a2) + sin(a1 - a3)``; 2.598 for 0/240/120 deg."""
    a1, a2, a3 = (math.radians(a) for a in angles_deg)
    return math.sin(a2 - a1) + math.sin(a3 - a2) + math.sin(a1 - a3)


@dataclass(frozen=True, slots=True)
class RobotParams:
    """Nominal geometry of the three-wheeled omnidirectional base."""

    wheel_radius_m: float = field(
        default=0.029, metadata={"min": 1e-3, "max": 1.0, "doc": "omni wheel radius (58 mm wheels)"}
    )
    center_to_wheel_m: float = field(
        default=0.10,
        metadata={"min": 1e-3, "max": 2.0, "doc": "distance L from the centre to each wheel (assumed)"},
    )
    body_radius_m: float = field(
        default=0.15,
        metadata={"min": 1e-3, "max": 2.0, "doc": "radius of the disk enclosing the body (assumed)"},
    )
    wheel_drive_angles_deg: tuple[float, float, float] = field(
        default=(0.0, 240.0, 120.0),
        metadata={"min": -360.0, "max": 360.0, "doc": "drive direction of wheels 1, 2, 3"},
    )
    encoder_counts_per_rev: int = field(
        default=360, metadata={"min": 1, "doc": "encoder counts per wheel revolution (EMG30)"}
    )

    def __post_init__(self) -> None:
        check_fields(self)
        if abs(drive_determinant(self.wheel_drive_angles_deg)) < SINGULAR_DRIVES:
            raise field_error(
                self,
                "wheel_drive_angles_deg",
                f"{self.wheel_drive_angles_deg!r} give a singular wheel matrix (two wheels drive along "
                "the same line)",
            )


@dataclass(frozen=True, slots=True)
class MotorParams:
    """EMG30 state-space model (thesis eq. 8) and the MD25's input non-linearities.

    Robot configuration shared by the simulator's motor model (``omniant.sim.motor``) and the MD25
    driver (``omniant.drivers.base``: wheel speed to speed register), so both read one source.

    State ``x = [i, omega]`` (armature current in A, shaft speed in rad/s), input armature voltage
    (V), output ``omega``. ``A``, ``B`` are the thesis' identified eq. 8 matrices; ``C = [0 1]``,
    ``D = 0``. The DC gain ``-C A^-1 B`` is eq. 9's 1.9158 rad/s per volt.
    """

    a11: float = -2088.5
    a12: float = -149.7059
    a21: float = 89.7707
    a22: float = -0.1642
    b1: float = 294.1176
    supply_voltage_v: float = field(
        default=12.0, metadata={"min": 0.1, "doc": "MD25 supply; the drive saturates at +-this (V)"}
    )
    speed_command_bits: int = field(
        default=8,
        metadata={"min": 1, "max": 16, "doc": "MD25 speed register width; voltage is quantised to it"},
    )
    dead_zone_v: float = field(
        default=0.5,
        metadata={
            "min": 0.0,
            "doc": "static-friction dead zone: |V| below this gives no torque (assumed, EMG30 gearbox)",
        },
    )
    gain_rad_s_per_v: float = field(
        default=1.9158,
        metadata={"min": 1e-6, "doc": "eq. 9: wheel speed command (rad/s) -> voltage = omega / gain"},
    )

    def __post_init__(self) -> None:
        check_fields(self)
        check_order(self, "dead_zone_v", "supply_voltage_v", strict=True)  # else no voltage moves a wheel
        trace, det = self.a11 + self.a22, self.a11 * self.a22 - self.a12 * self.a21
        if not (trace < 0.0 and det > 0.0):  # both eigenvalues of A in the left half-plane
            raise field_error(
                self, "a11", f"A = [[a11, a12], [a21, a22]] must be stable (trace < 0 and det > 0), "
                f"got trace {trace:g}, det {det:g}"
            )
