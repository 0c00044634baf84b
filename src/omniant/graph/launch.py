"""``omniant launch``: the node graph as separate processes on one transport.

The launcher opens the transport's meeting point (for Zenoh a router on ``tcp/127.0.0.1:7447``, the
endpoint of ROS 2's ``rmw_zenohd``; if one is already listening there, it joins it), then starts one
process per node of :mod:`omniant.graph.nodes` (``python -m omniant node NAME SPEC.json``): with
``--emulate`` first the ``emulator`` (the course's world and plant behind pty device emulators,
publishing ``/ground_truth``), then ``lidar`` and/or ``radar`` (the real drivers on their ports),
``base`` (the MD25 driver), ``odometry``, ``perception`` and ``planner``. The run ends when

- the planner process exits 0: the last waypoint is reached (exit code 0), or 4: its controller
  gave the goal up as unreachable (closer to an obstacle than the robot may stand; the launch
  reports ``goal_unreachable``, exit code 1), or
- any node process exits otherwise, e.g. the emulator on a collision (exit 1), or
- the timeout passes or Ctrl-C (exit 1 / 130);

then every node gets SIGTERM (the base stops the motors before it exits) and prints its counters
as one JSON line, which the launcher collects into its summary. ``--record FILE.mcap`` records every
topic of the graph from the launcher's own session. The launcher describes the robot: it publishes
``/tf_static`` (the sensor mounts of the configuration) once at the start, transient local, and
writes it first into the recording.

A node process (:func:`run_node`) reads its spec (transport, configuration, sensor set, waypoints,
ports), builds its node and serves it until SIGTERM/SIGINT or, for the planner, the goal.

Over 400 lines because it holds both ends of one protocol between processes: the node side
(:func:`run_node`) and the launcher (:func:`launch`) share the spec (:func:`make_spec`), the stdout line
prefixes (``SUMMARY_PREFIX``, ``PORTS_PREFIX``) and the exit codes (``EXIT_COLLISION``,
``EXIT_UNREACHABLE``), and change together.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
import traceback
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

import numpy as np

from omniant.core.config import apply_overrides, to_dict
from omniant.core.errors import OmniantError
from omniant.core.sensors import SensorSet
from omniant.rosio.transport import Transport
from omniant.rosio.transport_factory import open_transport

__all__ = ["STATUS_PREFIX", "SUMMARY_PREFIX", "LaunchResult", "launch", "node_names", "run_node"]

SUMMARY_PREFIX: Final = "omniant-node-summary "
"""Prefix of the JSON line a node process prints on stdout when it ends."""
STATUS_PREFIX: Final = "omniant-node-status "
"""Prefix of the JSON line of counters a node process prints about once a second while it serves
(the same fields as its summary), which the launcher hands to ``on_progress``."""
STATUS_PERIOD_S: Final = 1.0
PORTS_PREFIX: Final = "omniant-emulator-ports "
"""Prefix of the JSON line the emulator prints once its ptys are ready."""
EXIT_COLLISION: Final = 3
EXIT_UNREACHABLE: Final = 4
"""The planner's exit status when its controller gave the goal up as unreachable."""
_STOP = threading.Event()


class LaunchError(OmniantError):
    """The graph cannot be started or a node spec is wrong; the text names the node and the reason."""


def node_names(sensors: SensorSet | str, emulate: bool) -> list[str]:
    """The node processes of a launch, in start order."""
    names = ["emulator"] if emulate else []
    sensor_set = SensorSet.parse(sensors, "--sensors")
    if sensor_set.uses_lidar:
        names.append("lidar")
    if sensor_set.uses_radar:
        names.append("radar")
    return [*names, "base", "odometry", "perception", "planner"]


# ---------------------------------------------------------------------------------------------- nodes


def _config(spec: Mapping[str, Any]) -> Any:
    from omniant.trials.config import TrialConfig

    return apply_overrides(TrialConfig(), spec["config"], "launch spec config:")


def _transport(spec: Mapping[str, Any], name: str) -> Transport:
    t = spec["transport"]
    options = dict(t.get("options", {}))
    if t["name"] == "zenoh" and t.get("node_names", False):
        options["node_name"] = f"omniant_{name}"
    return open_transport(t["name"], **options)


def _on_signal(_signum: int, _frame: object) -> None:
    _STOP.set()


def _serve(period_s: float, tick: Any) -> int:
    """Call ``tick()`` every ``period_s`` until SIGTERM/SIGINT; returns how many ticks raised.

    A tick that raises is reported on stderr (the first with its traceback) and counted; the node
    keeps serving: a robot's node never dies of one bad cycle."""
    next_t = time.monotonic()
    failures = 0
    while not _STOP.is_set():
        try:
            tick()
        except Exception as exc:
            failures += 1
            if failures == 1:
                traceback.print_exc()
            else:
                print(f"tick failed ({failures}): {type(exc).__name__}: {exc}", file=sys.stderr, flush=True)
        next_t += period_s
        now = time.monotonic()
        if now > next_t:
            next_t = now
        _STOP.wait(max(0.0, next_t - now))
    return failures


def _controller(spec: Mapping[str, Any], config: Any) -> Any:
    from omniant.control.factory import build_controller
    from omniant.trials.config import control_config

    return build_controller(
        control_config(config),
        spec["sensors"],
        np.asarray(spec["waypoints"], dtype=np.float64),
        np.asarray(spec["start_pose"], dtype=np.float64),
    )


def _run_emulator(spec: Mapping[str, Any], config: Any, transport: Transport) -> tuple[dict[str, Any], int]:
    from omniant.emulation.robot import EmulatedRobot
    from omniant.rosio.messages import GROUND_TRUTH_TOPIC, ODOMETRY, cdr, ground_truth_to_msg
    from omniant.sim.course import load_course

    course = load_course(spec["course"])
    code = 0
    with EmulatedRobot(course, config, moving=bool(spec["moving"]), seed=int(spec["seed"])) as emu:
        ports = {
            "lidar": emu.urg.port_name,
            "radar_cli": emu.radar.cli_path,
            "radar_data": emu.radar.data_path,
            "md25": [emu.base.board_a.port, emu.base.board_b.port],
        }
        transport.advertise(GROUND_TRUTH_TOPIC, ODOMETRY)
        print(PORTS_PREFIX + json.dumps(ports), flush=True)

        def tick() -> None:
            nonlocal code
            with emu.lock:
                pose, twist_w = emu.plant.pose.copy(), emu.plant.twist_world.copy()
            now = time.time()
            msg = ground_truth_to_msg(now, pose, twist_w)
            transport.publish(GROUND_TRUTH_TOPIC, ODOMETRY, cdr(msg, ODOMETRY), round(now * 1e9))
            if emu.error is not None or emu.collided:
                code = EXIT_COLLISION if emu.collided else 1
                _STOP.set()

        _serve(0.1, tick)
        with emu.lock:
            pose = emu.plant.pose.copy()
    summary = {
        "node": "emulator",
        "min_distance_m": emu.min_distance_m,
        "collided": emu.collided,
        "collision_time_s": emu.collision_time_s,
        "final_pose": [float(v) for v in pose],
        "error": None if emu.error is None else repr(emu.error),
    }
    return summary, code


def _build(
    name: str, spec: Mapping[str, Any], config: Any, transport: Transport
) -> tuple[Any, Any, list[Any]]:
    """The node, its periodic tick (or None) and its closers."""
    from omniant.graph import nodes as graph
    from omniant.graph.goal import GoalLimits
    from omniant.runtime import devices
    from omniant.trials.config import control_config

    dev = spec.get("devices", {})
    period = control_config(config).control_period_s(spec["sensors"])
    if name == "lidar":
        stream, closers = devices.open_lidar(dev["lidar"])
        lidar = graph.LidarNode(transport, stream)
        return lidar, (0.01, lidar.spin_once), closers
    if name == "radar":
        from omniant.drivers.awr1642 import read_cfg
        from omniant.runtime.devices import MINIMAL_CFG

        cfg = dev.get("radar_cfg")
        lines = read_cfg(Path(cfg)) if cfg else read_cfg(MINIMAL_CFG)
        source, closers = devices.open_radar(dev["radar_cli"], dev["radar_data"], lines, cfg or "minimal cfg")
        radar = graph.RadarNode(transport, source)
        return radar, (0.01, radar.spin_once), closers
    if name == "base":
        md25 = dev["md25"]
        motors, closers = devices.open_motors(md25 if isinstance(md25, int) else tuple(md25), config.motor)
        base = graph.BaseNode(transport, motors, config.robot, cmd_timeout_s=1.5 * period)
        return base, (period, base.tick), [*closers, base.stop]
    if name == "odometry":
        start = np.asarray(spec["start_pose"], dtype=np.float64)
        return graph.OdometryNode(transport, config.robot, start), None, []
    if name == "perception":
        return graph.PerceptionNode(transport, _controller(spec, config)), None, []
    if name == "planner":
        limits = GoalLimits(float(spec.get("goal_bound_m", 100.0)))
        return graph.PlannerNode(transport, _controller(spec, config), limits), None, []
    raise LaunchError(f"node {name!r}: unknown; known: {', '.join(node_names('fusion', True))}")


class _Reporter:
    """Prints ``STATUS_PREFIX`` + the node's counters (its summary, under its lock) every
    ``STATUS_PERIOD_S`` on a daemon thread, until :meth:`stop` (which waits for it, so the final
    summary line is never interleaved with a status line)."""

    def __init__(self, node: Any) -> None:
        self._node, self._stop = node, threading.Event()
        self._thread = threading.Thread(target=self._run, name="omniant-status", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.wait(STATUS_PERIOD_S):
            try:
                with self._node.lock:
                    text = json.dumps(self._node.summary())
            except Exception as exc:  # a status line is a courtesy: never the node's end
                print(f"status: {type(exc).__name__}: {exc}", file=sys.stderr, flush=True)
                continue
            print(STATUS_PREFIX + text, flush=True)

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not threading.current_thread():
            self._thread.join(timeout=5.0)


def run_node(name: str, spec_path: str | os.PathLike[str]) -> int:
    """Serve node ``name`` of the spec at ``spec_path`` until SIGTERM/SIGINT (or the goal, for the
    planner); prints its counters as one JSON line and returns the process exit code."""
    try:
        spec = json.loads(Path(spec_path).read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise LaunchError(f"node {name}: cannot read the spec {spec_path}: {exc}") from None
    signal.signal(signal.SIGTERM, _on_signal)
    signal.signal(signal.SIGINT, _on_signal)
    config = _config(spec)
    transport = _transport(spec, name)
    code = 0
    try:
        if name == "emulator":
            summary, code = _run_emulator(spec, config, transport)
        else:
            node, tick, closers = _build(name, spec, config, transport)
            reporter = _Reporter(node)
            try:
                failures = 0
                if tick is not None:
                    failures = _serve(tick[0], tick[1])
                elif name == "planner":
                    while not _STOP.is_set() and not node.done.wait(0.05):
                        pass
                    if node.done.is_set():
                        time.sleep(0.3)  # let the final zero /cmd_vel reach the base
                        if node.gave_up is not None:
                            code = EXIT_UNREACHABLE
                else:
                    _STOP.wait()
                reporter.stop()
                summary = {**node.summary(), "tick_failures": failures}
            finally:
                reporter.stop()
                node.close()
                for close in reversed(closers):
                    with contextlib.suppress(Exception):
                        close()
    finally:
        transport.close()
    print(SUMMARY_PREFIX + json.dumps(summary), flush=True)
    return code


# ---------------------------------------------------------------------------------------------- launcher


@dataclass
class LaunchResult:
    """How a launch ended: ``reason`` goal | goal_unreachable | timeout | failed | interrupted, node
    summaries by name."""

    reason: str
    time_s: float
    message: str = ""
    summaries: dict[str, dict[str, Any]] = field(default_factory=dict)
    exit_codes: dict[str, int | None] = field(default_factory=dict)

    @property
    def reached(self) -> bool:
        return self.reason == "goal"


def _read_lines(proc: subprocess.Popen[str], sink: list[str], ports: list[dict[str, Any]]) -> None:
    assert proc.stdout is not None
    for line in proc.stdout:
        sink.append(line.rstrip("\n"))
        if line.startswith(PORTS_PREFIX):
            ports.append(json.loads(line[len(PORTS_PREFIX) :]))


@dataclass
class _Proc:
    name: str
    popen: subprocess.Popen[str]
    lines: list[str]
    ports: list[dict[str, Any]]
    reader: threading.Thread
    stderr_path: Path

    def status(self) -> dict[str, Any] | None:
        """The node's newest counters: its summary if it printed one, else its newest status line."""
        for line in reversed(self.lines[-5:]):
            for prefix in (SUMMARY_PREFIX, STATUS_PREFIX):
                if line.startswith(prefix):
                    parsed: dict[str, Any] = json.loads(line[len(prefix) :])
                    return parsed
        return None

    def summary(self) -> dict[str, Any] | None:
        for line in reversed(self.lines):
            if line.startswith(SUMMARY_PREFIX):
                parsed: dict[str, Any] = json.loads(line[len(SUMMARY_PREFIX) :])
                return parsed
        return None

    def last_error(self) -> str:
        try:
            text = self.stderr_path.read_text().strip().splitlines()
        except OSError:
            return ""
        return text[-1] if text else ""


def _spawn(name: str, spec_path: Path, workdir: Path) -> _Proc:
    err = workdir / f"{name}.stderr"
    popen = subprocess.Popen(
        [sys.executable, "-m", "omniant", "node", name, str(spec_path)],
        stdout=subprocess.PIPE,
        stderr=err.open("w"),
        text=True,
        start_new_session=True,  # Ctrl-C in the shell reaches the launcher only; it stops the nodes
    )
    lines: list[str] = []
    ports: list[dict[str, Any]] = []
    reader = threading.Thread(target=_read_lines, args=(popen, lines, ports), daemon=True)
    reader.start()
    return _Proc(name, popen, lines, ports, reader, err)


def _stop_all(procs: Sequence[_Proc], grace_s: float = 5.0) -> None:
    for p in reversed(procs):  # the planner first, the emulator last
        if p.popen.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                p.popen.send_signal(signal.SIGTERM)
    deadline = time.monotonic() + grace_s
    for p in procs:
        try:
            p.popen.wait(max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.popen.kill()
            p.popen.wait()
        p.reader.join(timeout=2.0)


def launch(
    *,
    spec: dict[str, Any],
    emulate: bool,
    timeout_s: float,
    record: Any = None,
    transport: Transport | None = None,
    on_status: Any = None,
    on_progress: Any = None,
) -> LaunchResult:
    """Start the graph of ``spec`` (see :func:`run_node`) as processes and supervise it.

    ``transport``: the launcher's own session (the meeting point the nodes join; also where
    ``record``, an open :class:`omniant.rosio.record.McapRecorder`, takes every topic from).
    ``on_status(text)`` is called with progress lines; ``on_progress(statuses, elapsed_s)``, while the
    nodes run, about every 50 ms with each node's newest counters by name (``STATUS_PREFIX``)."""
    from omniant.graph.nodes import GRAPH_TOPICS, RecorderNode, publish_static_tf
    from omniant.rosio.messages import TF_MESSAGE, TF_STATIC_TOPIC
    from omniant.trials.config import sensor_layout

    say = on_status or (lambda _text: None)
    recorder = None
    if record is not None and transport is not None:  # /tf_static is the launcher's own, written below
        topics = {t: m for t, m in GRAPH_TOPICS.items() if t != TF_STATIC_TOPIC}
        recorder = RecorderNode(transport, record, topics)
    if transport is not None:  # the robot's description, once, transient local (as a launch file's)
        layout, now = sensor_layout(_config(spec)), time.time()
        static = publish_static_tf(transport, layout.lidar_mount, layout.radar_mount, now)
        if record is not None:
            record.write_cdr(TF_STATIC_TOPIC, TF_MESSAGE, static, now)
    names = node_names(spec["sensors"], emulate)
    procs: list[_Proc] = []
    t0 = time.monotonic()
    result = LaunchResult("failed", 0.0)
    with tempfile.TemporaryDirectory(prefix="omniant-launch-") as tmp:
        work = Path(tmp)
        spec_path = work / "spec.json"
        try:
            if emulate:
                spec_path.write_text(json.dumps(spec))
                emu = _spawn("emulator", spec_path, work)
                procs.append(emu)
                deadline = time.monotonic() + 30.0
                while not emu.ports and emu.popen.poll() is None and time.monotonic() < deadline:
                    time.sleep(0.02)
                if not emu.ports:
                    raise LaunchError(f"emulator: no ports within 30 s ({emu.last_error() or 'no output'})")
                spec = {**spec, "devices": {**emu.ports[0], **spec.get("devices", {})}}
                say(f"emulator ready: {emu.ports[0]}")
            spec_path.write_text(json.dumps(spec))
            for name in names:
                if name != "emulator":
                    procs.append(_spawn(name, spec_path, work))
            say("started " + ", ".join(f"{p.name} (pid {p.popen.pid})" for p in procs))
            planner = procs[-1]
            while True:
                if planner.popen.poll() == 0:
                    result = LaunchResult("goal", time.monotonic() - t0)
                    break
                if planner.popen.poll() == EXIT_UNREACHABLE:
                    why = "the planner gave the goal up: closer to an obstacle than the robot may stand"
                    result = LaunchResult("goal_unreachable", time.monotonic() - t0, why)
                    break
                failed = [p for p in procs if p.popen.poll() is not None]
                if failed:
                    p = failed[0]
                    code = p.popen.returncode
                    why = "collision (ground truth)" if code == EXIT_COLLISION else p.last_error()
                    result = LaunchResult(
                        "failed", time.monotonic() - t0, f"{p.name} exited {p.popen.returncode}: {why}"
                    )
                    break
                if time.monotonic() - t0 > timeout_s:
                    why = f"no goal within {timeout_s:.0f} s"
                    result = LaunchResult("timeout", time.monotonic() - t0, why)
                    break
                if on_progress is not None:
                    statuses = {p.name: st for p in procs if (st := p.status()) is not None}
                    on_progress(statuses, time.monotonic() - t0)
                time.sleep(0.05)
        except KeyboardInterrupt:
            result = LaunchResult("interrupted", time.monotonic() - t0, "interrupted (Ctrl-C)")
        finally:
            _stop_all(procs)
            if recorder is not None:
                recorder.close()
        silent = []
        for p in procs:
            summary = p.summary()
            if summary is not None:
                result.summaries[p.name] = summary
            else:
                silent.append(f"{p.name} (exit {p.popen.returncode}: {p.last_error() or 'no output'})")
            result.exit_codes[p.name] = p.popen.returncode
        if silent:
            parts = [m for m in (result.message,) if m] + ["no counters from " + ", ".join(silent)]
            result.message = "; ".join(parts)
    if recorder is not None:
        result.summaries["recorder"] = recorder.summary()
    return result


def make_spec(
    *,
    transport_name: str,
    transport_options: Mapping[str, Any],
    config: Any,
    sensors: str,
    waypoints: Any,
    goal_tolerance_m: float,
    start_pose: Any,
    course: str | None = None,
    moving: bool = False,
    seed: int = 0,
    devices: Mapping[str, Any] | None = None,
    goal_bound_m: float = 100.0,
    node_names_option: bool = False,
) -> dict[str, Any]:
    """The JSON spec every node process of a launch reads."""
    return {
        "transport": {
            "name": transport_name,
            "options": dict(transport_options),
            "node_names": node_names_option,
        },
        "config": to_dict(config),
        "sensors": sensors,
        "waypoints": np.asarray(waypoints, dtype=np.float64).reshape(-1, 2).tolist(),
        "goal_tolerance_m": float(goal_tolerance_m),
        "start_pose": [float(v) for v in np.asarray(start_pose, dtype=np.float64).reshape(3)],
        "course": course,
        "moving": moving,
        "seed": seed,
        "devices": dict(devices or {}),
        "goal_bound_m": goal_bound_m,
    }
