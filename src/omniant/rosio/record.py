"""Record ROS 2 messages to an MCAP file that rosbag2 tools and rosbags can open.

The file has profile ``ros2``; each message type gets one schema (encoding ``ros2msg``, the
rosbag2-style concatenated ``.msg`` text that rosbags generates), each topic one channel (message
encoding ``cdr``) with the metadata rosbag2's MCAP storage writes (ros2/rosbag2
``rosbag2_storage_mcap/src/mcap_storage.cpp``, ``MCAPStorage::create_topic``): ``offered_qos_profiles``
(:func:`offered_qos_text`) and ``topic_type_hash``, the type's REP 2016 ``RIHS01_`` hash as ROS 2
Iron and later compute it (:func:`omniant.rosio.ros_graph.type_hash`, the one the Zenoh key
expressions carry). Messages are stored as the CDR bytes of :func:`omniant.rosio.messages.cdr`, with
``log_time = publish_time =`` the stamp in whole nanoseconds.

This is the edge of the system: it writes a file, and is used by the trial loop or a node, never by
the numerical core.

Over 400 lines (just) because it is the writer and the reader of one file layout: the schemas, channels,
QoS metadata and ``RUN_METADATA`` record :class:`McapRecorder` writes are what :func:`read_recording`
checks, and a killed recorder's ``.part`` file is what the reader takes up to its last complete chunk.
"""

from __future__ import annotations

import json
import os
import struct
import sys
import threading
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from types import TracebackType
from typing import IO, Any

import numpy as np
import yaml
from mcap.writer import CompressionType, Writer

from omniant.core.config import to_dict
from omniant.core.errors import OmniantError
from omniant.core.types import FloatArray, rotation, wrap_angle
from omniant.rosio.interrupts import held_signals
from omniant.rosio.messages import (
    GROUND_TRUTH_TOPIC,
    ODOMETRY,
    TF_MESSAGE,
    TF_STATIC_TOPIC,
    TYPESTORE,
    cdr,
    cycle_messages,
    from_cdr,
    odometry_to_msg,
    static_transforms,
)
from omniant.rosio.ros_graph import type_hash
from omniant.rosio.transport import qos_for
from omniant.trials.runner import CycleRecord

__all__ = [
    "DEFAULT_CHUNK_SIZE",
    "RUN_METADATA",
    "McapRecorder",
    "RecordError",
    "offered_qos_text",
    "read_recording",
    "run_metadata",
    "schema_text",
]

_NS_PER_S = 1_000_000_000

DEFAULT_CHUNK_SIZE = 64 * 1024
"""Uncompressed bytes per MCAP chunk: what a killed recorder can lose (about 0.8 s of a fusion run)."""

RUN_METADATA = "omniant.run"
"""Name of the MCAP metadata record that says which run a recording is (see :func:`run_metadata`)."""


class RecordError(OmniantError):
    """A recording cannot be written as asked (type clash on a topic, bad stamp, closed file)."""


def offered_qos_text(topic: str) -> str:
    """The ``offered_qos_profiles`` channel metadata rosbag2 writes (and the MCAP ros2 profile
    requires): omniant's publisher QoS on ``topic`` (``qos_for``) as rosbag2's YAML, dumped by
    rosbags' own ``dump_qos_v9``. Deadline, lifespan and lease are rmw's "unspecified" ``{0, 0}``
    and liveliness system default, as rclcpp's default and sensor-data profiles have them."""
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
    from rosbags.rosbag2.metadata import dump_qos_v9

    profile = qos_for(topic)
    zero = QosTime(0, 0)
    qos = Qos(
        QosHistory.KEEP_LAST,
        profile.depth,
        QosReliability.BEST_EFFORT if profile.reliability == "best_effort" else QosReliability.RELIABLE,
        QosDurability.TRANSIENT_LOCAL if profile.durability == "transient_local" else QosDurability.VOLATILE,
        zero,
        zero,
        QosLiveliness.SYSTEM_DEFAULT,
        zero,
        False,
    )
    return yaml.safe_dump(dump_qos_v9([qos]), default_flow_style=False).strip()


def schema_text(msgtype: str) -> str:
    """The ``ros2msg`` schema of a type: its definition, then every nested one after a ``MSG:`` line."""
    if msgtype not in TYPESTORE.types:
        raise RecordError(f"message type {msgtype!r} is not in the ROS 2 type store")
    text, _ = TYPESTORE.generate_msgdef(msgtype, ros_version=2)
    return text


def _part_candidates(path: Path) -> Iterator[Path]:
    yield path.with_name(f".{path.name}.part")
    for k in range(2, 100):
        yield path.with_name(f".{path.name}.{k}.part")


class McapRecorder:
    """A ros2-profile MCAP file being written; use as a context manager.

    ``write(topic, msgtype, msg, stamp_s)`` serialises and stores one message; ``write_cdr`` stores
    bytes already serialised. A topic keeps the type of its first message. ``counts`` gives the
    messages written per topic. ``compression``: ``"zstd"`` (default, as rosbag2), ``"lz4"`` or
    ``"none"``. Thread-safe.

    Nothing is lost to a crash but the last chunk: the file is written as ``.NAME.part`` beside
    ``path`` (``.NAME.2.part``, ... if that exists: a crashed run's remains are never overwritten),
    in chunks of ``chunk_size`` uncompressed bytes (64 KiB, under a second of a robot run), each
    flushed to the operating system when it is complete, with chunk, data-section and summary CRCs.
    :meth:`close` writes the summary and renames the file to ``path``; until then an existing file
    at ``path`` is untouched. Leaving the ``with`` block by an exception (other than
    ``KeyboardInterrupt``, which closes normally) finishes the file but keeps it as ``.part``
    (removed if no message was written). A killed process leaves the ``.part`` file, which
    :func:`read_recording` reads up to its last complete chunk. A failed write (disk full) raises
    :class:`RecordError` once and stops the recording; what was written stays in the ``.part`` file.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        compression: str = "zstd",
        chunk_size: int = DEFAULT_CHUNK_SIZE,
    ) -> None:
        kinds = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
        if compression not in kinds:
            raise RecordError(f"compression {compression!r}: choose one of {', '.join(kinds)}")
        if isinstance(chunk_size, bool) or not isinstance(chunk_size, int) or chunk_size < 1:
            raise RecordError(f"chunk_size {chunk_size!r}: need a positive number of bytes")
        self.path = Path(path)
        self.part_path: Path | None = None
        """Where the file is being written (None before :meth:`open`)."""
        self._compression = kinds[compression]
        self._chunk_size = chunk_size
        self._stream: IO[bytes] | None = None
        self._writer: Writer | None = None
        self._failed: str | None = None
        self._lock = threading.Lock()
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, tuple[int, str]] = {}
        self._sequence: dict[str, int] = {}

    @property
    def counts(self) -> dict[str, int]:
        """Messages written so far per topic."""
        return dict(self._sequence)

    def open(self) -> McapRecorder:
        """Create the ``.part`` file and write the MCAP header (profile ``ros2``)."""
        with held_signals(), self._lock:
            if self._stream is not None:
                raise RecordError(f"{self.path}: already open")
            for part in _part_candidates(self.path):
                try:
                    stream = part.open("xb")
                    break
                except FileExistsError:
                    continue
                except OSError as exc:
                    raise RecordError(f"{self.path}: cannot create the recording ({exc.strerror})") from None
            else:
                raise RecordError(f"{self.path}: 98 unfinished .part recordings beside it; move them away")
            self._stream, self.part_path, self._failed = stream, part, None
            self._writer = Writer(
                stream, chunk_size=self._chunk_size, compression=self._compression, enable_data_crcs=True
            )
            self._guarded(lambda w: w.start(profile="ros2", library="omniant"))
        return self

    def _guarded(self, action: Callable[[Writer], object]) -> None:
        """Run ``action(writer)`` and flush what it wrote; an ``OSError`` stops the recording (call
        with the lock held)."""
        writer, stream = self._writer, self._stream
        if writer is None or stream is None:
            raise RecordError(f"{self.path}: not open (use 'with McapRecorder(path) as rec:')")
        if self._failed is not None:
            raise RecordError(self._failed)
        try:
            action(writer)
            stream.flush()
        except OSError as exc:
            self._failed = (
                f"{self.path}: recording stopped ({exc.strerror or exc}); the messages written before "
                f"are kept in {self.part_path}"
            )
            raise RecordError(self._failed) from None

    def close(self) -> None:
        """Write the summary, close the file and rename it to ``path``; closing twice is harmless."""
        self._finish(into_place=True)

    def _finish(self, into_place: bool) -> None:
        with held_signals(), self._lock:
            stream, part = self._stream, self.part_path
            if stream is None or part is None:
                return
            finished = self._failed is None
            try:
                if finished:
                    self._guarded(lambda w: w.finish())  # type: ignore[no-untyped-call]
                    os.fsync(stream.fileno())
            except (RecordError, OSError):
                finished = False  # the .part file keeps what was written
            finally:
                self._stream = self._writer = None
                try:
                    stream.close()
                except OSError:  # the buffer of a failed write, still unwritable: already reported
                    finished = False
            if not (finished and into_place):
                if finished and not self._sequence:
                    part.unlink(missing_ok=True)  # nothing recorded: nothing to keep
                return
            try:
                os.replace(part, self.path)
            except OSError as exc:
                raise RecordError(
                    f"{self.path}: cannot move the finished recording into place ({exc.strerror}); "
                    f"it is kept in {part}"
                ) from None

    def __enter__(self) -> McapRecorder:
        return self.open()

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self._finish(into_place=exc_type is None or issubclass(exc_type, KeyboardInterrupt))

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """Store a metadata record ``name`` of string keys and values (MCAP ``Metadata``)."""
        bad = [k for k, v in data.items() if not isinstance(k, str) or not isinstance(v, str)]
        if bad:
            raise RecordError(f"metadata {name!r}: keys and values must be strings ({bad[0]!r})")
        with held_signals(), self._lock:
            self._guarded(lambda w: w.add_metadata(name, dict(data)))

    def _channel(self, writer: Writer, topic: str, msgtype: str) -> int:
        known = self._channels.get(topic)
        if known is not None:
            if known[1] != msgtype:
                raise RecordError(f"topic {topic!r} carries {known[1]!r}, not {msgtype!r}")
            return known[0]
        if not topic.startswith("/"):
            raise RecordError(f"topic {topic!r}: ROS 2 topic names in a recording start with '/'")
        schema_id = self._schemas.get(msgtype)
        if schema_id is None:
            schema_id = writer.register_schema(msgtype, "ros2msg", schema_text(msgtype).encode())
            self._schemas[msgtype] = schema_id
        metadata = {"offered_qos_profiles": offered_qos_text(topic), "topic_type_hash": type_hash(msgtype)}
        channel_id: int = writer.register_channel(topic, "cdr", schema_id, metadata=metadata)
        self._channels[topic] = (channel_id, msgtype)
        self._sequence[topic] = 0
        return channel_id

    def write_cdr(self, topic: str, msgtype: str, data: bytes, stamp_s: float) -> None:
        """Store CDR bytes (encapsulation header included) of type ``msgtype`` at ``stamp_s`` seconds."""
        if not stamp_s >= 0.0 or stamp_s == float("inf"):
            raise RecordError(f"topic {topic!r}: stamp {stamp_s!r} s must be finite and >= 0")
        ns = round(stamp_s * _NS_PER_S)

        def add(writer: Writer) -> None:
            channel_id = self._channel(writer, topic, msgtype)
            seq = self._sequence[topic]
            writer.add_message(channel_id, log_time=ns, data=data, publish_time=ns, sequence=seq)
            self._sequence[topic] = seq + 1

        with held_signals(), self._lock:
            self._guarded(add)

    def write(self, topic: str, msgtype: str, msg: object, stamp_s: float) -> None:
        """Serialise ``msg`` (a rosbags message of ``msgtype``) to CDR and store it at ``stamp_s``."""
        self.write_cdr(topic, msgtype, cdr(msg, msgtype), stamp_s)


def _stderr_note(text: str) -> None:
    print(f"omniant: warning: {text}", file=sys.stderr, flush=True)


def read_recording(
    path: str | os.PathLike[str],
    topics: Mapping[str, str],
    *,
    error: type[OmniantError] = RecordError,
    noun: str = "recording",
    on_loss: Callable[[str], None] | None = None,
) -> tuple[dict[str, str] | None, dict[str, list[tuple[int, Any]]]]:
    """The ``RUN_METADATA`` record (None if absent) and, per topic of ``topics`` (name → ROS 2
    type), ``(log_time ns, decoded message)`` in log-time order, of the MCAP file at ``path``.

    Every CRC the file carries is checked (:mod:`omniant.rosio.mcap_scan`). A damaged file, a
    topic carrying another type or encoding than CDR, a message that does not decode, or a file
    that cannot be opened raises ``error`` with a one-line message naming the file and where
    (``noun`` is how it calls it). A file cut short (its writer killed: no summary) gives what it
    holds up to its last complete record, and ``on_loss(text)`` is told how much is lost (default:
    a warning line on stderr). Shared by ``omniant replay`` and ``omniant compare``."""
    from rosbags.serde import SerdeError

    from omniant.rosio.mcap_scan import scan

    p = Path(path)
    try:
        found = scan(p, error, noun)
    except OSError as exc:
        raise error(f"{p}: cannot read the {noun} ({exc.strerror or exc})") from None
    meta: dict[str, str] | None = None
    for m in found.metadata:
        if m.name == RUN_METADATA:
            meta = dict(m.metadata)
    msgs: dict[str, list[tuple[int, Any]]] = {topic: [] for topic in topics}
    for at, message in sorted(found.messages, key=lambda am: am[1].log_time):
        channel = found.channels[message.channel_id]
        want = topics.get(channel.topic)
        if want is None:
            continue
        schema = found.schemas.get(channel.schema_id)
        if schema is None or schema.name != want or channel.message_encoding != "cdr":
            got = schema.name if schema is not None else "no schema"
            raise error(
                f"{p}: topic {channel.topic!r} carries {got!r} ({channel.message_encoding}), "
                f"not {want!r} (cdr)"
            )
        try:
            decoded = from_cdr(message.data, want)
        except (SerdeError, ValueError, struct.error, IndexError, UnicodeDecodeError) as exc:
            raise error(
                f"{p}: topic {channel.topic!r}: the message logged at {message.log_time * 1e-9:.3f} s "
                f"(record at byte {at}) does not decode as {want} ({exc})"
            ) from None
        msgs[channel.topic].append((message.log_time, decoded))
    if found.loss is not None:
        (on_loss or _stderr_note)(f"{p}: {found.loss}")
    return meta, msgs


def trial_observer(recorder: McapRecorder, config: Any = None) -> Callable[[CycleRecord], None]:
    """An observer for ``omniant.trials.runner.simulate`` that records every control cycle:
    ``/scan`` (LaserScan), ``/radar/points`` (PointCloud2), ``/odom`` (Odometry: the robot's own
    estimate), ``/cmd_vel`` (Twist: the commanded body twist), ``/clusters`` (MarkerArray) and
    ``/tf`` (``odom`` -> ``base_link``), and, when the cycle carries the plant's true pose,
    ``/ground_truth`` (Odometry in frame ``world``). Given the trial's ``config`` (a ``TrialConfig``),
    ``/tf_static`` (the sensor mounts of :func:`omniant.trials.config.sensor_layout`) is written once,
    before the first cycle's messages, stamped with its time.

    The ground-truth twist is the mean true motion over the previous control period in the robot
    frame at the mid-period heading: with ``dtheta = wrap(theta_k - theta_{k-1})``,
    ``v = R(-(theta_{k-1} + dtheta / 2)) (p_k - p_{k-1}) / dt`` and ``omega = dtheta / dt`` (zero at
    the first cycle, where the plant starts at rest). It is a backward difference of true poses, not
    the instantaneous twist, which the cycle record does not carry."""
    last_cloud: list[object] = [None]
    last_true: list[tuple[float, FloatArray] | None] = [None]
    mounts = None if config is None else _mounts(config)

    def observe(rec: CycleRecord) -> None:
        nonlocal mounts
        if mounts is not None:
            recorder.write(TF_STATIC_TOPIC, TF_MESSAGE, static_transforms(rec.t, *mounts), rec.t)
            mounts = None
        cloud = rec.cloud if rec.cloud is not last_cloud[0] else None
        last_cloud[0] = rec.cloud if rec.cloud is not None else last_cloud[0]
        for topic, msgtype, msg in cycle_messages(rec.t, rec.scan, cloud, rec.output):
            recorder.write(topic, msgtype, msg, rec.t)
        if rec.true_pose is not None:
            pose = np.asarray(rec.true_pose, dtype=np.float64).reshape(3)
            twist = np.zeros(3)
            prev = last_true[0]
            if prev is not None and rec.t > prev[0]:
                dt = rec.t - prev[0]
                d = pose - prev[1]
                dtheta = float(wrap_angle(d[2]))
                twist[:2] = rotation(-(float(prev[1][2]) + 0.5 * dtheta)) @ d[:2] / dt
                twist[2] = dtheta / dt
            last_true[0] = (rec.t, pose.copy())
            msg = odometry_to_msg(rec.t, pose, twist, frame_id="world")
            recorder.write(GROUND_TRUTH_TOPIC, ODOMETRY, msg, rec.t)

    return observe


def _mounts(config: Any) -> tuple[FloatArray, FloatArray]:
    """The LIDAR's and the RADAR's robot-frame poses of a trial configuration (what its controller uses)."""
    from omniant.trials.config import sensor_layout

    layout = sensor_layout(config)
    return layout.lidar_mount, layout.radar_mount


def run_metadata(
    course: str,
    *,
    moving: bool,
    sensors: str,
    seed: int,
    plant: str,
    config: object,
    source: str = "simulated",
) -> dict[str, str]:
    """The identity of a run as MCAP metadata (all strings), stored as ``RUN_METADATA``.

    ``course``: a shipped course's name or a course file's path; ``config``: the resolved
    ``TrialConfig``, stored as JSON (``omniant.core.config.to_dict``) so a replay can rebuild the
    controller exactly as it ran; ``source``: where the data came from (``"simulated"``,
    ``"emulated"``, ``"robot"``)."""
    return {
        "course": course,
        "moving": "true" if moving else "false",
        "sensors": sensors,
        "seed": str(seed),
        "plant": plant,
        "config": json.dumps(to_dict(config), sort_keys=True),
        "source": source,
    }
