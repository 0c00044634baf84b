"""ROS 2 graph discovery over Zenoh: rmw_zenoh's liveliness tokens, written, parsed and seen live."""

from __future__ import annotations

import queue
import socket
import subprocess
import sys
import textwrap
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from omniant.rosio.messages import LASER_SCAN, ODOMETRY, POINT_CLOUD2, TWIST
from omniant.rosio.transport import SENSOR_DATA, SYSTEM_DEFAULT, QosProfile, TransportError
from omniant.rosio.transport_factory import open_transport

pytest.importorskip("zenoh", reason="eclipse-zenoh is not installed (pip install 'omniant[zenoh]')")

import zenoh

from omniant.rosio import zenoh_transport as zt

ZID = "aac3178e146ba6f1fc6e6a4085e77f21"
STRING_HASH = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
CLOUD_HASH = "RIHS01_9198cabf7da3796ae6fe19c4cb3bdd3525492988c70522628af5daa124bae2b5"


# --- token text -----------------------------------------------------------------------------------


def test_tokens_reproduce_rmw_zenoh_design_examples() -> None:
    """docs/design.md (rmw_zenoh, Graph Cache) examples of demo_nodes_cpp's listener and talker, verbatim."""
    node = zt.liveliness_token("NN", domain_id=2, zid=ZID, nid=0, eid=0, node="listener")
    assert node == "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%/listener"
    sub = zt.liveliness_token(
        "MS", domain_id=2, zid=ZID, nid=0, eid=10, node="listener", topic="/chatter",
        msgtype="std_msgs/msg/String", qos=QosProfile("reliable", "volatile", 10),
    )
    assert sub == (
        "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/10/MS/%/%/listener/%chatter/"
        f"std_msgs::msg::dds_::String_/{STRING_HASH}/::,10:,:,:,,"
    )
    pub = zt.liveliness_token(
        "MP", domain_id=2, zid="8b20917502ee955ac4476e0266340d5c", nid=0, eid=10, node="talker",
        topic="/chatter", msgtype="std_msgs/msg/String", qos=QosProfile("reliable", "volatile", 7),
    )
    assert pub == (
        "@ros2_lv/2/8b20917502ee955ac4476e0266340d5c/0/10/MP/%/%/talker/%chatter/"
        f"std_msgs::msg::dds_::String_/{STRING_HASH}/::,7:,:,:,,"
    )


def test_token_escapes_slashes_in_namespace_topic_and_enclave() -> None:
    token = zt.liveliness_token(
        "MP", domain_id=0, zid="1f", nid=0, eid=3, node="radar", namespace="/robot1/front",
        enclave="/omniant", topic="/radar/points", msgtype=POINT_CLOUD2, qos=SENSOR_DATA,
    )
    assert token == (
        "@ros2_lv"
        "/0"  # domain
        "/1f"  # zid
        "/0"  # node id
        "/3"  # entity id
        "/MP"  # message publisher
        "/%omniant"  # enclave /omniant
        "/%robot1%front"  # namespace /robot1/front
        "/radar"  # node name
        "/%radar%points"  # topic /radar/points
        "/sensor_msgs::msg::dds_::PointCloud2_"  # DDS type name
        f"/{CLOUD_HASH}"  # REP 2016 hash
        "/2::,5:,:,:,,"  # best effort (2), volatile, keep-last 5
    )
    zenoh.KeyExpr(token)  # a valid zenoh key expression


def test_qos_text_leaves_rmw_zenoh_defaults_empty() -> None:
    assert zt.qos_text(SENSOR_DATA) == "2::,5:,:,:,,"
    assert zt.qos_text(SYSTEM_DEFAULT) == "::,10:,:,:,,"
    assert zt.qos_text(QosProfile("reliable", "volatile", 42)) == "::,:,:,:,,"
    assert zt.qos_text(QosProfile("reliable", "volatile", 0)) == "::,:,:,:,,"  # depth 0 becomes 42
    assert zt.qos_text(QosProfile("best_effort", "transient_local", 1)) == "2:1:,1:,:,:,,"
    for bad in (QosProfile("best_available", "volatile", 5), QosProfile("reliable", "latched", 5)):
        with pytest.raises(TransportError, match=r"best_available|latched"):
            zt.qos_text(bad)
    with pytest.raises(TransportError, match="depth -1"):
        zt.qos_text(QosProfile("reliable", "volatile", -1))


def test_parse_qos_reads_upstream_forms() -> None:
    assert zt.parse_qos("2::,5:,:,:,,") == SENSOR_DATA
    assert zt.parse_qos("::,:,:,:,,") == QosProfile("reliable", "volatile", 42)
    # liveliness_utils.hpp's example, every field written out
    assert zt.parse_qos("1:2:1,10:0,0:60,3000:1,0,0") == QosProfile("reliable", "volatile", 10)
    assert zt.parse_qos("2:1:2,10:,:,:,,") == QosProfile("best_effort", "transient_local", 0)  # keep-all
    bad = {
        "2:1:2,10": "6 ':' groups",  # the pre-2024 format
        "::10:,:,:,,": "2 ',' fields",
        "::,10:,:,:,": "liveliness 3",
        "9::,10:,:,:,,": "reliability '9'",
        ":7:,10:,:,:,,": "durability '7'",
        "::5,10:,:,:,,": "history '5'",
        "::,-1:,:,:,,": "depth '-1'",
        "::,10:x,:,:,,": "duration",
        "::,10:,:,:2,,": "liveliness '2'",  # MANUAL_BY_NODE: not in rmw_zenoh's table
    }
    for text, fragment in bad.items():
        with pytest.raises(TransportError, match=fragment):
            zt.parse_qos(text)


def test_names_are_checked() -> None:
    for name in ("2fast", "my-node", "", "a/b", "n%"):
        with pytest.raises(TransportError, match=f"node name {name!r}"):
            zt.check_node_name(name)
    for ns in ("robot1", "/robot1/", "//", "/1x", "/a b"):
        with pytest.raises(TransportError, match=f"namespace {ns!r}"):
            zt.check_namespace(ns)
    with pytest.raises(TransportError, match="enclave 'x'"):
        zt.liveliness_token("NN", domain_id=0, zid="1", nid=0, eid=0, node="n", enclave="x")
    with pytest.raises(TransportError, match="entity kind 'XX'"):
        zt.liveliness_token("XX", domain_id=0, zid="1", nid=0, eid=0, node="n")
    with pytest.raises(TransportError, match="needs topic"):
        zt.liveliness_token("MP", domain_id=0, zid="1", nid=0, eid=1, node="n", topic="/scan")
    with pytest.raises(TransportError, match="takes no topic"):
        zt.liveliness_token("NN", domain_id=0, zid="1", nid=0, eid=0, node="n", topic="/scan")
    # the transport checks before it opens a session
    with pytest.raises(TransportError, match="node name 'bad-name'"):
        zt.ZenohTransport(node_name="bad-name")
    with pytest.raises(TransportError, match="namespace 'robot1'"):
        open_transport("zenoh", namespace="robot1")
    with pytest.raises(TransportError, match="enclave 'sec'"):
        zt.ZenohTransport(enclave="sec")


# --- parsing --------------------------------------------------------------------------------------

_NAME = st.from_regex(r"[A-Za-z_][A-Za-z0-9_]{0,8}", fullmatch=True)
_ABSOLUTE = st.lists(_NAME, min_size=1, max_size=3).map(lambda parts: "/" + "/".join(parts))
_TYPES = (LASER_SCAN, ODOMETRY, POINT_CLOUD2, TWIST, "std_msgs/msg/String")
_QOS = st.builds(
    QosProfile,
    st.sampled_from(("reliable", "best_effort")),
    st.sampled_from(("volatile", "transient_local")),
    st.integers(1, 10_000),
)


@settings(max_examples=150, deadline=None)
@given(
    kind=st.sampled_from(zt.ENTITY_KINDS),
    domain_id=st.integers(0, 232),
    zid=st.from_regex(r"[0-9a-f]{1,32}", fullmatch=True),
    ids=st.tuples(st.integers(0, 10**6), st.integers(0, 10**6)),
    node=_NAME,
    namespace=st.one_of(st.just("/"), _ABSOLUTE),
    enclave=st.one_of(st.just(""), st.just("/"), _ABSOLUTE),
    topic=_ABSOLUTE,
    msgtype=st.sampled_from(_TYPES),
    qos=_QOS,
)
def test_parse_round_trips_every_token(
    kind: str, domain_id: int, zid: str, ids: tuple[int, int], node: str, namespace: str,
    enclave: str, topic: str, msgtype: str, qos: QosProfile,
) -> None:
    endpoint = kind != "NN"
    key = zt.liveliness_token(
        kind, domain_id=domain_id, zid=zid, nid=ids[0], eid=ids[1], node=node, namespace=namespace,
        enclave=enclave, topic=topic if endpoint else None, msgtype=msgtype if endpoint else None,
        qos=qos if endpoint else None,
    )
    zenoh.KeyExpr(key)
    e = zt.parse_liveliness_token(key)
    assert (e.kind, e.domain_id, e.zid, e.nid, e.eid) == (kind, domain_id, zid, str(ids[0]), str(ids[1]))
    assert (e.enclave, e.namespace, e.node) == (enclave or "/", namespace, node)
    assert e.node_fqn == (f"{namespace}/{node}" if namespace != "/" else f"/{node}")
    if endpoint:
        assert (e.topic, e.msgtype, e.qos) == (topic, msgtype, qos)
        assert e.dds_type == zt.dds_type_name(msgtype) and e.type_hash == zt.type_hash(msgtype)
    else:
        assert (e.topic, e.dds_type, e.type_hash, e.qos) == (None, None, None, None)


_GOOD_MP = f"@ros2_lv/0/1f/0/1/MP/%/%/n/%scan/sensor_msgs::msg::dds_::LaserScan_/{CLOUD_HASH}/2::,5:,:,:,,"
MALFORMED = {
    "@ros2_xx/0/1f/0/0/NN/%/%/n": "not under '@ros2_lv'",
    "@ros2_lv/0/1f/0/0/NN/%/%": "at least 9",
    "@ros2_lv/0/1f//0/NN/%/%/n": "non-empty",
    "@ros2_lv/0/1f/0/0/XX/%/%/n": "entity kind 'XX'",
    "@ros2_lv/zero/1f/0/0/NN/%/%/n": "domain 'zero'",
    "@ros2_lv/0/1f/0/0/NN/%/robot1/n": "namespace 'robot1'",
    "@ros2_lv/0/1f/0/1/MP/%/%/n": "needs 13",
    _GOOD_MP.replace("/%scan/", "/scan/"): "topic 'scan'",
    _GOOD_MP.replace("2::,5:", "2:9:,5:"): "durability '9'",
}


def test_parse_rejects_malformed_tokens_naming_them() -> None:
    assert zt.parse_liveliness_token(_GOOD_MP).qos == SENSOR_DATA
    for key, fragment in MALFORMED.items():
        with pytest.raises(TransportError, match="liveliness token") as info:
            zt.parse_liveliness_token(key)
        assert repr(key) in str(info.value) and fragment in str(info.value), str(info.value)
    # extra fields are ignored, as rmw_zenoh does
    assert zt.parse_liveliness_token("@ros2_lv/0/1f/0/0/NN/%/%/n/extra").node == "n"


def test_format_graph_like_ros2_cli() -> None:
    keys = [
        "@ros2_lv/0/1f/0/0/NN/%/%robot1/radar",
        f"@ros2_lv/0/1f/0/1/MP/%/%robot1/radar/%radar%points/sensor_msgs::msg::dds_::PointCloud2_/{CLOUD_HASH}"
        "/2::,5:,:,:,,",
        f"@ros2_lv/0/1f/0/2/MS/%/%robot1/radar/%cmd_vel/geometry_msgs::msg::dds_::Twist_/{STRING_HASH}"
        "/::,10:,:,:,,",
        "@ros2_lv/0/2e/0/0/NN/%/%/_cli",
        f"@ros2_lv/0/2e/0/1/MS/%/%/_cli/%_hidden/geometry_msgs::msg::dds_::Twist_/{STRING_HASH}/::,10:,:,:,,",
    ]
    entities = [zt.parse_liveliness_token(k) for k in keys]
    assert zt.format_graph(entities, "nodes") == "/robot1/radar"
    assert zt.format_graph(entities, "nodes", include_hidden=True) == "/_cli\n/robot1/radar"
    assert zt.format_graph(entities, "topics") == (
        "/cmd_vel [geometry_msgs/msg/Twist]\n/radar/points [sensor_msgs/msg/PointCloud2]"
    )
    assert zt.format_graph(entities) == textwrap.dedent(
        """\
        /robot1/radar
          Publishers:
            /radar/points: sensor_msgs/msg/PointCloud2 (best_effort, volatile, depth 5)
          Subscribers:
            /cmd_vel: geometry_msgs/msg/Twist (reliable, volatile, depth 10)"""
    )
    assert "/_hidden [geometry_msgs/msg/Twist]" in zt.format_graph(entities, "topics", include_hidden=True)
    with pytest.raises(TransportError, match="graph view 'services'"):
        zt.format_graph(entities, "services")


# --- live sessions --------------------------------------------------------------------------------


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _until(probe: Callable[[], bool], what: str, timeout_s: float = 5.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not probe():
        if time.monotonic() > deadline:
            pytest.fail(f"not within {timeout_s} s: {what}")
        time.sleep(0.05)


def _keys_of(g: zt.RosGraph, zid: str) -> set[str]:
    return {_key(e) for e in g.entities if e.zid == zid}


def _key(e: zt.GraphEntity) -> str:
    """The token an entity was read from, rebuilt (every field of GraphEntity is in it)."""
    return zt.liveliness_token(
        e.kind, domain_id=e.domain_id, zid=e.zid, nid=int(e.nid), eid=int(e.eid), node=e.node,
        namespace=e.namespace, enclave=e.enclave, topic=e.topic, msgtype=e.msgtype, qos=e.qos,
    )


def test_second_session_sees_node_publisher_and_subscriber_then_their_departure() -> None:
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    events: queue.Queue[tuple[str, str]] = queue.Queue()
    with zt.ZenohTransport(mode="router", listen=[endpoint], node_name="observer") as router:
        def on_token(sample: zenoh.Sample) -> None:
            events.put(("PUT" if sample.kind == zenoh.SampleKind.PUT else "DELETE", str(sample.key_expr)))

        watcher = router._session.liveliness().declare_subscriber("@ros2_lv/**", on_token, history=True)
        try:
            with zt.ZenohTransport(connect=[endpoint], node_name="radar", namespace="/robot1") as peer:
                peer.advertise("/radar/points", POINT_CLOUD2)
                peer.advertise("/radar/points", POINT_CLOUD2)  # idempotent
                sub = peer.subscribe("/cmd_vel", TWIST, lambda _d, _s: None)
                peer.publish("/scan", LASER_SCAN, b"\x00\x01\x00\x00", 5)  # declares implicitly
                expected = [
                    f"@ros2_lv/0/{peer.zid}/0/0/NN/%/%robot1/radar",
                    f"@ros2_lv/0/{peer.zid}/0/1/MP/%/%robot1/radar/%radar%points/"
                    f"sensor_msgs::msg::dds_::PointCloud2_/{CLOUD_HASH}/2::,5:,:,:,,",
                    f"@ros2_lv/0/{peer.zid}/0/2/MS/%/%robot1/radar/%cmd_vel/"
                    f"geometry_msgs::msg::dds_::Twist_/{zt.type_hash(TWIST)}/::,10:,:,:,,",
                    zt.liveliness_token(
                        "MP", domain_id=0, zid=peer.zid, nid=0, eid=3, node="radar", namespace="/robot1",
                        topic="/scan", msgtype=LASER_SCAN, qos=SENSOR_DATA,
                    ),
                ]
                assert list(peer.tokens) == expected
                _until(lambda: _keys_of(zt.graph(router, 0.5), peer.zid) == set(expected), "peer tokens")
                g = zt.graph(router, 0.5)
                assert g.rejected == ()
                assert g.nodes() == ["/observer", "/robot1/radar"]
                assert g.topics() == [
                    ("/cmd_vel", [TWIST]),
                    ("/radar/points", [POINT_CLOUD2]),
                    ("/scan", [LASER_SCAN]),
                ]
                seen: dict[str, str] = {}
                _until(lambda: _drain(events, seen) and set(expected) <= set(seen), "liveliness subscriber")
                assert all(seen[k] == "PUT" for k in expected)

                sub.close()
                sub.close()  # idempotent
                assert expected[2] not in peer.tokens
                _until(lambda: _drain(events, seen) and seen[expected[2]] == "DELETE", "MS gone")
                assert expected[2] not in _keys_of(zt.graph(router, 0.5), peer.zid)
            assert peer.tokens == ()
            _until(lambda: _drain(events, seen) and all(seen[k] == "DELETE" for k in expected), "all gone")
            assert zt.graph(router, 0.5).nodes() == ["/observer"]
        finally:
            watcher.undeclare()  # type: ignore[no-untyped-call]
    with pytest.raises(TransportError, match="after close"):
        peer.advertise("/odom", ODOMETRY)


def _drain(events: queue.Queue[tuple[str, str]], seen: dict[str, str]) -> bool:
    while not events.empty():
        kind, key = events.get()
        seen[key] = kind
    return True


def test_graph_counts_malformed_tokens_and_skips_them() -> None:
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    with zt.ZenohTransport(mode="router", listen=[endpoint], node_name="observer") as router:
        liveliness = router._session.liveliness()
        bad = [liveliness.declare_token(k) for k in list(MALFORMED)[3:6]]  # domain 0 or unparsable
        try:
            g = zt.graph(router._session, 0.5)  # a bare session: every domain
        finally:
            for token in bad:
                token.undeclare()  # type: ignore[no-untyped-call]
        assert [e.node_fqn for e in g.entities] == ["/observer"]
        assert len(g.rejected) == 3
        assert all(m.startswith("liveliness token '@ros2_") for m in g.rejected)
        assert zt.graph(router, 0.5, domain_id=7).entities == ()  # another domain
        for bad_timeout in (0, -1.0, float("nan"), True):
            with pytest.raises(TransportError, match="graph timeout"):
                zt.graph(router, bad_timeout)


_REMOTE = textwrap.dedent(
    """
    import sys
    from omniant.rosio.zenoh_transport import ZenohTransport
    bus = ZenohTransport(connect=[sys.argv[1]], node_name="remote", namespace="/far")
    bus.advertise("/odom", "nav_msgs/msg/Odometry")
    bus.subscribe("/goal_pose", "geometry_msgs/msg/PoseStamped", lambda d, s: None)
    print(bus.zid, flush=True)
    sys.stdin.readline()
    bus.close()
    """
)


def test_another_process_appears_in_and_leaves_the_graph(tmp_path: Path) -> None:
    script = tmp_path / "remote.py"
    script.write_text(_REMOTE)
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    with zt.ZenohTransport(mode="router", listen=[endpoint], node_name="observer") as router:
        proc = subprocess.Popen(
            [sys.executable, str(script), endpoint],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )
        try:
            assert proc.stdout is not None and proc.stdin is not None
            zid = proc.stdout.readline().strip()
            assert zid, proc.stderr.read() if proc.stderr else "no zid"

            def remote() -> list[tuple[str, str | None, str | None]]:
                g = zt.graph(router, 0.5)
                return sorted((e.kind, e.topic, e.msgtype) for e in g.entities if e.zid == zid)

            want = [("MP", "/odom", ODOMETRY), ("MS", "/goal_pose", "geometry_msgs/msg/PoseStamped")]
            _until(lambda: remote() == sorted([("NN", None, None), *want]), "remote node's tokens")
            assert zt.graph(router, 0.5).nodes() == ["/far/remote", "/observer"]
            proc.stdin.write("\n")
            proc.stdin.flush()
            assert proc.wait(timeout=10) == 0
            _until(lambda: remote() == [], "remote node gone")
        finally:
            if proc.poll() is None:
                proc.kill()
            proc.wait(timeout=5)


def test_close_while_other_threads_publish_raises_nothing_but_used_after_close() -> None:
    """close() from one thread while others put on the same publishers (a node's subscriber callbacks
    at shutdown): zenoh's binding raised ``RuntimeError: Already borrowed`` from the undeclare, which
    ended a planner process that had reached its goal. Now each publisher's calls are serialised and
    a late publish is the documented TransportError."""
    import threading

    for _ in range(5):
        t = zt.ZenohTransport(mode="peer", listen=(f"tcp/127.0.0.1:{_free_port()}",))
        t.advertise("/cmd_vel", TWIST)
        errors: list[BaseException] = []
        started = threading.Barrier(3)

        def spam(
            t: zt.ZenohTransport = t,
            errors: list[BaseException] = errors,
            started: threading.Barrier = started,
        ) -> None:
            started.wait()
            for k in range(100_000):
                try:
                    t.publish("/cmd_vel", TWIST, bytes(52), k)
                except TransportError as exc:
                    assert "after close" in str(exc)
                    return
                except BaseException as exc:  # the bug: anything else
                    errors.append(exc)
                    return

        threads = [threading.Thread(target=spam) for _ in range(2)]
        for th in threads:
            th.start()
        started.wait()
        time.sleep(0.005)
        t.close()
        for th in threads:
            th.join(10.0)
        assert errors == []
