"""Static RADAR returns the LIDAR sees through (``fusion.lidar_sees_through``; docs/perception.md,
"LIDAR–RADAR fusion"): on glass the LIDAR's beams go on, the RADAR's return is the only evidence of
the surface; a return behind a surface the LIDAR sees is a ghost or hidden, and no obstacle."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from omniant.core.errors import ConfigError
from omniant.core.types import LaserScan
from omniant.perception.fusion import FusionParams, lidar_sees_through

MOUNT = np.array([0.08, 0.0, 0.0])
INC = 2.0 * math.pi / 1024  # the URG-04LX's step


def scan(ranges: np.ndarray) -> LaserScan:
    n = ranges.shape[0]
    return LaserScan(
        stamp=0.0, frame_id="laser", angle_min=-(n // 2) * INC, angle_max=(n - 1 - n // 2) * INC,
        angle_increment=INC, time_increment=0.0, scan_time=0.1, range_min=0.02, range_max=5.6,
        ranges=ranges.astype(np.float64),
    )  # fmt: skip


def ahead(r: float, bearing_deg: float = 0.0) -> np.ndarray:
    """A robot-frame point at range ``r`` and bearing from the LIDAR."""
    b = math.radians(bearing_deg)
    return np.array([[MOUNT[0] + r * math.cos(b), r * math.sin(b)]])


P = FusionParams(see_through=True)
OPEN = np.full(683, 3.0)  # a wall 3 m round


def test_a_return_the_lidar_sees_through_is_a_surface_one_it_sees_or_sees_past_is_not() -> None:
    assert lidar_sees_through(ahead(1.0), scan(OPEN), MOUNT, P).tolist() == [True]  # glass at 1 m
    same = OPEN.copy()
    same[341 - 25 : 341 + 26] = 1.05  # the LIDAR sees a surface there too
    assert lidar_sees_through(ahead(1.0), scan(same), MOUNT, P).tolist() == [False]
    wall = OPEN.copy()
    wall[341 - 25 : 341 + 26] = 0.6  # the RADAR's return lies behind what the LIDAR sees: a ghost
    assert lidar_sees_through(ahead(1.0), scan(wall), MOUNT, P).tolist() == [False]
    nothing = np.full(683, np.inf)  # no return at all, or errors: no contradiction
    assert lidar_sees_through(ahead(1.0), scan(nothing), MOUNT, P).tolist() == [True]
    errors = np.full(683, np.nan)
    assert lidar_sees_through(ahead(1.0), scan(errors), MOUNT, P).tolist() == [True]
    assert lidar_sees_through(np.zeros((0, 2)), scan(OPEN), MOUNT, P).tolist() == []


def test_every_setting_of_the_rule_changes_what_it_says() -> None:
    # see_through_range_m: 1.6 m from the robot is beyond 1.5
    assert lidar_sees_through(ahead(1.6), scan(OPEN), MOUNT, P).tolist() == [False]
    wide = dataclasses.replace(P, see_through_range_m=2.0)
    assert lidar_sees_through(ahead(1.6), scan(OPEN), MOUNT, wide).tolist() == [True]
    # see_through_margin_m: a LIDAR return 0.10 m beyond the RADAR's is the same surface at 0.15, not at 0.05
    near = OPEN.copy()
    near[341 - 25 : 341 + 26] = 1.10
    assert lidar_sees_through(ahead(1.0), scan(near), MOUNT, P).tolist() == [False]
    tight = dataclasses.replace(P, see_through_margin_m=0.05)
    assert lidar_sees_through(ahead(1.0), scan(near), MOUNT, tight).tolist() == [True]
    # see_through_window_deg: one beam 5 deg off sees the surface: within 7 deg, not within 2
    one = OPEN.copy()
    one[341 + 14] = 1.0  # 14 steps of 0.35 deg
    assert lidar_sees_through(ahead(1.0), scan(one), MOUNT, P).tolist() == [False]
    narrow = dataclasses.replace(P, see_through_window_deg=2.0)
    assert lidar_sees_through(ahead(1.0), scan(one), MOUNT, narrow).tolist() == [True]
    # out of the scan's field of view: no say
    assert lidar_sees_through(ahead(1.0, 150.0), scan(OPEN), MOUNT, P).tolist() == [False]


def test_bounds_are_checked_where_the_parameters_are_built() -> None:
    bad_values = [("see_through_window_deg", -1.0), ("see_through_margin_m", -0.1)]
    bad_values.append(("see_through_range_m", -1.0))
    for name, bad in bad_values:
        with pytest.raises(ConfigError, match=name):
            FusionParams(**{name: bad})  # type: ignore[arg-type]


def test_what_the_lidar_sees_through_is_kept_until_the_radar_looks_again_or_it_is_old() -> None:
    """``SeeThrough``: a surface kept in the odometry frame while the robot turns away from it (out
    of the RADAR's ±60°), dropped once the RADAR looks at it again and finds nothing, or after
    ``keep_steps`` cycles; a new return on it renews it."""
    from omniant.perception.fusion import SeeThrough

    mount = np.array([0.10, 0.0, 0.0])
    st = SeeThrough(mount, math.radians(60.0), 1.5, keep_steps=5, match_m=0.10)
    glass = np.array([[1.0, 0.0]])
    np.testing.assert_allclose(st.update(np.zeros(3), glass), glass)
    turned = np.array([0.0, 0.0, math.pi / 2])  # the surface now lies at -90 deg: out of the RADAR's view
    for _ in range(4):
        np.testing.assert_allclose(st.update(turned, np.zeros((0, 2))), [[0.0, -1.0]], atol=1e-12)
    assert len(st.update(turned, np.zeros((0, 2)))) == 1  # the 5th cycle
    assert len(st.update(turned, np.zeros((0, 2)))) == 0  # older than keep_steps
    st.update(np.zeros(3), glass)
    assert len(st.update(np.zeros(3), np.zeros((0, 2)))) == 0  # in view, nothing there: gone
    st.update(np.zeros(3), glass)
    assert len(st.update(np.zeros(3), None)) == 1  # no RADAR frame: nothing re-observed
    for _ in range(10):  # seen again and again: renewed, one point, not piled up
        kept = st.update(np.zeros(3), glass + 0.02)
    assert len(kept) == 1
    patient = SeeThrough(mount, math.radians(60.0), 1.5, keep_steps=50, match_m=0.10, misses=3)
    patient.update(np.zeros(3), glass)
    assert [len(patient.update(np.zeros(3), np.zeros((0, 2)))) for _ in range(3)] == [1, 1, 0]  # the 3rd
    patient.update(np.zeros(3), glass)
    patient.update(np.zeros(3), np.zeros((0, 2)))
    patient.update(np.zeros(3), glass + 0.05)  # found again: the count starts over
    assert [len(patient.update(np.zeros(3), np.zeros((0, 2)))) for _ in range(3)] == [1, 1, 0]
    sure = SeeThrough(mount, math.radians(60.0), 1.5, keep_steps=50, match_m=0.10, misses=3, confirm=2)
    assert len(sure.update(np.zeros(3), glass)) == 0  # found once: not yet an obstacle
    assert len(sure.update(np.zeros(3), glass + 0.03)) == 1  # twice
    assert len(sure.update(np.zeros(3), np.zeros((0, 2)))) == 1


def test_the_fused_controller_gets_the_glass_panel_the_lidar_sees_through() -> None:
    """Course ``glass_panel``, fusion, the first 4 s of a trial: with ``fusion.see_through`` (the
    ``omniant`` preset) the controller's clusters hold more of the panel (0.1 m lengths of it with a
    disk on them, summed over the cycles), which the LIDAR sees only near its normal."""
    from omniant.sim.course import load_course
    from omniant.trials.config import resolve_config
    from omniant.trials.runner import simulate

    course = load_course("glass_panel")
    centre, a = np.array([1.6, -0.25]), math.radians(25.0)
    along = np.array([-math.sin(a), math.cos(a)])
    counts = {}
    for see in (True, False):
        layers = {
            "navigation": {"planner": "omniant"}, "fusion": {"see_through": see}, "loop": {"timeout_s": 4.0}
        }  # fmt: skip
        config = resolve_config(course, "prototype", layers)
        recs: list[object] = []
        simulate(course, config, moving=True, seed=0, sensors="fusion", observer=recs.append)
        total = 0
        for r in recs:
            x, y, th = r.true_pose  # type: ignore[attr-defined]
            cen = r.output.clusters.centroid  # type: ignore[attr-defined]
            c, s_ = math.cos(th), math.sin(th)
            w = np.column_stack((x + c * cen[:, 0] - s_ * cen[:, 1], y + s_ * cen[:, 0] + c * cen[:, 1]))
            t = np.clip((w - centre) @ along, -1.0, 1.0)
            on = np.linalg.norm(w - (centre + t[:, None] * along), axis=1) < 0.15
            total += len(set(np.floor(t[on] / 0.1).astype(int).tolist()))  # 0.1 m lengths of panel held
        counts[see] = total
    assert counts[True] >= 1.5 * counts[False], counts  # measured: see the docstring


def test_the_controller_builds_its_memory_of_them_from_the_fusion_settings() -> None:
    """``see_through_keep_s``, ``see_through_misses``, ``see_through_confirm``, ``match_distance_m``
    and ``see_through_range_m`` reach the controller's ``SeeThrough``; only fusion with the rule on has
    one."""
    from omniant.control.factory import build_controller
    from omniant.sim.course import load_course
    from omniant.trials.config import control_config, resolve_config

    course = load_course("glass_panel")
    to = np.array([[4.0, 0.0]])

    def controller(sensors: str, planner: str = "omniant", **fusion: object) -> object:
        config = resolve_config(course, "prototype", {"navigation": {"planner": planner}, "fusion": fusion})
        return build_controller(control_config(config), sensors, to, np.zeros(3))

    ctl = controller(
        "fusion", see_through=True, see_through_keep_s=2.0, see_through_misses=7, match_distance_m=0.3,
        see_through_range_m=1.2, see_through_confirm=3,
    )  # fmt: skip
    st = ctl.see_through  # type: ignore[attr-defined]
    assert st is not None
    assert (st.keep_steps, st.misses, st.match_m, st.view.range_m, st.confirm) == (20, 7, 0.3, 1.2, 3)
    assert controller("lidar").see_through is None  # type: ignore[attr-defined]
    assert controller("fusion", see_through=False).see_through is None  # type: ignore[attr-defined]
    assert controller("fusion", "thesis").see_through is None  # type: ignore[attr-defined]  # velocities only
