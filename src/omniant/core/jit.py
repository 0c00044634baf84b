"""Compiled kernels: the one place the project reaches numba.

``njit`` compiles a function with numba's nopython mode, ``cache=True`` (the machine code is kept
in ``__pycache__`` beside the source, or numba's user cache when that is not writable, so a new
process loads it instead of compiling again), ``nogil=True`` and no ``fastmath``: the arithmetic is
IEEE double precision in the order the source writes it, so a kernel gives the numbers its numpy
reference twin (kept in the tests) gives, where the two do the same operations.

Kernels live in their own modules (``*_kernels.py``), which the modules using them import on first
use: ``import numba`` costs about 0.3-0.6 s, which a process that never runs the kernel (the thesis
preset, a driver command) should not pay.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar, cast

__all__ = ["njit"]

F = TypeVar("F", bound=Callable[..., Any])


def njit(fn: F) -> F:
    """``fn`` compiled by ``numba.njit(cache=True, nogil=True)`` (lazily, at its first call, for
    the argument types of that call)."""
    import numba

    return cast(F, numba.njit(cache=True, nogil=True)(fn))
