"""Recordings never lose data and damaged ones are one clear line.

- 120 seeded single-byte corruptions of a real recording: each is refused with one line naming the
  file, or reads exactly as the original (a byte mcap ignores); none escapes as a foreign exception,
  none reads wrong. The same corruptions through the plain mcap reader (no CRC checks) read wrong
  silently, which is what the checks are for.
- A recording cut at seeded lengths (a killed writer) reads up to its last complete chunk, message
  counts checked against the original's own chunk index, and says how much is lost.
- ``omniant run --record`` stopped by SIGINT, and ``omniant robot --emulate --record`` stopped by
  SIGTERM, leave a closed file with its metadata; SIGKILLed, a readable ``.part`` prefix, and the
  recording that was already there untouched; a full disk stops the recording with one line and
  keeps what was written.
"""

from __future__ import annotations

import io
import signal
import struct
import subprocess
import sys
import textwrap
import time
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import breakup_chunk

from omniant.cli import main
from omniant.core.errors import OmniantError
from omniant.rosio.messages import (
    GROUND_TRUTH_TOPIC,
    MAP_TOPIC,
    MARKER_ARRAY,
    OCCUPANCY_GRID,
    ODOMETRY,
    TF_MESSAGE,
    TF_STATIC_TOPIC,
    TF_TOPIC,
    TOPICS,
    TRACKS_TOPIC,
    cdr,
)
from omniant.rosio.record import RUN_METADATA, McapRecorder, read_recording, run_metadata, trial_observer

ALL_TOPICS = {
    **TOPICS, GROUND_TRUTH_TOPIC: ODOMETRY, TF_TOPIC: TF_MESSAGE, TF_STATIC_TOPIC: TF_MESSAGE,
    TRACKS_TOPIC: MARKER_ARRAY, MAP_TOPIC: OCCUPANCY_GRID,  # the omniant preset's (the default)
}  # fmt: skip
CORRUPTIONS = 120
SEED = 20240517


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """4 s of a fusion trial on course 1 through the recorder (40 cycles, 10 topics)."""
    from omniant.sim.course import load_course
    from omniant.trials.config import resolve_config
    from omniant.trials.runner import simulate

    course = load_course("course1")
    config = resolve_config(course, "ideal", {"loop": {"timeout_s": 4.0}})
    path = tmp_path_factory.mktemp("damage") / "run.mcap"
    with McapRecorder(path) as rec:
        rec.add_metadata(
            RUN_METADATA,
            run_metadata("course1", moving=True, sensors="fusion", seed=3, plant="ideal", config=config),
        )
        simulate(course, config, moving=True, seed=3, sensors="fusion", observer=trial_observer(rec, config))
    return path


def _read(path: Path) -> tuple[dict[str, str] | None, dict[str, list[tuple[int, Any]]], list[str]]:
    notes: list[str] = []
    meta, msgs = read_recording(path, ALL_TOPICS, on_loss=notes.append)
    return meta, msgs, notes


def _same(a: dict[str, list[tuple[int, Any]]], b: dict[str, list[tuple[int, Any]]]) -> bool:
    """Same stamps and the same decoded messages (compared as their CDR bytes, every field)."""
    return all(
        len(a[t]) == len(b[t])
        and all(
            sa == sb and cdr(ma, ALL_TOPICS[t]) == cdr(mb, ALL_TOPICS[t])
            for (sa, ma), (sb, mb) in zip(a[t], b[t], strict=True)
        )
        for t in a
    )


def _whole(msgs: dict[str, list[tuple[int, Any]]]) -> bool:
    """Every message of the 40 cycles: 40 per topic, /tf_static once."""
    return all(len(v) == (1 if t == TF_STATIC_TOPIC else 40) for t, v in msgs.items())


def _plain_read(data: bytes) -> list[tuple[str, int, bytes]] | None:
    """What mcap's reader gives with no CRC checks (None if it raises)."""
    try:
        reader = make_reader(io.BytesIO(data))
        return [(c.topic, m.log_time, m.data) for _, c, m in reader.iter_messages(log_time_order=True)]
    except Exception:
        return None


def test_single_byte_corruptions_are_refused_or_harmless(
    recording: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = recording.read_bytes()
    ref_meta, ref, notes = _read(recording)
    assert notes == [] and ref_meta is not None and _whole(ref)
    plain_ref = _plain_read(data)
    rng = np.random.default_rng(SEED)
    offsets = rng.choice(len(data), size=CORRUPTIONS, replace=False)
    flips = rng.integers(1, 256, size=CORRUPTIONS)
    bad = tmp_path / "bad.mcap"
    outcome: Counter[str] = Counter()
    plain_wrong = 0
    for offset, flip in zip(offsets, flips, strict=True):
        damaged = bytearray(data)
        damaged[offset] ^= int(flip)
        bad.write_bytes(damaged)
        got = _plain_read(bytes(damaged))
        plain_wrong += got is not None and got != plain_ref
        try:
            meta, msgs, _ = _read(bad)
        except OmniantError as exc:  # anything else escapes and fails the test
            text = str(exc)
            assert "\n" not in text and text.startswith(f"{bad}: "), text
            outcome["refused"] += 1
            continue
        assert meta == ref_meta and _same(msgs, ref), f"byte {offset} ^ {flip:#04x} read wrong"
        outcome["harmless"] += 1
    with capsys.disabled():
        print(f"\n{CORRUPTIONS} corruptions of {len(data)} bytes: {dict(outcome)}; "
              f"the plain mcap reader read {plain_wrong} of them wrong without a word")  # fmt: skip
    assert outcome["refused"] + outcome["harmless"] == CORRUPTIONS
    assert outcome["refused"] >= 100
    assert plain_wrong > 0  # the test sees a silently wrong read when there is one


@pytest.mark.parametrize("command", ["replay", "compare"])
def test_cli_on_a_corrupt_recording_is_one_line_and_exit_2(
    recording: Path, tmp_path: Path, command: str, capsys: pytest.CaptureFixture[str]
) -> None:
    data = bytearray(recording.read_bytes())
    rng = np.random.default_rng(SEED + 1)
    bad = tmp_path / "bad.mcap"
    for offset in rng.choice(np.arange(100, len(data) - 100), size=4, replace=False):
        damaged = bytearray(data)
        damaged[offset] ^= 0xFF
        bad.write_bytes(damaged)
        argv = [command, str(bad)] + (["--out", str(tmp_path / "cmp.png")] if command == "compare" else [])
        assert main(argv) == 2, offset
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith(f"omniant: error: {bad}: damaged "), err
        assert " at byte " in err or "data section" in err or "summary" in err, err


def _chunk_messages(data: bytes) -> list[tuple[int, Counter[str]]]:
    """The oracle: ``(end offset, messages per topic)`` of each chunk, from the file's own chunk
    index (a summary the cut-short reader never sees)."""
    summary = make_reader(io.BytesIO(data)).get_summary()
    assert summary is not None
    topics = {c.id: c.topic for c in summary.channels.values()}
    out = []
    for ci in summary.chunk_indexes:
        end = ci.chunk_start_offset + ci.chunk_length
        stream = ReadDataStream(io.BytesIO(data[ci.chunk_start_offset : end]))
        assert stream.read1() == Opcode.CHUNK and stream.read8() == ci.chunk_length - 9
        records = breakup_chunk(Chunk.read(stream), validate_crc=True)
        counts = Counter(topics[r.channel_id] for r in records if isinstance(r, Message))
        out.append((end, counts))
    return out


def test_a_cut_short_recording_reads_its_complete_chunks(recording: Path, tmp_path: Path) -> None:
    data = recording.read_bytes()
    chunks = _chunk_messages(data)
    assert len(chunks) >= 4
    data_end = chunks[-1][0]
    summary = make_reader(io.BytesIO(data)).get_summary()
    assert summary is not None and len(summary.metadata_indexes) == 1
    index = summary.metadata_indexes[0]
    meta_end = index.offset + index.length  # the whole resolved configuration: a few kB, and growing
    assert meta_end < chunks[0][0]
    rng = np.random.default_rng(SEED + 2)
    cuts = sorted({
        *rng.integers(200, data_end, size=10).tolist(), chunks[1][0], chunks[1][0] + 1, 9, meta_end - 1,
        meta_end,
    })
    cut_file = tmp_path / ".run.mcap.part"
    for cut in cuts:
        cut_file.write_bytes(data[:cut])
        meta, msgs, notes = _read(cut_file)
        expected: Counter[str] = Counter()
        for end, counts in chunks:
            if end <= cut:
                expected.update(counts)
        assert {t: len(v) for t, v in msgs.items() if v} == dict(expected), cut
        assert (meta is not None) == (cut >= meta_end), cut  # the metadata record comes first
        assert len(notes) == 1 and f"read {sum(expected.values())} messages" in notes[0], notes
        assert (
            f"ends mid-record at byte {cut}" in notes[0]
            or f"after a complete record at byte {cut}" in notes[0]
        )
        assert "is lost" in notes[0] and "\n" not in notes[0]
    # cut in the summary or the closing magic: every message is there, and it says so
    summary_start = struct.unpack_from("<Q", data, len(data) - 8 - 20)[0]  # the footer's first field
    assert data_end < summary_start
    for cut in (summary_start + 20, len(data) - 3):
        cut_file.write_bytes(data[:cut])
        meta, msgs, notes = _read(cut_file)
        assert meta is not None and _whole(msgs) and len(notes) == 1
        assert "every message is there" in notes[0] or "nothing is lost" in notes[0], notes


def test_replay_of_a_cut_short_recording_says_how_much_is_lost(
    recording: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = recording.read_bytes()
    chunks = _chunk_messages(data)
    odom = np.cumsum([counts["/odom"] for _, counts in chunks])
    k = int(np.argmax(odom >= 10))  # the first chunks to hold 10 cycles (a /map is 65 kB)
    assert odom[k] >= 10 and k < len(chunks) - 1  # a cut before the end
    cut = tmp_path / ".run.mcap.part"
    cut.write_bytes(data[: chunks[k][0] + 1000])
    assert main(["replay", str(cut)]) == 0
    out, err = capsys.readouterr()
    assert err.count("\n") == 1 and err.startswith(f"omniant: warning: {cut}: read ") and "is lost" in err
    cycles = int(out.splitlines()[1].split(" cycles")[0])
    assert 5 < cycles < 40 and ", 0 with a different decision" in out


def test_compare_of_a_cut_short_recording_says_how_much_is_lost(
    recording: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = recording.read_bytes()
    cut = tmp_path / ".run.mcap.part"
    cut.write_bytes(data[: _chunk_messages(data)[2][0] + 10])
    assert main(["compare", str(cut), "--out", str(tmp_path / "cmp.png")]) == 0
    out, err = capsys.readouterr()
    assert err.count("\n") == 1 and err.startswith(f"omniant: warning: {cut}: read ") and "is lost" in err
    assert (tmp_path / "cmp.png").stat().st_size > 0 and out


# ------------------------------------------------------------------------------ processes cut short


def _default_sigint() -> None:
    # A command started with ``&`` by a non-interactive shell (a CI script run in the background)
    # inherits SIGINT ignored, and Python then installs no KeyboardInterrupt handler: the signal this
    # test sends would do nothing and the run would go on to its end. The child gets the default back.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start(argv: list[str], cwd: Path) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "omniant.cli", *argv],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_default_sigint,
    )


def _wait_for_chunks(part: Path, proc: subprocess.Popen[str], nbytes: int, within_s: float = 90.0) -> None:
    """Until the writer has flushed ``nbytes`` (a few chunks) to ``part``."""
    deadline = time.monotonic() + within_s
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            out, err = proc.communicate()
            pytest.fail(f"the process ended before it was signalled: {out}{err}")
        if part.exists() and part.stat().st_size >= nbytes:
            return
        time.sleep(0.05)
    proc.kill()
    proc.communicate()
    pytest.fail(f"{part} did not reach {nbytes} bytes within {within_s} s")


def test_run_record_interrupted_by_sigint_is_a_closed_recording(tmp_path: Path) -> None:
    target = tmp_path / "run.mcap"
    # a crawling robot (0.02 m/s: the 120 s timeout, 1 200 cycles, about 4 s here) so that the run is
    # still going when the signal comes; at cruise the fused robot reaches the goal in 159 cycles
    slow = ["--set", "avoidance.cruise_speed_mps=0.02"]
    proc = _start(
        ["run", "course1", "--sensors", "fusion", *slow, "--record", str(target), "--out", "out"], tmp_path
    )
    _wait_for_chunks(tmp_path / ".run.mcap.part", proc, 60_000)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and err.strip().endswith("omniant run: interrupted"), out + err
    assert "Traceback" not in err
    assert not (tmp_path / ".run.mcap.part").exists()
    meta, msgs, notes = _read(target)
    assert notes == [] and meta is not None and meta["sensors"] == "fusion" and meta["course"] == "course1"
    assert len(msgs["/odom"]) >= 5
    summary = make_reader(target.open("rb")).get_summary()
    assert summary is not None and summary.statistics is not None
    assert summary.statistics.message_count == sum(len(v) for v in msgs.values())


def test_robot_record_stopped_by_sigterm_is_a_closed_recording(tmp_path: Path) -> None:
    target = tmp_path / "robot.mcap"
    argv = ["robot", "--emulate", "--course", "course1", "--sensors", "lidar", "--record", str(target)]
    proc = _start([*argv, "--timeout", "60"], tmp_path)
    _wait_for_chunks(tmp_path / ".robot.mcap.part", proc, 40_000)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 1 and "interrupted" in out and "Traceback" not in err, out + err
    meta, msgs, notes = _read(target)
    assert notes == [] and meta is not None and meta["source"] == "emulated"
    assert len(msgs["/odom"]) >= 5 and len(msgs["/scan"]) >= 5
    assert f"recorded {target}" in out


def test_a_sigkilled_run_leaves_a_readable_prefix_and_the_old_recording(tmp_path: Path) -> None:
    target = tmp_path / "run.mcap"
    with McapRecorder(target) as old:
        old.add_metadata(RUN_METADATA, {"course": "an earlier run"})
        old.write_cdr("/cmd_vel", "geometry_msgs/msg/Twist", bytes(4 + 48), 1.0)
    before = target.read_bytes()
    # a crawling robot (0.02 m/s: the 120 s timeout, 1 200 cycles, about 4 s here) so that the run is
    # still going when the signal comes; at cruise the fused robot reaches the goal in 159 cycles
    slow = ["--set", "avoidance.cruise_speed_mps=0.02"]
    proc = _start(
        ["run", "course1", "--sensors", "fusion", *slow, "--record", str(target), "--out", "out"], tmp_path
    )
    part = tmp_path / ".run.mcap.part"
    _wait_for_chunks(part, proc, 120_000)
    proc.kill()
    proc.communicate(timeout=30)
    assert target.read_bytes() == before  # an existing recording is never truncated by a run that fails
    meta, msgs, notes = _read(part)
    assert meta is not None and meta["course"] == "course1"
    n = sum(len(v) for v in msgs.values())
    assert len(notes) == 1 and f"read {n} messages" in notes[0] and "is lost" in notes[0]
    assert len(msgs["/odom"]) >= 10
    # the next run does not overwrite the remains: it writes beside them
    rec = McapRecorder(target).open()
    assert rec.part_path == tmp_path / ".run.mcap.2.part" and part.exists()
    rec.close()


def test_a_full_disk_stops_the_recording_and_keeps_what_was_written(tmp_path: Path) -> None:
    """A file-size limit (RLIMIT_FSIZE) in a child process stands in for a full disk."""
    target = tmp_path / "full.mcap"
    script = textwrap.dedent(
        f"""
        import resource, signal
        import numpy as np
        from omniant.rosio.messages import TWIST, twist_to_msg
        from omniant.rosio.record import RUN_METADATA, McapRecorder, RecordError
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (40_000, 40_000))
        rec = McapRecorder({str(target)!r}, compression="none", chunk_size=4096).open()
        rec.add_metadata(RUN_METADATA, {{"course": "disk full"}})
        k = 0
        try:
            while k < 100_000:
                rec.write("/cmd_vel", TWIST, twist_to_msg(np.array([0.001 * k, 0.0, 0.0])), 0.1 * k)
                k += 1
        except RecordError as exc:
            print(k)
            print(exc)
        rec.close()
        """
    )
    res = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    written, message = res.stdout.splitlines()
    assert "recording stopped" in message and f"kept in {tmp_path / '.full.mcap.part'}" in message
    assert not target.exists()
    got: list[str] = []
    part = tmp_path / ".full.mcap.part"
    meta, msgs = read_recording(part, {"/cmd_vel": "geometry_msgs/msg/Twist"}, on_loss=got.append)
    assert meta == {"course": "disk full"} and len(got) == 1
    xs = [m.linear.x for _, m in msgs["/cmd_vel"]]
    # the messages written before the failure, in order; the one whose write failed may be among them
    assert 100 < len(xs) <= int(written) + 1 and xs == pytest.approx([0.001 * k for k in range(len(xs))])
