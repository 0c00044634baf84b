"""``gymnasium.make("omniant/Course-v0")`` after ``import omniant``, without importing Gymnasium.

Gymnasium 1.x has no plugin entry points (0.x's ``gymnasium.envs`` group is gone), so the id has to be
registered by code that runs after Gymnasium is imported. :func:`install` (called by
``omniant/__init__``) registers it at once when Gymnasium is already imported; otherwise it puts a
finder first on ``sys.meta_path`` that, the first time ``gymnasium`` itself is imported, finds it
through the other finders as usual and registers the id right after the package's own code ran, then
takes itself off. The entry point is a string, so registering imports nothing of omniant's (the
environment's module, :mod:`omniant.trials.gym_env`, is imported by ``gymnasium.make``). Only the
standard library's ``sys`` is used here: ``import omniant`` stays cheap (tests/test_api.py).
"""

from __future__ import annotations

import sys

TYPE_CHECKING = False  # typing.TYPE_CHECKING without importing typing, as omniant/__init__ does
if TYPE_CHECKING:
    from typing import Any

ENV_ID = "omniant/Course-v0"
ENTRY_POINT = "omniant.trials.gym_env:CourseEnv"


def register() -> None:
    """Register :data:`ENV_ID` with Gymnasium's registry (once; Gymnasium must be imported)."""
    from gymnasium.envs.registration import register as gym_register
    from gymnasium.envs.registration import registry

    if ENV_ID not in registry:
        gym_register(id=ENV_ID, entry_point=ENTRY_POINT)


class _RegisterAfterImport:
    """A ``sys.meta_path`` finder for ``gymnasium`` alone: the real spec, its loader's
    ``exec_module`` followed by :func:`register` (for that one import, then put back)."""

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
            register()

        loader.exec_module = exec_module
        return spec


def install() -> None:
    """Register now if Gymnasium is imported, else when it is (idempotent)."""
    if "gymnasium" in sys.modules:
        if hasattr(sys.modules["gymnasium"], "make"):  # not while Gymnasium's own import runs
            register()
        return
    if not any(isinstance(f, _RegisterAfterImport) for f in sys.meta_path):
        sys.meta_path.insert(0, _RegisterAfterImport())
