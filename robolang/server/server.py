"""The compute server: an asyncio TCP server, one session (robot) per connection.

Each connection is a :class:`Session` with its own robot; requests on one connection are
answered in order, connections are independent. The event loop only frames, validates,
schedules and forwards: building robots and computing trajectories run in *jobs*, child
processes with kernel-enforced CPU, memory and wall-clock limits
(:mod:`robolang.server.worker`), at most ``workers`` at once, admitted round-robin over
peer addresses. Every wait is bounded: a new connection's first frame, the idle time
between requests, the rest of a started frame, a job, and each step of sending a reply
(a peer that stops reading is dropped). Connections are capped in total and per peer
address; when a cap is reached the longest-idle connection makes room. docs/security.md
lists every limit and what it defends against.
"""

from __future__ import annotations

import asyncio
import collections
import ipaddress
import logging
import signal
import socket
import struct
import sys
import threading
import time
from dataclasses import dataclass, replace

from .. import __version__
from ..errors import InputError, ProtocolError
from . import messages as M
from . import protocol as P
from .protocol import Message
from .worker import MAX_JOINTS, JobFailed, Zygote

log = logging.getLogger("robolang.server")

LISTENING = "robolang compute server listening on {host}:{port}"

#: Largest INIT payload (robot description) a session keeps, bytes: far above any robot of
#: MAX_JOINTS joints (a 32-joint DH robot is about 6 kB), far below a request.
MAX_INIT_BYTES = 1 * P.MIB
#: Bytes of a reply handed to the transport at a time; the transport's buffer is kept below
#: twice this, so a connection's unsent bytes beyond its one reply stay bounded.
SEND_CHUNK = 256 * 1024


@dataclass(frozen=True)
class ServerConfig:
    """Settings of a compute server (all times in seconds, sizes in bytes).

    Attributes
    ----------
    host, port : str, int
        Address to bind; port 0 picks a free port. Loopback by default.
    max_request_bytes : int
        Largest request payload accepted (16 MiB).
    max_reply_bytes : int
        Largest reply payload sent (64 MiB); a motion request whose trajectory would be
        larger (:meth:`max_samples`) is answered ERROR ``bad-request`` before computing.
    max_connections : int
        Connections served at once; when full, the longest-idle connection is closed to
        make room, and only when none is idle is the newcomer answered ERROR ``busy``.
    max_connections_per_peer : int
        The same, for the connections from one peer address (IP).
    workers : int
        Jobs (robot builds, computations) running at once (8); more wait, admitted
        round-robin over peer addresses.
    cpu_budget : float
        CPU seconds one job may use (30); beyond it the request is answered ERROR
        ``cpu-budget``.
    nice_after : float
        CPU seconds after which a job runs at the lowest priority (0.2), so that short
        requests overtake long ones (a valid 10 s motion of the IRB-6 needs 15–60 ms).
    memory_budget : int
        Bytes one job's address space may grow by (1 GiB); a request whose estimated
        working memory (:func:`robolang.server.worker.working_bytes`) is larger is
        answered ERROR ``too-large`` before computing.
    first_frame_timeout : float
        A new connection must deliver its first complete frame within this time, or it
        is answered ERROR ``timeout`` and closed (so silent sockets do not hold slots).
    idle_timeout : float
        A connection with no request for this long is closed.
    frame_timeout : float
        Once a frame has begun, the rest of it must arrive within this time.
    compute_timeout : float
        Longest wall-clock time of one job before the client is answered ERROR ``timeout``.
    write_timeout : float
        Longest a peer may take to accept the next chunk of a reply (``SEND_CHUNK``);
        a peer that stops reading is dropped and its buffers freed.
    plan_budget : float
        Longest search (wall seconds) of one planned motion (``JPOS … AVOID``, 10); a
        request's own budget is cut to it. The job's CPU budget still bounds the whole plan.
    """

    host: str = "127.0.0.1"
    port: int = 0
    max_request_bytes: int = 16 * P.MIB
    max_reply_bytes: int = 64 * P.MIB
    max_connections: int = 32
    max_connections_per_peer: int = 8
    workers: int = 8
    cpu_budget: float = 30.0
    nice_after: float = 0.2
    memory_budget: int = 1024 * P.MIB
    first_frame_timeout: float = 5.0
    idle_timeout: float = 3600.0
    frame_timeout: float = 10.0
    compute_timeout: float = 120.0
    write_timeout: float = 10.0
    plan_budget: float = 10.0

    def __post_init__(self):
        for name in ("max_request_bytes", "max_reply_bytes", "max_connections",
                     "max_connections_per_peer", "workers", "memory_budget"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise InputError(f"ServerConfig.{name} must be a positive integer, got {v!r}")
        for name in ("first_frame_timeout", "idle_timeout", "frame_timeout", "compute_timeout",
                     "write_timeout", "cpu_budget", "nice_after", "plan_budget"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not v > 0:
                raise InputError(f"ServerConfig.{name} must be a positive number, got {v!r}")
        if not isinstance(self.port, int) or not 0 <= self.port < 65536:
            raise InputError(f"port must be in 0..65535, got {self.port!r}")

    @property
    def request_limits(self) -> P.Limits:
        # Robot descriptions may carry infinite limits, so ±inf passes framing;
        # the robot and motion layers validate values (requests must be finite).
        return P.Limits(max_payload_bytes=self.max_request_bytes, allow_inf=True)

    @property
    def reply_limits(self) -> P.Limits:
        """What the server accepts from its own jobs (the reply limit)."""
        return P.Limits(max_payload_bytes=self.max_reply_bytes)

    def max_samples(self, n: int) -> int:
        """Most samples of a trajectory of an ``n``-joint robot that fit in a reply:
        ``max_reply_bytes // (8·(1 + 4n))`` (see :func:`messages.trajectory_bytes`);
        ``robolang.motion.MAX_SAMPLES`` bounds it further when the job computes."""
        return max(1, self.max_reply_bytes // M.trajectory_bytes(1, n))

    def job_spec(self) -> dict:
        """The limits a job runs under (see :mod:`robolang.server.worker`)."""
        return {"cpu": float(self.cpu_budget), "nice_after": float(self.nice_after),
                "mem": int(self.memory_budget), "wall": float(self.compute_timeout),
                "max_request_bytes": int(self.max_request_bytes),
                "max_reply_bytes": int(self.max_reply_bytes),
                "plan_budget": float(self.plan_budget)}


def is_loopback(host: str) -> bool:
    """Whether ``host`` names only the local machine ("localhost" or a loopback address)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


class Session:
    """The state of one connection: its robot (the INIT frame and joint count, None until
    INIT), when it last finished a request, and whether one is in progress."""

    def __init__(self, peer, address: str, task):
        self.peer = peer
        self.address = address
        self.task = task
        self.init_frame: bytes | None = None
        self.n: int | None = None
        self.requests = 0
        self.busy = False
        self.last_active = time.monotonic()
        self.evicted = False
        self.reader = None


class FairSlots:
    """At most ``size`` holders at once; waiters are admitted round-robin over their keys
    (peer addresses), first come first served within one key."""

    def __init__(self, size: int):
        self.size = size
        self.held = 0
        self._waiting: collections.OrderedDict[str, collections.deque] = collections.OrderedDict()

    async def acquire(self, key: str) -> None:
        if self.held < self.size and not self._waiting:
            self.held += 1
            return
        fut = asyncio.get_running_loop().create_future()
        self._waiting.setdefault(key, collections.deque()).append(fut)
        try:
            await fut
        except asyncio.CancelledError:
            if fut.done() and not fut.cancelled():
                self.release()  # admitted and cancelled at once: pass the slot on
            else:
                q = self._waiting.get(key)
                if q is not None and fut in q:
                    q.remove(fut)
                    if not q:
                        del self._waiting[key]
            raise

    def release(self) -> None:
        while self._waiting:
            key, q = next(iter(self._waiting.items()))
            fut = q.popleft()
            del self._waiting[key]
            if q:
                self._waiting[key] = q  # to the back: the next key goes first
            if not fut.done():
                fut.set_result(None)  # the slot passes on; held stays
                return
        self.held -= 1


class ComputeServer:
    """The compute server; run it with :meth:`serve_forever` inside an event loop."""

    def __init__(self, config: ServerConfig | None = None, *, zygote=None):
        self.config = config or ServerConfig()
        self._server: asyncio.AbstractServer | None = None
        # zygote: ``(popen, socket)`` launched before the loop (robolang.server.launch)
        self._zygote = Zygote(launched=zygote)
        self._slots: FairSlots | None = None
        self._sessions: dict[asyncio.Task, Session] = {}
        self._stopping: asyncio.Event | None = None
        self.address: tuple[str, int] | None = None

    # ------------------------------------------------------------------ lifecycle
    async def start(self) -> tuple[str, int]:
        """Bind and listen; return the ``(host, port)`` actually bound."""
        cfg = self.config
        if not is_loopback(cfg.host):
            log.warning("listening on %s, which is not a loopback address: anyone who can "
                        "reach this port can use the compute server", cfg.host)
        self._stopping = asyncio.Event()
        self._slots = FairSlots(cfg.workers)
        self._server = await asyncio.start_server(self._on_connect, cfg.host, cfg.port,
                                                  limit=2 ** 16)
        host, port = self._server.sockets[0].getsockname()[:2]
        self.address = (host, port)
        return self.address

    def preload(self) -> None:
        """Start the zygote now, so that it imports the engine while the server waits for
        its first client (a job arriving meanwhile waits for it)."""
        self._zygote.start()

    def stop(self) -> None:
        """Ask :meth:`serve_forever` to return (call from the loop's thread)."""
        if self._stopping is not None:
            self._stopping.set()

    async def serve_forever(self) -> None:
        """Serve until :meth:`stop`; then close every connection and the zygote."""
        if self._server is None:
            await self.start()
        try:
            await self._stopping.wait()
        finally:
            await self.aclose()

    async def aclose(self) -> None:
        if self._server is not None:
            self._server.close()
        for task in list(self._sessions):
            task.cancel()
        if self._sessions:
            await asyncio.wait(list(self._sessions), timeout=2.0)
        if self._server is not None:
            try:
                await asyncio.wait_for(self._server.wait_closed(), 2.0)
            except asyncio.TimeoutError:
                pass
        self._zygote.stop()

    # ------------------------------------------------------------------ connections
    def _make_room(self, address: str) -> str | None:
        """Make room for a new connection from ``address``: when a cap is reached, close
        the longest-idle connection that counts against it. Returns why the newcomer is
        turned away (None: it is served)."""
        cfg = self.config
        for cap, pool, what in (
                (cfg.max_connections_per_peer,
                 [s for s in self._sessions.values() if s.address == address],
                 f"from {address} ({cfg.max_connections_per_peer} at once per address)"),
                (cfg.max_connections, list(self._sessions.values()),
                 f"({cfg.max_connections} at once)")):
            live = [s for s in pool if not s.evicted]
            if len(live) < cap:
                continue
            idle = [s for s in live if not s.busy]
            if not idle:
                return (f"too many connections {what}, all of them computing; "
                        f"try again later")
            victim = min(idle, key=lambda s: s.last_active)
            victim.evicted = True
            log.info("%s: closed while idle (%.1f s) to make room for a new client from %s",
                     victim.peer, time.monotonic() - victim.last_active, address)
            victim.task.cancel()
        return None

    async def _on_connect(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter):
        task = asyncio.current_task()
        peer = writer.get_extra_info("peername")
        address = str(peer[0]) if isinstance(peer, tuple) and peer else str(peer)
        why = self._make_room(address)
        if why is not None:
            log.warning("%s: busy: %s", peer, why)
            await self._send(writer, M.error_message(P.E_BUSY, why, None))
            await self._close(writer)
            return
        session = Session(peer, address, task)
        session.reader = reader
        self._sessions[task] = session
        writer.transport.set_write_buffer_limits(high=SEND_CHUNK)
        log.info("%s: connected", peer)
        try:
            await self._serve_connection(session, reader, writer)
        except asyncio.CancelledError:
            pass
        except Exception as exc:  # a bug: never let it take the server down, nor log input
            log.error("%s: internal: %s: %s", peer, type(exc).__name__, str(exc)[:200])
        finally:
            self._sessions.pop(task, None)
            if session.evicted:
                self._abort(writer)
            else:
                await self._close(writer)
            log.info("%s: closed", peer)

    async def _serve_connection(self, session: Session, reader, writer):
        limits = self.config.request_limits
        first = True
        while True:
            try:
                message = await self._read_first(reader, limits) if first else \
                    await self._read_message(reader, limits)
            except _Closed:
                return
            except ProtocolError as exc:
                log.info("%s: %s: %s", session.peer, getattr(exc, "code", P.E_INTERNAL),
                         str(exc)[:200])
                sent = await self._send(writer, M.error_for_exception(
                    exc, getattr(exc, "request_id", None)))
                if P.is_fatal(exc) or not sent:
                    return
                first = False
                continue
            first = False
            session.busy = True
            reply = None
            try:
                try:
                    reply, close = await self._dispatch(session, message)
                except _Closed:  # the peer left while its job ran
                    return
                what = reply if isinstance(reply, Message) else reply.header
                if what.type == "ERROR":  # one line: the peer and the error code
                    log.info("%s: %s: %s", session.peer, what.params.get("code"),
                             str(what.params.get("message"))[:200])
                sent = await self._send(writer, reply)
            finally:
                session.busy = False
                session.last_active = time.monotonic()
                if hasattr(reply, "close"):
                    reply.close()
            if not sent or close:
                return

    async def _read_first(self, reader: asyncio.StreamReader, limits: P.Limits) -> Message:
        """The first frame of a connection: complete within ``first_frame_timeout``."""
        timeout = self.config.first_frame_timeout
        try:
            return await asyncio.wait_for(self._read_message(reader, limits), timeout)
        except asyncio.TimeoutError:
            raise P.protocol_error(P.E_TIMEOUT, f"no complete frame within {timeout:g} s of "
                                                f"connecting") from None

    async def _read_message(self, reader: asyncio.StreamReader, limits: P.Limits) -> Message:
        cfg = self.config
        try:
            prefix = await asyncio.wait_for(reader.readexactly(P.PREFIX_SIZE), cfg.idle_timeout)
        except asyncio.IncompleteReadError as exc:
            if exc.partial:
                raise P.protocol_error(P.E_TRUNCATED, "connection closed inside a frame prefix")
            raise _Closed() from None
        except (asyncio.TimeoutError, ConnectionError, OSError):
            raise _Closed() from None
        header_length, payload_length = P.parse_prefix(prefix, limits)
        try:
            header_bytes, payload = await asyncio.wait_for(
                self._read_body(reader, header_length, payload_length), cfg.frame_timeout)
        except asyncio.IncompleteReadError:
            raise _Closed() from None  # truncated frame: the peer is gone
        except asyncio.TimeoutError:
            raise P.protocol_error(P.E_TIMEOUT, f"frame not completed within "
                                                f"{cfg.frame_timeout:g} s") from None
        except (ConnectionError, OSError):
            raise _Closed() from None
        header = P.decode_header(header_bytes, payload_length, limits,
                                 allowed_types=P.REQUEST_TYPES)
        return P.to_message(header, P.decode_payload(header, payload, limits))

    @staticmethod
    async def _read_body(reader, header_length: int, payload_length: int):
        header_bytes = await reader.readexactly(header_length)
        payload = bytearray(await reader.readexactly(payload_length)) if payload_length else b""
        return header_bytes, payload

    async def _send(self, writer: asyncio.StreamWriter, reply) -> bool:
        """Send one frame (a Message, or a job's Reply forwarded as it came) in chunks of
        ``SEND_CHUNK``; False when the connection is unusable. A peer that does not take a
        chunk within ``write_timeout`` is dropped (its transport aborted, buffers freed)."""
        if isinstance(reply, Message):
            try:
                parts = P.encode_parts(reply)
            except ProtocolError as exc:  # e.g. a field that cannot be encoded
                log.error("cannot encode %s reply: %s", reply.type, exc)
                parts = P.encode_parts(M.error_message(P.E_INTERNAL, str(exc), reply.id))
        else:
            parts = [reply.head, reply.payload]
        try:
            for part in parts:
                view = memoryview(part).cast("B")
                try:
                    for i in range(0, len(view), SEND_CHUNK):
                        writer.write(bytes(view[i:i + SEND_CHUNK]))
                        await asyncio.wait_for(writer.drain(), self.config.write_timeout)
                finally:
                    view.release()
            return True
        except asyncio.TimeoutError:
            log.info("%s: timeout: stopped reading its reply; dropped",
                     writer.get_extra_info("peername"))
            self._abort(writer)
            return False
        except (ConnectionError, OSError, RuntimeError):
            return False

    @staticmethod
    def _abort(writer: asyncio.StreamWriter) -> None:
        """Drop a peer at once: discard its unsent bytes, in our buffer and the kernel's
        (``SO_LINGER`` 0 sends a reset instead of trying to deliver them), so that a peer
        that stopped reading holds no memory after it is dropped."""
        try:
            sock = writer.get_extra_info("socket")
            if sock is not None:
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
        except (OSError, ValueError):
            pass
        try:
            writer.transport.abort()
        except (ConnectionError, OSError, RuntimeError):
            pass

    @staticmethod
    async def _close(writer: asyncio.StreamWriter) -> None:
        """Close after the last reply: what is still buffered (at most one SEND_CHUNK) gets
        one second to go out, then the connection is dropped."""
        try:
            writer.close()
            await asyncio.wait_for(writer.wait_closed(), 1.0)
        except (asyncio.TimeoutError, ConnectionError, OSError, RuntimeError):
            ComputeServer._abort(writer)

    # ------------------------------------------------------------------ requests
    async def _dispatch(self, session: Session, message: Message):
        """Answer one request; return the reply and whether to close afterwards."""
        session.requests += 1
        rid, mtype = message.id, message.type
        if rid is None:
            return M.error_message(P.E_BAD_HEADER, "requests need an integer id", None), False
        if mtype == "PING":
            return Message("PONG", rid), False
        if mtype == "HELLO":
            return Message("HELLO", rid, self._hello()), False
        if mtype == "SHUTDOWN":
            return Message("BYE", rid), True
        if mtype == "INIT":
            return await self._init(session, message), False
        if mtype == "COMPUTE":
            return await self._compute(session, message), False
        return M.error_message(P.E_BAD_TYPE, f"{mtype} is not a request", rid), False

    def _hello(self) -> dict:
        cfg = self.config
        return {"server": "robolang", "version": __version__, "protocol": P.VERSION,
                "max_request_bytes": cfg.max_request_bytes,
                "max_reply_bytes": cfg.max_reply_bytes, "max_joints": MAX_JOINTS,
                "max_plan_budget": cfg.plan_budget}

    async def _job(self, session: Session, frames: list[bytes], rid):
        """Run one job under the server's limits, waiting for a slot first. A peer that
        closes its connection meanwhile gets nothing: its job is stopped at once."""
        cfg = self.config
        job = asyncio.ensure_future(self._run_job(session, frames))
        try:
            while True:
                done, _ = await asyncio.wait([job], timeout=0.1)
                if done:
                    return job.result()
                if session.reader is not None and session.reader.at_eof():
                    job.cancel()
                    raise _Closed()
        except asyncio.TimeoutError:
            return M.error_message(P.E_TIMEOUT, f"computation exceeded "
                                                f"{cfg.compute_timeout:g} s", rid)
        except JobFailed as exc:
            return M.error_message(exc.code, str(exc), rid)
        except ProtocolError as exc:  # the job's reply is not a valid frame: a bug
            return M.error_message(P.E_INTERNAL, f"invalid answer of the computation: {exc}",
                                   rid)
        finally:
            if not job.done():
                job.cancel()

    async def _run_job(self, session: Session, frames: list[bytes]):
        cfg = self.config
        await self._slots.acquire(session.address)
        try:
            return await asyncio.wait_for(
                self._zygote.run(frames, cfg.job_spec(), cfg.reply_limits),
                cfg.compute_timeout + 1.0)
        finally:
            self._slots.release()

    async def _init(self, session: Session, message: Message) -> Message:
        payload = sum(a.size for a in message.arrays.values()) * 8
        if payload > MAX_INIT_BYTES:
            return M.error_message(P.E_TOO_LARGE, f"robot description of {payload} bytes; at "
                                                  f"most {MAX_INIT_BYTES} are accepted",
                                   message.id)
        dyn = message.arrays.get("dyn")
        if dyn is not None and dyn.ndim >= 1 and dyn.shape[0] > MAX_JOINTS:
            return M.error_message(P.E_TOO_LARGE, f"a robot of {dyn.shape[0]} joints: the "
                                                  f"compute server builds robots of at most "
                                                  f"{MAX_JOINTS} joints", message.id)
        try:
            frame = P.encode(message)
        except ProtocolError as exc:
            return M.error_message(P.E_BAD_ROBOT, f"robot description rejected: {exc}",
                                   message.id)
        reply = await self._job(session, [frame], message.id)
        if isinstance(reply, Message):
            return reply
        try:
            answer = reply.message(self.config.reply_limits)
        finally:
            reply.close()
        if answer.type == "READY":
            n = answer.params.get("n")
            session.init_frame, session.n = frame, n if isinstance(n, int) else None
        return answer

    async def _compute(self, session: Session, message: Message):
        if session.init_frame is None:
            return M.error_message(P.E_NOT_INITIALISED, "send INIT with a robot before COMPUTE",
                                   message.id)
        try:
            frame = P.encode(message)
        except ProtocolError as exc:
            return M.error_message(P.E_BAD_REQUEST, str(exc), message.id)
        return await self._job(session, [session.init_frame, frame], message.id)


class _Closed(Exception):
    """The peer closed the connection (or it idled out) between frames."""


# ---------------------------------------------------------------------- entry points

def serve(host: str | None = None, port: int | None = None, *,
          config: ServerConfig | None = None, announce=print, watch_stdin: bool = False,
          zygote=None) -> None:
    """Run a compute server in this thread until SIGINT/SIGTERM (or stdin EOF).

    Parameters
    ----------
    host, port : str, int, optional
        Address to bind; when given they override ``config`` (default: loopback
        127.0.0.1, a free port).
    config : ServerConfig, optional
        Further settings.
    announce : callable or None
        Called with the line ``"robolang compute server listening on HOST:PORT"``
        once the socket listens (``print`` by default, flushed).
    watch_stdin : bool
        Stop when standard input reaches end of file (the parent process died or
        closed the pipe): how :func:`start_local_server` children die with their parent.
    zygote : tuple, optional
        ``(popen, socket)`` of a zygote already launched
        (:func:`robolang.server.launch.launch_zygote`), so that its start overlapped with
        this process's imports; default: the server launches one.
    """
    asyncio.run(_serve_main(_with_address(config, host, port), announce, watch_stdin,
                            zygote))


def _with_address(config: ServerConfig | None, host, port) -> ServerConfig:
    config = config or ServerConfig()
    if host is not None:
        config = replace(config, host=host)
    if port is not None:
        config = replace(config, port=port)
    return config


async def _serve_main(config: ServerConfig, announce, watch_stdin: bool, zygote=None) -> None:
    server = ComputeServer(config, zygote=zygote)
    host, port = await server.start()
    loop = asyncio.get_running_loop()
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                loop.add_signal_handler(sig, server.stop)
            except (NotImplementedError, RuntimeError):  # pragma: no cover - Windows
                pass
    if watch_stdin:
        threading.Thread(target=_wait_for_eof, args=(loop, server), daemon=True,
                         name="robolang-stdin-watch").start()
    if announce is not None:
        announce(LISTENING.format(host=host, port=port))
        sys.stdout.flush()
    server.preload()
    await server.serve_forever()


def _wait_for_eof(loop, server: ComputeServer) -> None:
    try:
        while sys.stdin.buffer.read(4096):
            pass
    except (OSError, ValueError):
        pass
    try:
        loop.call_soon_threadsafe(server.stop)
    except RuntimeError:  # loop already closed
        pass


class ServerThread:
    """A compute server running in a background thread of this process.

    Use as a context manager or call :meth:`stop`; ``host`` and ``port`` are the
    bound address.
    """

    def __init__(self, host: str | None = None, port: int | None = None, *,
                 config: ServerConfig | None = None, timeout: float = 10.0):
        self.config = _with_address(config, host, port)
        self._ready = threading.Event()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._server: ComputeServer | None = None
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, daemon=True,
                                        name="robolang-server")
        self._thread.start()
        if not self._ready.wait(timeout):
            raise RuntimeError("the compute server thread did not start in time")
        if self._error is not None:
            raise self._error
        self.host, self.port = self._server.address

    def _run(self):
        async def main():
            self._loop = asyncio.get_running_loop()
            self._server = ComputeServer(self.config)
            try:
                await self._server.start()
            except BaseException as exc:
                self._error = exc
                self._ready.set()
                return
            self._ready.set()
            self._server.preload()
            await self._server.serve_forever()
        asyncio.run(main())

    def stop(self, timeout: float = 5.0) -> None:
        """Stop serving and join the thread."""
        if self._loop is not None and self._thread.is_alive():
            try:
                self._loop.call_soon_threadsafe(self._server.stop)
            except RuntimeError:
                pass
        self._thread.join(timeout)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()
