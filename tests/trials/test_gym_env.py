"""The Gymnasium environment ``omniant/Course-v0`` (docs/gym.md): registered after ``import omniant``
in either import order without ``import omniant`` importing Gymnasium; Gymnasium's checker and its
synchronous vector environment; the project's controller as a policy gives the trial ``omniant run``
runs, bit for bit (and a nudged policy does not); seeded resets; every argument changes what it
says; the reward's terms, termination and truncation; bad input refused by name."""

from __future__ import annotations

import dataclasses
import math
import os
import subprocess
import sys
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium", reason="gymnasium is not installed (pip install 'omniant[gym]')")

import omniant  # noqa: E402  (registers the id)
from omniant.core.errors import ConfigError  # noqa: E402
from omniant.sim.course import load_course  # noqa: E402
from omniant.trials.gym_env import ENV_ID, CourseEnv, action_limits  # noqa: E402
from omniant.trials.metrics import compute_metrics  # noqa: E402
from omniant.trials.runner import TrialRun  # noqa: E402

CONTROL_ARRAYS = ("t", "pose_true", "pose_est", "cmd_velocity", "feasible", "n_clusters")
PHYSICS_ARRAYS = ("phys_t", "phys_pose", "phys_distance")
SHORT = {"loop.timeout_s": 3.0}
"""30 control cycles: enough for settings and seeds to show."""


def _env(**kw: Any) -> CourseEnv:
    env = gym.make(ENV_ID, **kw)
    return env.unwrapped  # type: ignore[no-any-return]


Policy = Callable[[dict[str, np.ndarray], dict[str, Any]], np.ndarray]


def controller(obs: dict[str, np.ndarray], info: dict[str, Any]) -> np.ndarray:
    """The baseline: the project's own controller's command for the cycle."""
    return np.asarray(info["controller_twist"])


def _episode(env: Any, seed: int, policy: Policy, max_steps: int = 10_000) -> list[tuple[Any, ...]]:
    """``[(obs, reward, terminated, truncated, info), ...]`` from ``reset(seed)`` (reward None) to
    the end or ``max_steps``."""
    obs, info = env.reset(seed=seed)
    out: list[tuple[Any, ...]] = [(obs, None, False, False, info)]
    for _ in range(max_steps):
        obs, r, term, trunc, info = env.step(policy(obs, info))
        out.append((obs, r, term, trunc, info))
        if term or trunc:
            break
    return out


def _same_obs(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> bool:
    return a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)


# ---------------------------------------------------------------------------------------- registry


def _python(code: str) -> str:
    out = subprocess.run(
        [sys.executable, "-c", code], env=dict(os.environ), capture_output=True, text=True, check=True
    )
    return out.stdout.strip()


def test_registered_after_import_omniant_in_either_order() -> None:
    """In a fresh process each way round (the id only, so the processes stay light; ``make`` itself is
    what every other test here calls)."""
    omniant_first = (
        "import sys, omniant\n"
        "print('gymnasium' in sys.modules, 'numpy' in sys.modules)\n"
        "import gymnasium\n"
        "print('exec_module' in vars(gymnasium.__spec__.loader))\n"  # the loader's own method again
        f"print(gymnasium.spec({ENV_ID!r}).entry_point)\n"
        "print('omniant.trials.gym_env' in sys.modules)\n"
    )
    assert _python(omniant_first).splitlines() == [
        "False False",
        "False",
        "omniant.trials.gym_env:CourseEnv",
        "False",
    ]
    gymnasium_first = (
        "import gymnasium\n"
        f"print({ENV_ID!r} in gymnasium.registry)\n"
        "import omniant\n"
        f"print({ENV_ID!r} in gymnasium.registry)\n"
    )
    # without omniant the id is unknown: the registration is what makes it known
    assert _python(gymnasium_first).splitlines() == ["False", "True"]


# ------------------------------------------------------------------------- gymnasium's own checks


@pytest.mark.parametrize("sensors", ["lidar", "radar", "fusion"])
def test_passes_gymnasiums_env_checker(sensors: str) -> None:
    from gymnasium.utils.env_checker import check_env

    env = _env(course="course1", sensors=sensors, moving=True, overrides=SHORT)
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=True)
    # what it says is advice on the spaces (docs/gym.md: physical units, unbounded pose), no failure
    advice = ("symmetric and normalized", "infinity")
    assert all(any(a in str(w.message) for a in advice) for w in seen), [str(w.message) for w in seen]


def test_works_under_the_sync_vector_env() -> None:
    make = lambda: gym.make(ENV_ID, course="course1", sensors="fusion", overrides=SHORT)  # noqa: E731
    vec = gym.vector.SyncVectorEnv([make, make])
    single = _env(course="course1", sensors="fusion", overrides=SHORT)
    obs, info = vec.reset(seed=[4, 5])
    one, one_info = single.reset(seed=5)
    assert obs["scan"].shape == (2, 682) and obs["radar"].shape == (2, 100, 4)
    assert all(np.array_equal(obs[k][1], one[k]) for k in one)
    assert not np.array_equal(obs["scan"][0], obs["scan"][1])  # seeds 4 and 5: other noise
    for _ in range(5):
        actions = np.stack([info["controller_twist"][0], info["controller_twist"][1]])
        obs, rewards, _, _, info = vec.step(actions)
        one, r, *_, one_info = single.step(one_info["controller_twist"])
        assert rewards[1] == r and all(np.array_equal(obs[k][1], one[k]) for k in one)
    vec.close()


# ---------------------------------------------------------------- the controller as the policy


@pytest.fixture(scope="module")
def course1_run() -> omniant.TrialResult:
    """``omniant run course1`` (run_trial is what it calls: tests/test_api.py)."""
    return omniant.run_trial("course1")


def test_the_controller_as_policy_is_the_trial_omniant_run_runs(course1_run: omniant.TrialResult) -> None:
    env = _env(course="course1", sensors="lidar")
    steps = _episode(env, 0, controller)
    *_, (obs, reward, terminated, truncated, info) = steps
    trial = course1_run.trace
    assert (
        (terminated, truncated, info["end_reason"])
        == (True, False, "goal")
        == (True, False, trial.end_reason)
    )
    assert len(steps) - 1 == trial.t.shape[0] - 1 == 159  # a step per cycle but the last (the goal's)
    assert math.isclose(info["t"], course1_run.metrics["time_s"])
    trace = env.run.trace()
    for name in (*CONTROL_ARRAYS, *PHYSICS_ARRAYS):
        assert np.array_equal(getattr(trace, name), getattr(trial, name)), name
    goal = np.asarray(env.course.waypoints)[-1]
    metrics = compute_metrics(trace, env.trial_config.robot.body_radius_m, goal)
    timing = {k for k in metrics if "cycle" in k}
    assert {k: v for k, v in metrics.items() if k not in timing} == {
        k: course1_run.metrics[k] for k in metrics if k not in timing
    }
    # the rewards: progress by the odometry's estimate telescopes to the distance covered, + the goal's
    d0 = math.hypot(*(goal - steps[0][0]["pose"][:2]))
    d1 = math.hypot(*(goal - obs["pose"][:2]))
    assert math.isclose(sum(s[1] for s in steps[1:]), d0 - d1 + 10.0, abs_tol=1e-9)
    assert reward > 10.0 - 0.1


def test_a_nudged_policy_is_not_that_trial(course1_run: omniant.TrialResult) -> None:
    """The comparison above can fail: 1 mm/s more forward speed is another path."""
    env = _env(course="course1", sensors="lidar", overrides={"loop.timeout_s": 5.0})
    _episode(env, 0, lambda o, i: controller(o, i) + np.array([0.001, 0.0, 0.0]))
    n = env.run.trace().phys_pose.shape[0]
    assert not np.array_equal(env.run.trace().phys_pose, course1_run.trace.phys_pose[:n])


def _doubting(run: TrialRun, *, unreachable: bool) -> TrialRun:
    """``run`` whose controller finds no feasible motion (and, if ``unreachable``, gives its goal up)
    from now on, every cycle."""
    step = run.controller.step

    def doubting(*args: Any) -> Any:
        out = step(*args)
        decision = dataclasses.replace(out.decision, feasible=False)
        return dataclasses.replace(out, decision=decision, goal_unreachable=unreachable)

    run.controller.step = doubting
    return run


def test_the_controllers_own_ends_do_not_end_an_episode() -> None:
    """A trial ends when its controller finds no feasible motion for ``loop.stuck_timeout_s``
    (stalled) or gives its goal up; an episode goes on (the agent chooses), here to its timeout."""
    over = {"loop.timeout_s": 3.0, "loop.stuck_timeout_s": 0.5}
    env = _env(overrides=over)
    course, config = env.course, env.trial_config
    stalled = _doubting(TrialRun(course, config, moving=False, seed=0), unreachable=False).run()
    assert stalled.end_reason == "stalled" and stalled.end_time_s == pytest.approx(0.5)
    given_up = _doubting(TrialRun(course, config, moving=False, seed=0), unreachable=True).run()
    assert given_up.end_reason == "goal_unreachable" and given_up.end_time_s == 0.0
    env.reset(seed=0)
    _doubting(env.run, unreachable=True)
    steps = [env.step(np.array([0.1, 0.0, 0.0])) for _ in range(30)]
    assert [s[3] for s in steps] == [False] * 29 + [True] and not any(s[2] for s in steps)
    assert steps[-1][4]["end_reason"] == "timeout"


# ---------------------------------------------------------------------------------------- seeds


def test_a_seeded_reset_gives_the_same_episode() -> None:
    env = _env(course="course1", sensors="fusion", plant="prototype", overrides=SHORT)
    actions = np.random.default_rng(7).uniform(-0.3, 0.3, (30, 3))

    def fixed(it: Any) -> Policy:
        return lambda o, i: next(it)

    a = _episode(env, 11, fixed(iter(actions)))
    b = _episode(env, 11, fixed(iter(actions)))
    c = _episode(env, 12, fixed(iter(actions)))
    assert len(a) == len(b) == 31 and a[-1][3]  # truncated at 3 s
    for x, y in zip(a, b, strict=True):
        assert _same_obs(x[0], y[0]) and x[1] == y[1] and np.array_equal(x[4]["pose_true"], y[4]["pose_true"])
    assert not np.array_equal(a[0][0]["scan"], c[0][0]["scan"])  # another seed: other LIDAR noise
    assert not np.array_equal(a[-1][4]["pose_true"], c[-1][4]["pose_true"])  # and other slip


def test_an_unseeded_reset_follows_the_last_seed() -> None:
    one, two = _env(overrides=SHORT), _env(overrides=SHORT)
    first = one.reset(seed=5)[0]
    assert _same_obs(first, two.reset(seed=5)[0])
    nxt = one.reset()[0]
    assert _same_obs(nxt, two.reset()[0])  # the next seed is drawn from the seeded generator
    assert not _same_obs(nxt, first)


# ------------------------------------------------------------------------- spaces and settings


def test_the_observation_is_what_the_sensors_and_odometry_give() -> None:
    env = _env(course="course1", sensors="lidar")
    obs, _ = env.reset(seed=0)
    usable = env.trial_config.lidar.usable_range_m
    raw = env._record.scan.ranges  # the scan the controller saw this cycle
    far = ~np.isfinite(raw)
    assert far.any() and np.all(obs["scan"][far] == usable)
    assert np.array_equal(obs["scan"][~far], np.clip(raw[~far], 0.0, usable))
    assert np.array_equal(obs["pose"], [0.0, 0.0, 0.0])  # course1 starts at the origin, facing +x
    assert np.array_equal(obs["waypoint"], [4.0, 0.0])  # its waypoint, 4 m ahead
    # turning on the spot by +pi/2: the waypoint then lies to the robot's right (-y)
    for _ in range(30):
        obs, *_ = env.step(np.array([0.0, 0.0, 0.5 if obs["pose"][2] < math.pi / 2 - 0.03 else 0.0]))
    th = obs["pose"][2]
    assert abs(th - math.pi / 2) < 0.15
    x, y = obs["pose"][:2]
    c, s = math.cos(th), math.sin(th)
    assert np.allclose(obs["waypoint"], [c * (4 - x) + s * (0 - y), -s * (4 - x) + c * (0 - y)])
    assert obs["waypoint"][1] < -3.5


def test_each_sensor_set_observes_its_sensors() -> None:
    keys = {s: sorted(_env(sensors=s).observation_space.spaces) for s in ("lidar", "radar", "fusion")}
    assert keys == {
        "lidar": ["pose", "scan", "waypoint"],
        "radar": ["pose", "radar", "waypoint"],
        "fusion": ["pose", "radar", "scan", "waypoint"],
    }
    obs, _ = _env(course="course2", sensors="radar").reset(seed=0)
    pts = obs["radar"]
    n = int(pts[:, 3].sum())
    assert 0 < n < 100 and np.all(pts[n:] == 0.0) and np.all(pts[:n, 3] == 1.0)


def test_the_action_box_is_the_motors_top_speed_and_clips() -> None:
    env = _env()
    lim = action_limits(env.trial_config.robot, env.trial_config.motor)
    assert np.allclose(lim, [0.6667, 0.7698, 6.667], atol=1e-3)  # 12 V x 1.9158 rad/s/V x 29 mm
    assert np.array_equal(env.action_space.high, lim) and np.array_equal(env.action_space.low, -lim)
    wide = _env(overrides={"robot.wheel_radius_m": 0.058})
    assert np.allclose(wide.action_space.high, 2 * lim)  # a wheel twice as big, twice as fast
    over = _episode(env, 0, lambda o, i: np.array([5.0, -5.0, 50.0]), max_steps=5)
    at = _episode(env, 0, lambda o, i: np.array([lim[0], -lim[1], lim[2]]), max_steps=5)
    assert all(_same_obs(a[0], b[0]) for a, b in zip(over, at, strict=True))


@pytest.mark.parametrize(
    ("changed", "differs"),
    [
        ({"course": "course2"}, "scan"),
        ({"plant": "prototype"}, "pose_true"),
        ({"moving": True}, "scan"),
        ({"planner": "thesis"}, "controller_twist"),
        ({"overrides": {"lidar.usable_range_m": 2.0}}, "scan"),
    ],
)
def test_each_setting_changes_the_episode(changed: dict[str, Any], differs: str) -> None:
    """The same actions for 30 steps; ``differs`` (an observation or info key) is not the same."""
    base = {"course": "course1", "overrides": SHORT, "planner": "omniant"}
    over = dict(changed.get("overrides", {}))
    a = _episode(_env(**base), 0, lambda o, i: np.array([0.15, 0.05, 0.1]))
    b = _episode(
        _env(**{**base, **changed, "overrides": {**SHORT, **over}}),
        0,
        lambda o, i: np.array([0.15, 0.05, 0.1]),
    )
    assert len(a) == len(b) == 31
    got = [(x[0] | x[4]).get(differs) for x in a], [(x[0] | x[4]).get(differs) for x in b]
    assert not all(np.array_equal(x, y) for x, y in zip(*got, strict=True))


def test_the_timeout_truncates_from_overrides_or_a_file(tmp_path: Path) -> None:
    steps = _episode(_env(overrides={"loop.timeout_s": 1.0}), 0, lambda o, i: np.zeros(3))
    assert len(steps) - 1 == 10 and steps[-1][3] and not steps[-1][2]
    assert steps[-1][4]["end_reason"] == "timeout" and math.isclose(steps[-1][4]["t"], 1.0)
    (tmp_path / "p.yaml").write_text("loop:\n  timeout_s: 0.5\n")
    steps = _episode(_env(config=tmp_path / "p.yaml"), 0, lambda o, i: np.zeros(3))
    assert len(steps) - 1 == 5 and steps[-1][3]


# ------------------------------------------------------------------------------------- rewards


def _near_goal() -> Any:
    """course1 with its waypoint 0.3 m ahead: reached in a few steps."""
    return dataclasses.replace(load_course("course1"), waypoints=np.array([[0.3, 0.0]]))


def test_the_goal_terminates_with_its_reward() -> None:
    ahead = lambda o, i: np.array([0.3, 0.0, 0.0])  # noqa: E731
    a = _episode(_env(course=_near_goal()), 0, ahead)
    b = _episode(_env(course=_near_goal(), goal_reward=2.5, time_penalty=0.01), 0, ahead)
    assert a[-1][2] and not a[-1][3] and a[-1][4]["end_reason"] == "goal" and len(a) == len(b) < 15
    assert all(x[1] - y[1] == pytest.approx(0.01, abs=1e-12) for x, y in zip(a[1:-1], b[1:-1], strict=True))
    assert a[-1][1] - b[-1][1] == pytest.approx(7.5 + 0.01, abs=1e-12)
    assert sum(x[1] for x in a[1:]) == pytest.approx(
        math.hypot(*(np.array([0.3, 0.0]) - a[0][0]["pose"][:2]))
        - math.hypot(*(np.array([0.3, 0.0]) - a[-1][0]["pose"][:2]))
        + 10.0
    )


def test_a_collision_terminates_with_its_penalty() -> None:
    ram = lambda o, i: np.array([0.6, 0.0, 0.0])  # noqa: E731  (straight at course1's first obstacle)
    a = _episode(_env(), 0, ram)
    b = _episode(_env(collision_penalty=1.0), 0, ram)
    end = a[-1]
    assert end[2] and not end[3] and end[4]["end_reason"] == "collision"
    assert end[4]["min_distance_m"] < _env().trial_config.robot.body_radius_m
    assert end[1] - b[-1][1] == pytest.approx(-9.0, abs=1e-12)
    with pytest.raises(gym.error.ResetNeeded, match=r"call reset\(\) before"):
        _env().step(np.zeros(3))  # never reset
    env = _env()
    _episode(env, 0, ram)
    with pytest.raises(gym.error.ResetNeeded, match=r"ended \(collision\)"):
        env.step(np.zeros(3))


# ------------------------------------------------------------------------------------ bad input


@pytest.mark.parametrize(
    ("kw", "message"),
    [
        ({"course": "cours1"}, "load_course: unknown course 'cours1' (did you mean 'course1'?)"),
        ({"sensors": "lidr"}, "sensors: unknown sensor set 'lidr'"),
        ({"plant": "protoype"}, "plant: unknown plant preset 'protoype' (did you mean 'prototype'?)"),
        ({"planner": "thesys"}, "planner: unknown planner 'thesys'"),
        ({"overrides": {"loop.timeout_s": -1.0}}, "overrides: loop.timeout_s: -1.0 is below the minimum 0.1"),
        ({"goal_reward": -1.0}, "goal_reward: -1.0 is below the minimum 0"),
        ({"time_penalty": math.nan}, "time_penalty:"),
        ({"render_mode": "human"}, "render_mode: this environment draws nothing, got 'human'"),
    ],
)
def test_a_bad_argument_is_one_line_naming_it(kw: dict[str, Any], message: str) -> None:
    with pytest.raises(ConfigError) as info:
        CourseEnv(**kw)
    assert str(info.value).startswith(message) and "\n" not in str(info.value)


def test_without_gymnasium_the_module_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    import importlib

    monkeypatch.setitem(sys.modules, "gymnasium", None)  # makes `import gymnasium` raise ImportError
    monkeypatch.delitem(sys.modules, "omniant.trials.gym_env")
    with pytest.raises(
        ModuleNotFoundError, match=r"needs gymnasium .*: pip install 'omniant\[gym\]'"
    ) as info:
        importlib.import_module("omniant.trials.gym_env")
    assert "\n" not in str(info.value)


def test_bad_actions_seeds_and_options_are_refused() -> None:
    env = _env(overrides=SHORT)
    with pytest.raises(ConfigError, match="reset: seed"):
        env.reset(seed=-1)
    with pytest.raises(ConfigError, match=r"reset: options: this environment takes none, got \['goal'\]"):
        env.reset(options={"goal": 1})
    env.reset(seed=0)
    for bad in (np.zeros(2), np.array([0.1, math.nan, 0.0])):
        with pytest.raises(ValueError, match=r"action: expected a finite \[vx, vy, omega\]"):
            env.step(bad)
