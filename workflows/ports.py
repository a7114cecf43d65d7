"""Loopback ports for servers started by our commands and tests."""

from __future__ import annotations

import os
import random
import socket
import time
from pathlib import Path

# Ray's workers take ports 10002-19999 unless told otherwise (``--min/max-worker-port``), and
# Serve's direct ingress, where enabled, 30000-32500 (RAY_SERVE_DIRECT_INGRESS_MIN/MAX_*_PORT).
RAY_WORKER_PORTS = range(10002, 20000)
CHOSEN_PORTS = range(20000, 30000)


def ephemeral_ports() -> range:
    """The kernel's range for ports bound to 0 (Linux: /proc/sys/net/ipv4/ip_local_port_range)."""
    try:
        lo, hi = (int(v) for v in Path("/proc/sys/net/ipv4/ip_local_port_range").read_text().split())
        return range(lo, hi + 1)
    except (OSError, ValueError):
        return range(32768, 61000)


def free_loopback_port(taken: set[int] | None = None) -> int:
    """A free loopback port outside the kernel's ephemeral range, for a server that binds it later.

    A port found by binding to 0 comes from the range every other socket on the machine draws
    from, and a server told to use it (Ray's dashboard, a Ray head, Serve's proxy) binds it only
    later: on a busy machine (parallel tests, each starting Ray with dozens of gRPC connections)
    another socket took it in between. In ``CHOSEN_PORTS`` (between Ray's worker ports and Serve's
    direct-ingress ports, below the ephemeral range) only processes that choose a port on purpose
    compete. Falls back to a port bound to 0 where that window does not exist. ``taken``: ports not to return.
    """
    eph = ephemeral_ports()
    window = range(CHOSEN_PORTS.start, min(CHOSEN_PORTS.stop, eph.start))
    rng = random.Random(os.getpid() ^ time.time_ns())
    if len(window) >= 1000:
        for _ in range(64):
            port = rng.randrange(window.start, window.stop)
            if port in (taken or ()):
                continue
            with socket.socket() as s:
                try:
                    s.bind(("127.0.0.1", port))
                except OSError:
                    continue
            return port
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
