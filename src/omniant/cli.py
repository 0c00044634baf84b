"""The ``omniant`` command: a thin layer over the library.

Exit codes mean the same for every command (``EXIT_CODES``, shown in each command's ``--help`` and in
the README): 0 done (for ``run``, ``robot`` and ``launch``: the goal reached without a collision);
1 done but failed, or stopped by something other than bad input; 2 bad input (a file, an argument, a
value), reported on one line without a traceback and before any output is opened; 130 interrupted.

Over 400 lines because it is where every command meets: the parser with each subcommand's options, the
exit-code table every ``--help`` prints, the dispatcher that turns errors into those codes, and the
handlers of the commands small enough to need no module of their own (run, replay, echo,
send-waypoint). Larger commands already live in ``omniant.commands``, ``omniant.graph`` and ``omniant.logs``.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable, Sequence
from contextlib import ExitStack
from pathlib import Path
from typing import TypeVar

from omniant import __version__
from omniant.core.errors import OmniantError

T = TypeVar("T")

EXAMPLES = """\
examples:
  omniant courses
  omniant trials --seeds 3 --out out/matrix
  omniant campaign my_spec.yaml --out out/c1 --jobs 2   (rerun the same command to resume)
  omniant run course1 --sensors lidar --moving --seed 3 --plant prototype --out out/c1
  omniant robot --emulate --course course1 --sensors fusion --publish zenoh
  omniant launch --emulate --course course1 --sensors fusion --transport zenoh --record out/l.mcap
  omniant echo /scan                      (another shell: live scans of the robot or launch)
  omniant send-waypoint 1.0 0.5           (another shell: a new goal)
  omniant graph                           (the nodes and topics, like ros2 node/topic list)
  omniant run my_course.yaml --set avoidance.safety_margin_m=0.08 --set lidar.usable_range_m=3.0
  omniant run course1 --planner omniant   (the navigation preset; also on replay, trials, robot, launch)
  omniant run course1 --sensors fusion --moving --record out/run.mcap
  omniant replay out/run.mcap --set avoidance.safety_margin_m=0.2
  omniant compare out/l.mcap --seeds 5    (a logged run against its simulation)
"""

EXIT_CODES: dict[str, str] = {
    "run": "0 the robot reached its last waypoint without a collision; 1 the trial ran and failed "
    "(collision, timeout, stall, a goal given up as unreachable); 2 bad input (course, parameters, seed, "
    "--out, --record, --animate), reported before anything is written",
    "trials": "0 the experiment ran to the end (failed trials are results, counted in the table); "
    "1 it stopped (a worker process died): stored trials stay and the same command goes on from there; "
    "2 bad input, before anything is written; 130 interrupted (a rerun goes on)",
    "campaign": "0 the campaign ran to the end (failed trials are results); 1 it stopped (a worker process "
    "died): stored trials stay and the same command goes on from there; 2 bad input (spec, --out, --jobs, "
    "--executor), "
    "before anything is written; 130 interrupted (a rerun goes on)",
    "bench-nav": "0 the benchmark ran to the end (failed runs are results, counted in the table); "
    "1 it stopped (a worker process died), nothing written; 2 bad input, before any run",
    "courses": "0 listed, drawn (--show), printed (--export) or converted (--import-irsim); 2 bad input (an "
    "unknown course, an unreadable or invalid course or world file, an --out that cannot be written), "
    "nothing written",
    "foxglove-layout": "0 printed",
    "replay": "0 replayed (decisions that differ are reported, not an error); 2 bad input (an unreadable "
    "or empty recording, a bad --config or --set)",
    "compare": "0 compared, figure and JSON written; 2 bad input (an unreadable log, an unknown course, a "
    "bad --set) or outputs that cannot be written",
    "robot": "0 the last waypoint was reached (emulated: without a collision in ground truth); 1 the run "
    "failed (timeout, collision, a goal given up as unreachable, a fault stop, Ctrl-C or SIGTERM); 2 bad "
    "input (ports, files, values)",
    "launch": "0 the planner reached the last waypoint without a collision; 1 the run failed (a node "
    "exited, collision, a goal given up as unreachable, timeout, Ctrl-C or SIGTERM); 2 bad input",
    "echo": "0 --count messages printed; 1 fewer arrived within --timeout; 2 bad input or no transport",
    "send-waypoint": "0 sent; 1 fewer than --subscribers (default 1) subscribers on the topic within "
    "--timeout, nothing sent; 2 bad input or no transport",
    "graph": "0 nodes or topics listed; 1 nothing seen within --wait; 2 bad input or eclipse-zenoh "
    "missing",
    "node": "(a process of `omniant launch`) 0 stopped; the emulator exits 1 on an emulator error and 3 "
    "on a collision; the planner 4 when it gave the goal up as unreachable; 2 a bad spec",
}
"""What each command's exit status means; every command also exits 2 on a usage error (argparse) and
130 when Ctrl-C (or SIGTERM, for run) interrupts it outside the robot loop, and 141 (quietly) when the
reader of its output goes away. An unexpected internal error (a bug) prints a traceback and exits 1."""

EXIT_BROKEN_PIPE = 141
"""128 + SIGPIPE, what a shell reports for a tool its pipe's reader closed on (``| head``)."""

EXIT_CODES_COMMON = (
    "any command: 2 on a usage error; 130 interrupted (Ctrl-C); 141 its output pipe was closed (| head); "
    "a traceback and 1 on an internal error"
)


def _exit_codes_epilog(command: str) -> str:
    import textwrap

    lines = [textwrap.fill(t, 96, initial_indent="  ", subsequent_indent="    ") for t in
             (EXIT_CODES[command], f"({EXIT_CODES_COMMON})")]  # fmt: skip
    return "exit codes:\n" + "\n".join(lines)


def _parser() -> argparse.ArgumentParser:
    from omniant.core.sensors import SENSOR_SETS

    p = argparse.ArgumentParser(
        prog="omniant",
        description="Obstacle detection and collision avoidance for the Omni-ANT omnidirectional robot.",
        epilog=EXAMPLES
        + "\nexit codes: 0 done; 1 done but failed, or stopped; 2 bad input (one line, nothing written);\n"
        "130 interrupted. `omniant COMMAND --help` says what each means for COMMAND.",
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
        "--animate",
        type=Path,
        default=None,
        metavar="FILE.gif|FILE.mp4",
        help="also write the trial as an animation: robot, movers, path, LIDAR beams and RADAR points, a"
        " frame every 2 cycles at 10 frames/s (GIF via Pillow; MP4 needs ffmpeg)",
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
        help="also publish every cycle's messages live (see `omniant echo`); with dds, first wait up to"
        " 5 s for a subscriber to match, then send the cycles at real time, so a late-discovering"
        " subscriber gets the whole run",
    )
    from omniant.commands.foxglove import add_foxglove_args
    from omniant.commands.nodes import (
        add_graph_parser,
        add_launch_parser,
        add_node_parser,
        add_transport_args,
    )
    from omniant.commands.params import add_parameter_args

    add_transport_args(run, with_transport=False)
    add_foxglove_args(run, simulated=True)
    add_parameter_args(run, on="the course's parameters")

    from omniant.commands.trials import add_trials_parser

    add_trials_parser(sub)

    replay = sub.add_parser(
        "replay",
        help="re-run perception and avoidance on a recording and report where decisions differ",
        epilog="examples:\n  omniant replay out/run.mcap\n"
        "  omniant replay out/run.mcap --set avoidance.safety_margin_m=0.2",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    replay.add_argument("log", type=Path, metavar="LOG.mcap", help="a recording of 'omniant run --record'")
    add_parameter_args(replay, on="the recorded configuration")

    from omniant.commands.courses import add_courses_parser

    add_courses_parser(sub)

    sub.add_parser(
        "foxglove-layout",
        help="print the Foxglove layout for --foxglove (omniant foxglove-layout > layout.json; in Foxglove:"
        " Layouts, Import from file)",
    )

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
    send.add_argument(
        "--subscribers",
        type=int,
        default=1,
        metavar="N",
        help="wait for N subscribers (as ros2 topic pub -w N): a recording launch's recorder is one,"
        " its planner another (default 1)",
    )

    from omniant.commands.robot import add_robot_parser

    add_robot_parser(sub)
    from omniant.commands.benchnav import add_bench_nav_parser

    add_bench_nav_parser(sub)
    from omniant.commands.campaign import add_campaign_parser

    add_campaign_parser(sub)
    add_launch_parser(sub)
    add_node_parser(sub)
    add_graph_parser(sub)
    from omniant.logs.compare import add_compare_parser

    add_compare_parser(sub)
    for command, sp in sub.choices.items():  # every command's --help ends with its exit codes
        sp.epilog = (sp.epilog.rstrip() + "\n\n" if sp.epilog else "") + _exit_codes_epilog(command)
        sp.formatter_class = argparse.RawDescriptionHelpFormatter
    return p


def _cmd_run(args: argparse.Namespace) -> int:
    from omniant.commands.params import parameter_overrides
    from omniant.core.files import check_output_dir, check_output_file
    from omniant.sim.course import load_course
    from omniant.trials.config import resolve_config
    from omniant.trials.runner import CycleRecord, Drive, Observer
    from omniant.trials.trial import run_trial, summary_line, write_result

    # Every input is checked before any output is opened: bad input never truncates an existing
    # recording, and an --out that cannot be written fails before the trial runs, not after. (The
    # seed, as every command's, is checked by _dispatch.)
    course = load_course(args.course)
    overrides = parameter_overrides(args)
    config = resolve_config(course, args.plant, overrides)  # every override and relation, as run_trial
    name = f"{course.name}{'-moving' if args.moving else ''}-{args.sensors}-{args.plant}-s{args.seed}"
    out = args.out if args.out is not None else Path("out") / name
    check_output_dir(out, "--out")
    if args.record is not None:
        check_output_file(args.record, "--record")
    animation = None
    if args.animate is not None:
        from omniant.trials.animate import AnimationRecorder, check_animation_path
        from omniant.trials.config import sensor_layout

        check_animation_path(args.animate)  # before the trial: the format, ffmpeg for MP4, the folder
        animation = AnimationRecorder(sensor_layout(config))

    from omniant.commands.foxglove import run_speed, run_view

    speed = run_speed(args)

    with ExitStack() as stack:
        observers: list[Observer] = [animation] if animation is not None else []
        recorder = None
        view = run_view(args, course, config, speed, stack)
        observers += [] if view is None else [view]
        if args.publish is not None:
            from omniant.commands.nodes import open_cli_transport
            from omniant.graph.live import SUBSCRIBER_WAIT_S, publishing_observer

            args.transport = args.publish
            transport, where, _ = open_cli_transport(args, "peer")
            print(f"publishing on {where}", file=sys.stderr, flush=True)
            stack.callback(transport.close)
            dds = args.publish == "dds"
            wait_s = SUBSCRIBER_WAIT_S if dds else 0.0
            pace = speed if speed is not None else (1.0 if dds else None)
            observers.append(publishing_observer(transport, config, wait_s=wait_s, speed=pace))
        if args.record is not None:
            from omniant.rosio.record import RUN_METADATA, McapRecorder, run_metadata, trial_observer

            course_id = str(args.course)
            if Path(course_id).is_file():
                course_id = str(Path(course_id).resolve())  # a replay may run from another folder
            meta = run_metadata(
                course_id, moving=args.moving, sensors=args.sensors, seed=args.seed, plant=args.plant,
                config=config,
            )  # fmt: skip
            recorder = stack.enter_context(McapRecorder(args.record))
            recorder.add_metadata(RUN_METADATA, meta)  # first: a run cut short still says what it was
            observers.append(trial_observer(recorder, config))

        def observe(rec: CycleRecord) -> None:
            for o in observers:
                o(rec)

        drive: Drive | None = None
        if args.graph:
            from omniant.graph.nodes import graph_drive as drive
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
    json_path, png_path = _written(lambda: write_result(result, out), out)
    print(summary_line(result))
    print(f"wrote {json_path} and {png_path}")
    if animation is not None:
        from omniant.trials.animate import write_animation

        title = f"{course.name}{' + moving' if args.moving else ''} · {args.sensors} · seed {args.seed}"
        n = _written(
            lambda: write_animation(
                course, animation, args.animate, moving=args.moving,
                body_radius_m=config.robot.body_radius_m, title=title,
            ),
            args.animate,
        )  # fmt: skip
        print(f"wrote {args.animate} ({n} frames)")
    return 0 if result.metrics["success"] else 1


def _cmd_echo(args: argparse.Namespace) -> int:
    from omniant.commands.nodes import open_cli_transport
    from omniant.graph.live import echo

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

    from omniant.commands.nodes import open_cli_transport
    from omniant.graph.goal import (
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
    if args.subscribers < 1:
        raise OmniantError(f"send-waypoint --subscribers: expected at least 1, got {args.subscribers}")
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
        receivers = wait_for_subscribers(transport, topic, msgtype, args.timeout, count=args.subscribers)
        if len(receivers) < args.subscribers:
            n, want = len(receivers), args.subscribers
            found = f"only {n} of {want} subscribers" if receivers else "no subscriber"
            seen = f": {', '.join(receivers)}" if receivers else ""
            print(
                f"omniant send-waypoint: {found} on {topic} within {args.timeout:g} s ({where}{seen}); "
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


def _written(write: Callable[[], T], out: Path) -> T:
    """``write()``, with an OS error writing the outputs as one line naming ``out`` (exit 2)."""
    try:
        return write()
    except OSError as e:
        raise OmniantError(f"{out}: cannot write the outputs: {e.strerror or e}") from None


def _cmd_replay(args: argparse.Namespace) -> int:
    from omniant.commands.params import parameter_overrides
    from omniant.logs.replay import replay

    report = replay(args.log, parameter_overrides(args))
    print(report.summary())
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``omniant`` console script."""
    args = _parser().parse_args(argv)
    try:
        if args.command in ("run", "robot", "launch"):  # SIGTERM ends them as Ctrl-C does: files closed
            from omniant.rosio.interrupts import interrupt_on_signals

            with interrupt_on_signals():
                return _dispatch(args)
        return _dispatch(args)
    except BrokenPipeError:
        # the reader of stdout went away (``omniant courses | head -1``): not an error, no traceback;
        # stdout goes to /dev/null so the interpreter's final flush cannot raise again
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
        return EXIT_BROKEN_PIPE


def _dispatch(args: argparse.Namespace) -> int:
    try:
        if getattr(args, "seed", None) is not None:  # run, robot, launch, compare: one rule for seeds
            from omniant.core.config import check_seed

            check_seed(args.seed, "--seed")
        if args.command == "run":
            return _cmd_run(args)
        if args.command == "courses":
            from omniant.commands.courses import run_courses

            return run_courses(args)
        if args.command == "trials":
            from omniant.commands.trials import run_trials_command

            return run_trials_command(args)
        if args.command == "foxglove-layout":
            from omniant.rosio.foxglove import layout_json

            sys.stdout.write(layout_json())
            return 0
        if args.command == "echo":
            return _cmd_echo(args)
        if args.command == "send-waypoint":
            return _cmd_send_waypoint(args)
        if args.command == "replay":
            return _cmd_replay(args)
        if args.command == "launch":
            from omniant.commands.nodes import run_launch

            return run_launch(args)
        if args.command == "graph":
            from omniant.commands.nodes import run_graph

            return run_graph(args)
        if args.command == "node":
            from omniant.graph.launch import run_node

            return run_node(args.name, args.spec)
        if args.command == "compare":
            from omniant.logs.compare import run_compare

            return run_compare(args)
        if args.command == "robot":
            from omniant.commands.robot import run_robot

            return run_robot(args)
        if args.command == "bench-nav":
            from omniant.commands.benchnav import run_bench_nav

            return run_bench_nav(args)
        if args.command == "campaign":
            from omniant.commands.campaign import run_campaign_command

            return run_campaign_command(args)
    except OmniantError as e:
        print(f"omniant: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"omniant {args.command}: interrupted", file=sys.stderr)
        return 130
    return 2  # pragma: no cover - argparse rejects unknown commands


if __name__ == "__main__":
    sys.exit(main())
