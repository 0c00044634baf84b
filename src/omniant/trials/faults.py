"""Faults on a seeded schedule: a sensor or a wheel that fails mid-trial (docs/campaigns.md, Faults).

A :class:`Fault` says what fails and when; :meth:`Fault.start` turns it into one trial's
:class:`FaultRun` (its onset drawn from the trial's seed). The trial loop (``trials.runner``) asks it
each control cycle what becomes of a sensor frame (:meth:`FaultRun.fate`) and what the wheels do
(:meth:`FaultRun.wheels`, applied to ``sim.plant.Plant.set_wheel_faults``); the protective stops
(``control.stops``) then act on what the controller receives, as on the robot.

Kinds (``sensor``: ``lidar`` or ``radar``; ``wheel``: 1, 2 or 3, the thesis' wheel numbers):

- ``silent``: the sensor delivers nothing from the onset for ``for_s`` (for ever without it: the
  sensor is gone);
- ``drop``: each frame the sensor takes while the fault is on is lost with probability ``prob``;
- ``late``: each frame is delivered ``delay_s`` after it was taken (a latency spike); frames keep
  their order (a serial stream cannot overtake itself), so the first frames after the fault also
  wait for the late ones before them;
- ``encoder_stop``: the wheel's encoder stops counting (its count is frozen; the wheel turns on): the
  thesis' figure 17, an odometry that goes wrong while the robot drives;
- ``slip``: the wheel's ground speed is ``1 - slip`` of its rim speed (its encoder counts the rim);
- ``stall``: the wheel's shaft stops (blocked): it drives nothing and its encoder counts nothing.

The onset ``at_s`` is a time or a range ``[lo, hi]``: drawn uniformly in it per trial from the
trial seed's fourth ``SeedSequence`` child (``trials.runner`` spawns the plant's, the LIDAR's and the
RADAR's streams as the first three, so a fault never shifts their draws); ``drop``'s losses come from
the same stream. Faults switch at control-cycle boundaries (100 ms at the URG-04LX's rate).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from omniant.core.config import quote, suggest
from omniant.core.errors import ConfigError

__all__ = ["FAULT_KINDS", "Fault", "FaultRun", "WheelFaults", "fault_metrics", "parse_fault"]

FAULT_KINDS: dict[str, str] = {
    "silent": "sensor",
    "drop": "sensor",
    "late": "sensor",
    "encoder_stop": "wheel",
    "slip": "wheel",
    "stall": "wheel",
}
"""Every kind of fault and what it acts on."""
FAULT_STREAM = 3
"""The trial seed's ``SeedSequence`` child the fault draws from (children 0-2: the plant, the LIDAR
and the RADAR, ``trials.runner._seed_streams``; a child does not depend on how many are spawned)."""
MAX_AT_S = 3600.0
"""The longest trial (``loop.timeout_s``'s bound): an onset or a duration beyond it is a typo."""
MAX_DELAY_S = 10.0
_KEYS: dict[str, tuple[str, ...]] = {
    "silent": ("for_s",),
    "drop": ("for_s", "prob"),
    "late": ("for_s", "delay_s"),
    "encoder_stop": ("for_s",),
    "slip": ("for_s", "slip"),
    "stall": ("for_s",),
}
_REQUIRED: dict[str, tuple[str, ...]] = {"drop": ("prob",), "late": ("delay_s",), "slip": ("slip",)}


@dataclass(frozen=True, slots=True)
class WheelFaults:
    """What the wheels do this cycle: ``stalled`` and ``frozen`` (encoder stopped) per wheel, and the
    ground ``slip`` fraction of each (0: none)."""

    stalled: tuple[bool, bool, bool] = (False, False, False)
    frozen: tuple[bool, bool, bool] = (False, False, False)
    slip: tuple[float, float, float] = (0.0, 0.0, 0.0)


NO_WHEEL_FAULT = WheelFaults()


@dataclass(frozen=True, slots=True)
class Fault:
    """One fault (module docstring). ``target``: the sensor name or the wheel number (1-3);
    ``at_s``: ``(lo, hi)`` (``lo == hi``: a fixed onset); ``for_s``: None for the rest of the trial."""

    kind: str
    target: str | int
    at_s: tuple[float, float]
    for_s: float | None = None
    prob: float = 0.0
    delay_s: float = 0.0
    slip: float = 0.0

    @property
    def sensor(self) -> str | None:
        return self.target if FAULT_KINDS[self.kind] == "sensor" else None  # type: ignore[return-value]

    @property
    def label(self) -> str:
        """A short name for cells and tables: ``lidar silent 1 s at 2-8 s``, ``wheel 2 stall``."""
        what = f"{self.target}" if self.sensor else f"wheel {self.target}"
        extra = {
            "drop": f" p={_g(self.prob)}",
            "late": f" +{_g(self.delay_s)} s",
            "slip": f" {_g(self.slip)}",
        }
        lo, hi = self.at_s
        when = f"{_g(lo)}" if lo == hi else f"{_g(lo)}-{_g(hi)}"
        length = f" {_g(self.for_s)} s" if self.for_s is not None else (" for good" if self.kind in (
            "silent", "encoder_stop", "stall") else "")  # fmt: skip
        return f"{what} {self.kind}{extra.get(self.kind, '')}{length} at {when} s"

    def start(self, seed: int) -> FaultRun:
        """This fault in the trial of ``seed``: its onset drawn (module docstring)."""
        return FaultRun(self, seed)


def _g(v: float | None) -> str:
    return f"{v:g}"


class FaultRun:
    """One trial's fault: ``onset_s`` and ``end_s`` (``inf``: to the end), its own generator."""

    def __init__(self, fault: Fault, seed: int) -> None:
        self.fault = fault
        self._rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(FAULT_STREAM + 1)[FAULT_STREAM])
        lo, hi = fault.at_s
        self.onset_s = float(lo if hi == lo else self._rng.uniform(lo, hi))
        self.end_s = math.inf if fault.for_s is None else self.onset_s + fault.for_s
        wheel = fault.target if isinstance(fault.target, int) else 0
        self._wheel = wheel - 1
        self._last_due = -math.inf

    def active(self, t: float) -> bool:
        """The fault is on at ``t`` (cycle boundaries: ``onset_s <= t < end_s``, 1 ns early allowed)."""
        return self.onset_s - 1e-9 <= t < self.end_s - 1e-9

    def fate(self, sensor: str, t: float) -> float | None:
        """What becomes of ``sensor``'s frame taken at ``t``: the time it is delivered, or None (lost)."""
        f = self.fault
        if f.sensor != sensor:
            return t
        if self.active(t):
            if f.kind == "silent":
                return None
            if f.kind == "drop" and self._rng.random() < f.prob:
                return None
            due = t + (f.delay_s if f.kind == "late" else 0.0)
        else:
            due = t
        due = max(due, self._last_due)  # in order: never before a frame taken earlier
        self._last_due = due
        return due

    def wheels(self, t: float) -> WheelFaults:
        """The wheels' state at ``t``."""
        f = self.fault
        if FAULT_KINDS[f.kind] != "wheel" or not self.active(t):
            return NO_WHEEL_FAULT
        mask = tuple(i == self._wheel for i in range(3))
        if f.kind == "stall":
            return WheelFaults(stalled=mask)  # type: ignore[arg-type]
        if f.kind == "encoder_stop":
            return WheelFaults(frozen=mask)  # type: ignore[arg-type]
        return WheelFaults(slip=tuple(f.slip if m else 0.0 for m in mask))  # type: ignore[arg-type]


def fault_metrics(
    onset_s: float | None, stop_t: np.ndarray, end_time_s: float, reached: bool
) -> dict[str, Any]:
    """``fault_start_s`` (the drawn onset; None without a fault or when the trial ended before it),
    ``time_to_stop_s`` (from the onset to the first cycle a protective stop held the motors; None when
    none came), ``recovered`` (the trial reached its goal after the fault began; None when it never
    began). ``onset_s``: the fault's drawn onset (None: no fault); ``stop_t``: the times of the cycles
    a protective stop held the motors."""
    if onset_s is None or onset_s > end_time_s:
        return {"fault_start_s": None, "time_to_stop_s": None, "recovered": None}
    after = stop_t[stop_t >= onset_s - 1e-9]
    return {
        "fault_start_s": onset_s,
        "time_to_stop_s": float(after[0] - onset_s) if after.size else None,
        "recovered": bool(reached),
    }


def parse_fault(entry: Any, where: str) -> Fault | None:
    """A ``faults:`` entry of a campaign spec: ``none`` (no fault) or a mapping ``{kind: ..., sensor:
    ... | wheel: ..., at_s: T | [LO, HI], for_s: ..., prob | delay_s | slip: ...}``. ``ConfigError``
    at ``where`` (``where.field``) for anything else."""
    if entry is None or entry == "none":
        return None
    if not isinstance(entry, Mapping):
        raise ConfigError(where, f"expected none or a mapping with kind: ({', '.join(FAULT_KINDS)}), got "
                          f"{quote(entry)}")  # fmt: skip
    kind = entry.get("kind")
    if kind not in FAULT_KINDS:
        hint = suggest(str(kind), FAULT_KINDS)
        raise ConfigError(
            f"{where}.kind", f"unknown fault kind {quote(kind)}{hint}; known: {', '.join(FAULT_KINDS)}"
        )
    on = FAULT_KINDS[kind]
    allowed = ("kind", on, "at_s", *_KEYS[kind])
    for key in entry:
        if key not in allowed:
            raise ConfigError(f"{where}.{key}", f"unknown key {quote(key)} for a {kind} fault"
                              f"{suggest(str(key), allowed)}; allowed: {', '.join(allowed)}")  # fmt: skip
    for key in (on, "at_s", *_REQUIRED.get(kind, ())):
        if key not in entry:
            raise ConfigError(where, f"a {kind} fault needs {key!r}")
    target: str | int
    if on == "sensor":
        target = entry["sensor"]
        if target not in ("lidar", "radar"):
            raise ConfigError(f"{where}.sensor", f"expected lidar or radar, got {quote(target)}")
    else:
        target = entry["wheel"]
        if isinstance(target, bool) or target not in (1, 2, 3):
            raise ConfigError(f"{where}.wheel", f"expected 1, 2 or 3 (the thesis' wheel numbers), got "
                              f"{quote(target)}")  # fmt: skip
    at = entry["at_s"]
    pair = at if isinstance(at, list) else [at, at]
    if len(pair) != 2 or not all(_number(v) and 0.0 <= v <= MAX_AT_S for v in pair) or pair[0] > pair[1]:
        raise ConfigError(f"{where}.at_s", f"expected a time or a range [LO, HI] within 0..{MAX_AT_S:g} s, "
                          f"got {quote(at)}")  # fmt: skip
    values = {"for_s": (0.0, MAX_AT_S, False), "prob": (0.0, 1.0, True), "delay_s": (0.0, MAX_DELAY_S, True),
              "slip": (0.0, 1.0, False)}  # fmt: skip
    got: dict[str, float] = {}
    for key in _KEYS[kind]:
        if key not in entry:
            continue
        v = entry[key]
        lo, hi, closed = values[key]
        if not _number(v) or not (lo < v <= hi if closed else lo < v < hi or (key == "for_s" and v == hi)):
            bound = f"({lo:g}, {hi:g}]" if closed or key == "for_s" else f"({lo:g}, {hi:g})"
            raise ConfigError(f"{where}.{key}", f"expected a number in {bound}, got {quote(v)}")
        got[key] = float(v)
    return Fault(kind, target, (float(pair[0]), float(pair[1])), got.get("for_s"), got.get("prob", 0.0),
                 got.get("delay_s", 0.0), got.get("slip", 0.0))  # fmt: skip


def _number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
