"""``--foxglove [HOST:PORT]`` on ``run``, ``robot`` and ``launch``: the options, and the server and
view each command opens (``omniant.rosio.foxglove``, ``omniant.graph.foxglove_feeds``;
docs/nodes.md, "Live view in Foxglove").

Wiring: ``add_foxglove_args(p)`` where the command's parser is built (``run`` with
``simulated=True``, which adds ``--speed`` and ``--foxglove-wait``), then :func:`run_view`,
:func:`runtime_view` or :func:`launch_view` where it starts. Each returns None without
``--foxglove``. The server binds loopback unless ``--lan``. Its URL goes to stderr. A bad address,
a taken port or a missing foxglove-sdk is an ``OmniantError`` (one line, exit 2), raised before the
run starts.
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import TYPE_CHECKING, Any

from omniant.core.errors import ConfigError

if TYPE_CHECKING:
    from omniant.graph.foxglove_feeds import LaunchView, RuntimeView
    from omniant.rosio.foxglove import FoxgloveServer
    from omniant.rosio.transport import Transport
    from omniant.sim.course import Course
    from omniant.trials.runner import Observer

__all__ = ["add_foxglove_args", "launch_view", "open_foxglove", "run_speed", "run_view", "runtime_view"]


def add_foxglove_args(p: argparse.ArgumentParser, *, simulated: bool = False) -> None:
    """``--foxglove [HOST:PORT]``; for a simulated run (``simulated``) also ``--speed X`` and
    ``--foxglove-wait S``."""
    p.add_argument(
        "--foxglove",
        nargs="?",
        const="",
        default=None,
        metavar="HOST:PORT",
        help="serve a live view to Foxglove on a WebSocket (default 127.0.0.1:8765, every interface with"
        " --lan; port 0: any free one); layout: `omniant foxglove-layout`; needs omniant[foxglove]",
    )
    if simulated:
        p.add_argument(
            "--speed",
            type=float,
            default=None,
            metavar="X",
            help="with --foxglove or --publish: run at X times real time (default: real time with"
            " --foxglove or --publish dds, as fast as it goes with --publish zenoh)",
        )
        p.add_argument(
            "--foxglove-wait",
            type=float,
            default=30.0,
            metavar="S",
            help="with --foxglove: wait up to S s for a client to subscribe before the first cycle"
            " (default 30; 0: do not wait)",
        )


def run_speed(args: argparse.Namespace) -> float | None:
    """``run --speed`` (None if not given) after checking it and ``--foxglove-wait``: a speed only
    paces what is served or published."""
    wait = args.foxglove_wait
    if not (math.isfinite(wait) and wait >= 0.0):
        raise ConfigError("--foxglove-wait", f"need seconds >= 0, got {wait!r}")
    if args.speed is None:
        return None
    if not (math.isfinite(args.speed) and args.speed > 0.0):
        raise ConfigError("--speed", f"need a positive factor of real time, got {args.speed!r}")
    if args.foxglove is None and args.publish is None:
        raise ConfigError("--speed", "paces what is served or published: give --foxglove or --publish")
    return float(args.speed)


def open_foxglove(
    args: argparse.Namespace, command: str, topics: dict[str, str], *, sim_time: bool = False
) -> FoxgloveServer:
    """The server of ``--foxglove`` serving ``topics`` (name -> type), announced on stderr."""
    from omniant.rosio.foxglove import FoxgloveServer, parse_address

    host, port = parse_address(args.foxglove, bool(getattr(args, "lan", False)))
    server = FoxgloveServer(host, port, name=f"omniant {command}", sim_time=sim_time, topics=topics)
    _say(
        f"{command}: Foxglove live view on {server.url} (in Foxglove: Open connection, Foxglove WebSocket;"
        " layout: omniant foxglove-layout > layout.json)"
    )
    return server


def _say(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def run_view(
    args: argparse.Namespace, course: Course, config: Any, speed: float | None, stack: Any
) -> Observer | None:
    """``run --foxglove``: the observer serving the simulated run, paced to ``speed`` (default real
    time); the server closes with ``stack`` (an ``ExitStack``)."""
    if args.foxglove is None:
        return None
    from omniant.graph.foxglove_feeds import run_observer, served_topics

    server = open_foxglove(args, "run", served_topics(config, course=True), sim_time=True)
    stack.callback(server.close)
    return run_observer(
        server,
        course,
        config,
        moving=args.moving,
        speed=1.0 if speed is None else speed,
        wait_s=args.foxglove_wait,
        say=lambda text: _say(f"run: Foxglove: {text}"),
    )


def runtime_view(args: argparse.Namespace, config: Any, course: Course | None) -> RuntimeView | None:
    """``robot --foxglove``: the view whose ``on_cycle`` the runtime calls (``close()`` it)."""
    if getattr(args, "foxglove", None) is None:
        return None
    from omniant.graph.foxglove_feeds import RuntimeView, served_topics

    server = open_foxglove(args, "robot", served_topics(config, course=course is not None))
    return RuntimeView(server, course, moving=args.moving)


def launch_view(
    args: argparse.Namespace, transport: Transport, config: Any, course: Course | None
) -> LaunchView | None:
    """``launch --foxglove``: the bridge of the graph on the launcher's ``transport`` (``close()``
    it; ``on_status`` takes the launch's progress lines)."""
    if getattr(args, "foxglove", None) is None:
        return None
    from omniant.graph.foxglove_feeds import LaunchView, served_topics

    server = open_foxglove(args, "launch", served_topics(config, course=course is not None, graph=True))
    return LaunchView(server, transport, config, course, args.moving)
