"""omniant: obstacle detection and collision avoidance for the Omni-ANT omnidirectional robot.

A pure numerical core (kinematics, motor model, sensor models, perception, velocity-obstacle
avoidance) with a simulator, trials and a CLI at the edge. See docs/architecture.md.

The public API, for notebooks and scripts (docs/api.md)::

    import omniant

    course = omniant.load_course("course1")
    result = omniant.run_trial(course, sensors="fusion", seed=3, plant="prototype")
    print(result.metrics["success"], result.metrics["min_distance_m"])
    omniant.plot(result).savefig("trial.png")

The names of ``__all__`` live in ``omniant.trials.api`` and are imported on first use (PEP 562
``__getattr__``): ``import omniant`` alone imports neither numpy nor matplotlib nor numba.
Everything else stays importable from its module but is not this API.

With Gymnasium installed (the ``gym`` extra), ``gymnasium.make("omniant/Course-v0", ...)`` works after
``import omniant`` (docs/gym.md); the id is registered when Gymnasium is imported, so ``import omniant``
does not import it (``omniant.trials.gym_registration``).
"""

from __future__ import annotations

from omniant.trials import gym_registration as _gym_registration

TYPE_CHECKING = False  # typing.TYPE_CHECKING without importing typing (about 20 ms), as mypy reads it

__version__ = "0.1.0"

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

if TYPE_CHECKING:
    from typing import Any

    from omniant.trials.api import (
        ConfigError,
        Course,
        OmniantError,
        TrialResult,
        TrialTrace,
        load_course,
        plot,
        run_trial,
    )


_gym_registration.install()


def __getattr__(name: str) -> Any:
    """A name of ``__all__``, imported from ``omniant.trials.api`` the first time it is asked for."""
    if name not in __all__:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    from omniant.trials import api

    value = getattr(api, name)
    globals()[name] = value  # later look-ups find it without this function
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
