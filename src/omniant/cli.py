"""The ``omniant`` command: a thin layer over the library.

Exit codes: 0 success; 1 the trial ran but failed (collision, timeout, stall); 2 bad input (a file, an
argument, a value), reported on one line without a traceback.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from contextlib import ExitStack
from pathlib import Path
from typing import Any

from omniant import __version__
from omniant.core.errors import OmniantError

EXAMPLES = """\
examples:
  omniant courses
  omniant trials --seeds 3 --out out/matrix
  omniant run course1 --sensors lidar --moving --seed 3 --plant prototype --out out/c1
  omniant robot --emulate --course course1 --sensors fusion --publish zenoh
  omniant launch --emulate --course course1 --sensors fusion --transport zenoh --record out/l.mcap
  omniant echo /scan                      (another shell: live scans of the robot or launch)
  omniant send-waypoint 1.0 0.5           (another shell: a new goal)
  omniant graph                           (the nodes and topics, like ros2 node/topic list)
  omniant run my_course.yaml --set avoidance.safety_margin_m=0.08 --set lidar.usable_range_m=3.0
  omniant run course1 --sensors fusion --moving --record out/run.mcap
  omniant replay out/run.mcap --set avoidance.safety_margin_m=0.2
  omniant compare out/l.mcap --seeds 5    (a logged run against its simulation)
"""


def _parser() -> argparse.ArgumentParser:
    from omniant.trials.runner import SENSOR_SETS

    p = argparse.ArgumentParser(
        prog="omniant",
        description="Obstacle detection and collision avoidance for the Omni-ANT omnidirectional robot.",
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--version", action="version", version=f"omniant {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    run = sub.add_parser(
        "run",
        help="simulate one trial on a course and write result.json and trial.png",
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    run.add_argument("course", help="a shipped course name (see `omniant courses`) or a course YAML file")
    run.add_argument("--sensors", choices=SENSOR_SETS, default="lidar", help="sensor set (default: lidar)")
    run.add_argument("--moving", action="store_true", help="add the course's moving obstacles")
    run.add_argument("--seed", type=int, default=0, help="random seed (default: 0); same seed, same trial")
    run.add_argument(
        "--plant", choices=("ideal", "prototype"), default="ideal", help="simulated robot (default: ideal)"
    )
    run.add_argument("--out", type=Path, default=None, help="output folder (default: out/<trial name>)")
    run.add_argument(
        "--record",
        type=Path,
        default=None,
        metavar="FILE.mcap",
        help="record /scan, /radar/points, /odom, /cmd_vel, /clusters to an MCAP file (ROS 2, CDR)",
    )
    run.add_argument(
        "--graph",
        action="store_true",
        help="run the controller as the node graph over the in-process transport (ROS 2 messages)",
    )
    run.add_argument(
        "--publish",
        choices=("zenoh", "dds"),
        default=None,
        help="also publish every cycle's messages live (see `omniant echo`)",
    )
    from omniant.nodes.cli import add_graph_parser, add_launch_parser, add_node_parser, add_transport_args

    add_transport_args(run, with_transport=False)
    run.add_argument(
        "--config",
        type=Path,
        default=None,
        metavar="FILE.yaml",
        help="parameter file: sections (robot, avoidance, ...) of field overrides; --set wins over it",
    )
    run.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="SECTION.FIELD=VALUE",
        help="override a parameter, e.g. avoidance.safety_margin_m=0.08 (repeatable)",
    )

    trials = sub.add_parser(
        "trials",
        help="run the thesis' trial matrix and write results, a summary, figures and index.html",
        epilog="example:\n  omniant trials --seeds 5 --out out/matrix",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    trials.add_argument("--seeds", type=int, default=1, help="seeds 0..K-1 per cell (default: 1)")
    trials.add_argument(
        "--out", type=Path, default=Path("out/trials"), help="output folder (default: out/trials)"
    )
    trials.add_argument(
        "--sensors",
        nargs="+",
        choices=SENSOR_SETS,
        default=list(SENSOR_SETS),
        help=f"sensor sets (default: all: {' '.join(SENSOR_SETS)})",
    )
    trials.add_argument(
        "--plant", choices=("ideal", "prototype"), default="prototype", help="plant (default: prototype)"
    )
    trials.add_argument(
        "--jobs",
        type=int,
        default=None,
        help="worker processes (default: one per core); results do not depend on it",
    )
    trials.add_argument("--no-figures", action="store_true", help="skip the per-cell figures")

    replay = sub.add_parser(
        "replay",
        help="re-run perception and avoidance on a recording and report where decisions differ",
        epilog="examples:\n  omniant replay out/run.mcap\n"
        "  omniant replay out/run.mcap --set avoidance.safety_margin_m=0.2",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    replay.add_argument("log", type=Path, metavar="LOG.mcap", help="a recording of 'omniant run --record'")
    replay.add_argument(
        "--config",
        type=Path,
        default=None,
        metavar="FILE.yaml",
        help="parameter file applied on top of the recorded configuration; --set wins over it",
    )
    replay.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="SECTION.FIELD=VALUE",
        help="override a recorded parameter, e.g. avoidance.safety_margin_m=0.2 (repeatable)",
    )

    sub.add_parser("courses", help="list the shipped courses")

    echo = sub.add_parser(
        "echo",
        help="print live messages of a topic (zenoh: a hub on tcp/127.0.0.1:7447 or joins one; or dds)",
        epilog="examples (two shells):\n  omniant launch --emulate --course course1\n  omniant echo /scan\n"
        "  omniant echo /odom --count 5\n  omniant run course1 --publish zenoh",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    echo.add_argument("topic", help="any topic of the graph: /scan, /radar/points, /joint_states, /odom, ...")
    echo.add_argument("--count", type=int, default=10, help="stop after this many messages (default 10)")
    echo.add_argument(
        "--timeout", type=float, default=60.0, help="give up after this many seconds (default 60)"
    )
    add_transport_args(echo)

    send = sub.add_parser(
        "send-waypoint",
        help="send a goal (PoseStamped on /goal_pose) or, with --then, a route (Path on /waypoints)"
        " to a running `omniant robot --publish` or `omniant launch`",
        epilog="examples (two shells):\n"
        "  omniant launch --emulate --course course1\n"
        "  omniant send-waypoint 1.0 0.5\n"
        "  omniant send-waypoint 1.0 0.5 --then 2.0,-0.5 3.0,0.0   # a route",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    send.add_argument("x", type=float, help="goal x in metres (the robot's world frame)")
    send.add_argument("y", type=float, help="goal y in metres")
    add_transport_args(send)
    send.add_argument(
        "--then",
        nargs="+",
        default=None,
        metavar="X,Y",
        help="more waypoints after X Y: sent as one route (nav_msgs/msg/Path on /waypoints)",
    )
    send.add_argument("--repeat", type=int, default=5, help="send the goal N times over ~1 s (default 5)")
    send.add_argument(
        "--timeout",
        type=float,
        default=5.0,
        metavar="S",
        help="wait at most S s for a subscriber to the goal's topic; none: exit 1 (default 5)",
    )

    from omniant.runtime.cli import add_robot_parser

    add_robot_parser(sub)
    add_launch_parser(sub)
    add_node_parser(sub)
    add_graph_parser(sub)
    from omniant.nodes.compare import add_compare_parser

    add_compare_parser(sub)
    return p


def _cmd_run(args: argparse.Namespace) -> int:
    from omniant.sim.course import load_course
    from omniant.trials.config import load_config_file, merge_overrides, parse_set_options
    from omniant.trials.runner import CycleRecord, Drive, Observer
    from omniant.trials.trial import run_trial, summary_line, write_result

    course = load_course(args.course)
    from_file = load_config_file(args.config) if args.config is not None else {}
    overrides = merge_overrides(from_file, parse_set_options(args.overrides))

    with ExitStack() as stack:
        observers: list[Observer] = []
        recorder = None
        if args.publish is not None:
            from omniant.nodes.cli import open_cli_transport
            from omniant.nodes.live import publishing_observer

            args.transport = args.publish
            transport, where, _ = open_cli_transport(args, "peer")
            print(f"publishing on {where}", file=sys.stderr, flush=True)
            stack.callback(transport.close)
            observers.append(publishing_observer(transport))
        if args.record is not None:
            from omniant.nodes.record import RUN_METADATA, McapRecorder, run_metadata, trial_observer
            from omniant.trials.config import resolve_config

            course_id = str(args.course)
            if Path(course_id).is_file():
                course_id = str(Path(course_id).resolve())  # a replay may run from another folder
            config = resolve_config(course, args.plant, overrides)  # what run_trial resolves
            meta = run_metadata(
                course_id, moving=args.moving, sensors=args.sensors, seed=args.seed, plant=args.plant,
                config=config,
            )  # fmt: skip
            recorder = stack.enter_context(McapRecorder(args.record))
            recorder.add_metadata(RUN_METADATA, meta)  # first: a run cut short still says what it was
            observers.append(trial_observer(recorder))

        def observe(rec: CycleRecord) -> None:
            for o in observers:
                o(rec)

        drive: Drive | None = None
        if args.graph:
            from omniant.nodes.graph import graph_drive as drive
        result = run_trial(
            course,
            sensors=args.sensors,
            moving=args.moving,
            seed=args.seed,
            plant_preset=args.plant,
            overrides=overrides,
            observer=observe if observers else None,
            drive=drive,
        )
    if recorder is not None:
        counts = ", ".join(f"{t} {n}" for t, n in sorted(recorder.counts.items()))
        print(f"recorded {args.record}: {counts}")
    name = f"{course.name}{'-moving' if args.moving else ''}-{args.sensors}-{args.plant}-s{args.seed}"
    out = args.out if args.out is not None else Path("out") / name
    json_path, png_path = write_result(result, out)
    print(summary_line(result))
    print(f"wrote {json_path} and {png_path}")
    return 0 if result.metrics["success"] else 1


def _cmd_echo(args: argparse.Namespace) -> int:
    from omniant.nodes.cli import open_cli_transport
    from omniant.nodes.live import echo

    if args.count < 1:
        raise OmniantError(f"--count: expected at least 1, got {args.count}")
    with ExitStack() as stack:
        transport, where, _ = open_cli_transport(args, "hub")
        stack.callback(transport.close)
        print(f"{where} for {args.topic}", file=sys.stderr, flush=True)
        got = echo(transport, args.topic, count=args.count, timeout_s=args.timeout, out=sys.stdout)
    if got < args.count:
        print(f"omniant echo: {got} of {args.count} messages within {args.timeout} s", file=sys.stderr)
        return 1
    return 0


def _cmd_send_waypoint(args: argparse.Namespace) -> int:
    import math
    import time

    import numpy as np

    from omniant.nodes.cli import open_cli_transport
    from omniant.nodes.goal import (
        GOAL_TOPIC,
        PATH,
        POSE_STAMPED,
        WAYPOINTS_TOPIC,
        goal_cdr,
        path_cdr,
        wait_for_subscribers,
    )

    if args.repeat < 1:
        raise OmniantError(f"--repeat: expected at least 1, got {args.repeat}")
    if not (math.isfinite(args.timeout) and args.timeout > 0.0):
        raise OmniantError(f"send-waypoint --timeout: expected positive seconds, got {args.timeout}")
    if not (math.isfinite(args.x) and math.isfinite(args.y)):
        raise OmniantError(f"send-waypoint: X and Y must be finite metres, got {args.x}, {args.y}")
    stamp_s = time.time()
    points = [(args.x, args.y)]
    for text in args.then or []:
        try:
            x, y = (float(v) for v in text.split(","))
        except ValueError:
            raise OmniantError(f"send-waypoint --then: expected X,Y in metres, got {text!r}") from None
        if not (math.isfinite(x) and math.isfinite(y)):
            raise OmniantError(f"send-waypoint --then: X and Y must be finite metres, got {text!r}")
        points.append((x, y))
    if len(points) > 1:
        topic, msgtype, data = WAYPOINTS_TOPIC, PATH, path_cdr(np.array(points), stamp_s)
    else:
        topic, msgtype, data = GOAL_TOPIC, POSE_STAMPED, goal_cdr(args.x, args.y, stamp_s)
    with ExitStack() as stack:
        transport, where, _ = open_cli_transport(args, "peer")
        stack.callback(transport.close)
        receivers = wait_for_subscribers(transport, topic, msgtype, args.timeout)
        if not receivers:
            print(
                f"omniant send-waypoint: no subscriber on {topic} within {args.timeout:g} s ({where}); "
                "nothing sent",
                file=sys.stderr,
            )
            return 1
        gap = 1.0 / max(1, args.repeat - 1) if args.repeat > 1 else 0.0
        for i in range(args.repeat):
            # the same goal and stamp each time: the robot applies it once and counts the repeats
            if i > 0:
                time.sleep(gap)
            transport.publish(topic, msgtype, data, round(stamp_s * 1e9))
    what = ", ".join(f"({x:.3f}, {y:.3f})" for x, y in points)
    print(
        f"sent {'route' if len(points) > 1 else 'goal'} {what} m on {topic} {args.repeat} times "
        f"to {', '.join(receivers)}"
    )
    return 0


def _cmd_trials(args: argparse.Namespace) -> int:
    import time

    from omniant.trials.matrix import cells, default_jobs, run_matrix
    from omniant.trials.report import write_reports

    if args.seeds < 1:
        raise OmniantError(f"--seeds: expected at least 1, got {args.seeds}")
    jobs = default_jobs() if args.jobs is None else args.jobs
    if jobs < 1:
        raise OmniantError(f"--jobs: expected at least 1, got {jobs}")
    cell_list = cells(args.sensors)
    t0 = time.perf_counter()

    def progress(done: int, total: int, row: dict[str, Any]) -> None:
        verdict = "ok" if row["success"] else f"FAIL ({row['end_reason']})"
        print(
            f"[{done:>{len(str(total))}}/{total}] {row['cell']} seed {row['seed']}: {verdict}, "
            f"min distance {float(row['min_distance_m']):.3f} m  ({time.perf_counter() - t0:.1f} s)",
            file=sys.stderr,
            flush=True,
        )

    figures = None if args.no_figures else args.out / "figures"
    rows = run_matrix(
        cell_list, args.seeds, plant=args.plant, figures_dir=figures, jobs=jobs, progress=progress
    )
    paths = write_reports(rows, args.out, args.plant)
    failed = sum(not r["success"] for r in rows)
    print(
        f"{len(rows)} trials ({len(cell_list)} cells x {args.seeds} seeds) in "
        f"{time.perf_counter() - t0:.1f} s: {len(rows) - failed} reached the waypoint, {failed} failed"
    )
    print(f"wrote {paths['summary']}, {paths['csv']}, {paths['json']}, {paths['html']}")
    return 0 if failed == 0 else 1


def _cmd_replay(args: argparse.Namespace) -> int:
    from omniant.nodes.replay import replay
    from omniant.trials.config import load_config_file, merge_overrides, parse_set_options

    from_file = load_config_file(args.config) if args.config is not None else {}
    report = replay(args.log, merge_overrides(from_file, parse_set_options(args.overrides)))
    print(report.summary())
    return 0


def _cmd_courses(_: argparse.Namespace) -> int:
    from omniant.sim.course import shipped_courses

    for name, description in shipped_courses():
        print(f"{name:10s} {description}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``omniant`` console script."""
    args = _parser().parse_args(argv)
    if args.command in ("run", "robot", "launch"):  # SIGTERM ends them as Ctrl-C does: files closed
        from omniant.nodes.interrupts import interrupt_on_signals

        with interrupt_on_signals():
            return _dispatch(args)
    return _dispatch(args)


def _dispatch(args: argparse.Namespace) -> int:
    try:
        if args.command == "run":
            return _cmd_run(args)
        if args.command == "courses":
            return _cmd_courses(args)
        if args.command == "trials":
            return _cmd_trials(args)
        if args.command == "echo":
            return _cmd_echo(args)
        if args.command == "send-waypoint":
            return _cmd_send_waypoint(args)
        if args.command == "replay":
            return _cmd_replay(args)
        if args.command == "launch":
            from omniant.nodes.cli import run_launch

            return run_launch(args)
        if args.command == "graph":
            from omniant.nodes.cli import run_graph

            return run_graph(args)
        if args.command == "node":
            from omniant.nodes.launch import run_node

            return run_node(args.name, args.spec)
        if args.command == "compare":
            from omniant.nodes.compare import run_compare

            return run_compare(args)
        if args.command == "robot":
            from omniant.runtime.cli import run_robot

            return run_robot(args)
    except OmniantError as e:
        print(f"omniant: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"omniant {args.command}: interrupted", file=sys.stderr)
        return 130
    return 2  # pragma: no cover - argparse rejects unknown commands


if __name__ == "__main__":
    sys.exit(main())
