"""``/tf`` and ``/tf_static`` (tf2_msgs/msg/TFMessage), MCAP channel metadata as rosbag2 writes it,
and ``run --publish dds`` waiting for a late subscriber."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader

from omniant.graph.nodes import OdometryNode, publish_static_tf
from omniant.robot.params import RobotParams
from omniant.rosio.messages import (
    JOINT_STATE,
    LASER_SCAN,
    ODOMETRY,
    POINT_CLOUD2,
    TF_MESSAGE,
    TF_STATIC_TOPIC,
    TF_TOPIC,
    TYPESTORE,
    MessageError,
    cdr,
    from_cdr,
    joint_state_from_counts,
    static_transforms,
    transforms_from_msg,
    transforms_to_msg,
)
from omniant.rosio.record import McapRecorder, read_recording, trial_observer
from omniant.rosio.transport import InProcessTransport
from omniant.sim.course import load_course
from omniant.trials.config import resolve_config, sensor_layout
from omniant.trials.runner import CycleRecord, simulate

STRING_HASH = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
"""std_msgs/msg/String's type hash on ROS 2 Jazzy, as real ROS 2 peers publish it (e.g. the
``/chatter`` key expression of demo_nodes_cpp's talker under rmw_zenoh, ros2/rmw_zenoh
``docs/design.md``; the same value in rosbag2 metadata.yaml files as ``type_description_hash``)."""
LASER_SCAN_HASH = "RIHS01_64c191398013af96509d518dac71d5164f9382553fce5c1f8cca5be7924bd828"
"""sensor_msgs/msg/LaserScan on Jazzy, seen on a real ROS 2 wire (/work/shared/ROS2_WIRE.md)."""


def _rotate(q: Any, p: np.ndarray) -> np.ndarray:
    """``q p q*`` for a unit quaternion message ``q`` and a 3-vector ``p`` (Hamilton product, written
    out: the test's own rotation, independent of the code's yaw helpers)."""
    w, u = q.w, np.array([q.x, q.y, q.z])
    return p + 2.0 * w * np.cross(u, p) + 2.0 * np.cross(u, np.cross(u, p))


def _apply(t: Any, p: np.ndarray) -> np.ndarray:
    """A point given in ``t.child_frame_id`` expressed in ``t.header.frame_id`` (tf2's meaning)."""
    v = t.transform.translation
    return _rotate(t.transform.rotation, p) + np.array([v.x, v.y, v.z])


# --- the messages ---------------------------------------------------------------------------------


def test_odom_transform_fields_and_bytes() -> None:
    msg = from_cdr(
        cdr(transforms_to_msg(1.5, [("odom", "base_link", np.array([1.0, 2.0, 0.5]))])), TF_MESSAGE
    )
    (t,) = msg.transforms  # type: ignore[attr-defined]
    assert (t.header.frame_id, t.child_frame_id) == ("odom", "base_link")
    assert (t.header.stamp.sec, t.header.stamp.nanosec) == (1, 500_000_000)
    v, q = t.transform.translation, t.transform.rotation
    assert (v.x, v.y, v.z) == (1.0, 2.0, 0.0)
    assert (q.x, q.y, q.z, q.w) == (0.0, 0.0, math.sin(0.25), math.cos(0.25))
    # the layout: 4-byte header, uint32 count 1, Time (8), "odom\0" (len 5), pad to 4, "base_link\0"
    # (len 10), pad to 8, then 7 float64 (translation xyz, rotation xyzw)
    data = cdr(msg, TF_MESSAGE)
    assert data[:4] == b"\x00\x01\x00\x00" and data[4:8] == (1).to_bytes(4, "little")
    assert len(data) == 4 + 4 + 8 + 4 + 5 + 3 + 4 + 10 + 2 + 7 * 8


def test_a_sensor_ahead_of_a_turned_robot_is_where_geometry_puts_it() -> None:
    """Compose odom->base_link and base_link->laser on a point 1 m ahead of the LIDAR: with the robot
    at (1, 2) facing +y (yaw +90 deg, counter-clockwise) and the LIDAR 8 cm ahead, the point is at
    (1, 3.08) in odom. A flipped yaw sign would put it at (1, 0.92); a transform read the other way
    round (parent in child) elsewhere again."""
    (odom,) = transforms_to_msg(0.0, [("odom", "base_link", np.array([1.0, 2.0, math.pi / 2]))]).transforms
    laser, radar = static_transforms(0.0, np.array([0.08, 0.0, 0.0]), np.array([0.1, 0.02, -0.3])).transforms
    assert (laser.header.frame_id, laser.child_frame_id) == ("base_link", "laser")
    assert (radar.header.frame_id, radar.child_frame_id) == ("base_link", "radar")
    p = _apply(odom, _apply(laser, np.array([1.0, 0.0, 0.0])))
    np.testing.assert_allclose(p, [1.0, 3.08, 0.0], atol=1e-12)
    # the RADAR yawed -0.3 rad (clockwise): its boresight points to the robot's right of forward
    r = _apply(radar, np.array([1.0, 0.0, 0.0]))
    np.testing.assert_allclose(r, [0.1 + math.cos(0.3), 0.02 - math.sin(0.3), 0.0], atol=1e-12)


def test_echo_describes_a_tf_message() -> None:
    from omniant.graph.live import describe

    msg = static_transforms(0.0, np.array([0.08, 0.0, 0.0]), np.array([0.1, 0.0, math.radians(-30)]))
    assert describe(TF_MESSAGE, cdr(msg)) == (
        "TFMessage 2 transforms: base_link->laser (+0.080, +0.000, +0.0 deg), "
        "base_link->radar (+0.100, +0.000, -30.0 deg)"
    )


def test_transforms_round_trip_and_non_planar_ones_are_refused() -> None:
    poses = [("odom", "base_link", np.array([-0.3, 4.0, -2.5])), ("base_link", "laser", np.zeros(3))]
    back = transforms_from_msg(from_cdr(cdr(transforms_to_msg(3.0, poses)), TF_MESSAGE))  # type: ignore[arg-type]
    assert [(a, b) for a, b, _ in back] == [("odom", "base_link"), ("base_link", "laser")]
    np.testing.assert_allclose(back[0][2], [-0.3, 4.0, -2.5], atol=1e-12)
    msg = transforms_to_msg(3.0, poses)
    msg.transforms[1].transform.rotation.x = 0.5
    with pytest.raises(MessageError, match=r"transforms\[1\] 'base_link' -> 'laser' is not a planar"):
        transforms_from_msg(msg)


def test_sensor_frames_match_the_scan_and_cloud_headers() -> None:
    from omniant.drivers import urg
    from omniant.sim import lidar, radar

    frames = [child for _, child, _ in transforms_from_msg(static_transforms(0.0, np.zeros(3), np.zeros(3)))]
    assert frames == [lidar.FRAME_ID, radar.FRAME_ID] == [urg.FRAME_ID, "radar"]


# --- a recorded run -------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def turned_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[tuple[float, np.ndarray]], Any]:
    """3 s of a fusion trial starting at yaw 40 deg, recorded, with each cycle's pose estimate."""
    folder = tmp_path_factory.mktemp("tf")
    course_file = folder / "turned.yaml"
    course_file.write_text("format: 1\nstart: {x: 0.2, y: -0.1, theta_deg: 40}\nwaypoints: [[1.2, 0.6]]\n")
    course = load_course(str(course_file))
    config = resolve_config(course, "ideal", {"loop": {"timeout_s": 3.0}, "radar": {"mount_yaw_rad": -0.2}})
    estimates: list[tuple[float, np.ndarray]] = []
    path = folder / "run.mcap"
    with McapRecorder(path) as rec:
        record = trial_observer(rec, config)

        def observe(c: CycleRecord) -> None:
            estimates.append((c.t, np.asarray(c.output.pose_estimate, dtype=np.float64).copy()))
            record(c)

        simulate(course, config, moving=False, seed=2, sensors="fusion", observer=observe)
    return path, estimates, config


def test_recorded_tf_is_the_pose_estimate_of_each_cycle(turned_run: Any) -> None:
    path, estimates, _ = turned_run
    _, msgs = read_recording(path, {TF_TOPIC: TF_MESSAGE, "/odom": ODOMETRY})
    tfs = msgs[TF_TOPIC]
    assert len(tfs) == len(estimates) == len(msgs["/odom"]) > 20
    turned = 0
    for (log_ns, msg), (t, est) in zip(tfs, estimates, strict=True):
        (tr,) = msg.transforms
        assert log_ns == round(t * 1e9)
        assert (tr.header.frame_id, tr.child_frame_id) == ("odom", "base_link")
        assert tr.header.stamp.sec + tr.header.stamp.nanosec * 1e-9 == pytest.approx(t, abs=1e-9)
        v, q = tr.transform.translation, tr.transform.rotation
        assert (v.x, v.y, v.z) == (est[0], est[1], 0.0)
        assert (q.x, q.y, q.z, q.w) == (0.0, 0.0, math.sin(est[2] / 2), math.cos(est[2] / 2))
        # the robot's +x axis in odom is (cos theta, sin theta): the counter-clockwise yaw
        np.testing.assert_allclose(
            _rotate(q, np.array([1.0, 0.0, 0.0]))[:2], [math.cos(est[2]), math.sin(est[2])]
        )
        turned += abs(est[2]) > 0.3
    assert turned == len(estimates)  # every cycle far from yaw 0: a sign error cannot hide


def test_recorded_tf_static_is_written_once_first_with_the_mounts(turned_run: Any) -> None:
    path, estimates, config = turned_run
    _, msgs = read_recording(
        path, {TF_STATIC_TOPIC: TF_MESSAGE, "/scan": LASER_SCAN, "/radar/points": POINT_CLOUD2}
    )
    ((log_ns, static),) = msgs[TF_STATIC_TOPIC]
    with path.open("rb") as f:
        first = next(iter(make_reader(f).iter_messages(log_time_order=False)))
    assert first[1].topic == TF_STATIC_TOPIC and log_ns == round(estimates[0][0] * 1e9)
    layout = sensor_layout(config)
    (_, laser, lp), (_, radar, rp) = transforms_from_msg(static)
    np.testing.assert_allclose(lp, layout.lidar_mount, atol=1e-12)
    np.testing.assert_allclose(rp, [0.10, 0.0, -0.2], atol=1e-12)  # the radar.mount_yaw_rad override
    assert laser == msgs["/scan"][0][1].header.frame_id == "laser"
    assert radar == msgs["/radar/points"][0][1].header.frame_id == "radar"


def test_every_channel_carries_rosbag2_s_metadata(turned_run: Any, tmp_path: Path) -> None:
    """rosbag2's MCAP storage writes ``offered_qos_profiles`` and ``topic_type_hash`` on each channel
    (ros2/rosbag2 ``rosbag2_storage_mcap/src/mcap_storage.cpp``, ``MCAPStorage::create_topic``)."""
    path, _, _ = turned_run
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    channels = {c.topic: c for c in summary.channels.values()}
    assert {"/scan", "/radar/points", "/odom", "/cmd_vel", "/clusters", "/ground_truth", TF_TOPIC} <= set(
        channels
    )
    for topic, c in channels.items():
        schema = summary.schemas[c.schema_id].name
        assert set(c.metadata) == {"offered_qos_profiles", "topic_type_hash"}, topic
        assert c.metadata["topic_type_hash"] == TYPESTORE.hash_rihs01(schema), topic
        assert (
            c.metadata["topic_type_hash"].startswith("RIHS01_") and len(c.metadata["topic_type_hash"]) == 71
        )
    assert channels["/scan"].metadata["topic_type_hash"] == LASER_SCAN_HASH
    (qs,) = yaml.safe_load(channels[TF_STATIC_TOPIC].metadata["offered_qos_profiles"])
    assert (qs["reliability"], qs["durability"], qs["depth"]) == ("reliable", "transient_local", 1)
    (qd,) = yaml.safe_load(channels[TF_TOPIC].metadata["offered_qos_profiles"])
    assert (qd["reliability"], qd["durability"], qd["depth"]) == ("reliable", "volatile", 100)
    # a published value: std_msgs/msg/String
    with McapRecorder(tmp_path / "s.mcap") as rec:
        rec.write_cdr("/chatter", "std_msgs/msg/String", b"\x00\x01\x00\x00\x01\x00\x00\x00\x00", 0.0)
    with (tmp_path / "s.mcap").open("rb") as f:
        (c,) = make_reader(f).get_summary().channels.values()  # type: ignore[union-attr]
    assert c.metadata["topic_type_hash"] == STRING_HASH


def test_rosbags_reads_the_tf_topics(turned_run: Any) -> None:
    from rosbags.highlevel import AnyReader

    path, estimates, _ = turned_run
    with AnyReader([path]) as reader:
        conns = {c.topic: c for c in reader.connections}
        assert conns[TF_TOPIC].msgtype == conns[TF_STATIC_TOPIC].msgtype == TF_MESSAGE
        assert conns[TF_TOPIC].msgcount == len(estimates) and conns[TF_STATIC_TOPIC].msgcount == 1


# --- the graph ------------------------------------------------------------------------------------


def test_odometry_node_publishes_odom_to_base_link_with_its_odom() -> None:
    robot = RobotParams()
    got: dict[str, list[tuple[Any, int]]] = {"/odom": [], TF_TOPIC: []}
    with InProcessTransport() as bus:
        OdometryNode(bus, robot, np.array([0.0, 0.0, 0.7]))
        for topic, msgtype in ((ODOMETRY, "/odom"), (TF_MESSAGE, TF_TOPIC)):
            bus.subscribe(msgtype, topic, lambda d, s, t=msgtype, m=topic: got[t].append((from_cdr(d, m), s)))
        for k, counts in enumerate(([0, 0, 0], [120, 80, 40], [300, 200, 100])):
            data = cdr(joint_state_from_counts(0.1 * k, np.array(counts), robot.encoder_counts_per_rev))
            bus.publish("/joint_states", JOINT_STATE, data, round(0.1 * k * 1e9))
    assert len(got[TF_TOPIC]) == len(got["/odom"]) == 3
    for (odom, s1), (tf, s2) in zip(got["/odom"], got[TF_TOPIC], strict=True):
        p = odom.pose.pose
        (t,) = tf.transforms
        assert s1 == s2 and t.header.stamp == odom.header.stamp
        assert (t.transform.translation.x, t.transform.translation.y) == (p.position.x, p.position.y)
        assert t.transform.rotation == p.orientation
    assert got[TF_TOPIC][-1][0].transforms[0].transform.rotation.z != 0.0


def test_in_process_tf_static_reaches_a_later_subscriber_and_tf_does_not() -> None:
    with InProcessTransport() as bus:
        sent = publish_static_tf(bus, np.array([0.08, 0.0, 0.0]), np.array([0.1, 0.0, 0.0]), 2.0)
        bus.publish(
            TF_TOPIC, TF_MESSAGE, cdr(transforms_to_msg(2.0, [("odom", "base_link", np.zeros(3))])), 1
        )
        late: list[tuple[str, bytes, int]] = []
        bus.subscribe(TF_STATIC_TOPIC, TF_MESSAGE, lambda d, s: late.append(("static", d, s)))
        bus.subscribe(TF_TOPIC, TF_MESSAGE, lambda d, s: late.append(("tf", d, s)))
    assert late == [("static", sent, 2_000_000_000)]


def test_the_graph_controller_describes_the_robot_on_tf_static() -> None:
    from omniant.control.factory import build_controller
    from omniant.graph.nodes import GraphController
    from omniant.trials.config import control_config

    course = load_course("course1")
    config = resolve_config(course, "ideal", {"lidar": {"mount_x_m": 0.05}})
    factory = lambda: build_controller(control_config(config), "lidar", course.waypoints, course.start_pose)  # noqa: E731
    with InProcessTransport() as bus:
        GraphController(factory, bus, 0.1)
        seen: list[Any] = []
        bus.subscribe(TF_STATIC_TOPIC, TF_MESSAGE, lambda d, _s: seen.append(from_cdr(d, TF_MESSAGE)))
    ((_, laser, lp), (_, radar, rp)) = transforms_from_msg(seen[0])
    assert len(seen) == 1 and (laser, radar) == ("laser", "radar")
    np.testing.assert_allclose(lp, [0.05, 0.0, 0.0]) and np.testing.assert_allclose(rp, [0.10, 0.0, 0.0])


# --- run --publish dds and a late subscriber ------------------------------------------------------

_COUNTING_SUBSCRIBER = textwrap.dedent(
    """
    import json, sys, threading, time
    from omniant.rosio.dds_transport import DdsTransport
    n = {"/scan": 0, "/tf": 0, "/tf_static": 0}
    lock = threading.Lock()
    def counter(topic):
        def on(_d, _s):
            with lock:
                n[topic] += 1
        return on
    with DdsTransport(domain_id=int(sys.argv[1])) as t:
        t.subscribe("/scan", "sensor_msgs/msg/LaserScan", counter("/scan"))
        t.subscribe("/tf", "tf2_msgs/msg/TFMessage", counter("/tf"))
        t.subscribe("/tf_static", "tf2_msgs/msg/TFMessage", counter("/tf_static"))
        time.sleep(float(sys.argv[2]))
    print(json.dumps(n), flush=True)
    """
)


@pytest.mark.serial  # real time across processes: under the parallel pass's load, a reader matched late
def test_a_late_dds_subscriber_gets_the_whole_published_run() -> None:
    """The subscriber is another process that starts with the run: it discovers the publisher
    after its Python start-up (about a second), long after a 30-cycle run would have been sent in
    one burst. The publisher waits for it (at most 5 s), then sends at real time (as ``run
    --publish dds``): every scan arrives (in a burst, its best-effort keep-last-5 reader lost 9 of
    30 here)."""
    pytest.importorskip("cyclonedds", reason="needs cyclonedds (pip install 'omniant[dds]')")
    from omniant.graph.live import publishing_observer
    from omniant.rosio.dds_transport import DdsTransport

    domain = 100 + (os.getpid() + 37) % 120
    course = load_course("course1")
    config = resolve_config(course, "ideal", {"loop": {"timeout_s": 3.0}})
    sub = subprocess.Popen(
        [sys.executable, "-c", _COUNTING_SUBSCRIBER, str(domain), "9"], stdout=subprocess.PIPE, text=True
    )
    notes: list[str] = []
    try:
        with DdsTransport(domain_id=domain) as bus:
            t0 = time.monotonic()
            observer = publishing_observer(bus, config, wait_s=5.0, on_wait=notes.append, speed=1.0)
            trace = simulate(course, config, moving=False, seed=0, sensors="lidar", observer=observer)
            took = time.monotonic() - t0
            time.sleep(0.5)  # let the last reliable samples be acknowledged before the writers go
        out, _ = sub.communicate(timeout=30)
    finally:
        sub.kill()
    cycles = len(trace.t)
    assert len(notes) == 1 and notes[0].startswith("subscribers on /scan"), notes
    assert 0.3 + 2.9 < took < 5.0 + 2.9 + 2.0, took  # the wait, then 2.9 s of cycles at real time
    assert json.loads(out) == {"/scan": cycles, TF_TOPIC: cycles, TF_STATIC_TOPIC: 1}, (out, cycles)


def test_with_no_subscriber_the_wait_is_bounded_and_says_so() -> None:
    from omniant.graph.live import wait_for_readers

    clock = iter(np.arange(0.0, 100.0, 0.5))

    class Nobody(InProcessTransport):
        def matched_subscribers(self, topic: str, msgtype: str) -> tuple[str, ...]:
            return ()

    t0 = time.monotonic()
    assert wait_for_readers(Nobody(), {"/scan": LASER_SCAN}, 3.0, clock=lambda: float(next(clock))) == ()
    assert time.monotonic() - t0 < 1.0  # 6 polls of the fake clock, 20 ms each
