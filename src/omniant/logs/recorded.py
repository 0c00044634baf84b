"""The recorded run's configuration, resolved once for every analysis of a log.

A recording made by ``omniant run``, ``robot`` or ``launch`` carries the run's resolved
configuration as JSON in the ``config`` field of its ``omniant.run`` metadata. ``replay`` (decisions
re-run) and ``compare`` (the log against its simulation) both rebuild that configuration the same
way: the JSON read, applied onto the package defaults (``TrialConfig()``) with every field checked,
optionally another plant swapped in (``compare --plant``), then the user's overrides on top
(``trials.config.override_recorded``: a new ``navigation.planner`` brings its preset).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import replace
from typing import Any

from omniant.core.config import apply_overrides
from omniant.core.errors import OmniantError
from omniant.trials.config import TrialConfig, override_recorded

__all__ = ["recorded_config"]


def recorded_config(
    run: Mapping[str, str],
    where: str,
    overrides: Mapping[str, Mapping[str, Any]] | None,
    *,
    error: type[OmniantError],
    plant: str | None = None,
    plant_overrides: Mapping[str, Any] | None = None,
) -> TrialConfig:
    """The configuration recorded in ``run["config"]`` (the run metadata of the log at ``where``).

    ``plant``: a plant preset to simulate instead of the recorded one (with the course's
    ``plant_overrides``), applied before ``overrides``. Raises ``error`` naming ``where`` when the
    recorded configuration is not JSON, a ``ConfigError`` when a field of it or of ``overrides`` is
    bad. ``run`` must have a ``config`` field (the callers say what its absence means)."""
    try:
        recorded = json.loads(run["config"])
    except json.JSONDecodeError as exc:
        raise error(f"{where}: the recorded configuration is not JSON ({exc})") from None
    config = apply_overrides(TrialConfig(), recorded, f"{where}: recorded config:")
    if plant is not None:
        from omniant.sim.plant import plant_params

        config = replace(config, plant=plant_params(plant, plant_overrides, "--plant"))
    return override_recorded(config, overrides)  # a new navigation.planner brings its preset
