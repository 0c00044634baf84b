"""The robot's nominal parameters: the steerability test and the EMG30 model's consistency checks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from omniant.core.errors import ConfigError
from omniant.robot.kinematics import wheel_matrix_for
from omniant.robot.params import SINGULAR_DRIVES, MotorParams, RobotParams, drive_determinant


def test_drive_determinant_is_det_w_over_l() -> None:
    # nominal 0/240/120 deg: three sin(-120 deg) = -3 sqrt(3) / 2
    assert drive_determinant((0.0, 240.0, 120.0)) == pytest.approx(-1.5 * math.sqrt(3.0), abs=1e-15)
    rng = np.random.default_rng(3)
    for angles in rng.uniform(-360.0, 360.0, (50, 3)):
        big_l = float(rng.uniform(0.05, 0.3))
        det = float(np.linalg.det(wheel_matrix_for(angles, big_l))) / big_l  # the slow twin
        assert drive_determinant(tuple(angles)) == pytest.approx(det, abs=1e-12)
    assert drive_determinant((0.0, 0.0, 120.0)) == pytest.approx(0.0, abs=1e-15)
    assert drive_determinant((30.0, -330.0, 100.0)) == pytest.approx(0.0, abs=1e-15)  # 30 = -330 deg


def test_a_base_that_cannot_be_steered_is_refused_naming_the_field() -> None:
    for angles in ((0.0, 0.0, 120.0), (30.0, -330.0, 100.0), (45.0, 45.0, 45.0)):
        with pytest.raises(
            ConfigError,
            match=r"^RobotParams\.wheel_drive_angles_deg: \(.*\) give a singular wheel matrix "
            r"\(two wheels drive along the same line\)$",
        ):
            RobotParams(wheel_drive_angles_deg=angles)
    # just steerable: |det W / L| a little over the bound is accepted (1 deg apart: sin(1 deg) = 0.017)
    assert abs(
        drive_determinant(RobotParams(wheel_drive_angles_deg=(0.0, 1.0, 90.0)).wheel_drive_angles_deg)
    ) > (SINGULAR_DRIVES)


def test_the_emg30_model_gives_eq_9s_gain_and_is_stable() -> None:
    m = MotorParams()
    a = np.array([[m.a11, m.a12], [m.a21, m.a22]])
    b = np.array([m.b1, 0.0])
    dc_gain = -np.array([0.0, 1.0]) @ np.linalg.solve(a, b)  # -C A^-1 B
    assert dc_gain == pytest.approx(m.gain_rad_s_per_v, rel=1e-4)  # eq. 9: 1.9158 rad/s per volt
    assert np.all(np.linalg.eigvals(a).real < 0.0)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (
            {"dead_zone_v": 12.0},
            r"^MotorParams\.dead_zone_v: 12\.0 must be below supply_voltage_v \(12\.0\)$",
        ),
        ({"dead_zone_v": 13.0}, r"^MotorParams\.dead_zone_v: 13\.0 must be below supply_voltage_v"),
        ({"a11": 1.0}, r"^MotorParams\.a11: A = .* must be stable .*got trace 0\.8358, det 13439$"),
        ({"a22": 2088.5}, r"^MotorParams\.a11: .* must be stable \(trace < 0 and det > 0\), got trace 0,"),
        ({"a12": 149.7059}, r"^MotorParams\.a11: .* must be stable .*got trace -2088\.66, det -13096\.3$"),
    ],
)
def test_an_inconsistent_motor_model_is_refused(kwargs: dict[str, float], message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        MotorParams(**kwargs)


def test_a_motor_model_at_the_edges_is_accepted() -> None:
    assert MotorParams(dead_zone_v=11.99).dead_zone_v == 11.99  # below the supply: some voltage moves
    assert MotorParams(a11=-0.1642 + 1e-3).a11 < 0  # trace still negative
    # a stable A with a small determinant (0.5): eigenvalues -1 and -0.5
    assert MotorParams(a11=-1.0, a12=0.0, a22=-0.5).a22 == -0.5


def test_a_marginally_stable_motor_model_is_refused() -> None:
    # trace exactly 0 (an undamped oscillator) and det exactly 0 (an integrator) are not stable
    with pytest.raises(ConfigError, match=r"got trace 0, det 1"):
        MotorParams(a11=0.1642, a22=-0.1642)
    with pytest.raises(ConfigError, match=r"got trace -1, det -?0$"):
        MotorParams(a11=-1.0, a12=0.0, a22=0.0)
