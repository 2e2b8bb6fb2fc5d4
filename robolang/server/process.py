"""Starting a compute server as a separate process on a free loopback port.

The child is ``python -m robolang.server --port 0 --watch-stdin``: it binds a
free port, prints ``robolang compute server listening on HOST:PORT`` on stdout
(that line is how the parent learns the port) and exits when its standard input
reaches end of file — which happens when the parent closes the pipe
(:meth:`ServerProcess.stop`) or dies, however it dies. It runs in its own
session so that a Ctrl-C at the terminal reaches the parent only.

The child is either a new interpreter (``subprocess.Popen``) or, for ``robolang run`` and
``check`` before their heavy imports, a fork of the parent
(:func:`robolang.server.launch.fork_server`, when the parent has one thread and no numpy):
the same server with the same options, pipes, session and shutdown, which skips an
interpreter start (docs/performance.md, start-up).
"""

from __future__ import annotations

import atexit
import collections
import logging
import os
import queue
import re
import subprocess
import sys
import threading
import weakref
from pathlib import Path
from typing import NamedTuple

from ..errors import ServerUnavailable

log = logging.getLogger("robolang.server.process")

_LISTENING = re.compile(r"^robolang compute server listening on (\S+):(\d+)\s*$")
_PACKAGE_ROOT = str(Path(__file__).resolve().parents[2])
_live: "weakref.WeakSet[ServerProcess]" = weakref.WeakSet()


class ServerProcess:
    """Handle of a compute-server child process (see :func:`start_local_server`).

    Attributes
    ----------
    popen : subprocess.Popen or robolang.server.launch.ForkedProcess
    host, port : str, int
        The address the child listens on.
    forked : bool
        Whether the child is a fork of this process (else a new interpreter).
    """

    def __init__(self, popen, host: str, port: int, stderr_tail):
        self.popen, self.host, self.port = popen, host, port
        self.forked = not isinstance(popen, subprocess.Popen)
        self._stderr_tail = stderr_tail

    @property
    def pid(self) -> int:
        return self.popen.pid

    def alive(self) -> bool:
        """Whether the child is still running."""
        return self.popen.poll() is None

    def stderr(self) -> str:
        """The last lines the child wrote to its standard error."""
        return "".join(self._stderr_tail)

    def stop(self, timeout: float = 5.0) -> int | None:
        """Stop the child cleanly (close its stdin, then SIGTERM, then SIGKILL).

        Returns its exit code (None if it could not be reaped).
        """
        p = self.popen
        if p.poll() is None:
            try:
                p.stdin.close()
            except (OSError, ValueError):
                pass
            for step in (p.terminate, p.kill):
                try:
                    return p.wait(timeout)
                except subprocess.TimeoutExpired:
                    step()
            try:
                return p.wait(timeout)
            except subprocess.TimeoutExpired:  # pragma: no cover
                return None
        _close_pipes(p)
        return p.returncode

    def retire(self) -> None:
        """End the child without waiting for it: close its stdin (it shuts down by itself,
        in about 60 ms) and leave the waiting — SIGTERM, then SIGKILL, as :meth:`stop` —
        to a daemon thread. The parent goes on at once; were it to exit first, the child
        still sees end of file and ends."""
        popen = self.popen
        _live.discard(self)
        try:
            popen.stdin.close()
        except (OSError, ValueError):
            pass
        threading.Thread(target=_reap, args=(popen,), daemon=True,
                         name=f"robolang-server-{popen.pid}-reaper").start()

    def kill(self) -> None:
        """Kill the child at once (SIGKILL), as a crash would; for tests."""
        if self.popen.poll() is None:
            self.popen.kill()
        self.popen.wait(5.0)
        _close_pipes(self.popen)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()

    def __repr__(self):
        return (f"ServerProcess(pid={self.pid}, {self.host}:{self.port}, "
                f"alive={self.alive()})")


class LocalServer(NamedTuple):
    """What :func:`start_local_server` returns: unpacks as ``(process, host, port)``."""

    process: ServerProcess
    host: str
    port: int


def _close_pipes(p: subprocess.Popen):
    for stream in (p.stdin, p.stdout, p.stderr):
        try:
            if stream is not None:
                stream.close()
        except (OSError, ValueError):
            pass


def start_local_server(timeout: float = 10.0, *, host: str = "127.0.0.1",
                       args: tuple[str, ...] = (), python: str | None = None,
                       fork: bool = False) -> LocalServer:
    """Start ``python -m robolang.server`` on a free port of ``host`` and wait until it listens.

    Parameters
    ----------
    timeout : float
        Seconds to wait for the child's "listening" line.
    host : str
        Address the child binds (loopback by default).
    args : tuple of str
        Further command-line options for the child (e.g. ``("--max-request-mib", "4")``).
    python : str, optional
        The interpreter (``sys.executable`` by default).
    fork : bool
        Fork this process instead of starting a new interpreter, when that is safe
        (:func:`robolang.server.launch.fork_safe`: one thread, no numpy) and no other
        ``python`` is asked for; else the child is spawned as without it.

    Returns
    -------
    LocalServer
        ``(process, host, port)``; ``process.stop()`` ends it (it also ends when this
        process exits).

    Raises
    ------
    ServerUnavailable
        When the child exits or stays silent for ``timeout`` seconds.
    """
    popen = _launch(host, args, python, fork)
    return _await_listening(popen, host, timeout)


def _server_argv(host: str, args) -> list[str]:
    return ["--host", host, "--port", "0", "--watch-stdin", *args]


def _launch(host: str, args, python: str | None, fork: bool):
    """The child: forked when ``fork`` and safe, else a new interpreter (a Popen or
    :class:`~robolang.server.launch.ForkedProcess`, its three standard streams piped)."""
    if fork and python is None:
        from .launch import fork_safe, fork_server
        if fork_safe():
            try:
                return fork_server(_server_argv(host, args))
            except (OSError, RuntimeError) as exc:
                log.debug("cannot fork the compute server (%s); starting a new one", exc)
    return _spawn(host, args, python)


def _spawn(host: str, args, python: str | None) -> subprocess.Popen:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(
        [_PACKAGE_ROOT] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    env.setdefault("PYTHONUNBUFFERED", "1")
    cmd = [python or sys.executable, "-m", "robolang.server", *_server_argv(host, args)]
    try:
        # cwd: ``-m`` puts the working directory first on sys.path, so a child started from
        # inside another checkout would run that checkout's robolang
        return subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, env=env, start_new_session=True,
                                cwd=_PACKAGE_ROOT)
    except OSError as exc:
        raise ServerUnavailable(f"cannot start a compute server process: {exc}") from None


def _await_listening(popen, host: str, timeout: float) -> LocalServer:
    """Drain the child's output in daemon threads; wait for its "listening" line."""
    lines: queue.Queue = queue.Queue()
    tail: collections.deque = collections.deque(maxlen=50)
    threading.Thread(target=_drain_stdout, args=(popen.stdout, lines), daemon=True,
                     name=f"robolang-server-{popen.pid}-stdout").start()
    err_thread = threading.Thread(target=_drain_stderr, args=(popen.stderr, tail), daemon=True,
                                  name=f"robolang-server-{popen.pid}-stderr")
    err_thread.start()
    try:
        line = lines.get(timeout=timeout)
    except queue.Empty:
        line = None
    match = _LISTENING.match(line) if line else None
    handle = ServerProcess(popen, match.group(1) if match else host,
                           int(match.group(2)) if match else 0, tail)
    if match is None:
        why = ("did not report its port within %g s" % timeout if line is None and handle.alive()
               else "exited without reporting its port")
        handle.stop(timeout=2.0)
        err_thread.join(2.0)  # collect the whole of its stderr
        why += f" (exit code {popen.returncode})"
        raise ServerUnavailable(f"the compute server process {why}; its stderr:\n"
                                f"{handle.stderr()[-2000:]}")
    _live.add(handle)
    return LocalServer(handle, handle.host, handle.port)


def _reap(popen: subprocess.Popen, timeout: float = 2.0) -> None:
    for step in (popen.terminate, popen.kill):
        try:
            popen.wait(timeout)
            break
        except subprocess.TimeoutExpired:
            step()
    else:
        try:
            popen.wait(timeout)
        except subprocess.TimeoutExpired:  # pragma: no cover
            return
    _close_pipes(popen)


class BackgroundStart:
    """:func:`start_local_server` in a thread, so that the start of an embedded server
    (about 0.3 s: the child's own imports) overlaps with the parent's work until the
    first motion that is not a cache hit needs it (docs/performance.md, start-up).

    Parameters
    ----------
    timeout : float
        Seconds the child has to report its port.
    fork : bool
        Fork this process for the server, now, when that is safe (one thread, no numpy:
        ``robolang run``/``check`` before their heavy imports), instead of starting a new
        interpreter in the background (:func:`start_local_server`).
    """

    def __init__(self, timeout: float, *, fork: bool = True):
        self._lock = threading.Lock()
        self._cancelled = False
        self._value = (None, None)
        host, popen = "127.0.0.1", None
        if fork:
            from .launch import fork_safe, fork_server
            if fork_safe():         # before this object's thread starts
                try:
                    popen = fork_server(_server_argv(host, ()))
                except (OSError, RuntimeError) as exc:
                    log.debug("cannot fork the compute server (%s); starting a new one", exc)
        #: Whether the server is a fork of this process (else a new interpreter).
        self.forked = popen is not None
        self._linker = None         # the thread of link(), once begun
        self._link_value = None     # what link()'s function gave: (client, None) or (None, error)
        self._thread = threading.Thread(target=self._run, args=(timeout, host, popen),
                                        daemon=True, name="robolang-server-start")
        self._thread.start()

    def _run(self, timeout: float, host: str, popen) -> None:
        try:
            if popen is None:
                popen = _spawn(host, (), None)
            proc = _await_listening(popen, host, timeout).process
        except ServerUnavailable as exc:
            self._value = (None, exc)
            return
        with self._lock:
            cancelled = self._cancelled
            self._value = (proc, None)
        if cancelled:
            proc.retire()

    def result(self):
        """``(process, None)`` once the server listens, or ``(None, error)``."""
        self._thread.join()
        return self._value

    def link(self, open_client) -> None:
        """Once the server listens, call ``open_client(host, port)`` (connect and INIT) in
        a thread of its own, while this process goes on with its set-up; :meth:`take_link`
        hands over what it returned or raised (docs/performance.md, start-up). Once only;
        nothing after :meth:`cancel`."""
        with self._lock:
            if self._cancelled or self._linker is not None:
                return
            self._linker = threading.Thread(target=self._link, args=(open_client,),
                                            daemon=True, name="robolang-server-link")
        self._linker.start()

    def _link(self, open_client) -> None:
        proc, _ = self.result()
        if proc is None:
            return          # take_link gives None: the caller meets the start's error
        try:
            value = (open_client(proc.host, proc.port), None)
        except BaseException as exc:       # handed to the caller, raised there
            value = (None, exc)
        with self._lock:
            cancelled = self._cancelled
            self._link_value = None if cancelled else value
        if cancelled and value[0] is not None:
            value[0].close()

    def take_link(self):
        """What :meth:`link`'s function gave — ``(client, None)`` or ``(None, error)`` —
        once it is done; None when no link was begun or the server did not start. The
        client is the caller's from then on."""
        with self._lock:
            linker = self._linker
        if linker is None:
            return None
        linker.join()       # bounded: the start's timeout, then the client's own
        with self._lock:
            value, self._link_value = self._link_value, None
        return value

    def cancel(self) -> None:
        """End the server as soon as it is up (now, if it already is); do not wait for it.
        A client made by :meth:`link` and not taken is closed."""
        with self._lock:
            self._cancelled = True
            proc = self._value[0]
            value, self._link_value = self._link_value, None
        if value is not None and value[0] is not None:
            value[0].close()
        if proc is not None:
            proc.retire()


def _drain_stdout(stream, lines: queue.Queue):
    try:
        for raw in stream:
            lines.put(raw.decode("utf-8", "replace"))
    except (OSError, ValueError):
        pass
    finally:
        stream.close()
    lines.put("")  # EOF: the child is gone


def _drain_stderr(stream, tail: collections.deque):
    try:
        for raw in stream:
            text = raw.decode("utf-8", "replace")
            tail.append(text)
            log.debug("server: %s", text.rstrip())
    except (OSError, ValueError):
        pass
    finally:
        stream.close()


@atexit.register
def _stop_all():  # pragma: no cover - exercised at interpreter exit
    for handle in list(_live):
        try:
            handle.stop(timeout=2.0)
        except Exception:
            pass
