"""The MD25's command path: a wheel-speed command to the armature voltage the drive applies, in
Python floats (thesis eq. 9, ``V = omega / gain``; saturation at the supply; the nearest code of the
``speed_command_bits`` signed register, ties to even; the dead zone).

One scalar form for the two models of the motors that read ``MotorParams``: the simulator's
(``sim.motor``, whose array form ``command_voltage`` equals it bit for bit) and the wheel judge's
nominal motor model (``control.wheel_judge``), so that the two cannot drift apart."""

from __future__ import annotations

from typing import TypeAlias

from omniant.robot.params import MotorParams

__all__ = ["Quantiser", "drive_voltage", "quantise", "quantiser"]

Quantiser: TypeAlias = tuple[float, float, float, float, float]
"""``(gain, vmax, to_code, to_volt, dead_zone)``: what :func:`quantise` needs of ``MotorParams``."""


def quantiser(params: MotorParams) -> Quantiser:
    """The constants of :func:`quantise` for ``params`` (made once per motor set, not per command)."""
    vmax = params.supply_voltage_v
    full = float(2 ** (params.speed_command_bits - 1) - 1)
    return params.gain_rad_s_per_v, vmax, full / vmax, vmax / full, params.dead_zone_v


def quantise(w: float, q: Quantiser) -> float:
    """The voltage for the command ``w`` (rad/s): the module docstring's path, the same IEEE
    operations in the same order as ``sim.motor.command_voltage`` (``round`` is ties-to-even like
    ``np.rint``); NaN passes through as in the array version."""
    gain, vmax, to_code, to_volt, dead = q
    v = float(w) / gain
    if v != v:
        return v
    v = -vmax if v < -vmax else (vmax if v > vmax else v)
    vq = float(round(v * to_code)) * to_volt
    return 0.0 if -dead < vq < dead else vq


def drive_voltage(omega_cmd: float, params: MotorParams) -> float:
    """:func:`quantise` of one command with ``params``' constants."""
    return quantise(omega_cmd, quantiser(params))
