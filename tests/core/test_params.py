"""Every parameter dataclass of the package checks itself when built, with the same checker as ``--set``.

The classes are found by walking the package (every ``*Params`` dataclass and ``TrialConfig``), so a
parameter class added tomorrow is checked by these tests the day it is added.
"""

from __future__ import annotations

import dataclasses
import importlib
import pkgutil
import typing
from typing import Any

import numpy as np
import pytest

import omniant
from omniant.core.config import INT_LIMIT, apply_overrides, check_fields
from omniant.core.errors import ConfigError

EXEMPT = {
    # Assembled by trials.config.control_config from sections that checked themselves; it has no
    # defaults and no bounds of its own (its two floats are LoopParams' heading-hold fields).
    "ControlParams",
}


def _param_classes() -> list[type]:
    found: dict[str, type] = {}
    for info in pkgutil.walk_packages(omniant.__path__, "omniant."):
        if info.name.endswith(".__main__"):  # runs the command line on import
            continue
        try:
            module = importlib.import_module(info.name)
        except ImportError:  # an optional extra (cyclonedds, smbus2) that is not installed
            continue
        for name, obj in vars(module).items():
            if (
                isinstance(obj, type)
                and dataclasses.is_dataclass(obj)
                and obj.__module__.startswith("omniant.")
                and (name.endswith("Params") or name == "TrialConfig")
                and name not in EXEMPT
            ):
                found[f"{obj.__module__}.{name}"] = obj
    return [found[k] for k in sorted(found)]


CLASSES = _param_classes()


def _bounded() -> list[tuple[type, str, str, Any]]:
    """``(class, field, "min"|"max", a value just outside)`` for every bound of every class."""
    out = []
    for cls in CLASSES:
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            is_int = hints[f.name] is int or typing.get_args(hints[f.name])[:1] == (int,)
            for side in ("min", "max"):
                if side not in f.metadata:
                    continue
                bound = f.metadata[side]
                step = 1 if is_int else max(1e-3, abs(bound) * 0.01)
                outside = bound - step if side == "min" else bound + step
                default = getattr(cls(), f.name)
                value = (outside, *default[1:]) if isinstance(default, tuple) else outside
                out.append((cls, f.name, side, value))
    return out


BOUNDED = _bounded()


def test_the_walk_finds_every_known_parameter_class() -> None:
    names = {c.__name__ for c in CLASSES}
    assert names >= {
        "RobotParams", "MotorParams", "PlantParams", "LidarParams", "LoopParams", "RadarParams",
        "DetectionParams", "ClusteringParams", "RadarDetectionParams", "RadarClusteringParams",
        "FusionParams", "AvoidanceParams", "TrialConfig",
    }  # fmt: skip
    assert len(BOUNDED) > 100  # the RADAR alone has 40 bounded fields


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.__name__)
def test_defaults_construct_and_every_class_checks_itself(cls: type) -> None:
    default = cls()
    check_fields(default)  # the defaults satisfy their own bounds
    # a value of the wrong type in the first field is refused by the constructor, named
    first = dataclasses.fields(cls)[0]
    hint = typing.get_type_hints(cls)[first.name]
    refused = "is not one of" if typing.get_origin(hint) is typing.Literal else "expected"
    with pytest.raises(ConfigError, match=rf"^{cls.__name__}\.{first.name}: ") as e:
        cls(**{first.name: "not a value"})
    assert refused in e.value.message


@pytest.mark.parametrize(
    ("cls", "name", "side", "value"),
    BOUNDED,
    ids=[f"{c.__name__}.{n}-{s}" for c, n, s, _ in BOUNDED],
)
def test_a_value_outside_a_bound_is_refused_by_the_constructor_and_by_set(
    cls: type, name: str, side: str, value: Any
) -> None:
    word = "below the minimum" if side == "min" else "above the maximum"
    with pytest.raises(ConfigError) as built:
        cls(**{name: value})
    assert str(built.value).startswith(f"{cls.__name__}.{name}: ") and word in str(built.value)
    with pytest.raises(ConfigError) as overridden:  # the --set path: the same check, its own name
        apply_overrides(cls(), {name: value}, "--set: section")
    assert str(overridden.value) == f"--set: section.{name}: {built.value.message}"


@pytest.mark.parametrize(
    ("kwargs", "fragment"),
    [
        ({"cruise_speed_mps": float("nan")}, "AvoidanceParams.cruise_speed_mps: expected a finite number"),
        ({"cruise_speed_mps": float("inf")}, "AvoidanceParams.cruise_speed_mps: expected a finite number"),
        ({"cruise_speed_mps": 10**400}, "AvoidanceParams.cruise_speed_mps: expected a finite number"),
        ({"n_candidates": True}, "AvoidanceParams.n_candidates: expected an integer, got True"),
        ({"n_candidates": 72.0}, "AvoidanceParams.n_candidates: expected an integer"),
        ({"n_candidates": INT_LIMIT}, "AvoidanceParams.n_candidates: 9223372036854775808 is out of range"),
        ({"cruise_speed_mps": -3.0}, "AvoidanceParams.cruise_speed_mps: -3.0 is below the minimum 0.0"),
    ],
)
def test_avoidance_params_refuse_bad_values(kwargs: dict[str, Any], fragment: str) -> None:
    from omniant.avoidance.params import AvoidanceParams

    with pytest.raises(ConfigError, match="^" + fragment.replace(".", r"\.")):
        AvoidanceParams(**kwargs)


def test_values_are_stored_in_canonical_form() -> None:
    from omniant.avoidance.params import AvoidanceParams
    from omniant.robot.params import RobotParams

    p = AvoidanceParams(cruise_speed_mps=1, n_candidates=np.int64(36))  # type: ignore[arg-type]
    assert type(p.cruise_speed_mps) is float and type(p.n_candidates) is int
    r = RobotParams(wheel_drive_angles_deg=[0, 240, 120])  # type: ignore[arg-type]
    assert r.wheel_drive_angles_deg == (0.0, 240.0, 120.0) and isinstance(r.wheel_drive_angles_deg, tuple)
    assert RobotParams(wheel_radius_m=np.float64(0.03)).wheel_radius_m == 0.03


@pytest.mark.parametrize(
    ("build", "fragment"),
    [
        (lambda: _lidar(first_step=800), "LidarParams.first_step: 800 must be at most last_step"),
        (lambda: _lidar(last_step=100, steps_per_rev=100), "LidarParams.last_step: 100 must be below"),
        (lambda: _lidar(front_step=300, steps_per_rev=300, last_step=200), "LidarParams.front_step"),
        (lambda: _lidar(usable_range_m=0.01), "LidarParams.range_min_m: 0.02 must be below usable_range_m"),
        (lambda: _lidar(usable_range_m=6.0), "LidarParams.usable_range_m: 6.0 must be at most range_max_m"),
        (lambda: _motor(dead_zone_v=12.0), "MotorParams.dead_zone_v: 12.0 must be below supply_voltage_v"),
        (lambda: _motor(a22=1e6), "MotorParams.a11: A = [[a11, a12], [a21, a22]] must be stable"),
        (lambda: _robot(wheel_drive_angles_deg=(0.0, 180.0, 0.0)), "RobotParams.wheel_drive_angles_deg"),
        (lambda: _radar(num_loops=15), "RadarParams.num_loops: must be even"),
        (lambda: _radar(ramp_end_time_us=20.0), "RadarParams.ramp_end_time_us"),
    ],
)
def test_relations_between_fields_are_refused(build: Any, fragment: str) -> None:
    with pytest.raises(ConfigError, match="^" + fragment.replace(".", r"\.").replace("[", r"\[")):
        build()


def _lidar(**kw: Any) -> Any:
    from omniant.sim.params import LidarParams

    return LidarParams(**kw)


def _motor(**kw: Any) -> Any:
    from omniant.sim.params import MotorParams

    return MotorParams(**kw)


def _robot(**kw: Any) -> Any:
    from omniant.robot.params import RobotParams

    return RobotParams(**kw)


def _radar(**kw: Any) -> Any:
    from omniant.sim.radar import RadarParams

    return RadarParams(**kw)


def test_the_trial_configuration_checks_relations_between_sections() -> None:
    from omniant.trials.config import TrialConfig

    base = TrialConfig()
    with pytest.raises(ConfigError, match=r"^--set: loop\.physics_dt_s: 0\.05 s is longer than the control"):
        apply_overrides(base, {"lidar": {"rate_hz": 100.0}, "loop": {"physics_dt_s": 0.05}}, "--set:")
    assert apply_overrides(base, {"lidar": {"rate_hz": 20.0}, "loop": {"physics_dt_s": 0.05}}, "--set:")
    # each offset within its +-30 deg bound, but together with this nominal layout two wheels align
    bad = {
        "robot": {"wheel_drive_angles_deg": [0, 20, 120]},
        "plant": {"wheel_angle_offsets_deg": [0, -20, 0]},
    }
    with pytest.raises(ConfigError, match=r"^--set: plant\.wheel_angle_offsets_deg: .* singular"):
        apply_overrides(base, bad, "--set:")
    with pytest.raises(ConfigError, match=r"^TrialConfig\.robot: expected a RobotParams"):
        TrialConfig(robot=3)  # type: ignore[arg-type]
