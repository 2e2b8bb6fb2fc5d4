"""The compute server: an asyncio TCP server, one session (robot) per connection.

Each connection is a :class:`Session` with its own robot; requests on one
connection are answered in order, connections are independent. Building robots
and computing trajectories runs in a thread pool so that a long computation never
stalls the I/O of other clients. Every wait is bounded: a new connection's first
frame, the idle time between requests, the time to receive the rest of a started
frame, a computation, and sending a reply. Connections are capped in total and per
peer address; a motion request is refused before it is computed when its trajectory
would not fit in a reply.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import ipaddress
import logging
import os
import signal
import sys
import threading
import time
from dataclasses import dataclass, replace

from .. import __version__
from ..errors import MotionRefused, ProtocolError, RobolangError
from . import messages as M
from . import protocol as P
from .protocol import Message

log = logging.getLogger("robolang.server")

LISTENING = "robolang compute server listening on {host}:{port}"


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
        Connections served at once; more are answered ERROR ``busy`` and closed.
    max_connections_per_peer : int
        Connections served at once from one peer address (IP); more are answered ERROR
        ``busy`` and closed.
    workers : int
        Threads computing robots and trajectories.
    first_frame_timeout : float
        A new connection must deliver its first complete frame within this time, or it
        is answered ERROR ``timeout`` and closed (so silent sockets do not hold slots).
    idle_timeout : float
        A connection with no request for this long is closed.
    frame_timeout : float
        Once a frame has begun, the rest of it must arrive within this time.
    compute_timeout : float
        Longest a computation may take before the client is answered ERROR ``timeout``.
    write_timeout : float
        Longest a reply may take to be taken by the client.
    """

    host: str = "127.0.0.1"
    port: int = 0
    max_request_bytes: int = 16 * P.MIB
    max_reply_bytes: int = 64 * P.MIB
    max_connections: int = 32
    max_connections_per_peer: int = 8
    workers: int = max(2, min(4, os.cpu_count() or 2))
    first_frame_timeout: float = 5.0
    idle_timeout: float = 3600.0
    frame_timeout: float = 10.0
    compute_timeout: float = 120.0
    write_timeout: float = 30.0

    def __post_init__(self):
        for name in ("max_request_bytes", "max_reply_bytes", "max_connections",
                     "max_connections_per_peer", "workers"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"ServerConfig.{name} must be a positive integer, got {v!r}")
        for name in ("first_frame_timeout", "idle_timeout", "frame_timeout", "compute_timeout",
                     "write_timeout"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not v > 0:
                raise ValueError(f"ServerConfig.{name} must be a positive number, got {v!r}")
        if not isinstance(self.port, int) or not 0 <= self.port < 65536:
            raise ValueError(f"port must be in 0..65535, got {self.port!r}")

    @property
    def request_limits(self) -> P.Limits:
        # Robot descriptions may carry infinite limits, so ±inf passes framing;
        # the robot and motion layers validate values (requests must be finite).
        return P.Limits(max_payload_bytes=self.max_request_bytes, allow_inf=True)

    def max_samples(self, n: int) -> int:
        """Most samples of a trajectory of an ``n``-joint robot that fit in a reply:
        ``max_reply_bytes // (8·(4n + 17))`` (see :func:`messages.trajectory_bytes`),
        and at most ``robolang.motion.MAX_SAMPLES``."""
        from ..motion.requests import MAX_SAMPLES
        return max(1, min(MAX_SAMPLES, self.max_reply_bytes // M.trajectory_bytes(1, n)))


def is_loopback(host: str) -> bool:
    """Whether ``host`` names only the local machine ("localhost" or a loopback address)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


class Session:
    """The state of one connection: its robot (None until INIT)."""

    def __init__(self, peer):
        self.peer = peer
        self.robot = None
        self.requests = 0


class ComputeServer:
    """The compute server; run it with :meth:`serve_forever` inside an event loop."""

    def __init__(self, config: ServerConfig | None = None):
        self.config = config or ServerConfig()
        self._server: asyncio.AbstractServer | None = None
        self._executor = concurrent.futures.ThreadPoolExecutor(
            max_workers=self.config.workers, thread_name_prefix="robolang-compute")
        self._connections: set[asyncio.Task] = set()
        self._per_peer: dict[str, int] = {}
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
        self._server = await asyncio.start_server(self._on_connect, cfg.host, cfg.port,
                                                  limit=2 ** 16)
        host, port = self._server.sockets[0].getsockname()[:2]
        self.address = (host, port)
        return self.address

    def preload(self) -> None:
        """Import the robot and motion layers in a worker thread, so that the first INIT
        does not pay for them (a request arriving meanwhile waits on the import lock)."""
        asyncio.get_running_loop().run_in_executor(self._executor, _preload)

    def stop(self) -> None:
        """Ask :meth:`serve_forever` to return (call from the loop's thread)."""
        if self._stopping is not None:
            self._stopping.set()

    async def serve_forever(self) -> None:
        """Serve until :meth:`stop`; then close every connection and the thread pool."""
        if self._server is None:
            await self.start()
        try:
            await self._stopping.wait()
        finally:
            await self.aclose()

    async def aclose(self) -> None:
        if self._server is not None:
            self._server.close()
        for task in list(self._connections):
            task.cancel()
        if self._connections:
            await asyncio.wait(list(self._connections), timeout=2.0)
        if self._server is not None:
            try:
                await asyncio.wait_for(self._server.wait_closed(), 2.0)
            except asyncio.TimeoutError:
                pass
        self._executor.shutdown(wait=False, cancel_futures=True)

    # ------------------------------------------------------------------ connections
    def _busy(self, address: str) -> str | None:
        """Why a new connection from ``address`` is turned away (None: it is served)."""
        cfg = self.config
        if self._per_peer.get(address, 0) >= cfg.max_connections_per_peer:
            return (f"too many connections from {address} ({cfg.max_connections_per_peer} "
                    f"at once per address); close one or try again later")
        if len(self._connections) >= cfg.max_connections:
            return (f"too many connections ({cfg.max_connections} at once); "
                    f"try again later")
        return None

    async def _on_connect(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter):
        task = asyncio.current_task()
        peer = writer.get_extra_info("peername")
        address = str(peer[0]) if isinstance(peer, tuple) and peer else str(peer)
        why = self._busy(address)
        if why is not None:
            log.warning("refusing %s: %s", peer, why)
            await self._send(writer, M.error_message(P.E_BUSY, why, None))
            await self._close(writer)
            return
        self._connections.add(task)
        self._per_peer[address] = self._per_peer.get(address, 0) + 1
        log.info("connection from %s", peer)
        try:
            await self._serve_connection(Session(peer), reader, writer)
        except asyncio.CancelledError:
            pass
        except Exception:  # a bug: never let it take the server down
            log.exception("connection %s failed", peer)
        finally:
            self._connections.discard(task)
            left = self._per_peer.get(address, 1) - 1
            if left > 0:
                self._per_peer[address] = left
            else:
                self._per_peer.pop(address, None)
            await self._close(writer)
            log.info("connection from %s closed", peer)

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
                log.info("%s: %s", session.peer, exc)
                sent = await self._send(writer, M.error_for_exception(
                    exc, getattr(exc, "request_id", None)))
                if exc.code in P.FATAL_CODES or not sent:
                    return
                first = False
                continue
            first = False
            reply, close = await self._dispatch(session, message)
            if not await self._send(writer, reply) or close:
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

    async def _send(self, writer: asyncio.StreamWriter, message: Message) -> bool:
        """Send one frame; False when the connection is unusable."""
        try:
            parts = P.encode_parts(message)
        except ProtocolError as exc:  # e.g. a trajectory field that cannot be encoded
            log.error("cannot encode %s reply: %s", message.type, exc)
            parts = P.encode_parts(M.error_message(P.E_INTERNAL, str(exc), message.id))
        try:
            writer.writelines(parts)
            await asyncio.wait_for(writer.drain(), self.config.write_timeout)
            return True
        except (asyncio.TimeoutError, ConnectionError, OSError):
            return False

    @staticmethod
    async def _close(writer: asyncio.StreamWriter):
        try:
            writer.close()
            await asyncio.wait_for(writer.wait_closed(), 1.0)
        except (asyncio.TimeoutError, ConnectionError, OSError):
            pass

    # ------------------------------------------------------------------ requests
    async def _dispatch(self, session: Session, message: Message) -> tuple[Message, bool]:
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
                "max_reply_bytes": cfg.max_reply_bytes}

    async def _in_pool(self, fn, *args):
        loop = asyncio.get_running_loop()
        return await asyncio.wait_for(loop.run_in_executor(self._executor, fn, *args),
                                      self.config.compute_timeout)

    async def _init(self, session: Session, message: Message) -> Message:
        try:
            robot = await self._in_pool(M.robot_from_message, message)
        except asyncio.TimeoutError:
            return M.error_message(P.E_TIMEOUT, "building the robot took too long", message.id)
        except Exception as exc:
            log.info("%s: INIT refused: %s: %s", session.peer, type(exc).__name__, exc)
            code = getattr(exc, "code", None)
            if isinstance(exc, ProtocolError) and isinstance(code, str):
                return M.error_message(code, str(exc), message.id)
            return M.error_message(P.E_BAD_ROBOT, f"robot description rejected: "
                                                  f"{type(exc).__name__}: {exc}", message.id)
        session.robot = robot
        return Message("READY", message.id, M.robot_summary(robot))

    async def _compute(self, session: Session, message: Message) -> Message:
        if session.robot is None:
            return M.error_message(P.E_NOT_INITIALISED, "send INIT with a robot before COMPUTE",
                                   message.id)
        start = time.perf_counter()
        max_samples = self.config.max_samples(session.robot.n)
        try:
            trajectory = await self._in_pool(_compute, session.robot, message, max_samples,
                                             self.config.max_reply_bytes)
        except asyncio.TimeoutError:
            return M.error_message(P.E_TIMEOUT, f"computation exceeded "
                                                f"{self.config.compute_timeout:g} s", message.id)
        except MotionRefused as exc:
            return M.refused_message(exc, message.id)
        except Exception as exc:
            bug = not isinstance(exc, RobolangError)
            log.log(logging.ERROR if bug else logging.INFO, "%s: COMPUTE failed: %s: %s",
                    session.peer, type(exc).__name__, exc, exc_info=bug)
            return M.error_for_exception(exc, message.id)
        reply = M.trajectory_message(trajectory, message.id)
        reply.params[M.INFO_PREFIX + "compute_s"] = time.perf_counter() - start
        size = sum(a.size * 8 for a in reply.arrays.values())
        if size > self.config.max_reply_bytes:  # not reached: _compute bounds the samples
            return M.error_message(P.E_BAD_REQUEST, f"trajectory of {size} bytes exceeds the "
                                                    f"reply limit of "
                                                    f"{self.config.max_reply_bytes} bytes",
                                   message.id)
        log.debug("%s: COMPUTE %s in %.3f s", session.peer, message.kind,
                  time.perf_counter() - start)
        return reply


def _preload() -> None:
    from .. import motion, robot  # noqa: F401


def _compute(robot, message: Message, max_samples: int, max_reply_bytes: int):
    """Worker-thread body: decode the request, refuse it (InputError, answered
    ``bad-request``) if its trajectory would have more than ``max_samples`` samples — the
    most a reply of ``max_reply_bytes`` holds — before anything is computed, and otherwise
    compute it."""
    from ..motion import compute
    why = M.reply_limit_text("the server's", max_reply_bytes, robot.n)
    request = M.request_from_message(message, max_samples, why)
    return compute(robot, request, max_samples=max_samples)


class _Closed(Exception):
    """The peer closed the connection (or it idled out) between frames."""


# ---------------------------------------------------------------------- entry points

def serve(host: str | None = None, port: int | None = None, *,
          config: ServerConfig | None = None, announce=print, watch_stdin: bool = False) -> None:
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
    """
    asyncio.run(_serve_main(_with_address(config, host, port), announce, watch_stdin))


def _with_address(config: ServerConfig | None, host, port) -> ServerConfig:
    config = config or ServerConfig()
    if host is not None:
        config = replace(config, host=host)
    if port is not None:
        config = replace(config, port=port)
    return config


async def _serve_main(config: ServerConfig, announce, watch_stdin: bool) -> None:
    server = ComputeServer(config)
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
