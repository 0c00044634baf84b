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
``import omniant`` (docs/gym.md). Gymnasium 1.x has no plugin entry points (0.x's ``gymnasium.envs``
group is gone), so the id is registered by code that runs after Gymnasium is imported:
:func:`_register_gym_env` at once when it already is, otherwise :class:`_GymRegistrar`, a finder put
first on ``sys.meta_path`` that, the first time ``gymnasium`` itself is imported, finds it through the
other finders as usual, registers the id right after the package's own code ran and takes itself off.
The entry point is a string (``omniant.trials.gym_env:CourseEnv``, imported by ``gymnasium.make``), so
``import omniant`` imports neither Gymnasium nor numpy. It lives here rather than in a module of its
own because a second module costs ``import omniant`` more than the rest of it (``-X importtime``:
2.4 ms without the hook or with it here, 7.9 ms with it in ``omniant.trials``; medians of 20 on a
loaded two-core machine).
"""

from __future__ import annotations

import sys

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


_GYM_ENV_ID = "omniant/Course-v0"
"""The Gymnasium id of :class:`omniant.trials.gym_env.CourseEnv`."""


def _register_gym_env() -> None:
    """Register :data:`_GYM_ENV_ID` with Gymnasium's registry (once; Gymnasium must be imported)."""
    from gymnasium.envs.registration import register, registry

    if _GYM_ENV_ID not in registry:
        register(id=_GYM_ENV_ID, entry_point="omniant.trials.gym_env:CourseEnv")


class _GymRegistrar:
    """A ``sys.meta_path`` finder for ``gymnasium`` alone: the real spec, its loader's
    ``exec_module`` followed by :func:`_register_gym_env` (for that one import, then put back)."""

    def find_spec(self, name: str, path: Any = None, target: Any = None) -> Any:
        if name != "gymnasium":
            return None
        if self in sys.meta_path:
            sys.meta_path.remove(self)
        spec = None
        for finder in list(sys.meta_path):
            find = getattr(finder, "find_spec", None)
            if find is not None and (spec := find(name, path, target)) is not None:
                break
        loader = getattr(spec, "loader", None)
        if loader is None or not hasattr(loader, "exec_module"):
            return spec
        run = loader.exec_module

        def exec_module(module: Any) -> None:
            try:
                run(module)
            finally:
                del loader.exec_module  # the loader's own method again
            _register_gym_env()

        loader.exec_module = exec_module
        return spec


if "gymnasium" in sys.modules:
    if hasattr(sys.modules["gymnasium"], "make"):  # not while Gymnasium's own import runs
        _register_gym_env()
elif not any(isinstance(f, _GymRegistrar) for f in sys.meta_path):
    sys.meta_path.insert(0, _GymRegistrar())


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
