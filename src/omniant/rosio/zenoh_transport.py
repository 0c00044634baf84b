"""Zenoh transport speaking rmw_zenoh's wire conventions (ROS 2 ``rmw_zenoh_cpp``).

From ros2/rmw_zenoh ``rmw_zenoh_cpp/src/detail/`` (summarised in the project's ROS2_WIRE.md):

- data key expression ``<domain_id>/<topic without leading/trailing '/'>/<DDS type name>/<RIHS01 hash>``,
  e.g. ``0/scan/sensor_msgs::msg::dds_::LaserScan_/RIHS01_64c1…`` (``liveliness_utils.cpp``, TopicInfo);
  the DDS type name of ``pkg/msg/Name`` is ``pkg::msg::dds_::Name_``; the hash is REP 2016's RIHS01
  (rosbags' ``hash_rihs01``, Jazzy);
- payload: the CDR bytes, as on DDS;
- every sample carries an attachment, or rmw_zenoh drops it (``rmw_subscription_data.cpp``): int64
  sequence number, int64 source timestamp (ns), 16-byte source GID, in zenoh-ext serialisation: two
  little-endian int64, then the array as its LEB128 length (one byte ``0x10``) and the 16 bytes, 33 bytes
  in all (:func:`attachment`);
- rmw_zenoh nodes are peers connecting to a router at ``tcp/localhost:7447`` with multicast scouting off.

Sessions here have multicast scouting off and listen and connect only on loopback endpoints unless
``allow_remote=True``.

ROS graph discovery (``ros2 node list``, ``ros2 topic list``) by liveliness tokens, as rmw_zenoh does it:

- layout ``@ros2_lv/<domain>/<zid>/<nid>/<id>/<kind>/<enclave>/<namespace>/<node>`` for a node (kind
  ``NN``), plus ``/<topic>/<DDS type>/<type hash>/<qos>`` for an endpoint (``MP`` publisher, ``MS``
  subscription, ``SS``/``SC`` service server/client); ``/`` inside every field written as ``%``, so the
  unset namespace ``/`` is ``%`` and ``/radar/points`` is ``%radar%points`` (``liveliness_utils.cpp``:
  ``KeyexprIndex``, ``Entity::Entity``, ``mangle_name``; examples in ``docs/design.md``, Graph Cache);
- an unset enclave is written ``%`` (``docs/design.md``: "just ``%`` if not set"; rcl's default enclave
  is ``/``, which mangles to ``%``); ``enclave=""`` here means unset;
- ``nid`` is the node's id and ``id`` the entity's, both from one per-session counter starting at 0
  (``rmw_context_impl_s.cpp``: ``next_entity_id_(0)``, ``get_next_entity_id``); a node token has
  ``id == nid`` (``liveliness_utils.hpp``, ``rmw_node_data.cpp``); so our node is ``0/0`` and its
  endpoints ``0/1``, ``0/2``, … in declaration order;
- QoS text ``<reliability>:<durability>:<history>,<depth>:<deadline s>,<ns>:<lifespan s>,<ns>:
  <liveliness>,<lease s>,<ns>`` with rmw's enum numbers (``rmw/types.h``: reliable 1, best effort 2;
  transient local 1, volatile 2; keep-last 1, keep-all 2), each field left empty when it equals
  rmw_zenoh's default: reliable, volatile, keep-last, depth 42, infinite deadline, lifespan and lease,
  automatic liveliness (``liveliness_utils.cpp`` ``qos_to_keyexpr`` / ``keyexpr_to_qos``; defaults from
  ``qos.cpp``); so ROS' default profile (depth 10) is ``::,10:,:,:,,`` and sensor data ``2::,5:,:,:,,``;
  the separators ``:`` and ``,`` are that file's ``QOS_DELIMITER`` and ``QOS_COMPONENT_DELIMITER``;
- a node's tokens are undeclared when it goes away (``rmw_node_data.cpp`` ``NodeData::shutdown``); a
  reader queries ``@ros2_lv/<domain>/**`` with a liveliness get, then follows a liveliness subscriber
  (``rmw_context_impl_s.cpp``); node names starting with ``_`` are hidden from listings (ros2cli
  ``ros2node`` ``HIDDEN_NODE_PREFIX``).

The tests rebuild ``docs/design.md``'s listener and talker tokens byte for byte (zid, ids and QoS as
given there; the type hash from our Jazzy type store matches theirs).

Assumptions (not confirmed on a ROS 2 machine): ``<zid>`` is ``str(session.zid())``; rmw_zenoh writes
``zenoh::Id::to_string()``, which we take to be the same zenoh text (lowercase hex, no leading zeros).
rmw_zenoh's publisher GID is XXH3-128 of the token; ours (``gid_for``) is BLAKE2b-128 of zid and key
(readers only store it). A real ROS node's endpoint ids jump (rclcpp's parameter services take some);
ours are consecutive. A ``transient_local`` QoS is advertised in the token, but no publication cache
is kept for late readers.

Over 400 lines because of the notes above: rmw_zenoh's keys, attachments and liveliness tokens, with
their sources, take about 50 lines. The code is one transport class and the key and attachment helpers
only it uses; the token grammar itself is in ``omniant.rosio.ros_graph``.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
import struct
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Final

import zenoh

from omniant.rosio.ros_graph import (
    ADMIN_SPACE,
    ENTITY_KINDS,
    GraphEntity,
    RosGraph,
    check_namespace,
    check_node_name,
    dds_type_name,
    format_graph,
    liveliness_token,
    parse_liveliness_token,
    parse_qos,
    qos_text,
    type_hash,
)
from omniant.rosio.transport import (
    Callback,
    Subscription,
    TransportError,
    check_stamp,
    check_topic,
    qos_for,
)

__all__ = [
    "ATTACHMENT_SIZE",
    "DEFAULT_CONNECT",
    "ENTITY_KINDS",
    "GraphEntity",
    "RosGraph",
    "ZenohTransport",
    "attachment",
    "check_namespace",
    "check_node_name",
    "dds_type_name",
    "format_graph",
    "graph",
    "key_expr",
    "liveliness_token",
    "parse_attachment",
    "parse_liveliness_token",
    "parse_qos",
    "qos_text",
    "type_hash",
]

DEFAULT_CONNECT: Final = ("tcp/127.0.0.1:7447",)
"""rmw_zenohd's default endpoint (``tcp/localhost:7447``), written as the IPv4 loopback address."""
DEFAULT_PEER_LISTEN: Final = ("tcp/127.0.0.1:0",)
"""A peer's own listening endpoint: loopback, any free port (zenoh's default is every interface)."""
ATTACHMENT_SIZE: Final = 33
_ATTACHMENT: Final = struct.Struct("<qqB16s")
_GID_LEN: Final = 16
_MODES: Final = ("peer", "router", "client")
_LOOPBACK_RE: Final = re.compile(r"^tcp/(127\.\d{1,3}\.\d{1,3}\.\d{1,3}|localhost|\[::1\]):\d{1,5}$")


def key_expr(topic: str, msgtype: str, domain_id: int = 0) -> str:
    """rmw_zenoh's data key expression ``<domain_id>/<topic>/<DDS type>/<type hash>``."""
    name = check_topic(topic).strip("/")
    return f"{domain_id}/{name}/{dds_type_name(msgtype)}/{type_hash(msgtype)}"


def attachment(sequence_number: int, stamp_ns: int, gid: bytes) -> bytes:
    """rmw_zenoh's 33-byte sample attachment in zenoh-ext serialisation.

    Bytes 0–7 int64 LE sequence number, 8–15 int64 LE source timestamp (ns), 16 the GID's length
    (LEB128 ``0x10``), 17–32 the 16-byte source GID.
    """
    if len(gid) != _GID_LEN:
        raise TransportError(f"source GID: need {_GID_LEN} bytes, got {len(gid)}")
    return _ATTACHMENT.pack(sequence_number, check_stamp(stamp_ns), _GID_LEN, bytes(gid))


def parse_attachment(data: bytes) -> tuple[int, int, bytes]:
    """``(sequence_number, stamp_ns, gid)`` of an rmw_zenoh attachment; TransportError if malformed."""
    if len(data) != ATTACHMENT_SIZE or data[16] != _GID_LEN:
        raise TransportError(f"attachment: not rmw_zenoh's 33-byte layout: {bytes(data[:40]).hex()}")
    seq, stamp, _, gid = _ATTACHMENT.unpack(data)
    return int(seq), int(stamp), bytes(gid)


# --- ROS graph: liveliness tokens (rmw_zenoh liveliness_utils.cpp) ---------------------------------

def _check_endpoints(kind: str, endpoints: Sequence[str], allow_remote: bool) -> list[str]:
    if isinstance(endpoints, str):
        raise TransportError(f"zenoh {kind}: give a sequence of endpoints, not the string {endpoints!r}")
    out = [str(e) for e in endpoints]
    for e in out:
        if not allow_remote and not _LOOPBACK_RE.match(e):
            raise TransportError(
                f"zenoh {kind} endpoint {e!r}: only tcp/127.x.x.x, tcp/localhost or tcp/[::1] with a port "
                "are allowed (pass allow_remote=True for other endpoints)"
            )
    return out


def session_config(mode: str, connect: Sequence[str], listen: Sequence[str]) -> zenoh.Config:
    """A zenoh Config: ``mode``, these endpoints, multicast scouting off."""
    config = zenoh.Config()
    config.insert_json5("mode", json.dumps(mode))
    config.insert_json5("connect/endpoints", json.dumps(list(connect)))
    config.insert_json5("listen/endpoints", json.dumps(list(listen)))
    config.insert_json5("scouting/multicast/enabled", "false")
    return config


class _ZenohSubscription:
    def __init__(self, subscriber: Any, token: Any, on_close: Callable[[], None]) -> None:
        self._subscriber = subscriber
        self._token = token
        self._on_close = on_close
        self._open = True

    def close(self) -> None:
        if self._open:
            self._open = False
            self._token.undeclare()
            self._subscriber.undeclare()
            self._on_close()


@dataclass(eq=False, slots=True)
class _Publisher:
    """A declared publisher, its source GID, liveliness token and sequence number. ``lock``
    serialises the calls on it: a put from one thread and the undeclare of ``close`` from another
    raised ``RuntimeError: Already borrowed`` in zenoh's Python binding (seen ending a planner process
    that had reached its goal)."""

    publisher: Any
    gid: bytes
    token: Any
    seq: int = 0
    undeclared: bool = False
    lock: threading.Lock = field(default_factory=threading.Lock)


class ZenohTransport:
    """Publish and subscribe over a zenoh session with rmw_zenoh's keys, attachments and graph tokens.

    ``mode`` is ``"peer"`` (rmw_zenoh's nodes), ``"router"`` (stands in for rmw_zenohd; give
    ``listen``) or ``"client"``. ``connect`` defaults to rmw_zenohd's ``tcp/127.0.0.1:7447`` in peer and
    client mode and to none in router mode; ``listen`` defaults to ``tcp/127.0.0.1:0`` for a peer.
    Endpoints must be loopback unless ``allow_remote``. Each topic's publisher has its own sequence
    number (from 1) and a 16-byte GID (``gid_for``). Subscribers drop samples without a valid
    attachment (as rmw_zenoh does) and count them in ``dropped``. Callbacks run on zenoh's threads.

    The transport is one ROS node, ``namespace``/``node_name`` (enclave ``enclave``, ``""`` = unset):
    it declares the node's ``NN`` liveliness token on open, an ``MP`` token per publisher (on
    :meth:`advertise` or the first :meth:`publish` of a topic and type) and an ``MS`` token per
    :meth:`subscribe`, each with the topic's QoS from :func:`~omniant.rosio.transport.qos_for`, and
    undeclares them when the subscription or the transport closes. ``tokens`` lists the live ones.
    """

    def __init__(
        self,
        mode: str = "peer",
        connect: Sequence[str] | None = None,
        listen: Sequence[str] | None = None,
        domain_id: int = 0,
        allow_remote: bool = False,
        *,
        node_name: str = "omniant",
        namespace: str = "/",
        enclave: str = "",
    ) -> None:
        if mode not in _MODES:
            raise TransportError(f"zenoh mode {mode!r}: need one of {list(_MODES)}")
        if isinstance(domain_id, bool) or not isinstance(domain_id, int) or not 0 <= domain_id <= 232:
            raise TransportError(
                f"zenoh domain_id {domain_id!r}: need an integer in [0, 232] (ROS_DOMAIN_ID)"
            )
        self.node_name = check_node_name(node_name)
        self.namespace = check_namespace(namespace)
        self.enclave = enclave if enclave == "" else check_namespace(enclave, "enclave")
        if connect is None:
            connect = () if mode == "router" else DEFAULT_CONNECT
        if listen is None:
            listen = DEFAULT_PEER_LISTEN if mode == "peer" else ()
        self.mode = mode
        self.domain_id = domain_id
        self.connect = tuple(_check_endpoints("connect", connect, allow_remote))
        self.listen = tuple(_check_endpoints("listen", listen, allow_remote))
        try:
            self._session = zenoh.open(session_config(mode, self.connect, self.listen))
        except zenoh.ZError as exc:
            raise TransportError(
                f"zenoh session ({mode}, connect {list(self.connect)}, listen {list(self.listen)}): {exc}"
            ) from None
        self.zid = str(self._session.zid())
        self._lock = threading.Lock()
        self._publishers: dict[str, _Publisher] = {}
        self._by_name: dict[tuple[str, str], _Publisher] = {}
        self._subscriptions: list[_ZenohSubscription] = []
        self._tokens: dict[int, str] = {}
        self._ids = itertools.count(0)  # rmw_zenoh: one counter per session, the node first
        self.node_id = next(self._ids)
        self.dropped = 0
        self._closed = False
        try:
            self._node_token = self._declare_token(self.node_id, self._token_key("NN", self.node_id))
        except TransportError:
            self._session.close()  # type: ignore[no-untyped-call]
            raise

    @property
    def tokens(self) -> tuple[str, ...]:
        """The liveliness keys this transport has declared and not yet undeclared, by entity id."""
        with self._lock:
            return tuple(self._tokens[i] for i in sorted(self._tokens))

    def _token_key(self, kind: str, eid: int, topic: str | None = None, msgtype: str | None = None) -> str:
        return liveliness_token(
            kind,
            domain_id=self.domain_id,
            zid=self.zid,
            nid=self.node_id,
            eid=eid,
            node=self.node_name,
            namespace=self.namespace,
            enclave=self.enclave,
            topic=topic,
            msgtype=msgtype,
            qos=None if topic is None else qos_for(topic),
        )

    def _declare_token(self, eid: int, key: str) -> Any:
        try:
            token = self._session.liveliness().declare_token(key)
        except zenoh.ZError as exc:
            raise TransportError(f"liveliness token {key!r}: {exc}") from None
        self._tokens[eid] = key
        return token

    def gid_for(self, key: str) -> bytes:
        """16-byte source GID of this session's publisher on ``key``: BLAKE2b-128 of zid and key.

        Assumption: rmw_zenoh hashes its entity's identity too; only uniqueness matters to a reader.
        """
        return hashlib.blake2b(f"{self._session.zid()}/{key}".encode(), digest_size=_GID_LEN).digest()

    def _publisher(self, topic: str, msgtype: str) -> _Publisher:
        if self._closed:
            raise TransportError("zenoh transport: used after close()")
        known = self._by_name.get((topic, msgtype))
        if known is not None:
            return known
        key = key_expr(topic, msgtype, self.domain_id)
        with self._lock:
            entry = self._publishers.get(key)
            if entry is None:
                eid = next(self._ids)
                token_key = self._token_key("MP", eid, topic, msgtype)
                publisher = self._session.declare_publisher(key)
                entry = _Publisher(publisher, self.gid_for(key), self._declare_token(eid, token_key))
                self._publishers[key] = entry
            self._by_name[(topic, msgtype)] = entry
            return entry

    def advertise(self, topic: str, msgtype: str) -> None:
        """Declare the publisher of ``msgtype`` on ``topic`` and its ``MP`` token now, sending nothing
        (idempotent; :meth:`publish` does it on first use)."""
        self._publisher(topic, msgtype)

    def matched_subscribers(self, topic: str, msgtype: str, query_s: float = 1.0) -> tuple[str, ...]:
        """The subscribers this session's publisher of ``msgtype`` on ``topic`` reaches now: empty
        unless zenoh's matching status says one matches; then the nodes whose ``MS`` liveliness token
        on that topic and type a liveliness query (at most ``query_s``) returns, by name, or
        ``"a zenoh subscriber with no ROS graph token"`` if none has one."""
        entry = self._publisher(topic, msgtype)
        with entry.lock:
            matching = entry.publisher.matching_status.matching
        if not matching:
            return ()
        g = graph(self, timeout_s=query_s)
        names = sorted(
            {e.node_fqn for e in g.entities if e.kind == "MS" and e.topic == topic and e.msgtype == msgtype}
        )
        return tuple(names) if names else ("a zenoh subscriber with no ROS graph token",)

    def publish(self, topic: str, msgtype: str, cdr_bytes: bytes, stamp_ns: int) -> None:
        if self._closed:
            raise TransportError("zenoh transport: used after close()")
        check_stamp(stamp_ns)
        entry = self._publisher(topic, msgtype)
        with entry.lock:  # one call at a time on a publisher (zenoh's Python objects are not shareable)
            if entry.undeclared:  # close() ran meanwhile: the sample has nowhere to go
                raise TransportError("zenoh transport: used after close()")
            entry.seq += 1
            entry.publisher.put(bytes(cdr_bytes), attachment=attachment(entry.seq, stamp_ns, entry.gid))

    def subscribe(self, topic: str, msgtype: str, callback: Callback) -> Subscription:
        if self._closed:
            raise TransportError("zenoh transport: used after close()")
        key = key_expr(topic, msgtype, self.domain_id)

        def on_sample(sample: zenoh.Sample) -> None:
            att = sample.attachment
            try:
                if att is None:
                    raise TransportError("no attachment")
                _, stamp, _ = parse_attachment(att.to_bytes())
            except TransportError:
                self.dropped += 1
                return
            callback(sample.payload.to_bytes(), stamp)

        with self._lock:
            eid = next(self._ids)
            token_key = self._token_key("MS", eid, topic, msgtype)
            subscriber = self._session.declare_subscriber(key, on_sample)
            token = self._declare_token(eid, token_key)

        def forget() -> None:
            with self._lock:
                self._tokens.pop(eid, None)

        sub = _ZenohSubscription(subscriber, token, forget)
        self._subscriptions.append(sub)
        return sub

    def close(self) -> None:
        """Undeclare everything (the graph sees the node leave) and close the session (an open
        callback subscriber can hang exit)."""
        if self._closed:
            return
        self._closed = True
        for sub in self._subscriptions:
            sub.close()
        for entry in self._publishers.values():
            with entry.lock:  # waits for a put in flight on another thread (a subscriber's callback)
                entry.undeclared = True
                entry.token.undeclare()
                entry.publisher.undeclare()
        self._node_token.undeclare()
        self._tokens.clear()
        self._session.close()  # type: ignore[no-untyped-call]

    def __enter__(self) -> ZenohTransport:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()


def graph(
    source: ZenohTransport | zenoh.Session, timeout_s: float = 1.0, domain_id: int | None = None
) -> RosGraph:
    """Query liveliness tokens (``@ros2_lv/<domain>/**``) and parse them into a :class:`RosGraph`.

    ``source`` is a :class:`ZenohTransport` (default domain: its own; its own tokens are included) or a
    zenoh Session (default: every domain). Waits at most ``timeout_s`` for replies. Malformed tokens
    and error replies are counted in ``rejected``, never raised.
    """
    if isinstance(source, ZenohTransport):
        session = source._session
        domain_id = source.domain_id if domain_id is None else domain_id
    else:
        session = source
    if (
        isinstance(timeout_s, bool)
        or not isinstance(timeout_s, int | float)
        or not (math.isfinite(timeout_s) and timeout_s > 0)
    ):
        raise TransportError(f"graph timeout {timeout_s!r}: need a positive number of seconds")
    selector = f"{ADMIN_SPACE}/**" if domain_id is None else f"{ADMIN_SPACE}/{domain_id}/**"
    entities: dict[str, GraphEntity] = {}
    rejected: list[str] = []
    try:
        replies = list(session.liveliness().get(selector, timeout=float(timeout_s)))
    except zenoh.ZError as exc:
        raise TransportError(f"liveliness query {selector!r}: {exc}") from None
    for reply in replies:
        sample = reply.ok
        if sample is None:
            rejected.append(f"error reply to {selector!r}: {reply.err}")
            continue
        key = str(sample.key_expr)
        try:
            entities[key] = parse_liveliness_token(key)
        except TransportError as exc:
            rejected.append(str(exc))
    ordered = sorted(entities.values(), key=lambda e: (e.node_fqn, e.kind, e.topic or "", e.zid, e.eid))
    return RosGraph(tuple(ordered), tuple(rejected))
