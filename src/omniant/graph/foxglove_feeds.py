"""What a Foxglove live view serves, for ``omniant run``, ``robot`` and ``launch`` (``--foxglove``).

Every topic is the graph's own message, made by the code that publishes it elsewhere:

- ``run`` (:func:`run_observer`): :func:`omniant.graph.live.publishing_observer` on the
  :class:`~omniant.rosio.foxglove.FoxgloveServer`, paced to ``speed`` times real time (1 by
  default). That covers ``/scan``, ``/radar/points``, ``/odom``, ``/cmd_vel``, ``/clusters``, ``/tf``,
  ``/tf_static``, and ``/tracks`` and ``/map`` under ``navigation.planner: omniant``. ``/plan`` carries
  the course's route. Before the first cycle the run waits, up to ``wait_s``, for a client to
  subscribe, so a viewer opened after the command sees the run from its start.
- ``robot`` (:class:`RuntimeView`): :func:`omniant.graph.live.runtime_publisher`, every runtime
  cycle as ``--publish`` sends it (host-time stamps; ``/plan`` on every route change).
- ``launch`` (:class:`LaunchView`): a :class:`FoxgloveBridge` node forwards every topic of the graph
  (``GRAPH_TOPICS``, ``/ground_truth`` of the emulator included) from the launcher's session. The
  launcher's ``/tf_static`` goes straight to the server, as it goes straight to a recording.

With a course (``run``, and ``robot``/``launch`` with ``--emulate``), :class:`CourseFeed` adds
``/course`` (:mod:`omniant.graph.foxglove_course`). The walls and static obstacles are sent once and
latched. The moving obstacles are sent at each cycle of a run, at its simulated time, and at 10 Hz on
a live run. ``/tf_static`` also gets the identity ``world`` -> ``odom``. The odometry starts at the
course's start pose in course coordinates (every simulated and emulated controller is built that way),
so ``odom`` is the course frame until it drifts, and Foxglove can draw the course beside the robot's
own estimate.

The moving obstacles of a live run follow the emulator's plant clock. This module cannot read that
clock, so it uses host time since the emulator started, which is close but not exact. For ``robot
--emulate`` it counts from just before the emulated robot is built, so it runs early by the time that
takes. For ``launch --emulate`` it counts from when the launcher saw the emulator's ports, so it runs
late by up to the launcher's 20 ms poll. The view is off by that much; the run is not.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, Final

import numpy as np

from omniant.graph.foxglove_course import COURSE_TOPIC, WORLD_FRAME, course_markers
from omniant.graph.goal import PATH, PLAN_TOPIC, path_cdr
from omniant.graph.live import RUN_TOPICS, publishing_observer, runtime_publisher
from omniant.graph.nodes import GRAPH_TOPICS, Node, publish_static_tf
from omniant.rosio.messages import (
    MAP_TOPIC,
    MARKER_ARRAY,
    OCCUPANCY_GRID,
    ODOM_FRAME,
    TF_MESSAGE,
    TF_STATIC_TOPIC,
    TRACKS_TOPIC,
    cdr,
    transforms_to_msg,
)
from omniant.rosio.transport import Transport
from omniant.trials.runner import CycleRecord

if TYPE_CHECKING:
    from omniant.control.pipeline import ControlOutput
    from omniant.rosio.foxglove import FoxgloveServer
    from omniant.runtime.robot import Runtime
    from omniant.sim.course import Course

__all__ = [
    "CourseFeed",
    "FoxgloveBridge",
    "LaunchView",
    "RuntimeView",
    "run_observer",
    "served_topics",
]

LIVE_PERIOD_S: Final = 0.1
"""How often a live run's moving obstacles are sent (the LIDAR's 10 Hz)."""
_NS_PER_S: Final = 1_000_000_000


def _ns(t: float) -> int:
    return round(t * _NS_PER_S)


class CourseFeed:
    """``/course`` and the ``world`` -> ``odom`` transform of one course on ``server``."""

    def __init__(self, server: FoxgloveServer, course: Course, moving: bool) -> None:
        self.server = server
        self.world = course.world(moving)
        self.route = np.asarray(course.waypoints, dtype=np.float64).reshape(-1, 2)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def has_movers(self) -> bool:
        return bool(self.world.moving)

    def publish_static(self, stamp_s: float) -> None:
        """The walls, the static obstacles and ``world`` -> ``odom`` (latched), and the movers at 0 s."""
        tf = transforms_to_msg(stamp_s, [(WORLD_FRAME, ODOM_FRAME, np.zeros(3))])
        self.server.publish_keyed(TF_STATIC_TOPIC, TF_MESSAGE, cdr(tf, TF_MESSAGE), _ns(stamp_s), "world")
        data = cdr(course_markers(self.world, stamp_s), MARKER_ARRAY)
        self.server.publish_keyed(COURSE_TOPIC, MARKER_ARRAY, data, _ns(stamp_s), "static")
        if self.has_movers:
            self.publish_movers(0.0, stamp_s)

    def publish_movers(self, t: float, stamp_s: float) -> None:
        """The moving obstacles at course time ``t`` (latched: a new client sees where they are)."""
        data = cdr(course_markers(self.world, stamp_s, t), MARKER_ARRAY)
        self.server.publish_keyed(COURSE_TOPIC, MARKER_ARRAY, data, _ns(stamp_s), "movers")

    def start(self, clock: Callable[[], float] = time.time) -> None:
        """Send the movers every :data:`LIVE_PERIOD_S` from now on, at course time = seconds since
        this call, stamped ``clock()`` (host time), until :meth:`close`. Nothing without movers."""
        if not self.has_movers or self._thread is not None:
            return
        t0 = time.monotonic()

        def loop() -> None:
            while not self._stop.wait(LIVE_PERIOD_S):
                try:
                    self.publish_movers(time.monotonic() - t0, clock())
                except Exception:  # the server is closing: the view ends, never the run
                    return

        self._thread = threading.Thread(target=loop, name="omniant-foxglove-course", daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)


def served_topics(config: Any, *, course: bool, graph: bool = False) -> dict[str, str]:
    """Every topic (name -> type) a view serves, to create before its server starts
    (:class:`~omniant.rosio.foxglove.FoxgloveServer`): a run's or the runtime's
    (:data:`~omniant.graph.live.RUN_TOPICS`, ``/plan``, and ``/tracks`` and ``/map`` when ``config``, a
    ``TrialConfig``, plans on a map) or with ``graph`` all of ``GRAPH_TOPICS``; ``/course`` with a
    ``course``."""
    topics = dict(GRAPH_TOPICS) if graph else {**RUN_TOPICS, PLAN_TOPIC: PATH}
    if config.navigation.uses_map:
        topics.update({TRACKS_TOPIC: MARKER_ARRAY, MAP_TOPIC: OCCUPANCY_GRID})
    if course:
        topics[COURSE_TOPIC] = MARKER_ARRAY
    return topics


def run_observer(
    server: FoxgloveServer,
    course: Course,
    config: Any,
    *,
    moving: bool,
    speed: float = 1.0,
    wait_s: float = 0.0,
    say: Callable[[str], None] = lambda _text: None,
) -> Callable[[CycleRecord], None]:
    """An observer for ``omniant.trials.runner.simulate`` serving a simulated run of ``course`` under
    ``config`` (a ``TrialConfig``) on ``server`` (module docstring), paced to ``speed`` times real
    time; ``server`` should have been made with :func:`served_topics`. Before the first cycle's
    messages the course and its route are sent, and, with ``wait_s > 0``, it waits that long at most
    for a client, telling ``say(text)`` what it found."""
    topics = served_topics(config, course=True)
    feed = CourseFeed(server, course, moving)
    inner = publishing_observer(server, config, speed=speed)
    pending = [True]

    def observe(rec: CycleRecord) -> None:
        if pending[0]:
            pending[0] = False
            for topic, msgtype in topics.items():
                server.advertise(topic, msgtype)
            feed.publish_static(rec.t)
            server.publish_keyed(PLAN_TOPIC, PATH, path_cdr(feed.route, rec.t), _ns(rec.t), "route")
            if wait_s > 0.0:
                say(f"waiting up to {wait_s:g} s for a client to subscribe")
                t0 = time.monotonic()
                found = server.wait_for_client(wait_s)
                took = time.monotonic() - t0
                say(f"a client subscribed to {', '.join(found)} after {took:.1f} s" if found
                    else f"no client within {wait_s:g} s; running anyway")  # fmt: skip
        inner(rec)
        if feed.has_movers:
            feed.publish_movers(rec.t, rec.t)

    return observe


class RuntimeView:
    """``omniant robot --foxglove``: :meth:`on_cycle` is the runtime's hook (every message of
    :func:`omniant.graph.live.runtime_publisher`); with a ``course`` (``--emulate``) the course is
    sent at once and its movers from now on (module docstring: their clock). ``server`` should
    have been made with :func:`served_topics`."""

    def __init__(self, server: FoxgloveServer, course: Course | None = None, moving: bool = False) -> None:
        self.server = server
        self.on_cycle: Callable[[Runtime, ControlOutput | None], None] = runtime_publisher(server)
        self.feed = None if course is None else CourseFeed(server, course, moving)
        if self.feed is not None:
            self.feed.publish_static(time.time())
            self.feed.start()

    def close(self) -> None:
        if self.feed is not None:
            self.feed.close()
        self.server.close()


class FoxgloveBridge(Node):
    """Forwards every sample of ``topics`` (name -> type) on ``transport`` to ``server`` as it came
    (CDR bytes, stamp), counted in ``received``."""

    def __init__(self, transport: Transport, server: FoxgloveServer, topics: dict[str, str]) -> None:
        super().__init__("foxglove", transport)
        self.server = server
        for topic, msgtype in topics.items():
            server.advertise(topic, msgtype)
            self._subs.append(transport.subscribe(topic, msgtype, self._forward(topic, msgtype)))

    def _forward(self, topic: str, msgtype: str) -> Callable[[bytes, int], None]:
        def on_sample(data: bytes, stamp_ns: int) -> None:
            self.server.publish(topic, msgtype, data, stamp_ns)
            with self.lock:
                self.received[topic] += 1

        return on_sample


class LaunchView:
    """``omniant launch --foxglove``: a :class:`FoxgloveBridge` of the graph's topics on the
    launcher's ``transport``, the robot's ``/tf_static`` (the mounts of ``config``, a
    ``TrialConfig``), and with a ``course`` its ``/course``, whose movers start with
    :meth:`emulator_ready`."""

    def __init__(
        self,
        server: FoxgloveServer,
        transport: Transport,
        config: Any,
        course: Course | None = None,
        moving: bool = False,
    ) -> None:
        from omniant.trials.config import sensor_layout

        self.server = server
        topics = {t: m for t, m in GRAPH_TOPICS.items() if t != TF_STATIC_TOPIC}
        self.bridge = FoxgloveBridge(transport, server, topics)
        layout = sensor_layout(config)
        publish_static_tf(server, layout.lidar_mount, layout.radar_mount, time.time())
        self.feed = None if course is None else CourseFeed(server, course, moving)
        if self.feed is not None:
            self.feed.publish_static(time.time())

    def emulator_ready(self) -> None:
        """The emulator's plant has started: its movers move from now on."""
        if self.feed is not None:
            self.feed.start()

    def on_status(self, text: str) -> None:
        """A launch progress line (``launch(on_status=...)``): ``emulator ready`` starts the movers."""
        if text.startswith("emulator ready"):
            self.emulator_ready()

    def close(self) -> None:
        self.bridge.close()
        if self.feed is not None:
            self.feed.close()
        self.server.close()
