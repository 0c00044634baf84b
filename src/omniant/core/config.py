"""Frozen parameter objects: one checker for their fields, and validated overrides.

Every tunable part of omniant (robot, motor, plant, sensors, perception, avoidance, loop) is a
frozen dataclass with documented defaults. Each calls :func:`check_fields` from its
``__post_init__``, so no parameter object exists with a value of the wrong type or outside its
bounds, however it was built (code, a course file, ``--set``). A course or config file overrides a
subset of fields by name; ``apply_overrides`` checks every name (unknown ones get a "did you mean")
and every value with the same :func:`check_value`, and names the file and field of anything wrong.

Field metadata may carry ``min`` / ``max`` (inclusive bounds, applied to every element of a tuple)
and ``doc`` (one line, shown in errors and docs), e.g. ``field(default=0.029, metadata={"min": 0.0,
"doc": "..."})``. Whatever the bounds, a ``float`` field holds a finite float (an integer is
converted), an ``int`` field an integer (not a bool) within a signed 64-bit range, a ``bool`` field
``True`` or ``False``. Relations between fields (a minimum not above a maximum) are checked after
``check_fields`` in the class's ``__post_init__`` with :func:`check_order` or :func:`field_error`.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import numbers
import types
import typing
from collections.abc import Mapping
from typing import Any, TypeVar

from omniant.core.errors import ConfigError

T = TypeVar("T")

INT_LIMIT = 2**63
"""Integer parameters lie in ``[-INT_LIMIT, INT_LIMIT)``: a signed 64-bit integer, what numpy
arrays, JSON readers of int64 and ROS 2 parameters hold."""

SEED_LIMIT = 2**63
"""Seeds lie in ``[0, SEED_LIMIT)``. numpy's ``SeedSequence`` takes any non-negative integer; the
bound keeps a seed an int64 in every ``result.json``, CSV and recording that carries it."""


def suggest(name: str, choices: typing.Iterable[str]) -> str:
    """Return ``" (did you mean 'x'?)"`` for the closest of ``choices``, or ``""``."""
    close = difflib.get_close_matches(name, list(choices), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def quote(value: Any, limit: int = 60) -> str:
    """``repr(value)``, shortened to about ``limit`` characters (a 400-digit number stays one short line)."""
    try:
        text = repr(value)
    except ValueError:  # an int too long for repr (sys.int_info.str_digits_check_threshold)
        return f"<an integer of about {int(value.bit_length() * 0.30103)} digits>"
    if len(text) <= limit:
        return text
    return f"{text[: limit - 20]}...{text[-12:]} ({len(text)} characters)"


def _join(where: str, name: str) -> str:
    if not where:
        return name
    return f"{where}.{name}" if not where.endswith(":") else f"{where} {name}"


def _coerce(value: Any, hint: Any, where: str) -> Any:
    """Check ``value`` against the type ``hint`` and return it in canonical form."""
    origin = typing.get_origin(hint)
    if origin is typing.Union or origin is types.UnionType:
        args = typing.get_args(hint)
        if value is None and type(None) in args:
            return None
        errors = []
        for a in args:
            if a is type(None):
                continue
            try:
                return _coerce(value, a, where)
            except ConfigError as e:
                errors.append(e.message)
        raise ConfigError(where, "; ".join(errors))
    if origin is typing.Literal:
        allowed = typing.get_args(hint)
        if value not in allowed:
            raise ConfigError(
                where,
                f"{quote(value)} is not one of {', '.join(repr(a) for a in allowed)}"
                + (suggest(str(value), [str(a) for a in allowed]) if isinstance(value, str) else ""),
            )
        return value
    if origin is tuple:
        args = typing.get_args(hint)
        if not isinstance(value, list | tuple):
            raise ConfigError(where, f"expected a list, got {quote(value)}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(v, args[0], f"{where}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise ConfigError(where, f"expected a list of {len(args)} values, got {len(value)}")
        return tuple(_coerce(v, a, f"{where}[{i}]") for i, (v, a) in enumerate(zip(value, args, strict=True)))
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(where, f"expected true or false, got {quote(value)}")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, numbers.Integral):
            raise ConfigError(where, f"expected an integer, got {quote(value)}")
        i = int(value)
        if not -INT_LIMIT <= i < INT_LIMIT:
            raise ConfigError(where, f"{quote(i)} is out of range (a signed 64-bit integer)")
        return i
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise ConfigError(where, f"expected a number, got {quote(value)}")
        try:
            v = float(value)
        except OverflowError:
            raise ConfigError(where, f"expected a finite number, got {quote(value)} (too large)") from None
        if not math.isfinite(v):
            raise ConfigError(where, f"expected a finite number, got {quote(value)}")
        return v
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(where, f"expected a string, got {quote(value)}")
        return value
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        if not isinstance(value, hint):
            raise ConfigError(where, f"expected a {hint.__name__}, got {quote(value)}")
        return value
    raise ConfigError(where, f"unsupported parameter type {hint!r}")  # pragma: no cover


def check_value(value: Any, hint: Any, metadata: Mapping[str, Any], where: str) -> Any:
    """``value`` checked against a field's type ``hint`` and its ``min``/``max`` metadata, in canonical
    form (an int for a float field becomes a float, a list for a tuple field a tuple).

    Raises ``ConfigError`` at ``where`` for a wrong type, a non-finite float, an integer beyond 64
    bits, or a number outside the bounds. The one check behind ``check_fields`` and ``apply_overrides``.
    """
    t = type(value)  # a fast path for the canonical values every default and most overrides are
    canonical = (
        (hint is float and t is float and math.isfinite(value))
        or (hint is int and t is int and -INT_LIMIT <= value < INT_LIMIT)
        or (hint is bool and t is bool)
    )
    v = value if canonical else _coerce(value, hint, where)
    lo, hi = metadata.get("min"), metadata.get("max")
    if lo is None and hi is None:
        return v
    for item in v if isinstance(v, tuple) else (v,):
        if isinstance(item, int | float) and not isinstance(item, bool):
            if lo is not None and item < lo:
                raise ConfigError(where, f"{quote(item)} is below the minimum {lo!r}")
            if hi is not None and item > hi:
                raise ConfigError(where, f"{quote(item)} is above the maximum {hi!r}")
    return v


_FIELDS: dict[type, tuple[tuple[dataclasses.Field[Any], Any], ...]] = {}


def _fields_and_hints(cls: type) -> tuple[tuple[dataclasses.Field[Any], Any], ...]:
    """``(field, resolved type hint)`` of every field of the dataclass ``cls`` (cached per class)."""
    out = _FIELDS.get(cls)
    if out is None:
        hints = typing.get_type_hints(cls)
        out = _FIELDS[cls] = tuple((f, hints[f.name]) for f in dataclasses.fields(cls))
    return out


def check_fields(obj: Any) -> None:
    """Check every field of the parameter dataclass ``obj``; call it from ``__post_init__``.

    Each value goes through :func:`check_value` (type, finiteness, ``min``/``max``), named
    ``ClassName.field`` in the error; values are stored in canonical form (``1`` in a float field
    becomes ``1.0``), so a parameter object holds exactly what ``to_dict`` saves.
    """
    prefix = type(obj).__name__
    for f, hint in _fields_and_hints(type(obj)):
        value = getattr(obj, f.name)
        v = check_value(value, hint, f.metadata, prefix + "." + f.name)
        if v is not value:
            object.__setattr__(obj, f.name, v)  # frozen: canonical form, set once at construction


def field_error(obj: Any, name: str, message: str) -> ConfigError:
    """The ``ConfigError`` of a relation between fields, named ``ClassName.name``."""
    return ConfigError(f"{type(obj).__name__}.{name}", message)


def check_order(obj: Any, low: str, high: str, *, strict: bool = False) -> None:
    """Require ``obj.low <= obj.high`` (``<`` if ``strict``); the error names ``low``."""
    a, b = getattr(obj, low), getattr(obj, high)
    if a > b or (strict and a == b):
        raise field_error(obj, low, f"{a!r} must be {'below' if strict else 'at most'} {high} ({b!r})")


def _relabel(e: ConfigError, cls: type, where: str) -> ConfigError:
    """An error raised by ``cls.__post_init__`` (``ClassName.field: ...``) renamed to ``where``."""
    prefix = f"{cls.__name__}."
    if e.where.startswith(prefix):
        return ConfigError(_join(where, e.where[len(prefix) :]), e.message)
    return ConfigError(where, str(e)) if where else e


def apply_overrides(base: T, overrides: Mapping[str, Any] | None, where: str = "") -> T:
    """Return a copy of the frozen dataclass ``base`` with ``overrides`` applied and validated.

    Raises ``ConfigError`` naming ``where`` and the field for an unknown name (with a suggestion),
    a value of the wrong type, a value outside the field's ``min``/``max`` metadata, or a relation
    between fields the class's ``__post_init__`` rejects.
    """
    if not dataclasses.is_dataclass(base) or isinstance(base, type):
        raise TypeError("apply_overrides needs a dataclass instance")
    if overrides is None:
        return base
    if not isinstance(overrides, Mapping):
        raise ConfigError(where, f"expected a mapping of parameter names to values, got {quote(overrides)}")
    fields = {f.name: (f, hint) for f, hint in _fields_and_hints(type(base))}
    changes: dict[str, Any] = {}
    for name, value in overrides.items():
        fwhere = _join(where, str(name))
        if name not in fields:
            raise ConfigError(
                fwhere, f"unknown parameter {quote(name)}{suggest(str(name), fields)}; "
                f"known: {', '.join(sorted(fields))}"
            )
        f, hint = fields[name]
        current = getattr(base, name)
        if dataclasses.is_dataclass(current) and not isinstance(current, type):
            changes[name] = apply_overrides(current, value, fwhere)
            continue
        changes[name] = check_value(value, hint, f.metadata, fwhere)
    try:
        return dataclasses.replace(base, **changes)
    except ConfigError as e:
        raise _relabel(e, type(base), where) from None


def check_seed(seed: Any, where: str = "--seed") -> int:
    """``seed`` as an int in ``[0, SEED_LIMIT)``, or ``ConfigError`` at ``where``."""
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral):
        raise ConfigError(where, f"expected an integer seed, got {quote(seed)}")
    s = int(seed)
    if not 0 <= s < SEED_LIMIT:
        raise ConfigError(where, f"a seed must be an integer in [0, 2**63), got {quote(s)}")
    return s


def to_dict(obj: Any) -> Any:
    """A JSON-ready view of a (nested) parameter dataclass, for saving the resolved config."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, tuple | list):
        return [to_dict(v) for v in obj]
    return obj
