"""Command-line surface of the node network: transport options, ``launch`` and ``node``.

Every networked command (``echo``, ``send-waypoint``, ``launch``, ``run --publish``, ``robot
--publish``) takes the same options (:func:`add_transport_args`):

- ``--transport zenoh|dds`` (default zenoh);
- ``--listen EP`` / ``--connect EP`` (Zenoh endpoints, repeatable);
- ``--lan``: also reach other machines (Zenoh listens on every interface, ``tcp/0.0.0.0:7447``, and
  accepts non-loopback endpoints; DDS uses Cyclone's default interfaces and multicast discovery).
  Without it everything stays on the loopback interface;
- ``--domain N``: ROS_DOMAIN_ID (default: the environment's ``ROS_DOMAIN_ID``, else 0).

Roles (:func:`open_cli_transport`): a *hub* (``echo``, ``launch``, ``robot --publish``) stands in
for ``rmw_zenohd``: it listens on ``tcp/127.0.0.1:7447``, and if that is taken (another hub or a
real ``rmw_zenohd`` is there) it connects to it as a peer; a *peer* (``send-waypoint``, ``run
--publish``) connects to ``tcp/127.0.0.1:7447``. So ``omniant launch`` in one shell and ``omniant
echo /scan`` or ``omniant send-waypoint X Y`` in another find each other with no options.
``launch --foxglove`` serves the graph to Foxglove (``omniant.commands.foxglove``).
"""

from __future__ import annotations

import argparse
import os
import re
import sys
from typing import Any, Final

from omniant.core.errors import ConfigError
from omniant.rosio.transport import Transport, TransportError
from omniant.rosio.transport_factory import open_transport

__all__ = [
    "add_graph_parser",
    "add_launch_parser",
    "add_node_parser",
    "add_transport_args",
    "cli_node_name",
    "open_cli_transport",
    "run_graph",
    "run_launch",
]

HUB_ENDPOINT: Final = "tcp/127.0.0.1:7447"
LAN_HUB_ENDPOINT: Final = "tcp/0.0.0.0:7447"


def add_transport_args(p: argparse.ArgumentParser, *, with_transport: bool = True) -> None:
    """``--transport``, ``--listen``, ``--connect``, ``--lan``, ``--domain`` (module docstring)."""
    if with_transport:
        p.add_argument(
            "--transport", choices=("zenoh", "dds"), default="zenoh", help="middleware (default zenoh)"
        )
    p.add_argument(
        "--listen", action="append", default=None, metavar="ENDPOINT", help="zenoh endpoint to listen on"
    )
    p.add_argument(
        "--connect", action="append", default=None, metavar="ENDPOINT", help="zenoh endpoint to connect to"
    )
    p.add_argument(
        "--lan",
        action="store_true",
        help="reach other machines (default: loopback only): zenoh on every interface, DDS multicast,"
        " --foxglove on 0.0.0.0",
    )
    p.add_argument("--domain", type=int, default=None, metavar="N", help="ROS_DOMAIN_ID (default: env or 0)")


def _domain(args: argparse.Namespace) -> int:
    if getattr(args, "domain", None) is not None:
        return int(args.domain)
    text = os.environ.get("ROS_DOMAIN_ID", "0") or "0"
    try:
        return int(text)
    except ValueError:
        raise ConfigError("ROS_DOMAIN_ID", f"expected an integer, got {text!r}") from None


def transport_options(args: argparse.Namespace, role: str) -> tuple[str, dict[str, Any], str]:
    """``(name, options, description)`` of the session a command opens, without opening it."""
    kind = getattr(args, "transport", None) or "zenoh"
    lan = bool(getattr(args, "lan", False))
    domain = _domain(args)
    if kind == "dds":
        if args.listen or args.connect:
            raise ConfigError("--listen/--connect", "zenoh endpoints; DDS finds its peers by discovery")
        return "dds", {"domain_id": domain, "allow_remote": lan}, f"DDS domain {domain}"
    base = {"domain_id": domain, "allow_remote": lan}
    if args.listen:
        return "zenoh", {**base, "mode": "router", "listen": args.listen, "connect": args.connect or []}, (
            f"zenoh router listening on {', '.join(args.listen)}"
        )
    if args.connect or role == "peer":
        connect = args.connect or [HUB_ENDPOINT]
        where = f"zenoh peer connecting to {', '.join(connect)}"
        return "zenoh", {**base, "mode": "peer", "connect": connect}, where
    listen = [LAN_HUB_ENDPOINT if lan else HUB_ENDPOINT]
    return "zenoh", {**base, "mode": "router", "listen": listen, "connect": []}, (
        f"zenoh router listening on {listen[0]}"
    )


def cli_node_name(command: str, pid: int | None = None) -> str:
    """The ROS node name a helper command's session takes: ``omniant_<command>_<pid>`` (``-`` becomes
    ``_``; ``pid`` defaults to this process's), so two helpers (``echo`` in one shell,
    ``send-waypoint`` in another, or two ``echo``) are two nodes in ``omniant graph`` / ``ros2 node
    list``, not one ``/omniant`` seen twice."""
    stem = re.sub(r"[^A-Za-z0-9_]", "_", command) or "cli"
    return f"omniant_{stem}_{os.getpid() if pid is None else pid}"


def open_cli_transport(
    args: argparse.Namespace, role: str, node_name: str | None = None
) -> tuple[Transport, str, dict[str, Any]]:
    """Open the session of a command in ``role`` ``"hub"`` or ``"peer"`` (module docstring), as node
    ``node_name`` (default :func:`cli_node_name` of ``args.command``).

    Returns the transport, a description, and the options a *node* process should use to join it
    (peer mode, connecting to where this session listens)."""
    if node_name is None:
        node_name = cli_node_name(str(getattr(args, "command", None) or "cli"))
    name, options, where = transport_options(args, role)
    if name == "dds":
        return open_transport(name, **options), where, options
    named = {"node_name": node_name}
    try:
        transport = open_transport(name, **options, **named)
    except TransportError:
        if role != "hub" or args.listen or options["mode"] != "router":
            raise
        # the hub's endpoint is taken (another omniant hub or rmw_zenohd): join it as a peer
        options = {k: v for k, v in options.items() if k != "listen"}
        options.update(mode="peer", connect=[HUB_ENDPOINT])
        transport = open_transport(name, **options, **named)
        where = f"zenoh peer connecting to {HUB_ENDPOINT} (a router was already there)"
    join = dict(options)
    if join.get("mode") == "router":
        endpoints = [e.replace("0.0.0.0", "127.0.0.1") for e in join.pop("listen")]
        join.update(mode="peer", connect=endpoints)
    return transport, where, join


# ---------------------------------------------------------------------------------------------- launch

EXAMPLES = """\
examples:
  omniant launch --emulate --course course1 --sensors fusion --transport zenoh
      (in other shells: omniant echo /scan; omniant send-waypoint 1.0 0.5)
  omniant launch --emulate --course course2 --moving --sensors lidar --record out/launch.mcap
  omniant launch --lidar /dev/ttyACM0 --md25 /dev/ttyAMA1,/dev/ttyAMA2 --waypoints 2,0 --sensors lidar --lan
"""


def add_launch_parser(subparsers: Any) -> None:
    """``omniant launch``: the node graph as separate processes."""
    p = subparsers.add_parser(
        "launch",
        help="start the node graph as separate processes (emulated with --emulate, else the real robot)",
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    from omniant.commands.foxglove import add_foxglove_args
    from omniant.commands.robot import add_device_args

    add_device_args(p)
    add_transport_args(p)
    p.add_argument("--record", metavar="FILE.mcap", default=None, help="record every topic of the graph")
    add_foxglove_args(p)


def run_launch(args: argparse.Namespace) -> int:
    """Run ``omniant launch``; returns the exit code (0: goal reached, no collision)."""
    import numpy as np

    from omniant.commands.robot import run_config
    from omniant.graph.launch import launch, make_spec

    if args.emulate:
        course, config = run_config(args)
        assert course is not None  # --emulate
        waypoints = course.waypoints if not args.waypoints else np.asarray(args.waypoints, dtype=np.float64)
        tolerance, start, course_name = course.goal_tolerance_m, course.start_pose, args.course
        devices: dict[str, Any] = {"radar_cfg": args.radar_cfg} if args.radar_cfg else {}
    else:
        from omniant.commands.robot import real_devices

        if not args.waypoints:
            raise ConfigError("--waypoints", "give at least one waypoint X,Y (metres, from the start pose)")
        course, config = run_config(args)  # no course on the real robot
        devices = real_devices(args)
        waypoints = np.asarray(args.waypoints, dtype=np.float64)
        tolerance, start, course_name = args.goal_tolerance, np.zeros(3), None
    timeout = config.loop.timeout_s if args.timeout is None else args.timeout
    transport, where, join = open_cli_transport(args, "hub", "omniant_launch")
    recorder = view = None
    try:
        from omniant.commands.foxglove import launch_view

        view = launch_view(args, transport, config, course)
        name = getattr(args, "transport", "zenoh")
        spec = make_spec(
            transport_name=name,
            transport_options=join,
            config=config,
            sensors=args.sensors,
            waypoints=waypoints,
            goal_tolerance_m=tolerance,
            start_pose=start,
            course=course_name,
            moving=args.moving,
            seed=args.seed,
            devices=devices,
            goal_bound_m=args.goal_bound,
            node_names_option=name == "zenoh",
        )
        if args.record:
            from omniant.rosio.record import RUN_METADATA, McapRecorder, run_metadata

            recorder = McapRecorder(args.record).open()
            meta = run_metadata(
                course_name or "none",
                moving=args.moving,
                sensors=args.sensors,
                seed=args.seed,
                plant=args.plant if args.emulate else "robot",
                config=config,
                source="emulated" if args.emulate else "robot",
            )
            recorder.add_metadata(RUN_METADATA, {**meta, **route_metadata(waypoints, start, tolerance)})
        print(f"launch: {where}", file=sys.stderr)
        progress = None
        if not args.quiet:
            from omniant.runtime.status import StatusThrottle

            throttle = StatusThrottle(lambda text: print(text, file=sys.stderr, flush=True))

            def progress(statuses: dict[str, dict[str, Any]], elapsed_s: float) -> None:
                throttle(lambda: launch_status(statuses, elapsed_s))

        result = launch(
            spec=spec,
            emulate=args.emulate,
            timeout_s=timeout,
            record=recorder,
            transport=transport,
            on_status=lambda text: _launch_status(text, view),
            on_progress=progress,
        )
    finally:
        for part in (view, recorder):
            if part is not None:
                part.close()
        transport.close()
    print(_summary(result, args, config.navigation.planner))
    if recorder is not None:
        counts = ", ".join(f"{t} {n}" for t, n in sorted(recorder.counts.items()))
        print(f"recorded {args.record}: {counts}")
    emu = result.summaries.get("emulator", {})
    return 0 if result.reached and not emu.get("collided", False) else 1


def _launch_status(text: str, view: Any) -> None:
    print(f"launch: {text}", file=sys.stderr)
    if view is not None:  # "emulator ready" starts the Foxglove view's movers
        view.on_status(text)


def launch_status(statuses: dict[str, dict[str, Any]], elapsed_s: float) -> str:
    """The launch's status line (``omniant.commands.robot.status_line``) from the nodes' newest
    counters: the cycle is the odometry's ``/odom`` count, the pose the planner's last estimate, the
    goal its last waypoint, the stops the base's (command timeouts and encoder failures), the rejects
    every node's rejected messages and the planner's rejected goals."""
    import math

    from omniant.runtime.status import status_line

    odo, planner, base = (statuses.get(n, {}) for n in ("odometry", "planner", "base"))
    pose, goal = planner.get("pose_estimate"), planner.get("goal")
    gap = None if pose is None or goal is None else math.hypot(pose[0] - goal[0], pose[1] - goal[1])
    stops = int(base.get("timeout_stops", 0)) + int(base.get("encoder_errors", 0))
    rejects = sum(sum(v.get("rejected", {}).values()) for v in statuses.values())
    rejects += int(planner.get("goals_rejected", 0))
    cycle = int(odo.get("published", {}).get("/odom", 0))
    return status_line("launch", cycle, elapsed_s, pose, gap, stops, rejects)


def _summary(result: Any, args: argparse.Namespace, planner: str) -> str:
    s = result.summaries
    head = f"launch ({args.sensors}, {planner}, {len(result.exit_codes)} processes): {result.reason}"
    parts = [f"{head} after {result.time_s:.1f} s"]
    if "planner" in s:
        pub = s["planner"].get("published", {}).get("/cmd_vel", 0)
        parts.append(f"{pub} commands; {s['planner'].get('goals', '')}")
        gave_up = s["planner"].get("goal_unreachable")
        if gave_up:
            x, y, gap = gave_up
            parts.append(f"gave up the goal ({x:.3f}, {y:.3f}), stopped {gap:.3f} m from it (odometry)")
    if "perception" in s:
        parts.append(f"stale cycles {s['perception'].get('stale_cycles', 0)}")
    if "base" in s:
        b = s["base"]
        parts.append(
            f"base: command timeouts {b.get('timeout_stops', 0)}, encoder errors {b.get('encoder_errors', 0)}"
        )
    rejected = {name: sum(v.get("rejected", {}).values()) for name, v in s.items() if v.get("rejected")}
    parts.append(f"rejected messages {sum(rejected.values())}")
    if "emulator" in s:
        e = s["emulator"]
        parts.append(
            f"ground truth: min distance {e['min_distance_m']:.3f} m, "
            + ("COLLISION" if e["collided"] else "no collision")
        )
    if result.message:
        parts.append(result.message)
    return "; ".join(parts)


def route_metadata(waypoints: Any, start_pose: Any, goal_tolerance_m: float) -> dict[str, str]:
    """The route of a robot or launch run as MCAP metadata strings (what a replay rebuilds)."""
    import json

    import numpy as np

    return {
        "waypoints": json.dumps(np.asarray(waypoints, dtype=np.float64).reshape(-1, 2).tolist()),
        "start_pose": json.dumps([float(v) for v in np.asarray(start_pose, dtype=np.float64).reshape(3)]),
        "goal_tolerance_m": repr(float(goal_tolerance_m)),
    }


def add_graph_parser(subparsers: Any) -> None:
    """``omniant graph``: the ROS 2 graph on Zenoh (nodes, topics, types, QoS), from liveliness tokens."""
    p = subparsers.add_parser(
        "graph",
        help="list the nodes and topics on zenoh (like `ros2 node list` / `ros2 topic list -t`)",
        epilog="example (two shells):\n  omniant launch --emulate\n  omniant graph --what topics",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--what", choices=("nodes", "topics", "all"), default="all", help="default: all")
    p.add_argument("--wait", type=float, default=1.0, metavar="S", help="collect tokens for S s (default 1)")
    add_transport_args(p, with_transport=False)


def run_graph(args: argparse.Namespace) -> int:
    """Print the graph; exit 1 if nothing was seen."""
    import time

    try:
        from omniant.rosio.zenoh_transport import format_graph, graph
    except ImportError as exc:
        raise TransportError(
            f"omniant graph needs the eclipse-zenoh package ({exc}): pip install 'omniant[zenoh]'"
        ) from None

    args.transport = "zenoh"
    name, options, where = transport_options(args, "peer")
    transport = open_transport(name, **options, node_name="_omniant_cli")
    try:
        time.sleep(min(args.wait, 0.5))  # let the session connect before asking
        g = graph(transport, timeout_s=args.wait)  # type: ignore[arg-type]
    finally:
        transport.close()
    text = format_graph(g, args.what)
    print(text if text else f"nothing on {where}")
    if g.rejected:
        print(f"({len(g.rejected)} malformed tokens skipped)", file=sys.stderr)
    return 0 if text else 1


def add_node_parser(subparsers: Any) -> None:
    """``omniant node NAME SPEC``: one node process of a launch (started by ``omniant launch``)."""
    p = subparsers.add_parser("node", help="run one node of a launch (started by `omniant launch`)")
    p.add_argument("name", help="emulator, lidar, radar, base, odometry, perception or planner")
    p.add_argument("spec", help="the launch's JSON spec file")
