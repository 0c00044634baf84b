"""The ROS 2 graph as rmw_zenoh describes it: liveliness token keys, their QoS text, and views.

Pure string work, no zenoh session (``omniant.rosio.zenoh_transport`` declares the tokens and
queries them; see its module docstring for the upstream sources of every rule). Token layout, from
ros2/rmw_zenoh ``rmw_zenoh_cpp/src/detail/liveliness_utils.cpp``::

    @ros2_lv/<domain>/<zid>/<nid>/<id>/<NN|MP|MS|SS|SC>/<enclave>/<namespace>/<node>[/<topic>/<type>/<hash>/<qos>]

with ``/`` inside a name written ``%`` and QoS fields equal to rmw_zenoh's defaults left empty.
"""

from __future__ import annotations

import functools
import re
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Final

from omniant.rosio.messages import TYPESTORE
from omniant.rosio.transport import QosProfile, TransportError, check_msgtype, check_topic

__all__ = [
    "ADMIN_SPACE",
    "ENTITY_KINDS",
    "GraphEntity",
    "RosGraph",
    "check_namespace",
    "check_node_name",
    "dds_type_name",
    "format_graph",
    "liveliness_token",
    "parse_liveliness_token",
    "parse_qos",
    "qos_text",
    "type_hash",
]


def dds_type_name(msgtype: str) -> str:
    """``pkg::msg::dds_::Name_`` of ``pkg/msg/Name`` (rmw's DDS type name, used in rmw_zenoh keys)."""
    pkg, kind, name = check_msgtype(msgtype).split("/")
    return f"{pkg}::{kind}::dds_::{name}_"


@functools.lru_cache(maxsize=256)
def type_hash(msgtype: str) -> str:
    """REP 2016 type hash ``RIHS01_<64 hex>`` of ``msgtype`` (Jazzy definitions; cached: the type
    store is a constant and hashing costs ~40 us, more than a sample's whole trip)."""
    try:
        return str(TYPESTORE.hash_rihs01(check_msgtype(msgtype)))
    except KeyError:
        raise TransportError(f"message type {msgtype!r}: not in the Jazzy type store") from None


ADMIN_SPACE: Final = "@ros2_lv"
ENTITY_KINDS: Final = ("NN", "MP", "MS", "SS", "SC")
"""Node, message publisher, message subscription, service server, service client."""
_NAME_RE: Final = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
# rmw/types.h enum numbers; the sets keyexpr_to_qos accepts when parsing
_RELIABILITY: Final = {"system_default": 0, "reliable": 1, "best_effort": 2, "unknown": 3}
_DURABILITY: Final = {"system_default": 0, "transient_local": 1, "volatile": 2, "unknown": 3}
_HISTORY: Final = {"system_default": 0, "keep_last": 1, "keep_all": 2, "unknown": 3}
_LIVELINESS_CODES: Final = frozenset({"0", "1", "3", "4", "5"})
_DEFAULT_DEPTH: Final = 42
"""rmw_zenoh's default history depth (``qos.cpp`` ``RMW_ZENOH_DEFAULT_HISTORY_DEPTH``)."""
_SECTIONS: Final = (("MP", "Publishers"), ("MS", "Subscribers"), ("SS", "Services"), ("SC", "Clients"))
_QOS_TAIL: Final = ":,:,:,,"
"""Deadline, lifespan and liveliness all at rmw_zenoh's defaults (infinite, automatic)."""


def check_node_name(name: str) -> str:
    """``name`` if it is a ROS 2 node name (``[A-Za-z_][A-Za-z0-9_]*``), else TransportError."""
    if not isinstance(name, str) or not _NAME_RE.match(name):
        raise TransportError(f"node name {name!r}: need letters, digits and '_', not starting with a digit")
    return name


def check_namespace(namespace: str, what: str = "namespace") -> str:
    """``namespace`` if it is an absolute ROS 2 namespace (``/`` or ``/a/b``), else TransportError."""
    ok = isinstance(namespace, str) and namespace.startswith("/")
    if ok and namespace != "/":
        ok = all(_NAME_RE.match(part) for part in namespace[1:].split("/"))
    if not ok:
        raise TransportError(f"{what} {namespace!r}: need an absolute ROS 2 name such as '/' or '/robot1'")
    return namespace


def _mangle(name: str) -> str:
    return name.replace("/", "%")


def _demangle(chunk: str) -> str:
    return chunk.replace("%", "/")


def qos_text(qos: QosProfile) -> str:
    """rmw_zenoh's QoS field of a token: fields at rmw_zenoh's defaults (reliable, volatile, keep-last,
    depth 42) left empty, e.g. ``::,10:,:,:,,`` (ROS default) and ``2::,5:,:,:,,`` (sensor data).

    History is always keep-last; depth 0 (rmw's "system default") is written as rmw_zenoh's 42, as its
    ``QoS::best_available_qos`` replaces it before the token is made.
    """
    if qos.reliability not in ("reliable", "best_effort"):
        raise TransportError(f"QoS reliability {qos.reliability!r}: need 'reliable' or 'best_effort'")
    if qos.durability not in ("volatile", "transient_local"):
        raise TransportError(f"QoS durability {qos.durability!r}: need 'volatile' or 'transient_local'")
    if isinstance(qos.depth, bool) or not isinstance(qos.depth, int) or qos.depth < 0:
        raise TransportError(f"QoS depth {qos.depth!r}: need an integer >= 0")
    rel = "" if qos.reliability == "reliable" else str(_RELIABILITY[qos.reliability])
    dur = "" if qos.durability == "volatile" else str(_DURABILITY[qos.durability])
    depth = "" if qos.depth in (0, _DEFAULT_DEPTH) else str(qos.depth)
    return f"{rel}:{dur}:,{depth}{_QOS_TAIL}"


def _code(text: str, table: dict[str, int], default: str, what: str) -> str:
    if text == "":
        return default
    for name, number in table.items():
        if text == str(number):
            return name
    raise TransportError(f"QoS {what} {text!r}: need one of {sorted(map(str, table.values()))} or empty")


def _number(text: str, what: str) -> int | None:
    if text == "":
        return None
    if not text.isascii() or not text.isdigit():
        raise TransportError(f"QoS {what} {text!r}: need a non-negative integer or empty")
    return int(text)


def parse_qos(text: str) -> QosProfile:
    """The :class:`QosProfile` of a token's QoS field (``keyexpr_to_qos``); TransportError if malformed.

    Accepts what rmw_zenoh accepts: at least 6 ``:`` groups, the history, deadline and lifespan groups
    with at least 2 ``,`` fields and liveliness with 3, enum numbers from its tables, empty = default.
    Deadline, lifespan and liveliness are checked but not kept. A keep-all history reads as depth 0
    (``QosProfile`` has no history field).
    """
    parts = str(text).split(":")
    if len(parts) < 6:
        raise TransportError(f"QoS {text!r}: need 6 ':' groups, '<rel>:<dur>:<hist>,<depth>:<s>,<ns>:…'")
    hist, deadline, lifespan, live = (p.split(",") for p in parts[2:6])
    if min(len(hist), len(deadline), len(lifespan)) < 2 or len(live) < 3:
        raise TransportError(f"QoS {text!r}: history, deadline, lifespan need 2 ',' fields, liveliness 3")
    reliability = _code(parts[0], _RELIABILITY, "reliable", "reliability")
    durability = _code(parts[1], _DURABILITY, "volatile", "durability")
    history = _code(hist[0], _HISTORY, "keep_last", "history")
    depth = _number(hist[1], "depth")
    for value in (*deadline[:2], *lifespan[:2], *live[1:3]):
        _number(value, "duration (deadline, lifespan or lease)")
    if live[0] not in _LIVELINESS_CODES | {""}:
        raise TransportError(f"QoS liveliness {live[0]!r}: need one of {sorted(_LIVELINESS_CODES)} or empty")
    depth = _DEFAULT_DEPTH if depth is None else depth
    return QosProfile(reliability, durability, 0 if history == "keep_all" else depth)


def liveliness_token(
    kind: str,
    *,
    domain_id: int,
    zid: str,
    nid: int,
    eid: int,
    node: str,
    namespace: str = "/",
    enclave: str = "",
    topic: str | None = None,
    msgtype: str | None = None,
    qos: QosProfile | None = None,
) -> str:
    """The liveliness key of one entity (layout in the module docstring; ``topic``, ``msgtype`` and
    ``qos`` for every kind but ``NN``). ``enclave=""`` (unset) is written as ``%``."""
    if kind not in ENTITY_KINDS:
        raise TransportError(f"entity kind {kind!r}: need one of {list(ENTITY_KINDS)}")
    check_node_name(node)
    check_namespace(namespace)
    if enclave != "":
        check_namespace(enclave, "enclave")
    head = f"{ADMIN_SPACE}/{domain_id}/{zid}/{nid}/{eid}/{kind}/{_mangle(enclave or '/')}"
    key = f"{head}/{_mangle(namespace)}/{node}"
    if kind == "NN":
        if topic is not None or msgtype is not None or qos is not None:
            raise TransportError("node token: takes no topic, message type or QoS")
        return key
    if topic is None or msgtype is None or qos is None:
        raise TransportError(f"{kind} token: needs topic, message type and QoS")
    check_topic(topic)
    return f"{key}/{_mangle(topic)}/{dds_type_name(msgtype)}/{type_hash(msgtype)}/{qos_text(qos)}"


@dataclass(frozen=True, slots=True)
class GraphEntity:
    """One ROS graph entity read from a liveliness token (``Entity::make(keyexpr)``).

    ``kind`` one of :data:`ENTITY_KINDS`; ``zid``, ``nid``, ``eid`` as written; ``enclave``,
    ``namespace``, ``topic`` demangled (``%`` → ``/``); endpoint fields are None for a node.
    """

    kind: str
    domain_id: int
    zid: str
    nid: str
    eid: str
    enclave: str
    namespace: str
    node: str
    topic: str | None = None
    dds_type: str | None = None
    type_hash: str | None = None
    qos: QosProfile | None = None

    @property
    def node_fqn(self) -> str:
        """Fully qualified node name, as ``ros2 node list`` prints it (``/node``, ``/ns/node``)."""
        return f"{self.namespace.rstrip('/')}/{self.node}"

    @property
    def msgtype(self) -> str | None:
        """``pkg/msg/Name`` of ``pkg::msg::dds_::Name_`` (as graph_cache.cpp reports it), else as written."""
        if self.dds_type is None:
            return None
        m = re.fullmatch(r"([^:]+)::([^:]+)::dds_::(.+)_", self.dds_type)
        return f"{m[1]}/{m[2]}/{m[3]}" if m else self.dds_type


def parse_liveliness_token(key: str) -> GraphEntity:
    """The :class:`GraphEntity` of liveliness key ``key``; TransportError naming the key if malformed.

    Rejects what rmw_zenoh's parser rejects (``Entity::make(keyexpr)``: fewer than 9 fields, or 13 for
    an endpoint, an empty field, another admin space or kind, a bad QoS), and also a domain that is not
    an integer and a namespace or topic that is not absolute. Extra fields are ignored, as upstream.
    """
    parts = str(key).split("/")
    try:
        if parts[0] != ADMIN_SPACE:
            raise TransportError(f"not under {ADMIN_SPACE!r}")
        if len(parts) < 9 or "" in parts:
            raise TransportError(f"need at least 9 non-empty '/' fields, got {len(parts)}")
        kind = parts[5]
        if kind not in ENTITY_KINDS:
            raise TransportError(f"entity kind {kind!r}: need one of {list(ENTITY_KINDS)}")
        if kind != "NN" and len(parts) < 13:
            raise TransportError(f"a {kind} token needs 13 '/' fields, got {len(parts)}")
        if not parts[1].isascii() or not parts[1].isdigit():
            raise TransportError(f"domain {parts[1]!r}: need an integer")
        enclave, namespace = _demangle(parts[6]), _demangle(parts[7])
        if not namespace.startswith("/"):
            raise TransportError(f"namespace {parts[7]!r}: need a mangled absolute name ('%', '%ns')")
        head = (kind, int(parts[1]), parts[2], parts[3], parts[4], enclave, namespace, _demangle(parts[8]))
        if kind == "NN":
            return GraphEntity(*head)
        topic = _demangle(parts[9])
        if not topic.startswith("/"):
            raise TransportError(f"topic {parts[9]!r}: need a mangled absolute name ('%scan')")
        return GraphEntity(*head, topic, _demangle(parts[10]), _demangle(parts[11]), parse_qos(parts[12]))
    except TransportError as exc:
        raise TransportError(f"liveliness token {key!r}: {exc}") from None


@dataclass(frozen=True, slots=True)
class RosGraph:
    """What a liveliness query saw: the entities (sorted, duplicates dropped) and the tokens rejected
    as malformed, one message each (skipped, not fatal)."""

    entities: tuple[GraphEntity, ...]
    rejected: tuple[str, ...] = ()

    def nodes(self, include_hidden: bool = False) -> list[str]:
        """Sorted fully qualified node names (``ros2 node list``; names starting with ``_`` are hidden
        unless ``include_hidden``, as ros2node's ``HIDDEN_NODE_PREFIX``)."""
        return sorted(
            {e.node_fqn for e in self.entities if e.kind == "NN" and (include_hidden or e.node[:1] != "_")}
        )

    def topics(self, include_hidden: bool = False) -> list[tuple[str, list[str]]]:
        """Sorted ``(topic, [msgtype, ...])`` of every publisher and subscription (``ros2 topic list -t``;
        a topic with a name part starting with ``_`` is hidden unless ``include_hidden``)."""
        out: dict[str, set[str]] = {}
        for e in self.entities:
            hidden = e.topic is not None and any(p.startswith("_") for p in e.topic.split("/"))
            if e.kind in ("MP", "MS") and e.topic is not None and (include_hidden or not hidden):
                out.setdefault(e.topic, set()).add(e.msgtype or "?")
        return [(t, sorted(types)) for t, types in sorted(out.items())]


def format_graph(
    entities: Iterable[GraphEntity] | RosGraph, what: str = "all", include_hidden: bool = False
) -> str:
    """Text of a graph: ``what="nodes"`` like ``ros2 node list``, ``"topics"`` like ``ros2 topic list -t``,
    ``"all"`` each node with its publishers, subscriptions and their QoS (like ``ros2 node info``).
    Hidden nodes and topics (a name part starting with ``_``) are left out unless ``include_hidden``."""
    view = entities if isinstance(entities, RosGraph) else RosGraph(tuple(entities))
    if what == "nodes":
        return "\n".join(view.nodes(include_hidden))
    if what == "topics":
        return "\n".join(f"{t} [{', '.join(types)}]" for t, types in view.topics(include_hidden))
    if what != "all":
        raise TransportError(f"graph view {what!r}: need 'nodes', 'topics' or 'all'")
    lines: list[str] = []
    for fqn in sorted({e.node_fqn for e in view.entities if include_hidden or e.node[:1] != "_"}):
        lines.append(fqn)
        mine = [e for e in view.entities if e.node_fqn == fqn and e.kind != "NN"]
        for kind, title in _SECTIONS:
            rows = sorted(((e.topic or "", e.msgtype or "", e.qos) for e in mine if e.kind == kind), key=str)
            if rows:
                lines.append(f"  {title}:")
            for topic, msgtype, qos in rows:
                q = "" if qos is None else f" ({qos.reliability}, {qos.durability}, depth {qos.depth})"
                lines.append(f"    {topic}: {msgtype}{q}")
    return "\n".join(lines)
