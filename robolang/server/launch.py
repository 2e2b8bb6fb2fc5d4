"""Starting the compute server's zygote process, without numpy or asyncio.

:class:`~robolang.server.worker.Zygote` runs :func:`~robolang.server.worker.zygote_main`
on its end of a ``SOCK_SEQPACKET`` socket pair. That child spends ≈ 0.15 s importing the
engine before it can take a job, and the server process itself ≈ 0.1 s importing numpy
and asyncio before it listens. ``python -m robolang.server`` therefore forks the zygote
first (:func:`fork_zygote`), with this module alone imported, and hands it to the server,
so that the two processes' imports overlap and the zygote skips an interpreter start
(docs/performance.md, start-up). :func:`launch_zygote` starts one as a new interpreter
(``python -m robolang.server.worker FD``): the server's way once it runs threads.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
from pathlib import Path

_ROOT = str(Path(__file__).resolve().parents[2])


def launch_zygote() -> tuple[subprocess.Popen, socket.socket]:
    """Start ``python -m robolang.server.worker FD``; return ``(popen, our_socket)``.

    The socket is the server's end of the control pair (blocking); the child ends when
    it closes. One BLAS/OpenMP thread per job: the kernel shares the cores between jobs.

    Raises
    ------
    OSError
        The child cannot be started.
    """
    ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(
        [_ROOT] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        env[var] = "1"
    try:
        # cwd: ``-m`` puts the working directory first on sys.path, so a child started from
        # inside another checkout would run that checkout's robolang
        popen = subprocess.Popen(
            [sys.executable, "-m", "robolang.server.worker", str(theirs.fileno())],
            pass_fds=(theirs.fileno(),), env=env, stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL, cwd=_ROOT)
    except BaseException:
        ours.close()
        raise
    finally:
        theirs.close()
    return popen, ours


class ForkedZygote:
    """A :class:`subprocess.Popen`-like handle (``pid``, ``returncode``, ``poll``, ``wait``,
    ``kill``) of a zygote forked by :func:`fork_zygote`."""

    def __init__(self, pid: int):
        self.pid = pid
        self.returncode: int | None = None

    def poll(self) -> int | None:
        if self.returncode is None:
            try:
                pid, status = os.waitpid(self.pid, os.WNOHANG)
            except ChildProcessError:
                self.returncode = -1
                return self.returncode
            if pid:
                self.returncode = os.waitstatus_to_exitcode(status)
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        """The exit code once the child has ended; TimeoutExpired after ``timeout`` s."""
        import time
        end = None if timeout is None else time.monotonic() + timeout
        while self.poll() is None:
            if end is not None and time.monotonic() >= end:
                raise subprocess.TimeoutExpired(f"zygote {self.pid}", timeout)
            time.sleep(0.005)
        return self.returncode

    def kill(self) -> None:
        if self.poll() is None:
            try:
                os.kill(self.pid, 9)
            except ProcessLookupError:
                pass


def fork_zygote() -> tuple[ForkedZygote, socket.socket]:
    """:func:`launch_zygote` by ``fork`` instead of a new interpreter: the child skips the
    interpreter's start and ``site`` (≈ 40–60 ms of CPU) and imports the engine itself.

    Only for a process that has no other thread and has imported neither numpy nor the
    engine yet (``python -m robolang.server`` before anything else): a fork copies one
    thread, and the child should not share the parent's numerical libraries' state. The
    child's standard input and output are ``/dev/null`` (standard error stays), as with
    :func:`launch_zygote`.

    Raises
    ------
    OSError
        The fork failed.
    RuntimeError
        Another thread runs, or numpy is imported already.
    """
    import threading
    if threading.active_count() > 1 or "numpy" in sys.modules:
        raise RuntimeError("fork_zygote needs a process with one thread and no numpy")
    ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    try:
        pid = os.fork()
    except BaseException:
        ours.close()
        theirs.close()
        raise
    if pid == 0:                                     # the zygote
        code = 1
        try:
            ours.close()
            null = os.open(os.devnull, os.O_RDWR)
            os.dup2(null, 0)
            os.dup2(null, 1)
            os.close(null)
            for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
                os.environ[var] = "1"
            from .worker import zygote_main
            code = zygote_main(theirs.detach())
        except BaseException:
            code = 1
        finally:
            os._exit(code)
    theirs.close()
    return ForkedZygote(pid), ours
