"""The Controller: the machine the interpreter drives, in language units (mm, °, s).

It is the one place where language units become SI (docs/architecture.md): a target of the
robot's form (``robot.target_form``: ``x y z t4 t5`` on the IRB-6, ``x y z a b c`` on 6-axis
robots; mm and degrees) goes through ``robot.target_pose`` and the robot's IK (closed form
on the IRB-6, numerical along the path on the others); ``jang`` angles — the robot's limit
coordinates, ABB angles on the IRB-6 — through ``robot.from_limit_coords``
(docs/robots.md, "In the language"). Below it everything is SI.

Data flow per motion (docs/control.md): a request → :class:`~robolang.control.precompute.Precompute`
(cache → server → fallback, checked) → the setpoint streamer (1 kHz, simulated time, or
paced to wall-clock with ``realtime``) → :class:`~robolang.control.servo.ServoLoop` on the
:class:`~robolang.control.plant.Plant` → the recorder and the run report.
docs/control.md states the semantics (pending vias, IPRETRAJ/QPRETRAJ, fallback,
``check_only``, stop requests).
"""

from __future__ import annotations

import math
import threading
import time

import numpy as np

from ..errors import InputError, Interrupted, ModelError, MotionRefused, RobolangError
from ..motion import (CartesianRequest, CircularRequest, JointRequest, shortest_time,
                      trapezoid)
from .guard import guard_setpoints
from .cache import TrajectoryCache
from .inputs import CHANNELS
from .plant import DEFAULT_PAYLOAD, Plant, plant_robot
from .precompute import Precompute, max_motion_time, max_wait_time, motion_limit_text
from .recording import Recorder, Recording
from .report import limit_stats, stretch_stats, tool_error
from .servo import Gains, ServoLoop, tune_gains

#: Samples per chunk handed to observers and to the wall-clock pacer in realtime mode.
REALTIME_CHUNK = 50
#: Samples the robot is held at its position after a stop request.
STOP_HOLD = 100
#: A WAITDI with :attr:`Controller.input_poll` set polls it every this many samples of
#: its hold (docs/language.md, *I/O*).
INPUT_POLL_SAMPLES = 50
#: Jog speed at SPEED 100: this fraction of the axis' speed limit (docs/repl.md, JOG).
JOG_SPEED = 0.25
#: Largest ZONE radius, mm (docs/language.md, *ZONE*).
MAX_ZONE_MM = 10000.0


def _past(value: float, limit: float) -> str:
    """``value`` to 6 significant digits, or as many more (up to 15) as it takes not to
    print as ``limit``: a refused value never reads like the limit it broke."""
    for digits in range(6, 16):
        if f"{value:.{digits}g}" != f"{limit:.{digits}g}":
            return f"{value:.{digits}g}"
    return repr(float(value))


def _fmt_target(tg, nd: int = 2) -> str:
    """Rounded to ``nd`` decimals of mm / °, without a sign on zero (deterministic trace text)."""
    return " ".join(f"{(round(float(v), nd) + 0.0):.{nd}f}" for v in tg)


class Controller:
    """The simulated robot controller (see the module notes and docs/control.md).

    Parameters
    ----------
    robot : Robot, optional
        The controller's model (default ``load("irb6")``): any robot of
        :func:`robolang.robot.load` (its target form, joint angles, home, gains, limits and
        margins are the robot's own).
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
    server_start : robolang.server.process.BackgroundStart, optional
        An embedded server already starting, for the first IPRETRAJ (see
        :class:`~robolang.control.precompute.Precompute`).
    prefetch : bool
        With ``realtime``: a motion moves in a worker thread and the call returns, so the
        interpreter reaches the next motion statement and its trajectory is computed while
        the robot moves (docs/control.md, prefetch). Every other call waits for the robot.
    inputs : sequence of (time_s, channel, value), optional
        The digital inputs' schedule (:func:`~robolang.control.inputs.parse_inputs`):
        at ``time_s`` of simulated time input ``channel`` (1–16) takes ``value`` (0/1).
    scene : robolang.scene.Scene, optional
        The cell around the robot (``--scene FILE``); default the floor alone. Every
        motion is checked against it (docs/scene.md, *In the language*).
    seed : int
        Seed of the planner of JPOS ... AVOID.
    plan_budget : float, optional
        Planning budget of one AVOID, s (default :data:`robolang.control.cell.PLAN_BUDGET`).
    """

    def __init__(self, robot=None, *, server=None, cache_dir=None, torque_ff=True,
                 realtime=False, plant="masses", payload=DEFAULT_PAYLOAD, check_only=False,
                 observers=(), trace=None, output=None, should_stop=None, dt=0.001,
                 gains: Gains | None = None, substeps: int = 2, timeout: float = 5.0,
                 compute_timeout: float = 10.0, name: str = "", program: str = "",
                 server_start=None, prefetch: bool = False, inputs=(), scene=None,
                 seed: int = 0, plan_budget: float | None = None):
        if robot is None:
            from ..robot import load
            robot = load("irb6")
        if not all(hasattr(robot, a) for a in ("target_form", "target_pose", "target_of",
                                                "from_limit_coords", "with_tool")):
            raise ModelError("the Controller drives a robot of robolang.robot.load (with a "
                             "target form, targets and joint angles); got " + repr(robot))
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
        # written in the background: a motion never waits for its entry's fsync
        self.cache = TrajectoryCache(cache_dir, warn=self._warn, background=True)
        self.precompute = Precompute(robot, server=server, cache=self.cache, timeout=timeout,
                                     compute_timeout=compute_timeout, warn=self._warn,
                                     server_start=server_start, notice=self._notice)
        #: Longest segment or motion (with its vias), s: half an hour at 1 kHz.
        self.max_time = max_motion_time(dt, robot.n)
        #: Longest WAIT, s: one hour at 1 kHz.
        self.max_wait = max_wait_time(dt)
        self.line = -1
        #: Called by a waiting WAITDI between slices of its hold to apply the inputs set
        #: from outside meanwhile (the viewer's ``LiveInputs.drain``, which calls
        #: :meth:`setdi`); None: only the schedule and earlier SETDIs count.
        self.input_poll = None
        self._tacc = 0.2
        self._zone = 0.0                   # ZONE radius, m (0: time blends, TACC)
        self._speed = 100.0
        self._held_violations = 0          # limit violations / saturation while holding
        self._held_saturated_s = 0.0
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
        # digital I/O (docs/language.md, *I/O*): index 0 unused; the schedule in time order
        self._din = [0] * (CHANNELS + 1)
        self._dout = [0] * (CHANNELS + 1)
        self._inputs = sorted(((float(t), int(n), int(v)) for t, n, v in inputs),
                              key=lambda e: e[0])
        self._next_input = 0
        self._base = (np.zeros(3), 0.0)  # the work frame (BASE): origin mm, turn rad
        self._flange = robot             # the model without a TOOL (TOOL 0 0 0)
        self.prefetch = bool(prefetch) and self.realtime and not self.check_only
        self._mover = None                  # the motion moving in the background (prefetch)
        self._idle_since = None             # wall time the last motion ended (prefetch)
        self._generator_wait = 0.0          # wall time the robot stood waiting for motions
        from .cell import PLAN_BUDGET, Cell
        self.cell = Cell(robot, scene, seed=seed,
                         budget=PLAN_BUDGET if plan_budget is None else plan_budget)
        if scene is not None:           # the viewer draws the cell of --scene FILE
            self.recorder.marker("scene", (0.0, 0.0, 0.0), -1, t=0.0, **self.cell.drawing())
            self._tr(f"scene: {', '.join(scene.names) or 'no obstacles'}; floor "
                     f"{'on' if scene.floor else 'off'}; clearance "
                     f"{scene.clearance * 1000:.1f} mm")

    # ================================================================== language API
    def ipretraj(self) -> None:
        """Start (or reach) the compute server and initialise its generator (IPRETRAJ)."""
        self._sync()
        up = self.precompute.connect()
        self.cell.prepare(self._grip)       # built while the first motion waits for the server
        self._noticed_trapezoid = False
        text = "generator ready" if up else "generator unavailable, fallback profiles"
        self._event("server", f"IPRETRAJ: {text}")
        self._tr(f"IPRETRAJ {text}")

    def qpretraj(self) -> None:
        """Shut the generator down and close the link (QPRETRAJ).

        Pending via points are dropped with a warning (there is no JPOS/CPOS to pass them).
        """
        self._sync()
        if self._pending:
            k = len(self._pending)
            self._pending = []
            self._warn(f"QPRETRAJ drops {k} pending via point{'s' if k > 1 else ''}")
        if self.check_only:     # the link stays for the check's other paths (restore_state)
            self.precompute.state = "off"
        else:
            self.precompute.disconnect()
        self._event("server", "QPRETRAJ: generator shut down")
        self._tr("QPRETRAJ generator shut down")

    def jvia(self, target, t=None) -> None:
        """Queue a joint-space via point for the next JPOS (segment time ``t``; None: the
        shortest feasible, SPEED-scaled, chosen at the JPOS)."""
        self._via("J", target, t)

    def cvia(self, target, t=None) -> None:
        """Queue a Cartesian via point for the next CPOS (segment time ``t``; None: the
        shortest feasible, SPEED-scaled, chosen at the CPOS)."""
        self._via("C", target, t)

    def jpos(self, target, t=None) -> None:
        """Joint-space motion to ``target`` through the pending JVIA points (``t`` None: the
        shortest feasible time of every check, scaled by 100/SPEED)."""
        tg = self._target(target)
        t = self._time(t, optional=True)
        self._no_vias_of("C", "JPOS")
        vias = self._take_vias()
        q_prev = vias[-1]["q"] if vias else self._q_end
        q_end = self._ik(tg, q_prev)
        self._joint_motion("JPOS", vias, q_end, t, tg)

    def jang(self, q_deg, t=None) -> None:
        """Joint-space motion to the joint angles ``q_deg`` (n, degrees; the robot's limit
        coordinates: ABB angles on the IRB-6, the joint values on other robots) through
        pending JVIAs."""
        a = self._numbers(q_deg, self.robot.n, "JANG angles")
        t = self._time(t, optional=True)
        self._no_vias_of("C", "JANG")
        vias = self._take_vias()
        lo, hi = self._to_language(self.robot.qlim)
        out = np.flatnonzero((a < lo) | (a > hi))
        if out.size:  # refuse the target itself before planning a motion to it
            j = int(out[0])
            u = "mm" if self._prismatic[j] else "deg"
            raise MotionRefused(
                f"JANG target: joint '{self.robot.names[j]}' "
                f"{_past(a[j], lo[j] if a[j] < lo[j] else hi[j])} "
                f"{u} is outside its limits {lo[j]:.2f} … {hi[j]:.2f} {u}",
                kind="position", time=0.0, joint=self.robot.names[j],
                value=float(self._from_language(a)[j]),
                limit=float(self.robot.qlim[0 if a[j] < lo[j] else 1][j]))
        q_end = self.robot.from_limit_coords(self._from_language(a))
        self._joint_motion("JANG", vias, q_end, t, None)

    def home(self, t=None) -> None:
        """Joint-space motion to the home position (all ABB angles 0).

        Without ``t`` the time is 1.5× the fastest trapezoid to home, rounded up to
        0.1 s, and at least ``4·tacc`` — or the SPEED-scaled shortest feasible time when
        that is longer.
        """
        self._no_vias_of("C", "HOME")
        vias = self._take_vias()
        q_end = np.asarray(self.robot.home(), dtype=float)
        floor = None
        if t is None:
            start = vias[-1]["q"] if vias else self._q_end
            fast = trapezoid(start, q_end, qd_max=self.robot.qd_max,
                             qdd_max=self.robot.qdd_max, dt=self.dt).duration
            floor = max(math.ceil(15.0 * fast) / 10.0, 4.0 * self._tacc)
        else:
            t = self._time(t)
        self._joint_motion("HOME", vias, q_end, t, None, floor=floor)

    def cpos(self, target, t=None) -> None:
        """Straight-line Cartesian motion to ``target`` through the pending CVIA points."""
        tg = self._target(target)
        t = self._time(t, optional=True)
        self._no_vias_of("J", "CPOS")
        vias = self._take_vias()
        q_prev = vias[-1]["q"] if vias else self._q_end
        T_end = self._pose(tg)
        q_end = self._ik(tg, q_prev)
        poses = np.stack([self.robot.fkine(self._q_end)] + [v["pose"] for v in vias] + [T_end])
        make = lambda tt, b=None: CartesianRequest(poses, tt, self._q_end, tacc=self._tacc,
                                                   dt=self.dt, blends=b)
        req, chosen = self._timed("CPOS", make, [v["t"] for v in vias] + [t], vias=vias,
                                  tcp=poses[:, :3, 3])
        points = np.stack([self._q_end] + [v["q"] for v in vias] + [q_end])
        self._run_motion("CPOS", req, points, vias, tg, chosen)

    def ccirc(self, via_target, end_target, t=None) -> None:
        """Circular arc from here through ``via_target`` to ``end_target`` in time ``t``."""
        tv, te = self._target(via_target), self._target(end_target)
        t = self._time(t, optional=True)
        if self._pending:
            self._refuse_pending("CCIRC")
        q_via = self._ik(tv, self._q_end)
        q_end = self._ik(te, q_via)
        poses = np.stack([self.robot.fkine(self._q_end), self._pose(tv), self._pose(te)])
        make = lambda tt: CircularRequest(poses, float(tt[0]), self._q_end, tacc=self._tacc,
                                          dt=self.dt)
        req, chosen = self._timed("CCIRC", make, [t])
        self.recorder.marker("via", poses[1][:3, 3], self.line)
        self._run_motion("CCIRC", req, np.stack([self._q_end, q_via, q_end]), [], te, chosen)

    def tacc(self, t) -> None:
        """Set the half-width of the via-point transitions (s) for the following motions."""
        v = self._time(t, "TACC")
        if v < self.dt * (1.0 - 1e-9):
            raise InputError(f"TACC must be at least one servo period ({self.dt:g} s), got "
                             f"{v:g} s; the smallest TACC that passes is {self.dt:g} s")
        self._tacc = v
        self._tr(f"TACC {self._tacc:.3f}")

    def zone(self, d) -> None:
        """Set the zone (ZONE d, mm) of the via points that follow: a via with a zone is
        blended by distance, its transition starting ``d`` from the via (docs/language.md,
        *ZONE*); ``zone(0)`` restores the time blends of TACC."""
        try:
            v = float(d)
        except (TypeError, ValueError):
            raise InputError(f"ZONE needs a distance in mm, got {d!r}") from None
        if not (math.isfinite(v) and 0.0 <= v <= MAX_ZONE_MM):
            # worded as the language's own refusal of a negative ZONE (lang/interpreter.py)
            raise InputError(f"ZONE needs a distance 0 to {MAX_ZONE_MM:g} mm, got {v:g}")
        self._zone = v / 1000.0
        self._tr(f"ZONE {v:.2f} mm" if v > 0 else "ZONE 0: time blends (TACC)")

    def speed(self, percent) -> None:
        """Set SPEED (percent, 1–100): a motion without a time runs at its shortest feasible
        time scaled by 100/SPEED (docs/language.md "SPEED and motions without a time")."""
        try:
            v = float(percent)
        except (TypeError, ValueError):
            raise InputError(f"SPEED must be a number of percent, got {percent!r}") from None
        if not (math.isfinite(v) and 1.0 <= v <= 100.0):
            raise InputError(f"SPEED must be between 1 and 100 percent, got {v:g}")
        self._speed = v
        self._tr(f"SPEED {v:g}")

    def grip(self, closed: bool) -> None:
        """Close (True) or open (False) the gripper."""
        self._sync()
        self._grip = 1.0 if closed else 0.0
        word = "closed" if closed else "open"
        self._event("grip", f"gripper {word}")
        self._tr(f"GRIP {word}")

    def wait(self, t) -> None:
        """Hold the current position for ``t`` seconds (the servos keep running)."""
        self._sync()
        try:
            t = float(t)
        except (TypeError, ValueError):
            raise InputError(f"WAIT needs a time in seconds, got {t!r}") from None
        if not math.isfinite(t) or t < 0:
            raise InputError(f"WAIT needs a finite time >= 0 s, got {t}")
        if t > self.max_wait:
            raise InputError(f"WAIT may last at most {self.max_wait:g} s, got "
                             f"{_past(t, self.max_wait)} s")
        m = int(round(t / self.dt))
        self._tr(f"WAIT {t:.3f}")
        if m == 0:
            return
        if self.check_only:
            self._step += m
            return
        self._hold(m, poll=True)

    def here(self) -> tuple:
        """The robot's actual position as a target of its form (``x y z t4 t5`` on the
        IRB-6, ``x y z a b c`` on 6-axis robots) in mm (in the work frame, BASE) and
        degrees."""
        self._sync()
        return self._target_of(self._x[: self.robot.n])

    def base(self, x, y, z, a) -> None:
        """Set the work frame (BASE): targets are given, and HERE answers, in a frame at
        ``(x, y, z)`` mm of the base frame, turned by ``a`` degrees about the base z axis.
        ``base(0, 0, 0, 0)`` restores the base frame. t4 and t5 do not change with it (the
        elevation and roll do not depend on a turn about the vertical); KUKA's ``a``, a turn
        about the vertical, gains the frame's turn (``robot.target_form.azimuth``)."""
        self._sync()
        v = self._numbers((x, y, z, a), 4, "BASE x y z a")
        if np.any(np.abs(v[:3]) > 1e6) or abs(v[3]) > 3600.0:
            raise InputError(f"BASE takes an origin within 1e6 mm and a turn within "
                             f"3600 degrees, got {v.tolist()}")
        self._base = (v[:3].copy(), math.radians(float(v[3])))
        self._event("frame", f"BASE {_fmt_target(v)}")
        self._tr(f"BASE {_fmt_target(v)}")

    def tool(self, dx, dy, dz) -> None:
        """Set the tool centre point (TOOL): ``(dx, dy, dz)`` mm in the flange frame, z along
        the tool axis. From then on targets, HERE, the check, the report's tool error and
        the viewer's markers are the TCP: the controller's model (and the compute server's,
        by a new INIT when the link is up) becomes the robot with that tool.

        The robot decides which offsets it takes (``robot.with_tool``): on the IRB-6 a tool
        centre point off the tool axis (``dx``, ``dy`` ≠ 0) lies off the arm's vertical
        plane, and its closed-form IK turns the waist to make up for it (docs/irb6.md, "A
        tool centre point off the tool axis"); 6-axis robots take any offset within
        1000 mm. ``tool(0, 0, 0)`` restores the flange.
        """
        self._sync()
        v = self._numbers((dx, dy, dz), 3, "TOOL dx dy dz")
        robot = self._flange.with_tool(v / 1000.0)   # refuses what the robot cannot take
        if self._pending:
            self._refuse_pending("TOOL")
        self.robot = robot
        self.recorder.robot = robot
        self.precompute.robot = robot
        self.precompute.fingerprint = robot.fingerprint()
        if self.precompute.state == "up" and self.precompute.client is not None:
            try:
                self.precompute.client.init(robot)
            except RobolangError as exc:
                self.precompute.disconnect()
                self._warn("TOOL: the compute server did not take the new tool; motions use "
                           "the controller's trapezoid profile until IPRETRAJ", str(exc))
        self._event("frame", f"TOOL {_fmt_target(v)}")
        self._tr(f"TOOL {_fmt_target(v)}")

    # -- the cell (docs/scene.md, *In the language*): mm and degrees in, SI in the scene
    def box(self, name, x, y, z, dx, dy, dz, a=0.0) -> None:
        """BOX name x y z dx dy dz [a]: a box centred at (x, y, z) mm of the base frame."""
        self._scene_call("box", name, x, y, z, dx, dy, dz, a)

    def cylinder(self, name, x, y, z, r, h) -> None:
        """CYLINDER name x y z r h: upright, centred (half-way up) at (x, y, z) mm."""
        self._scene_call("cylinder", name, x, y, z, r, h)

    def sphere(self, name, x, y, z, r) -> None:
        """SPHERE name x y z r (mm)."""
        self._scene_call("sphere", name, x, y, z, r)

    def remove(self, name) -> None:
        """REMOVE name: the obstacle leaves the scene (names are case-insensitive)."""
        self._scene_call("remove", name)

    def clearance(self, d) -> None:
        """CLEARANCE d: every moving link keeps d mm from every obstacle."""
        self._scene_call("clearance", d)

    def floor(self, on: bool) -> None:
        """FLOOR ON / FLOOR OFF."""
        self._scene_call("floor", bool(on))

    def _scene_call(self, what, *args) -> None:
        self._sync()                     # a motion still moving is checked in the old scene
        text = getattr(self.cell, what)(*args)
        self.recorder.marker("scene", (0.0, 0.0, 0.0), self.line, t=self._step * self.dt,
                             **self.cell.drawing())
        self._event("scene", text)
        self._tr(text)

    def jpos_avoid(self, target, t=None) -> None:
        """JPOS target [t] AVOID: a collision-free joint path to ``target``, timed through its
        waypoints (``t`` None: the shortest timing, SPEED-scaled). After IPRETRAJ the compute
        server plans (the scene travels with the request) and its answer is checked here like
        any other; before it, or with the link down, the controller plans itself, with the
        same result under the same seed (docs/scene.md, *Planning on the compute server*)."""
        tg = self._target(target)
        t = self._time(t, optional=True)
        if self._pending:
            self._refuse_pending("JPOS AVOID")
        q_end = self._ik(tg, self._q_end)
        start = time.perf_counter()
        cell = self.cell
        try:    # from the end of the motion before (with prefetch it may still be moving)
            shapes = (None if getattr(self.robot, "dh", None) is not None    # a DH robot's
                      else cell.world(self._grip).collision)   # the server builds itself
            remote = self.precompute.plan(cell.scene, self._q_end, q_end, t=t,
                                          speed=self._speed, dt=self.dt, grip=self._grip,
                                          seed=cell.seed, budget=cell.budget,
                                          collision=shapes)
            if remote is None:
                traj, p = cell.plan(self._q_end, q_end, t, self._speed, self.dt, self._grip)
                waypoints, who = p.waypoints, "the controller"
            else:
                traj, waypoints = remote
                who = "the compute server"
        except RobolangError as exc:
            self._sync()
            self._event("error", f"JPOS AVOID refused: {exc}")
            self._tr(f"JPOS AVOID refused: {exc}")
            raise
        # the viewer draws the planned path: the waypoints' tool positions, base frame, m
        tool = self.robot.fkine(np.asarray(waypoints, dtype=float))[:, :3, 3]
        self.recorder.marker("plan", tool[0], self.line,
                             waypoints=[[float(v) for v in w] for w in tool])
        from .precompute import Answer
        ans = Answer(traj, f"planned by {who} (RRT-Connect, seed {cell.seed}, "
                           f"{len(waypoints)} waypoints)", None,
                     time.perf_counter() - start, scene_checked=remote is None)
        self._run_motion("JPOS AVOID", None, waypoints, [None] * (len(waypoints) - 2),
                         tg, answer=ans)

    def _to_base(self, p) -> np.ndarray:
        """A work-frame point (mm, shape (3,)) in the base frame."""
        o, a = self._base
        c, s = math.cos(a), math.sin(a)
        x, y, z = (float(v) for v in p)
        return np.array([o[0] + c * x - s * y, o[1] + s * x + c * y, o[2] + z])

    def _to_work(self, p) -> np.ndarray:
        """A base-frame point (mm, shape (3,)) in the work frame."""
        o, a = self._base
        c, s = math.cos(a), math.sin(a)
        d = np.asarray(p, dtype=float) - o
        return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], d[2]])

    @property
    def _prismatic(self) -> np.ndarray:
        """Which limit coordinates ``(n,)`` are lengths (a prismatic joint, metres)."""
        return np.asarray(self.robot.limit_coordinates.units) == "m"

    def _to_language(self, L) -> np.ndarray:
        """Limit coordinates ``(..., n)`` (rad / m) as the language's joint values: degrees,
        mm for a prismatic joint (docs/robots.md, *Targets and joint angles per robot*)."""
        L = np.asarray(L, dtype=float)
        return np.where(self._prismatic, L * 1000.0, np.degrees(L))

    def _from_language(self, a) -> np.ndarray:
        """Inverse of :meth:`_to_language`."""
        a = np.asarray(a, dtype=float)
        return np.where(self._prismatic, a / 1000.0, np.radians(a))

    def jhere(self) -> tuple:
        """The robot's actual joint angles ``(q1, ..., qn)`` in degrees (JHERE): its limit
        coordinates (ABB angles on the IRB-6)."""
        self._sync()
        a = self._to_language(self.robot.limit_coords(self._x[: self.robot.n]))
        return tuple(float(v) for v in a)

    def jref(self) -> tuple:
        """The joint angles ``(q1, ..., qn)`` in degrees of the reference the servos hold
        (the end of the last motion or jog), in the robot's limit coordinates (ABB angles
        on the IRB-6). JHERE reads the servos' actual angles, which settle on it; the
        REPL's JOG mode shows and jogs from it."""
        self._sync()
        return tuple(float(v) for v in self._to_language(self.robot.limit_coords(self._q_end)))

    def reltool(self, target, d) -> tuple:
        """``target`` moved by ``d = (dx, dy, dz)`` mm in its own tool frame (RELTOOL,
        APPRO, DEPART; z along the tool axis, towards the work), the orientation
        components (t4 t5, or a b c) kept.

        The tool frame is the orientation of ``robot.target_pose`` at the target. An
        offset along z stays in the vertical plane through the base axis, so the new
        target has exactly the same tool orientation; a sideways offset moves the
        target out of that plane, and the IRB-6 (five axes) then turns its tool with it.
        """
        tg = self._target(target)
        dv = self._numbers(d, 3, "a tool-frame offset (dx dy dz)")
        T = self._pose(tg)
        p = self._to_work(T[:3, 3] * 1000.0 + T[:3, :3] @ dv)
        return (float(p[0]), float(p[1]), float(p[2])) + tuple(tg[3:])

    def jog(self, axis: int, delta_deg: float, percent: float = 100.0) -> None:
        """Move axis ``axis`` (1–n; an ABB axis on the IRB-6) by ``delta_deg`` degrees of
        the robot's limit coordinates alone, with the thesis'
        rectangular velocity profile of manual jogging (docs/repl.md, JOG): constant
        speed ``JOG_SPEED · qd_max · percent / 100`` from the start, no compute server,
        no cache. A jog that would leave the joint's limits is refused before it moves.
        """
        from ..motion.profiles import rectangular
        from ..motion.trajectory import with_dynamics
        if isinstance(axis, bool) or not isinstance(axis, (int, np.integer)) \
                or not 1 <= axis <= self.robot.n:
            raise InputError(f"JOG: the axes are 1 to {self.robot.n}, got {axis!r}")
        self._sync()
        d = self._numbers((delta_deg, percent), 2, "JOG degrees and speed")
        if abs(d[0]) > 360.0 or not 1.0 <= d[1] <= 100.0:
            raise InputError(f"JOG moves at most 360 degrees at a speed of 1 to 100 %, got "
                             f"{d[0]:g} degrees at {d[1]:g} %")
        if self._pending:
            self._refuse_pending("JOG")
        j = int(axis) - 1
        a0 = self.robot.limit_coords(self._q_end)
        a1 = a0.copy()
        # the language's joint values: degrees, mm for a prismatic joint (_to_language)
        a1[j] += d[0] / 1000.0 if self._prismatic[j] else math.radians(d[0])
        lo, hi = self.robot.qlim[:, j]
        if not lo <= a1[j] <= hi:
            u = "mm" if self._prismatic[j] else "deg"
            v, vlo, vhi = ((x * 1000.0 if self._prismatic[j] else math.degrees(x))
                           for x in (a1[j], lo, hi))
            raise MotionRefused(
                f"JOG: joint '{self.robot.names[j]}' would reach {v:.2f} "
                f"{u}, outside its limits {vlo:.2f} … {vhi:.2f} {u}",
                kind="position", time=0.0, joint=self.robot.names[j], value=float(a1[j]),
                limit=float(lo if a1[j] < lo else hi))
        speed = JOG_SPEED * float(self.robot.qd_max[j]) * d[1] / 100.0
        duration = abs(a1[j] - a0[j]) / speed
        q1 = self.robot.from_limit_coords(a1)
        # the time is the jog speed's; the profile's own speed bound is not the limit here
        traj = rectangular(self._q_end, q1, qd_max=np.full(self.robot.n, 1e9), dt=self.dt,
                           time=duration)
        traj = with_dynamics(self.robot, traj)
        self.cell.check(traj.q, traj.t, self._grip)   # a jog is checked against the cell too
        self._tr(f"JOG axis {axis} {d[0]:+.3f} deg at {d[1]:g} %: {traj.duration:.3f} s, "
                 f"rectangular profile")
        self._event("motion", f"JOG axis {axis} {d[0]:+.3f} deg in {traj.duration:.3f} s")
        if self.check_only or len(traj) < 2:
            self._x[: self.robot.n] = q1
            self._x[self.robot.n:] = 0.0
            self._q_end = q1.copy()
            self._step += max(len(traj) - 1, 0)
            return
        m = len(traj) - 1
        tau_ff = traj.tau[:m] if self.torque_ff else np.zeros_like(traj.q[:m])
        run = self._stream(traj.q[:m], traj.qd[:m], tau_ff, poll=True)
        if run.stopped is not None:
            self._interrupt("JOG")
        self._q_end = q1.copy()
        self.recorder.marker("target", self.robot.fkine(q1)[:3, 3], self.line)

    # ----------------------------------------------------------------- digital I/O
    def dout(self, n: int, v: int) -> None:
        """Set digital output ``n`` (1–16) to ``v`` (0/1): recorded and traced (DOUT)."""
        self._sync()                        # the output follows the motion before it
        n, v = self._channel(n, "DOUT"), self._bit(v, "DOUT")
        self._dout[n] = v
        self._event("output", f"DOUT {n} = {v}")
        self._tr(f"DOUT {n} = {v}")

    def din(self, n: int) -> int:
        """Digital input ``n`` (1–16) now: 0 or 1 (DIN)."""
        self._sync()
        n = self._channel(n, "DIN")
        self._apply_inputs()
        return self._din[n]

    def setdi(self, n: int, v: int) -> None:
        """Set digital input ``n`` to ``v`` now, as a sensor would (the REPL's SETDI)."""
        self._sync()
        n, v = self._channel(n, "SETDI"), self._bit(v, "SETDI")
        self._apply_inputs()
        self._din[n] = v
        self._event("input", f"input {n} = {v}")
        self._tr(f"input {n} = {v} at t = {self._step * self.dt:.3f} s")

    def waitdi(self, n: int, v: int, timeout=None) -> bool:
        """Hold the robot until input ``n`` is ``v`` (True) or ``timeout`` s passed
        (False); without a timeout False at once when the schedule never sets it (WAITDI).

        Simulated time advances by whole servo periods, to the first one at or after the
        input's change, so the robot holds (the servos run) while it waits.
        """
        self._sync()
        n, v = self._channel(n, "WAITDI"), self._bit(v, "WAITDI")
        if timeout is not None:
            timeout = float(timeout)
            if not math.isfinite(timeout) or timeout < 0:
                raise InputError(f"WAITDI needs a timeout >= 0 s, got {timeout}")
            if timeout > self.max_wait:
                raise InputError(f"WAITDI may wait at most {self.max_wait:g} s, got "
                                 f"{timeout:g} s")
        self._apply_inputs()
        if self._din[n] == v:
            self._tr(f"WAITDI {n} {v}: input {n} is {v}")
            return True
        now = self._step * self.dt
        change = next((t for t, c, val in self._inputs[self._next_input:]
                       if c == n and val == v), None)
        if change is None and timeout is None:
            self._tr(f"WAITDI {n} {v}: input {n} never becomes {v}")
            return False
        if change is not None and change - now > self.max_wait and timeout is None:
            timeout = self.max_wait
        late = change is None or (timeout is not None and change - now > timeout)
        wait = timeout if late else change - now
        if self.input_poll is None:
            self._hold_for(wait)
        else:
            # inputs set from outside while the robot holds: polled every
            # INPUT_POLL_SAMPLES of simulated time, the wait ends at the poll that sees v
            end = self._step + max(0, int(math.ceil(wait / self.dt - 1e-9)))
            while self._step < end:
                self._hold_for(min(INPUT_POLL_SAMPLES, end - self._step) * self.dt)
                self.input_poll()
                self._apply_inputs()
                if self._din[n] == v:
                    late, wait = False, self._step * self.dt - now
                    break
        self._apply_inputs()
        t_now = self._step * self.dt
        if late:
            self._event("notice", f"WAITDI {n} {v} timed out after {wait:.3f} s")
            self._tr(f"WAITDI {n} {v}: timed out after {wait:.3f} s")
            return False
        self._tr(f"WAITDI {n} {v}: input {n} became {v} at t = {t_now:.3f} s")
        return True

    def _hold_for(self, seconds: float) -> None:
        m = int(math.ceil(seconds / self.dt - 1e-9))
        if m <= 0:
            return
        if self.check_only:
            self._step += m
        else:
            self._hold(m, poll=True)

    def _apply_inputs(self) -> None:
        """Apply the schedule's changes up to now (recorded at their own times)."""
        now = self._step * self.dt + 1e-12
        while self._next_input < len(self._inputs) and self._inputs[self._next_input][0] <= now:
            t, n, v = self._inputs[self._next_input]
            self._next_input += 1
            if self._din[n] != v:
                self._din[n] = v
                self.recorder.event(t, "input", f"input {n} = {v}", self.line)

    def _channel(self, n, what) -> int:
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 1 <= n <= CHANNELS:
            raise InputError(f"{what}: the channels are 1 to {CHANNELS}, got {n!r}")
        return int(n)

    def _bit(self, v, what) -> int:
        if v not in (0, 1):
            raise InputError(f"{what}: a digital signal is 0 or 1, got {v!r}")
        return int(v)

    def status(self) -> dict:
        """Pose, tool position (mm), gripper, link, cache, simulated time.

        ``q_deg`` is the robot's language joint angles (its limit coordinates, what JHERE
        reads: the ABB angles on the IRB-6, the joint values on other robots) and
        ``q_joint_deg`` the model's joint values (the IRB-6's DH angles); ``q_abb_deg`` and
        ``q_dh_deg`` are the same lists under their older names (docs/control.md)."""
        self._sync()
        q = self._x[: self.robot.n]
        lang = [round(float(v), 4) for v in self._to_language(self.robot.limit_coords(q))]
        slide = np.asarray(getattr(self.robot, "sigma", np.zeros(self.robot.n))) == 1
        joint = [round(float(v), 4) for v in np.where(slide, q * 1000.0, np.degrees(q))]
        return {"q_deg": lang, "q_joint_deg": joint, "q_abb_deg": lang, "q_dh_deg": joint,
                # the unit of each q_deg value: "deg", or "mm" for a prismatic joint
                "joint_units": ["mm" if m else "deg" for m in self._prismatic],
                "tool_mm": [round(float(v) * 1000.0, 3) for v in self.robot.fkine(q)[:3, 3]],
                "target": [round(v, 3) for v in self.here()],
                "target_names": list(self.robot.target_form.names),
                "joint_values": bool(getattr(self.robot, "qlim_on_joints", True)),
                "gripper": "closed" if self._grip else "open",
                "server": self.precompute.link,
                "cache_entries": len(self.cache),
                "cache_disk_entries": self.cache.disk_entries(),
                "pending_vias": len(self._pending),
                "tacc_s": self._tacc,
                "speed_pct": self._speed,
                "zone_mm": round(self._zone * 1000.0, 3),
                "time_s": round(self._step * self.dt, 6),
                "torque_ff": self.torque_ff, "plant": self.plant_name,
                "check_only": self.check_only,
                "inputs": "".join(str(b) for b in self._din[1:]),
                "outputs": "".join(str(b) for b in self._dout[1:])}

    def report(self) -> dict:
        """The run report: every motion and the program totals (JSON-able)."""
        self._sync()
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
            "generator_wait_s": (round(self._generator_wait, 4) if self.prefetch else None),
            "fallbacks": sum(1 for m in self._motions if m["source"] == "fallback"),
            "trapezoid_motions": sum(1 for m in self._motions if m["source"] == "trapezoid"),
            "torque_ff": self.torque_ff, "plant": self.plant_name, "dt": self.dt,
            "substeps": self.plant.substeps, "gains": self.gains.as_dict(),
            "check_only": self.check_only})
        violations = (sum(m.get("limit_violations", 0) for m in self._motions)
                      + self._held_violations)
        saturated = (sum(m.get("torque_saturated_s", 0.0) for m in self._motions)
                     + self._held_saturated_s)
        total.update({"limit_violations": int(violations),
                      "torque_saturated_s": round(float(saturated), 6),
                      "clean": violations == 0 and saturated == 0})
        return {"motions": [dict(m) for m in self._motions], "program": total}

    def recording(self) -> Recording:
        """The recording of everything run so far (with the report)."""
        self._sync()
        return self.recorder.recording(self.report())

    def close(self) -> None:
        """End the link (as QPRETRAJ, quietly) and tell observers the run finished."""
        if self._closed:
            return
        self._closed = True
        try:
            self._sync()                # a motion still moving (prefetch) ends first
        except RobolangError:           # it was stopped (halt): recorded already
            pass
        finally:
            self.precompute.close()
            self.cache.close()          # the entries still being written reach the disk
        self.recorder.finish(self.recording())

    def halt(self) -> None:
        """Stop the motion moving in the background (prefetch) now, as a stop request
        would: the robot holds its position (for Ctrl-C; without prefetch a no-op)."""
        try:
            self._sync(stop=True)
        except RobolangError:           # the Interrupted of the stopped motion
            pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # ----------------------------------------------------------------- extras for lang/cli
    def notice(self, text: str) -> None:
        """A notice from the interpreter: recorded as an event and passed to ``output``."""
        self._sync()
        self._event("notice", text)
        if self._output is not None:
            self._output(f"note: {text}")

    def discard_vias(self) -> int:
        """Forget pending via points (the interpreter calls it after a VIA MISMATCH)."""
        k = len(self._pending)
        self._pending = []
        return k

    # -- check mode's exploration of unknown inputs (robolang.lang.explore) -------------
    def fork_state(self) -> tuple:
        """A copy of everything the rest of a check depends on — the pose, pending vias,
        TACC, SPEED, gripper, simulated time and I/O, work frame, tool (the model) and
        the cell — for :meth:`restore_state` (docs/language.md, *Check mode*)."""
        self._sync()
        return (self._x.copy(), self._q_end.copy(), self._tacc, self._speed,
                list(self._pending), self._grip, self._step, list(self._din),
                list(self._dout), self._next_input, (self._base[0].copy(), self._base[1]),
                self.robot, self.precompute.fingerprint, self.cell.scene,
                self.precompute.state)

    def restore_state(self, st) -> None:
        """Put the controller back into a state of :meth:`fork_state`."""
        (x, q_end, self._tacc, self._speed, pending, self._grip, self._step, din, dout,
         self._next_input, base, robot, fingerprint, self.cell.scene, link) = st
        self._x, self._q_end = x.copy(), q_end.copy()
        self._pending, self._din, self._dout = list(pending), list(din), list(dout)
        self._base = (base[0].copy(), base[1])
        if robot is not self.robot:      # another TOOL on that path: its model
            self.robot = self.recorder.robot = self.precompute.robot = robot
            self.precompute.fingerprint = fingerprint
            if self.precompute.state == "up" and self.precompute.client is not None:
                try:
                    self.precompute.client.init(robot)
                except RobolangError:
                    self.precompute.disconnect()
        if link != self.precompute.state:   # IPRETRAJ / QPRETRAJ on the other path
            if link == "off" or self.precompute.client is not None:
                self.precompute.state = link    # check mode's QPRETRAJ keeps the link
            elif self.precompute.state == "off":
                self.precompute.connect()

    def state_key(self) -> tuple:
        """What a later check depends on, hashable (simulated time and the inputs
        aside: without a schedule nothing depends on them)."""
        scene = self.cell.scene
        try:
            hash(scene)
        except TypeError:
            scene = id(scene)
        return (self._q_end.tobytes(), self._x.tobytes(), self._tacc, self._speed,
                tuple((v["kind"], v["target"], v["t"], v["line"]) for v in self._pending),
                self._grip, tuple(self._dout), self._base[0].tobytes(), self._base[1],
                self.precompute.fingerprint, scene)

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
        form = self.robot.target_form
        a = self._numbers(target, len(form), f"a target ({' '.join(form.names)})")
        # components that are joint angles (the IRB-6's t4 t5, ABB angles of the wrist
        # bend and roll) must lie within those joints' limits (the pose would wrap t5
        # modulo 360°); docs/control.md
        lo, hi = np.degrees(self.robot.qlim)
        tol = math.degrees(1e-9)
        for k, j in self.robot.target_joint_limits:
            if not (lo[j] - tol <= a[k] <= hi[j] + tol):
                raise InputError(f"{form.names[k]} = {a[k]:.6g} deg is outside the "
                                 f"{self.robot.names[j]} limits {lo[j]:g} … {hi[j]:g} deg")
        return tuple(float(v) for v in a)

    def _time(self, t, what="a segment time", *, optional=False):
        if t is None and optional:        # no time: the shortest feasible, SPEED-scaled
            return None
        try:
            t = float(t)
        except (TypeError, ValueError):
            raise InputError(f"{what} must be a number of seconds, got {t!r}") from None
        if not math.isfinite(t) or t <= 0:
            raise InputError(f"{what} must be finite and > 0 s, got {t}")
        if t > self.max_time:
            raise InputError(f"{what} may be at most {self.max_time:g} s "
                             f"({motion_limit_text(self.dt, self.robot.n)}), got "
                             f"{_past(t, self.max_time)} s")
        return t

    def _total_time(self, op, times) -> None:
        """Refuse a motion whose segments add up to more than ``max_time`` (before planning)."""
        total = float(np.sum(times))
        if total > self.max_time:
            raise InputError(f"{op} with its via points may last at most {self.max_time:g} s "
                             f"({motion_limit_text(self.dt, self.robot.n)}), got {total:g} s")

    def _pose(self, tg) -> np.ndarray:
        """The base-frame pose (SI) of a language target given in the work frame (BASE)."""
        angles = np.radians(np.asarray(tg[3:], dtype=float))
        k = self.robot.target_form.azimuth
        if k is not None:               # a turn about the vertical: the frame's turn adds
            angles[k - 3] += self._base[1]
        return self.robot.target_pose(np.concatenate([self._to_base(tg[:3]) / 1000.0, angles]))

    def _ik(self, tg, q_prev) -> np.ndarray:
        return np.asarray(self.robot.ikine(self._pose(tg), q0=q_prev), dtype=float)

    def _via(self, kind, target, t) -> None:
        tg = self._target(target)
        t = self._time(t, optional=True)
        other = "C" if kind == "J" else "J"
        self._no_vias_of(other, f"{kind}VIA")
        q_prev = self._pending[-1]["q"] if self._pending else self._q_end
        q = self._ik(tg, q_prev)
        self._pending.append({"kind": kind, "target": tg, "t": t, "q": q,
                              "pose": self._pose(tg), "line": self.line, "zone": self._zone})
        self.recorder.marker("via", self._pending[-1]["pose"][:3, 3], self.line)
        shown = "shortest" if t is None else f"{t:.3f}"
        zone = f", zone {self._zone * 1000:.2f} mm" if self._zone > 0 else ""
        self._tr(f"{kind}VIA {_fmt_target(tg)} {shown}: via point {len(self._pending)} "
                 f"pending{zone}")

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

    def _joint_motion(self, op, vias, q_end, t, tg, *, floor=None) -> None:
        points = np.stack([self._q_end] + [v["q"] for v in vias] + [q_end])
        make = lambda tt, b=None: JointRequest(points, tt, tacc=self._tacc, dt=self.dt,
                                               blends=b)
        tcp = None
        if any(v["zone"] > 0 for v in vias):     # the TCP of every point, for the zones
            tcp = np.asarray(self.robot.fkine(points))[:, :3, 3]
        req, chosen = self._timed(op, make, [v["t"] for v in vias] + [t], floor=floor,
                                  vias=vias, tcp=tcp)
        self._run_motion(op, req, points, vias, tg, chosen)

    def _timed(self, op, make, times, *, floor=None, vias=(), tcp=None):
        """The request of a motion whose segment ``times`` may hold None (no time given).

        Segments without a time take :func:`robolang.motion.shortest_time` (every check)
        scaled by 100/SPEED, rounded up to 1 ms; ``floor`` (HOME's historic default) is a
        lower bound for them. Returns the request and a trace suffix naming the chosen
        time(s) ("" when every segment had its time).

        Vias with a ZONE (``vias[i]["zone"] > 0``; ``tcp (k+1, 3)`` the TCP positions of
        the points, m) get their blend half-widths from the times (:meth:`_zoned`), unless
        the controller's trapezoid moves (before IPRETRAJ), which does not blend.
        """
        req, chosen = self._timed_tacc(op, make, times, floor=floor)
        # the trapezoid (before IPRETRAJ) stops at every via: nothing to blend
        if tcp is None or self.precompute.state == "off" or not any(v["zone"] > 0
                                                                     for v in vias):
            return req, chosen
        return self._zoned(op, make, req, vias, tcp, [i for i, t in enumerate(times)
                                                       if t is None], chosen)

    def _zoned(self, op, make, req, vias, tcp, free, chosen):
        """The request with the vias' distance blends (docs/language.md, *ZONE*).

        The zones must fit their segments (else ``?ZONE OVERLAP``, naming both corners and
        the largest zone that fits); each via's half-width is then
        :func:`robolang.motion.zones.zone_blends` of the times. Segments without a time
        were timed with TACC's blends; when the zones' sharper corners are then too fast,
        they are slowed together by the smallest factor (0.1 %, each time up to 1 ms) with
        which the motion, its blends derived again, passes the timing checks.
        """
        from ..motion.zones import passes_timing, zone_blends, zone_overlap
        zones = np.array([v["zone"] for v in vias], dtype=float)
        tt = np.array(req.times, dtype=float)
        bad = zone_overlap(tcp, tt, self._tacc, zones)
        if bad is not None:
            raise self._zone_refusal(bad, vias)
        blends = lambda x: zone_blends(tcp, x, self._tacc, zones, self.dt)
        out = make(tt, blends(tt))
        if not free or passes_timing(self.robot, out):
            return out, chosen
        base = tt.copy()

        def at(lam):
            x = base.copy()
            x[free] = np.ceil(base[free] * lam * 1000.0 - 1e-6) / 1000.0
            return x

        def ok(lam):
            return passes_timing(self.robot, make(at(lam), blends(at(lam))))
        lo, hi = 1.0, 1.25
        while not ok(hi):
            lo, hi = hi, hi * 1.25
            if hi > 64.0:
                raise MotionRefused(f"{op}: slowing the motion 64 times does not make its "
                                    f"zones' blends pass the checks", kind="timing")
        while hi - lo > 1e-3 * hi:
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if ok(mid) else (mid, hi)
        tt = at(hi)
        self._total_time(op, tt)
        shown = " ".join(f"{tt[i]:.3f}" for i in free)
        word = "time" if len(free) == 1 else "times"
        return (make(tt, blends(tt)),
                f" ({word} {shown} s, shortest with the zones at SPEED {self._speed:g})")

    def _zone_refusal(self, bad, vias) -> MotionRefused:
        """``?ZONE OVERLAP``: the two corners of the segment, its length and the largest
        zone that fits (mm, rounded down to 0.1 mm so that it passes)."""
        def corner(idx, zone, length):
            if idx < 0:
                return f"the start of the motion (its TACC blend covers {length * 1000:.1f} mm)"
            if idx >= len(vias):
                return f"the end of the motion (its TACC blend covers {length * 1000:.1f} mm)"
            line = vias[idx]["line"]
            # a via typed in the REPL has no program line: it is named by its place
            via = f"the via in line {line}" if line >= 0 else f"the typed via {idx + 1}"
            if zone:
                return f"the zone of {via} ({length * 1000:.1f} mm)"
            return f"the TACC blend of {via} ({length * 1000:.1f} mm)"
        left = corner(bad["left"], bad["left_zone"], bad["left_length"])
        right = corner(bad["right"], bad["right_zone"], bad["right_length"])
        largest = math.floor(bad["largest"] * 1e4 + 1e-6) / 10.0
        if bad["left_zone"] and bad["right_zone"]:
            lines = (vias[bad["left"]]["line"], vias[bad["right"]]["line"])
            named = (f"the vias in lines {lines[0]} and {lines[1]}" if min(lines) >= 0 else
                     f"the vias {bad['left'] + 1} and {bad['right'] + 1} of the motion")
            head = (f"the zones of {named} "
                    f"({bad['left_length'] * 1000:.1f} and {bad['right_length'] * 1000:.1f} mm)")
        else:
            head = f"{left} and {right}"
        over = bad["left_length"] + bad["right_length"] - bad["length"]
        return MotionRefused(
            f"{head} overlap on a {bad['length'] * 1000:.1f} mm segment by "
            f"{over * 1000:.1f} mm (largest zone that fits: {largest:g} mm)",
            kind="zone", joint=None, value=float(over), limit=largest / 1000.0)

    def _timed_tacc(self, op, make, times, *, floor=None):
        """:meth:`_timed` with TACC's time blends at every via."""
        free = [i for i, t in enumerate(times) if t is None]
        if not free:
            tt = np.array(times, dtype=float)
            self._total_time(op, tt)
            return make(tt), ""
        tt = np.array([1.0 if t is None else t for t in times], dtype=float)
        best, _ = shortest_time(self.robot, make(tt), free)
        scale = 100.0 / self._speed
        for i in free:
            tt[i] = math.ceil(best[i] * scale * 1000.0 - 1e-6) / 1000.0
        if floor is not None and all(tt[i] <= floor for i in free):
            tt[free] = floor                  # HOME's historic default decides: as before
            self._total_time(op, tt)
            return make(tt), ""
        self._total_time(op, tt)
        shown = " ".join(f"{tt[i]:.3f}" for i in free)
        word = "time" if len(free) == 1 else "times"
        return make(tt), f" ({word} {shown} s, shortest at SPEED {self._speed:g})"

    def _guarded(self, op, request, points, ans):
        """``ans`` once its setpoints pass the guard, the last check before the servos,
        against the reference the robot holds now (with prefetch, the end of the motion
        before; docs/control.md "Setpoint guard"). A cache hit that fails it is discarded
        and the motion computed again, once; any other failure is the motion's refusal."""
        try:
            guard_setpoints(self.robot, self._q_end, ans.traj.q, self.dt)
            return ans
        except MotionRefused as exc:
            if ans.source != "cache":
                raise
            self._warn(f"{op}: a cached trajectory fails the setpoint guard; it is discarded "
                       f"and computed again", str(exc))
        self.precompute.discard(request)
        ans = self.precompute.trajectory(request, points)
        self._scene_check(ans)
        guard_setpoints(self.robot, self._q_end, ans.traj.q, self.dt)
        return ans

    def _scene_check(self, ans) -> None:
        """The cell's collision check of an answer, unless it is a cache entry that passed
        the check of this very cell before (its stored scene verdict); a cache entry that
        passes it now keeps the verdict (docs/control.md, "Scene verdicts")."""
        cell = None if ans.key is None else self.cell.verdict_key(self._grip)
        if cell is not None and cell in ans.scenes:
            return
        self.cell.check(ans.traj.q, ans.traj.t, self._grip)
        if cell is not None:
            self.cache.add_scene(ans.key, cell)

    def _run_motion(self, op, request, points, vias, tg, chosen="", *, answer=None) -> None:
        if self.precompute.state == "off" and not self._noticed_trapezoid:
            self._noticed_trapezoid = True
            self._notice("no IPRETRAJ yet: the controller moves with its own trapezoid "
                         "profile, point to point in joint space")
        asked = time.monotonic()
        try:
            # every answer passes the scene check here (one planned in this process was
            # checked when timed; the compute server's is checked again)
            ans = answer if answer is not None else self.precompute.trajectory(request, points)
            if not ans.scene_checked:
                self._scene_check(ans)
            ans = self._guarded(op, request, points, ans)
        except RobolangError as exc:
            self._sync()
            self._event("error", f"{op} refused: {exc}")
            self._tr(f"{op} refused: {exc}")
            raise
        ready = time.monotonic()
        self._sync()                        # the previous motion has ended (prefetch)
        for note in ans.notes:
            self._warn(f"{op}: {note}")
        traj = ans.traj
        end_T = self.robot.fkine(traj.q[-1])
        shown = tg if tg is not None else self._target_of(traj.q[-1])
        self.recorder.marker("target", end_T[:3, 3], self.line)
        source = ans.source + (f" (cache {ans.cache})" if ans.cache else "")
        segs = len(vias) + 1
        blends = getattr(request, "blends", None)
        blended = "" if blends is None else \
            ", blends " + " ".join(f"{b:.3f}" for b in blends) + " s"
        # every answer (cache, server, fallback, trapezoid) has passed the check by now
        self._tr(f"{op} {_fmt_target(shown)}: {segs} segment{'s' if segs > 1 else ''}, "
                 f"{traj.duration:.3f} s{blended}, {source}, checked{chosen}")
        if chosen and self._output is not None:
            where = f" at line {self.line}" if self.line >= 0 else ""   # a typed statement
            self._output(f"note: {op}{where} runs{chosen}")
        if ans.cache is not None:
            self._event("cache", f"{op}: cache {ans.cache}")
        if ans.source == "fallback":
            self._event("fallback", f"{op}: computed by the controller's trapezoid")
        self._event("motion", f"{op} {_fmt_target(shown)} in {traj.duration:.3f} s ({ans.source})")
        info = {"index": len(self._motions) + 1, "op": op, "line": int(self.line),
                "source": ans.source, "cache": ans.cache,
                "compute_s": round(ans.compute_s, 6), "duration_s": round(traj.duration, 6),
                "target": [round(v, 3) for v in shown]}
        if chosen:                          # the time a motion without one was given
            info["time_chosen"] = chosen.strip()
        if self.check_only:
            n = self.robot.n
            self._x[:n] = traj.q[-1]
            self._x[n:] = 0.0
            self._q_end = traj.q[-1].copy()
            self._step += len(traj) - 1
            info["checked_only"] = True
            self._motions.append(info)
            return
        if not self.prefetch:
            self._tr(self._move(op, traj, info))
            return
        # prefetch: the robot waited from when it stood idle (or the motion was asked for,
        # if later) until the trajectory was ready; then the motion moves in the background
        idle = asked if self._idle_since is None else max(asked, self._idle_since)
        waited = max(0.0, ready - idle)
        self._generator_wait += waited
        info["generator_wait_s"] = round(waited, 4)
        self._tr(f"  prefetched: the robot waited {waited:.3f} s for the generator"
                 if waited > 0.0005 else "  prefetched: the robot did not wait")
        self._q_end = traj.q[-1].copy()     # the next motion starts where this one ends
        self._mover = _Mover(self, op, traj, info)

    def _move(self, op, traj, info) -> str:
        """Stream ``traj`` to the servos, record its statistics; the trace line of the end.

        Raises :class:`~robolang.errors.Interrupted` after a stop request.
        """
        m = len(traj) - 1
        q_ref, qd_ref = traj.q[:m], traj.qd[:m]
        tau_ff = traj.tau[:m] if self.torque_ff else np.zeros_like(q_ref)
        q_before = self._x[: self.robot.n].copy()
        run = self._stream(q_ref, qd_ref, tau_ff, poll=True, line=info["line"])
        done = len(run.q)
        p_ref = None if traj.T is None else traj.T[:done, :3, 3]
        e = q_ref[:done] - run.q
        et = tool_error(self.robot, q_ref[:done], run.q, p_ref)
        info.update(stretch_stats(self.robot.n, e, et, run.tau, run.saturated))
        info.update(limit_stats(self.robot, q_before, run.q, run.saturated, self.dt))
        self._stats.append((e, et, run.tau, run.saturated))
        if run.stopped is not None:
            info["interrupted"] = True
            self._motions.append(info)
            self._interrupt(op)
        self._q_end = traj.q[-1].copy()
        self._motions.append(info)
        # the pose reached, to 0.1 mm / 0.1°: coarser than the servo's friction dead band
        # (about ±0.03° on the wrist roll), so the trace is the same on every machine
        return (f"  reached {_fmt_target(self._target_of(self._x[:self.robot.n]), 1)}; "
                f"max tool error {round(info['max_tool_error_mm'], 1) + 0.0:.1f} mm")

    def _sync(self, *, stop: bool = False) -> None:
        """Wait for the motion moving in the background (prefetch) to end; give its trace
        line and raise its error (a stop request's Interrupted) here, in the caller's
        thread. ``stop=True`` stops it first (the robot holds where it is)."""
        mover, self._mover = self._mover, None
        if mover is None:
            return
        if stop:
            mover.stop()
        try:
            line = mover.result()
        except KeyboardInterrupt:           # Ctrl-C while waiting: stop the robot, then go on
            mover.stop()
            try:
                mover.result()
            except RobolangError:
                pass
            raise
        finally:
            self._idle_since = time.monotonic()
        self._tr(line)

    def _target_of(self, q) -> tuple:
        """The language target (work frame, mm and degrees) of joint angles ``q``."""
        v = np.asarray(self.robot.target_of(q), dtype=float)
        p = self._to_work(v[:3] * 1000.0)
        angles = v[3:].copy()
        k = self.robot.target_form.azimuth
        if k is not None and self._base[1] != 0.0:   # back into the work frame, (−π, π]
            angles[k - 3] = -math.remainder(-(angles[k - 3] - self._base[1]), 2 * math.pi)
        deg = np.degrees(angles)
        for i in self.robot.target_form.periodic:   # -179.96 shows as 180.04, never as -180.0
            if deg[i - 3] < -179.95:
                deg[i - 3] += 360.0
        return (float(p[0]), float(p[1]), float(p[2])) + tuple(float(a) for a in deg)

    def _stream(self, q_ref, qd_ref, tau_ff, *, poll: bool, line: int | None = None):
        """Stream setpoints to the servos (chunks in realtime mode) and record them
        (at program line ``line``, default the current one)."""
        from .servo import ServoRun
        m = len(q_ref)
        line = self.line if line is None else line
        stop = self._stop_poll() if poll else None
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
                                  np.full(k, self._grip), np.full(k, line, dtype=np.int64))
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

    def _stop_poll(self):
        """The stop request the servo polls: ``should_stop`` or a close while moving."""
        mover, asked = self._mover, self.should_stop
        if mover is None or threading.current_thread() is not mover.thread:
            return asked
        if asked is None:
            return mover.stopping.is_set
        return lambda: mover.stopping.is_set() or asked()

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
        q_before = self._x[:n].copy()
        run = self._stream(q_ref, qd_ref, tau_ff, poll=poll)
        held = limit_stats(self.robot, q_before, run.q, run.saturated, self.dt)
        self._held_violations += held["limit_violations"]
        self._held_saturated_s += held["torque_saturated_s"]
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


class _Mover:
    """One motion moving in a worker thread (:meth:`Controller._move`), for prefetch."""

    def __init__(self, controller: Controller, op: str, traj, info: dict):
        self.stopping = threading.Event()
        self._value = None
        self._error = None
        self.thread = threading.Thread(target=self._run, args=(controller, op, traj, info),
                                       daemon=True, name=f"robolang-motion-{info['index']}")
        controller._mover = self            # set before it runs: its stop poll looks for it
        self.thread.start()

    def _run(self, controller, op, traj, info) -> None:
        try:
            self._value = controller._move(op, traj, info)
        except BaseException as exc:        # handed to the controller's thread at _sync
            self._error = exc

    def stop(self) -> None:
        self.stopping.set()

    def result(self) -> str:
        """The motion's trace line once it has ended; its error raised here."""
        while self.thread.is_alive():
            self.thread.join(0.05)          # in steps: Ctrl-C reaches the waiting thread
        if self._error is not None:
            raise self._error
        return self._value
