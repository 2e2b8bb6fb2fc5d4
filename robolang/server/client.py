"""The compute-server client: a blocking socket with a deadline on every call.

Failure modes are crisp so that a controller can fall back to its own profiles:

- :class:`~robolang.errors.MotionRefused` — the server computed the motion and its
  check refused it (fields kind, time, joint, value, limit, min_time);
- :class:`~robolang.errors.UnreachableError`, :class:`~robolang.errors.InputError`,
  :class:`~robolang.errors.ModelError` — the request or robot was invalid (InputError
  also for a motion whose trajectory would exceed the reply limit, or a request larger
  than the server accepts: a refusal of that motion, the connection stays up);
- :class:`~robolang.errors.ServerUnavailable` — no connection, the server closed it,
  or no complete reply within ``timeout`` (never a longer wait);
- :class:`~robolang.errors.ProtocolError` — the server sent something that is not a
  valid reply (or reported a protocol error of ours).

After ServerUnavailable or ProtocolError the connection is dropped; the next call
reconnects (and re-sends INIT) once, so a restarted server or one that closed an
idle connection is picked up transparently.
"""

from __future__ import annotations

import itertools
import socket
import threading
import time

from ..errors import InputError, ProtocolError, RobolangError, ServerUnavailable
from . import messages as M
from . import protocol as P
from .protocol import Message


def parse_address(text, default_host: str = "127.0.0.1") -> tuple[str, int]:
    """Split ``"HOST:PORT"``, ``"[IPv6]:PORT"``, ``":PORT"`` or ``"PORT"`` (the last two on
    ``default_host``, loopback) into ``(host, port)``.

    The one parser of server addresses (``--server``, ``Controller(server=)``).

    Raises
    ------
    InputError
        When the text is not an address with a port in 1..65535 (an IPv6 host needs its
        brackets; a host is a name or address without spaces).
    """
    from ..errors import InputError
    s = str(text).strip() if isinstance(text, str) else None
    bad = InputError(f"not a server address {text!r}: expected HOST:PORT, e.g. 127.0.0.1:7000")
    if not s:
        raise bad
    host, sep, port = s.rpartition(":")
    if not sep:
        host, port = "", s
    bracketed = host.startswith("[") and host.endswith("]")
    if bracketed:
        host = host[1:-1]
    if (not port.isascii() or not port.isdigit() or not 0 < int(port) < 65536
            or (":" in host and not bracketed) or any(c.isspace() or c in "[]/" for c in host)
            or (not host and bracketed)):
        raise bad
    return host or default_host, int(port)


class Client:
    """A connection to a compute server.

    Parameters
    ----------
    host, port : str, int
        The server's address.
    timeout : float
        Seconds allowed for connecting and for every request's complete reply.
    compute_timeout : float, optional
        Seconds allowed for a COMPUTE reply (defaults to ``timeout``).
    max_reply_bytes : int
        Largest reply payload accepted (64 MiB).
    reconnect : bool
        Reconnect (and re-send INIT) once when the connection turns out closed.

    Raises
    ------
    ServerUnavailable
        When the server cannot be reached or does not greet in time.
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 0, *, timeout: float = 10.0,
                 compute_timeout: float | None = None, max_reply_bytes: int = 64 * P.MIB,
                 reconnect: bool = True):
        if not (isinstance(timeout, (int, float)) and timeout > 0):
            raise InputError(f"timeout must be a positive number of seconds, got {timeout!r}")
        self.host, self.port = host, int(port)
        self.timeout = float(timeout)
        self.compute_timeout = float(compute_timeout if compute_timeout is not None else timeout)
        self.limits = P.Limits(max_payload_bytes=max_reply_bytes, allow_inf=False)
        self.reconnect = reconnect
        self.robot = None
        self.server_info: dict = {}
        #: seconds the server spent computing the last trajectory (None if unknown)
        self.last_compute_seconds: float | None = None
        self._sock: socket.socket | None = None
        self._ids = itertools.count(1)
        self._lock = threading.RLock()
        self._closed = False
        self._connect()

    # ------------------------------------------------------------------ public API
    def init(self, robot) -> dict:
        """Initialise the server's generator with ``robot`` (INIT → READY).

        Returns the READY parameters ``{"n": ..., "names": [...]}``.
        """
        with self._lock:
            self._check_open()
            reply = self._call_reconnecting(lambda rid: M.init_message(robot, rid), {"READY"},
                                            self.timeout, reinit=False)
            self.robot = robot
            return dict(reply.params)

    def compute(self, request):
        """Compute ``request`` on the server; return a :class:`robolang.motion.Trajectory`.

        Raises
        ------
        MotionRefused
            The server's check refused the motion.
        InputError
            The request is invalid (ERROR ``bad-request``), its trajectory would have more
            samples than a reply may hold (refused by the server before computing, or here
            against this client's ``max_reply_bytes``), or it is larger than the server
            accepts. The connection stays usable.
        UnreachableError
            A pose of the request is out of reach.
        ServerUnavailable
            No complete answer within ``compute_timeout`` or the server is gone.
        ProtocolError
            An invalid reply, or ``init`` was not called.
        """
        with self._lock:
            self._check_open()
            if self.robot is None:
                raise P.protocol_error(P.E_NOT_INITIALISED, "call init(robot) before compute()")
            self._check_reply_fits(request)
            reply = self._call_reconnecting(lambda rid: M.compute_message(request, rid),
                                            {"TRAJECTORY", "REFUSED"}, self.compute_timeout)
            self.last_compute_seconds = None
            if reply.type == "REFUSED":
                raise M.refusal_from_message(reply)
            seconds = reply.params.get(M.INFO_PREFIX + "compute_s")
            if isinstance(seconds, (int, float)) and not isinstance(seconds, bool):
                self.last_compute_seconds = float(seconds)
            try:
                return M.trajectory_from_message(reply, self.robot)
            except ProtocolError:
                self._drop()
                raise

    def plan(self, q_start, q_goal, scene, *, t=None, speed: float = 100.0, dt: float = 0.001,
             grip: float = 0.0, seed: int = 0, budget: float = 1.0, collision=None):
        """Plan ``JPOS … AVOID`` on the server: from ``q_start`` to ``q_goal`` (DH, (n,)) in
        ``scene`` (:class:`robolang.scene.Scene`), with the gripper at ``grip``, OMPL's seed
        ``seed`` and a planning budget of ``budget`` s (the server may cut it); timed in
        ``t`` s, or (None) in the shortest timing scaled by ``100 / speed``; sampled every
        ``dt`` s (docs/protocol.md §3, "Planned motions"). ``collision``: the robot's
        :class:`robolang.scene.CollisionModel`, sent as shapes for a robot without a DH
        table (the server builds a DH robot's itself).

        The answer is waited for ``compute_timeout + budget`` seconds.

        Returns
        -------
        (robolang.motion.Trajectory, ndarray (k, n))
            The trajectory (tool poses derived here from ``q``) and the planner's waypoints.

        Raises
        ------
        robolang.scene.PlanRefused
            Start or goal in collision or outside the limits, no path within the budget,
            no planner on the server (``reason`` says which).
        MotionRefused
            The time ``t`` is too short for the planned path (``min_time``), or its check.
        InputError, ServerUnavailable, ProtocolError
            As :meth:`compute`.
        """
        with self._lock:
            self._check_open()
            if self.robot is None:
                raise P.protocol_error(P.E_NOT_INITIALISED, "call init(robot) before plan()")
            wait = self.compute_timeout + max(0.0, float(budget))
            reply = self._call_reconnecting(
                lambda rid: M.plan_message(q_start, q_goal, scene, rid, t=t, speed=speed,
                                           dt=dt, grip=grip, seed=seed, budget=budget,
                                           collision=collision),
                {"TRAJECTORY", "REFUSED"}, wait)
            self.last_compute_seconds = None
            if reply.type == "REFUSED":
                raise M.plan_refusal_from_message(reply)
            seconds = reply.params.get(M.INFO_PREFIX + "compute_s")
            if isinstance(seconds, (int, float)) and not isinstance(seconds, bool):
                self.last_compute_seconds = float(seconds)
            try:
                return M.plan_from_message(reply, self.robot)
            except ProtocolError:
                self._drop()
                raise

    def _check_reply_fits(self, request) -> None:
        """Refuse a request whose TRAJECTORY reply would exceed this client's limit."""
        from ..motion.requests import (CartesianRequest, CircularRequest, JointRequest,
                                       request_duration)
        from ..motion.trajectory import check_sample_count
        if not isinstance(request, (JointRequest, CartesianRequest, CircularRequest)):
            return  # compute_message reports it
        n, limit = self.robot.n, self.limits.max_payload_bytes
        check_sample_count(request_duration(request), request.dt,
                           max(1, limit // M.trajectory_bytes(1, n)),
                           why=M.reply_limit_text("this client's", limit, n))

    def ping(self) -> float:
        """Round trip of a PING, in seconds."""
        with self._lock:
            self._check_open()
            start = time.perf_counter()
            self._call_reconnecting(lambda rid: Message("PING", rid), {"PONG"}, self.timeout)
            return time.perf_counter() - start

    def close(self) -> None:
        """Send SHUTDOWN (QPRETRAJ), wait briefly for BYE and close. Never raises."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            if self._sock is not None:
                try:
                    self._call(Message("SHUTDOWN", next(self._ids)), {"BYE"},
                               time.monotonic() + min(self.timeout, 2.0))
                except RobolangError:
                    pass
            self._drop()

    @property
    def connected(self) -> bool:
        return self._sock is not None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __repr__(self):
        return f"Client({self.host!r}, {self.port}, connected={self.connected})"

    # ------------------------------------------------------------------ connection
    def _check_open(self):
        if self._closed:
            raise ServerUnavailable("the client is closed")

    def _connect(self, deadline: float | None = None) -> None:
        deadline = time.monotonic() + self.timeout if deadline is None else deadline
        try:
            sock = socket.create_connection((self.host, self.port),
                                            timeout=self._remaining(deadline))
        except OSError as exc:
            raise ServerUnavailable(f"cannot connect to the compute server at "
                                    f"{self.host}:{self.port}: {exc}") from None
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._sock = sock
        reply = self._call(Message("HELLO", next(self._ids), {"client": "robolang"}), {"HELLO"},
                           deadline)
        if reply.params.get("server") != "robolang":
            self._drop()
            raise P.protocol_error(P.E_BAD_HEADER, "the peer is not a robolang compute server")
        self.server_info = dict(reply.params)

    def _drop(self) -> None:
        sock, self._sock = self._sock, None
        if sock is not None:
            try:
                sock.close()
            except OSError:
                pass

    def _call_reconnecting(self, build, expected: set[str], timeout: float, reinit=True):
        """:meth:`_call`, reconnecting once if the connection was found closed.

        One deadline, ``timeout`` from now, covers the whole call including the retry.
        """
        deadline = time.monotonic() + timeout
        if self._sock is None:
            self._reconnect(reinit, deadline)
            return self._call(build(next(self._ids)), expected, deadline)
        try:
            return self._call(build(next(self._ids)), expected, deadline)
        except _ConnectionLost:
            if not self.reconnect:
                raise
        self._reconnect(reinit, deadline)
        return self._call(build(next(self._ids)), expected, deadline)

    def _reconnect(self, reinit: bool, deadline: float) -> None:
        if not self.reconnect:
            raise ServerUnavailable("the connection to the compute server is closed")
        self._connect(min(deadline, time.monotonic() + self.timeout))
        if reinit and self.robot is not None:
            self._call(M.init_message(self.robot, next(self._ids)), {"READY"}, deadline)

    def _call(self, message: Message, expected: set[str], deadline: float) -> Message:
        """Send ``message`` and return its reply of a type in ``expected`` by ``deadline``
        (a ``time.monotonic()`` value).

        ERROR replies are raised as their exception; on a transport failure or a
        malformed reply the connection is dropped.
        """
        if self._sock is None:
            raise _ConnectionLost("not connected")
        try:
            parts = P.encode_parts(message)
        except ProtocolError as exc:  # our own argument cannot be encoded
            raise P.protocol_error(exc.code, f"cannot send {message.type}: {exc}") from None
        limit = self.server_info.get("max_request_bytes")
        payload = sum(len(p) for p in parts[1:])
        if isinstance(limit, int) and payload > limit:
            text = f"{message.type} of {payload} bytes exceeds the server's limit of {limit} bytes"
            if message.type == "COMPUTE":  # the motion's fault, not the link's
                exc = InputError(f"{text}; use fewer via points")
                exc.code = P.E_TOO_LARGE
                raise exc
            raise P.protocol_error(P.E_TOO_LARGE, text)
        try:
            self._send_all(parts, deadline)
            reply = self._receive(deadline)
        except (ServerUnavailable, ProtocolError):
            self._drop()
            raise
        if reply.id is not None and reply.id != message.id:
            self._drop()
            raise P.protocol_error(P.E_BAD_HEADER, f"reply id {reply.id} does not answer "
                                                   f"request {message.id}")
        if reply.type == "ERROR":
            exc = M.exception_from_error(reply)
            if reply.id is None:
                self._drop()  # an error about the stream, not a request: the server closes
            raise exc
        if reply.type not in expected:
            self._drop()
            raise P.protocol_error(P.E_BAD_TYPE, f"expected {sorted(expected)} in reply to "
                                                 f"{message.type}, got {reply.type}")
        return reply

    def _send_all(self, parts, deadline: float) -> None:
        data = b"".join(parts)
        view, sent = memoryview(data), 0
        while sent < len(data):
            self._sock.settimeout(self._remaining(deadline))
            try:
                sent += self._sock.send(view[sent:])
            except socket.timeout:
                raise ServerUnavailable("the compute server does not take our request "
                                        "(send timed out)") from None
            except OSError as exc:
                raise _ConnectionLost(f"the connection to the compute server broke: "
                                      f"{exc}") from None

    def _receive(self, deadline: float) -> Message:
        """One reply frame; every size and descriptor is validated before its buffer is
        allocated (``parse_prefix``, ``decode_header``), so a hostile reply costs at most
        the client's ``max_reply_bytes``."""
        prefix = self._recv_exactly(P.PREFIX_SIZE, deadline, first=True)
        header_length, payload_length = P.parse_prefix(bytes(prefix), self.limits)
        header_bytes = self._recv_exactly(header_length, deadline)
        header = P.decode_header(header_bytes, payload_length, self.limits,
                                 allowed_types=P.REPLY_TYPES)
        payload = self._recv_exactly(payload_length, deadline)
        return P.to_message(header, P.decode_payload(header, payload, self.limits))

    def _recv_exactly(self, n: int, deadline: float, first: bool = False) -> bytearray:
        buf = bytearray(n)
        view, got = memoryview(buf), 0
        while got < n:
            self._sock.settimeout(self._remaining(deadline))
            try:
                k = self._sock.recv_into(view[got:], n - got)
            except socket.timeout:
                raise ServerUnavailable("the compute server did not answer in time") from None
            except OSError as exc:
                if first and got == 0:
                    raise _ConnectionLost(f"the compute server closed the connection: "
                                          f"{exc}") from None
                raise ServerUnavailable(f"the connection to the compute server broke: "
                                        f"{exc}") from None
            if k == 0:
                if first and got == 0:
                    raise _ConnectionLost("the compute server closed the connection")
                raise ServerUnavailable("the compute server closed the connection mid-reply")
            got += k
        return buf

    @staticmethod
    def _remaining(deadline: float) -> float:
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            raise ServerUnavailable("the compute server did not answer in time")
        return remaining


class _ConnectionLost(ServerUnavailable):
    """The connection was found closed before any byte of the reply arrived."""
