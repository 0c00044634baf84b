"""Transport benchmark: LaserScan round trip and burst throughput over every ``omniant.rosio.transport``.

Run: ``python benchmarks/transport_bench.py``. The payload is the CDR bytes of one real 682-beam
URG-04LX scan (``LidarModel.scan`` of a small seeded room, ``laser_scan_to_msg`` + ``cdr``). An echo
subscriber on ``/scan`` republishes every sample, unchanged, on ``/scan_echo``.

- round trip: publish on ``/scan`` -> echo received on ``/scan_echo``, one at a time, median over
  ``ROUND_TRIPS`` after ``WARMUP`` (each wait bounded by ``WAIT_S``);
- throughput: ``BURST`` scans published back to back; echoes received per second from the first
  publish to the last echo (or to the ``BURST_TIMEOUT_S`` deadline), counting what arrived, since
  zenoh may drop samples under congestion.

Transports: ``inprocess`` (synchronous: the echo is delivered before ``publish`` returns);
``zenoh`` with both sessions in this process (a router on a free 127.0.0.1 port that echoes, and a
peer that connects to it, as ``tests/nodes/test_transport.py`` does; both share one GIL, so it is
not representative of two nodes); and ``zenoh`` with the echo router in a child process
(``sys.executable``), the layout of two real nodes; then ``dds`` (Cyclone DDS, loopback-only
participants on a domain of this run) the same two ways: two participants in this process (the echo
runs on its transport's reader thread), and the echo in a child process. DDS readers keep the last
``depth`` samples of ROS' QoS (5 on ``/scan``, 10 on ``/scan_echo``), so a back-to-back burst loses what
a busy reader thread has not taken yet; DDS also reports a windowed burst, at most ``DDS_WINDOW`` scans
in flight. Targets (printed, never asserted): median round trip <= 0.5 ms, >= 5,000 scans/s.
"""

from __future__ import annotations

import importlib
import os
import queue
import socket
import statistics
import subprocess
import sys
import textwrap
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import numpy as np

from omniant.core.types import Scene
from omniant.rosio.messages import LASER_SCAN, cdr, laser_scan_to_msg
from omniant.rosio.transport import Transport
from omniant.rosio.transport_factory import TRANSPORTS, open_transport
from omniant.sim.lidar import LidarModel

SEED = 2020
WARMUP = 30
ROUND_TRIPS = 200
BURST = 2000
WAIT_S = 2.0
BURST_TIMEOUT_S = 10.0
SETUP_TIMEOUT_S = 10.0
TARGET_RTT_MS = 0.5
TARGET_RATE = 5000.0
SCAN, ECHO = "/scan", "/scan_echo"
DDS_DOMAIN = 150 + os.getpid() % 80
"""A DDS domain of this run only (loopback discovery would otherwise mix concurrent runs)."""
DDS_WINDOW = 4
"""Scans in flight for DDS's windowed burst: below the keep-last depth of ``/scan`` (sensor QoS, 5), so no
reader history overwrites a scan; the plain burst overflows it by design (ROS' sensor-data semantics)."""
Row = tuple[str, float, str]

_ECHO_CHILD = textwrap.dedent(
    """
    import sys
    from omniant.rosio.messages import LASER_SCAN
    from omniant.rosio.zenoh_transport import ZenohTransport

    bus = ZenohTransport(mode="router", listen=[sys.argv[1]])
    bus.subscribe("/scan", LASER_SCAN, lambda data, stamp: bus.publish("/scan_echo", LASER_SCAN, data, stamp))
    print("ready", flush=True)
    sys.stdin.readline()
    bus.close()
    """
)


_DDS_ECHO_CHILD = textwrap.dedent(
    """
    import sys
    from omniant.rosio.messages import LASER_SCAN
    from omniant.rosio.dds_transport import DdsTransport

    bus = DdsTransport(domain_id=int(sys.argv[1]))
    bus.subscribe("/scan", LASER_SCAN, lambda data, stamp: bus.publish("/scan_echo", LASER_SCAN, data, stamp))
    print("ready", flush=True)
    sys.stdin.readline()
    bus.close()
    """
)


def scan_bytes(seed: int = SEED) -> bytes:
    """CDR bytes of one 682-beam LaserScan of a 4 m x 3 m room with three round obstacles."""
    hx, hy = 2.0, 1.5
    walls = [[-hx, -hy, hx, -hy], [hx, -hy, hx, hy], [hx, hy, -hx, hy], [-hx, hy, -hx, -hy]]
    scene = Scene.from_primitives(walls, [[1.0, 0.4, 0.2], [0.3, -0.8, 0.15], [-1.2, 0.9, 0.25]])
    model = LidarModel()
    scan = model.scan(np.array([-0.5, 0.0, 0.1]), scene, 1.25, np.random.default_rng(seed))
    assert model.beam_count == 682 == scan.ranges.shape[0]
    return cdr(laser_scan_to_msg(scan), LASER_SCAN)


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class _Receiver:
    """Echo sink: a queue of stamps for round trips, plus a counter and last-arrival time for bursts."""

    def __init__(self) -> None:
        self.stamps: queue.Queue[int] = queue.Queue()
        self.lock = threading.Lock()
        self.count = 0
        self.last = 0.0
        self.done = threading.Event()
        self.expect = -1

    def __call__(self, _data: bytes, stamp: int) -> None:
        now = time.perf_counter()
        with self.lock:
            self.count += 1
            self.last = now
            if self.count == self.expect:
                self.done.set()
        self.stamps.put(stamp)


def _drain(rx: _Receiver) -> None:
    while True:
        try:
            rx.stamps.get_nowait()
        except queue.Empty:
            return


def _wait_connected(publish: Callable[[int], None], rx: _Receiver) -> None:
    """Publish until the first echo arrives (subscriptions propagate asynchronously), then settle."""
    deadline = time.monotonic() + SETUP_TIMEOUT_S
    while rx.stamps.empty():
        if time.monotonic() > deadline:
            raise RuntimeError(f"no echo within {SETUP_TIMEOUT_S} s")
        publish(0)
        time.sleep(0.02)
    time.sleep(0.1)
    _drain(rx)


def measure(publish: Callable[[int], None], rx: _Receiver) -> tuple[float, int, float, int]:
    """(median round trip s, round trips lost, burst echoes per s, echoes received of ``BURST``)."""
    _wait_connected(publish, rx)
    rtts: list[float] = []
    lost = 0
    clock = time.perf_counter
    for k in range(WARMUP + ROUND_TRIPS):
        stamp = 1_000_000 + k
        t0 = clock()
        publish(stamp)
        try:
            while rx.stamps.get(timeout=WAIT_S) != stamp:  # a late echo of an earlier lost one
                pass
        except queue.Empty:
            lost += 1
            continue
        if k >= WARMUP:
            rtts.append(clock() - t0)
    time.sleep(0.05)
    _drain(rx)
    with rx.lock:
        rx.count = 0
        rx.expect = BURST
        rx.done.clear()
    t0 = clock()
    for k in range(BURST):
        publish(2_000_000 + k)
    rx.done.wait(BURST_TIMEOUT_S)
    with rx.lock:
        got, last = rx.count, rx.last
    rate = got / (last - t0) if got else 0.0
    median = statistics.median(rtts) if rtts else float("nan")
    return median, lost, rate, got


def measure_windowed(publish: Callable[[int], None], rx: _Receiver, window: int) -> tuple[float, int, int]:
    """(echoes per s, echoes received, echoes lost) of ``BURST`` scans with at most ``window`` in flight:
    the next scan is published when an echo returns (or, for a lost one, after ``WAIT_S``)."""
    time.sleep(0.05)
    _drain(rx)
    clock = time.perf_counter
    sent = got = lost = 0
    t0 = clock()
    while sent < min(window, BURST):
        publish(3_000_000 + sent)
        sent += 1
    while got + lost < BURST:
        try:
            rx.stamps.get(timeout=WAIT_S)
            got += 1
        except queue.Empty:
            lost += 1
        if sent < BURST:
            publish(3_000_000 + sent)
            sent += 1
    return (got / (clock() - t0) if got else 0.0), got, lost


def _run(
    label: str, publisher: Transport, echo_side: Transport | None, data: bytes, window: int = 0
) -> list[Row]:
    rx = _Receiver()
    if echo_side is not None:
        echo_side.subscribe(SCAN, LASER_SCAN, lambda d, s: echo_side.publish(ECHO, LASER_SCAN, d, s))
    publisher.subscribe(ECHO, LASER_SCAN, rx)
    median, lost, rate, got = measure(lambda s: publisher.publish(SCAN, LASER_SCAN, data, s), rx)
    ok_rtt = "meets" if median * 1e3 <= TARGET_RTT_MS else "misses"
    ok_rate = "meets" if rate >= TARGET_RATE else "misses"
    print(
        f"{label}: median round trip {median * 1e3:.3f} ms over {ROUND_TRIPS} ({lost} lost; {ok_rtt} "
        f"<= {TARGET_RTT_MS} ms); burst {got}/{BURST} echoed, {rate:,.0f} scans/s ({ok_rate} "
        f">= {TARGET_RATE:,.0f})"
    )
    rows = [
        (f"{label} round trip (median)", median * 1e3, "ms"),
        (f"{label} burst throughput", rate, "scans/s"),
        (f"{label} burst received", float(got), f"of {BURST}"),
    ]
    if window:
        rate, got, lost = measure_windowed(lambda s: publisher.publish(SCAN, LASER_SCAN, data, s), rx, window)
        ok_rate = "meets" if rate >= TARGET_RATE else "misses"
        print(
            f"{label}: windowed burst ({window} in flight) {got}/{BURST} echoed ({lost} lost), "
            f"{rate:,.0f} scans/s ({ok_rate} >= {TARGET_RATE:,.0f})"
        )
        rows.append((f"{label} windowed throughput ({window} in flight)", rate, "scans/s"))
    return rows


def bench_inprocess(data: bytes) -> list[Row]:
    bus = open_transport("inprocess")
    try:
        return _run("inprocess", bus, bus, data)
    finally:
        bus.close()


def bench_zenoh_same_process(data: bytes) -> list[Row]:
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    router = open_transport("zenoh", mode="router", listen=[endpoint])
    try:
        peer = open_transport("zenoh", mode="peer", connect=[endpoint])
        try:
            return _run("zenoh same process (router echoes, peer publishes)", peer, router, data)
        finally:
            peer.close()
    finally:
        router.close()


@contextmanager
def _echo_child(script: str, arg: str) -> Iterator[None]:
    """A child ``python -c script arg`` that prints ``ready``, echoes, and stops on a line on stdin."""
    proc: subprocess.Popen[str] = subprocess.Popen(
        [sys.executable, "-c", script, arg],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stdout is not None and proc.stdin is not None
        line = proc.stdout.readline()
        if line.strip() != "ready":
            raise RuntimeError(f"echo process did not start: {proc.stderr.read() if proc.stderr else line}")
        yield
        proc.stdin.write("\n")
        proc.stdin.flush()
        proc.wait(timeout=5)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=5)


def bench_zenoh_two_processes(data: bytes) -> list[Row]:
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    with _echo_child(_ECHO_CHILD, endpoint):
        peer = open_transport("zenoh", mode="peer", connect=[endpoint])
        try:
            return _run("zenoh child process (child router echoes, peer publishes)", peer, None, data)
        finally:
            peer.close()


def bench_dds_same_process(data: bytes) -> list[Row]:
    echo = open_transport("dds", domain_id=DDS_DOMAIN)
    try:
        publisher = open_transport("dds", domain_id=DDS_DOMAIN)
        try:
            label = "dds same process (two participants, one echoes)"
            return _run(label, publisher, echo, data, window=DDS_WINDOW)
        finally:
            publisher.close()
    finally:
        echo.close()


def bench_dds_two_processes(data: bytes) -> list[Row]:
    with _echo_child(_DDS_ECHO_CHILD, str(DDS_DOMAIN)):
        publisher = open_transport("dds", domain_id=DDS_DOMAIN)
        try:
            return _run("dds child process (child echoes)", publisher, None, data, window=DDS_WINDOW)
        finally:
            publisher.close()


def main() -> list[Row]:
    data = scan_bytes()
    print(
        f"payload: 682-beam LaserScan, {len(data)} CDR bytes; {ROUND_TRIPS} round trips after {WARMUP} "
        f"warm-up, burst of {BURST} (timeout {BURST_TIMEOUT_S} s); transports {sorted(TRANSPORTS)}"
    )
    rows = bench_inprocess(data)
    try:
        importlib.import_module("omniant.rosio.zenoh_transport")
    except ImportError:
        print("zenoh: eclipse-zenoh not importable, skipped (pip install -e '.[zenoh]')")
    else:
        rows += bench_zenoh_same_process(data)
        rows += bench_zenoh_two_processes(data)
    try:
        importlib.import_module("omniant.rosio.dds_transport")
    except ImportError:
        print("dds: cyclonedds not importable, skipped (pip install -e '.[dds]')")
    else:
        rows += bench_dds_same_process(data)
        rows += bench_dds_two_processes(data)
    print(
        f"targets (printed, not asserted): median round trip <= {TARGET_RTT_MS} ms, "
        f">= {TARGET_RATE:,.0f} scans/s"
    )
    return rows


if __name__ == "__main__":
    main()
