"""Starting the compute server's zygote process, without numpy or asyncio.

:class:`~robolang.server.worker.Zygote` runs :func:`~robolang.server.worker.zygote_main`
on its end of a ``SOCK_SEQPACKET`` socket pair. That child spends ≈ 0.15 s importing the
engine before it can take a job, and the server process itself ≈ 0.1 s importing numpy
and asyncio before it listens. ``python -m robolang.server`` therefore forks the zygote
first (:func:`fork_zygote`), with this module alone imported, and hands it to the server,
so that the two processes' imports overlap and the zygote skips an interpreter start
(docs/performance.md, start-up). :func:`launch_zygote` starts one as a new interpreter
(``python -m robolang.server.worker FD``): the server's way once it runs threads.

:func:`fork_server` does the same one level up: ``robolang run``/``check`` fork themselves
for their embedded server before their own heavy imports, and the child runs
:func:`run_server`, the body of ``python -m robolang.server`` (docs/protocol.md §8).
"""

from __future__ import annotations

import os
import signal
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


class ForkedProcess:
    """A :class:`subprocess.Popen`-like handle (``pid``, ``returncode``, ``stdin``,
    ``stdout``, ``stderr``, ``poll``, ``wait``, ``terminate``, ``kill``) of a child made by
    ``fork`` (:func:`fork_zygote`, :func:`fork_server`); this process reaps it.

    Parameters
    ----------
    pid : int
    stdin, stdout, stderr : file objects, optional
        This process's ends of the child's standard streams (binary files).
    """

    def __init__(self, pid: int, stdin=None, stdout=None, stderr=None):
        self.pid = pid
        self.returncode: int | None = None
        self.stdin, self.stdout, self.stderr = stdin, stdout, stderr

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
                raise subprocess.TimeoutExpired(f"process {self.pid}", timeout)
            time.sleep(0.005)
        return self.returncode

    def send_signal(self, sig: int) -> None:
        if self.poll() is None:
            try:
                os.kill(self.pid, sig)
            except ProcessLookupError:
                pass

    def terminate(self) -> None:
        self.send_signal(signal.SIGTERM)

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)


#: The zygote's handle (:func:`fork_zygote`).
ForkedZygote = ForkedProcess


def fork_safe() -> bool:
    """Whether this process may fork a child that goes on running Python: it has one
    thread (a fork copies only the calling one, so a lock another thread holds would stay
    held in the child forever) and has imported neither numpy nor the engine (their
    numerical libraries' threads and state are not the child's to share)."""
    import threading
    return threading.active_count() == 1 and "numpy" not in sys.modules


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
    if not fork_safe():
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


def run_server(argv: list[str]) -> int:
    """``python -m robolang.server [options]``, and the body of a server forked by
    :func:`fork_server`: the allocator setting of robolang's processes
    (:func:`robolang.memory.retain_freed_memory`), the zygote forked first (before numpy
    and asyncio are imported), then the server, which takes it over. A usage error or a
    failed bind ends the server, and the zygote with it (its control socket closes).

    Returns the exit status.
    """
    from ..blas import single_threaded_blas
    single_threaded_blas()      # before numpy, for the zygote too (robolang/blas.py)
    from ..memory import retain_freed_memory
    retain_freed_memory()
    zygote = None
    if not {"-h", "--help"} & set(argv):
        try:
            zygote = fork_zygote()      # one thread, no numpy yet: a fork is safe here
        except (OSError, RuntimeError):
            zygote = None       # the server launches it itself (and reports why not)
    from .cli import main
    return main(list(argv), zygote=zygote)


def fork_server(argv: list[str]) -> ForkedProcess:
    """``python -m robolang.server ARGV`` as a fork of this process: the child skips an
    interpreter start, ``site`` and the imports this process has made already (≈ 40–60 ms
    of CPU), and is otherwise the same server (docs/performance.md, start-up).

    The child starts a new session (a Ctrl-C at the terminal reaches this process only),
    its standard input, output and error are pipes to this process (the returned handle's
    ``stdin``, ``stdout``, ``stderr``, as :class:`subprocess.Popen` with ``PIPE``), every
    other descriptor is closed (as ``close_fds``), and then it runs :func:`run_server`
    and ends with its status (``os._exit``: this process's exit handlers are not its own).
    Buffered output of this process is flushed first, so that the child cannot write it
    a second time.

    Only for a process with one thread that has not imported numpy
    (:func:`fork_safe`); the caller falls back to a new interpreter otherwise.

    Raises
    ------
    RuntimeError
        The process is not :func:`fork_safe`.
    OSError
        A pipe or the fork failed.
    """
    if not fork_safe():
        raise RuntimeError("fork_server needs a process with one thread and no numpy")
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError, AttributeError):
            pass
    fds: list[int] = []
    try:
        for _ in range(3):
            fds += os.pipe()
        pid = os.fork()
    except BaseException:
        for fd in fds:
            os.close(fd)
        raise
    in_r, in_w, out_r, out_w, err_r, err_w = fds
    if pid == 0:                                     # the server
        _server_child(in_r, out_w, err_w, argv)     # never returns
    for fd in (in_r, out_w, err_w):
        os.close(fd)
    return ForkedProcess(pid, stdin=open(in_w, "wb"), stdout=open(out_r, "rb"),
                         stderr=open(err_r, "rb"))


def _server_child(stdin: int, stdout: int, stderr: int, argv: list[str]):
    """The forked server's life (:func:`fork_server`); ends the process."""
    code = 1
    try:
        import gc
        # the parent's objects are never collected here: one that owned a descriptor
        # closed below cannot close a number reused since (and their pages stay shared)
        gc.freeze()
        os.setsid()
        try:                    # `ps -o comm`, `top`: not a second `robolang run`
            with open("/proc/self/comm", "w") as comm:
                comm.write("robolang-server")
        except OSError:
            pass
        for fd, target in ((stdin, 0), (stdout, 1), (stderr, 2)):
            os.dup2(fd, target)
        _close_descriptors_above(2)
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        sys.stdin = sys.__stdin__ = open(0, "r", encoding="utf-8", closefd=False)
        sys.stdout = sys.__stdout__ = open(1, "w", buffering=1, encoding="utf-8",
                                           closefd=False)
        sys.stderr = sys.__stderr__ = open(2, "w", buffering=1, encoding="utf-8",
                                           errors="backslashreplace", closefd=False)
        os.environ["PYTHONUNBUFFERED"] = "1"         # as the spawned server's environment
        sys.argv = [str(Path(__file__).with_name("__main__.py")), *argv]
        code = run_server(list(argv))
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 0 if exc.code is None else 1
    except BaseException:
        try:
            import traceback
            traceback.print_exc()
        except BaseException:
            pass
        code = 1
    finally:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except BaseException:
                pass
        os._exit(code)


def _close_descriptors_above(low: int) -> None:
    """Close every open file descriptor above ``low`` (``/proc/self/fd``, else a range)."""
    try:
        fds = [int(name) for name in os.listdir("/proc/self/fd")]
    except OSError:
        os.closerange(low + 1, 4096)
        return
    for fd in fds:
        if fd > low:
            try:
                os.close(fd)
            except OSError:
                pass            # the listing's own descriptor, closed already
