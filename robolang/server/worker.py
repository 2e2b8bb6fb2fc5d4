"""Computing each request in a child process with hard resource limits.

The compute server's event loop never plans, builds a robot or computes torques itself:
every INIT and COMPUTE runs in a *job*, a child process forked from one pre-loaded
*zygote* process (``python -m robolang.server.worker FD``) that has imported the robot and
motion layers once. A fork shares those pages copy-on-write, so a job starts in a few
milliseconds, and when it ends every byte it allocated goes back to the system. The zygote
keeps one *spare* forked ahead, warmed up on a tiny motion and waiting for its job, so that
neither the fork nor the first copy-on-write faults are on a client's critical path.

Each job gets, from the kernel (docs/security.md §3):

- a CPU-time timer (``ITIMER_PROF``): at ``nice_after`` seconds of CPU the job lowers its
  own priority to nice 19, so that short requests of other connections overtake long ones
  (the kernel's scheduler interleaves the work of different connections); at ``cpu``
  seconds it stops with ``ERROR cpu-budget``; ``RLIMIT_CPU`` is the kernel's backstop
  (SIGXCPU about a second later, SIGKILL a second after that) for a job stuck in a long C
  call;
- ``RLIMIT_AS``: its address space may grow by at most ``mem`` bytes; an allocation beyond
  fails (MemoryError → ``ERROR too-large``);
- a wall-clock timer (``ITIMER_REAL``): ``ERROR timeout`` after ``wall`` seconds.

The zygote talks to the server over a ``SOCK_SEQPACKET`` socket pair: the server sends
``{"op": "run", "job": id, "cpu": s, "wall": s, "mem": bytes, "nice_after": s,
"frames": k, "max_request_bytes": b, "max_reply_bytes": b}`` with the job's own stream socket attached
(``SCM_RIGHTS``), or ``{"op": "cancel", "job": id}``; the zygote answers ``{"ready": true}``
once after start-up and ``{"exit": id, "status": st}`` whenever a job ends (``st`` as
``os.waitstatus_to_exitcode``: negative for a signal). The job reads ``k`` request frames
(an INIT, then optionally a COMPUTE) from its socket and writes exactly one reply frame.
The zygote exits, killing its jobs, when the server's end of the pair closes.
"""

from __future__ import annotations

import gc
import json
import os
import resource
import select
import signal
import socket
import sys
import time

from . import messages as M
from . import protocol as P

#: Most joints of a robot the server builds (INIT): more is ``ERROR too-large``.
MAX_JOINTS = 32


def working_bytes(m: float, n: int) -> float:
    """Estimated peak working memory of computing ``m`` samples for ``n`` joints, bytes:
    ``m·(2048 + 64·n + 8·n²)`` — 2.6 kB per sample for the IRB-6, 12 kB at 32 joints.

    Measured peaks (``ru_maxrss`` of ``compute`` with torques, docs/security.md §3) are
    0.75–1.1 kB per sample at 5 joints, 3.5 kB at 32 and 11.7 kB at 64; the estimate stays
    above them with a margin for the check's temporaries.
    """
    return float(m) * (2048.0 + 64.0 * n + 8.0 * n * n)


class _Budget(BaseException):
    """Raised in a job by its signal handlers (a BaseException, so that no ``except
    Exception`` inside the engine swallows it)."""

    def __init__(self, code: str, text: str):
        super().__init__(text)
        self.code, self.text = code, text


# ---------------------------------------------------------------------- the job

def _recv_exactly(sock: socket.socket, n: int) -> bytearray:
    buf = bytearray(n)
    view, got = memoryview(buf), 0
    while got < n:
        k = sock.recv_into(view[got:], n - got)
        if k == 0:
            raise EOFError("the server closed the job socket")
        got += k
    return buf


def _read_frame(sock: socket.socket, limits: P.Limits) -> P.Message:
    prefix = _recv_exactly(sock, P.PREFIX_SIZE)
    hlen, plen = P.parse_prefix(bytes(prefix), limits)
    body = _recv_exactly(sock, hlen + plen)
    return P.decode(bytes(prefix) + bytes(body), limits, allowed_types=P.REQUEST_TYPES)


def _joint_count(init: P.Message) -> int | None:
    """The joint count an INIT describes (rows of ``dyn``, else columns of ``qlim``)."""
    dyn = init.arrays.get("dyn")
    if dyn is not None and dyn.ndim >= 1:
        return int(dyn.shape[0])
    qlim = init.arrays.get("qlim")
    if qlim is not None and qlim.ndim >= 1:
        return int(qlim.shape[-1])
    return None


def _answer(spec: dict, frames: list[P.Message]) -> P.Message:
    """The reply of one job: READY for an INIT alone, else the COMPUTE's answer."""
    from ..errors import MotionRefused
    init = frames[0]
    rid = frames[-1].id
    n = _joint_count(init)
    if n is not None and n > MAX_JOINTS:
        return M.error_message(P.E_TOO_LARGE, f"a robot of {n} joints: the compute server "
                                              f"builds robots of at most {MAX_JOINTS} joints",
                               rid)
    try:
        robot = M.robot_from_message(init)
    except MotionRefused as exc:  # pragma: no cover - robots do not refuse
        return M.refused_message(exc, rid)
    except Exception as exc:
        code = getattr(exc, "code", None)
        if isinstance(exc, P.ProtocolError) and isinstance(code, str):
            return M.error_message(code, str(exc), rid)
        return M.error_message(P.E_BAD_ROBOT, f"robot description rejected: "
                                              f"{type(exc).__name__}: {exc}", rid)
    if robot.n > MAX_JOINTS:
        return M.error_message(P.E_TOO_LARGE, f"a robot of {robot.n} joints: the compute "
                                              f"server builds robots of at most {MAX_JOINTS} "
                                              f"joints", rid)
    if len(frames) == 1:
        return P.Message("READY", rid, M.robot_summary(robot))
    return _compute(spec, robot, frames[1])


def _compute(spec: dict, robot, message: P.Message) -> P.Message:
    if message.kind == M.PLAN_KIND:
        return _plan(spec, robot, message)
    from ..errors import MotionRefused
    from ..motion import compute
    from ..motion.requests import request_samples
    start = time.perf_counter()
    max_reply = int(spec["max_reply_bytes"])
    max_samples = max(1, max_reply // M.trajectory_bytes(1, robot.n))  # ≤ MAX_SAMPLES in compute
    why = M.reply_limit_text("the server's", max_reply, robot.n)
    try:
        request = M.request_from_message(message, max_samples, why)
        m = request_samples(request)
        need = working_bytes(m, robot.n)
        if need > spec["mem"]:
            return M.error_message(
                P.E_TOO_LARGE,
                f"motion of {m:,.0f} samples for {robot.n} joints needs about "
                f"{need / P.MIB:,.0f} MiB of working memory; the compute server allows "
                f"{spec['mem'] / P.MIB:,.0f} MiB per request; split it into shorter motions "
                f"or use a larger dt", message.id)
        trajectory = compute(robot, request, max_samples=max_samples, poses=False)
    except MotionRefused as exc:
        return M.refused_message(exc, message.id)
    except MemoryError:
        return M.error_message(P.E_TOO_LARGE, f"the computation needed more than the "
                                              f"memory budget of {spec['mem'] / P.MIB:,.0f} "
                                              f"MiB per request", message.id)
    except Exception as exc:
        return M.error_for_exception(exc, message.id)
    reply = M.trajectory_message(trajectory, message.id)
    reply.params[M.INFO_PREFIX + "compute_s"] = time.perf_counter() - start
    return reply


def _collision_model(robot, grip: float, message: P.Message):
    """The robot's collision model for a plan — never from a file named on the wire: a DH
    robot's from its description with robolang's primitive shapes
    (:func:`robolang.scene.robot_collision_model`); any other robot's (a URDF robot, whose
    collision geometry are meshes) from the shapes the request carries
    (:func:`robolang.server.messages.collision_from_arrays`), else ``bad-request``."""
    from ..errors import InputError
    from ..scene import robot_collision_model
    if getattr(robot, "dh", None) is not None:
        if "shapes" in message.arrays:
            raise InputError("a robot with a DH table takes no collision shapes: the server "
                             "builds them from its description")
        return robot_collision_model(robot, grip=grip)
    if "shapes" not in message.arrays:
        raise InputError(f"{getattr(robot, 'name', 'this robot')} ({robot.kind}) has no DH "
                         f"table: its plan request must carry its collision shapes "
                         f"('shapes', 'vertices', 'links'); the server reads no mesh")
    return M.collision_from_arrays(robot, message.params, message.arrays)


def _plan(spec: dict, robot, message: P.Message) -> P.Message:
    """A planned joint motion (``JPOS … AVOID``): the scene of the request, OMPL's
    RRT-Connect within the planning budget (the server's bound), the path timed and checked
    (:func:`robolang.scene.plan.plan_motion`), all within the job's CPU and memory budgets."""
    from ..errors import MotionRefused
    start = time.perf_counter()
    max_reply = int(spec["max_reply_bytes"])
    max_samples = max(1, max_reply // M.trajectory_bytes(1, robot.n))
    try:
        from ..motion.trajectory import check_sample_count
        from ..scene import World
        from ..scene.plan import plan_motion
        r = M.plan_request_from_message(message, robot.n,
                                        max_budget=float(spec.get("plan_budget", 10.0)))
        why = M.reply_limit_text("the server's", max_reply, robot.n)
        if r["time"] is not None:
            check_sample_count(r["time"], r["dt"], max_samples, why=why)
        world = World(_collision_model(robot, r["grip"], message), r["scene"], threads=1)
        traj, p = plan_motion(robot, world, r["q0"], r["q1"], t=r["time"], speed=r["speed"],
                              dt=r["dt"], seed=r["seed"], budget_s=r["budget"])
        check_sample_count(traj.duration, r["dt"], max_samples, why=why)
    except MotionRefused as exc:
        return M.refused_message(exc, message.id)
    except MemoryError:
        return M.error_message(P.E_TOO_LARGE, f"the plan needed more than the memory budget "
                                              f"of {spec['mem'] / P.MIB:,.0f} MiB per request",
                               message.id)
    except Exception as exc:
        return M.error_for_exception(exc, message.id)
    reply = M.plan_reply(traj, p.waypoints, message.id)
    reply.params[M.INFO_PREFIX + "compute_s"] = time.perf_counter() - start
    reply.params[M.INFO_PREFIX + "plan_s"] = float(p.planning_time)
    return reply


def _set_limits(spec: dict) -> None:
    """The job's limits: a CPU-time timer (``ITIMER_PROF``, all threads, microsecond
    resolution) first at ``nice_after`` (the job drops to nice 19), then at ``cpu``
    (``ERROR cpu-budget``); ``RLIMIT_CPU`` one second later as the kernel's backstop
    (SIGXCPU, and SIGKILL a second after that); ``RLIMIT_AS``; a wall-clock timer."""
    cpu, nice_after = float(spec["cpu"]), float(spec["nice_after"])
    stage = [0 if nice_after < cpu else 1]

    def budget_exceeded(signum=None, frame=None):
        raise _Budget(P.E_CPU_BUDGET, f"the computation exceeded its CPU budget of {cpu:g} s")

    def on_prof(signum, frame):
        if stage[0] == 0:
            stage[0] = 1
            try:
                os.setpriority(os.PRIO_PROCESS, 0, 19)
            except OSError:
                pass
            signal.setitimer(signal.ITIMER_PROF, max(cpu - nice_after, 1e-3))
            return
        budget_exceeded()

    def on_alarm(signum, frame):
        raise _Budget(P.E_TIMEOUT, f"computation exceeded {spec['wall']:g} s")

    signal.signal(signal.SIGPROF, on_prof)
    signal.signal(signal.SIGXCPU, budget_exceeded)
    signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_PROF, nice_after if stage[0] == 0 else cpu)
    soft = int(cpu + time.process_time()) + 2
    resource.setrlimit(resource.RLIMIT_CPU, (soft, soft + 1))
    signal.setitimer(signal.ITIMER_REAL, float(spec["wall"]))
    try:
        with open("/proc/self/statm") as f:
            vsize = int(f.read().split()[0]) * resource.getpagesize()
        limit = vsize + int(spec["mem"])
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    except (OSError, ValueError):  # pragma: no cover - not Linux
        pass


def _clear_timers() -> None:
    signal.setitimer(signal.ITIMER_REAL, 0)
    signal.setitimer(signal.ITIMER_PROF, 0)
    for sig in (signal.SIGXCPU, signal.SIGPROF, signal.SIGALRM):
        signal.signal(sig, signal.SIG_IGN)


def _run_job(spec: dict, sock: socket.socket) -> None:
    """Body of a forked job: read the frames, answer, exit (never returns)."""
    code = 0
    rid = None
    try:
        limits = P.Limits(max_payload_bytes=int(spec["max_request_bytes"]), allow_inf=True)
        frames = [_read_frame(sock, limits) for _ in range(int(spec["frames"]))]
        rid = frames[-1].id
        try:
            _set_limits(spec)
            reply = _answer(spec, frames)
            _clear_timers()  # a budget signal before this line still lands in the excepts
        except _Budget as exc:
            _clear_timers()
            reply = M.error_message(exc.code, exc.text, rid)
        except MemoryError:
            _clear_timers()
            reply = M.error_message(
                P.E_TOO_LARGE, f"the computation needed more than the memory budget of "
                               f"{int(spec['mem']) // P.MIB:,} MiB per request", rid)
        parts = P.encode_parts(reply)
        for part in parts:
            sock.sendall(part)
    except BaseException:  # the server sees a job without a reply and says so
        code = 1
    finally:
        os._exit(code)


# ---------------------------------------------------------------------- the zygote

def _preload() -> None:
    """What every job needs, imported once before the zygote says it is ready, and the
    default robot's inverse dynamics program traced (``robolang.robot.rnea_program``,
    ≈ 5 ms, which every job of that robot would otherwise pay for its first long motion)."""
    from .. import motion, robot  # noqa: F401
    from ..motion import requests  # noqa: F401
    _trace_dynamics("irb6")


def _trace_dynamics(name: str) -> None:
    """Trace robot ``name``'s inverse dynamics program here, so that every job forked
    later finds it (jobs build their robot from the INIT; the program is kept by model
    content)."""
    import numpy as np
    from ..robot import load
    from ..robot.dynamics import _PROGRAM_MIN
    try:
        r = load(name)
    except Exception:       # a robot whose optional package is missing: nothing to trace
        return
    z = np.zeros((_PROGRAM_MIN, r.n))    # a batch long enough for the program
    r.rne(z, z, z)


#: Seconds without a job (running or requested) before the zygote does its idle preload.
IDLE_PRELOAD_S = 0.5


def _idle_steps():
    """The zygote's idle preload, one step at a time (each ≤ ≈ 45 ms of CPU, so that a job
    that comes meanwhile waits for one step at most): the planner and OMPL's bindings (when
    installed) — only a planned motion (``JPOS … AVOID``) needs them, so they are kept off
    the start, where the first INIT waits for the zygote; a plan job forked before imports
    them itself — then the other built-in robots' inverse dynamics
    programs (``robolang.robot.rnea_program``, ≈ 4–8 ms each, which a job then finds
    instead of tracing it for its first long motion)."""
    def planner():
        from ..scene.plan import ompl_available
        ompl_available()
    yield planner
    from ..robot import URDF_MODELS
    for name in ("puma560", "stanford") + URDF_MODELS:
        yield lambda name=name: _trace_dynamics(name)


def _idle_preload() -> None:
    """The whole idle preload at once (:func:`_idle_steps`)."""
    for step in _idle_steps():
        step()
    gc.collect()
    gc.freeze()


def zygote_main(fd: int) -> int:
    """Serve jobs on control socket ``fd`` until its peer closes it."""
    ctl = socket.socket(fileno=fd)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the server decides when we stop
    _preload()
    # Move every object into the permanent generation, so that a job's garbage collections
    # never walk (and so copy-on-write copy) the zygote's pages.
    gc.collect()
    gc.freeze()
    jobs: dict[int, int] = {}  # pid -> job id
    stopped: set[int] = set()  # long jobs paused while a short one runs
    spare = None  # (pid, socket): a child forked ahead, warmed up, waiting for its job
    steps = _idle_steps()  # the idle preload, until it is done (then None)
    busy = time.monotonic()  # when the zygote last had a job running or requested
    try:
        spare = _fork_spare(ctl)
        ctl.send(json.dumps({"ready": True}).encode())
        while True:
            if jobs:
                timeout = 0.02
            elif steps is not None:
                timeout = max(0.0, busy + IDLE_PRELOAD_S - time.monotonic())
            else:
                timeout = 1.0
            ready, _, _ = select.select([ctl], [], [], timeout)
            _reap(ctl, jobs)
            _schedule(jobs, stopped)
            if jobs or ready:
                busy = time.monotonic()
            if not ready:
                if (not jobs and steps is not None
                        and time.monotonic() - busy >= IDLE_PRELOAD_S):
                    step = next(steps, None)
                    if step is None:        # all done: freeze, and a spare that has it all
                        steps = None
                        gc.collect()
                        gc.freeze()
                        spare = _replace_spare(ctl, spare)
                    else:
                        try:
                            step()
                        except Exception:   # a preload that fails leaves it to the jobs
                            pass
                continue
            try:
                data, fds, _, _ = socket.recv_fds(ctl, 4096, 1)
            except OSError:
                break
            if not data:
                break
            try:
                spec = json.loads(data)
            except ValueError:
                for f in fds:
                    os.close(f)
                continue
            if spec.get("op") == "cancel":
                for pid, job in list(jobs.items()):
                    if job == spec.get("job"):
                        try:
                            os.kill(pid, signal.SIGKILL)
                        except OSError:
                            pass
                continue
            if spec.get("op") != "run" or len(fds) != 1:
                for f in fds:
                    os.close(f)
                continue
            pid = None
            if spare is not None:  # hand the job to the waiting spare
                spare_pid, spare_sock = spare
                spare = None
                try:
                    socket.send_fds(spare_sock, [data], [fds[0]])
                    pid = spare_pid
                except OSError:
                    pass
                spare_sock.close()
            if pid is None:
                pid = os.fork()
                if pid == 0:
                    try:
                        ctl.close()
                        signal.signal(signal.SIGINT, signal.SIG_DFL)
                        _run_job(spec, socket.socket(fileno=fds[0]))
                    finally:
                        os._exit(1)
            os.close(fds[0])
            jobs[pid] = spec.get("job")
            _schedule(jobs, stopped)
            spare = _fork_spare(ctl)
    except OSError:  # the server is gone
        pass
    finally:
        if spare is not None:
            jobs[spare[0]] = None
        for pid in jobs:
            try:
                os.kill(pid, signal.SIGKILL)
            except OSError:
                pass
        for pid in list(jobs):
            try:
                os.waitpid(pid, 0)
            except OSError:
                pass
    return 0


def _fork_spare(ctl: socket.socket):
    """Fork the next job ahead of its request: it warms up (runs a tiny motion, so that the
    copy-on-write faults of the engine's pages happen now, not while a client waits) and
    blocks until the zygote hands it a job spec and socket. Returns ``(pid, socket)``."""
    ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    pid = os.fork()
    if pid == 0:
        try:
            ctl.close()
            ours.close()
            signal.signal(signal.SIGINT, signal.SIG_DFL)
            try:
                _warm_up()
            except Exception:
                pass
            data, fds, _, _ = socket.recv_fds(theirs, 4096, 1)
            theirs.close()
            if data and len(fds) == 1:
                _run_job(json.loads(data), socket.socket(fileno=fds[0]))
        finally:
            os._exit(1)
    theirs.close()
    return pid, ours


def _replace_spare(ctl: socket.socket, spare):
    """End the waiting spare (forked before the planner was imported) and fork a new one."""
    if spare is not None:
        pid, sock = spare
        sock.close()
        try:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
        except OSError:
            pass
    return _fork_spare(ctl)


def _warm_up() -> None:
    """Plan, add torques to and check a 0.3 s motion of the IRB-6 (a few milliseconds).

    The motion passes the check (0.01 rad in 0.3 s, tacc 0.05 s), so that planning and the
    torques run too: a refused one stops at the kinematic check, before either."""
    import numpy as np
    from ..motion import JointRequest, compute
    from ..robot import load
    robot = load("irb6")
    q = np.asarray(robot.home(), dtype=float)
    compute(robot, JointRequest(np.array([q, q + 0.01]), np.array([0.3]), tacc=0.05))


def _schedule(jobs: dict[int, int], stopped: set[int]) -> None:
    """While a short job runs (one still at nice 0, below ``nice_after`` of CPU), the long
    ones (at nice 19) are paused (SIGSTOP), so that on a machine with few cores — or two
    hyperthreads of one — they take neither a core nor its caches from it; they continue
    (SIGCONT) when no short job is left. Their CPU budget does not run while paused; their
    wall-clock limit does."""
    stopped.intersection_update(jobs)
    short, long_ = False, []
    for pid in jobs:
        try:
            nice = os.getpriority(os.PRIO_PROCESS, pid)
        except OSError:
            continue
        if nice < 19:
            short = True
        elif pid not in stopped:
            long_.append(pid)
    if short:
        for pid in long_:
            try:
                os.kill(pid, signal.SIGSTOP)
                stopped.add(pid)
            except OSError:
                pass
    elif stopped:
        for pid in stopped:
            try:
                os.kill(pid, signal.SIGCONT)
            except OSError:
                pass
        stopped.clear()


def _reap(ctl: socket.socket, jobs: dict[int, int]) -> None:
    while jobs:
        try:
            pid, status = os.waitpid(-1, os.WNOHANG)
        except ChildProcessError:
            jobs.clear()
            return
        if pid == 0:
            return
        job = jobs.pop(pid, None)
        try:
            ctl.send(json.dumps({"exit": job,
                                 "status": os.waitstatus_to_exitcode(status)}).encode())
        except OSError:
            pass


if __name__ == "__main__":
    # os._exit: the zygote has nothing to flush or finalise, and interpreter finalisation
    # would only make extension modules (OMPL's bindings) print their shutdown notes
    status = zygote_main(int(sys.argv[1]))
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(status)


# ---------------------------------------------------------------------- the server's side

class JobFailed(Exception):
    """A job ended without a reply: ``code`` (protocol error code) and a message."""

    def __init__(self, code: str, text: str):
        super().__init__(text)
        self.code = code


class Reply:
    """A job's reply frame as it came from the job: ``head`` (prefix and header bytes),
    the validated ``header`` and the ``payload`` buffer (an anonymous ``mmap`` for large
    payloads, so that closing it returns the memory to the system at once)."""

    def __init__(self, head: bytes, header: P.Header, payload):
        self.head, self.header, self.payload = head, header, payload

    @property
    def size(self) -> int:
        return len(self.head) + len(self.payload)

    def message(self, limits: P.Limits) -> P.Message:
        """The decoded message (small replies: READY, REFUSED, ERROR)."""
        return P.to_message(self.header, P.decode_payload(self.header, bytearray(self.payload),
                                                          limits))

    def close(self) -> None:
        payload, self.payload = self.payload, b""
        close = getattr(payload, "close", None)
        if close is not None:
            try:
                close()
            except BufferError:  # a view is still alive: the mmap goes with its last view
                pass


#: Payloads at least this large are received into an anonymous mmap.
_MMAP_BYTES = 1 << 20


class Zygote:
    """The server's handle on its zygote process (start it lazily, run jobs, stop it).

    All methods but :meth:`stop` run on the server's event loop.
    """

    def __init__(self, *, start_timeout: float = 60.0, launched=None):
        self.start_timeout = start_timeout
        #: ``(popen, socket)`` of a zygote launched before the event loop ran
        #: (:func:`robolang.server.launch.launch_zygote`); the first start takes it over.
        self._launched = launched
        self._popen = None
        self._ctl: socket.socket | None = None
        self._ready = None
        self._exits: dict[int, object] = {}
        self._ids = iter(range(1, 1 << 62))
        self._loop = None

    def _spawn(self) -> None:
        import asyncio
        from .launch import launch_zygote
        self._loop = asyncio.get_running_loop()
        launched, self._launched = self._launched, None
        self._popen, ours = launched if launched is not None else launch_zygote()
        ours.setblocking(False)
        self._ctl = ours
        self._ready = asyncio.Event()
        self._loop.add_reader(ours.fileno(), self._on_ctl)

    def _on_ctl(self) -> None:
        while self._ctl is not None:
            try:
                data = self._ctl.recv(4096)
            except BlockingIOError:
                return
            except OSError:
                data = b""
            if not data:
                self._lost()
                return
            try:
                msg = json.loads(data)
            except ValueError:
                continue
            if msg.get("ready"):
                self._ready.set()
            elif "exit" in msg:
                fut = self._exits.get(msg["exit"])
                if fut is not None and not fut.done():
                    fut.set_result(int(msg.get("status", -1)))

    def _lost(self) -> None:
        """The zygote is gone: fail every job that waits for it; the next job restarts it."""
        ctl, self._ctl = self._ctl, None
        if ctl is not None:
            try:
                self._loop.remove_reader(ctl.fileno())
            except (ValueError, OSError):
                pass
            ctl.close()
        for fut in self._exits.values():
            if not fut.done():
                fut.set_result(None)
        if self._popen is not None:
            popen, self._popen = self._popen, None
            try:
                popen.kill()
                popen.wait(2.0)
            except (OSError, Exception):
                pass

    async def _ensure(self) -> None:
        import asyncio
        if self._ctl is None or (self._popen is not None and self._popen.poll() is not None):
            self._lost()
            self._spawn()
        try:
            await asyncio.wait_for(self._ready.wait(), self.start_timeout)
        except asyncio.TimeoutError:
            self._lost()
            raise JobFailed(P.E_INTERNAL, "the compute worker did not start") from None

    def start(self) -> None:
        """Start the zygote now (it imports the engine while the server waits for clients)."""
        if self._ctl is None:
            self._spawn()

    async def run(self, frames: list[bytes], spec: dict, reply_limits: P.Limits) -> Reply:
        """Run one job on ``frames`` (encoded request frames) and return its reply.

        Raises
        ------
        JobFailed
            The job ended without a complete reply (killed at its CPU limit, crashed).
        ProtocolError
            The job's reply is not a valid frame (a bug).
        """
        import asyncio
        import mmap
        await self._ensure()
        loop = asyncio.get_running_loop()
        job = next(self._ids)
        exit_status = loop.create_future()
        self._exits[job] = exit_status
        ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_STREAM)
        payload = b""
        done = False
        try:
            try:
                socket.send_fds(self._ctl, [json.dumps(dict(spec, op="run", job=job,
                                                            frames=len(frames))).encode()],
                                [theirs.fileno()])
            except OSError as exc:
                self._lost()
                raise JobFailed(P.E_INTERNAL, f"the compute worker is gone: {exc}") from None
            finally:
                theirs.close()
            ours.setblocking(False)
            try:
                for frame in frames:
                    await loop.sock_sendall(ours, frame)
                head = await _sock_recv(loop, ours, P.PREFIX_SIZE)
                hlen, plen = P.parse_prefix(bytes(head), reply_limits)
                head += await _sock_recv(loop, ours, hlen)
                header = P.decode_header(bytes(head[P.PREFIX_SIZE:]), plen, reply_limits,
                                         allowed_types=P.REPLY_TYPES)
                payload = mmap.mmap(-1, plen) if plen >= _MMAP_BYTES else bytearray(plen)
                await _sock_recv_into(loop, ours, memoryview(payload))
            except (EOFError, ConnectionError):
                status = await _status(exit_status)
                raise JobFailed(*_why_failed(status, spec)) from None
            done = True
            return Reply(bytes(head), header, payload)
        finally:
            ours.close()
            self._exits.pop(job, None)
            if not done:
                Reply(b"", None, payload).close()
                if not exit_status.done() and self._ctl is not None:
                    try:  # cancelled (timeout, client gone): stop the job at once
                        self._ctl.send(json.dumps({"op": "cancel", "job": job}).encode())
                    except OSError:
                        pass

    def stop(self) -> None:
        """Close the control socket (the zygote kills its jobs and exits) and reap it."""
        if self._launched is not None:      # launched, never started: end it the same way
            self._popen, self._ctl = self._launched
            self._launched = None
        ctl, self._ctl = self._ctl, None
        if ctl is not None:
            try:
                if self._loop is not None and not self._loop.is_closed():
                    self._loop.remove_reader(ctl.fileno())
            except (ValueError, OSError, RuntimeError):
                pass
            ctl.close()
        popen, self._popen = self._popen, None
        if popen is not None:
            try:
                popen.wait(2.0)
            except Exception:
                popen.kill()
                try:
                    popen.wait(2.0)
                except Exception:  # pragma: no cover
                    pass


async def _status(fut, timeout: float = 2.0):
    import asyncio
    try:
        return await asyncio.wait_for(asyncio.shield(fut), timeout)
    except asyncio.TimeoutError:
        return None


def _why_failed(status, spec) -> tuple[str, str]:
    """``(code, message)`` of a job that ended without a reply, from its exit status."""
    if status == -signal.SIGKILL or status == -signal.SIGXCPU:
        return (P.E_CPU_BUDGET, f"the computation was stopped at its CPU budget of "
                                f"{float(spec['cpu']):g} s")
    return (P.E_INTERNAL, f"the computation ended without an answer (exit status {status})")


async def _sock_recv(loop, sock, n: int) -> bytearray:
    buf = bytearray(n)
    await _sock_recv_into(loop, sock, memoryview(buf))
    return buf


async def _sock_recv_into(loop, sock, view: memoryview) -> None:
    got, n = 0, len(view)
    try:
        while got < n:
            k = await loop.sock_recv_into(sock, view[got:])
            if k == 0:
                raise EOFError("the job closed its socket")
            got += k
    finally:
        view.release()
