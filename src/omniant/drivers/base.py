"""The Omni-ANT motor base: three EMG30s on two MD25 boards, driven from wheel speeds in rad/s.

Wiring (**assumption**, the thesis does not print it): board A drives wheel 1 on its motor 1 and wheel 2
on its motor 2; board B drives wheel 3 on its motor 1; board B's motor 2 channel is unconnected (its
encoder never moves and its speed is always "stop", PROTOCOLS.md §3.6). ``WIRING`` holds this map.

Speed register (shared with the simulator, ``sim.motor.command_voltage``): the boards run in mode 1
(signed, 0 = stop, ±127 = full scale, PROTOCOLS.md §3.4) and a wheel speed ``omega`` (rad/s) becomes

    V = omega / gain (eq. 9),   code = rint(clip(V, -Vs, Vs) * 127 / Vs)        (ties to even)

exactly the code ``command_voltage`` quantises to, so the simulator applies ``code * Vs / 127`` (then
its dead zone) for the same register the driver sends. ``code_to_omega`` is the inverse used by the
emulator: ``command_voltage(code_to_omega(c)) `` lands on code ``c`` again.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from omniant.core.errors import ConfigError
from omniant.core.types import FloatArray, IntArray
from omniant.drivers.md25 import Md25, Md25ValueError
from omniant.robot.params import MotorParams

__all__ = ["WIRING", "MotorBase", "code_to_omega", "speed_codes", "wrap_delta32"]

#: wheel i (0-based) -> (board index 0 = A / 1 = B, MD25 motor channel 1 or 2): an assumption
WIRING: tuple[tuple[int, int], ...] = ((0, 1), (0, 2), (1, 1))


def _check_bits(params: MotorParams) -> None:
    if params.speed_command_bits != 8:
        raise ConfigError(
            "motor.speed_command_bits",
            f"the MD25 speed register has 8 bits, got {params.speed_command_bits}",
        )


def speed_codes(omega: FloatArray | Sequence[float], params: MotorParams) -> IntArray:
    """Signed mode-1 register codes (any shape, int64 in -127..127) for wheel speeds ``omega`` (rad/s).

    ``code = rint(clip(omega / gain, -Vs, Vs) * 127 / Vs)``, the same operations as
    ``sim.motor.command_voltage`` before its dead zone. Non-finite speeds raise ``Md25ValueError``.
    """
    _check_bits(params)
    w = np.asarray(omega, dtype=np.float64)
    if not np.all(np.isfinite(w)):
        raise Md25ValueError(f"MotorBase: wheel speeds must be finite, got {w.tolist()!r}")
    vmax = params.supply_voltage_v
    full = float(2 ** (params.speed_command_bits - 1) - 1)
    code = np.rint(np.clip(w / params.gain_rad_s_per_v, -vmax, vmax) * (full / vmax))
    out: IntArray = code.astype(np.int64)
    return out


def code_to_omega(code: IntArray | Sequence[int] | int, params: MotorParams) -> FloatArray:
    """Wheel speed (rad/s) whose quantised register is ``code``: ``code * Vs / 127 * gain``.

    Codes beyond ±127 (mode 1's -128) give speeds the simulator saturates at ``±Vs``.
    """
    _check_bits(params)
    c = np.asarray(code, dtype=np.float64)
    full = float(2 ** (params.speed_command_bits - 1) - 1)
    out: FloatArray = c * (params.supply_voltage_v / full) * params.gain_rad_s_per_v
    return out


def wrap_delta32(new: int, old: int) -> int:
    """Signed difference ``new - old`` of two int32 counter readings across a 32-bit wrap."""
    return ((int(new) - int(old) + 2**31) % 2**32) - 2**31


class MotorBase:
    """Two MD25 boards as one three-wheel base (wiring: module docstring, ``WIRING``).

    ``configure`` (done by the constructor unless ``configure=False``) puts both boards in mode 1,
    (re-)enables the 2 s timeout, and resets the encoders; ``read_counts`` then returns cumulative signed
    counts since that reset, unwrapped across the int32 counter wrap as long as it is called at least
    once per 2^31 counts of motion (years at EMG30 speeds).
    """

    def __init__(
        self,
        board_a: Md25,
        board_b: Md25,
        motor: MotorParams | None = None,
        *,
        configure: bool = True,
    ) -> None:
        self.boards = (board_a, board_b)
        self.motor = motor if motor is not None else MotorParams()
        _check_bits(self.motor)
        self._last_raw: list[int] | None = None
        self._counts = np.zeros(3, dtype=np.int64)
        if configure:
            self.configure()

    def configure(self) -> None:
        """Mode 1 and timeout ON on both boards, speeds zero, encoders reset, counts restarted at 0."""
        for b in self.boards:
            b.set_mode(1)
            b.enable_timeout()
        self.stop()
        for b in self.boards:
            b.reset_encoders()
        self._last_raw = None
        self._counts = np.zeros(3, dtype=np.int64)

    def set_wheel_speeds(self, omega: FloatArray | Sequence[float]) -> IntArray:
        """Command wheel speeds ``omega`` (3,) rad/s; returns the register codes (3,) sent.

        Board A gets (code 1, code 2), board B (code 3, 0): see ``speed_codes`` for the quantisation.
        """
        w = np.asarray(omega, dtype=np.float64)
        if w.shape != (3,):
            raise Md25ValueError(f"MotorBase.set_wheel_speeds: need shape (3,), got {w.shape}")
        codes = speed_codes(w, self.motor)
        regs = [[0, 0], [0, 0]]
        for i, (board, ch) in enumerate(WIRING):
            regs[board][ch - 1] = int(codes[i])
        for b, (s1, s2) in zip(self.boards, regs, strict=True):
            if b.mode != 1:
                b.set_mode(1)
            b.set_speeds(s1, s2)
        return codes

    def stop(self) -> None:
        """Zero speed on all four channels of both boards."""
        for b in self.boards:
            if b.mode != 1:
                b.set_mode(1)
            b.set_speeds(0, 0)

    def read_counts(self) -> IntArray:
        """Cumulative signed encoder counts (3,) int64 of wheels 1, 2, 3 (360 per wheel turn)."""
        raw_boards = [b.read_encoders() for b in self.boards]
        raw = [raw_boards[board][ch - 1] for board, ch in WIRING]
        if self._last_raw is None:
            self._counts = np.asarray(raw, dtype=np.int64)
        else:
            delta = [wrap_delta32(n, o) for n, o in zip(raw, self._last_raw, strict=True)]
            self._counts = self._counts + np.asarray(delta, dtype=np.int64)
        self._last_raw = raw
        return self._counts.copy()

    def sync(self) -> None:
        """A GET round trip on every board (VERSION): when it returns, each board has handled every
        byte sent before it. SET commands have no reply, so this is how a caller (or a test against
        the emulator) knows a speed change has arrived on both boards."""
        for board in self.boards:
            board.read_version()

    def read_voltage(self) -> float:
        """Battery voltage (V) as board A reads it."""
        return self.boards[0].read_voltage()
