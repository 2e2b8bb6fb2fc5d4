"""A scripted misbehaving compute server on loopback, for fault-injection tests.

It speaks the protocol (docs/protocol.md) well enough to be taken for a robolang server —
HELLO, INIT → READY, SHUTDOWN → BYE — and answers the k-th COMPUTE it receives (counted
over all its connections) as ``script[k]`` says, correctly (``"good"``: the trajectory of
``robolang.motion.compute``, as the real server sends it) once the script runs out.
"""

from __future__ import annotations

import json
import socket
import struct
import threading
import time

import numpy as np

from robolang.errors import MotionRefused
from robolang.motion import compute
from robolang.server import messages as M
from robolang.server import protocol as P

#: What a faulty COMPUTE answer can be.
BEHAVIOURS = ("absurd", "truncated", "silent", "slow", "wrong-shape", "garbage")
#: A plan request (``JPOS … AVOID``) can also be answered with a well-formed trajectory that
#: ignores the scene: the direct joint move from start to goal.
FORGED = "forged"


def _frame(header: dict, payload: bytes = b"") -> bytes:
    h = json.dumps(header).encode()
    return P.PREFIX.pack(P.MAGIC, P.VERSION, 0, len(h), len(payload)) + h + payload


class FaultServer:
    """Serve on a free loopback port in background threads until :meth:`close`."""

    def __init__(self, script=()):
        self.script = list(script)
        self.computes = 0
        self.connections = 0
        self._lock = threading.Lock()
        self._closed = threading.Event()
        self._sock = socket.create_server(("127.0.0.1", 0))
        self._sock.settimeout(0.2)
        self.port = self._sock.getsockname()[1]
        self.address = f"127.0.0.1:{self.port}"
        self._threads = [threading.Thread(target=self._accept, daemon=True)]
        self._threads[0].start()

    def _accept(self):
        while not self._closed.is_set():
            try:
                conn, _ = self._sock.accept()
            except (socket.timeout, OSError):
                continue
            with self._lock:
                self.connections += 1
            t = threading.Thread(target=self._serve, args=(conn,), daemon=True)
            self._threads.append(t)
            t.start()

    def _recv(self, conn, n):
        buf = b""
        while len(buf) < n:
            if self._closed.is_set():
                raise EOFError
            try:
                chunk = conn.recv(n - len(buf))
            except socket.timeout:
                continue
            if not chunk:
                raise EOFError
            buf += chunk
        return buf

    def _serve(self, conn):
        conn.settimeout(0.2)
        robot = None
        try:
            while not self._closed.is_set():
                prefix = self._recv(conn, P.PREFIX_SIZE)
                _, _, _, hlen, plen = struct.unpack("<4sHHII", prefix)
                body = self._recv(conn, hlen + plen)
                msg = P.decode(prefix + body, P.Limits(allow_inf=True))
                if msg.type == "HELLO":
                    conn.sendall(P.encode(P.Message("HELLO", msg.id, {
                        "server": "robolang", "version": "test", "protocol": P.VERSION,
                        "max_request_bytes": 16 * P.MIB, "max_reply_bytes": 64 * P.MIB})))
                elif msg.type == "INIT":
                    robot = M.robot_from_message(msg)
                    conn.sendall(P.encode(P.Message("READY", msg.id, M.robot_summary(robot))))
                elif msg.type == "PING":
                    conn.sendall(P.encode(P.Message("PONG", msg.id)))
                elif msg.type == "SHUTDOWN":
                    conn.sendall(P.encode(P.Message("BYE", msg.id)))
                    return
                elif msg.type == "COMPUTE":
                    with self._lock:
                        k = self.computes
                        self.computes += 1
                    how = self.script[k] if k < len(self.script) else "good"
                    if not self._answer(conn, robot, msg, how):
                        return
        except (EOFError, OSError):
            pass
        finally:
            conn.close()

    def _answer(self, conn, robot, msg, how) -> bool:
        """Send the answer ``how``; False when the connection is to be closed."""
        rid = msg.id
        if how == "absurd":  # docs/security.md §2: an empty array of absurd shape, P = 0
            conn.sendall(_frame({"type": "TRAJECTORY", "id": rid, "arrays": [
                {"name": "t", "dtype": "<f8", "shape": [0, 2 ** 32 - 1, 2 ** 32 - 1,
                                                        2 ** 32 - 1]}]}))
            return True
        if how == "garbage":
            conn.sendall(b"HTTP/1.1 200 OK\r\n\r\n" + b"\xff" * 64)
            return True
        if msg.kind == M.PLAN_KIND:
            good = self._plan(robot, msg, how)
            if how in ("good", FORGED):
                conn.sendall(good)
                return True
            how = {"wrong-shape": "garbage"}.get(how, how)
        else:
            try:
                good = P.encode(M.trajectory_message(
                    compute(robot, M.request_from_message(msg), poses=False), rid))
            except MotionRefused as exc:
                good = P.encode(M.refused_message(exc, rid))
        if how == "good":
            conn.sendall(good)
            return True
        if how == "truncated":
            conn.sendall(good[: len(good) // 2])
            return False
        if how == "wrong-shape":  # a consistent frame whose q has one joint too few
            t = compute(robot, M.request_from_message(msg), poses=False)
            arrays = {"t": t.t, "q": t.q[:, :-1], "qd": t.qd, "qdd": t.qdd, "tau": t.tau}
            conn.sendall(P.encode(P.Message("TRAJECTORY", rid, {}, arrays)))
            return True
        if how == "silent":
            while not self._closed.is_set():
                try:
                    if not conn.recv(1):
                        return False
                except socket.timeout:
                    pass
            return False
        if how == "slow":  # one byte per second
            for i in range(len(good)):
                if self._closed.wait(1.0):
                    return False
                conn.sendall(good[i:i + 1])
            return True
        raise ValueError(how)

    @staticmethod
    def _plan(robot, msg, how) -> bytes:
        """The answer to a plan request: the real plan (as the server's job plans it), or
        (``forged``) the direct joint move, well formed, through whatever is in the way."""
        from robolang.motion import JointRequest, with_dynamics
        from robolang.scene import World, robot_collision_model
        from robolang.scene.plan import plan_motion
        r = M.plan_request_from_message(msg, robot.n, max_budget=10.0)
        if how == FORGED:
            traj = compute(robot, JointRequest(np.array([r["q0"], r["q1"]]), np.array([3.0]),
                                               dt=r["dt"]), poses=False)
            return P.encode(M.plan_reply(with_dynamics(robot, traj), [r["q0"], r["q1"]],
                                         msg.id))
        world = World(robot_collision_model(robot, grip=r["grip"]), r["scene"])
        try:
            traj, p = plan_motion(robot, world, r["q0"], r["q1"], t=r["time"],
                                  speed=r["speed"], dt=r["dt"], seed=r["seed"],
                                  budget_s=r["budget"])
        except MotionRefused as exc:
            return P.encode(M.refused_message(exc, msg.id))
        return P.encode(M.plan_reply(traj, p.waypoints, msg.id))

    def close(self):
        self._closed.set()
        self._sock.close()
        for t in self._threads:
            t.join(5)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
