"""A Gymnasium environment: the simulated Omni-ANT on a course, driven by an agent's velocity.

``gymnasium.make("omniant/Course-v0", course="course1", sensors="lidar")`` after ``import omniant``
(``omniant/__init__`` registers the id when Gymnasium is imported; docs/gym.md). Needs
the optional extra ``gym`` (``pip install 'omniant[gym]'``).

The simulation is the trials' own: a :class:`omniant.trials.runner.TrialRun` (the loop ``omniant run``
runs), stepped by halves: :meth:`TrialRun.sense` (the sensors at the true pose, the odometry and the
project's controller) gives an observation, :meth:`TrialRun.actuate` holds the agent's action for one
control period on the same plant and EMG30 motor model, physics at ``loop.physics_dt_s``, every
physics step checked for a collision. One ``step`` is one control period (0.1 s: the LIDAR's 10 Hz,
or the RADAR's frame period for ``sensors="radar"``).

Spaces (``Box`` of float64; N LIDAR beams, 682 for the URG-04LX; M = ``radar.max_points``, 100):

- observation, a ``Dict``: ``scan`` (N,) the LIDAR ranges in metres clipped to ``[0,
  lidar.usable_range_m]``, a beam with no return or in error (``inf``, ``nan``) reading the usable
  range (``sensors`` lidar and fusion); ``radar`` (M, 4) the RADAR frame's points ``[x, y, doppler,
  1]`` in the sensor frame (m, m/s with TI's sign: positive moving away), rows past the frame's
  points all zero (radar and fusion); ``pose`` (3,) the odometry's estimate ``[x, y, theta]`` in the
  course frame (theta wrapped to ``[-pi, pi)``); ``waypoint`` (2,) the waypoint being approached in the
  robot frame, from that estimate.
- action: the robot-frame twist ``[vx, vy, omega]`` (m/s, m/s, rad/s), clipped to the box in which
  each axis alone reaches at most the wheels' top speed, the MD25's 12 V times eq. 9's 1.9158 rad/s
  per volt (0.67 m/s at the 29 mm rim): ``|vx| <= 0.667``, ``|vy| <= 0.770``, ``|omega| <= 6.67``
  with the default robot. It goes through the nominal inverse kinematics to wheel speed commands,
  as the controller's do; a combination that asks a wheel for more saturates at the motor, as on
  the robot.

Reward per step: the progress towards the waypoint being approached (metres by which the odometry's
distance to it shrank), minus ``time_penalty``; plus ``goal_reward`` when the last waypoint is
reached, minus ``collision_penalty`` on a collision. Termination: the last waypoint reached (by the
odometry's estimate within ``avoidance.waypoint_tolerance_m``, as a trial's goal) or a collision
(ground truth closer than the body radius at a physics step). Truncation: ``loop.timeout_s`` of
simulated time (1200 steps by default). The controller's own ends of a trial (stalled, a goal
given up as unreachable) do not end an episode: the agent chooses the motion.

The project's controller still runs every step (the odometry and the waypoint follower are part of
it) and its command for the cycle is ``info["controller_twist"]``: as an action it makes the
episode the trial ``omniant run`` runs, bit for bit (``tests/trials/test_gym_env.py``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, SupportsFloat, cast

import numpy as np

from omniant import _GYM_ENV_ID as ENV_ID
from omniant.core.config import check_fields, check_seed, quote
from omniant.core.errors import ConfigError
from omniant.core.sensors import SensorSet
from omniant.core.types import FloatArray
from omniant.robot.kinematics import inverse_kinematics
from omniant.robot.params import MotorParams, RobotParams
from omniant.sim.course import Course
from omniant.trials.api import checked_trial_args
from omniant.trials.config import resolve_config
from omniant.trials.runner import CycleRecord, EndReason, TrialRun

try:
    import gymnasium as gym
    from gymnasium import spaces
    from gymnasium.error import ResetNeeded
except ModuleNotFoundError as e:
    raise ModuleNotFoundError(
        f"omniant's Gymnasium environment needs gymnasium ({e}): pip install 'omniant[gym]'",
        name="gymnasium",
    ) from None

__all__ = ["ENV_ID", "CourseEnv", "RewardParams", "action_limits"]


Observation = dict[str, FloatArray]


@dataclass(frozen=True, slots=True)
class RewardParams:
    """The reward's weights (docs/gym.md); the progress term's weight is 1 per metre."""

    goal_reward: float = field(
        default=10.0, metadata={"min": 0.0, "max": 1e6, "doc": "added when the last waypoint is reached"}
    )
    collision_penalty: float = field(
        default=10.0, metadata={"min": 0.0, "max": 1e6, "doc": "subtracted on a collision"}
    )
    time_penalty: float = field(
        default=0.0, metadata={"min": 0.0, "max": 1e6, "doc": "subtracted every step (control period)"}
    )

    def __post_init__(self) -> None:
        check_fields(self)


def action_limits(robot: RobotParams, motor: MotorParams) -> FloatArray:
    """``(3,)`` the largest ``|vx|, |vy|, |omega|`` each alone can be before a wheel's speed command
    passes the motors' top speed, ``supply_voltage_v * gain_rad_s_per_v`` (eq. 9: 12 V x 1.9158 rad/s
    per V = 23.0 rad/s, 0.667 m/s at the 29 mm wheel): ``top / max_i |W e_j / r|_i`` for each axis
    ``e_j`` (``robot.kinematics.inverse_kinematics``)."""
    top = motor.supply_voltage_v * motor.gain_rad_s_per_v
    per_unit = np.abs(inverse_kinematics(np.eye(3), robot)).max(axis=1)
    out: FloatArray = top / per_unit
    return out


def _wrap(theta: float) -> float:
    return (theta + math.pi) % (2.0 * math.pi) - math.pi


class CourseEnv(gym.Env[Observation, FloatArray]):
    """The Omni-ANT on a course (module docstring; docs/gym.md).

    ``course``: a shipped course's name, a course file or a :class:`Course`. ``sensors``: ``"lidar"``,
    ``"radar"`` or ``"fusion"``. ``plant``: ``"ideal"`` or ``"prototype"`` (the imperfect robot).
    ``moving``: the course's moving obstacles. ``planner``, ``overrides`` (``{"SECTION.FIELD":
    value}``) and ``config`` (a parameter file) as ``omniant.run_trial`` takes them; they set the
    simulation (``loop.timeout_s`` the episode's length, ``lidar.*``, ``robot.*``, ...) and the
    controller whose command ``info["controller_twist"]`` holds. ``goal_reward``,
    ``collision_penalty``, ``time_penalty``: :class:`RewardParams`. Each bad argument is a
    :class:`ConfigError` naming it, raised here.

    ``reset(seed=s)`` starts the trial of seed ``s`` (that of ``omniant run --seed s``: the plant's
    imperfections, LIDAR noise, RADAR draws); ``reset()`` with no seed draws the next trial's seed
    from the environment's generator (seeded by the last seed given, else from the OS, as Gymnasium
    does). ``info``: ``t`` (s), ``pose_true`` (3,) ground truth, ``controller_twist`` (3,),
    ``min_distance_m`` (smallest centre-to-surface distance so far), ``end_reason`` (None, ``"goal"``,
    ``"collision"`` or ``"timeout"``). ``run``: the episode's ``TrialRun`` (``run.trace()`` its
    arrays).
    """

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012 (gymnasium's class attribute)

    def __init__(
        self,
        course: Course | str | Path = "course1",
        *,
        sensors: SensorSet | str = "lidar",
        plant: str = "ideal",
        moving: bool = False,
        planner: str | None = None,
        overrides: Mapping[str, Any] | None = None,
        config: str | Path | None = None,
        goal_reward: float = 10.0,
        collision_penalty: float = 10.0,
        time_penalty: float = 0.0,
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None:
            raise ConfigError("render_mode", f"this environment draws nothing, got {quote(render_mode)}")
        self.course, self.sensors, _, layers = checked_trial_args(
            course, sensors=sensors, seed=0, plant=plant, planner=planner, moving=moving,
            overrides=overrides, config=config,
        )  # fmt: skip
        try:
            self.reward_params = RewardParams(goal_reward, collision_penalty, time_penalty)
        except ConfigError as e:
            raise ConfigError(e.where.removeprefix("RewardParams."), e.message) from None
        self.moving, self.plant = moving, plant
        self.trial_config = cfg = resolve_config(self.course, plant, layers)
        lim = action_limits(cfg.robot, cfg.motor)
        self._action_box = spaces.Box(-lim, lim, (3,), np.float64)
        self.action_space = self._action_box
        obs: dict[str, spaces.Space[Any]] = {}
        if self.sensors.uses_lidar:
            n = cfg.lidar.last_step - cfg.lidar.first_step + 1
            obs["scan"] = spaces.Box(0.0, cfg.lidar.usable_range_m, (n,), np.float64)
        if self.sensors.uses_radar:
            m = cfg.radar.max_points
            low = np.tile(np.array([-np.inf, -np.inf, -np.inf, 0.0]), (m, 1))
            high = np.tile(np.array([np.inf, np.inf, np.inf, 1.0]), (m, 1))
            obs["radar"] = spaces.Box(low, high, dtype=np.float64)
        obs["pose"] = spaces.Box(
            np.array([-np.inf, -np.inf, -math.pi]), np.array([np.inf, np.inf, math.pi]), dtype=np.float64
        )
        obs["waypoint"] = spaces.Box(-np.inf, np.inf, (2,), np.float64)
        self.observation_space = cast("spaces.Space[Observation]", spaces.Dict(obs))
        self._run: TrialRun | None = None
        self._record: CycleRecord | None = None

    @property
    def run(self) -> TrialRun:
        """The episode's trial run (after :meth:`reset`)."""
        if self._run is None:
            raise ResetNeeded("call reset() before using the environment")
        return self._run

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Observation, dict[str, Any]]:
        """A new episode: the trial of ``seed`` (or of the next seed of the environment's generator)
        from the course's start; its first observation and info. ``options``: none are taken."""
        if options:
            raise ConfigError("reset: options", f"this environment takes none, got {sorted(options)}")
        trial_seed = check_seed(seed, "reset: seed") if seed is not None else None
        super().reset(seed=seed)
        if trial_seed is None:
            trial_seed = int(self.np_random.integers(0, 2**63 - 1))
        run = TrialRun(
            self.course, self.trial_config, moving=self.moving, seed=trial_seed, sensors=self.sensors,
            observer=self._observe,
        )  # fmt: skip
        run.controller_ends = False
        self._run = run
        run.sense()
        return self._observation(), self._info()

    def step(self, action: FloatArray) -> tuple[Observation, SupportsFloat, bool, bool, dict[str, Any]]:
        """Hold ``action`` (clipped to the action space) for one control period; the next
        observation, the reward, terminated (goal or collision), truncated (timeout), info."""
        run = self.run
        if run.end is not None:
            raise ResetNeeded(f"the episode ended ({run.end}); call reset()")
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (3,) or not np.isfinite(a).all():
            raise ValueError(f"action: expected a finite [vx, vy, omega] of shape (3,), got {a!r}")
        box = self._action_box
        a = np.clip(a, box.low, box.high)
        est0, goal0 = self._estimate(), run.controller.follower.active_waypoint.copy()
        run.actuate(inverse_kinematics(a, self.trial_config.robot))
        if run.end is None and run.k >= run.n_steps:
            run.end = "timeout"  # as TrialRun.step ends it; one more sense for the last observation
        run.sense()
        end = cast("EndReason | None", run.end)  # sense() may have set it
        est = self._estimate()
        p = self.reward_params
        reward = math.hypot(*(goal0 - est0[:2])) - math.hypot(*(goal0 - est[:2])) - p.time_penalty
        if end == "goal":
            reward += p.goal_reward
        elif end == "collision":
            reward -= p.collision_penalty
        return self._observation(), reward, end in ("goal", "collision"), end == "timeout", self._info()

    def _observe(self, record: CycleRecord) -> None:
        self._record = record

    def _estimate(self) -> FloatArray:
        assert self._record is not None
        return np.asarray(self._record.output.pose_estimate, dtype=np.float64)

    def _observation(self) -> Observation:
        rec, cfg = self._record, self.trial_config
        assert rec is not None
        est = self._estimate()
        x, y, th = float(est[0]), float(est[1]), float(est[2])
        obs: Observation = {}
        if self.sensors.uses_lidar:
            usable = cfg.lidar.usable_range_m
            assert rec.scan is not None  # withheld only by a protective stop, which needs a fault
            r = np.asarray(rec.scan.ranges, dtype=np.float64)
            obs["scan"] = np.where(np.isfinite(r), np.clip(r, 0.0, usable), usable)
        if self.sensors.uses_radar:
            m = cfg.radar.max_points
            pts = np.zeros((m, 4))
            cloud = rec.cloud
            if cloud is not None:
                k = min(len(cloud), m)
                pts[:k, :2] = cloud.points[:k, :2]
                pts[:k, 2] = cloud.doppler[:k]
                pts[:k, 3] = 1.0
            obs["radar"] = pts
        obs["pose"] = np.array([x, y, _wrap(th)])
        wx, wy = self.run.controller.follower.active_waypoint
        dx, dy = float(wx) - x, float(wy) - y
        c, s = math.cos(th), math.sin(th)
        obs["waypoint"] = np.array([c * dx + s * dy, -s * dx + c * dy])
        return obs

    def _info(self) -> dict[str, Any]:
        rec, run = self._record, self.run
        assert rec is not None
        true = rec.true_pose
        return {
            "t": rec.t,
            "pose_true": np.asarray(true if true is not None else np.full(3, np.nan), dtype=np.float64),
            "controller_twist": np.asarray(rec.output.twist, dtype=np.float64).copy(),
            "min_distance_m": run.min_distance_m,
            "end_reason": run.end,
        }
