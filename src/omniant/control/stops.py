"""The protective stops of a control loop: when the motors must stand, whatever the controller says.

One rule for the robot's real-time loop (``omniant.runtime.robot.Runtime``) and the simulated trial
(``omniant.trials.runner.TrialRun``), so a fault stops the simulated robot exactly as it stops the
real one. Pure: the loop tells it when data arrived and when it was taken (:meth:`StopRule.received`,
on the loop's clock), what it sent the wheels (:meth:`StopRule.commanded`), and asks once per cycle
(:meth:`StopRule.decide`, with the encoder counts); no clock, no devices. Its settings are
:class:`StopParams` (the ``stops.*`` section of a trial's configuration, ``--set stops.NAME=...``).

A cycle's motors stand when

- the encoders could not be read (``encoders_ok`` False): the fault ``encoders``, a counted
  **encoder stop**;
- a driven wheel does not turn: commanded at ``wheel_min_speed_rad_s`` or more (in magnitude) for
  ``wheel_stall_s`` in all (cycles with slower commands not counted) while its encoder count did
  not change: ``wheel N not turning`` (the thesis'
  wheel numbers), a counted **wheel stop**. It catches a stalled wheel and an encoder that stopped
  counting (the thesis' figure 17) alike; the motors then stand for ``wheel_hold_s`` and motion is
  tried again (a wheel still not turning stops them again ``wheel_stall_s`` later). With a LIDAR
  scan and the wheel model (:class:`WheelModel`) the rule first asks which of the two it is
  (``control.wheel_judge``: the scans against the two motions the encoders and the motor model
  allow). A wheel judged to turn with its encoder stopped is no stop: the robot drives on at
  ``degraded_speed_scale`` of the controller's wheel speeds (:attr:`StopDecision.speed_scale`) with
  that wheel counted by the motor model (:attr:`StopDecision.counts`, what the odometry must be
  given; the loop hands the scale to ``Controller.speed_fraction``, so the avoidance plans at it),
  and the watch judges it again each ``wheel_stall_s`` of driving: a stall then stops the
  motors as above. One wheel only; two silent wheels, no scan, or a verdict the scans do not make
  clearly, is a stall. ``degraded_speed_scale = 0`` (or no model) leaves the rule as it was: stop;
- a sensor the sensor set uses has delivered nothing usable for more than its stale limit
  (``stale_after_s``, 0.3 s: three 100 ms periods of the URG-04LX; for a sensor whose own period is
  longer, three of its periods): ``stale lidar``, ``stale radar`` or ``stale lidar+radar``, a counted
  **stale stop**, and the controller must not use that sensor's data (``use_lidar`` / ``use_radar``
  False). A frame that arrives older than ``max_frame_age_s`` (0.2 s: two URG periods; for a slower
  sensor, two of its periods) is not usable: it is treated as missing (:meth:`StopRule.received`
  returns False and the loop must not hand it to the controller), so frames that come late keep
  the robot stopped instead of driving it on old data;
- a used sensor has delivered nothing yet (start-up): ``waiting for lidar``, a stop that is not
  counted.

A stop episode is counted once, when it begins or changes what it is; motion resumes on the first
cycle whose data is fresh again (the loop then sends the controller's command), or, after a wheel
stop, once ``wheel_hold_s`` has passed.

Ages need the time a frame was taken on the loop's clock. The simulator knows it; a device stamps
frames with its own clock (the URG-04LX's millisecond counter), which :class:`FrameClock` maps to
the loop's by the smallest delay seen (the frame's transfer delay above the fastest one observed).

Over 400 lines: the rule is one state machine (sensor ages, frame clocks, the wheel watch and its
judge's verdicts) that the robot's loop and the simulated trial share; split, each part would carry
the others' state.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from omniant.control.wheel_judge import MotorPredictor, judge, scan_misfit
from omniant.core.config import check_fields
from omniant.core.types import FloatArray, IntArray, LaserScan
from omniant.robot.odometry import arc_step
from omniant.robot.params import MotorParams, RobotParams

__all__ = ["STALE_AFTER_S", "FrameClock", "StopDecision", "StopParams", "StopRule", "WheelModel"]

STALE_AFTER_S = 0.3
"""Three periods of the URG-04LX's 100 ms scan (its datasheet rate, 10 Hz): a sensor silent longer
than this stops the motors."""

Sensor = Literal["lidar", "radar"]
Counted = Literal["", "stale", "encoder", "wheel"]


@dataclass(frozen=True, slots=True)
class StopParams:
    """The protective stops' settings (module docstring), bounds checked when built.

    Sources: the URG-04LX scans at 10 Hz (Hokuyo URG-04LX-UG01 datasheet: 100 ms a scan), the RADAR's
    frame period is its configuration's (``radar.frame_period_ms``, 100 ms by default); the EMG30
    counts 360 a wheel turn (Devantech EMG30 datasheet), so a wheel at 2 rad/s gives 57 counts in
    0.5 s; the MD25 drive's dead zone (``motor.dead_zone_v`` 0.5 V x eq. 9's 1.9158 rad/s per volt)
    leaves commands under about 0.96 rad/s without torque, so the watch starts at twice that.
    ``degraded_speed_scale`` 1 was measured (docs/campaigns.md, Faults): on course 1 among its
    movers, LIDAR, 100 seeds, 0.5 collided in 84 trials (a slow robot stays longer in the movers'
    crossing, and this avoidance does not know their velocities), 0.75 and 1 in none, 0.75 coming
    within 0.2 m of an obstacle in 25 trials and 1 in none; the motor model's count kept the odometry
    within 2.1 cm at the goal. A robot whose motor model is less exact may want less.
    """

    stale_after_s: float = field(
        default=STALE_AFTER_S,
        metadata={
            "min": 0.01,
            "max": 10.0,
            "doc": "a used sensor with nothing usable this long stops the motors (s)",
        },
    )
    max_frame_age_s: float = field(
        default=0.2,
        metadata={
            "min": 0.01,
            "max": 10.0,
            "doc": "a frame older than this when it arrives is treated as missing (s)",
        },
    )
    wheel_stall_s: float = field(
        default=0.5,
        metadata={
            "min": 0.05,
            "max": 60.0,
            "doc": "a driven wheel whose count is unchanged this long stops the motors (s)",
        },
    )
    wheel_min_speed_rad_s: float = field(
        default=2.0,
        metadata={
            "min": 0.01,
            "max": 100.0,
            "doc": "a wheel counts as driven when commanded at this or more (rad/s)",
        },
    )
    wheel_hold_s: float = field(
        default=2.0,
        metadata={
            "min": 0.0,
            "max": 3600.0,
            "doc": "after a wheel stop the motors stand this long, then motion is tried again (s)",
        },
    )
    degraded_speed_scale: float = field(
        default=1.0,
        metadata={
            "min": 0.0,
            "max": 1.0,
            "doc": "a wheel judged turning with its encoder stopped: the robot drives on at this fraction "
            "of its wheel speeds, that wheel counted by the motor model (0: it stops, as for a stall)",
        },
    )

    def __post_init__(self) -> None:
        check_fields(self)


@dataclass(frozen=True, slots=True)
class StopDecision:
    """One cycle's verdict: ``stop`` the motors (the controller's command discarded) for ``fault``
    ("" when none); ``counted`` ``"stale"``, ``"encoder"`` or ``"wheel"`` when a counted stop episode
    began this cycle; ``use_lidar`` / ``use_radar``: whether the controller may use that sensor's
    newest data."""

    stop: bool
    fault: str
    counted: Counted
    use_lidar: bool
    use_radar: bool
    counts: IntArray | None = None
    """The encoder counts the odometry must integrate: the counts read (the same array) unless a
    wheel's encoder is judged stopped, whose count is then the motor model's (None: none read)."""
    speed_scale: float = 1.0
    """The fraction of the controller's wheel speeds to send (``degraded_speed_scale`` while a wheel's
    encoder is judged stopped, else 1)."""
    degraded: int = 0
    """The wheel (1-3) whose encoder is judged stopped, 0 for none."""


@dataclass(frozen=True, slots=True)
class WheelModel:
    """What the rule needs to judge a silent wheel (``control.wheel_judge``): the nominal robot (its
    kinematics and encoder), the motor model, and the LIDAR's pose ``[x, y, yaw]`` in the robot frame."""

    robot: RobotParams
    motor: MotorParams
    lidar_mount: FloatArray


class FrameClock:
    """A device's frame stamps on the loop's clock: ``taken(stamp, arrival) = stamp + offset`` with
    ``offset`` the smallest ``arrival - stamp`` seen since the device's clock last went backwards
    (a reset: the URG-04LX restarts its counter on RS or a reopen). The fastest frame so counts as
    delay 0, and a frame's age on arrival is its delay above that: a latency spike shows, a constant
    latency does not (no clock can tell it from an offset). Clock drift adds at most its rate times
    the run's length (50 ppm, a common crystal's tolerance: 6 ms over a 120 s run)."""

    def __init__(self) -> None:
        self.offset = math.inf
        self._last_stamp = -math.inf

    def taken(self, stamp: float, arrival: float) -> float:
        """When the frame stamped ``stamp`` (device clock) was taken, on the loop's clock."""
        if stamp < self._last_stamp:
            self.offset = math.inf
        self._last_stamp = stamp
        self.offset = min(self.offset, arrival - stamp)
        return stamp + self.offset


class StopRule:
    """The rule of the module docstring for one loop. ``lidar_period_s`` / ``radar_period_s``: the
    sensors' own periods where known (a sensor's stale limit is ``max(stale_after_s, 3 * period)``,
    its frame-age limit ``max(max_frame_age_s, 2 * period)``). ``model``: the wheel model that lets
    it judge a silent wheel (None: every silent wheel is a stall)."""

    def __init__(
        self,
        uses_lidar: bool,
        uses_radar: bool,
        params: StopParams | None = None,
        *,
        lidar_period_s: float = 0.0,
        radar_period_s: float = 0.0,
        model: WheelModel | None = None,
    ) -> None:
        p = StopParams() if params is None else params
        self.params = p
        self.uses_lidar, self.uses_radar = uses_lidar, uses_radar
        periods = {"lidar": lidar_period_s, "radar": radar_period_s}
        self.limit = {s: max(p.stale_after_s, 3.0 * periods[s]) for s in periods}
        self.max_age = {s: max(p.max_frame_age_s, 2.0 * periods[s]) for s in periods}
        self.last: dict[str, float] = {"lidar": -math.inf, "radar": -math.inf}
        self.fault = ""
        self.stale_stops = 0
        self.encoder_stops = 0
        self.wheel_stops = 0
        self.late_frames = {"lidar": 0, "radar": 0}
        self._sent = [0.0, 0.0, 0.0]  # per wheel: |speed sent| (rad/s)
        self._counts: list[int] | None = None
        self._driven = [0.0, 0.0, 0.0]  # per wheel: time driven since its count last changed (s)
        self._prev_now: float | None = None
        self._hold_until = -math.inf
        self._held = ""
        self.model = model if uses_lidar and p.degraded_speed_scale > 0.0 else None
        self.degraded_episodes = 0
        """Times a wheel was judged turning with its encoder stopped (the robot drove on)."""
        self.judged: deque[tuple[float, int, float, float, bool]] = deque(maxlen=1000)
        """The newest 1000 verdicts: ``(time, wheel, stall misfit, encoder misfit, encoder stopped)``."""
        if self.model is not None:
            self._predictor = MotorPredictor(self.model.motor)
            self._rad_per_count = 2.0 * math.pi / self.model.robot.encoder_counts_per_rev
        self._signed = np.zeros(3)
        self._angle = np.zeros(3)  # cumulative turn the motor model predicts per wheel (rad)
        self._ref: list[tuple[LaserScan | None, np.ndarray, np.ndarray] | None] = [None, None, None]
        self._offset = np.zeros(3)  # counts added to the read ones (float: rounded when given)
        self._degraded = 0  # the wheel (1-3) counted by the model, 0: none
        self._frozen_at = (0, 0.0)  # the degraded wheel's count when it froze, and the offset then

    def received(self, sensor: Sensor, now: float, taken: float | None = None) -> bool:
        """``sensor``'s frame arrived at ``now`` (the loop's clock), taken at ``taken`` (default: now).
        Returns whether it is usable: False (and counted in ``late_frames``) when it is older than the
        sensor's frame-age limit, which then counts as no data at all."""
        if taken is not None and now - taken > self.max_age[sensor] + 1e-9:
            self.late_frames[sensor] += 1
            return False
        self.last[sensor] = now
        return True

    def commanded(self, wheel_speeds: np.ndarray) -> None:
        """The wheel speeds ``(3,)`` rad/s the loop sent this cycle (zeros when it stopped them)."""
        self._signed = np.asarray(wheel_speeds, dtype=np.float64).reshape(3).copy()
        self._sent = [abs(w) for w in self._signed.tolist()]

    def stale(self, now: float) -> list[str]:
        """The used sensors whose newest usable data is older than their limit, or who sent none yet."""
        out = []
        if self.uses_lidar and now - self.last["lidar"] > self.limit["lidar"]:
            out.append("lidar")
        if self.uses_radar and now - self.last["radar"] > self.limit["radar"]:
            out.append("radar")
        return out

    def _stalled(self, now: float, counts: np.ndarray | None, scan: LaserScan | None = None) -> list[int]:
        """The wheels (1-3) driven for ``wheel_stall_s`` in all since their count last changed (a cycle
        counts as driven when the speed sent before it was ``wheel_min_speed_rad_s`` or more; slower
        cycles add nothing and reset nothing, so a controller that varies its command cannot hide a
        wheel that stopped counting)."""
        if counts is None:
            return []
        c = np.asarray(counts).reshape(3)
        cl = c.tolist()
        dt = 0.0 if self._prev_now is None else now - self._prev_now
        self._prev_now = now
        before = self._counts
        moved = [True, True, True] if before is None else [a != b for a, b in zip(cl, before, strict=True)]
        self._counts = cl
        driven, least = self._driven, self.params.wheel_min_speed_rad_s
        for i in range(3):  # per wheel, scalars: the same float sums as the array code before
            if moved[i]:
                driven[i] = 0.0
            elif self._sent[i] >= least:
                driven[i] += dt
        if self.model is not None:
            turned = self._predictor.advance(self._signed, dt)
            self._angle += turned
            if self._degraded:
                i = self._degraded - 1
                if moved[i]:  # the encoder counts again: its own counts from here
                    self._degraded = 0
                    self._resumed(i, int(c[i]))
                else:
                    self._offset[i] += turned[i] / self._rad_per_count
            if any(moved):  # one copy shared by the wheels that moved (never written after)
                seen = (scan, c.copy(), self._angle.copy())
                for i in range(3):
                    if moved[i]:
                        self._ref[i] = seen
        stalled = [i + 1 for i in range(3) if self._driven[i] >= self.params.wheel_stall_s - 1e-9]
        judged = len(stalled) == 1 and self.model is not None and self._degraded in (0, stalled[0])
        if judged and self._encoder_stopped(now, stalled[0], c, scan):
            i = stalled[0] - 1
            self._driven[i] = 0.0
            if not self._degraded:
                ref = self._ref[i]
                assert ref is not None
                self._frozen_at = (int(ref[1][i]), float(self._offset[i]))  # its count, the offset then
                self._offset[i] += (self._angle[i] - ref[2][i]) / self._rad_per_count  # the window's turn
                self._degraded = i + 1
                self.degraded_episodes += 1
            self._ref[i] = (scan, c.copy(), self._angle.copy())
            return []
        if stalled and self._degraded in stalled:
            self._degraded = 0  # judged stalled now: the model no longer counts it
        return stalled

    def _resumed(self, i: int, count: int) -> None:
        """Wheel ``i``'s encoder counts again after the model counted it. If its count jumped by much of
        what the model added (an encoder that kept counting and was only not read, or came back with
        its counts), those counts are the model's again: taken off the offset, so no turn is counted
        twice; counts lost while it was stopped (a jump of one cycle's turn) leave the offset."""
        count0, offset0 = self._frozen_at
        jump, added = float(count - count0), float(self._offset[i] - offset0)
        if jump * added > 0.0 and abs(jump) > 0.5 * abs(added):
            self._offset[i] -= math.copysign(min(abs(jump), abs(added)), added)

    def _encoder_stopped(self, now: float, wheel: int, counts: np.ndarray, scan: LaserScan | None) -> bool:
        """Whether silent ``wheel`` (1-3) turned with its encoder stopped over the window since its
        reference (``control.wheel_judge``): False when a scan is missing at either end."""
        assert self.model is not None
        i = wheel - 1
        ref = self._ref[i]
        if ref is None or ref[0] is None or scan is None:
            return False
        measured = (counts - ref[1]).astype(np.float64) * self._rad_per_count
        stall = measured.copy()
        stall[i] = 0.0
        enc = measured.copy()
        enc[i] = self._angle[i] - ref[2][i]
        robot = self.model.robot
        motions = np.stack([arc_step(np.zeros(3), stall, robot), arc_step(np.zeros(3), enc, robot)])
        misfit = scan_misfit(ref[0], scan, self.model.lidar_mount, motions)
        verdict = judge(float(misfit[0]), float(misfit[1]))
        self.judged.append((now, wheel, float(misfit[0]), float(misfit[1]), verdict))
        return verdict

    def _given(self, counts: np.ndarray | None) -> np.ndarray | None:
        """The counts the odometry integrates (:attr:`StopDecision.counts`)."""
        if counts is None or not self._offset.any():
            return counts
        return np.asarray(counts, dtype=np.int64) + np.rint(self._offset).astype(np.int64)

    def decide(
        self,
        now: float,
        encoders_ok: bool = True,
        counts: np.ndarray | None = None,
        scan: LaserScan | None = None,
    ) -> StopDecision:
        """This cycle's verdict (and the counts of stop episodes: ``stale_stops``, ``encoder_stops``,
        ``wheel_stops``). ``counts``: the encoder counts ``(3,)`` read this cycle (None: no wheel
        watch); ``scan``: the LIDAR scan that arrived usable this cycle (None: none came), which the
        wheel judge compares (module docstring)."""
        if not encoders_ok:
            return self._stop("encoders", "encoder", False, False)
        stale = self.stale(now)
        use_lidar, use_radar = "lidar" not in stale, "radar" not in stale
        stalled = self._stalled(now, counts, scan if use_lidar else None)
        given = self._given(counts)
        if stalled:
            self._held = "wheel " + "+".join(map(str, stalled)) + " not turning"
            self._hold_until = now + self.params.wheel_hold_s
            self._driven = [0.0, 0.0, 0.0]  # the watch starts again when motion is tried again
        if now < self._hold_until - 1e-9 or stalled:
            return self._stop(self._held, "wheel", use_lidar, use_radar, given)
        if not stale:
            self.fault = ""
            if self._degraded:
                scale = self.params.degraded_speed_scale
                return StopDecision(False, "", "", use_lidar, use_radar, given, scale, self._degraded)
            return StopDecision(False, "", "", use_lidar, use_radar, given)
        waiting = [s for s in stale if not math.isfinite(self.last[s])]
        if waiting:  # start-up: no data yet, not counted
            self.fault = "waiting for " + "+".join(waiting)
            return StopDecision(True, self.fault, "", use_lidar, use_radar, given)
        return self._stop("stale " + "+".join(stale), "stale", use_lidar, use_radar, given)

    def _stop(
        self,
        what: str,
        kind: Literal["stale", "encoder", "wheel"],
        lidar: bool,
        radar: bool,
        counts: np.ndarray | None = None,
    ) -> StopDecision:
        counted: Counted = ""
        if self.fault != what:
            counted = kind
            if kind == "encoder":
                self.encoder_stops += 1
            elif kind == "wheel":
                self.wheel_stops += 1
            else:
                self.stale_stops += 1
        self.fault = what
        return StopDecision(True, what, counted, lidar, radar, counts, 1.0, self._degraded)
