"""A trial as an animation (``omniant run ... --animate trial.gif|trial.mp4``, docs/trials.md).

What a frame holds: the course (walls, static obstacles, waypoints, the movers' paths), the moving
obstacles where they are at the frame's time (a mover outside its lifetime is hidden), the robot's
body (``robot.body_radius_m``) and heading at its true pose, the true path so far, the LIDAR beams
of that cycle's scan that returned (a line from the sensor to each hit, every ``BEAM_EVERY``-th
beam, and a dot at every hit) and the RADAR's detected points of its newest frame.

The trace of a trial keeps poses and decisions, not scans: :class:`AnimationRecorder` is an
observer (``trials.runner.Observer``) that keeps, for every ``FRAME_EVERY``-th control cycle, the
scan's hit points and the RADAR points in the world frame, and the true pose of every cycle. It is
attached only when an animation is asked for, so a run without one pays nothing.

Frame rate: one frame every ``FRAME_EVERY`` = 2 control cycles (0.2 s of the trial at the LIDAR's
10 Hz), played at ``FPS`` = 10 frames/s: the animation runs at twice real time; a 40 s trial is
200 frames. GIF through Pillow (``matplotlib.animation.PillowWriter``, looping), MP4 through ffmpeg
(``FFMpegWriter``, H.264 as ffmpeg chooses) where ffmpeg is on PATH: :func:`check_animation_path`
says so before a trial runs. The figure is a ``matplotlib.figure.Figure`` made directly: animating
never switches the process's matplotlib backend.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from omniant.core.errors import ConfigError
from omniant.core.types import FloatArray
from omniant.robot.sensors import SensorLayout
from omniant.sim.course import Course
from omniant.sim.shapes import Circle
from omniant.trials.course_plot import LIDAR_COLOR, RADAR_COLOR, draw_course
from omniant.trials.plot import MOVING_COLOR
from omniant.trials.runner import CycleRecord

__all__ = [
    "BEAM_EVERY",
    "FORMATS",
    "FPS",
    "FRAME_EVERY",
    "AnimationFrame",
    "AnimationRecorder",
    "check_animation_path",
    "write_animation",
]

FRAME_EVERY = 2
"""Control cycles per frame (0.2 s of a 10 Hz trial)."""
FPS = 10
"""Frames per second of the animation: with ``FRAME_EVERY`` = 2, twice real time."""
BEAM_EVERY = 4
"""Every how many LIDAR beams a beam line is drawn (every hit gets its dot)."""
DPI = 80
SIZE_IN = (9.0, 5.4)
"""The frame: 9 x 5.4 in at 80 dpi, 720 x 432 pixels."""
TRAIL_COLOR = "tab:green"
MOVER_EDGE = "#a0307e"
FORMATS = (".gif", ".mp4")


@dataclass(frozen=True, slots=True)
class AnimationFrame:
    """One frame's data, world frame: ``t`` (s), the robot's true ``pose`` (3,), the LIDAR's origin
    ``lidar_origin`` (2,) and hit points ``lidar_hits`` (H, 2) (those beams that returned), the RADAR's
    points ``radar_points`` (R, 2), the frame's control cycle ``cycle`` and how many poses of the
    recorder's ``path`` (the path so far) it shows, ``path_len``."""

    t: float
    pose: FloatArray
    lidar_origin: FloatArray
    lidar_hits: FloatArray
    radar_points: FloatArray
    cycle: int
    path_len: int


def _compose(pose: FloatArray, mount: FloatArray) -> FloatArray:
    """The sensor's world pose (3,) from the robot's ``pose`` (3,) and the sensor's ``mount`` (3,)."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return np.array(
        [pose[0] + c * mount[0] - s * mount[1], pose[1] + s * mount[0] + c * mount[1], pose[2] + mount[2]]
    )


def _to_world(frame: FloatArray, xy: FloatArray) -> FloatArray:
    """Points ``xy`` (N, 2) of a sensor frame at world pose ``frame`` (3,) in the world (N, 2)."""
    c, s = math.cos(frame[2]), math.sin(frame[2])
    return np.column_stack([frame[0] + c * xy[:, 0] - s * xy[:, 1], frame[1] + s * xy[:, 0] + c * xy[:, 1]])


@dataclass
class AnimationRecorder:
    """An observer of a trial that keeps what :func:`write_animation` draws (see the module docstring).

    ``layout``: the robot's sensor mounts (``trials.config.sensor_layout`` of the trial's
    configuration); ``every``: control cycles per frame (>= 1)."""

    layout: SensorLayout
    every: int = FRAME_EVERY
    frames: list[AnimationFrame] = field(default_factory=list)
    path: list[FloatArray] = field(default_factory=list)
    _cycle: int = 0

    def __post_init__(self) -> None:
        if not (isinstance(self.every, int) and self.every >= 1):
            raise ConfigError(
                "AnimationRecorder.every", f"expected a whole number of cycles >= 1, got {self.every!r}"
            )

    def __call__(self, rec: CycleRecord) -> None:
        k = self._cycle
        self._cycle += 1
        if rec.true_pose is None:
            return
        pose = np.asarray(rec.true_pose, dtype=np.float64)
        self.path.append(pose[:2].copy())
        if k % self.every:
            return
        lidar = _compose(pose, self.layout.lidar_mount)
        hits = np.zeros((0, 2))
        if rec.scan is not None:
            ok = rec.scan.valid()
            r, a = rec.scan.ranges[ok], rec.scan.angles[ok]
            hits = _to_world(lidar, np.column_stack([r * np.cos(a), r * np.sin(a)]))
        radar = np.zeros((0, 2))
        if rec.cloud is not None and len(rec.cloud.points):
            radar = _to_world(_compose(pose, self.layout.radar_mount), rec.cloud.points[:, :2])
        self.frames.append(
            AnimationFrame(float(rec.t), pose.copy(), lidar[:2], hits, radar, k, len(self.path))
        )


def check_animation_path(path: Path, where: str = "--animate") -> None:
    """Refuse, before a trial runs, an animation file this cannot write: not ``.gif`` or ``.mp4``,
    an ``.mp4`` without ffmpeg on PATH, or a file whose folder is missing or not writable."""
    from matplotlib import animation

    from omniant.core.files import check_output_file

    suffix = path.suffix.lower()
    if suffix not in FORMATS:
        raise ConfigError(
            where, f"{path}: expected a .gif or .mp4 file name, got {suffix or 'no extension'!r}"
        )
    if suffix == ".mp4" and not animation.writers.is_available("ffmpeg"):
        raise ConfigError(
            where,
            f"{path}: writing MP4 needs ffmpeg, which is missing (not on PATH); install it or write a .gif",
        )
    check_output_file(path, where)


def _background(
    course: Course, moving: bool, title: str
) -> tuple[Any, tuple[float, float, float, float], Any, Any]:
    """The frame's unchanging part, drawn once: the course, axes, legend and title as an RGBA image
    ``(H, W, 4)``, with the plot area's place in the figure and its x and y limits."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    fig = Figure(figsize=SIZE_IN, dpi=DPI, layout="constrained")
    ax = fig.add_subplot()
    draw_course(ax, course, sensors=False, moving=moving, mover_shapes=False)
    handles, labels = ax.get_legend_handles_labels()
    extra: list[tuple[Any, str]] = []
    if moving and course.moving:
        extra.append((Patch(facecolor=MOVING_COLOR, edgecolor=MOVER_EDGE, alpha=0.8), "moving obstacle"))
    extra += [
        (Line2D([], [], color=LIDAR_COLOR, lw=0.8, marker=".", ms=4), "LIDAR beams and hits"),
        (Line2D([], [], ls="none", marker="o", color=RADAR_COLOR, mec="k", mew=0.4), "RADAR points"),
        (Line2D([], [], color=TRAIL_COLOR, lw=1.6), "path so far"),
        (Patch(facecolor=TRAIL_COLOR, edgecolor="k", alpha=0.55), "robot (true pose)"),
    ]
    ax.legend([*handles, *(h for h, _ in extra)], [*labels, *(t for _, t in extra)], loc="upper left",
              bbox_to_anchor=(1.01, 1.0), fontsize=7, framealpha=0.85)  # fmt: skip
    ax.set_title(title, fontsize=9)
    canvas: Any = FigureCanvasAgg(fig)  # this figure's own canvas: the process's backend is not touched
    canvas.draw()
    image = np.asarray(canvas.buffer_rgba()).copy()
    x, y, w, h = (float(v) for v in ax.get_position().bounds)
    return image, (x, y, w, h), ax.get_xlim(), ax.get_ylim()


def write_animation(
    course: Course,
    recorder: AnimationRecorder,
    path: Path,
    *,
    moving: bool,
    body_radius_m: float,
    title: str = "",
    fps: int = FPS,
) -> int:
    """Write the recorded trial to ``path`` (``.gif``: Pillow; ``.mp4``: ffmpeg) and return the number
    of frames. Written to a temporary name beside ``path`` and renamed when complete.

    The course, axes and legend are drawn once (:func:`_background`) and shown as an image under a
    transparent plot area of the same place and limits that holds what moves: each frame redraws
    only the robot, the movers, the beams, the points, the path and the clock (about 5 times faster
    than redrawing the whole figure, whose text layout dominates)."""
    from matplotlib import animation
    from matplotlib.collections import LineCollection
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle as CirclePatch
    from matplotlib.patches import Polygon as PolygonPatch

    frames = recorder.frames
    if not frames:
        raise ConfigError("--animate", "the trial recorded no cycle to animate")
    image, bounds, xlim, ylim = _background(course, moving, title)
    fig = Figure(figsize=SIZE_IN, dpi=DPI)
    under = fig.add_axes((0.0, 0.0, 1.0, 1.0))
    under.imshow(image, interpolation="nearest", aspect="auto")
    under.set_axis_off()
    ax = fig.add_axes(bounds)
    ax.set_xlim(xlim)
    ax.set_ylim(ylim)
    ax.set_axis_off()
    movers = course.moving if moving else ()
    patches: list[Any] = []
    for mover in movers:
        shape = mover.shape_at(frames[0].t)
        style = {"facecolor": MOVING_COLOR, "edgecolor": MOVER_EDGE, "alpha": 0.8}
        if isinstance(shape, Circle):
            patch: Any = CirclePatch(tuple(shape.center), shape.radius, **style)
        else:
            patch = PolygonPatch(shape.vertices, closed=True, **style)
        ax.add_patch(patch)
        patches.append(patch)
    beams = LineCollection([], colors=LIDAR_COLOR, linewidths=0.5, alpha=0.35)
    ax.add_collection(beams)
    (hits,) = ax.plot([], [], ".", color=LIDAR_COLOR, ms=2.5)
    (radar,) = ax.plot([], [], "o", color=RADAR_COLOR, mec="k", mew=0.4, ms=4.5)
    (trail,) = ax.plot([], [], color=TRAIL_COLOR, lw=1.6)
    body = CirclePatch((0.0, 0.0), body_radius_m, facecolor=TRAIL_COLOR, edgecolor="k", alpha=0.55, zorder=6)
    ax.add_patch(body)
    (heading,) = ax.plot([], [], color="k", lw=1.8, zorder=7)
    clock = ax.text(0.99, 0.01, "", transform=ax.transAxes, ha="right", va="bottom", fontsize=9,
                    bbox={"facecolor": "white", "alpha": 0.8, "edgecolor": "none"})  # fmt: skip
    path_xy = np.asarray(recorder.path, dtype=np.float64).reshape(-1, 2)

    def update(i: int) -> list[Any]:
        f = frames[i]
        for mover, patch in zip(movers, patches, strict=True):
            patch.set_visible(mover.alive(f.t))
            shape = mover.shape_at(f.t)
            if isinstance(shape, Circle):
                patch.set_center(tuple(shape.center))
            else:
                patch.set_xy(shape.vertices)
        shown = f.lidar_hits[::BEAM_EVERY]
        beams.set_segments([np.array([f.lidar_origin, h]) for h in shown])
        hits.set_data(f.lidar_hits[:, 0], f.lidar_hits[:, 1])
        radar.set_data(f.radar_points[:, 0], f.radar_points[:, 1])
        done = path_xy[: f.path_len]
        trail.set_data(done[:, 0], done[:, 1])
        x, y, th = (float(v) for v in f.pose)
        body.set_center((x, y))
        r = 1.8 * body_radius_m
        heading.set_data([x, x + r * math.cos(th)], [y, y + r * math.sin(th)])
        clock.set_text(f"t = {f.t:5.1f} s")
        return [*patches, beams, hits, radar, trail, body, heading, clock]

    anim = animation.FuncAnimation(
        fig, update, frames=len(frames), interval=1000 / fps, blit=False, repeat=False
    )
    writer: Any
    if path.suffix.lower() == ".mp4":
        writer = animation.FFMpegWriter(fps=fps)
    else:
        writer = animation.PillowWriter(fps=fps)
    tmp = path.with_name(f".{path.stem}.partial{path.suffix}")
    try:
        anim.save(str(tmp), writer=writer, dpi=DPI)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return len(frames)
