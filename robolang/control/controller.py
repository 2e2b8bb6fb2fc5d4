"""The Controller: the machine the interpreter drives, in language units (mm, ABB °, s).

It is the one place where language units become SI/DH (docs/architecture.md): targets
``(x, y, z, t4, t5)`` in mm and ABB degrees go through ``robot.target_to_pose`` and the
closed-form IK; ``jang`` angles through ``irb6.abb_to_dh``. Below it everything is SI.

Data flow per motion (SPEC §6): a request → :class:`~robolang.control.precompute.Precompute`
(cache → server → fallback, checked) → the setpoint streamer (1 kHz, simulated time, or
paced to wall-clock with ``realtime``) → :class:`~robolang.control.servo.ServoLoop` on the
:class:`~robolang.control.plant.Plant` → the recorder and the run report.
docs/control.md states the semantics (pending vias, IPRETRAJ/QPRETRAJ, fallback,
``check_only``, stop requests).
"""

from __future__ import annotations

import math
import time

import numpy as np

from ..errors import InputError, Interrupted, ModelError, MotionRefused, RobolangError
from ..motion import CartesianRequest, CircularRequest, JointRequest, trapezoid
from .cache import TrajectoryCache
from .plant import DEFAULT_PAYLOAD, Plant, plant_robot
from .precompute import MAX_MOTION_SAMPLES, Precompute, max_motion_time, max_wait_time
from .recording import Recorder, Recording
from .report import stretch_stats, tool_error
from .servo import Gains, ServoLoop, tune_gains

#: Samples per chunk handed to observers and to the wall-clock pacer in realtime mode.
REALTIME_CHUNK = 50
#: Samples the robot is held at its position after a stop request.
STOP_HOLD = 100


def _fmt_target(tg, nd: int = 2) -> str:
    """Rounded to ``nd`` decimals of mm / °, without a sign on zero (deterministic trace text)."""
    return " ".join(f"{(round(float(v), nd) + 0.0):.{nd}f}" for v in tg)


class Controller:
    """The simulated IRB-6 controller (see the module notes and docs/control.md).

    Parameters
    ----------
    robot : IRB6, optional
        The controller's model (default ``load("irb6")``).
    server : str, optional
        ``"HOST:PORT"`` of a running compute server; None starts an embedded server
        process at IPRETRAJ.
    cache_dir : path, optional
        Directory of the persistent trajectory cache; None keeps it in memory.
    torque_ff : bool
        Feed the precomputed torque forward to the servos.
    realtime : bool
        Pace the setpoints to wall-clock time (default: simulated time, as fast as it goes).
    plant : str or Robot
        The simulated robot: ``"masses"`` (default), ``"payload"``, ``"payload+masses"``,
        ``"exact"`` (see :mod:`robolang.control.plant`) or a robot.
    payload : float
        Payload of the payload plants, kg.
    check_only : bool
        Compute and check every motion (filling the cache) but do not run the servos;
        the robot jumps to each motion's end.
    observers : sequence
        Live-feed observers (:class:`~robolang.control.recording.Recorder`).
    trace : callable(str), optional
        Receives deterministic trace lines (rounded mm/deg, no timings or ports).
    output : callable(str), optional
        Receives notices and warnings (``"note: …"``, ``"warning: …"``).
    should_stop : callable() -> bool, optional
        Polled before every setpoint; True stops the motion, the robot holds its
        position and the call raises :class:`~robolang.errors.Interrupted`.
    dt : float
        Servo period, s.
    gains : Gains, optional
        Servo gains (default :func:`~robolang.control.servo.tune_gains` on the model).
    substeps : int
        Plant integration steps per servo period.
    timeout, compute_timeout : float
        Seconds for the server link (connect/INIT, one trajectory).
    name, program : str
        Program name and text for the recording.
    """

    def __init__(self, robot=None, *, server=None, cache_dir=None, torque_ff=True,
                 realtime=False, plant="masses", payload=DEFAULT_PAYLOAD, check_only=False,
                 observers=(), trace=None, output=None, should_stop=None, dt=0.001,
                 gains: Gains | None = None, substeps: int = 2, timeout: float = 5.0,
                 compute_timeout: float = 10.0, name: str = "", program: str = ""):
        if robot is None:
            from ..robot import load
            robot = load("irb6")
        if getattr(robot, "kind", None) != "irb6" or not hasattr(robot, "target_to_pose"):
            raise ModelError("the Controller drives an IRB-6 (targets x y z t4 t5 in ABB "
                             "angles); got " + repr(robot))
        dt = float(dt)
        if not (math.isfinite(dt) and 0 < dt <= 0.1):
            raise InputError(f"dt must be a servo period in (0, 0.1] s, got {dt}")
        self.robot = robot
        self.dt = dt
        self.torque_ff = bool(torque_ff)
        self.realtime = bool(realtime)
        self.check_only = bool(check_only)
        self.should_stop = should_stop
        self._trace = trace
        self._output = output
        self.plant_name = plant if isinstance(plant, str) else "custom"
        self.plant_robot = plant_robot(robot, plant, payload=payload)
        self.plant = Plant(self.plant_robot, dt=dt, substeps=substeps)
        self.gains = gains if gains is not None else tune_gains(robot, dt=dt)
        self.servo = ServoLoop(self.plant, self.gains, robot.tau_max)
        self.recorder = Recorder(robot, robot.n, observers=observers, warn=self._warn,
                                 name=name, program=program)
        self.cache = TrajectoryCache(cache_dir, warn=self._warn)
        self.precompute = Precompute(robot, server=server, cache=self.cache, timeout=timeout,
                                     compute_timeout=compute_timeout, warn=self._warn,
                                     notice=self._notice)
        #: Longest segment or motion (with its vias), s: half an hour at 1 kHz.
        self.max_time = max_motion_time(dt)
        #: Longest WAIT, s: one hour at 1 kHz.
        self.max_wait = max_wait_time(dt)
        self.line = -1
        self._tacc = 0.2
        self._pending: list[dict] = []
        self._grip = 0.0
        self._step = 0
        q0 = np.asarray(robot.home(), dtype=float)
        self._x = np.concatenate([q0, np.zeros(robot.n)])   # plant state [q; q̇]
        self._q_end = q0.copy()                              # reference at rest
        self._noticed_trapezoid = False
        self._motions: list[dict] = []
        self._stats: list[tuple] = []       # (e, e_tool, tau, saturated) of every motion
        self._servo_wall = 0.0
        self._servo_cpu = 0.0
        self._closed = False

    # ================================================================== language API
    def ipretraj(self) -> None:
        """Start (or reach) the compute server and initialise its generator (IPRETRAJ)."""
        up = self.precompute.connect()
        self._noticed_trapezoid = False
        text = "generator ready" if up else "generator unavailable, fallback profiles"
        self._event("server", f"IPRETRAJ: {text}")
        self._tr(f"IPRETRAJ {text}")

    def qpretraj(self) -> None:
        """Shut the generator down and close the link (QPRETRAJ).

        Pending via points are dropped with a warning (there is no JPOS/CPOS to pass them).
        """
        if self._pending:
            k = len(self._pending)
            self._pending = []
            self._warn(f"QPRETRAJ drops {k} pending via point{'s' if k > 1 else ''}")
        self.precompute.disconnect()
        self._event("server", "QPRETRAJ: generator shut down")
        self._tr("QPRETRAJ generator shut down")

    def jvia(self, target, t) -> None:
        """Queue a joint-space via point for the next JPOS (segment time ``t``)."""
        self._via("J", target, t)

    def cvia(self, target, t) -> None:
        """Queue a Cartesian via point for the next CPOS (segment time ``t``)."""
        self._via("C", target, t)

    def jpos(self, target, t) -> None:
        """Joint-space motion to ``target`` through the pending JVIA points."""
        tg = self._target(target)
        t = self._time(t)
        self._no_vias_of("C", "JPOS")
        vias = self._take_vias()
        q_prev = vias[-1]["q"] if vias else self._q_end
        q_end = self._ik(tg, q_prev)
        self._joint_motion("JPOS", vias, q_end, t, tg)

    def jang(self, q_abb, t) -> None:
        """Joint-space motion to the ABB angles ``q_abb`` (5, degrees) through pending JVIAs."""
        from ..robot.irb6 import abb_to_dh
        a = self._numbers(q_abb, self.robot.n, "JANG angles")
        t = self._time(t)
        self._no_vias_of("C", "JANG")
        vias = self._take_vias()
        lo, hi = np.degrees(self.robot.qlim)
        out = np.flatnonzero((a < lo) | (a > hi))
        if out.size:  # refuse the target itself before planning a motion to it
            j = int(out[0])
            raise MotionRefused(
                f"JANG target: joint '{self.robot.names[j]}' {a[j]:.6g} deg is outside its "
                f"limits {lo[j]:.2f} … {hi[j]:.2f} deg",
                kind="position", time=0.0, joint=self.robot.names[j],
                value=float(np.radians(a[j])), limit=float(np.radians(lo[j] if a[j] < lo[j]
                                                                     else hi[j])))
        q_end = abb_to_dh(np.radians(a))
        self._joint_motion("JANG", vias, q_end, t, None)

    def home(self, t=None) -> None:
        """Joint-space motion to the home position (all ABB angles 0).

        Without ``t`` the time is 1.5× the fastest trapezoid to home, rounded up to
        0.1 s, and at least ``4·tacc``.
        """
        self._no_vias_of("C", "HOME")
        vias = self._take_vias()
        q_end = np.asarray(self.robot.home(), dtype=float)
        if t is None:
            start = vias[-1]["q"] if vias else self._q_end
            fast = trapezoid(start, q_end, qd_max=self.robot.qd_max,
                             qdd_max=self.robot.qdd_max, dt=self.dt).duration
            t = max(math.ceil(15.0 * fast) / 10.0, 4.0 * self._tacc)
        t = self._time(t)
        self._joint_motion("HOME", vias, q_end, t, None)

    def cpos(self, target, t) -> None:
        """Straight-line Cartesian motion to ``target`` through the pending CVIA points."""
        tg = self._target(target)
        t = self._time(t)
        self._no_vias_of("J", "CPOS")
        vias = self._take_vias()
        q_prev = vias[-1]["q"] if vias else self._q_end
        T_end = self._pose(tg)
        q_end = self._ik(tg, q_prev)
        poses = np.stack([self.robot.fkine(self._q_end)] + [v["pose"] for v in vias] + [T_end])
        times = np.array([v["t"] for v in vias] + [t])
        self._total_time("CPOS", times)
        req = CartesianRequest(poses, times, self._q_end, tacc=self._tacc, dt=self.dt)
        points = np.stack([self._q_end] + [v["q"] for v in vias] + [q_end])
        self._run_motion("CPOS", req, points, vias, tg)

    def ccirc(self, via_target, end_target, t) -> None:
        """Circular arc from here through ``via_target`` to ``end_target`` in time ``t``."""
        tv, te = self._target(via_target), self._target(end_target)
        t = self._time(t)
        if self._pending:
            self._refuse_pending("CCIRC")
        q_via = self._ik(tv, self._q_end)
        q_end = self._ik(te, q_via)
        poses = np.stack([self.robot.fkine(self._q_end), self._pose(tv), self._pose(te)])
        req = CircularRequest(poses, t, self._q_end, tacc=self._tacc, dt=self.dt)
        self.recorder.marker("via", np.asarray(tv[:3]) / 1000.0, self.line)
        self._run_motion("CCIRC", req, np.stack([self._q_end, q_via, q_end]), [], te)

    def tacc(self, t) -> None:
        """Set the half-width of the via-point transitions (s) for the following motions."""
        self._tacc = self._time(t, "TACC")
        self._tr(f"TACC {self._tacc:.3f}")

    def grip(self, closed: bool) -> None:
        """Close (True) or open (False) the gripper."""
        self._grip = 1.0 if closed else 0.0
        word = "closed" if closed else "open"
        self._event("grip", f"gripper {word}")
        self._tr(f"GRIP {word}")

    def wait(self, t) -> None:
        """Hold the current position for ``t`` seconds (the servos keep running)."""
        try:
            t = float(t)
        except (TypeError, ValueError):
            raise InputError(f"WAIT needs a time in seconds, got {t!r}") from None
        if not math.isfinite(t) or t < 0:
            raise InputError(f"WAIT needs a finite time >= 0 s, got {t}")
        if t > self.max_wait:
            raise InputError(f"WAIT may last at most {self.max_wait:g} s, got {t:g} s")
        m = int(round(t / self.dt))
        self._tr(f"WAIT {t:.3f}")
        if m == 0:
            return
        if self.check_only:
            self._step += m
            return
        self._hold(m, poll=True)

    def here(self) -> tuple:
        """The robot's actual position ``(x, y, z, t4, t5)`` in mm and ABB degrees."""
        from ..robot.irb6 import dh_to_abb
        q = self._x[: self.robot.n]
        T = self.robot.fkine(q)
        a = np.degrees(dh_to_abb(q))
        p = T[:3, 3] * 1000.0
        return (float(p[0]), float(p[1]), float(p[2]), float(a[3]), float(a[4]))

    def status(self) -> dict:
        """Pose (ABB and DH degrees), tool position (mm), gripper, link, cache, simulated time."""
        from ..robot.irb6 import dh_to_abb
        q = self._x[: self.robot.n]
        return {"q_abb_deg": [round(float(v), 4) for v in np.degrees(dh_to_abb(q))],
                "q_dh_deg": [round(float(v), 4) for v in np.degrees(q)],
                "tool_mm": [round(float(v) * 1000.0, 3) for v in self.robot.fkine(q)[:3, 3]],
                "target": [round(v, 3) for v in self.here()],
                "gripper": "closed" if self._grip else "open",
                "server": self.precompute.link,
                "cache_entries": len(self.cache),
                "cache_disk_entries": self.cache.disk_entries(),
                "pending_vias": len(self._pending),
                "tacc_s": self._tacc,
                "time_s": round(self._step * self.dt, 6),
                "torque_ff": self.torque_ff, "plant": self.plant_name,
                "check_only": self.check_only}

    def report(self) -> dict:
        """The run report: every motion and the program totals (JSON-able)."""
        if self._stats:
            cols = list(zip(*self._stats))
            total = stretch_stats(self.robot.n, *(np.concatenate(c) for c in cols))
        else:
            total = stretch_stats(self.robot.n, None, None, None, None)
        sim = self._step * self.dt
        total.update({
            "motions": len(self._motions),
            "simulated_time_s": round(sim, 6),
            "servo_wall_s": round(self._servo_wall, 4),
            "servo_cpu_s": round(self._servo_cpu, 4),
            "realtime_factor": round(sim / self._servo_wall, 1) if self._servo_wall > 0 else None,
            "cache_hits": self.cache.hits, "cache_misses": self.cache.misses,
            "compute_time_s": round(self.precompute.compute_s, 4),
            "fallbacks": sum(1 for m in self._motions if m["source"] == "fallback"),
            "trapezoid_motions": sum(1 for m in self._motions if m["source"] == "trapezoid"),
            "torque_ff": self.torque_ff, "plant": self.plant_name, "dt": self.dt,
            "substeps": self.plant.substeps, "gains": self.gains.as_dict(),
            "check_only": self.check_only})
        return {"motions": [dict(m) for m in self._motions], "program": total}

    def recording(self) -> Recording:
        """The recording of everything run so far (with the report)."""
        return self.recorder.recording(self.report())

    def close(self) -> None:
        """End the link (as QPRETRAJ, quietly) and tell observers the run finished."""
        if self._closed:
            return
        self._closed = True
        self.precompute.disconnect()
        self.recorder.finish(self.recording())

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # ----------------------------------------------------------------- extras for lang/cli
    def notice(self, text: str) -> None:
        """A notice from the interpreter: recorded as an event and passed to ``output``."""
        self._event("notice", text)
        if self._output is not None:
            self._output(f"note: {text}")

    def record_event(self, kind: str, text: str) -> None:
        """Record an event of the program (e.g. ``"print"`` for PRINT output) at this time and line."""
        self._event(str(kind), str(text))

    def discard_vias(self) -> int:
        """Forget pending via points (the interpreter calls it after a VIA MISMATCH)."""
        k = len(self._pending)
        self._pending = []
        return k

    def clear_cache(self) -> int:
        """Empty the trajectory cache (memory and directory); returns files removed."""
        return self.cache.clear()

    # ================================================================== internals
    def _numbers(self, values, k, what) -> np.ndarray:
        try:
            a = np.array(values, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise InputError(f"{what} must be {k} numbers, got {values!r}") from None
        if a.shape != (k,):
            raise InputError(f"{what} must be {k} numbers, got {a.size}")
        if not np.all(np.isfinite(a)):
            raise InputError(f"{what} must be finite, got {a.tolist()}")
        return a

    def _target(self, target) -> tuple:
        a = self._numbers(target, 5, "a target (x y z t4 t5)")
        return tuple(float(v) for v in a)

    def _time(self, t, what="a segment time") -> float:
        try:
            t = float(t)
        except (TypeError, ValueError):
            raise InputError(f"{what} must be a number of seconds, got {t!r}") from None
        if not math.isfinite(t) or t <= 0:
            raise InputError(f"{what} must be finite and > 0 s, got {t}")
        if t > self.max_time:
            raise InputError(f"{what} may be at most {self.max_time:g} s, got {t:g} s")
        return t

    def _total_time(self, op, times) -> None:
        """Refuse a motion whose segments add up to more than ``max_time`` (before planning)."""
        total = float(np.sum(times))
        if total > self.max_time:
            raise InputError(f"{op} with its via points may last at most {self.max_time:g} s "
                             f"({MAX_MOTION_SAMPLES:,} servo samples), got {total:g} s")

    def _pose(self, tg) -> np.ndarray:
        return self.robot.target_to_pose(np.array(tg[:3]) / 1000.0, math.radians(tg[3]),
                                         math.radians(tg[4]))

    def _ik(self, tg, q_prev) -> np.ndarray:
        return np.asarray(self.robot.ikine(self._pose(tg), q0=q_prev), dtype=float)

    def _via(self, kind, target, t) -> None:
        tg = self._target(target)
        t = self._time(t)
        other = "C" if kind == "J" else "J"
        self._no_vias_of(other, f"{kind}VIA")
        q_prev = self._pending[-1]["q"] if self._pending else self._q_end
        q = self._ik(tg, q_prev)
        self._pending.append({"kind": kind, "target": tg, "t": t, "q": q,
                              "pose": self._pose(tg), "line": self.line})
        self.recorder.marker("via", np.asarray(tg[:3]) / 1000.0, self.line)
        self._tr(f"{kind}VIA {_fmt_target(tg)} {t:.3f}: via point {len(self._pending)} pending")

    def _no_vias_of(self, kind, op) -> None:
        if self._pending and self._pending[0]["kind"] == kind:
            self._refuse_pending(op)

    def _refuse_pending(self, op) -> None:
        kind = self._pending[0]["kind"]
        k = len(self._pending)
        self._pending = []
        end = f"{kind}POS"
        raise InputError(f"{op} while {k} {kind}VIA point{'s' if k > 1 else ''} wait for a "
                         f"{end}; {kind}VIA points can only be passed by {end} "
                         f"(the pending points are dropped)")

    def _take_vias(self) -> list[dict]:
        vias, self._pending = self._pending, []
        return vias

    def _joint_motion(self, op, vias, q_end, t, tg) -> None:
        points = np.stack([self._q_end] + [v["q"] for v in vias] + [q_end])
        times = np.array([v["t"] for v in vias] + [t])
        self._total_time(op, times)
        req = JointRequest(points, times, tacc=self._tacc, dt=self.dt)
        self._run_motion(op, req, points, vias, tg)

    def _run_motion(self, op, request, points, vias, tg) -> None:
        if self.precompute.state == "off" and not self._noticed_trapezoid:
            self._noticed_trapezoid = True
            self._notice("no IPRETRAJ yet: the controller moves with its own trapezoid "
                         "profile, point to point in joint space")
        try:
            ans = self.precompute.trajectory(request, points)
        except RobolangError as exc:
            self._event("error", f"{op} refused: {exc}")
            self._tr(f"{op} refused: {exc}")
            raise
        for note in ans.notes:
            self._warn(f"{op}: {note}")
        traj = ans.traj
        end_T = self.robot.fkine(traj.q[-1])
        shown = tg if tg is not None else self._target_of(traj.q[-1])
        self.recorder.marker("target", end_T[:3, 3], self.line)
        source = ans.source + (f" (cache {ans.cache})" if ans.cache else "")
        segs = len(vias) + 1
        # every answer (cache, server, fallback, trapezoid) has passed the check by now
        self._tr(f"{op} {_fmt_target(shown)}: {segs} segment{'s' if segs > 1 else ''}, "
                 f"{traj.duration:.3f} s, {source}, checked")
        if ans.cache is not None:
            self._event("cache", f"{op}: cache {ans.cache}")
        if ans.source == "fallback":
            self._event("fallback", f"{op}: computed by the controller's trapezoid")
        self._event("motion", f"{op} {_fmt_target(shown)} in {traj.duration:.3f} s ({ans.source})")
        info = {"index": len(self._motions) + 1, "op": op, "line": int(self.line),
                "source": ans.source, "cache": ans.cache,
                "compute_s": round(ans.compute_s, 6), "duration_s": round(traj.duration, 6),
                "target": [round(v, 3) for v in shown]}
        if self.check_only:
            n = self.robot.n
            self._x[:n] = traj.q[-1]
            self._x[n:] = 0.0
            self._q_end = traj.q[-1].copy()
            self._step += len(traj) - 1
            info["checked_only"] = True
            self._motions.append(info)
            return
        m = len(traj) - 1
        q_ref, qd_ref = traj.q[:m], traj.qd[:m]
        tau_ff = traj.tau[:m] if self.torque_ff else np.zeros_like(q_ref)
        run = self._stream(q_ref, qd_ref, tau_ff, poll=True)
        done = len(run.q)
        p_ref = None if traj.T is None else traj.T[:done, :3, 3]
        e = q_ref[:done] - run.q
        et = tool_error(self.robot, q_ref[:done], run.q, p_ref)
        info.update(stretch_stats(self.robot.n, e, et, run.tau, run.saturated))
        self._stats.append((e, et, run.tau, run.saturated))
        if run.stopped is not None:
            info["interrupted"] = True
            self._motions.append(info)
            self._interrupt(op)
        self._q_end = traj.q[-1].copy()
        self._motions.append(info)
        # the pose reached, to 0.1 mm / 0.1°: coarser than the servo's friction dead band
        # (about ±0.03° on the wrist roll), so the trace is the same on every machine
        self._tr(f"  reached {_fmt_target(self._target_of(self._x[:self.robot.n]), 1)}; "
                 f"max tool error {round(info['max_tool_error_mm'], 1) + 0.0:.1f} mm")

    def _target_of(self, q) -> tuple:
        from ..robot.irb6 import dh_to_abb
        p = self.robot.fkine(q)[:3, 3] * 1000.0
        a = np.degrees(dh_to_abb(q))
        return (float(p[0]), float(p[1]), float(p[2]), float(a[3]), float(a[4]))

    def _stream(self, q_ref, qd_ref, tau_ff, *, poll: bool):
        """Stream setpoints to the servos (chunks in realtime mode) and record them."""
        from .servo import ServoRun
        m = len(q_ref)
        stop = self.should_stop if poll else None
        chunk = REALTIME_CHUNK if self.realtime else max(m, 1)
        qs, taus, sats = [], [], []
        stopped = None
        wall0 = time.monotonic()
        for s in range(0, m, chunk):
            e = min(s + chunk, m)
            w, cpu = time.perf_counter(), time.process_time()
            run = self.servo.run(self._x, q_ref[s:e], qd_ref[s:e], tau_ff[s:e], should_stop=stop)
            self._servo_wall += time.perf_counter() - w
            self._servo_cpu += time.process_time() - cpu
            k = len(run.q)
            t = (self._step + np.arange(k)) * self.dt
            self.recorder.samples(t, q_ref[s:s + k], run.q, run.tau, tau_ff[s:s + k],
                                  np.full(k, self._grip), np.full(k, self.line, dtype=np.int64))
            self._step += k
            qs.append(run.q), taus.append(run.tau), sats.append(run.saturated)
            if run.stopped is not None:
                stopped = s + run.stopped
                break
            if self.realtime:
                delay = wall0 + e * self.dt - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
        n = self.robot.n
        cat = (lambda a: np.concatenate(a) if a else np.zeros((0, n)))
        return ServoRun(cat(qs), cat(taus), np.concatenate(sats) if sats else
                        np.zeros((0, n), bool), stopped)

    def _hold(self, m: int, *, poll: bool):
        """Hold the reference at rest for ``m`` samples (feedforward of the static torque)."""
        n = self.robot.n
        q_ref = np.broadcast_to(self._q_end, (m, n))
        qd_ref = np.zeros((m, n))
        if self.torque_ff:
            static = self.robot.rne(self._q_end, np.zeros(n), np.zeros(n), armature=True,
                                    friction=True)
            tau_ff = np.broadcast_to(static, (m, n))
        else:
            tau_ff = np.zeros((m, n))
        run = self._stream(q_ref, qd_ref, tau_ff, poll=poll)
        if run.stopped is not None:
            self._interrupt("WAIT")
        return run

    def _interrupt(self, op) -> None:
        n = self.robot.n
        t_stop = self._step * self.dt
        self._q_end = self._x[:n].copy()
        self._pending = []
        self._hold(STOP_HOLD, poll=False)
        self._event("notice", f"{op} stopped at t = {t_stop:.3f} s; the robot holds its position")
        self._tr(f"{op} stopped; holding at {_fmt_target(self._target_of(self._q_end))}")
        raise Interrupted(f"{op} stopped by a break request at t = {t_stop:.3f} s; the robot "
                          f"holds its position", time=t_stop)

    # ----------------------------------------------------------------- messages
    def _tr(self, line: str) -> None:
        if self._trace is not None:
            self._trace(line)

    def _event(self, kind: str, text: str) -> None:
        self.recorder.event(self._step * self.dt, kind, text, self.line)

    def _warn(self, text: str, detail: str | None = None) -> None:
        full = text if not detail else f"{text} ({detail})"
        self._event("warning", full)
        if self._output is not None:         # once: with an output the trace does not repeat it
            self._output(f"warning: {full}")
        else:
            self._tr(f"warning: {text}")

    def _notice(self, text: str) -> None:
        self._event("notice", text)
        self._tr(f"note: {text}")
        if self._output is not None:
            self._output(f"note: {text}")
