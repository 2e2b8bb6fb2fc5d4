"""Resource bounds of the compute server: trajectories too large for a reply are refused
before they are computed, silent connections are dropped after the first-frame deadline,
and one peer address cannot take every connection slot."""

import socket
import time

import numpy as np
import pytest

from robolang.errors import InputError, ServerUnavailable
from robolang.motion import JointRequest, compute
from robolang.robot import load
from robolang.server import Client, ServerConfig, ServerThread, start_local_server
from robolang.server import messages as M
from robolang.server import protocol as P
from robolang.server.protocol import Message

from .conftest import read_frames, read_one

Q0 = np.radians([0, 83.165, -96.548, -71.617, -78.0])  # IRB-6, DH angles


@pytest.fixture(scope="module")
def irb6():
    return load("irb6")


def _peak_rss_mb(pid):
    """Peak resident set size of a process (VmHWM), MB."""
    with open(f"/proc/{pid}/status") as f:
        line = next(x for x in f if x.startswith("VmHWM"))
    return int(line.split()[1]) / 1024


def _joint_frame(rid, seconds, dt):
    """A raw COMPUTE frame (dt may lie outside what JointRequest would construct)."""
    params = {"dt": dt, "tacc": 0.2}
    arrays = {"points": np.array([Q0, Q0 + 0.01]), "times": np.array([seconds])}
    return P.encode(Message("COMPUTE", rid, params, arrays, "joint"))


def test_bytes_per_sample_and_the_derived_bound():
    # t + 4·5 (q, qd, qdd, tau) doubles; tool poses are derived by the client
    assert M.trajectory_bytes(1, 5) == 168
    assert M.trajectory_bytes(10001, 5) == 1_680_168  # docs/protocol.md: 10 s at 1 kHz
    assert ServerConfig().max_samples(5) == 64 * P.MIB // 168 == 399_457
    assert ServerConfig(max_reply_bytes=P.MIB).max_samples(6) == P.MIB // 200


def test_huge_and_tiny_dt_requests_are_refused_before_computing(irb6):
    """time = 1e5 s and dt = 1e-9 s used to allocate tens of GB in the server."""
    proc, host, port = start_local_server(timeout=30)
    try:
        # a client that accepts replies up to 4 GiB, so that the server's own bound is tested
        with Client(host, port, timeout=10, max_reply_bytes=4 * 1024 ** 3 - 1) as c:
            c.init(irb6)
            ok = JointRequest([Q0, Q0 + 0.01], [2.0])
            c.compute(ok)
            base = _peak_rss_mb(proc.pid)
            start = time.perf_counter()
            with pytest.raises(InputError) as info:
                c.compute(JointRequest([Q0, Q0 + 0.01], [500.0]))  # 84 MB > 64 MiB
            assert time.perf_counter() - start < 0.5
            msg = str(info.value)
            assert msg.startswith("compute server: motion of 500 s at dt 0.001 s needs "
                                  "500,001 samples; at most 399,457 are allowed (the server's "
                                  "reply limit: 64 MiB at 168 bytes per sample for 5 joints)"), msg
            assert "split it" in msg and "larger dt" in msg
            assert info.value.code == "bad-request"
            assert c.connected  # a refusal of the motion, not a lost link
            np.testing.assert_array_equal(c.compute(ok).q, compute(irb6, ok).q)
        # dt outside [1e-5, 0.1] and a fine dt of a long motion, as raw frames
        s = socket.create_connection((host, port), timeout=10)
        try:
            s.sendall(P.encode(M.init_message(irb6, 1)))
            assert read_one(s).type == "READY"
            cases = [(2, 1.0, 1e-9, "dt must be between"),
                     (3, 1e5, 0.001, "needs 100,000,001 samples; at most 399,457"),
                     (4, 1000.0, 1e-5, "needs 100,000,001 samples; at most 399,457"),
                     (5, 1e300, 0.001, "samples; at most 399,457")]
            for rid, seconds, dt, text in cases:
                start = time.perf_counter()
                s.sendall(_joint_frame(rid, seconds, dt))
                reply = read_one(s)
                assert time.perf_counter() - start < 0.5
                assert (reply.type, reply.id, reply.params["code"]) == ("ERROR", rid,
                                                                         "bad-request")
                assert text in reply.params["message"]
            s.sendall(P.encode(Message("PING", 6)))
            assert read_one(s).type == "PONG"  # the connection stays usable
        finally:
            s.close()
        grown = _peak_rss_mb(proc.pid) - base
        assert grown < 30, f"server peak RSS grew by {grown:.0f} MB"
    finally:
        assert proc.stop() == 0


def test_the_bound_is_exact_at_the_reply_limit(irb6):
    with ServerThread(config=ServerConfig(max_reply_bytes=P.MIB)) as srv:
        most = P.MIB // 168  # 6241 samples of the IRB-6
        with Client(srv.host, srv.port, timeout=10) as c:
            c.init(irb6)
            fits = JointRequest([Q0, Q0 + 0.01], [(most - 1) / 1000])
            assert len(c.compute(fits)) == most
            with pytest.raises(InputError, match=f"needs {most + 1:,} samples; at most "
                                                 f"{most:,} are allowed \\(the server's"):
                c.compute(JointRequest([Q0, Q0 + 0.01], [most / 1000]))
            assert c.ping() > 0


def test_the_client_refuses_what_it_would_not_accept(irb6):
    with ServerThread() as srv:
        with Client(srv.host, srv.port, timeout=10, max_reply_bytes=P.MIB) as c:
            c.init(irb6)
            with pytest.raises(InputError, match=r"at most 6,241 are allowed \(this client's "
                                                 r"reply limit: 1 MiB"):
                c.compute(JointRequest([Q0, Q0 + 0.01], [10.0]))
            assert c.connected and len(c.compute(JointRequest([Q0, Q0 + 0.01], [1.0]))) == 1001


def test_a_silent_connection_is_dropped_after_the_first_frame_deadline():
    with ServerThread(config=ServerConfig(first_frame_timeout=0.3, idle_timeout=60)) as srv:
        s = socket.create_connection((srv.host, srv.port), timeout=5)
        start = time.monotonic()
        frames, closed = read_frames(s, timeout=5)
        waited = time.monotonic() - start
        s.close()
        assert closed and 0.2 < waited < 2.0
        assert [(m.type, m.params["code"]) for m in frames] == [("ERROR", "timeout")]
        assert "no complete frame within 0.3 s of connecting" in frames[0].params["message"]
        # a client that speaks at once is then served as long as the idle timeout allows
        with Client(srv.host, srv.port, timeout=5) as c:
            time.sleep(0.6)
            assert c.ping() > 0 and c.connected


def test_silent_sockets_no_longer_lock_out_a_real_client(irb6):
    """32 silent sockets (the global cap) used to lock every client out until the
    first-frame deadline; now each newcomer closes the longest-idle connection."""
    config = ServerConfig(first_frame_timeout=30)  # caps: 32 in all, 8 per address
    with ServerThread(config=config) as srv:
        silent = [socket.create_connection((srv.host, srv.port), timeout=5) for _ in range(32)]
        try:
            with Client(srv.host, srv.port, timeout=5) as c:  # at once, long before 30 s
                c.init(irb6)
                assert len(c.compute(JointRequest([Q0, Q0 + 0.01], [1.0]))) == 1001
            # the first 25 silent ones were closed without a word, the oldest first
            for s in silent[:25]:
                frames, closed = read_frames(s, timeout=2)
                assert closed and not frames
        finally:
            for s in silent:
                s.close()


def _stalled_reader(srv, irb6, seconds):
    """A raw connection that asks for a trajectory of ``seconds`` and never reads it."""
    s = socket.create_connection((srv.host, srv.port), timeout=5)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    s.sendall(P.encode(M.init_message(irb6, 1)))
    assert read_one(s).type == "READY"
    s.sendall(P.encode(M.compute_message(JointRequest([Q0, Q0 + 0.01], [seconds]), 2)))
    return s


def test_idle_connections_make_room_and_busy_ones_are_not_taken():
    """At the per-address cap a newcomer closes the longest-idle connection; when every
    connection is busy it is told so; a peer that stops reading is dropped."""
    irb6 = load("irb6")
    config = ServerConfig(max_connections_per_peer=2, write_timeout=1.0)
    with ServerThread(config=config) as srv:
        a = Client(srv.host, srv.port, timeout=5)
        b = Client(srv.host, srv.port, timeout=5)
        assert b.ping() > 0  # b is now the more recently active
        c = Client(srv.host, srv.port, timeout=5)  # closes a, the longest idle
        assert c.ping() > 0 and b.ping() > 0
        for x in (a, b, c):
            x.close()
        time.sleep(0.2)
        # two connections whose 20 MB replies are never read: busy while they send
        stalled = [_stalled_reader(srv, irb6, 120.0) for _ in range(2)]
        time.sleep(0.5)
        with pytest.raises(ServerUnavailable, match=r"from 127\.0\.0\.1 \(2 at once per "
                                                    r"address\), all of them computing") as info:
            Client(srv.host, srv.port, timeout=5)
        assert info.value.code == "busy"
        # after write_timeout without progress both are dropped and their slots free
        deadline = time.monotonic() + 10
        while True:
            try:
                Client(srv.host, srv.port, timeout=5).close()
                break
            except ServerUnavailable:
                assert time.monotonic() < deadline
                time.sleep(0.1)
        for s in stalled:
            s.settimeout(5)
            got = 0
            try:
                while True:
                    chunk = s.recv(1 << 20)
                    if not chunk:
                        break
                    got += len(chunk)
            except (ConnectionResetError, socket.timeout):
                pass
            assert got < 20_000_000  # dropped before its whole reply was sent
            s.close()


def test_the_command_line_sets_the_new_bounds():
    import argparse
    from robolang.server.cli import add_serve_arguments, config_from_args
    parser = add_serve_arguments(argparse.ArgumentParser())
    cfg = config_from_args(parser.parse_args(["--first-frame-timeout", "2.5",
                                              "--max-connections-per-peer", "3"]))
    assert (cfg.first_frame_timeout, cfg.max_connections_per_peer) == (2.5, 3)
    d = config_from_args(parser.parse_args([]))
    assert (d.first_frame_timeout, d.max_connections_per_peer) == (5.0, 8)
    for bad in ({"first_frame_timeout": 0}, {"max_connections_per_peer": 0}):
        with pytest.raises(ValueError):
            ServerConfig(**bad)
