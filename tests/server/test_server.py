"""A real compute-server process over a real socket.

Round trips agree with a local ``compute``; refusals arrive with their fields;
malformed, truncated, oversized and random frames get an ERROR or a closed
connection while other clients keep being served; 8 clients at once get their
own answers; a killed server gives ServerUnavailable within the timeout.
"""

import logging
import os
import signal
import socket
import struct
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from robolang.errors import (InputError, ModelError, MotionRefused, ProtocolError,
                             ServerUnavailable)
from robolang.motion import CartesianRequest, JointRequest, compute
from robolang.robot import load
from robolang.server import Client, ServerConfig, ServerThread, start_local_server
from robolang.server import protocol as P
from robolang.server.protocol import Message
from robolang.server.server import is_loopback

from .conftest import connect, read_frames, read_one

ROBOTS = ("irb6", "puma560", "stanford")


@pytest.fixture(scope="module")
def robots():
    return {name: load(name) for name in ROBOTS}


def joint_request(robot, fraction=0.3, seconds=2.0, dt=0.001):
    """A joint motion from home (IRB-6) or mid-limits by ``fraction`` of 0.5 rad (0.05 m) per joint."""
    q0 = robot.home() if hasattr(robot, "home") else robot.qlim.mean(axis=0)
    step = np.where(np.asarray(robot.sigma) == 1, 0.05, 0.5) * fraction
    sign = np.where(np.arange(robot.n) % 2 == 0, 1.0, -1.0)
    return JointRequest(np.array([q0, q0 + sign * step]), np.array([seconds]), dt=dt)


def assert_same(a, b, tol=1e-12):
    for name in ("t", "q", "qd", "qdd", "tau", "T"):
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None), name
        if x is not None:
            assert x.shape == y.shape, name
            np.testing.assert_allclose(x, y, rtol=tol, atol=tol, err_msg=name)


# --------------------------------------------------------------------------- basics

def test_default_is_loopback(server):
    assert ServerConfig().host == "127.0.0.1"
    assert server.host == "127.0.0.1"
    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.2")
    assert not is_loopback("example.com")


def test_non_loopback_listening_warns(monkeypatch, caplog):
    # bind loopback but make the server believe it is exposed: the warning must be logged
    import robolang.server.server as S
    monkeypatch.setattr(S, "is_loopback", lambda host: False)
    with caplog.at_level(logging.WARNING, logger="robolang.server"):
        with ServerThread() as st_:
            assert st_.port > 0
    assert any("not a loopback address" in r.message for r in caplog.records)


def test_hello_ping_and_clean_shutdown(server):
    with Client(server.host, server.port, timeout=5) as c:
        assert c.server_info["protocol"] == P.VERSION
        assert c.server_info["max_request_bytes"] == 1 * P.MIB
        assert 0 < c.ping() < 1.0
    s = connect(server)
    s.sendall(P.encode(Message("SHUTDOWN", 9)))
    frames, closed = read_frames(s)
    assert [(m.type, m.id) for m in frames] == [("BYE", 9)] and closed


def test_round_trip_matches_local_compute(server, robots):
    robot = robots["irb6"]
    req = joint_request(robot)
    with Client(server.host, server.port, timeout=10) as c:
        ready = c.init(robot)
        assert ready == {"n": robot.n, "names": list(robot.names)}
        remote = c.compute(req)
        assert 0 < c.last_compute_seconds < 5
    assert_same(remote, compute(robot, req))


def test_cartesian_round_trip(server, robots):
    robot = robots["puma560"]
    q0 = np.array([0.2, 0.8, -0.6, 0.1, 0.5, 0.2])
    T0 = robot.fkine(q0)
    T1 = T0.copy()
    T1[:3, 3] += [0.05, -0.04, 0.03]
    req = CartesianRequest(np.array([T0, T1]), np.array([1.0]), q0)
    with Client(server.host, server.port, timeout=10) as c:
        c.init(robot)
        remote = c.compute(req)
    assert_same(remote, compute(robot, req))


def test_refusal_reaches_the_client_with_its_fields(server, robots):
    robot = robots["puma560"]
    lo, hi = robot.qlim
    q0 = 0.5 * (lo + hi)
    q1 = q0.copy()
    q0[0], q1[0] = 0.9 * lo[0], 0.9 * hi[0]  # a 5 rad waist move ...
    req = JointRequest(np.array([q0, q1]), np.array([0.8]))  # ... far too fast
    with pytest.raises(MotionRefused) as local:
        compute(robot, req)
    with Client(server.host, server.port, timeout=20) as c:
        c.init(robot)
        with pytest.raises(MotionRefused) as remote:
            c.compute(req)
        assert c.ping() > 0  # the connection stays usable after a refusal
    a, b = local.value, remote.value
    assert b.message == a.message
    for name in ("kind", "time", "joint", "value", "limit", "min_time"):
        assert getattr(b, name) == getattr(a, name), name
    assert b.kind in ("velocity", "acceleration", "torque")


def test_out_of_workspace_refusal(server, robots):
    robot = robots["irb6"]
    q0 = robot.home()
    T0 = robot.fkine(q0)
    T1 = T0.copy()
    T1[:3, 3] += [3.0, 0.0, 0.0]  # 3 m further out: far beyond the arm's reach
    req = CartesianRequest(np.array([T0, T1]), np.array([2.0]), q0)
    with pytest.raises(MotionRefused) as local:
        compute(robot, req)
    with Client(server.host, server.port, timeout=10) as c:
        c.init(robot)
        with pytest.raises(MotionRefused) as remote:
            c.compute(req)
    assert remote.value.kind == local.value.kind == "reach"
    assert remote.value.time == local.value.time and 0 < remote.value.time < 2.0
    assert remote.value.message == local.value.message


def test_joint_limit_refusal(server, robots):
    robot = robots["stanford"]
    lo, hi = robot.qlim
    q0 = 0.5 * (lo + hi)
    q1 = q0.copy()
    q1[0] = hi[0] + 0.5  # beyond the limit
    req = JointRequest(np.array([q0, q1]), np.array([20.0]))
    with pytest.raises(MotionRefused) as local:
        compute(robot, req)
    with Client(server.host, server.port, timeout=10) as c:
        c.init(robot)
        with pytest.raises(MotionRefused) as remote:
            c.compute(req)
    assert (remote.value.kind, remote.value.joint, remote.value.message) == (
        local.value.kind, local.value.joint, local.value.message)


def test_usage_errors_keep_the_connection(server, robots):
    robot = robots["puma560"]
    with Client(server.host, server.port, timeout=5) as c:
        with pytest.raises(ProtocolError):
            c.compute(joint_request(robot))  # before init: refused locally
        # COMPUTE before INIT, on the wire
        s = connect(server)
        s.sendall(P.encode(Message("COMPUTE", 3, {"dt": 0.001, "tacc": 0.2},
                                   {"points": np.zeros((2, 6)), "times": np.ones(1)}, "joint")))
        reply = read_one(s)
        assert (reply.type, reply.id, reply.params["code"]) == ("ERROR", 3, "not-initialised")
        s.sendall(P.encode(Message("PING", 4)))
        assert read_one(s).type == "PONG"
        s.close()
        c.init(robot)
        wrong_n = JointRequest(np.zeros((2, 5)), np.ones(1))
        with pytest.raises(InputError):
            c.compute(wrong_n)
        bad_robot = Message("INIT", 5, {"kind": "dh"}, {"dyn": np.zeros((2, 7))})
        s = connect(server)
        s.sendall(P.encode(bad_robot))
        reply = read_one(s)
        assert (reply.type, reply.params["code"]) == ("ERROR", "bad-robot")
        s.close()
        unknown_kind = Message("COMPUTE", 6, {}, {}, "teleport")
        c._sock.sendall(P.encode(unknown_kind))
        reply = read_one(c._sock)
        assert (reply.type, reply.params["code"]) == ("ERROR", "bad-request")
        # a joint motion of one point and no segment, and a tacc of JSON true (they were
        # an internal error and the number 1)
        for params, arrays in (({"tacc": 0.2, "dt": 0.001},
                                {"points": np.zeros((1, 5)), "times": np.zeros(0)}),
                               ({"tacc": True, "dt": 0.001},
                                {"points": np.zeros((2, 5)), "times": np.ones(1)})):
            c._sock.sendall(P.encode(Message("COMPUTE", 7, params, arrays, "joint")))
            reply = read_one(c._sock)
            assert (reply.type, reply.params["code"]) == ("ERROR", "bad-request"), reply.params
        assert_same(c.compute(joint_request(robot)), compute(robot, joint_request(robot)))


def test_bad_robot_raises_model_error(server):
    class Fake:
        n, names = 2, ("a", "b")

        def to_arrays(self):
            return {"kind": "dh"}, {"dyn": np.zeros((2, 3))}
    with Client(server.host, server.port, timeout=5) as c:
        with pytest.raises(ModelError):
            c.init(Fake())
        assert c.ping() > 0


# --------------------------------------------------------------------------- hostile frames

def _good_header(**kw):
    import json
    return json.dumps({"type": "PING", "id": 1, **kw}).encode()


def _frame(header, payload=b"", *, magic=b"RBLG", version=P.VERSION, flags=0, hlen=None,
           plen=None):
    return struct.pack("<4sHHII", magic, version, flags,
                       len(header) if hlen is None else hlen,
                       len(payload) if plen is None else plen) + header + payload


FATAL = [  # (name, bytes, expected code): the server answers ERROR and closes
    ("http", b"GET / HTTP/1.1\r\nHost: x\r\n\r\n", "bad-magic"),
    ("version", _frame(_good_header(), version=7), "bad-version"),
    ("flags", _frame(_good_header(), flags=3), "bad-flags"),
    ("huge header", _frame(b"{}", hlen=2 ** 31), "too-large"),
    ("huge payload", _frame(_good_header(), plen=2 ** 30), "too-large"),
    ("oversized request", _frame(_good_header(), plen=1 * P.MIB + 8), "too-large"),
]
RECOVERABLE = [  # answered with ERROR; the same connection then answers a PING
    ("not json", _frame(b"{oops"), "bad-header"),
    ("not utf-8", _frame(b"\xff\xfe\xfd"), "bad-header"),
    ("array", _frame(b"[]"), "bad-header"),
    ("unknown type", _frame(_good_header(type="EXEC")), "bad-type"),
    ("reply type", _frame(_good_header(type="TRAJECTORY")), "bad-type"),
    ("extra key", _frame(_good_header(code="x")), "bad-header"),
    ("size mismatch", _frame(_good_header(arrays=[{"name": "a", "dtype": "<f8", "shape": [3]}]),
                             b"\0" * 16), "bad-array"),
    ("nan", _frame(_good_header(arrays=[{"name": "a", "dtype": "<f8", "shape": [1]}]),
                   struct.pack("<d", float("nan"))), "bad-array"),
    ("pickle dtype", _frame(_good_header(arrays=[{"name": "a", "dtype": "|O", "shape": [1]}]),
                            b"\x80\x04N."), "bad-array"),
    ("deep json", _frame(b"[" * 20000 + b"]" * 20000), "bad-header"),
    ("compute garbage", _frame(_good_header(type="COMPUTE", kind="joint",
                                            params={"dt": "fast"})), None),
]


@pytest.fixture(scope="module")
def bystander(server, robots):
    """A client in the middle of a session that must keep being served throughout."""
    c = Client(server.host, server.port, timeout=10)
    c.init(robots["puma560"])
    yield c
    c.close()


def _bystander_ok(bystander, robots):
    req = joint_request(robots["puma560"], fraction=0.2, seconds=1.0)
    assert_same(bystander.compute(req), compute(robots["puma560"], req))


@pytest.mark.parametrize("name, data, code", FATAL, ids=[f[0] for f in FATAL])
def test_fatal_frames_get_error_and_close(server, bystander, robots, name, data, code):
    s = connect(server)
    s.sendall(data)
    frames, closed = read_frames(s)
    assert closed
    assert [(m.type, m.params["code"]) for m in frames] == [("ERROR", code)]
    assert frames[0].id is None
    _bystander_ok(bystander, robots)


@pytest.mark.parametrize("name, data, code", RECOVERABLE, ids=[f[0] for f in RECOVERABLE])
def test_recoverable_frames_get_error_and_continue(server, bystander, robots, name, data, code):
    s = connect(server)
    s.sendall(data)
    reply = read_one(s)
    assert reply.type == "ERROR"
    if code is not None:
        assert reply.params["code"] == code
    s.sendall(P.encode(Message("PING", 77)))
    pong = read_one(s)
    assert (pong.type, pong.id) == ("PONG", 77)
    s.close()
    _bystander_ok(bystander, robots)


def test_truncated_frames_close_the_connection(server, bystander, robots):
    full = P.encode(Message("COMPUTE", 1, {"dt": 0.001}, {"points": np.zeros((2, 6))}, "joint"))
    for cut in (3, 16, 20, len(full) - 5):
        s = connect(server)
        s.sendall(full[:cut])
        s.shutdown(socket.SHUT_WR)  # the peer goes away inside the frame
        frames, closed = read_frames(s)
        assert closed
        assert all(m.type == "ERROR" for m in frames)
        s.close()
    _bystander_ok(bystander, robots)


def test_stalled_frame_times_out(server, bystander, robots):
    full = P.encode(Message("PING", 1, {}, {"a": np.zeros(100)}))
    s = connect(server)
    s.sendall(full[:40])  # and then nothing: the server's frame timeout is 0.5 s
    start = time.monotonic()
    frames, closed = read_frames(s, timeout=5)
    assert closed and time.monotonic() - start < 3.0
    assert [(m.type, m.params["code"]) for m in frames] == [("ERROR", "timeout")]
    _bystander_ok(bystander, robots)


_prefix = struct.pack("<4sHH", b"RBLG", P.VERSION, 0)


@settings(max_examples=40, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.one_of(st.binary(min_size=1, max_size=300),
                 st.binary(max_size=300).map(lambda b: _prefix + b),
                 st.tuples(st.integers(0, 300), st.integers(0, 300), st.binary(max_size=300))
                 .map(lambda t: _prefix + struct.pack("<II", t[0], t[1]) + t[2])))
def test_random_frames_get_error_or_close(server, bystander, robots, data):
    s = connect(server)
    try:
        s.sendall(data)
        s.shutdown(socket.SHUT_WR)
    except OSError:
        pass  # the server may already have closed on a fatal prefix
    frames, closed = read_frames(s, timeout=5)  # every reply must be a valid frame
    s.close()
    assert closed
    assert all(m.type in ("ERROR", "PONG", "HELLO", "BYE") for m in frames)
    assert bystander.ping() < 1.0


# --------------------------------------------------------------------------- concurrency

def test_eight_clients_at_once_get_their_own_answers(server, robots):
    names = [ROBOTS[i % 3] for i in range(8)]
    requests = [joint_request(robots[n], fraction=0.1 + 0.1 * i, seconds=1.0 + 0.25 * i)
                for i, n in enumerate(names)]
    expected = [compute(robots[n], r) for n, r in zip(names, requests)]
    barrier = threading.Barrier(8)
    results, errors = [None] * 8, []

    def work(i):
        try:
            with Client(server.host, server.port, timeout=20) as c:
                c.init(robots[names[i]])
                barrier.wait(10)
                out = []
                for _ in range(2):  # twice each, interleaved with the others
                    out.append(c.compute(requests[i]))
                results[i] = out
        except BaseException as exc:  # report in the main thread
            errors.append((i, exc))

    threads = [threading.Thread(target=work, args=(i,)) for i in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    assert not errors, errors
    for i in range(8):
        for traj in results[i]:
            assert traj.n == robots[names[i]].n
            assert_same(traj, expected[i])


def test_long_computation_does_not_block_other_clients(server, robots):
    robot = robots["puma560"]
    q0 = np.array([0.2, 0.8, -0.6, 0.1, 0.5, 0.2])
    T0 = robot.fkine(q0)
    T1 = T0.copy()
    T1[:3, 3] += [0.05, -0.04, 0.03]
    # 80 s of Cartesian motion: long enough (≈ 0.5–1 s here) that a blocked server would show
    slow = CartesianRequest(np.array([T0, T1]), np.array([80.0]), q0)
    done = threading.Event()
    box = {}

    def busy():
        with Client(server.host, server.port, timeout=60) as c:
            c.init(robot)
            t = time.perf_counter()
            c.compute(slow)
            box["compute"] = time.perf_counter() - t
        done.set()

    threading.Thread(target=busy).start()
    pings = []
    with Client(server.host, server.port, timeout=5) as c:
        time.sleep(0.1)
        while not done.is_set():
            pings.append(c.ping())
            time.sleep(0.02)
    done.wait(60)
    # had the computation blocked the server's I/O, a ping would wait for most of it
    assert box["compute"] > 0.2 and len(pings) >= 5
    assert max(pings) < 0.3 * box["compute"], (max(pings), box)
    assert np.median(pings) < 0.1, (np.median(pings), box)


# --------------------------------------------------------------------------- failures, timeouts

def test_killed_server_gives_server_unavailable_fast(robots):
    proc, host, port = start_local_server(timeout=30)
    robot = robots["puma560"]
    c = Client(host, port, timeout=2.0)
    c.init(robot)
    req = joint_request(robot)
    c.compute(req)
    proc.kill()
    start = time.monotonic()
    with pytest.raises(ServerUnavailable):
        c.compute(req)
    with pytest.raises(ServerUnavailable):
        c.ping()
    assert time.monotonic() - start < 2.0
    c.close()  # never raises on a dead server


def test_killed_during_computation(robots):
    proc, host, port = start_local_server(timeout=30)
    robot = robots["puma560"]
    q0 = np.array([0.2, 0.8, -0.6, 0.1, 0.5, 0.2])
    T0 = robot.fkine(q0)
    T1 = T0.copy()
    T1[:3, 3] += [0.05, -0.04, 0.03]
    slow = CartesianRequest(np.array([T0, T1, T0, T1, T0]), np.array([20.0] * 4), q0)
    with Client(host, port, timeout=3.0) as c:
        c.init(robot)
        threading.Timer(0.15, proc.kill).start()
        start = time.monotonic()
        with pytest.raises(ServerUnavailable):
            c.compute(slow)
        assert time.monotonic() - start < 3.0


def test_silent_server_times_out():
    lst = socket.create_server(("127.0.0.1", 0))  # accepts (backlog) but never answers
    try:
        start = time.monotonic()
        with pytest.raises(ServerUnavailable):
            Client("127.0.0.1", lst.getsockname()[1], timeout=0.5)
        assert time.monotonic() - start < 1.5
    finally:
        lst.close()


def test_no_server_is_unavailable():
    s = socket.create_server(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    with pytest.raises(ServerUnavailable):
        Client("127.0.0.1", port, timeout=1.0)


@pytest.mark.parametrize("garbage", [b"HTTP/1.1 200 OK\r\n\r\n" * 3,
                                     _frame(b'{"type":"PONG","id":1}', version=9)[:20] + b"x" * 8,
                                     _frame(b'{"type":"COMPUTE","id":1}')])
def test_garbage_reply_is_protocol_error(garbage):
    lst = socket.create_server(("127.0.0.1", 0))

    def fake():
        conn, _ = lst.accept()
        conn.settimeout(5)
        conn.recv(65536)
        conn.sendall(garbage)
        try:
            conn.recv(65536)  # until the client hangs up
        except OSError:
            pass
        conn.close()
    t = threading.Thread(target=fake)
    t.start()
    try:
        with pytest.raises(ProtocolError):
            Client("127.0.0.1", lst.getsockname()[1], timeout=2.0)
    finally:
        t.join()
        lst.close()


def test_idle_connection_closed_and_client_reconnects(robots):
    proc, host, port = start_local_server(timeout=30, args=("--idle-timeout", "0.3"))
    try:
        robot = robots["stanford"]
        req = joint_request(robot)
        raw = socket.create_connection((host, port), timeout=5)
        frames, closed = read_frames(raw, timeout=3)
        raw.close()
        assert closed and not frames  # an idle connection is closed without a word
        with Client(host, port, timeout=5) as c:
            c.init(robot)
            time.sleep(0.8)  # the server closes the idle connection
            assert_same(c.compute(req), compute(robot, req))  # reconnect + INIT again
    finally:
        assert proc.stop() == 0


def test_compute_timeout_on_the_server(robots):
    proc, host, port = start_local_server(timeout=30, args=("--compute-timeout", "0.001"))
    try:
        with Client(host, port, timeout=5) as c:
            robot = robots["puma560"]
            try:
                c.init(robot)  # a warm job may build the robot within 1 ms
            except ServerUnavailable as exc:
                assert exc.code == "timeout"
                return
            q = np.zeros(robot.n)
            with pytest.raises(ServerUnavailable) as info:  # 30,001 samples cannot take 1 ms
                c.compute(JointRequest([q, q + 0.1], [30.0]))
            assert info.value.code == "timeout"
    finally:
        proc.stop()


def test_oversized_request_refused_before_sending(server, robots):
    robot = robots["puma560"]
    # 1.6 MB > the 1 MiB request limit, 150,001 samples: the request is too big, not the reply
    huge = JointRequest(np.zeros((30001, 6)), np.full(30000, 0.05), tacc=0.01, dt=0.01)
    with Client(server.host, server.port, timeout=5) as c:
        c.init(robot)
        with pytest.raises(InputError, match="use fewer via points") as info:
            c.compute(huge)  # the motion's fault, not the link's: no ProtocolError
        assert info.value.code == "too-large"
        assert c.connected and c.ping() > 0


def test_child_dies_with_its_parent():
    code = ("import sys, time\n"
            "from robolang.server import start_local_server\n"
            "proc, host, port = start_local_server(timeout=30)\n"
            "print(proc.pid, flush=True)\n"
            "time.sleep(60)\n")
    parent = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE,
                              cwd=os.path.dirname(os.path.dirname(os.path.dirname(__file__))))
    try:
        child = int(parent.stdout.readline())
        assert _alive(child)
        parent.send_signal(signal.SIGKILL)  # no atexit, no cleanup: only the stdin pipe closes
        parent.wait(5)
        deadline = time.monotonic() + 5
        while _alive(child) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not _alive(child)
    finally:
        parent.kill()
        parent.wait(5)
        parent.stdout.close()


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie (exited, not yet reaped by init) counts as dead
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split()[2] != "Z"
    except FileNotFoundError:
        return False


def test_stop_is_clean_and_quick():
    proc, host, port = start_local_server(timeout=30)
    start = time.monotonic()
    assert proc.stop() == 0
    assert time.monotonic() - start < 3.0 and not proc.alive()
    with pytest.raises(ServerUnavailable):
        Client(host, port, timeout=1.0)


def test_at_the_global_cap_the_idle_connection_makes_room(robots):
    with ServerThread(config=ServerConfig(max_connections=1)) as srv:
        with Client(srv.host, srv.port, timeout=5) as first:
            first.init(robots["irb6"])
            with Client(srv.host, srv.port, timeout=5) as second:  # closes the idle first
                assert second.ping() > 0
                # the first finds its connection closed and reconnects (closing second's)
                assert len(first.compute(joint_request(robots["irb6"]))) > 1
                assert second.ping() > 0


def test_command_line_rejects_bad_settings(capsys):
    from robolang.server import main
    assert main(["--port", "70000"]) == 2
    assert "port" in capsys.readouterr().err
    assert main(["--max-request-mib", "0"]) == 2


def test_frozen_server_times_out_and_recovers(robots):
    proc, host, port = start_local_server(timeout=30)
    robot = robots["irb6"]
    req = joint_request(robot)
    try:
        # INIT may wait for the worker's start-up (its imports) on a loaded machine; the
        # timeout under test is the COMPUTE's
        with Client(host, port, timeout=30.0, compute_timeout=1.0) as c:
            c.init(robot)
            os.kill(proc.pid, signal.SIGSTOP)  # the server stops answering
            try:
                start = time.monotonic()
                with pytest.raises(ServerUnavailable):
                    c.compute(req)
                assert 0.9 < time.monotonic() - start < 2.0
            finally:
                os.kill(proc.pid, signal.SIGCONT)
            assert_same(c.compute(req), compute(robot, req))  # a fresh connection
    finally:
        assert proc.stop() == 0


@pytest.mark.parametrize("text, address", [("127.0.0.1:7000", ("127.0.0.1", 7000)),
                                           (":7001", ("127.0.0.1", 7001)),
                                           ("7002", ("127.0.0.1", 7002)),
                                           ("[::1]:7003", ("::1", 7003)),
                                           ("robot-host:80", ("robot-host", 80))])
def test_parse_address(text, address):
    from robolang.server import parse_address
    assert parse_address(text) == address


@pytest.mark.parametrize("text", ["", "host", "host:", "host:0", "host:70000", "::1:80",
                                  "h:8x"])
def test_parse_address_rejects(text):
    from robolang.server import parse_address
    with pytest.raises(InputError):
        parse_address(text)


def test_one_address_parser_for_the_command_line_the_controller_and_the_client():
    """--server, Controller(server=) and the client used three parsers that accepted
    different inputs; now they are one."""
    import argparse
    from robolang import app
    from robolang.control import precompute
    from robolang.server import parse_address
    assert precompute.parse_address is parse_address
    assert app._server_arg("7002") == "127.0.0.1:7002"
    assert app._server_arg(":7001") == "127.0.0.1:7001"
    assert app._server_arg("[::1]:7003") == "[::1]:7003"
    assert parse_address(app._server_arg("[::1]:7003")) == ("::1", 7003)
    for bad in ("a b:80", "[::1:80", "h:٨٠", "h:0"):
        with pytest.raises(argparse.ArgumentTypeError):
            app._server_arg(bad)
        with pytest.raises(InputError):
            parse_address(bad)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_robolang_serve_command_announces_and_stops_on_signal(sig):
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    p = subprocess.Popen([sys.executable, "-m", "robolang", "serve", "--port", "0"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=root, text=True)
    try:
        line = p.stdout.readline()
        assert line.startswith("robolang compute server listening on 127.0.0.1:")
        port = int(line.rsplit(":", 1)[1])
        with Client("127.0.0.1", port, timeout=5) as c:
            assert c.ping() > 0
        p.send_signal(sig)
        assert p.wait(5) == 0
    finally:
        p.kill()
        p.communicate()


def test_large_request_frame_is_read_whole(server):
    # just under the fixture's 1 MiB request limit: far more than one socket buffer
    big = np.random.default_rng(0).standard_normal(P.MIB // 8 - 64)
    s = connect(server)
    for rid in (1, 2):
        s.sendall(P.encode(Message("PING", rid, {}, {"blob": big})))
        reply = read_one(s)
        assert (reply.type, reply.id) == ("PONG", rid)
    s.close()


def test_a_child_that_cannot_start_is_reported_with_its_stderr():
    start = time.monotonic()
    with pytest.raises(ServerUnavailable) as info:
        start_local_server(timeout=30, args=("--max-request-mib", "0"))
    assert time.monotonic() - start < 10
    assert "max_request_bytes" in str(info.value) and "exit code 2" in str(info.value)


_FIELDS = {"joint": ("points", "times", "tacc", "dt"),
           "cartesian": ("poses", "times", "q0", "tacc", "dt", "tol", "ik_step"),
           "circular": ("poses", "time", "q0", "tacc", "dt", "tol", "ik_step")}
_small = st.floats(-4.0, 4.0, allow_nan=False)
_shapes = st.lists(st.integers(0, 4), min_size=0, max_size=3).map(tuple)


@st.composite
def compute_frames(draw):
    """COMPUTE messages with real field names but random shapes, values and omissions."""
    kind = draw(st.sampled_from(sorted(_FIELDS) + ["teleport"]))
    names = _FIELDS.get(kind, ("points",))
    params, arrays = {}, {}
    for name in names:
        how = draw(st.sampled_from(["scalar", "array", "missing"]))
        if how == "scalar":
            params[name] = draw(st.one_of(_small, st.floats(0.001, 0.5),
                                          st.sampled_from([0.0, -1.0, 1e300])))
        elif how == "array":
            shape = draw(st.one_of(_shapes, st.just((2, 6)), st.just((1,)),
                                   st.just((2, 4, 4)), st.just((3, 4, 4)), st.just((6,))))
            arrays[name] = draw(st.just(np.full(shape, draw(_small))))
    return Message("COMPUTE", 5, params, arrays, kind)


@pytest.fixture(scope="module")
def raw_session(server, robots):
    """A raw socket with an initialised session (PUMA 560)."""
    from robolang.server import messages as M
    sock = socket.create_connection((server.host, server.port), timeout=10)
    sock.sendall(P.encode(M.init_message(robots["puma560"], 1)))
    assert read_one(sock).type == "READY"
    yield sock
    sock.close()


@settings(max_examples=25, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(message=compute_frames())
def test_random_compute_requests_get_an_answer_never_an_internal_error(raw_session, message):
    sock = raw_session
    sock.sendall(P.encode(message))
    reply = read_one(sock, timeout=20)
    assert reply.id == 5
    assert reply.type in ("TRAJECTORY", "REFUSED", "ERROR")
    if reply.type == "ERROR":
        assert reply.params["code"] in ("bad-request", "unreachable"), reply.params
