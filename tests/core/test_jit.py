"""The compiled-kernel helper: a kernel compiles, gives its Python twin's numbers, and importing the
controller does not import numba (kernels load on first use)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np

from omniant.core.jit import njit


def _dot_plus(a: np.ndarray, b: np.ndarray) -> float:
    s = 0.0
    for i in range(a.shape[0]):
        s += a[i] * b[i] + 0.1
    return s


def test_a_kernel_gives_its_python_twins_numbers_bit_for_bit() -> None:
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=257), rng.normal(size=257)
    compiled = njit(_dot_plus)
    assert compiled(a, b) == _dot_plus(a, b)  # no fastmath: the same operations in the same order
    assert compiled.py_func is _dot_plus  # type: ignore[attr-defined]


def test_importing_the_controller_does_not_import_numba() -> None:
    code = "import sys, omniant.control.pipeline, omniant.trials.runner; print('numba' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
