"""Record ROS 2 messages to an MCAP file that rosbag2 tools and rosbags can open.

The file has profile ``ros2``; each message type gets one schema (encoding ``ros2msg``, the
rosbag2-style concatenated ``.msg`` text that rosbags generates), each topic one channel (message
encoding ``cdr``). Messages are stored as the CDR bytes of :func:`omniant.nodes.messages.cdr`, with
``log_time = publish_time =`` the stamp in whole nanoseconds.

This is the edge of the system: it writes a file, and is used by the trial loop or a node, never by
the numerical core.
"""

from __future__ import annotations

import json
import os
import struct
from collections.abc import Callable, Mapping
from pathlib import Path
from types import TracebackType
from typing import IO, Any

import numpy as np
import yaml
from mcap.writer import CompressionType, Writer

from omniant.core.config import to_dict
from omniant.core.errors import OmniantError
from omniant.core.types import FloatArray, rotation, wrap_angle
from omniant.nodes.messages import (
    GROUND_TRUTH_TOPIC,
    ODOMETRY,
    TYPESTORE,
    cdr,
    cycle_messages,
    from_cdr,
    odometry_to_msg,
)
from omniant.nodes.transport import qos_for
from omniant.trials.runner import CycleRecord

__all__ = [
    "RUN_METADATA",
    "McapRecorder",
    "RecordError",
    "offered_qos_text",
    "read_recording",
    "run_metadata",
    "schema_text",
]

_NS_PER_S = 1_000_000_000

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


class McapRecorder:
    """A ros2-profile MCAP file being written; use as a context manager.

    ``write(topic, msgtype, msg, stamp_s)`` serialises and stores one message; ``write_cdr`` stores
    bytes already serialised. A topic keeps the type of its first message. ``counts`` gives the
    messages written per topic. ``compression``: ``"zstd"`` (default, as rosbag2), ``"lz4"`` or
    ``"none"``.
    """

    def __init__(self, path: str | os.PathLike[str], compression: str = "zstd") -> None:
        kinds = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
        if compression not in kinds:
            raise RecordError(f"compression {compression!r}: choose one of {', '.join(kinds)}")
        self.path = Path(path)
        self._compression = kinds[compression]
        self._stream: IO[bytes] | None = None
        self._writer: Writer | None = None
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, tuple[int, str]] = {}
        self._sequence: dict[str, int] = {}

    @property
    def counts(self) -> dict[str, int]:
        """Messages written so far per topic."""
        return dict(self._sequence)

    def open(self) -> McapRecorder:
        """Create the file and write the MCAP header (profile ``ros2``)."""
        if self._stream is not None:
            raise RecordError(f"{self.path}: already open")
        try:
            self._stream = self.path.open("wb")
        except OSError as exc:
            raise RecordError(f"{self.path}: cannot create the recording ({exc.strerror})") from exc
        self._writer = Writer(self._stream, compression=self._compression)
        self._writer.start(profile="ros2", library="omniant")
        return self

    def close(self) -> None:
        """Write the summary and close the file; closing twice is harmless."""
        if self._stream is None:
            return
        try:
            if self._writer is not None:
                self._writer.finish()  # type: ignore[no-untyped-call]
        finally:
            self._stream.close()
            self._stream = None
            self._writer = None

    def __enter__(self) -> McapRecorder:
        return self.open()

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """Store a metadata record ``name`` of string keys and values (MCAP ``Metadata``)."""
        writer = self._writer
        if writer is None:
            raise RecordError(f"{self.path}: not open (use 'with McapRecorder(path) as rec:')")
        bad = [k for k, v in data.items() if not isinstance(k, str) or not isinstance(v, str)]
        if bad:
            raise RecordError(f"metadata {name!r}: keys and values must be strings ({bad[0]!r})")
        writer.add_metadata(name, dict(data))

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
        channel_id: int = writer.register_channel(
            topic, "cdr", schema_id, metadata={"offered_qos_profiles": offered_qos_text(topic)}
        )
        self._channels[topic] = (channel_id, msgtype)
        self._sequence[topic] = 0
        return channel_id

    def write_cdr(self, topic: str, msgtype: str, data: bytes, stamp_s: float) -> None:
        """Store CDR bytes (encapsulation header included) of type ``msgtype`` at ``stamp_s`` seconds."""
        writer = self._writer
        if writer is None:
            raise RecordError(f"{self.path}: not open (use 'with McapRecorder(path) as rec:')")
        if not stamp_s >= 0.0 or stamp_s == float("inf"):
            raise RecordError(f"topic {topic!r}: stamp {stamp_s!r} s must be finite and >= 0")
        channel_id = self._channel(writer, topic, msgtype)
        ns = round(stamp_s * _NS_PER_S)
        seq = self._sequence[topic]
        writer.add_message(channel_id, log_time=ns, data=data, publish_time=ns, sequence=seq)
        self._sequence[topic] = seq + 1

    def write(self, topic: str, msgtype: str, msg: object, stamp_s: float) -> None:
        """Serialise ``msg`` (a rosbags message of ``msgtype``) to CDR and store it at ``stamp_s``."""
        self.write_cdr(topic, msgtype, cdr(msg, msgtype), stamp_s)


def read_recording(
    path: str | os.PathLike[str],
    topics: Mapping[str, str],
    *,
    error: type[OmniantError] = RecordError,
    noun: str = "recording",
) -> tuple[dict[str, str] | None, dict[str, list[tuple[int, Any]]]]:
    """The ``RUN_METADATA`` record (None if absent) and, per topic of ``topics`` (name → ROS 2
    type), ``(log_time ns, decoded message)`` in log-time order, of the MCAP file at ``path``.

    A topic carrying another type or encoding than CDR, a file that cannot be opened, or one that is
    not readable MCAP raises ``error`` with a one-line message naming the file (``noun`` is how it
    calls it). Shared by ``omniant replay`` and ``omniant compare``."""
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    p = Path(path)
    meta: dict[str, str] | None = None
    msgs: dict[str, list[tuple[int, Any]]] = {topic: [] for topic in topics}
    try:
        with p.open("rb") as f:
            reader = make_reader(f)
            for m in reader.iter_metadata():
                if m.name == RUN_METADATA:
                    meta = dict(m.metadata)
            for schema, channel, message in reader.iter_messages(topics=list(topics), log_time_order=True):
                want = topics[channel.topic]
                if schema is None or schema.name != want or channel.message_encoding != "cdr":
                    got = schema.name if schema is not None else "no schema"
                    raise error(
                        f"{p}: topic {channel.topic!r} carries {got!r} ({channel.message_encoding}), "
                        f"not {want!r} (cdr)"
                    )
                msgs[channel.topic].append((message.log_time, from_cdr(message.data, want)))
    except OSError as exc:
        raise error(f"{p}: cannot read the {noun} ({exc.strerror or exc})") from None
    except error:
        raise
    except (McapError, struct.error, ValueError, KeyError, EOFError) as exc:
        raise error(f"{p}: not a readable MCAP {noun} ({exc})") from None
    return meta, msgs


def trial_observer(recorder: McapRecorder) -> Callable[[CycleRecord], None]:
    """An observer for ``omniant.trials.runner.simulate`` that records every control cycle:
    ``/scan`` (LaserScan), ``/radar/points`` (PointCloud2), ``/odom`` (Odometry: the robot's own
    estimate), ``/cmd_vel`` (Twist: the commanded body twist) and ``/clusters`` (MarkerArray), and,
    when the cycle carries the plant's true pose, ``/ground_truth`` (Odometry in frame ``world``).

    The ground-truth twist is the mean true motion over the previous control period in the robot
    frame at the mid-period heading: with ``dtheta = wrap(theta_k - theta_{k-1})``,
    ``v = R(-(theta_{k-1} + dtheta / 2)) (p_k - p_{k-1}) / dt`` and ``omega = dtheta / dt`` (zero at
    the first cycle, where the plant starts at rest). It is a backward difference of true poses, not
    the instantaneous twist, which the cycle record does not carry."""
    last_cloud: list[object] = [None]
    last_true: list[tuple[float, FloatArray] | None] = [None]

    def observe(rec: CycleRecord) -> None:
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
