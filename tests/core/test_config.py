"""Validated parameter overrides: names, types, bounds, nesting, and the messages a user reads."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import pytest

from omniant.core.config import SEED_LIMIT, apply_overrides, check_seed, quote, suggest, to_dict
from omniant.core.errors import ConfigError
from omniant.robot.params import RobotParams


@dataclass(frozen=True, slots=True)
class Inner:
    gain: float = field(default=1.0, metadata={"min": 0.0, "max": 10.0})
    mode: Literal["loop", "bounce"] = "loop"


@dataclass(frozen=True, slots=True)
class Outer:
    inner: Inner = field(default_factory=Inner)
    count: int = 3
    enabled: bool = True
    triple: tuple[float, float, float] = (0.0, 1.0, 2.0)


def test_override_replaces_only_named_fields() -> None:
    p = apply_overrides(RobotParams(), {"wheel_radius_m": 0.03}, "f.yaml: robot")
    assert p.wheel_radius_m == 0.03
    assert p.center_to_wheel_m == RobotParams().center_to_wheel_m


def test_unknown_name_suggests_the_closest() -> None:
    with pytest.raises(ConfigError) as e:
        apply_overrides(RobotParams(), {"wheel_radus_m": 0.03}, "f.yaml: robot")
    msg = str(e.value)
    assert "f.yaml: robot.wheel_radus_m" in msg
    assert "did you mean 'wheel_radius_m'" in msg


@pytest.mark.parametrize(
    ("overrides", "fragment"),
    [
        ({"count": 2.5}, "expected an integer"),
        ({"count": True}, "expected an integer"),
        ({"enabled": "yes"}, "expected true or false"),
        ({"triple": [1.0, 2.0]}, "expected a list of 3 values"),
        ({"triple": [1.0, "a", 2.0]}, "triple[1]"),
        ({"inner": {"gain": -1.0}}, "below the minimum"),
        ({"inner": {"gain": 11}}, "above the maximum"),
        ({"inner": {"gain": float("nan")}}, "finite"),
        ({"inner": {"mode": "bounse"}}, "did you mean 'bounce'"),
        ({"inner": 3}, "expected a mapping"),
    ],
)
def test_bad_values_are_named(overrides: dict[str, object], fragment: str) -> None:
    with pytest.raises(ConfigError) as e:
        apply_overrides(Outer(), overrides, "cfg.yaml")
    assert fragment in str(e.value)
    assert str(e.value).startswith("cfg.yaml")


def test_nested_override_and_int_to_float() -> None:
    o = apply_overrides(Outer(), {"inner": {"gain": 2}, "triple": [1, 2, 3]}, "")
    assert o.inner.gain == 2.0 and isinstance(o.inner.gain, float)
    assert o.triple == (1.0, 2.0, 3.0)
    assert to_dict(o) == {
        "inner": {"gain": 2.0, "mode": "loop"},
        "count": 3,
        "enabled": True,
        "triple": [1.0, 2.0, 3.0],
    }


def test_suggest_returns_nothing_for_unrelated_names() -> None:
    assert suggest("zzzz", ["radius", "center"]) == ""
    assert "radius" in suggest("radious", ["radius", "center"])


def test_huge_numbers_are_named_not_overflowed() -> None:
    with pytest.raises(ConfigError, match=r"^cfg\.yaml\.inner\.gain: expected a finite number, got 9{40}"):
        apply_overrides(Outer(), {"inner": {"gain": int("9" * 400)}}, "cfg.yaml")
    with pytest.raises(ConfigError) as e:
        apply_overrides(Outer(), {"count": int("9" * 400)}, "cfg.yaml")
    msg = str(e.value)
    assert msg.startswith("cfg.yaml.count: 9999") and "(400 characters) is out of range" in msg
    assert len(msg) <= 130  # the value is quoted short, on one line


def test_quote_shortens_long_values() -> None:
    assert quote(1.5) == "1.5" and quote("ab") == "'ab'"
    q = quote(list(range(1000)))
    assert q.startswith("[0, 1, 2") and q.endswith("998, 999] (4890 characters)") and len(q) < 80


@pytest.mark.parametrize("seed", [0, 7, SEED_LIMIT - 1])
def test_seeds_in_range_are_accepted(seed: int) -> None:
    assert check_seed(seed) == seed


@pytest.mark.parametrize(
    ("seed", "fragment"),
    [
        (-1, "--seed: a seed must be an integer in [0, 2**63), got -1"),
        (SEED_LIMIT, "--seed: a seed must be an integer in [0, 2**63), got 9223372036854775808"),
        (int("9" * 400), "--seed: a seed must be an integer in [0, 2**63), got 99999"),
        (True, "--seed: expected an integer seed, got True"),
        (1.0, "--seed: expected an integer seed, got 1.0"),
    ],
)
def test_bad_seeds_are_config_errors(seed: object, fragment: str) -> None:
    with pytest.raises(ConfigError) as e:
        check_seed(seed)
    assert str(e.value).startswith(fragment)
