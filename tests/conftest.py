"""Suite-wide test collection rules.

The test command runs the suite in two passes: every test but the ``serial`` ones on every core
(pytest-xdist, ``-n auto -m "not serial"``), then the ``serial`` ones in one process
(``-m serial``). The serial tests open a real transport (Zenoh on ``tcp/127.0.0.1:7447``, DDS on a
loopback domain), start processes that run in real time, or send signals to them: two of them at
once would hear each other's topics, and a real-time loop sharing its cores with a busy worker
misses its period (a real-time launch then records cycles its replay decides otherwise).
"""

from __future__ import annotations

import pytest

SERIAL_MODULES = frozenset(
    {
        "tests/nodes/test_dds_transport.py",
        "tests/nodes/test_goal.py",
        "tests/nodes/test_helper_names.py",
        "tests/nodes/test_launch.py",
        "tests/nodes/test_live.py",
        "tests/nodes/test_recording_damage.py",
        "tests/nodes/test_send_waypoint.py",
        "tests/nodes/test_transport.py",
        "tests/nodes/test_zenoh_graph.py",
        "tests/runtime/test_planner_robot.py",
        "tests/runtime/test_robot_status.py",
        "tests/runtime/test_runtime.py",
        "tests/test_docs.py",
        "tests/test_mutation_script.py",
    }
)
"""Modules (paths from the repository root) whose tests are marked ``serial``."""


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "serial: runs alone, after the parallel pass (tests/conftest.py)")
    if not hasattr(config, "workerinput"):  # the controlling process, before any worker starts
        _warm_kernels()


def _warm_kernels() -> None:
    """Compile numba's kernels once into its cache (short trials that reach them all: each preset
    with kernels of its own, every sensor set, movers), so that the workers load them rather than
    each compiling the same ones at once. On a new clone that is about a minute on 2 cores; with
    the cache warm, about two seconds."""
    from omniant.sim.course import load_course
    from omniant.trials.config import resolve_config
    from omniant.trials.runner import simulate

    course = load_course("course2")
    for planner in ("thesis", "omniant"):
        for sensors in ("lidar", "radar", "fusion"):
            layers = {"navigation": {"planner": planner}, "loop": {"timeout_s": 2.0}}
            simulate(course, resolve_config(course, "ideal", layers), moving=True, seed=0, sensors=sensors)
    _warm_timed()


def _warm_timed() -> None:
    """The time-aware avoidance's kernel, which those short trials may not reach (no walker near)."""
    import math

    import numpy as np

    from omniant.avoidance.params import AvoidanceParams
    from omniant.avoidance.timed import candidate_speeds, choose_compiled
    from omniant.core.types import Clusters

    p = AvoidanceParams(ttc_warning_s=3.0)
    walker = Clusters(
        np.array([[1.0, 0.0]]), np.array([0.2]), np.array([[-1.0, 0.0]]), np.ones(1, dtype=np.bool_)
    )
    speeds = candidate_speeds(0.2, p)
    off = np.arange(p.n_candidates) * (2.0 * math.pi / p.n_candidates)
    dirs = np.column_stack((np.cos(off), np.sin(off)))
    static = np.zeros((speeds.shape[0], dirs.shape[0]), dtype=np.bool_)
    choose_compiled(0.2, 0.0, (0.2, 0.0), dirs, speeds, static, walker, 0.15, p)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    root = config.rootpath
    for item in items:
        if item.path.relative_to(root).as_posix() in SERIAL_MODULES:
            item.add_marker(pytest.mark.serial)
