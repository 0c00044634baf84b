"""Helper commands (``echo``, ``send-waypoint``, ...) are distinct ROS nodes: ``omniant_<command>_<pid>``."""

from __future__ import annotations

import socket
import subprocess
import sys
import time

import pytest

from omniant.commands.nodes import cli_node_name
from omniant.rosio.ros_graph import check_node_name


def test_node_names_differ_by_command_and_by_process() -> None:
    assert cli_node_name("echo", 4242) == "omniant_echo_4242"
    assert cli_node_name("send-waypoint", 4242) == "omniant_send_waypoint_4242"
    assert cli_node_name("echo", 4242) != cli_node_name("echo", 4243)
    for name in (cli_node_name("echo"), cli_node_name("send-waypoint"), cli_node_name("robot")):
        assert check_node_name(name) == name  # a valid ROS 2 node name


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_echo_and_send_waypoint_appear_as_two_nodes_in_the_graph() -> None:
    """Two helper processes on one Zenoh router are seen as two nodes, each named after its
    command and pid (before, both were ``/omniant``)."""
    pytest.importorskip("zenoh", reason="needs eclipse-zenoh (pip install 'omniant[zenoh]')")
    from omniant.rosio import zenoh_transport as zt

    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    with zt.ZenohTransport(mode="router", listen=[endpoint], node_name="observer") as router:
        cmds = [
            ["echo", "/scan", "--count", "1", "--timeout", "8"],
            ["send-waypoint", "1.0", "0.0", "--timeout", "8"],
        ]
        procs = [
            subprocess.Popen(
                [sys.executable, "-m", "omniant", *c, "--connect", endpoint],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
            for c in cmds
        ]
        try:
            want = {f"/omniant_echo_{procs[0].pid}", f"/omniant_send_waypoint_{procs[1].pid}"}
            deadline = time.monotonic() + 20.0
            nodes: list[str] = []
            while time.monotonic() < deadline:
                nodes = zt.graph(router, 0.3).nodes()
                if want <= set(nodes):
                    break
                time.sleep(0.1)
            assert want <= set(nodes), nodes
            assert "/omniant" not in nodes
        finally:
            for p in procs:
                p.kill()
                p.wait(timeout=10)
