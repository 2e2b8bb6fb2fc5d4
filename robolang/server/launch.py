"""Launching the compute server's zygote process, without numpy or asyncio.

:class:`~robolang.server.worker.Zygote` runs ``python -m robolang.server.worker FD`` on
its end of a ``SOCK_SEQPACKET`` socket pair. That child spends ≈ 0.15 s importing the
engine before it can take a job, and the server process itself ≈ 0.1 s importing numpy
and asyncio before it listens. ``python -m robolang.server`` therefore launches the
zygote first, with this module alone imported, and hands it to the server, so that the
two processes' imports overlap (docs/performance.md, start-up).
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
