"""The node graph: each node's contract, and the whole graph against the single controller."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import omniant.trials.runner as runner
from omniant.core.errors import OmniantError
from omniant.core.types import Clusters
from omniant.graph.nodes import (
    BaseNode,
    GraphController,
    Node,
    OdometryNode,
    PerceptionNode,
    PlannerNode,
    graph_drive,
)
from omniant.robot.params import RobotParams
from omniant.rosio.messages import (
    JOINT_STATE,
    MAP_TOPIC,
    MARKER_ARRAY,
    OCCUPANCY_GRID,
    ODOMETRY,
    TWIST,
    MessageError,
    cdr,
    clusters_from_markers,
    clusters_to_markers,
    counts_from_joint_state,
    from_cdr,
    joint_state_from_counts,
    laser_scan_from_msg,
    laser_scan_to_msg,
    occupancy_grid_from_msg,
    occupancy_grid_to_msg,
    odometry_to_msg,
    point_cloud_from_msg,
    point_cloud_to_msg,
    twist_to_msg,
)
from omniant.rosio.transport import InProcessTransport
from omniant.sim.course import load_course
from omniant.trials.config import control_config, resolve_config

finite = st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(finite, finite, st.floats(0.0, 2.0), finite, finite, st.booleans()), max_size=8))
def test_clusters_survive_markers_exactly(rows: list[tuple[float, ...]]) -> None:
    k = len(rows)
    a = np.array(rows, dtype=np.float64).reshape(k, 6)
    has = a[:, 5].astype(bool)
    vel = np.where(has[:, None], a[:, 3:5], 0.0)
    c = Clusters(centroid=a[:, :2], radius=a[:, 2], velocity=vel, has_velocity=has)
    back = clusters_from_markers(from_cdr(cdr(clusters_to_markers(c, 1.5), MARKER_ARRAY), MARKER_ARRAY))
    np.testing.assert_array_equal(back.centroid, c.centroid)
    np.testing.assert_array_equal(back.radius, c.radius)
    np.testing.assert_array_equal(back.velocity, c.velocity)
    np.testing.assert_array_equal(back.has_velocity, c.has_velocity)


def test_markers_with_an_orphan_arrow_are_refused() -> None:
    c = Clusters(
        centroid=np.array([[1.0, 0.0]]),
        radius=np.array([0.1]),
        velocity=np.array([[0.1, 0.0]]),
        has_velocity=np.array([True]),
    )
    msg = clusters_to_markers(c, 0.0)
    msg.markers = [m for m in msg.markers if m.ns != "clusters"]
    with pytest.raises(MessageError, match="no cluster cylinder"):
        clusters_from_markers(msg)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.integers(-(2**31), 2**31 - 1), min_size=3, max_size=3))
def test_joint_states_carry_encoder_counts_exactly(counts: list[int]) -> None:
    msg = joint_state_from_counts(3.0, np.array(counts), 360)
    back = counts_from_joint_state(from_cdr(cdr(msg, JOINT_STATE), JOINT_STATE), 360)
    np.testing.assert_array_equal(back, counts)


def test_joint_state_that_is_not_whole_counts_is_refused() -> None:
    msg = joint_state_from_counts(0.0, np.array([1, 2, 3]), 360)
    msg.position = msg.position + np.array([0.0, 0.001, 0.0])
    with pytest.raises(MessageError, match="wheel_2_joint"):
        counts_from_joint_state(msg, 360)
    msg.name = ["wheel_1_joint", "other", "wheel_3_joint"]
    with pytest.raises(MessageError, match="no joint 'wheel_2_joint'"):
        counts_from_joint_state(msg, 360)


class FakeMotors:
    def __init__(self) -> None:
        self.counts = np.zeros(3, dtype=np.int64)
        self.speeds: list[np.ndarray] = []
        self.stops = 0
        self.fail_read = False

    def read_counts(self) -> np.ndarray:
        if self.fail_read:
            raise OmniantError("md25: no reply")
        return self.counts.copy()

    def set_wheel_speeds(self, omega: Any) -> np.ndarray:
        self.speeds.append(np.asarray(omega, dtype=np.float64))
        return np.zeros(3, dtype=np.int64)

    def stop(self) -> None:
        self.stops += 1


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_base_applies_commands_at_once_and_stops_when_they_stop_coming() -> None:
    bus, motors, clock = InProcessTransport(), FakeMotors(), Clock()
    base = BaseNode(bus, motors, RobotParams(), cmd_timeout_s=0.2, clock=clock)
    seen: list[tuple[bytes, int]] = []
    bus.subscribe("/joint_states", JOINT_STATE, lambda d, s: seen.append((d, s)))
    bus.publish("/cmd_vel", TWIST, cdr(twist_to_msg(np.array([0.2, 0.0, 0.0])), TWIST), 0)
    assert len(motors.speeds) == 1 and base.moving
    clock.t = 0.1
    base.tick()
    assert motors.stops == 0 and len(seen) == 1 and seen[0][1] == 100_000_000
    clock.t = 0.35  # 0.35 s since the command: stop
    base.tick()
    assert motors.stops == 1 and base.timeout_stops == 1 and not base.moving
    clock.t = 0.5
    base.tick()  # already stopped: not counted again
    assert base.timeout_stops == 1


def test_base_rejects_bad_commands_and_stops_on_encoder_failure() -> None:
    bus, motors, clock = InProcessTransport(), FakeMotors(), Clock()
    base = BaseNode(bus, motors, RobotParams(), cmd_timeout_s=0.2, clock=clock)
    def cmd(twist: list[float], stamp_ns: int = 0) -> None:
        bus.publish("/cmd_vel", TWIST, cdr(twist_to_msg(np.array(twist)), TWIST), stamp_ns)

    cmd([math.nan, 0.0, 0.0])
    cmd([0.9, 0.5, 0.0])  # 1.03 m/s: beyond what the robot can do
    cmd([0.0, 0.0, -7.0])
    bus.publish("/cmd_vel", TWIST, b"\x00\x01\x00\x00garbage", 0)
    assert motors.speeds == [] and base.rejected["/cmd_vel"] == 4
    assert base.cmd_rejected == {"not_finite": 1, "out_of_bound": 2}
    clock.t = 5.0
    base.tick()  # encoders published at 5.0 s
    cmd([0.2, 0.0, 0.0], stamp_ns=4_700_000_000)  # answers a reading 0.3 s old: stale
    cmd([0.2, 0.0, 0.0], stamp_ns=7_000_000_000)  # 2 s in the future: stale
    assert motors.speeds == [] and base.cmd_rejected["stale"] == 2
    cmd([0.2, 0.0, 0.0], stamp_ns=4_900_000_000)  # 0.1 s: accepted
    assert len(motors.speeds) == 1
    motors.fail_read = True
    published: list[int] = []
    bus.subscribe("/joint_states", JOINT_STATE, lambda d, s: published.append(s))
    assert base.tick() is None
    assert motors.stops == 1 and base.encoder_errors == 1 and published == []


def test_odometry_node_publishes_the_pose_with_the_encoder_stamp() -> None:
    bus = InProcessTransport()
    robot = RobotParams()
    OdometryNode(bus, robot, np.zeros(3))
    got: list[tuple[Any, int]] = []
    bus.subscribe("/odom", ODOMETRY, lambda d, s: got.append((from_cdr(d, ODOMETRY), s)))
    from omniant.robot.odometry import Odometry

    ref = Odometry(robot, np.zeros(3))
    for k, c in enumerate(([0, 0, 0], [10, -5, 3], [25, -12, 9])):
        msg = joint_state_from_counts(0.1 * k, np.array(c), 360)
        bus.publish("/joint_states", JOINT_STATE, cdr(msg, JOINT_STATE), k * 100_000_000)
        want = ref.update(np.array(c))
        pose = got[-1][0].pose.pose.position
        assert (pose.x, pose.y) == (want[0], want[1])
        assert got[-1][1] == k * 100_000_000


def _perception(bus: InProcessTransport, sensors: str) -> PerceptionNode:
    course = load_course("course1")
    config = resolve_config(course, "ideal")
    ctl = runner.build_controller(control_config(config), sensors, course.waypoints, course.start_pose)
    return PerceptionNode(bus, ctl, stale_after_s=0.3)


def test_perception_publishes_nothing_on_stale_data() -> None:
    bus = InProcessTransport()
    node = _perception(bus, "lidar")
    out: list[int] = []
    bus.subscribe("/clusters", MARKER_ARRAY, lambda d, s: out.append(s))
    from omniant.core.types import LaserScan

    n = 682
    scan = LaserScan(
        stamp=0.0,
        frame_id="laser",
        angle_min=-2.09,
        angle_max=2.09,
        angle_increment=4.18 / (n - 1),
        time_increment=0.0,
        scan_time=0.1,
        range_min=0.02,
        range_max=5.6,
        ranges=np.full(n, 0.5),
        intensities=np.zeros(0),
    )
    bus.publish("/scan", "sensor_msgs/msg/LaserScan", cdr(laser_scan_to_msg(scan)), 0)

    def odom(t: float) -> None:
        msg = odometry_to_msg(t, np.zeros(3), np.zeros(3))
        bus.publish("/odom", ODOMETRY, cdr(msg, ODOMETRY), round(t * 1e9))

    odom(0.1)
    assert out == [100_000_000]
    odom(0.5)  # the scan is 0.5 s old
    assert out == [100_000_000] and node.stale_cycles == 1


def test_a_node_counts_undecodable_samples_and_survives() -> None:
    bus = InProcessTransport()
    node = Node("n", bus)
    got: list[Any] = []
    node.subscribe("/odom", ODOMETRY, lambda m, s: got.append(m))
    bus.publish("/odom", ODOMETRY, b"\x00\x01\x00\x00\xff", 1)
    bus.publish("/odom", ODOMETRY, cdr(odometry_to_msg(0.0, np.zeros(3), np.zeros(3)), ODOMETRY), 2)
    assert node.rejected["/odom"] == 1 and node.received["/odom"] == 1 and len(got) == 1


class Float32Controller:
    """The direct controller, fed the sensor data as ROS messages carry them (float32)."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)

    def step(self, counts: Any, scan: Any = None, cloud: Any = None) -> Any:
        scan = None if scan is None else laser_scan_from_msg(laser_scan_to_msg(scan))
        cloud = None if cloud is None else point_cloud_from_msg(point_cloud_to_msg(cloud))
        return self.inner.step(counts, scan, cloud)


@pytest.mark.parametrize(("course_name", "sensors"), [("course1", "fusion"), ("course2", "lidar")])
def test_the_graph_drives_a_trial_as_the_controller_does(
    monkeypatch: pytest.MonkeyPatch, course_name: str, sensors: str
) -> None:
    course = load_course(course_name)
    config = resolve_config(course, "prototype")
    build = runner.build_controller
    monkeypatch.setattr(runner, "build_controller", lambda *a, **k: Float32Controller(build(*a, **k)))
    direct = runner.simulate(course, config, moving=True, seed=3, sensors=sensors)
    monkeypatch.setattr(runner, "build_controller", build)
    via_graph = runner.simulate(course, config, moving=True, seed=3, sensors=sensors, drive=graph_drive)
    assert direct.end_reason == via_graph.end_reason == "goal"
    np.testing.assert_array_equal(via_graph.pose_true, direct.pose_true)
    # the graph's odometry pose passes through a quaternion: a few ulps in the commands, no more
    np.testing.assert_allclose(via_graph.cmd_velocity, direct.cmd_velocity, rtol=0, atol=1e-12)
    assert via_graph.mode == direct.mode


def _rejecting_drive(factory: Any, period: float) -> GraphController:
    """The graph with a base whose limits reject every moving command (|v| > 0 m/s)."""
    return GraphController(factory, InProcessTransport(), period, base_limits=(0.0, 0.0))


def test_the_plant_moves_only_by_what_the_base_applied() -> None:
    """Break the command path: a base that rejects every /cmd_vel. The planner keeps deciding to
    move, but the plant moves by the base's wheel speeds, so the robot stays where it started."""
    course = load_course("course1")
    config = resolve_config(course, "ideal", {"loop": {"timeout_s": 5.0}})
    trace = runner.simulate(course, config, moving=False, seed=0, sensors="lidar", drive=_rejecting_drive)
    assert trace.end_reason == "timeout"
    assert np.abs(trace.cmd_velocity).max() > 0.1  # the planner asked for cruise speed all along
    start = np.asarray(course.start_pose, dtype=np.float64)
    np.testing.assert_allclose(trace.phys_pose[-1], start, atol=1e-9)  # ... and nothing moved
    ok = runner.simulate(course, config, moving=False, seed=0, sensors="lidar", drive=graph_drive)
    assert float(np.hypot(*(ok.phys_pose[-1, :2] - start[:2]))) > 0.5  # a working base: 5 s of travel


def test_the_base_counts_every_rejected_command() -> None:
    course = load_course("course1")
    config = resolve_config(course, "ideal")
    ctl = control_config(config)
    graph = _rejecting_drive(
        lambda: runner.build_controller(ctl, "lidar", course.waypoints, course.start_pose), 0.1
    )
    from omniant.core.types import Scene
    from omniant.sim.lidar import LidarModel

    scan = LidarModel().scan(np.zeros(3), Scene.from_primitives(), 0.0, np.random.default_rng(0))
    for _ in range(3):
        out = graph.step(np.zeros(3, dtype=np.int64), scan)
        assert out.decision.mode == "clear" and np.all(out.wheel_speeds == 0.0)
    assert graph.base.cmd_rejected == {"out_of_bound": 3}


def test_the_planner_takes_a_route_sent_on_waypoints() -> None:
    from omniant.core.types import Scene
    from omniant.graph.goal import PATH, WAYPOINTS_TOPIC, path_cdr
    from omniant.sim.lidar import LidarModel

    course = load_course("course1")
    config = resolve_config(course, "ideal")
    bus = InProcessTransport()
    ctl = control_config(config)
    graph = GraphController(
        lambda: runner.build_controller(ctl, "lidar", course.waypoints, course.start_pose), bus, 0.1
    )
    scene = Scene.from_primitives(segments=[[5.0, -3.0, 5.0, 3.0]])
    scan = LidarModel().scan(np.zeros(3), scene, 0.0, np.random.default_rng(0))
    route = np.array([[0.5, 0.5], [1.0, -0.5]])
    bus.publish(WAYPOINTS_TOPIC, PATH, path_cdr(route, 1.0), 0)
    out = graph.step(np.zeros(3, dtype=np.int64), scan)
    np.testing.assert_array_equal(graph.follower.waypoints, route)
    assert graph.planner.inbox.applied == 1 and graph.planner.inbox.last_goal == (1.0, -0.5)
    assert out.preferred[1] > 0.0  # heading for (0.5, 0.5): left


def test_run_graph_goes_through_the_nodes(monkeypatch: pytest.MonkeyPatch, tmp_path: Any) -> None:
    from omniant.cli import main

    steps: list[int] = []
    step = GraphController.step

    def counting(self: GraphController, *a: Any, **k: Any) -> Any:
        steps.append(1)
        return step(self, *a, **k)

    monkeypatch.setattr(GraphController, "step", counting)
    assert main(["run", "course1", "--graph", "--out", str(tmp_path)]) == 0
    assert len(steps) > 100  # every control cycle of the plant's run went through the graph


def test_the_base_stops_the_robot_one_cycle_after_the_perception_went_stale() -> None:
    """The graph's stale-data stop: the perception publishes no clusters for a stale cycle, so no
    command comes, and the base's command timeout (1.5 periods) stops the motors at the next tick."""
    from omniant.core.types import Scene
    from omniant.graph.nodes import LidarNode, PlannerNode
    from omniant.sim.lidar import LidarModel

    course = load_course("course1")
    config = resolve_config(course, "ideal")

    def build() -> Any:
        return runner.build_controller(control_config(config), "lidar", np.array([[3.0, 0.0]]), np.zeros(3))

    bus, motors, clock = InProcessTransport(), FakeMotors(), Clock()
    lidar = LidarNode(bus, clock=clock)
    OdometryNode(bus, config.robot, np.zeros(3), clock=clock)
    perception = PerceptionNode(bus, build(), stale_after_s=0.3, clock=clock)
    PlannerNode(bus, build(), clock=clock)
    base = BaseNode(bus, motors, config.robot, cmd_timeout_s=0.15, clock=clock)
    scene = Scene.from_primitives(segments=[[5.0, -3.0, 5.0, 3.0]])
    scan = LidarModel().scan(np.zeros(3), scene, 0.0, np.random.default_rng(0))
    lidar.publish_scan(scan, 0.0)  # the last scan ever
    moving = {}
    for k in range(1, 8):
        clock.t = 0.1 * k
        base.tick()
        moving[k] = base.moving
    # scans 0.1-0.3 s old are fresh: the robot drives; at 0.4 s the scan is stale (no clusters, no
    # command); at 0.5 s the last command is 0.2 s old and the base stops the robot
    assert moving == {1: True, 2: True, 3: True, 4: True, 5: False, 6: False, 7: False}
    assert perception.stale_cycles == 4 and base.timeout_stops == 1 and motors.stops >= 1


TRAP = Path(__file__).parents[1] / "navigation" / "trap.yaml"
"""tests/navigation/test_presets.py's U trap: only the grid planner of the omniant preset gets out."""


def test_the_graph_carries_the_map_to_the_planner(monkeypatch: pytest.MonkeyPatch) -> None:
    """With the omniant preset the perception's navigator builds the grid and the planner's plans
    on it, received as /map each cycle: the graph drives the trap trial as the controller does. Cut
    /map (the planner's navigator then plans on a grid that never saw a scan) and it does not."""
    course = load_course(TRAP)
    overrides = {"navigation": {"planner": "omniant"}, "loop": {"timeout_s": 40.0}}
    config = resolve_config(course, "ideal", overrides)
    build = runner.build_controller
    monkeypatch.setattr(runner, "build_controller", lambda *a, **k: Float32Controller(build(*a, **k)))
    direct = runner.simulate(course, config, moving=False, seed=0, sensors="lidar")
    monkeypatch.setattr(runner, "build_controller", build)
    via_graph = runner.simulate(course, config, moving=False, seed=0, sensors="lidar", drive=graph_drive)
    assert direct.end_reason == via_graph.end_reason == "goal"
    np.testing.assert_array_equal(via_graph.pose_true, direct.pose_true)
    assert via_graph.mode == direct.mode
    monkeypatch.setattr(PlannerNode, "_on_map", lambda self, msg, stamp_ns: None)
    cut = runner.simulate(course, config, moving=False, seed=0, sensors="lidar", drive=graph_drive)
    assert cut.end_reason == "timeout"  # planning on an empty map: straight into the U, as reactive


def test_a_map_of_another_size_is_rejected_and_counted() -> None:
    course = load_course("course1")
    config = resolve_config(course, "ideal", {"navigation": {"planner": "omniant"}})
    ctl = runner.build_controller(control_config(config), "lidar", course.waypoints, course.start_pose)
    bus = InProcessTransport()
    planner = PlannerNode(bus, ctl)
    msg = occupancy_grid_to_msg(np.zeros((8, 8), dtype=np.int8), np.zeros(2), 0.05, 0.0)
    bus.publish(MAP_TOPIC, OCCUPANCY_GRID, cdr(msg, OCCUPANCY_GRID), 1)
    bad = occupancy_grid_to_msg(np.full((4, 4), 7, dtype=np.int8), np.zeros(2), 0.05, 0.0)
    bad.data[0] = 120  # beyond 100 %
    bus.publish(MAP_TOPIC, OCCUPANCY_GRID, cdr(bad, OCCUPANCY_GRID), 2)
    assert planner.rejected[MAP_TOPIC] == 2 and planner.received[MAP_TOPIC] == 2
    planner.close()


def test_the_occupancy_grid_round_trips_through_cdr() -> None:
    rng = np.random.default_rng(0)
    values = rng.integers(-1, 101, (6, 5)).astype(np.int8)
    msg = from_cdr(cdr(occupancy_grid_to_msg(values, np.array([-3.2, 1.15]), 0.05, 12.3), OCCUPANCY_GRID),
                   OCCUPANCY_GRID)  # fmt: skip
    back, origin, cell = occupancy_grid_from_msg(msg)  # type: ignore[arg-type]
    np.testing.assert_array_equal(back, values)
    assert origin.tolist() == [-3.2, 1.15] and cell == pytest.approx(0.05, rel=1e-7)
    assert msg.info.width == 5 and msg.info.height == 6 and msg.header.frame_id == "odom"  # type: ignore[attr-defined]
    short = occupancy_grid_to_msg(values, np.zeros(2), 0.05, 0.0)
    short.data = short.data[:-1]
    with pytest.raises(MessageError, match="29 cells"):
        occupancy_grid_from_msg(short)


def test_tracks_survive_markers_and_cdr_exactly() -> None:
    from omniant.perception.tracking import Tracks
    from omniant.rosio.messages import tracks_from_markers, tracks_to_markers

    rng = np.random.default_rng(3)
    n = 6
    tracks = Tracks(
        id=np.arange(10, 10 + n),
        position=rng.uniform(-5, 5, (n, 2)),
        velocity=rng.uniform(-1.4, 1.4, (n, 2)),
        covariance=np.tile(np.eye(4), (n, 1, 1)),
        radius=rng.uniform(0.05, 0.3, n),
        confirmed=np.array([True, True, False, True, True, True]),
        moving=np.array([True, False, True, True, False, False]),
        hits=np.full(n, 5),
        misses=np.zeros(n, dtype=np.int64),
        age=np.full(n, 9),
    )
    msg = from_cdr(cdr(tracks_to_markers(tracks, 2.0), MARKER_ARRAY), MARKER_ARRAY)
    back = tracks_from_markers(msg)  # type: ignore[arg-type]
    keep = tracks.confirmed
    assert back.id.tolist() == tracks.id[keep].tolist()
    np.testing.assert_array_equal(back.position, tracks.position[keep])
    np.testing.assert_array_equal(back.velocity, tracks.velocity[keep])
    np.testing.assert_array_equal(back.radius, tracks.radius[keep])
    assert back.moving.tolist() == tracks.moving[keep].tolist() and bool(back.confirmed.all())


def test_the_graph_carries_the_tracks_to_the_planner(monkeypatch: pytest.MonkeyPatch) -> None:
    """The omniant preset's time-aware avoidance takes its movers from the tracks: the planner gets
    them on /tracks, and the graph drives course 1 with its movers as the controller does. Cut
    /tracks (the planner then plans with no movers) and the trial differs."""
    course = load_course("course1")
    overrides = {"navigation": {"planner": "omniant"}, "loop": {"timeout_s": 25.0}}
    config = resolve_config(course, "ideal", overrides)
    build = runner.build_controller
    monkeypatch.setattr(runner, "build_controller", lambda *a, **k: Float32Controller(build(*a, **k)))
    direct = runner.simulate(course, config, moving=True, seed=1, sensors="lidar")
    monkeypatch.setattr(runner, "build_controller", build)
    via_graph = runner.simulate(course, config, moving=True, seed=1, sensors="lidar", drive=graph_drive)
    np.testing.assert_array_equal(via_graph.pose_true, direct.pose_true)
    assert via_graph.mode == direct.mode
    monkeypatch.setattr(PlannerNode, "_on_tracks", lambda self, msg, stamp_ns: None)
    cut = runner.simulate(course, config, moving=True, seed=1, sensors="lidar", drive=graph_drive)
    same = cut.pose_true.shape == direct.pose_true.shape and np.array_equal(cut.pose_true, direct.pose_true)
    assert not same
