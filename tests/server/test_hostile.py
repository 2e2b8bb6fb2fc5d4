"""The compute server against hostile local clients (docs/security.md §3).

Each test starts its own server, drives the attack on loopback and stops by itself."""

import re
import socket
import struct
import threading
import time

import numpy as np
import pytest

from robolang.errors import InputError, ProtocolError
from robolang.motion import CartesianRequest, JointRequest, compute
from robolang.robot import Robot, load
from robolang.server import Client, ServerConfig, ServerThread, start_local_server
from robolang.server import messages as M
from robolang.server import protocol as P
from robolang.server.protocol import Message
from robolang.server.worker import MAX_JOINTS

from .conftest import read_frames, read_one

IRB6 = load("irb6")
Q0 = np.asarray(IRB6.home())


def heavy_request():
    """The 702-byte Cartesian request of docs/security.md §3: a 0.5 s segment that is too
    fast, then 200 s; refusing it searches the shortest time over full re-plans (≈12 s of
    CPU on this machine)."""
    T0 = IRB6.fkine(Q0)
    T1 = T0.copy()
    T1[:3, 3] += [0.0, 0.3, -0.2]
    T2 = T1.copy()
    T2[:3, 3] += [0.0, -0.3, 0.0]
    return CartesianRequest(np.array([T0, T1, T2]), [0.5, 200.0], q0=Q0, tacc=0.05)


def valid_request():
    """A valid 10 s joint motion."""
    return JointRequest([Q0, Q0 + 0.1], [10.0])


def dh_robot(n):
    dyn = np.zeros((n, 20))
    dyn[:, 1] = 0.3
    dyn[:, 3] = np.pi / 2 * (np.arange(n) % 2)
    dyn[:, 5] = 1.0
    dyn[:, 9:12] = 0.01
    return Robot.from_dyn(dyn)


def raw(srv, source=None):
    s = socket.create_connection((srv.host, srv.port), timeout=10,
                                 source_address=None if source is None else (source, 0))
    return s


def hello(s, rid=1):
    s.sendall(P.encode(Message("HELLO", rid)))
    assert read_one(s).type == "HELLO"


def test_header_length_zero_is_never_resynchronised_on_its_payload():
    """A frame with H = 0 carried a PING in its payload, which came back as PONG 99."""
    with ServerThread() as srv:
        s = raw(srv)
        inner = P.encode(Message("PING", 99))
        s.sendall(P.PREFIX.pack(P.MAGIC, P.VERSION, 0, 0, len(inner)) + inner)
        frames, closed = read_frames(s, timeout=5)
        s.close()
        assert [(m.type, m.params.get("code")) for m in frames] == [("ERROR", "bad-header")]
        assert closed  # the stream is not trusted after a bad prefix


def test_joint_count_is_capped_before_anything_is_built():
    """One INIT of a 500-joint robot then a 1 s COMPUTE took the server to 12.2 GB."""
    with ServerThread() as srv, Client(srv.host, srv.port, timeout=10) as c:
        with pytest.raises(Exception) as info:
            c.init(dh_robot(500))
        assert getattr(info.value, "code", None) == "too-large"
        assert f"at most {MAX_JOINTS} joints" in str(info.value) and MAX_JOINTS == 32
        c.init(dh_robot(MAX_JOINTS))  # the cap itself is served
        q = np.zeros(MAX_JOINTS)
        assert len(c.compute(JointRequest([q, q + 0.01], [1.0]))) == 1001


def test_a_request_beyond_the_memory_budget_is_refused_before_computing():
    # 60 s of the IRB-6: 60,001 samples · 2,568 bytes (worker.working_bytes) = 147 MiB
    with ServerThread(config=ServerConfig(memory_budget=64 * P.MIB)) as srv, \
            Client(srv.host, srv.port, timeout=10) as c:
        c.init(IRB6)
        start = time.process_time()
        with pytest.raises(ProtocolError) as info:
            c.compute(JointRequest([Q0, Q0 + 0.1], [60.0]))
        assert info.value.code == "too-large"
        assert re.search(r"60,001 samples for 5 joints needs about 147 MiB of working memory; "
                         r"the compute server allows 64 MiB per request", str(info.value))
        assert c.connected and len(c.compute(valid_request())) == 10001


def test_a_request_beyond_its_cpu_budget_is_stopped_with_a_clear_error():
    config = ServerConfig(cpu_budget=1.0, nice_after=0.25)
    with ServerThread(config=config) as srv, Client(srv.host, srv.port, timeout=60) as c:
        c.init(IRB6)
        with pytest.raises(InputError) as info:
            c.compute(heavy_request())
        assert info.value.code == "cpu-budget"
        assert "CPU budget of 1 s" in str(info.value)
        assert c.connected and len(c.compute(valid_request())) == 10001


def test_idle_hello_connections_and_other_loopback_addresses_do_not_lock_out_a_client():
    """8 connections that said HELLO and idle held every slot of 127.0.0.1 for an hour, and
    connections from 127.0.0.2-5 filled the global cap."""
    with ServerThread() as srv:  # 32 in all, 8 per address
        idle = []
        for source in ("127.0.0.1", "127.0.0.2", "127.0.0.3", "127.0.0.4", "127.0.0.5"):
            for _ in range(8):
                s = raw(srv, source)
                hello(s)
                idle.append(s)
        try:
            with Client(srv.host, srv.port, timeout=10) as c:
                c.init(IRB6)
                np.testing.assert_array_equal(c.compute(valid_request()).q,
                                              compute(IRB6, valid_request()).q)
        finally:
            for s in idle:
                s.close()


def test_a_valid_request_overtakes_four_long_ones():
    """Four 13-CPU-second requests used to leave valid clients unanswered past their
    timeout. Now each runs in its own child, niced after 0.2 s of CPU: the valid 10 s motion
    is answered while all four are still computing."""
    config = ServerConfig(cpu_budget=8.0)
    with ServerThread(config=config) as srv:
        answered = []
        heavy = []
        for i in range(4):
            s = raw(srv)
            s.sendall(P.encode(M.init_message(IRB6, 1)))
            assert read_one(s).type == "READY"
            s.sendall(P.encode(M.compute_message(heavy_request(), 2)))
            heavy.append(s)

        def wait_heavy(s):
            s.settimeout(60)
            try:
                answered.append(read_one(s, timeout=60).type)
            except (OSError, EOFError):
                answered.append("closed")

        threads = [threading.Thread(target=wait_heavy, args=(s,), daemon=True) for s in heavy]
        for t in threads:
            t.start()
        time.sleep(1.0)  # the four are past their first 0.2 s of CPU
        with Client(srv.host, srv.port, timeout=60) as c:
            c.init(IRB6)
            for _ in range(3):
                assert len(c.compute(valid_request())) == 10001
            assert answered == []  # all four still computing
        for s in heavy:
            s.shutdown(socket.SHUT_RDWR)  # their jobs are stopped at once
        for t in threads:
            t.join(30)
        for s in heavy:
            s.close()


def test_no_traceback_in_the_log_for_any_input():
    """An absurd descriptor logged a traceback; every bad input is one line: the peer and
    the error code."""
    proc, host, port = start_local_server(timeout=30, args=("-v",))
    try:
        def send(data):
            s = socket.create_connection((host, port), timeout=10)
            s.sendall(data + P.encode(Message("SHUTDOWN", 9)))  # BYE, unless closed before
            frames, _ = read_frames(s, timeout=10)
            s.close()
            return frames

        absurd = ('{"type":"COMPUTE","id":3,"kind":"joint","arrays":[{"name":"points",'
                  '"dtype":"<f8","shape":[0,4294967295,4294967295,4294967295]}]}').encode()
        init = P.encode(M.init_message(IRB6, 1))
        bad_inputs = [
            P.PREFIX.pack(P.MAGIC, P.VERSION, 0, len(absurd), 0) + absurd,
            init + P.PREFIX.pack(P.MAGIC, P.VERSION, 0, len(absurd), 0) + absurd,
            P.PREFIX.pack(P.MAGIC, P.VERSION, 0, 0, 20) + b"x" * 20,
            b"GET / HTTP/1.1\r\n\r\n",
            P.encode(M.init_message(dh_robot(500), 1)),
            P.encode(M.compute_message(valid_request(), 1)),
            init + P.encode(Message("COMPUTE", 2, {"dt": 0.001}, {"points": np.zeros((2, 5))},
                                    "joint")),
        ]
        for data in bad_inputs:
            frames = send(data)
            assert "ERROR" in [m.type for m in frames]
    finally:
        assert proc.stop() == 0
    log = proc.stderr()
    assert "Traceback" not in log
    errors = [line for line in log.splitlines() if not line.endswith((": connected", ": closed"))]
    assert len(errors) >= len(bad_inputs), log
    for line in errors:
        assert re.search(r"\('127\.0\.0\.1', \d+\): [a-z-]+: ", line), line


def test_a_peer_that_stops_reading_is_dropped_and_its_memory_freed():
    """Clients that never read their replies pinned memory without bound, and kept it after
    the write timeout."""
    proc, host, port = start_local_server(timeout=30, args=("--write-timeout", "1", "-v"))

    def rss_mb():
        with open(f"/proc/{proc.pid}/status") as f:
            return int(next(x for x in f if x.startswith("VmRSS")).split()[1]) / 1024

    stalled = []
    try:
        with Client(host, port, timeout=10) as c:  # warm up
            c.init(IRB6)
            c.compute(valid_request())
        base = rss_mb()
        for _ in range(6):
            s = socket.create_connection((host, port), timeout=10)
            s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
            s.sendall(P.encode(M.init_message(IRB6, 1)))
            assert read_one(s).type == "READY"
            # 100 s: a 16.8 MB reply each, never read
            s.sendall(P.encode(M.compute_message(JointRequest([Q0, Q0 + 0.1], [100.0]), 2)))
            stalled.append(s)
        peak = base
        deadline = time.monotonic() + 60
        while proc.stderr().count("stopped reading its reply; dropped") < 6:
            assert time.monotonic() < deadline, proc.stderr()
            peak = max(peak, rss_mb())
            time.sleep(0.02)
        time.sleep(0.2)
        assert peak - base > 30  # the replies were really held while the peers stalled
        assert rss_mb() - base < 10  # and freed when they were dropped
        with Client(host, port, timeout=10) as c:
            c.init(IRB6)
            assert len(c.compute(valid_request())) == 10001
    finally:
        for s in stalled:
            s.close()
        assert proc.stop() == 0
