"""The protective stops of a control loop: when the motors must stand, whatever the controller says.

One rule for the robot's real-time loop (``omniant.runtime.robot.Runtime``) and the simulated trial
(``omniant.trials.runner.TrialRun``), so a fault stops the simulated robot exactly as it stops the
real one. Pure: the loop tells it when data arrived (:meth:`StopRule.received`, on its own clock)
and asks once per cycle (:meth:`StopRule.decide`); no clock, no devices.

A cycle's motors stand when

- the encoders could not be read (``encoders_ok`` False): the fault ``encoders``, a counted
  **encoder stop**;
- a sensor the sensor set uses has delivered nothing for more than its stale limit (``stale_after_s``,
  0.3 s: three 100 ms periods of the URG-04LX; for a sensor whose own period is longer, three of its
  periods): ``stale lidar``, ``stale radar`` or ``stale lidar+radar``, a counted **stale stop**, and
  the controller must not use that sensor's data (``use_lidar`` / ``use_radar`` False);
- a used sensor has delivered nothing yet (start-up): ``waiting for lidar``, a stop that is not
  counted.

A stop episode is counted once, when it begins or changes what it is; motion resumes on the first
cycle whose data is fresh again (the loop then sends the controller's command).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

__all__ = ["STALE_AFTER_S", "StopDecision", "StopRule"]

STALE_AFTER_S = 0.3
"""Three periods of the URG-04LX's 100 ms scan (its datasheet rate, 10 Hz): a sensor silent longer
than this stops the motors."""

Sensor = Literal["lidar", "radar"]


@dataclass(frozen=True, slots=True)
class StopDecision:
    """One cycle's verdict: ``stop`` the motors (the controller's command discarded) for ``fault``
    ("" when none); ``counted`` ``"stale"`` or ``"encoder"`` when a counted stop episode began this
    cycle; ``use_lidar`` / ``use_radar``: whether the controller may use that sensor's newest data."""

    stop: bool
    fault: str
    counted: Literal["", "stale", "encoder"]
    use_lidar: bool
    use_radar: bool


class StopRule:
    """The rule of the module docstring for one loop. ``lidar_period_s`` / ``radar_period_s``: the
    sensors' own periods where known (a sensor's limit is ``max(stale_after_s, 3 * period)``)."""

    def __init__(
        self,
        uses_lidar: bool,
        uses_radar: bool,
        stale_after_s: float = STALE_AFTER_S,
        *,
        lidar_period_s: float = 0.0,
        radar_period_s: float = 0.0,
    ) -> None:
        if not stale_after_s > 0.0:
            raise ValueError(f"StopRule: stale_after_s must be positive, got {stale_after_s!r}")
        self.uses_lidar, self.uses_radar = uses_lidar, uses_radar
        self.limit = {
            "lidar": max(stale_after_s, 3.0 * lidar_period_s),
            "radar": max(stale_after_s, 3.0 * radar_period_s),
        }
        self.last: dict[str, float] = {"lidar": -math.inf, "radar": -math.inf}
        self.fault = ""
        self.stale_stops = 0
        self.encoder_stops = 0

    def received(self, sensor: Sensor, now: float) -> None:
        """``sensor``'s data arrived at ``now`` (the loop's clock)."""
        self.last[sensor] = now

    def stale(self, now: float) -> list[str]:
        """The used sensors whose newest data is older than their limit, or who sent none yet."""
        out = []
        if self.uses_lidar and now - self.last["lidar"] > self.limit["lidar"]:
            out.append("lidar")
        if self.uses_radar and now - self.last["radar"] > self.limit["radar"]:
            out.append("radar")
        return out

    def decide(self, now: float, encoders_ok: bool = True) -> StopDecision:
        """This cycle's verdict (and the counts of stop episodes: ``stale_stops``, ``encoder_stops``)."""
        if not encoders_ok:
            return self._stop("encoders", "encoder", False, False)
        stale = self.stale(now)
        use_lidar, use_radar = "lidar" not in stale, "radar" not in stale
        if not stale:
            self.fault = ""
            return StopDecision(False, "", "", use_lidar, use_radar)
        waiting = [s for s in stale if not math.isfinite(self.last[s])]
        if waiting:  # start-up: no data yet, not counted
            self.fault = "waiting for " + "+".join(waiting)
            return StopDecision(True, self.fault, "", use_lidar, use_radar)
        return self._stop("stale " + "+".join(stale), "stale", use_lidar, use_radar)

    def _stop(self, what: str, kind: Literal["stale", "encoder"], lidar: bool, radar: bool) -> StopDecision:
        counted: Literal["", "stale", "encoder"] = ""
        if self.fault != what:
            counted = kind
            if kind == "encoder":
                self.encoder_stops += 1
            else:
                self.stale_stops += 1
        self.fault = what
        return StopDecision(True, what, counted, lidar, radar)
