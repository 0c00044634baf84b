"""Edges of validated overrides the main tests leave open: optional and union types, the exact
words for a value outside a Literal, order checks at equality, relation errors renamed to where."""

from __future__ import annotations

import dataclasses
import typing
from dataclasses import dataclass, field
from typing import Literal

import pytest

from omniant.core.config import apply_overrides, check_order, field_error, suggest
from omniant.core.errors import ConfigError


@dataclass(frozen=True, slots=True)
class Knobs:
    limit: float | None = None
    cap: typing.Optional[int] = None  # noqa: UP045 - the typing.Union spelling, checked on purpose
    key: int | str = 0
    mode: Literal["loop", "bounce"] = "loop"


def test_optional_fields_take_none_or_a_value_of_their_type() -> None:
    k = apply_overrides(Knobs(limit=2.0, cap=3), {"limit": None, "cap": None}, "f.yaml: knobs")
    assert (k.limit, k.cap) == (None, None)
    k = apply_overrides(Knobs(), {"limit": 3, "cap": 4}, "f.yaml: knobs")
    assert k.limit == 3.0 and type(k.limit) is float and k.cap == 4
    with pytest.raises(ConfigError) as e:
        apply_overrides(Knobs(), {"limit": "high"}, "f.yaml: knobs")
    assert (e.value.where, e.value.message) == ("f.yaml: knobs.limit", "expected a number, got 'high'")
    with pytest.raises(ConfigError) as e:
        apply_overrides(Knobs(), {"cap": 1.5}, "f.yaml: knobs")
    assert (e.value.where, e.value.message) == ("f.yaml: knobs.cap", "expected an integer, got 1.5")


def test_a_union_tries_each_type_in_turn_and_reports_every_reason() -> None:
    assert apply_overrides(Knobs(), {"key": 7}).key == 7
    assert apply_overrides(Knobs(), {"key": "seven"}).key == "seven"
    with pytest.raises(ConfigError) as e:
        apply_overrides(Knobs(), {"key": 2.5}, "--set")
    assert (e.value.where, e.value.message) == (
        "--set.key",
        "expected an integer, got 2.5; expected a string, got 2.5",
    )
    with pytest.raises(
        ConfigError, match=r"^--set\.key: expected an integer, got None; expected a string, got None$"
    ):
        apply_overrides(Knobs(), {"key": None}, "--set")  # None is not a member of int | str


def test_a_value_outside_a_literal_lists_the_choices_and_suggests_one() -> None:
    with pytest.raises(ConfigError) as e:
        apply_overrides(Knobs(), {"mode": "bounse"}, "f.yaml: knobs")
    assert e.value.message == "'bounse' is not one of 'loop', 'bounce' (did you mean 'bounce'?)"
    with pytest.raises(ConfigError) as e:
        apply_overrides(Knobs(), {"mode": 3}, "f.yaml: knobs")
    assert e.value.message == "3 is not one of 'loop', 'bounce'"  # no suggestion for a number
    assert suggest("lop", ["loop", "bounce", "lap"]) == " (did you mean 'loop'?)"
    assert suggest("xyz", ["loop", "bounce"]) == ""


@dataclass(frozen=True, slots=True)
class Band:
    low: float = 0.0
    high: float = 1.0
    strict: bool = False

    def __post_init__(self) -> None:
        check_order(self, "low", "high", strict=self.strict)


def test_order_checks_at_equality() -> None:
    assert Band(low=1.0, high=1.0).low == 1.0  # "at most": equal is fine
    with pytest.raises(ConfigError) as e:
        Band(low=1.5, high=1.0)
    assert (e.value.where, e.value.message) == ("Band.low", "1.5 must be at most high (1.0)")
    with pytest.raises(ConfigError) as e:
        Band(low=1.0, high=1.0, strict=True)
    assert (e.value.where, e.value.message) == ("Band.low", "1.0 must be below high (1.0)")


@dataclass(frozen=True, slots=True)
class Inner:
    gain: float = 1.0

    def __post_init__(self) -> None:
        if self.gain > 5.0:
            raise field_error(self, "gain", f"{self.gain!r} is too much")


@dataclass(frozen=True, slots=True)
class Outer:
    inner: Inner = field(default_factory=Inner)
    ratio: float = 1.0

    def __post_init__(self) -> None:
        if self.ratio > 2.0:  # a relation reported under another name than Outer's fields
            raise ConfigError("the ratio rule", f"ratio {self.ratio!r} over 2")


def test_relation_errors_are_renamed_to_where_they_came_from() -> None:
    with pytest.raises(ConfigError) as e:
        apply_overrides(Outer(), {"inner": {"gain": 6.0}}, "run.yaml: outer")
    assert (e.value.where, e.value.message) == ("run.yaml: outer.inner.gain", "6.0 is too much")
    with pytest.raises(ConfigError) as e:  # not ClassName.field: kept whole, under where
        apply_overrides(Outer(), {"ratio": 3.0}, "run.yaml: outer")
    assert (e.value.where, e.value.message) == ("run.yaml: outer", "the ratio rule: ratio 3.0 over 2")
    with pytest.raises(ConfigError) as e:  # and with no where, the error as raised
        apply_overrides(Outer(), {"ratio": 3.0})
    assert (e.value.where, e.value.message) == ("the ratio rule", "ratio 3.0 over 2")
    assert dataclasses.replace(Outer(), ratio=2.0).ratio == 2.0
