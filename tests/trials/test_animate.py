"""``omniant run ... --animate``: the trial as a GIF or MP4 (``trials.animate``)."""

from __future__ import annotations

import itertools
import math
import shutil
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
import pytest

from omniant.cli import main
from omniant.core.errors import ConfigError
from omniant.sim.course import load_course
from omniant.trials.animate import FRAME_EVERY, AnimationRecorder, check_animation_path, write_animation
from omniant.trials.config import resolve_config, sensor_layout
from omniant.trials.trial import run_trial

SHORT = {"loop": {"timeout_s": 1.5}}
"""15 control cycles of course1: 8 frames."""


EVERY_5: list[AnimationRecorder] = []


@pytest.fixture(scope="module")
def recorded() -> tuple[Any, AnimationRecorder]:
    course = load_course("course1")
    config = resolve_config(course, "ideal", SHORT)
    rec, rec5 = AnimationRecorder(sensor_layout(config)), AnimationRecorder(sensor_layout(config), every=5)

    def both(cycle: Any) -> None:
        rec(cycle)
        rec5(cycle)

    run_trial(course, sensors="fusion", moving=True, seed=1, overrides=SHORT, observer=both)
    EVERY_5.append(rec5)
    return course, rec


def test_the_recorder_keeps_every_second_cycle_in_the_world_frame(
    recorded: tuple[Any, AnimationRecorder],
) -> None:
    course, rec = recorded
    assert len(rec.path) == 15 and [f.cycle for f in rec.frames] == list(range(0, 15, FRAME_EVERY))
    assert [f.path_len for f in rec.frames] == [k + 1 for k in range(0, 15, FRAME_EVERY)]
    assert [f.cycle for f in EVERY_5[0].frames] == [0, 5, 10] and len(EVERY_5[0].path) == 15
    world = course.world(moving=True)
    for f in rec.frames:
        # every LIDAR hit lies on a surface of the world at that time (noise: centimetres); a mount or
        # yaw error would put them off it
        assert len(f.lidar_hits) > 300
        d = np.abs(world.distance(f.lidar_hits, np.full(len(f.lidar_hits), f.t)))
        assert np.median(d) < 0.02 and np.quantile(d, 0.95) < 0.06, (f.t, np.quantile(d, [0.5, 0.95]))
        mount = sensor_layout(resolve_config(course, "ideal")).lidar
        c, s = math.cos(f.pose[2]), math.sin(f.pose[2])
        offset = np.array([c * mount.x - s * mount.y, s * mount.x + c * mount.y])
        np.testing.assert_allclose(f.lidar_origin, f.pose[:2] + offset)
    radar = np.vstack([f.radar_points for f in rec.frames])
    assert len(radar) > 0
    d = np.abs(world.distance(radar, np.zeros(len(radar))))
    assert np.median(d) < 0.15  # RADAR points: on the obstacles, to its coarser resolution


def test_a_gif_of_a_short_trial_has_frames_that_differ(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from PIL import Image

    gif = tmp_path / "trial.gif"
    backend = matplotlib.get_backend()
    argv = ["run", "course1", "--moving", "--sensors", "fusion", "--seed", "1", "--set", "loop.timeout_s=1.5"]
    code = main([*argv, "--out", str(tmp_path / "o"), "--animate", str(gif)])
    assert code == 1  # a 1.5 s trial times out
    assert matplotlib.get_backend() == backend
    assert capsys.readouterr().out.splitlines()[-1] == f"wrote {gif} (8 frames)"
    with Image.open(gif) as im:
        assert im.n_frames == 8 and im.info["duration"] == 100  # 10 frames/s
        frames = []
        for k in range(im.n_frames):
            im.seek(k)
            frames.append(np.asarray(im.convert("RGB"), dtype=np.int16))
    changed = [np.mean(np.any(a != b, axis=2)) for a, b in itertools.pairwise(frames)]
    assert min(changed) > 0.002, changed  # each frame differs from the one before (beams, robot, clock)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o", "trial.gif"]  # no temporary left


def test_write_animation_writes_the_frames_at_the_rate_given(
    recorded: tuple[Any, AnimationRecorder], tmp_path: Path
) -> None:
    from PIL import Image

    course, rec = recorded
    few = AnimationRecorder(rec.layout, frames=rec.frames[:2], path=rec.path)
    out = tmp_path / "a.gif"
    assert write_animation(course, few, out, moving=True, body_radius_m=0.15, fps=5) == 2
    with Image.open(out) as im:
        assert im.n_frames == 2 and im.info["duration"] == 200  # fps=5: 200 ms a frame


def test_without_animate_no_recorder_is_attached(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A run without --animate keeps no scans: no observer reaches the trial (it is stopped there)."""
    import omniant.trials.trial as trial
    from omniant.core.errors import OmniantError

    seen: list[Any] = []

    def spy(*args: Any, **kwargs: Any) -> Any:
        seen.append(kwargs.get("observer"))
        raise OmniantError("stopped by the test before the trial")

    monkeypatch.setattr(trial, "run_trial", spy)
    assert main(["run", "course1", "--out", str(tmp_path / "o")]) == 2
    assert main(["run", "course1", "--out", str(tmp_path / "o"), "--animate", str(tmp_path / "a.gif")]) == 2
    assert seen[0] is None and seen[1] is not None


@pytest.mark.parametrize(
    ("name", "ffmpeg", "expect"),
    [
        ("t.mp4", False, "--animate: {p}: writing MP4 needs ffmpeg, which is missing (not on PATH)"),
        ("t.avi", True, "--animate: {p}: expected a .gif or .mp4 file name, got '.avi'"),
        ("none/t.gif", True, "--animate: the folder {d} does not exist"),
    ],
)
def test_a_bad_animation_is_refused_before_the_trial(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    name: str,
    ffmpeg: bool,
    expect: str,
) -> None:
    from matplotlib import animation

    monkeypatch.setattr(animation.writers, "is_available", lambda writer: ffmpeg)
    path = tmp_path / name
    out = tmp_path / "o"
    assert main(["run", "course1", "--out", str(out), "--animate", str(path)]) == 2
    stdout, err = capsys.readouterr()
    assert stdout == "" and err.count("\n") == 1
    assert expect.format(p=path, d=path.parent) in err, err
    assert not out.exists()  # refused before the trial ran


def _ffmpeg() -> str | None:
    """ffmpeg on PATH, else the one the imageio-ffmpeg wheel carries (a dev dependency), else None."""
    found = shutil.which("ffmpeg")
    if found is None:
        try:
            import imageio_ffmpeg
        except ImportError:
            return None
        found = str(imageio_ffmpeg.get_ffmpeg_exe())
    return found


@pytest.mark.skipif(_ffmpeg() is None, reason="no ffmpeg (not on PATH, imageio-ffmpeg not installed)")
def test_an_mp4_where_ffmpeg_is_present(
    recorded: tuple[Any, AnimationRecorder], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(matplotlib.rcParams, "animation.ffmpeg_path", _ffmpeg())
    course, rec = recorded
    out = tmp_path / "t.mp4"
    check_animation_path(out)  # ffmpeg found: accepted
    assert write_animation(course, rec, out, moving=True, body_radius_m=0.15) == len(rec.frames)
    assert out.read_bytes()[4:8] == b"ftyp"  # an ISO media file
    try:
        import imageio_ffmpeg
    except ImportError:
        return
    frames, seconds = imageio_ffmpeg.count_frames_and_secs(str(out))
    assert frames == len(rec.frames) and seconds == pytest.approx(len(rec.frames) / 10, abs=0.05)


def test_a_recorder_needs_a_whole_number_of_cycles(recorded: tuple[Any, AnimationRecorder]) -> None:
    with pytest.raises(ConfigError, match="every"):
        AnimationRecorder(recorded[1].layout, every=0)
