"""``omniant courses``: list the shipped courses, draw one, copy one out, or convert an IR-SIM world
(docs/courses.md).

- ``omniant courses``: each shipped course's name, one-line description and file, and how to copy one;
- ``--show NAME|FILE [--out PNG]``: draws the course (``trials.course_plot``) without running a trial,
  to ``--out`` or ``NAME.png`` in the current folder, and says on stdout what it wrote;
- ``--export NAME``: prints the shipped course's file as it is (comments included) for editing:
  ``omniant courses --export course1 > my.yaml``; a trajectory file it names relative to its folder
  is listed on stderr, to copy beside it;
- ``--import-irsim WORLD.yaml``: prints the course converted from an IR-SIM world file
  (``sim.irsim_import``), and on stderr each thing of the world a course cannot express.

Wiring into ``omniant.cli`` (one line each): ``add_courses_parser(sub)`` in ``_parser`` and
``if args.command == "courses": return run_courses(args)`` in ``_dispatch``. Exit codes: 0 done;
2 bad input (an unknown course, an unreadable or invalid file, an --out that cannot be written),
one line, nothing written.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from omniant.core.errors import OmniantError

__all__ = ["add_courses_parser", "run_courses", "shipped_course_text"]

EXAMPLES = """\
examples:
  omniant courses                                   (the shipped courses and their files)
  omniant courses --show course1                    (writes course1.png here)
  omniant courses --show my.yaml --out out/my.png
  omniant courses --export course1 > my.yaml        (then: omniant run my.yaml)
  omniant courses --import-irsim world.yaml > from_irsim.yaml
"""


def add_courses_parser(sub: Any) -> argparse.ArgumentParser:
    """The ``courses`` subcommand's parser, added to ``sub`` (``add_subparsers``' result)."""
    p: argparse.ArgumentParser = sub.add_parser(
        "courses",
        help="list the shipped courses; draw one (--show), copy one out (--export), convert an IR-SIM"
        " world (--import-irsim)",
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    what = p.add_mutually_exclusive_group()
    what.add_argument(
        "--show",
        metavar="NAME|FILE",
        default=None,
        help="draw a course (walls, obstacles, movers' paths, start, waypoints, sensor ranges) without"
        " running a trial",
    )
    what.add_argument(
        "--export",
        metavar="NAME",
        default=None,
        help="print a shipped course's YAML file for editing (omniant courses --export course1 > my.yaml)",
    )
    what.add_argument(
        "--import-irsim",
        metavar="WORLD.yaml",
        type=Path,
        default=None,
        help="print the course converted from an IR-SIM world file; what it cannot express goes to stderr",
    )
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        metavar="PNG",
        help="with --show: the figure's file (default: NAME.png)",
    )
    return p


def shipped_course_text(name: str) -> tuple[str, list[str]]:
    """The text of shipped course ``name``'s file, and the relative trajectory files it names (which
    must be copied beside an exported copy). Raises ``ConfigError`` for an unknown name."""
    from omniant.core.files import load_yaml
    from omniant.sim.course import load_course, shipped_course_file

    if not name or "/" in name or "\\" in name or name.endswith((".yaml", ".yml")):
        raise OmniantError(
            f"--export: {name!r} is not a shipped course's name (a file can be copied as it is)"
        )
    load_course(name)  # an unknown name: one line naming the shipped ones
    text = shipped_course_file(name).read_text(encoding="utf-8")
    doc = load_yaml(text, f"{name}.yaml")
    movers = doc.get("moving_obstacles") if isinstance(doc, Mapping) else None
    files = [
        str(m["trajectory_file"])
        for m in movers or []
        if isinstance(m, Mapping)
        and "trajectory_file" in m
        and not Path(str(m["trajectory_file"])).is_absolute()
    ]
    return text, files


def _list() -> int:
    from omniant.sim.course import shipped_course_file, shipped_courses

    for name, description in shipped_courses():
        print(f"{name:10s} {description}")
        print(f"{'':10s} {shipped_course_file(name)}")
    print("copy one to edit: omniant courses --export NAME > my.yaml; draw one: omniant courses --show NAME")
    return 0


def _show(args: argparse.Namespace) -> int:
    from omniant.core.files import check_output_file
    from omniant.sim.course import load_course
    from omniant.trials.config import resolve_config
    from omniant.trials.course_plot import plot_course

    course = load_course(args.show)
    config = resolve_config(course, "ideal")  # the course's sensors: section, checked before any output
    out: Path = args.out if args.out is not None else Path(f"{course.name}.png")
    if out.suffix.lower() != ".png":
        raise OmniantError(f"--out: {out}: the figure is a PNG; give a file name ending in .png")
    check_output_file(out, "--out")
    tmp = out.with_name(f".{out.stem}.partial.png")
    try:
        plot_course(course, tmp, config)
        os.replace(tmp, out)
    except OSError as e:
        tmp.unlink(missing_ok=True)
        raise OmniantError(f"--out: {out}: cannot write the figure: {e.strerror or e}") from None
    n = len(course.waypoints)
    print(
        f"wrote {out} ({course.name}: {len(course.walls)} wall segments, {len(course.static)} static and "
        f"{len(course.moving)} moving obstacles, {n} waypoint{'' if n == 1 else 's'})"
    )
    return 0


def _export(args: argparse.Namespace) -> int:
    text, files = shipped_course_text(args.export)
    sys.stdout.write(text)
    sys.stdout.flush()
    for f in files:
        print(
            f"omniant courses: the course reads trajectory file {f} relative to its folder: copy it too",
            file=sys.stderr,
        )
    return 0


def _import_irsim(args: argparse.Namespace) -> int:
    from omniant.sim.irsim_import import convert_irsim_file

    conversion = convert_irsim_file(args.import_irsim)
    for note in conversion.notes:
        print(f"omniant courses --import-irsim: {note}", file=sys.stderr)
    sys.stdout.write(conversion.text)
    sys.stdout.flush()
    return 0


def run_courses(args: argparse.Namespace) -> int:
    """``omniant courses`` with its options; bad input raises ``OmniantError`` (exit 2)."""
    if args.out is not None and args.show is None:
        raise OmniantError("--out: goes with --show (--export and --import-irsim print to stdout)")
    if args.show is not None:
        return _show(args)
    if args.export is not None:
        return _export(args)
    if args.import_irsim is not None:
        return _import_irsim(args)
    return _list()
