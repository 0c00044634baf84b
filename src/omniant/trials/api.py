"""The package's public face for notebooks and scripts: load a course, run a trial, draw it.

``import omniant`` re-exports :data:`__all__` and imports this module only when one of its names is
first used, so importing the package alone loads neither numpy nor matplotlib nor numba
(docs/api.md). Nothing here simulates, measures or draws: :func:`load_course` is
``sim.course.load_course``, :func:`run_trial` is ``trials.trial.run_trial`` (the function ``omniant
run`` calls, so the same course, seed, sensors, plant and overrides give the same ``result.json``),
:func:`plot` is ``trials.plot.plot_trial``. What this layer adds is the argument checking of a
Python caller: each bad argument is a :class:`ConfigError` naming the argument (``sensors``,
``plant``, ``planner``, ``seed``, ``overrides: SECTION.FIELD``) before anything runs.

Overrides are the command line's ``--set SECTION.FIELD=VALUE`` with Python values
(``{"avoidance.safety_margin_m": 0.08}``), resolved by ``trials.config`` in the same layers and
with the same checks (a parameter file under them, ``planner`` over them, as ``--config`` and
``--planner`` are).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from omniant.core.config import check_seed, quote, suggest
from omniant.core.errors import ConfigError, OmniantError
from omniant.core.sensors import SensorSet
from omniant.navigation.params import PLANNERS
from omniant.sim.course import Course
from omniant.sim.course import load_course as _load_course
from omniant.sim.plant import plant_params
from omniant.trials.config import load_config_file, merge_overrides, resolve_config, split_set_key
from omniant.trials.runner import TrialTrace
from omniant.trials.trial import TrialResult
from omniant.trials.trial import run_trial as _run_trial

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = [
    "ConfigError",
    "Course",
    "OmniantError",
    "TrialResult",
    "TrialTrace",
    "load_course",
    "plot",
    "run_trial",
]


def load_course(name_or_path: str | Path) -> Course:
    """A shipped course by name (``"course1"``, ``"course2"``; ``omniant courses`` lists them) or a
    course file by path (``"my_course.yaml"``, a ``Path``): the course format of docs/courses.md.

    Raises :class:`ConfigError`: an unknown name names the shipped courses (with a "did you
    mean"); a bad file names the file, the field and its line."""
    try:
        return _load_course(name_or_path)
    except ConfigError as e:
        if e.where:
            raise
        raise ConfigError("load_course", e.message) from None


def run_trial(
    course: Course | str | Path,
    *,
    sensors: SensorSet | str = "lidar",
    seed: int = 0,
    plant: str = "ideal",
    planner: str | None = None,
    moving: bool = False,
    overrides: Mapping[str, Any] | None = None,
    config: str | Path | None = None,
) -> TrialResult:
    """Run one trial, as ``omniant run`` does, and return its frozen result.

    ``course``: a :class:`Course` or what :func:`load_course` takes. ``sensors``: ``"lidar"``,
    ``"radar"`` or ``"fusion"``. ``seed``: an integer in ``[0, 2**63)``; the same seed gives the
    same trial, bit for bit (timings aside). ``plant``: ``"ideal"`` or ``"prototype"`` (the
    imperfect robot). ``planner``: ``"thesis"``, ``"reactive"`` or ``"omniant"`` (default: the
    course's, else the package's; docs/navigation.md). ``moving``: add the course's moving
    obstacles. ``overrides``: ``{"SECTION.FIELD": value}``, the command line's ``--set``
    (docs/trials.md lists the sections). ``config``: a YAML parameter file, ``--config``;
    ``overrides`` win over it and ``planner`` over both.

    The result holds ``metrics`` (the keys of ``result.json``), ``trace`` (the plant's run: poses
    true and estimated, commands, distances, at the control and physics rates; its arrays are
    read-only), ``nominal`` (the nominal model on the same course and seed), and ``config`` (every
    resolved parameter); ``result.to_json()`` is the ``result.json`` document.

    Raises :class:`ConfigError` naming the bad argument before anything runs.
    """
    course, sensor_set, seed, layers = checked_trial_args(
        course, sensors=sensors, seed=seed, plant=plant, planner=planner, moving=moving,
        overrides=overrides, config=config,
    )  # fmt: skip
    result = _run_trial(
        course, sensors=sensor_set.value, moving=moving, seed=seed, plant_preset=plant, overrides=layers
    )
    _freeze(result.trace)
    if result.nominal is not None:
        _freeze(result.nominal)
    return result


def checked_trial_args(
    course: Course | str | Path,
    *,
    sensors: SensorSet | str,
    seed: int,
    plant: str,
    planner: str | None,
    moving: bool,
    overrides: Mapping[str, Any] | None,
    config: str | Path | None,
) -> tuple[Course, SensorSet, int, dict[str, dict[str, Any]]]:
    """:func:`run_trial`'s arguments checked, each bad one a :class:`ConfigError` naming it:
    ``(course, sensor set, seed, layers)``, ``layers`` the overrides ``trials.config.resolve_config``
    takes (the file's, then ``overrides``, then ``planner``), already resolved once with ``plant`` to
    check every name, value and relation. Also what the Gymnasium environment checks its own with
    (``omniant.trials.gym_env``)."""
    if not isinstance(course, Course):
        course = load_course(course)
    sensor_set = SensorSet.parse(sensors, "sensors")
    seed = check_seed(seed, "seed")
    if not isinstance(plant, str):
        raise ConfigError("plant", f"expected a preset name, got {quote(plant)}")
    plant_params(plant, None, "plant")
    if planner is not None and planner not in PLANNERS:
        raise ConfigError(
            "planner",
            f"unknown planner {quote(planner)}{suggest(str(planner), PLANNERS)}; "
            f"known: {', '.join(PLANNERS)}",
        )
    if not isinstance(moving, bool):
        raise ConfigError("moving", f"expected True or False, got {quote(moving)}")
    from_file = load_config_file(config) if config is not None else {}
    chosen = {"navigation": {"planner": planner}} if planner is not None else {}
    layers = merge_overrides(from_file, _sections(overrides), chosen)
    try:  # every name, value and relation, as run_trial resolves them (and as `omniant run` does first)
        resolve_config(course, plant, layers)
    except ConfigError as e:  # named as the caller wrote them: overrides, not the command line's --set
        if not e.where.startswith("--set:"):
            raise
        raise ConfigError("overrides:" + e.where.removeprefix("--set:"), e.message) from None
    return course, sensor_set, seed, layers


def plot(result: TrialResult) -> Figure:
    """The trial's figure in the thesis' layout (docs/trials.md, ``trial.png``): a
    ``matplotlib.figure.Figure``, made without pyplot, so the backend is left as it was. A notebook
    shows it when it is a cell's value; ``fig.savefig("trial.png", dpi=110)`` writes what ``omniant
    run`` writes."""
    if not isinstance(result, TrialResult):
        raise TypeError(f"plot needs the TrialResult of run_trial, got {type(result).__name__}")
    from omniant.trials.plot import plot_trial

    return plot_trial(result)


def _sections(overrides: Mapping[str, Any] | None) -> dict[str, dict[str, Any]]:
    """``{"section.field": value}`` as the nested mapping ``trials.config`` resolves (which checks
    the names, values and relations); each key split as a ``--set``'s (``split_set_key``)."""
    if overrides is None:
        return {}
    if not isinstance(overrides, Mapping):
        raise ConfigError(
            "overrides", f"expected a mapping of 'SECTION.FIELD' to values, got {quote(overrides)}"
        )
    out: dict[str, dict[str, Any]] = {}
    for key, value in overrides.items():
        where = f"overrides[{quote(key)}]"
        if not isinstance(key, str):
            raise ConfigError(where, "expected a 'SECTION.FIELD' key, e.g. 'avoidance.safety_margin_m'")
        section, name = split_set_key(key, where)
        out.setdefault(section, {})[name] = value
    return out


def _freeze(trace: TrialTrace) -> None:
    """Make the trace's arrays read-only: the result is frozen down to its numbers."""
    for f in fields(trace):
        value = getattr(trace, f.name)
        if isinstance(value, np.ndarray):
            value.setflags(write=False)
