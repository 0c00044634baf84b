"""EMG30 motor model driven through the MD25 (thesis eq. 8–9) with the drive's input non-linearities.

Continuous model (thesis eq. 8, values in ``MotorParams``), state ``x = [i, omega]``:

    x' = A x + B u,   y = C x,   A = [[-2088.5, -149.7059], [89.7707, -0.1642]],
    B = [294.1176, 0]^T,   C = [0, 1],   D = 0.

Its poles are about -2082 and -6.6 1/s (electrical and mechanical), so an explicit Euler step
would blow up above ~1 ms; the model is discretised exactly by zero-order hold instead,
``expm([[A, B], [0, 0]] dt)``, which is stable and exact for any ``dt`` while the input is held.
The DC gain ``-C A^-1 B`` is eq. 9's 1.9158 rad/s per volt.

Input path, in this order (``command_voltage``):
1. eq. 9: wheel speed command ``omega`` (rad/s) -> ``V = omega / gain_rad_s_per_v``;
2. saturation at ``±supply_voltage_v`` (12 V MD25 supply, PROTOCOLS.md §3.1);
3. quantisation to the MD25 speed register: with ``speed_command_bits = b`` the signed register of
   mode 1 (PROTOCOLS.md §3.4: -128 = full reverse, 0 = stop, 127 = full forward for b = 8) holds
   ``code = round(V / V_supply * (2^(b-1) - 1))`` (nearest, ties to even) and the drive applies
   ``V_q = code / (2^(b-1) - 1) * V_supply``. Mapping full scale 127 to the supply voltage is an
   **assumption** (eq. 9 treats the register as open-loop voltage; the real MD25 regulates speed
   with encoder feedback, PROTOCOLS.md §3.1); -128 is never produced because of step 2;
4. dead zone: ``|V_q| < dead_zone_v`` gives 0 V. Above it the voltage passes unchanged (the dead
   zone is **not** subtracted), so a held command settles at exactly ``gain * V_q``: the identified
   eq. 8 gain already contains the average friction, and subtracting would count it twice.

Shapes: three motors at once, state ``(3, 2)``, voltages and speeds ``(3,)``; substep series ``(n, 3)``.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import numpy as np
import scipy.linalg

from omniant.core.types import FloatArray
from omniant.robot.drive import quantise, quantiser
from omniant.sim.params import MotorParams

__all__ = [
    "MotorBank",
    "ZohSeries",
    "augmented_powers",
    "command_voltage",
    "command_voltage_3",
    "continuous_matrices",
    "dc_gain",
    "discretise",
    "zoh_series",
]


def continuous_matrices(params: MotorParams) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Eq. 8's ``(A (2, 2), B (2,), C (2,))``."""
    a = np.array([[params.a11, params.a12], [params.a21, params.a22]], dtype=np.float64)
    b = np.array([params.b1, 0.0], dtype=np.float64)
    c = np.array([0.0, 1.0], dtype=np.float64)
    return a, b, c


def dc_gain(params: MotorParams) -> float:
    """Steady-state speed per volt ``-C A^-1 B`` (rad/s/V); 1.9158 for the thesis' eq. 8 values."""
    a, b, c = continuous_matrices(params)
    return float(-c @ np.linalg.solve(a, b))


@functools.lru_cache(maxsize=32)
def _augmented_step(params: MotorParams, dt: float) -> FloatArray:
    """One-step transition ``Phi`` (4, 4) of ``z = [i, omega, u, phi]`` over ``dt`` with ``u`` held.

    ``phi`` is the shaft angle (``phi' = omega``), so ``Phi = expm(M dt)`` with
    ``M = [[A, B, 0], [0, 0, 0], [C, 0, 0]]`` gives the exact ZOH state update (top-left blocks) and
    the exact angle increment over the step (last row).
    """
    a, b, c = continuous_matrices(params)
    m = np.zeros((4, 4), dtype=np.float64)
    m[:2, :2] = a
    m[:2, 2] = b
    m[3, :2] = c
    phi: FloatArray = np.asarray(scipy.linalg.expm(m * dt), dtype=np.float64)
    phi.setflags(write=False)
    return phi


def discretise(params: MotorParams, dt: float) -> tuple[FloatArray, FloatArray]:
    """Exact zero-order-hold discretisation ``x[k+1] = Ad x[k] + Bd u[k]``: ``(Ad (2, 2), Bd (2,))``.

    ``[[Ad, Bd], [0, 1]] = expm([[A, B], [0, 0]] dt)``; stable for every ``dt > 0``.
    """
    if not dt > 0.0:
        raise ValueError(f"discretise: dt must be positive, got {dt!r}")
    phi = _augmented_step(params, float(dt))
    return phi[:2, :2].copy(), phi[:2, 2].copy()


@functools.lru_cache(maxsize=32)
def augmented_powers(params: MotorParams, dt: float, n: int) -> FloatArray:
    """``Phi^k`` for ``k = 1..n``, shape ``(n, 4, 4)``, read-only and cached per ``(params, dt, n)``.

    With ``z0 = [i, omega, u, 0]`` the state after ``k`` held-input steps is ``Phi^k z0`` and its last
    entry the shaft angle turned since ``z0``.
    """
    if n < 1:
        raise ValueError(f"augmented_powers: n must be >= 1, got {n}")
    phi = _augmented_step(params, float(dt))
    out = np.empty((n, 4, 4), dtype=np.float64)
    out[0] = phi
    for k in range(1, n):
        out[k] = phi @ out[k - 1]
    out.setflags(write=False)
    return out


class ZohSeries(NamedTuple):
    """Everything ``n`` held-input ZOH steps of ``dt`` do, as linear maps of the start state.

    With the start state of ``m`` motors stacked as ``z0 (3, m)``, rows ``[i; omega; u]`` (current,
    speed, held voltage), and ``Phi^k`` the augmented powers (``augmented_powers``):

    - ``speed @ z0`` (n, m): shaft speed at the end of step ``k``, ``speed[k] = Phi^(k+1)[1, :3]``;
    - ``increment @ z0`` (n, m): angle turned *during* step ``k``,
      ``increment[k] = Phi[3, :3] @ Phi^k[:3, :3]`` (no differencing of cumulative angles);
    - ``final @ z0`` (3, m): rows ``[i_n; omega_n; phi_n]``, the state after the ``n`` steps and the
      angle turned over all of them, ``final = Phi^n[[0, 1, 3], :3]``.

    All arrays are C-contiguous and read-only; ``zoh_series`` caches them per ``(params, dt, n)``.
    """

    speed: FloatArray
    increment: FloatArray
    final: FloatArray


@functools.lru_cache(maxsize=32)
def zoh_series(params: MotorParams, dt: float, n: int) -> ZohSeries:
    """The cached ``ZohSeries`` of ``n >= 1`` steps of ``dt`` (see its docstring for the maths)."""
    powers = augmented_powers(params, float(dt), int(n))  # (n, 4, 4), raises for n < 1
    phi = powers[0]
    speed = np.ascontiguousarray(powers[:, 1, :3])
    increment = np.empty((n, 3), dtype=np.float64)
    increment[0] = phi[3, :3]
    if n > 1:
        increment[1:] = phi[3, :3] @ powers[:-1, :3, :3]  # (n-1, 3)
    final = np.ascontiguousarray(powers[-1][[0, 1, 3], :3])
    for arr in (speed, increment, final):
        arr.setflags(write=False)
    return ZohSeries(speed, increment, final)


def command_voltage(omega_cmd: FloatArray | float, params: MotorParams) -> FloatArray:
    """Armature voltage the drive applies for wheel speed commands ``omega_cmd`` (rad/s), any shape.

    Eq. 9 (``V = omega / gain``), then saturation at ``±supply_voltage_v``, quantisation to the
    MD25's ``speed_command_bits``-bit signed register, then the dead zone (see the module docstring).
    """
    v = np.asarray(omega_cmd, dtype=np.float64) / params.gain_rad_s_per_v
    vmax = params.supply_voltage_v
    full = float(2 ** (params.speed_command_bits - 1) - 1)
    code = np.rint(np.clip(v, -vmax, vmax) * (full / vmax))
    vq: FloatArray = code * (vmax / full)
    vq[np.abs(vq) < params.dead_zone_v] = 0.0
    return vq


def command_voltage_3(w1: float, w2: float, w3: float, params: MotorParams) -> list[float]:
    """``command_voltage`` of three scalar commands with Python floats (no array overhead).

    Equals ``command_voltage(np.array([w1, w2, w3]), params).tolist()`` bit for bit.
    """
    q = quantiser(params)
    return [quantise(w1, q), quantise(w2, q), quantise(w3, q)]


class MotorBank:
    """Three (or ``n_motors``) EMG30s sharing one parameter set, state ``(n_motors, 2)`` ``[i, omega]``.

    ``set_voltage`` holds an armature voltage per motor (already through the non-linearities, e.g.
    from ``command_voltage``); ``advance(n, dt)`` integrates ``n`` exact ZOH steps in one matrix
    product and returns the shaft speeds at the step ends and the cumulative shaft angle turned.
    """

    def __init__(self, params: MotorParams, n_motors: int = 3) -> None:
        self.params = params
        self._m = int(n_motors)
        # state and held input stacked per motor: rows [i; omega; u], shape (3, n_motors)
        self._z: FloatArray = np.zeros((3, self._m), dtype=np.float64)
        self._last: tuple[float, int, ZohSeries] | None = None  # skips hashing params per call
        self._q = quantiser(params)

    @property
    def state(self) -> FloatArray:
        """Copy of the state ``(n_motors, 2)``: armature current (A), shaft speed (rad/s)."""
        return self._z[:2].T.copy()

    @property
    def voltage(self) -> FloatArray:
        """Copy of the held armature voltages ``(n_motors,)`` (V)."""
        out: FloatArray = self._z[2].copy()
        return out

    @property
    def speeds(self) -> FloatArray:
        """Shaft (wheel) speeds ``(n_motors,)`` in rad/s."""
        out: FloatArray = self._z[1].copy()
        return out

    def set_voltage(self, volts: FloatArray | list[float]) -> None:
        """Hold armature voltages ``(n_motors,)`` (V) until the next call."""
        u = np.asarray(volts, dtype=np.float64)
        if u.shape != (self._m,):
            raise ValueError(f"MotorBank.set_voltage: expected shape {(self._m,)}, got {u.shape}")
        self._z[2] = u

    def set_command(self, omega_cmd: FloatArray) -> FloatArray:
        """Hold the voltages ``command_voltage(omega_cmd)`` and return them ``(n_motors,)``."""
        u = command_voltage(omega_cmd, self.params)
        self.set_voltage(u)
        return u

    def set_command_3(self, w1: float, w2: float, w3: float) -> None:
        """``set_command`` for three motors given as Python floats (``command_voltage_3``, no arrays)."""
        if self._m != 3:
            raise ValueError(f"MotorBank.set_command_3: the bank has {self._m} motors, not 3")
        q, z = self._q, self._z
        z[2, 0] = quantise(w1, q)
        z[2, 1] = quantise(w2, q)
        z[2, 2] = quantise(w3, q)

    def hold(self, n: int, dt: float) -> tuple[ZohSeries, FloatArray, list[float]]:
        """Integrate ``n >= 1`` ZOH steps of ``dt`` without forming any series.

        Returns ``(series, z0, turned)``: the cached ``zoh_series(params, dt, n)``, the start state
        ``z0 (3, n_motors)`` rows ``[i; omega; u]`` (never modified afterwards, so ``series.speed @ z0``
        etc. can be formed later), and the shaft angles turned over the ``n`` steps (rad, one float per
        motor). Cost: one (3, 3) @ (3, n_motors) product whatever ``n``.
        """
        last = self._last
        if last is not None and last[0] == dt and last[1] == n:
            series = last[2]
        else:
            series = zoh_series(self.params, float(dt), int(n))
            self._last = (float(dt), int(n), series)
        z0 = self._z
        z1 = series.final @ z0  # rows [i_n; omega_n; phi_n]
        turned: list[float] = z1[2].tolist()
        z1[2] = z0[2]  # the held voltage stays
        self._z = z1
        return series, z0, turned

    def advance(self, n: int, dt: float) -> tuple[FloatArray, FloatArray]:
        """Integrate ``n`` ZOH steps of ``dt``; returns ``(speeds (n, m), angles (n, m))``.

        ``speeds[k]`` is the shaft speed at the end of step ``k`` and ``angles[k]`` the shaft angle
        turned from the start of the call to that instant (exact integral of the speed), in rad.
        Maths: ``z_k = Phi^k z_0`` with ``z = [i, omega, u, phi]`` for every motor at once.
        """
        if n <= 0:
            empty = np.zeros((0, self._m), dtype=np.float64)
            return empty, empty.copy()
        series, z0, _ = self.hold(n, dt)
        angles: FloatArray = np.cumsum(series.increment @ z0, axis=0)
        speeds: FloatArray = series.speed @ z0
        return speeds, angles
