"""The three-wheel motor base (``drivers.base``) at its edges: the exact command sequence of configure,
mode restoring before speeds, custom motor parameters, the register-width check, which board reads
the battery. Each test pins an exact outcome, so that a one-token change to the base fails here."""

from __future__ import annotations

import numpy as np
import pytest

from omniant.core.errors import ConfigError
from omniant.drivers.base import MotorBase, code_to_omega, speed_codes
from omniant.drivers.md25 import Md25
from omniant.robot.params import MotorParams


class Bus:
    """smbus2-like register file per address; every write recorded as (address, register, value)."""

    def __init__(self, volts: dict[int, int]) -> None:
        self.regs = {a: [0] * 17 for a in volts}
        for a, v in volts.items():
            self.regs[a][10] = v
        self.writes: list[tuple[int, int, int]] = []

    def write_byte_data(self, addr: int, reg: int, value: int, /) -> None:
        self.writes.append((addr, reg, value))
        self.regs[addr][reg] = value

    def read_byte_data(self, addr: int, reg: int, /) -> int:
        return self.regs[addr][reg]

    def read_i2c_block_data(self, addr: int, reg: int, length: int, /) -> list[int]:
        return self.regs[addr][reg : reg + length]


def rig(**kw: object) -> tuple[Bus, MotorBase]:
    bus = Bus({0x58: 121, 0x59: 118})
    return bus, MotorBase(Md25.i2c(bus, 0x58), Md25.i2c(bus, 0x59), **kw)  # type: ignore[arg-type]


def test_configure_sends_exactly_this() -> None:
    bus, _ = rig()
    # mode 1 and timeout on, per board; speeds 0 on all four channels; encoders reset
    assert bus.writes == [(0x58, 15, 1), (0x58, 16, 0x33), (0x59, 15, 1), (0x59, 16, 0x33),
                          (0x58, 0, 0), (0x58, 1, 0), (0x59, 0, 0), (0x59, 1, 0),
                          (0x58, 16, 0x20), (0x59, 16, 0x20)]  # fmt: skip


def test_speeds_restore_mode_1_only_when_needed() -> None:
    bus, base = rig()
    a, b = base.boards
    a.set_mode(0)  # someone changed board A's mode
    bus.writes.clear()
    codes = base.set_wheel_speeds(np.array([-3.0, 2.0, -1.0]))
    sa = [c & 0xFF for c in codes.tolist()]
    assert bus.writes == [(0x58, 15, 1), (0x58, 0, sa[0]), (0x58, 1, sa[1]), (0x59, 0, sa[2]), (0x59, 1, 0)]
    assert (a.mode, b.mode) == (1, 1)
    b.set_mode(3)
    bus.writes.clear()
    base.stop()
    assert bus.writes == [(0x58, 0, 0), (0x58, 1, 0), (0x59, 15, 1), (0x59, 0, 0), (0x59, 1, 0)]


def test_custom_motor_parameters_are_used() -> None:
    slow = MotorParams(gain_rad_s_per_v=1.0)  # 1 rad/s per volt: 12 rad/s is full scale
    _, base = rig(motor=slow)
    assert base.motor is slow
    assert base.set_wheel_speeds(np.array([6.0, -12.0, 1.2])).tolist() == [64, -127, 13]  # rint(w * 127 / 12)
    _, default = rig()
    assert default.set_wheel_speeds(np.array([6.0, -12.0, 1.2])).tolist() == [33, -66, 7]  # gain 1.9158


def test_register_width_must_be_8_bits() -> None:
    seven = MotorParams(speed_command_bits=7)
    calls = (lambda: speed_codes([0.0], seven), lambda: code_to_omega(0, seven), lambda: rig(motor=seven))
    for call in calls:
        with pytest.raises(ConfigError) as e:
            call()
        assert str(e.value) == "motor.speed_command_bits: the MD25 speed register has 8 bits, got 7"


def test_counts_without_configure_start_from_the_first_reading() -> None:
    bus = Bus({0x58: 121, 0x59: 118})
    bus.regs[0x58][2:10] = list((5).to_bytes(4, "big") + (7).to_bytes(4, "big"))
    base = MotorBase(Md25.i2c(bus, 0x58), Md25.i2c(bus, 0x59), configure=False)
    assert bus.writes == []  # nothing sent
    assert base.read_counts().tolist() == [5, 7, 0]
    bus.regs[0x58][2:10] = list((9).to_bytes(4, "big") + (7).to_bytes(4, "big"))
    assert base.read_counts().tolist() == [9, 7, 0]


def test_battery_is_read_on_board_a() -> None:
    _, base = rig()
    assert base.read_voltage() == pytest.approx(12.1)  # board A: 121; board B would say 11.8
