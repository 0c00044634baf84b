"""Cyclone DDS transport speaking rmw_cyclonedds' wire conventions (ROS 2 ``rmw_cyclonedds_cpp``).

From ros2/rmw_cyclonedds (summarised in the project's ROS2_WIRE.md):

- DDS topic ``rt`` + ROS name: ``/scan`` -> ``rt/scan`` (``namespace_prefix.hpp``);
- DDS type ``<pkg>::msg::dds_::<Name>_``, nested types likewise (``std_msgs::msg::dds_::Header_``,
  ``builtin_interfaces::msg::dds_::Time_``) and the plain ROS field names
  (``MessageTypeSupport_impl.hpp``);
- payload: encapsulation header ``00 01 00 00`` then plain XCDR1, the bytes rosbags produces;
- QoS from ``create_readwrite_qos`` (``rmw_node.cpp``): keep-last ``depth``, reliable with an infinite
  blocking time or best effort, volatile or transient local (durability service keep-last ``depth``),
  automatic liveliness with an infinite lease, no autodispose.

Design: the transport moves bytes. Each ROS type gets a ``cyclonedds.idl.IdlStruct`` generated from
rosbags' Jazzy definitions (:func:`idl_type`): it names the DDS type, carries its XTypes type information
and lets Cyclone check every sample against the layout. Publishing hands the CDR bytes straight to
Cyclone's serialised-sample write (``ddspy_write_ts``, what ``DataWriter.write`` calls after its own
serialiser) and taking returns the received serialised sample; no Python object is built on either side.
On the wire a sample is padded to a multiple of 4 bytes, the pad count in the low two bits of the
encapsulation options (XTypes 1.3, 7.6.3.1.2; Cyclone's C reader honours them). A received sample is
decoded once with rosbags to find its end: padding dropped and options zeroed, the subscriber gets
exactly rosbags' bytes; a sample rosbags cannot decode as the subscribed type is counted in ``dropped``.

Participants are loopback only unless ``allow_remote`` (:func:`loopback_config`).

Over 400 lines because it is one transport and the one wire mapping it speaks: the rmw_cyclonedds names,
IDL types, QoS, padding and canonical bytes are used only by :class:`DdsTransport`, and the tests check
them together (golden bytes, a plain IDL peer, a second process).
"""

from __future__ import annotations

import atexit
import importlib
import logging
import sys
import threading
import weakref
from typing import Any, Final

from cyclonedds.core import (
    DDSException,
    GuardCondition,
    InstanceState,
    ReadCondition,
    SampleState,
    ViewState,
    WaitSet,
)
from cyclonedds.domain import Domain, DomainParticipant
from cyclonedds.idl import IdlStruct, make_idl_struct
from cyclonedds.idl import types as idl
from cyclonedds.pub import DataWriter
from cyclonedds.qos import Policy, Qos
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration
from rosbags.interfaces import Nodetype

from omniant.rosio.messages import TYPESTORE
from omniant.rosio.transport import (
    Callback,
    QosProfile,
    Subscription,
    TransportError,
    check_msgtype,
    check_stamp,
    check_topic,
    qos_for,
)

__all__ = [
    "MAX_AUTO_PARTICIPANT_INDEX",
    "DdsTransport",
    "canonical_cdr",
    "dds_qos",
    "dds_topic_name",
    "dds_type_name",
    "idl_type",
    "loopback_config",
    "wire_bytes",
]

# Cyclone's serialised-sample entry points: a compiled module without type stubs.
_clayer: Any = importlib.import_module("cyclonedds._clayer")
_log = logging.getLogger(__name__)
# cyclonedds' IDL generics are runtime __class_getitem__ tricks that mypy cannot index.
_array: Any = idl.array
_sequence: Any = idl.sequence
_bounded_str: Any = idl.bounded_str

MAX_AUTO_PARTICIPANT_INDEX: Final = 32
"""Highest participant index probed on loopback (Cyclone's default 9 allows only 10 processes per host)."""
_MAX_DOMAIN_ID: Final = 232
_MAX_STAMP_NS: Final = (1 << 32) * 1_000_000_000 - 1
_TAKE_BATCH: Final = 256
_WAKE_NS: Final = 1_000_000_000
_JOIN_S: Final = 5.0
_ANY_STATE: Final = SampleState.Any | ViewState.Any | InstanceState.Any
_BASE_TYPES: Final[dict[str, Any]] = {
    **{n: getattr(idl, n) for n in ("int8", "int16", "int32", "int64", "float32", "float64")},
    **{n: getattr(idl, n) for n in ("uint8", "uint16", "uint32", "uint64")},
    "bool": bool,
    "byte": idl.uint8,  # byte and char are uint8 in rmw_cyclonedds' XTypes types (dyntype.cpp), not octet
    "char": idl.uint8,
}
_types: dict[str, type[IdlStruct]] = {}
_types_lock = threading.Lock()


def dds_topic_name(topic: str) -> str:
    """rmw_cyclonedds' DDS topic of a ROS topic: ``"rt" + topic`` (``/scan`` -> ``rt/scan``)."""
    return "rt" + check_topic(topic)


def dds_type_name(msgtype: str) -> str:
    """``pkg::msg::dds_::Name_`` of ``pkg/msg/Name``."""
    pkg, kind, name = check_msgtype(msgtype).split("/")
    return f"{pkg}::{kind}::dds_::{name}_"


def _field_type(desc: tuple[Any, Any], where: str) -> Any:
    kind, arg = desc
    if kind == Nodetype.BASE:
        name, bound = arg
        if name == "string":
            return _bounded_str[bound] if bound else str
        if name not in _BASE_TYPES:
            raise TransportError(f"{where}: ROS type {name!r} has no Cyclone DDS Python mapping")
        return _BASE_TYPES[name]
    if kind == Nodetype.NAME:
        return _build(str(arg))
    if kind == Nodetype.ARRAY:  # T[N]: N elements, no length on the wire
        sub, length = arg
        return _array[_field_type(sub, where), int(length)]
    if kind == Nodetype.SEQUENCE:  # T[] or T[<=N]: uint32 length, then the elements
        sub, bound = arg
        element = _field_type(sub, where)
        return _sequence[element, int(bound)] if bound else _sequence[element]
    raise TransportError(f"{where}: unsupported field node {desc!r}")


def _build(msgtype: str) -> type[IdlStruct]:
    cls = _types.get(msgtype)
    if cls is None:
        try:
            _, fields = TYPESTORE.fielddefs[msgtype]
        except KeyError:
            raise TransportError(f"message type {msgtype!r}: not in the Jazzy type store") from None
        name = dds_type_name(msgtype)
        members = {fname: _field_type(desc, f"{msgtype}.{fname}") for fname, desc in fields}
        cls = make_idl_struct(name.rsplit("::", 1)[1], name, members)
        _types[msgtype] = cls
    return cls


def idl_type(msgtype: str) -> type[IdlStruct]:
    """The ``IdlStruct`` class of ``msgtype`` (``pkg/msg/Name``) built from rosbags' Jazzy definition.

    Named ``pkg::msg::dds_::Name_`` (nested types likewise), final extensibility (plain XCDR1), ROS field
    names; ``T[N]`` -> ``array[T, N]``, ``T[]`` -> ``sequence[T]``, ``T[<=N]`` -> ``sequence[T, N]``,
    ``string<=N`` -> ``bounded_str[N]``, ``char`` and ``byte`` -> ``uint8``: the rules of rmw_cyclonedds'
    XTypes dynamic types (``dyntype.cpp``, 2025), so the type information is assignable. Built once
    per process and cached.
    """
    check_msgtype(msgtype)
    with _types_lock:
        return _build(msgtype)


def dds_qos(profile: QosProfile) -> Qos:
    """Cyclone QoS for a ROS profile, as rmw_cyclonedds' ``create_readwrite_qos`` builds it."""
    if isinstance(profile.depth, bool) or not isinstance(profile.depth, int) or profile.depth < 1:
        raise TransportError(f"QoS depth {profile.depth!r}: need an integer >= 1")
    history = Policy.History.KeepLast(profile.depth)
    if profile.reliability == "reliable":
        reliability: Any = Policy.Reliability.Reliable(duration(infinite=True))
    elif profile.reliability == "best_effort":
        reliability = Policy.Reliability.BestEffort
    else:
        raise TransportError(f"QoS reliability {profile.reliability!r}: need 'reliable' or 'best_effort'")
    policies: list[Any] = [
        history,
        reliability,
        Policy.Liveliness.Automatic(duration(infinite=True)),
        Policy.WriterDataLifecycle(autodispose=False),
    ]
    if profile.durability == "volatile":
        policies.append(Policy.Durability.Volatile)
    elif profile.durability == "transient_local":
        policies.append(Policy.Durability.TransientLocal)
        policies.append(Policy.DurabilityService(0, history, -1, -1, -1))
    else:
        raise TransportError(f"QoS durability {profile.durability!r}: need 'volatile' or 'transient_local'")
    return Qos(*policies)


def loopback_config() -> str:
    """Cyclone XML for a loopback-only domain: the 127.0.0.1 interface (``lo``), no multicast, unicast
    discovery of participant indices 0..``MAX_AUTO_PARTICIPANT_INDEX`` on 127.0.0.1 (ROS 2's
    ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` configures rmw_cyclonedds the same way)."""
    return (
        '<CycloneDDS><Domain id="any">'
        '<General><Interfaces><NetworkInterface address="127.0.0.1"/></Interfaces>'
        "<AllowMulticast>false</AllowMulticast></General>"
        "<Discovery><ParticipantIndex>auto</ParticipantIndex>"
        f"<MaxAutoParticipantIndex>{MAX_AUTO_PARTICIPANT_INDEX}</MaxAutoParticipantIndex>"
        '<Peers><Peer address="127.0.0.1"/></Peers></Discovery>'
        "</Domain></CycloneDDS>"
    )


def wire_bytes(cdr_bytes: bytes) -> bytes:
    """The serialised sample put on the wire: ``cdr_bytes`` zero-padded to a multiple of 4, the pad count
    in the low two bits of the options (byte 3), as XTypes 1.3 7.6.3.1.2 asks."""
    data = bytes(cdr_bytes)
    if len(data) < 4:
        raise TransportError(f"CDR sample of {len(data)} bytes: shorter than its 4-byte encapsulation header")
    pad = -len(data) % 4
    if not pad:
        return data
    return data[:3] + bytes([(data[3] & 0xFC) | pad]) + data[4:] + bytes(pad)


def canonical_cdr(data: bytes, msgtype: str) -> bytes:
    """``data`` as rosbags writes it: decoded as ``msgtype`` to find its end, trailing padding dropped and
    the options zeroed. TransportError if it is not a ``msgtype`` sample in little- or big-endian CDR."""
    if len(data) < 4 or data[0] != 0 or data[1] > 1:
        raise TransportError(f"{msgtype} sample: encapsulation {bytes(data[:4]).hex()} is not plain CDR")
    msgdef = TYPESTORE.get_msgdef(msgtype)
    decode = msgdef.deserialize_cdr_le if data[1] else msgdef.deserialize_cdr_be
    try:
        _, end = decode(memoryview(data)[4:], 0, msgdef.cls, TYPESTORE)
    except Exception as exc:  # rosbags raises struct.error, ValueError, IndexError, UnicodeDecodeError
        raise TransportError(f"{msgtype} sample of {len(data)} bytes does not decode: {exc}") from None
    if not 4 + end <= len(data) <= 4 + end + 3:
        raise TransportError(f"{msgtype} sample: {len(data)} bytes, its content ends at {4 + end}")
    return bytes(data[:2]) + b"\x00\x00" + bytes(data[4 : 4 + end])


class _DomainUse:
    """One process-wide use of a DDS domain: Cyclone allows one configuration per domain id."""

    def __init__(self, domain: Domain | None, loopback: bool) -> None:
        self.domain = domain
        self.loopback = loopback
        self.users = 0


_domains: dict[int, _DomainUse] = {}
_domains_lock = threading.Lock()


def _acquire_domain(domain_id: int, loopback: bool) -> None:
    with _domains_lock:
        use = _domains.get(domain_id)
        if use is None:
            try:  # an explicit Domain ignores CYCLONEDDS_URI; without one, Cyclone reads it
                use = _DomainUse(Domain(domain_id, loopback_config()) if loopback else None, loopback)
            except Exception as exc:
                raise TransportError(
                    f"dds domain {domain_id}: Cyclone refused the loopback config: {exc}"
                ) from None
            _domains[domain_id] = use
        elif use.loopback != loopback:
            raise TransportError(
                f"dds domain {domain_id}: already open in this process with allow_remote={not use.loopback}; "
                "one process uses a domain either loopback-only or remote, not both"
            )
        use.users += 1


def _release_domain(domain_id: int) -> None:
    with _domains_lock:
        use = _domains[domain_id]
        use.users -= 1
        if use.users == 0:
            del _domains[domain_id]
            if use.domain is not None:
                _delete(use.domain)


def _delete(entity: Any) -> None:
    """Delete a Cyclone entity now (``Entity.__del__`` runs ``dds_delete`` once; later calls are no-ops)."""
    entity.__del__()


class _DdsSubscription:
    def __init__(self, owner: DdsTransport, msgtype: str, reader: Any, callback: Callback) -> None:
        self._owner = owner
        self.msgtype = msgtype
        self.reader = reader
        self.condition = ReadCondition(reader, SampleState.NotRead | ViewState.Any | InstanceState.Any)
        self.callback = callback
        self.active = True

    def close(self) -> None:
        self._owner._remove(self)


class DdsTransport:
    """Publish and subscribe CDR bytes over Cyclone DDS with rmw_cyclonedds' names and QoS.

    ``domain_id`` is ``ROS_DOMAIN_ID`` (0..232). Loopback only (:func:`loopback_config`, whatever
    ``CYCLONEDDS_URI`` says) unless ``allow_remote=True``, which takes Cyclone's defaults (every
    interface, multicast discovery) as amended by ``CYCLONEDDS_URI``: the LAN option. QoS per topic is
    :func:`omniant.rosio.transport.qos_for`. The stamp is the DDS source timestamp both ways (ROS 2 nodes
    write their publish time there; ``header.stamp`` is in the message). A topic keeps the type of its first
    publisher or subscriber here. Callbacks run on one reader thread per transport, in arrival order;
    invalid samples (a writer gone) are skipped, undecodable ones counted in ``dropped``, and an exception
    from a callback is logged and counted in ``callback_errors``. ``close()`` stops the thread and deletes
    every entity; open transports are closed at interpreter exit.
    """

    def __init__(self, domain_id: int = 0, allow_remote: bool = False) -> None:
        if (
            isinstance(domain_id, bool)
            or not isinstance(domain_id, int)
            or not 0 <= domain_id <= _MAX_DOMAIN_ID
        ):
            raise TransportError(
                f"dds domain_id {domain_id!r}: need an integer in [0, {_MAX_DOMAIN_ID}] (ROS_DOMAIN_ID)"
            )
        if not isinstance(allow_remote, bool):
            raise TransportError(f"dds allow_remote {allow_remote!r}: need True or False")
        self.domain_id = domain_id
        self.allow_remote = allow_remote
        self.config: str | None = None if allow_remote else loopback_config()
        _acquire_domain(domain_id, loopback=not allow_remote)
        participant: Any = None
        try:
            participant = DomainParticipant(domain_id)
            self._waitset = WaitSet(participant)
            self._wake = GuardCondition(participant)  # close() sets it; keeps the waitset non-empty
            self._waitset.attach(self._wake)
        except Exception as exc:
            if participant is not None:
                _delete(participant)
            _release_domain(domain_id)
            raise TransportError(f"dds participant on domain {domain_id}: {exc}") from None
        self._participant = participant
        self._lock = threading.RLock()
        self._types: dict[str, str] = {}
        self._topics: dict[str, Any] = {}
        self._writers: dict[str, Any] = {}
        self._subs: list[_DdsSubscription] = []
        self._thread: threading.Thread | None = None
        self.dropped = 0
        self.callback_errors = 0
        self._closed = False
        _open.add(self)

    def _topic(self, topic: str, msgtype: str) -> Any:
        """The DDS topic for ``topic``; call with the lock held."""
        if self._closed:
            raise TransportError("dds transport: used after close()")
        known = self._types.setdefault(topic, msgtype)
        if known != msgtype:
            raise TransportError(f"topic {topic!r}: carries {known!r}, not {msgtype!r}")
        entity = self._topics.get(topic)
        if entity is None:
            qos = dds_qos(qos_for(topic))
            entity = Topic(self._participant, dds_topic_name(topic), idl_type(msgtype), qos=qos)
            self._topics[topic] = entity
        return entity

    def _writer(self, topic: str, msgtype: str) -> Any:
        with self._lock:
            writer = self._writers.get(topic)
            if writer is None or self._types[topic] != msgtype:
                topic_entity = self._topic(topic, msgtype)
                writer = DataWriter(self._participant, topic_entity, qos=dds_qos(qos_for(topic)))
                self._writers[topic] = writer
            return writer

    def advertise(self, topic: str, msgtype: str) -> None:
        """Create the writer of ``msgtype`` on ``topic`` now, sending nothing (idempotent; :meth:`publish`
        does it on first use). Readers elsewhere discover a new writer within milliseconds on loopback;
        what it writes before that is not delivered (volatile QoS), so a node advertises at start-up."""
        check_topic(topic)
        check_msgtype(msgtype)
        self._writer(topic, msgtype)

    def matched_subscribers(self, topic: str, msgtype: str) -> tuple[str, ...]:
        """The DDS readers this transport's writer of ``msgtype`` on ``topic`` is matched with now
        (publication matched status), each as ``"a DDS reader of participant <GUID>"``."""
        check_topic(topic)
        check_msgtype(msgtype)
        writer = self._writer(topic, msgtype)
        found = []
        for handle in writer.get_matched_subscriptions():
            try:
                data = writer.get_matched_subscription_data(handle)
            except DDSException:  # the reader left between the two calls
                continue
            found.append(f"a DDS reader of participant {data.participant_key}")
        return tuple(sorted(found))

    def publish(self, topic: str, msgtype: str, cdr_bytes: bytes, stamp_ns: int) -> None:
        check_topic(topic)
        check_msgtype(msgtype)
        if not 0 <= check_stamp(stamp_ns) <= _MAX_STAMP_NS:
            raise TransportError(f"stamp {stamp_ns!r}: a DDS source timestamp needs 0 <= stamp_ns < 2**32 s")
        data = wire_bytes(cdr_bytes)
        writer = self._writer(topic, msgtype)
        ret = _clayer.ddspy_write_ts(writer._ref, data, stamp_ns)  # outside the lock: it may block
        if ret < 0:
            if self._closed:  # closed by another thread meanwhile
                raise TransportError("dds transport: used after close()")
            raise TransportError(
                f"dds publish on {topic!r}: Cyclone rejected the {len(data)}-byte sample "
                f"(return code {ret}); are they CDR bytes of {msgtype!r}?"
            )

    def subscribe(self, topic: str, msgtype: str, callback: Callback) -> Subscription:
        check_topic(topic)
        check_msgtype(msgtype)
        with self._lock:
            reader = DataReader(self._participant, self._topic(topic, msgtype), qos=dds_qos(qos_for(topic)))
            sub = _DdsSubscription(self, msgtype, reader, callback)
            self._subs.append(sub)
            self._waitset.attach(sub.condition)
            if self._thread is None:
                name = f"omniant-dds-{self.domain_id}"
                self._thread = threading.Thread(target=self._run, name=name, daemon=True)
                self._thread.start()
        return sub

    def _run(self) -> None:
        """Reader thread: wait for data (or the close trigger), take it, run the callbacks."""
        while not self._closed:
            try:
                self._waitset.wait(_WAKE_NS)
            except Exception:
                if self._closed:
                    return
                raise
            for sub in list(self._subs):
                self._drain(sub)

    def _drain(self, sub: _DdsSubscription) -> None:
        while True:
            with self._lock:
                if not sub.active or self._closed:
                    return
                samples = _clayer.ddspy_take(sub.reader._ref, _ANY_STATE, _TAKE_BATCH)
            if isinstance(samples, int):  # a DDS return code; the reader is gone
                return
            for data, info in samples:
                if not info.valid_data:  # instance state change only, e.g. the writer went away
                    continue
                try:
                    out = canonical_cdr(data, sub.msgtype)
                except TransportError:
                    self.dropped += 1
                    continue
                if not sub.active:
                    return
                try:
                    sub.callback(out, int(info.source_timestamp))
                except Exception:
                    self.callback_errors += 1
                    _log.exception("dds subscriber callback for %s raised", sub.msgtype)
            if len(samples) < _TAKE_BATCH:
                return

    def _remove(self, sub: _DdsSubscription) -> None:
        with self._lock:
            if not sub.active:
                return
            sub.active = False
            if sub in self._subs:
                self._subs.remove(sub)
            if not self._closed:
                self._waitset.detach(sub.condition)
                _delete(sub.condition)
                _delete(sub.reader)

    def close(self) -> None:
        """Stop the reader thread (waiting for a running callback unless called from one), delete every
        entity and release the domain. Idempotent."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            for sub in self._subs:
                sub.active = False
        self._wake.set(True)
        thread = self._thread
        if thread is not None and thread is not threading.current_thread():
            thread.join(_JOIN_S)
        with self._lock:
            self._waitset.__del__()  # detaches its conditions, then deletes itself
            for sub in self._subs:
                _delete(sub.condition)
                _delete(sub.reader)
            for entity in [*self._writers.values(), *self._topics.values(), self._wake, self._participant]:
                _delete(entity)
            self._subs.clear()
            self._writers.clear()
            self._topics.clear()
        _release_domain(self.domain_id)
        _open.discard(self)

    def __enter__(self) -> DdsTransport:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()


_open: weakref.WeakSet[DdsTransport] = weakref.WeakSet()


@atexit.register
def _close_open_transports() -> None:
    """Close what the program left open: the reader threads are daemons, Cyclone's entities are not."""
    for transport in list(_open):
        try:
            transport.close()
        except Exception as exc:  # pragma: no cover - best effort at interpreter exit
            print(f"omniant dds: closing at exit: {exc}", file=sys.stderr)
