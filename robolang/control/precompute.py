"""PreComputeTraj (docs/control.md): the controller's side of the compute-server link.

:class:`Precompute` owns the link (an embedded server process or a configured address),
the trajectory cache and the controller's own fallback. For every motion
:meth:`Precompute.trajectory` answers, in this order:

1. **cache** — a trajectory stored under the motion's content address
   (:func:`robolang.control.cache.cache_key`), without asking the server. An entry carries
   the verdict of the check it passed (:meth:`Precompute.verdict_key`: check and
   validation code, robot and limits, margins); with this check's verdict a memory entry
   is used as it is and a disk entry (its digest verified by the cache) passes
   :func:`verify_sampled`, a cheap re-derivation at random samples. Without it the entry is
   validated and checked in full like a server answer. An entry that fails is discarded
   with a warning and the motion is computed again (docs/control.md, "What the cache
   guarantees");
2. **server** — ``Client.compute(request)``; the answer is validated (shape, finite, time
   grid, start and end on the requested points, tool poses = ``fkine(q)``) and checked
   here with :func:`robolang.motion.check` before it enters the cache — a refusal raises
   :class:`~robolang.errors.MotionRefused`. The server's error replies about this one
   motion (``bad-request``, ``unreachable``, ``too-large``, ``internal``) are refusals of
   the motion (InputError / MotionRefused); the link stays up;
3. **fallback** — when the link is down (the server died, closed the connection, did not
   answer within ``compute_timeout``, or sent something that is not a valid answer): the
   controller's own trapezoid profile — a joint motion through its joint points
   (:func:`trapezoid_path`), a Cartesian or circular one along its path
   (:func:`cartesian_trapezoid`), stopping at each via — with torques from the
   controller's model; a warning says so and the program goes on. The fallback first
   validates the request as the server would (:func:`validate_request`). A fallback
   trajectory is checked but never cached (it is not the generator's answer).

Before IPRETRAJ (link "off") every motion is a joint-space trapezoid ("as the robot worked
before the thesis"); the controller gives a one-time notice.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import time
from dataclasses import dataclass

import numpy as np

from ..errors import (InputError, MotionRefused, ProtocolError, RobolangError,
                      ServerUnavailable)
from ..motion import (CartesianRequest, CircularRequest, JointRequest, Trajectory, check,
                      check_request, default_singular_margin, trapezoid, with_dynamics)
from ..motion.cartesian import arc_geometry
from ..motion.drive import check_pose
from ..motion.paul import check_timing
from ..server.client import parse_address
from .cache import TrajectoryCache, cache_key, check_hash

#: Tolerance on where a server trajectory starts and ends, rad.
_END_TOL = 1e-6
#: Tolerance on the tool positions a trajectory carries against ``fkine(q)``, m.
_POSE_TOL = 1e-6
#: Samples at which those tool positions are compared (evenly spread, ends included).
_POSE_SAMPLES = 257
#: Longest motion (all its segments), s; and at most MAX_MOTION_SAMPLES servo periods.
#: Half an hour: below the planners' own sample bound (2,000,000, robolang.motion), so a
#: program meets this message first; ~0.5 GB of trajectory for a Cartesian motion.
MAX_MOTION_S = 1800.0
#: Most servo periods of one motion: half an hour at 1 kHz.
MAX_MOTION_SAMPLES = 1_800_000
#: Longest WAIT, s (and at most MAX_WAIT_SAMPLES servo periods): one hour at 1 kHz.
MAX_WAIT_S = 3600.0
MAX_WAIT_SAMPLES = 3_600_000
#: Protocol error codes that the server (or the client's size limits) give about one
#: motion; they refuse that motion and leave the link up.
_MOTION_CODES = {"too-large": "the motion's trajectory is too large for the compute-server "
                              "link; use a shorter time or split the motion",
                 "internal": "the compute server failed on this motion"}
#: What becomes of a motion whose answer the link cannot give: the controller's own profile
#: (joint and Cartesian motions) or plan (JPOS ... AVOID).
_TRAPEZOID = "uses the controller's trapezoid profile"
_OWN_PLAN = "is planned by the controller"


def _this_and_later(this: str) -> str:
    """The warning's "this and later motions …" part for what becomes of this motion."""
    if this == _TRAPEZOID:
        return "this and later motions use the controller's trapezoid profile"
    return f"this motion {this}, later ones use the controller's trapezoid profile"


#: Link failures (a bad, late or missing answer) in a row after which the link stays down
#: until the next IPRETRAJ; after each earlier one the controller reconnects at once
#: (docs/control.md, docs/security.md §2).
MAX_LINK_FAILURES = 2


#: Largest trajectory reply the controller's client accepts, bytes (64 MiB). It bounds the
#: longest motion on every path (server, cache, fallback, before IPRETRAJ), so that what
#: ``check`` passes is what ``run`` runs whether or not the generator is up.
LINK_REPLY_BYTES = 64 * 1024 * 1024


def link_max_samples(n: int) -> int:
    """Most samples of one motion of an ``n``-joint robot that fit the link's reply limit:
    ``LINK_REPLY_BYTES // (8·(1 + 4n))`` (399,457 for the IRB-6; docs/protocol.md)."""
    from ..server.messages import trajectory_bytes
    return LINK_REPLY_BYTES // trajectory_bytes(1, n)


def max_motion_time(dt: float, n: int | None = None) -> float:
    """Longest motion at servo period ``dt``, s: ``min(MAX_MOTION_S, MAX_MOTION_SAMPLES·dt)``
    and, for an ``n``-joint robot, ``(link_max_samples(n) − 2)·dt`` (the samples
    ``floor(T/dt + 1/2) + 1`` of a motion of that length fit the link)."""
    limit = min(MAX_MOTION_S, MAX_MOTION_SAMPLES * float(dt))
    if n is not None:
        limit = min(limit, (link_max_samples(n) - 2) * float(dt))
    return limit


def motion_limit_text(dt: float, n: int) -> str:
    """Why :func:`max_motion_time` is what it is, for messages."""
    if max_motion_time(dt, n) < min(MAX_MOTION_S, MAX_MOTION_SAMPLES * float(dt)):
        return (f"the longest trajectory the compute link carries: {link_max_samples(n):,} "
                f"samples of {n} joints at dt {float(dt):g} s")
    return f"at most {min(MAX_MOTION_SAMPLES, int(MAX_MOTION_S / float(dt))):,} servo samples"


def max_wait_time(dt: float) -> float:
    """Longest WAIT at servo period ``dt``: ``min(MAX_WAIT_S, MAX_WAIT_SAMPLES·dt)`` s."""
    return min(MAX_WAIT_S, MAX_WAIT_SAMPLES * float(dt))


@dataclass
class Answer:
    """A trajectory and where it came from.

    ``source``: ``"cache"``, ``"server"``, ``"fallback"`` (link lost) or ``"trapezoid"``
    (before IPRETRAJ); ``cache``: ``"hit"``, ``"miss"`` or None (not consulted);
    ``compute_s``: wall time spent getting it (not deterministic, report only);
    ``notes``: warnings about this motion (e.g. a trapezoid slowed to its limits);
    ``scene_checked``: already checked against the scene in this process (a plan of the
    controller's own), so the Controller does not check it twice;
    ``key``: its cache key when it is (or now is) a cache entry; ``scenes``: the scene
    verdicts stored with that entry (:meth:`robolang.control.cell.Cell.verdict_key`).
    """

    traj: Trajectory
    source: str
    cache: str | None
    compute_s: float
    notes: tuple = ()
    scene_checked: bool = False
    key: str | None = None
    scenes: tuple = ()


class Precompute:
    """The compute-server link, the cache and the fallback of one controller.

    Parameters
    ----------
    robot : Robot
        The controller's model (its fingerprint keys the cache).
    server : str or None
        ``"HOST:PORT"`` of a running server; None starts an embedded local server
        process at :meth:`connect`.
    cache : TrajectoryCache
    timeout : float
        Seconds for connecting and for the INIT/PING replies.
    compute_timeout : float
        Seconds allowed for one trajectory; beyond it the motion falls back.
    warn : callable(text, detail)
        Receives warnings (link lost, fallback): a deterministic text and the
        underlying error's message (which may name addresses).
    notice : callable(text)
        Receives notices for the trace (a reconnection after a bad answer).
    server_start : robolang.server.process.BackgroundStart, optional
        An embedded server already starting (``robolang run`` begins one before it
        parses the program); the first IPRETRAJ uses it, :meth:`close` ends it if unused.

    Attributes
    ----------
    require : bool
        ``--require-server``: when the server cannot be used (unreachable at IPRETRAJ, or
        no usable answer after reconnecting), raise ServerUnavailable instead of falling
        back.
    """

    def __init__(self, robot, *, server=None, cache: TrajectoryCache | None = None,
                 timeout: float = 5.0, compute_timeout: float = 10.0, warn=None, notice=None,
                 server_start=None):
        self.robot = robot
        self.fingerprint = robot.fingerprint()
        self.address = None if server is None else parse_address(server)
        self.cache = cache if cache is not None else TrajectoryCache()
        self.timeout = float(timeout)
        self.compute_timeout = float(compute_timeout)
        self._warn = warn or (lambda text, detail=None: None)
        self._notice = notice or (lambda text: None)
        self.require = False
        self._failures = 0          # link failures in a row (MAX_LINK_FAILURES)
        self.client = None
        self._process = None        # the embedded server process, once started
        self._start = None          # its start in progress (a _BackgroundStart)
        self._start_error = None    # why the last start failed
        self._prestart = server_start   # a start begun before the program was parsed
        if server_start is not None and hasattr(server_start, "link"):
            # connect and INIT as soon as it listens, while the set-up goes on; the first
            # motion that needs the server takes that client (docs/performance.md)
            server_start.link(self._new_client)
        self._deferred = False          # IPRETRAJ left the start to the first miss
        self.state = "off"          # "off" (no IPRETRAJ), "up", "down" (lost; fallback)
        self.fallbacks = 0
        self.compute_s = 0.0
        self._verdicts: dict[str, str] = {}

    # ------------------------------------------------------------------ link
    @property
    def link(self) -> str:
        """``"off"``, ``"down"``, ``"embedded"`` or ``"HOST:PORT"`` (as configured)."""
        if self.state != "up":
            return self.state
        return "embedded" if self.address is None else f"{self.address[0]}:{self.address[1]}"

    def connect(self) -> bool:
        """IPRETRAJ: start or reach the server and initialise its generator with the robot.

        A link already up is kept (after a PING); a lost one is re-established (a new
        embedded process if it was embedded). Returns whether the link is up; on failure
        a warning is given and motions use the fallback.
        """
        if self.state == "up" and self.client is not None:
            try:
                self.client.ping()
                return True
            except RobolangError:
                self._drop()
        if self.address is None:
            # embedded: connected to at the first motion that is not a cache hit; started
            # now, in the background, when the cache is empty (every motion will need it),
            # else only at that first miss (docs/control.md, IPRETRAJ)
            self._drop()
            if self._start is None and (self._process is None or not self._process.alive()):
                self._stop_process()
                if self._prestart is not None or self._cache_is_empty():
                    self._start = self._prestart or _background_start(self._start_timeout())
                else:
                    self._deferred = True       # started by the first miss
                self._prestart = None
            self.state = "up"
            return True
        try:
            self._open_client(*self.address)
        except (ServerUnavailable, ProtocolError) as exc:
            self._drop()
            self.state = "down"
            if self.require:
                raise ServerUnavailable(f"the compute server {self._where()} cannot be used "
                                        f"(--require-server): {exc}") from None
            self._warn("cannot reach the compute server; motions use the controller's "
                       "trapezoid profile", str(exc))
            return False
        self.state = "up"
        return True

    def _cache_is_empty(self) -> bool:
        return len(self.cache) == 0 and self.cache.disk_entries() == 0

    def _start_timeout(self) -> float:
        return max(self.timeout, 10.0)

    @property
    def process(self):
        """The embedded server's :class:`~robolang.server.ServerProcess` (None if none).

        Waits for a start in progress (:meth:`connect` starts it in the background).
        """
        start = self._start
        if start is not None:
            self._process, self._start_error = start.result()
            self._start = None          # only now: a Ctrl-C while waiting leaves it to close()
        return self._process

    def _link_client(self, this: str = _TRAPEZOID) -> bool:
        """Connect to the embedded server and INIT it, at the first motion that needs it.

        Returns whether the link is up; on failure the link is down with a warning
        (as a failed IPRETRAJ would give; ``this`` says what becomes of this motion).
        """
        if self._deferred:                  # the first miss since IPRETRAJ: start it now
            self._deferred = False
            self._start = _background_start(self._start_timeout())
        start = self._start
        proc = self.process
        try:
            if proc is None:
                raise self._start_error or ServerUnavailable("no compute server process")
            early = start.take_link() if hasattr(start, "take_link") else None
            if early is None:
                self._open_client(proc.host, proc.port)
            elif early[1] is not None:
                raise early[1]
            else:
                self.client = early[0]
        except (ServerUnavailable, ProtocolError) as exc:
            self._drop()
            self.state = "down"
            what = "cannot reach the compute server" if proc is None else "compute server lost"
            self._warn(f"{what}; {_this_and_later(this)} until the next IPRETRAJ", str(exc))
            return False
        return True
    def _open_client(self, host: str, port: int) -> None:
        """Connect to the server at ``host:port`` and INIT it (:meth:`_new_client`)."""
        self.client = self._new_client(host, port)

    def _new_client(self, host: str, port: int):
        """A client of the server at ``host:port`` (replies bounded by LINK_REPLY_BYTES),
        INIT done with the robot; closed again if INIT fails."""
        from ..server import Client
        client = Client(host, port, timeout=self.timeout, compute_timeout=self.compute_timeout,
                        max_reply_bytes=LINK_REPLY_BYTES)
        try:
            client.init(self.robot)
        except BaseException:
            client.close()
            raise
        return client

    def _where(self) -> str:
        return "(embedded)" if self.address is None else f"{self.address[0]}:{self.address[1]}"

    def _link_failed(self, exc: RobolangError, this: str = _TRAPEZOID) -> bool:
        """A bad, late or missing answer: drop the connection and reconnect at once,
        unless this is the MAX_LINK_FAILURES-th failure in a row (then the link stays down
        until the next IPRETRAJ). Returns whether the link is up again. ``this`` says what
        becomes of this motion (the trapezoid, or a plan of the controller's own)."""
        self._drop()
        self._failures += 1
        if self._failures >= MAX_LINK_FAILURES:
            self.state = "down"
            if self.require:
                raise ServerUnavailable(f"the compute server {self._where()} gave no usable "
                                        f"answer {self._failures} times in a row "
                                        f"(--require-server): {exc}") from None
            self._warn(f"the compute server gave no usable answer {self._failures} times in "
                       f"a row; {_this_and_later(this)} until the next IPRETRAJ", str(exc))
            return False
        what = ("compute server lost" if isinstance(exc, ServerUnavailable)
                else "the compute server's answer cannot be used")
        self._warn(f"{what}; this motion {this}; reconnecting", str(exc))
        self.state = "down"
        if self.connect():
            self._notice(f"reconnected to the compute server after a bad answer "
                         f"({self._failures} of {MAX_LINK_FAILURES - 1} allowed in a row)")
            return True
        return False

    def disconnect(self) -> None:
        """QPRETRAJ: shut the generator down, close the connection, end the embedded process."""
        self._drop()
        self._stop_process()
        self.state = "off"

    def _drop(self) -> None:
        client, self.client = self.client, None
        if client is not None:
            try:
                client.close()
            except Exception:  # pragma: no cover - close never raises by contract
                pass

    def _stop_process(self) -> None:
        self._deferred = False
        start, self._start = self._start, None
        if start is not None:       # never connected to: end it without waiting for it
            start.cancel()
        proc, self._process = self._process, None
        if proc is not None:
            proc.retire()

    # ------------------------------------------------------------------ trajectories
    def trajectory(self, request, points: np.ndarray) -> Answer:
        """The checked trajectory of ``request``.

        Parameters
        ----------
        request : JointRequest | CartesianRequest | CircularRequest
        points : (k+1, n) array
            The motion's joint points (start, vias/arc via, end) for the fallback.

        Raises
        ------
        MotionRefused
            The check refused the motion (nothing is cached, nothing moves).
        """
        _check_size(request)
        if self.state == "off":
            return self.fallback(request, points, source="trapezoid")
        start = time.perf_counter()
        key = cache_key(self.robot, request, fingerprint=self.fingerprint)
        hit = self._cache_hit(key, request, points)
        if hit is not None:
            return Answer(hit, "cache", "hit", time.perf_counter() - start, key=key,
                          scenes=self.cache.scenes(key))
        attempts = 2 if self.require else 1  # --require-server: retry once, never fall back
        while (self.state == "up" and attempts > 0
               and (self.client is not None or self._link_client())):
            attempts -= 1
            try:
                traj = self.client.compute(request)  # T derived from q by the client
                _validate(self.robot, traj, request, points, check_poses=False)
            except (ServerUnavailable, ProtocolError) as exc:
                code = getattr(exc, "code", None)
                if isinstance(exc, ProtocolError) and code in _MOTION_CODES:
                    raise _motion_error(code, exc) from None
                self._link_failed(exc)
                if self.require and self.state != "up":
                    raise ServerUnavailable(f"the compute server {self._where()} cannot be "
                                            f"used (--require-server): {exc}") from None
                continue
            else:
                self._failures = 0
                self.check(request, traj)
                traj = self.cache.put(key, traj, self.verdict_key(request))
                dt = time.perf_counter() - start
                self.compute_s += dt
                return Answer(traj, "server", "miss", dt, key=key)
        self.fallbacks += 1
        ans = self.fallback(request, points, source="fallback")
        ans.cache = "miss"
        return ans

    def plan(self, scene, q_start, q_goal, *, t, speed: float, dt: float, grip: float,
             seed: int, budget: float, collision=None):
        """``JPOS … AVOID`` on the compute server: the scene travels with the request
        (docs/scene.md, *Planning on the compute server*).

        The answer is validated (:func:`_validate_plan`) and checked against the robot's
        limits (:func:`robolang.motion.check`) here; the Controller checks it against the
        scene at its one place (it never trusts the server). Plans are not cached.

        Returns
        -------
        (Trajectory, ndarray (k, n)) or None
            The server's trajectory and waypoints; None when the controller is to plan in
            its own process: no IPRETRAJ yet, the link down, or the server failed on this
            motion (a warning, with a reconnection as for any motion), or it has no planner.

        Raises
        ------
        robolang.scene.PlanRefused, MotionRefused
            The server's refusal (start or goal in collision, no path within the budget, a
            time too short) or the check's.
        ServerUnavailable
            ``--require-server`` and no usable answer.

        ``collision``: the robot's collision model, sent as shapes for a robot without a
        DH table (docs/protocol.md §3).
        """
        from ..scene.plan import PlanRefused
        if self.state != "up":
            if self.require and self.state == "down":
                raise ServerUnavailable(f"the compute server {self._where()} cannot be used "
                                        f"(--require-server)")
            return None
        start = time.perf_counter()
        attempts = 2 if self.require else 1  # --require-server: retry once, never fall back
        why = None
        while (self.state == "up" and attempts > 0
               and (self.client is not None or self._link_client(_OWN_PLAN))):
            attempts -= 1
            try:
                traj, waypoints = self.client.plan(q_start, q_goal, scene, t=t, speed=speed,
                                                   dt=dt, grip=grip, seed=seed, budget=budget,
                                                   collision=collision)
                _validate_plan(self.robot, traj, waypoints, q_start, q_goal, dt, t)
            except PlanRefused as exc:
                if exc.reason != "unavailable":
                    raise
                if self.require:
                    raise ServerUnavailable(f"the compute server {self._where()} cannot plan "
                                            f"(--require-server): {exc}") from None
                self._warn("the compute server has no planner; the controller plans this "
                           "motion", str(exc))
                return None
            except (ServerUnavailable, ProtocolError) as exc:
                code = getattr(exc, "code", None)
                if isinstance(exc, ProtocolError) and code in _MOTION_CODES:
                    raise _motion_error(code, exc) from None
                why = exc
                self._link_failed(exc, _OWN_PLAN)
                if self.require and self.state != "up":
                    raise ServerUnavailable(f"the compute server {self._where()} cannot be "
                                            f"used (--require-server): {exc}") from None
                continue
            else:
                self._failures = 0
                check(self.robot, traj)
                self.compute_s += time.perf_counter() - start
                return traj, waypoints
        if self.require:
            raise ServerUnavailable(f"the compute server {self._where()} cannot be used "
                                    f"(--require-server)" + (f": {why}" if why else ""))
        self.fallbacks += 1
        return None

    def verdict_key(self, request) -> str:
        """What a stored "passed the check" depends on: the check's and the validation's
        code (:func:`~robolang.control.cache.check_hash`), the robot with its limits
        (fingerprint) and the singularity margins of the motion's kind."""
        margin = None if isinstance(request, JointRequest) else default_singular_margin(self.robot)
        kind = json.dumps(sorted((margin or {}).items()))
        got = self._verdicts.get(kind)
        if got is None:
            h = hashlib.sha256(f"robolang-verdict-v1|{check_hash()}|{self.fingerprint}|"
                               f"{kind}".encode())
            got = self._verdicts[kind] = h.hexdigest()
        return got

    def discard(self, request) -> None:
        """Forget the cached trajectory of ``request`` (memory and file): one that a later
        check refused (the setpoint guard) must not be served again."""
        self.cache.reject(cache_key(self.robot, request, fingerprint=self.fingerprint))

    def _cache_hit(self, key: str, request, points: np.ndarray) -> Trajectory | None:
        """The cached trajectory of ``key`` if it may move the robot, else None.

        An entry whose stored verdict is this check's (:meth:`verdict_key`) is not checked
        again: from memory it is used as it is (immutable since it was stored or verified),
        from disk (its digest verified by the cache) it must pass :func:`verify_sampled`. An
        entry without this verdict is validated and checked in full (:meth:`accept`) and
        stored again with it. A refused entry is discarded with a warning and the motion
        computed again (docs/control.md, "What the cache guarantees").
        """
        found = self.cache.lookup(key, self.robot.n)
        if found is None:
            return None
        traj, verdict, origin = found
        why = "a cached trajectory is not valid for this motion; it is discarded and " \
              "computed again"
        if traj is None:                           # a file the cache refused (digest, format)
            self._warn(why, f"the cache entry {origin}")
            return None
        verdict_now = self.verdict_key(request)
        try:
            if verdict != verdict_now:
                self.accept(traj, request, points, who="cached")
            elif origin == "disk":          # digest and finite values: tested by the cache
                verify_sampled(self.robot, traj, request, points, SystemSamples(),
                               finite=False)
        except (ProtocolError, MotionRefused, InputError) as exc:
            self.cache.reject(key)
            self._warn(why, str(exc))
            return None
        if verdict != verdict_now:
            traj = self.cache.put(key, traj, verdict_now)
        return traj

    def accept(self, traj: Trajectory, request, points: np.ndarray, *, who: str) -> None:
        """Validate (:func:`_validate`) and check a trajectory before it may move the robot.

        Raises
        ------
        ProtocolError
            Not a trajectory of this request (shape, values, time grid, ends, poses).
        MotionRefused
            The check refuses it.
        """
        _validate(self.robot, traj, request, points, who=who)
        self.check(request, traj)

    def check(self, request, traj: Trajectory) -> None:
        """The workspace and limit check of a generator's (server or cache) trajectory:
        :func:`robolang.motion.check_request` — the timing rules and the request's
        closed-form speed and acceleration peaks (whatever the samples), then the sampled
        check (Cartesian motions with singularity margins); a refusal for timing names the
        shortest passing time of the offending segment."""
        check_request(self.robot, request, traj)

    def fallback(self, request, points: np.ndarray, *, source: str) -> Answer:
        """The controller's own trapezoid profile (checked; torques from its model).

        With the link lost (``source="fallback"``) a Cartesian motion keeps its path:
        :func:`cartesian_trapezoid` along its lines (stopping at each via) or its arc; a
        joint motion, and every motion before IPRETRAJ (``source="trapezoid"``), is
        :func:`trapezoid_path` through ``points`` in joint space, stopping at each.
        """
        start = time.perf_counter()
        _check_size(request)
        validate_request(self.robot, request)
        if source == "fallback" and not isinstance(request, JointRequest):
            traj, notes = cartesian_trapezoid(self.robot, request)
        else:
            traj, notes = trapezoid_path(self.robot, points, _segment_times(request),
                                         dt=request.dt)
        traj = with_dynamics(self.robot, traj)
        if source == "fallback":
            self.check(request, traj)
        else:
            check(self.robot, traj)
        return Answer(traj, source, None, time.perf_counter() - start, tuple(notes))

    def close(self) -> None:
        self.disconnect()
        start, self._prestart = self._prestart, None
        if start is not None:
            start.cancel()


def _background_start(timeout: float):
    from ..server.process import BackgroundStart
    return BackgroundStart(timeout)


def validate_request(robot, request) -> None:
    """What the server validates before planning, with :mod:`robolang.motion`'s own checks.

    Timing (:func:`robolang.motion.paul.check_timing`: positive finite times, tacc, dt),
    rigid poses (:func:`robolang.motion.drive.check_pose`), the joint count, and for a
    circle three distinct, non-collinear points (:func:`robolang.motion.cartesian.arc_geometry`).
    The trapezoid does not blend, so the tacc-against-segment-time rule is not applied.

    Raises
    ------
    InputError
    """
    check_timing(_times_of(request), request.tacc, request.dt)
    if isinstance(request, JointRequest):
        if request.points.shape[1] != robot.n:
            raise InputError(f"points have {request.points.shape[1]} joints, the robot "
                             f"{robot.n}")
        return
    check_pose(request.poses, "poses", batch=True)
    if request.q0.shape != (robot.n,):
        raise InputError(f"q0 has {request.q0.size} joints, the robot {robot.n}")
    if isinstance(request, CircularRequest):
        arc_geometry(*(request.poses[i, :3, 3] for i in range(3)))


def _check_size(request) -> None:
    """Refuse a motion longer than :func:`max_motion_time` before anything is allocated."""
    total = float(np.sum(_times_of(request)))
    n = request.points.shape[1] if isinstance(request, JointRequest) else request.q0.size
    limit = max_motion_time(request.dt, n)
    if not total <= limit:
        raise InputError(f"a motion may last at most {limit:g} s "
                         f"({motion_limit_text(request.dt, n)}), this one {total:g} s")


def _motion_error(code: str, exc: ProtocolError) -> RobolangError:
    """The refusal of one motion for a server error reply ``code`` (see _MOTION_CODES)."""
    text = f"{_MOTION_CODES[code]} ({exc})"
    if code == "too-large":
        return InputError(text)
    return MotionRefused(text, kind="server")


def _times_of(request) -> np.ndarray:
    if isinstance(request, CircularRequest):
        return np.array([request.time])
    return np.asarray(request.times, dtype=float)


def _segment_times(request) -> np.ndarray:
    if isinstance(request, CircularRequest):
        return np.array([0.5 * request.time, 0.5 * request.time])
    return np.asarray(request.times, dtype=float)


def trapezoid_path(robot, points, times, *, dt: float) -> tuple[Trajectory, list[str]]:
    """Point-to-point trapezoids through ``points (k+1, n)`` with segment ``times (k,)``.

    Each segment is :func:`robolang.motion.trapezoid` (one path coordinate σ for all
    joints) with its given time; a segment too short for the limits takes its shortest
    time instead (a note says so). The limits hold both on the DH joint rates and on
    ``robot.limit_rates`` (the IRB-6's ABB axis rates, which its motors limit): the
    profile's ``σ̇_max = min_j min(v_j/|Δ_j|, v_j/|LΔ_j|)`` (likewise ``σ̈_max``) is handed to
    the trapezoid as per-joint limits ``σ̇_max·|Δ_j|``. The segments are joined end to start
    (the shared sample once), so the robot stops at every point.

    Returns
    -------
    traj : Trajectory (no tau / T)
    notes : list of str
    """
    points = np.asarray(points, dtype=float)
    notes: list[str] = []
    parts = []
    t0 = 0.0
    for i in range(points.shape[0] - 1):
        T = float(times[i]) if i < len(times) else None
        qd_lim, qdd_lim = _segment_limits(robot, points[i + 1] - points[i])
        try:
            seg = trapezoid(points[i], points[i + 1], qd_max=qd_lim, qdd_max=qdd_lim, dt=dt,
                            time=T)
        except MotionRefused as exc:
            seg = trapezoid(points[i], points[i + 1], qd_max=qd_lim, qdd_max=qdd_lim, dt=dt,
                            time=exc.min_time)
            notes.append(f"segment {i + 1} takes {seg.duration:.3f} s instead of {T:.3f} s "
                         f"(the trapezoid's limits)")
        sl = slice(0 if i == 0 else 1, None)
        parts.append((seg.t[sl] + t0, seg.q[sl], seg.qd[sl], seg.qdd[sl]))
        t0 += seg.duration
    t, q, qd, qdd = (np.concatenate(c) for c in zip(*parts))
    return Trajectory(t, q, qd, qdd), notes


#: Poses per segment at which :func:`cartesian_trapezoid` measures how fast the joints move
#: along the path (``dq/dσ``) to turn the joint limits into limits on σ.
PATH_PROBES = 65
#: Share of the σ acceleration limit the profile uses: the rest covers the path's curvature
#: in joint space (the ``d²q/dσ²·σ̇²`` term), which the first-order bound leaves out.
PATH_ACCEL_SHARE = 0.8


def _path_segments(request):
    """``[(pose_of(σ), time)]``: each segment of a Cartesian or circular request as a map
    from ``σ (k,)`` in [0, 1] to tool poses ``(k, 4, 4)`` with exactly the segment's end
    pose at σ = 1.

    A line is Paul's drive transform from its start pose (:func:`robolang.motion.drive.
    drive_params`): the tool centre moves on the straight line, the orientation turns about
    the drive axes, both linear in σ. An arc is the circle through its three points
    (:func:`robolang.motion.cartesian.arc_geometry`) with the angle ``σ·sweep`` and the
    orientation of ``start → end`` turned the same way (as :func:`robolang.motion.cartesian.
    arc_poses`).
    """
    from ..motion.drive import drive_matrix, drive_params
    segs = []
    if isinstance(request, CircularRequest):
        S, V, E = request.poses
        centre, R, u, w, _, sweep = arc_geometry(S[:3, 3], V[:3, 3], E[:3, 3])
        prm = drive_params(S, E)

        def arc(sig, S=S, E=E, prm=prm, centre=centre, R=R, u=u, w=w, sweep=sweep):
            phi = sig * sweep
            out = np.zeros((sig.size, 4, 4))
            out[:, :3, 3] = centre + R * (np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * w)
            rot = sig[:, None] * np.array([0.0, 0.0, 0.0, prm[3], prm[4]])
            out[:, :3, :3] = S[:3, :3] @ drive_matrix(rot, np.full(sig.size, prm[5]))[:, :3, :3]
            out[:, 3, 3] = 1.0
            out[sig >= 1.0] = E
            return out
        return [(arc, float(request.time))]
    P = request.poses
    for i, T in enumerate(np.asarray(request.times, dtype=float)):
        prm = drive_params(P[i], P[i + 1])

        def line(sig, A=P[i], B=P[i + 1], prm=prm):
            out = A @ drive_matrix(sig[:, None] * prm[:5], np.full(sig.size, prm[5]))
            out[sig >= 1.0] = B
            return out
        segs.append((line, float(T)))
    return segs


def cartesian_trapezoid(robot, request, *, scale: float = 1.0,
                        _rounds: int = 3) -> tuple[Trajectory, list[str]]:
    """The controller's own profile for a Cartesian or circular request: on its path.

    Each segment (a line between two of ``request.poses``, or the whole arc of a circle)
    is run with one trapezoid in its path coordinate σ from 0 to 1
    (:func:`robolang.motion.trapezoid` on one coordinate), at rest at each via point, in
    its requested time; the joints come from the robot's own IK (``robot.ikine``, closed
    form on the IRB-6, one batched call for all samples through
    :func:`robolang.motion.cartesian.solve_path`) and their rates from differences of q
    (:func:`robolang.motion.trajectory.differentiate`). So the tool stays on the motion's
    lines (to the IK's accuracy) where a joint-space trapezoid would cut across.

    The σ limits come from the joint limits: with ``g_j = max |dq_j/dσ|`` over
    :data:`PATH_PROBES` poses of the segment (in ``robot.limit_rates`` coordinates),
    ``σ̇_max = min_j qd_max_j/g_j`` and ``σ̈_max = PATH_ACCEL_SHARE·min_j qdd_max_j/g_j``. A
    segment too short for them takes its shortest time (a note says so). If the sampled
    joint rates still exceed the limits by a factor ``s`` (the path's curvature), every
    limit is divided by ``s`` (``s²`` for the acceleration) and the motion planned again
    (at most three rounds; the check decides after that).

    Returns
    -------
    traj : Trajectory (no tau / T)
    notes : list of str

    Raises
    ------
    MotionRefused
        A pose of the path out of reach (``kind="reach"``).
    """
    from ..motion.cartesian import solve_path
    from ..motion.check import limit_rates
    from ..motion.trajectory import differentiate
    dt = request.dt
    q_start = np.asarray(request.q0, dtype=float)
    probe = np.linspace(0.0, 1.0, PATH_PROBES)
    qd_max = np.asarray(robot.qd_max, dtype=float)
    qdd_max = np.asarray(robot.qdd_max, dtype=float)
    notes: list[str] = []
    t_parts, pose_parts = [], []
    t0 = 0.0
    q_from = q_start
    for i, (pose_of, T) in enumerate(_path_segments(request)):
        poses = pose_of(probe)
        qp = solve_path(robot, poses, probe, q_from)
        g = np.max(np.abs(limit_rates(robot, np.diff(qp, axis=0) / np.diff(probe)[:, None])),
                   axis=0)
        with np.errstate(divide="ignore"):
            V = float(np.min(np.where(g > 0, qd_max / g, np.inf))) / scale
            A = PATH_ACCEL_SHARE * float(np.min(np.where(g > 0, qdd_max / g, np.inf))) / scale**2
        if not np.isfinite(V):                    # the tool does not move: any σ rate
            V = A = 1.0 / max(T, dt)
        try:
            sig = trapezoid([0.0], [1.0], qd_max=V, qdd_max=A, dt=dt, time=T)
        except MotionRefused as exc:
            sig = trapezoid([0.0], [1.0], qd_max=V, qdd_max=A, dt=dt, time=exc.min_time)
            notes.append(f"segment {i + 1} takes {sig.duration:.3f} s instead of {T:.3f} s "
                         f"(the trapezoid's limits along the path)")
        sl = slice(0 if i == 0 else 1, None)
        t_parts.append(sig.t[sl] + t0)
        pose_parts.append(pose_of(sig.q[sl, 0]))
        t0 += sig.duration
        q_from = qp[-1]
    t = np.concatenate(t_parts)
    poses = np.concatenate(pose_parts)
    q = solve_path(robot, poses, t, q_start)
    qd, qdd = differentiate(t, q)
    over = max(float(np.max(np.abs(limit_rates(robot, qd)) / qd_max)),
               math.sqrt(float(np.max(np.abs(limit_rates(robot, qdd)) / qdd_max))))
    if over > 1.0 and _rounds > 1:
        traj, more = cartesian_trapezoid(robot, request, scale=scale * over * (1 + 1e-3),
                                         _rounds=_rounds - 1)
        return traj, more
    return Trajectory(t, q, qd, qdd), notes


def _segment_limits(robot, delta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-joint speed/acceleration limits for the trapezoid of one straight joint move.

    A hair (1e-9) inside the limits, so that the check's strict comparison passes the
    samples the profile puts exactly on them.
    """
    rates = getattr(robot, "limit_rates", None)
    d_dh = np.abs(delta)
    d_lim = np.abs(np.asarray(rates(delta), dtype=float)) if rates is not None else d_dh
    out = []
    for lim in (robot.qd_max, robot.qdd_max):
        with np.errstate(divide="ignore", over="ignore"):   # a tiny Δ: an infinite rate
            s = min(np.min(np.where(d_dh > 0, lim / d_dh, np.inf)),
                    np.min(np.where(d_lim > 0, lim / d_lim, np.inf)))
        if not np.isfinite(s):                       # nothing moves
            out.append(np.asarray(lim, dtype=float))
            continue
        s *= 1.0 - 1e-9
        out.append(np.where(d_dh > 0, s * d_dh, 1.0))
    return out[0], out[1]


def _validate(robot, traj: Trajectory, request, points: np.ndarray, *,
              who: str = "server's", check_poses: bool = True) -> None:
    """A server answer or cache entry must be a full trajectory of ``request``.

    Torques and tool poses present, ``q (m, n)`` with the robot's n, every value finite; ``t`` starts at 0
    and steps by ``dt`` (each step in ``[dt/2, 3dt/2]``: the last sample sits exactly on
    the duration, :func:`robolang.motion.trajectory.sample_times`); the duration is the
    request's; ``q[0]`` is the start; a joint motion ends on its end point, a Cartesian one
    with ``fkine(q[-1])`` on the requested end position; stored tool positions ``T[:, :3, 3]``
    equal ``fkine(q)`` (1 µm) at 257 evenly spread samples (they feed the report and the
    viewer only; the checks and the servos use q).

    Raises
    ------
    ProtocolError
    """
    name = f"the {who} trajectory"
    n = robot.n
    if (traj.tau is None or traj.T is None or traj.q.ndim != 2 or traj.q.shape[1] != n
            or len(traj) < 2):
        raise ProtocolError(f"{name} lacks torques or tool poses or has the wrong shape")
    if not all(np.all(np.isfinite(a)) for a in (traj.t, traj.q, traj.qd, traj.qdd, traj.tau,
                                                  traj.T)):
        raise ProtocolError(f"{name} has non-finite values")
    steps = np.diff(traj.t)
    dt = request.dt
    if traj.t[0] != 0.0 or not (np.all(steps >= 0.5 * dt * (1 - 1e-9))
                                and np.all(steps <= 1.5 * dt * (1 + 1e-9))):
        raise ProtocolError(f"{name} is not sampled every {dt:g} s from 0")
    expected = float(np.sum(_segment_times(request)))
    if not math.isclose(traj.duration, expected, rel_tol=0, abs_tol=dt):
        raise ProtocolError(f"{name} lasts {traj.duration:.3f} s, "
                            f"the request {expected:.3f} s")
    if np.max(np.abs(traj.q[0] - points[0])) > _END_TOL:
        raise ProtocolError(f"{name} does not start at the requested start")
    if isinstance(request, JointRequest) and np.max(np.abs(traj.q[-1] - points[-1])) > _END_TOL:
        raise ProtocolError(f"{name} does not end at the requested point")
    if not isinstance(request, JointRequest):
        end = np.asarray(robot.fkine(traj.q[-1]))[:3, 3]
        miss = float(np.linalg.norm(end - request.poses[-1][:3, 3]))
        if miss > max(10.0 * request.tol, 1e-4):
            raise ProtocolError(f"{name} ends {miss * 1000:.3f} mm from the requested end")
    if not check_poses:  # the client derived T from q itself (docs/protocol.md §4)
        return
    # the tool poses feed the report and the viewer, never a check or the servos: compare
    # them at _POSE_SAMPLES evenly spread samples (first and last included) instead of
    # recomputing fkine for the whole trajectory
    idx = np.unique(np.linspace(0, len(traj) - 1, min(len(traj), _POSE_SAMPLES)).astype(int))
    p = np.asarray(robot.fkine(traj.q[idx])).reshape(-1, 4, 4)[:, :3, 3]
    if np.max(np.abs(p - traj.T[idx, :3, 3])) > _POSE_TOL:
        raise ProtocolError(f"{name}'s tool poses are not those of its joint angles")


def _validate_plan(robot, traj: Trajectory, waypoints: np.ndarray, q_start, q_goal,
                   dt: float, t=None) -> None:
    """A planned motion from the server must be a full trajectory from ``q_start`` to
    ``q_goal``: torques present, ``q (m, n)``, every value finite, ``t`` from 0 in steps of
    ``dt`` (each within ``[dt/2, 3dt/2]``), lasting ``t`` s when a time was given; the
    waypoints ``(k, n)`` finite, from the start to the goal. It is then checked (limits
    here, the scene by the Controller) like any answer.

    Raises
    ------
    ProtocolError
    """
    name = "the server's planned trajectory"
    n = robot.n
    if traj.tau is None or traj.q.ndim != 2 or traj.q.shape[1] != n or len(traj) < 2:
        raise ProtocolError(f"{name} lacks torques or has the wrong shape")
    if not all(np.all(np.isfinite(a)) for a in (traj.t, traj.q, traj.qd, traj.qdd, traj.tau)):
        raise ProtocolError(f"{name} has non-finite values")
    steps = np.diff(traj.t)
    if traj.t[0] != 0.0 or not (np.all(steps >= 0.5 * dt * (1 - 1e-9))
                                and np.all(steps <= 1.5 * dt * (1 + 1e-9))):
        raise ProtocolError(f"{name} is not sampled every {dt:g} s from 0")
    if t is not None and not math.isclose(traj.duration, t, rel_tol=0, abs_tol=dt):
        raise ProtocolError(f"{name} lasts {traj.duration:.3f} s, the request {t:.3f} s")
    ends = np.array([q_start, q_goal], dtype=float)
    for what, got in (("trajectory", traj.q[[0, -1]]), ("waypoints", waypoints[[0, -1]])):
        if np.max(np.abs(got - ends)) > _END_TOL:
            raise ProtocolError(f"{name}: its {what} do not run from the start to the goal")


#: Random samples a disk hit re-derives (besides the first and the last two).
VERIFY_SAMPLES = 16


class SystemSamples:
    """The random interior samples of :func:`verify_sampled`, drawn from the operating
    system's random source (``os.urandom``) on every call: nothing to seed, no state to
    learn, and no ``numpy.random`` (its import costs ≈ 7 ms). Has the one method
    :func:`verify_sampled` uses of a ``numpy.random.Generator``."""

    def integers(self, lo: int, hi: int, size: int) -> np.ndarray:
        """``size`` integers in ``[lo, hi)`` ``(size,)``, each 64 random bits modulo
        ``hi − lo`` (a bias below ``(hi − lo)/2⁶⁴``, nothing for sample indices)."""
        bits = np.frombuffer(os.urandom(8 * size), dtype=np.uint64)
        return (bits % np.uint64(hi - lo)).astype(np.intp) + lo


def verify_sampled(robot, traj: Trajectory, request, points: np.ndarray, rng, *,
                   samples: int = VERIFY_SAMPLES, finite: bool = True) -> None:
    """The cheap re-derivation of a cache entry read from disk (docs/control.md, "What the
    cache guarantees").

    In full (every sample): shape, every value finite (one sum per array: a NaN or an
    infinity makes it non-finite; ``finite=False`` leaves this to the caller — the cache
    tests it as it reads an entry, :func:`robolang.control.cache.read_entry`). Exactly: the
    duration is the request's, ``q[0]`` its
    start, a joint motion ends on its end point, a Cartesian one with ``fkine(q[-1])`` on its
    end position. At the first and last two samples and ``samples`` random interior ones
    (drawn from ``rng`` on each read — :class:`SystemSamples` on a disk hit — so whoever
    wrote the file cannot know them): the time
    grid (``t_i = i·dt``), the torques ``rne(q, qd, qdd)`` (armature, friction;
    1e-6·max(τmax, 1) N·m), the tool poses ``fkine(q)`` (1 µm), and that ``qd`` and ``qdd``
    are the rates of ``q`` and ``qd``: each lies between the backward and forward difference
    quotients around it, widened by their spread, by ``h²/3·|x3|`` (twice what a peak of
    the rate can leave that bracket by; ``x3`` the third difference quotient of the
    integrated quantity alone) and by 1e-3 of the largest limit.

    The samples' values are gathered once: ``q``, ``qd`` and ``qdd`` at the ``3 + k``
    samples and the ``4k`` of the rates' stencils (``i−1 … i+2``) into one
    ``(3, 3 + 5k, n)`` buffer, ``t`` at the same indices; speeds and accelerations are
    compared in one batch, ``(2, k, n)`` for the ``k`` interior samples.

    Raises
    ------
    ProtocolError
        Naming the first quantity that does not re-derive.
    """
    name = "the cached trajectory"
    n, m = robot.n, len(traj)
    if (traj.tau is None or traj.T is None or traj.q.ndim != 2 or traj.q.shape[1] != n
            or m < 2):
        raise ProtocolError(f"{name} lacks torques or tool poses or has the wrong shape")
    if finite:
        total = 0.0
        with np.errstate(over="ignore", invalid="ignore"):
            for a in (traj.t, traj.q, traj.qd, traj.qdd, traj.tau, traj.T):
                total += float(np.add.reduce(a, axis=None))
        if not math.isfinite(total):    # a NaN or an infinity anywhere makes it non-finite
            raise ProtocolError(f"{name} has non-finite values")
    dt = request.dt
    expected = math.fsum(map(float, _segment_times(request)))
    t, q, qd, qdd = traj.t, traj.q, traj.qd, traj.qdd
    last = float(t[-1])
    if t[0] != 0.0 or not abs(last - expected) <= dt:
        raise ProtocolError(f"{name} lasts {last:.3f} s, the request {expected:.3f} s")
    # at[0] is the last sample (its pose is the end of a Cartesian motion), at[1] the first;
    # the interior samples (2 … m−3) follow the ends, then each one's stencil i−1 … i+2
    if m > 4:       # a sample drawn twice is harmless: it is compared twice
        inner = np.asarray(rng.integers(2, m - 2, size=samples), dtype=np.intp)
        k = inner.size
        at = np.concatenate(((m - 1, 0, m - 2), inner,
                             np.add.outer(inner, (-1, 0, 1, 2)).ravel()))
        j = 3 + k                                   # at[:j] the samples, at[j:] stencils
    else:           # no interior sample has a stencil
        at = np.unique(np.array([0, m - 2, m - 1] if m > 2 else [0, m - 1],
                                dtype=np.intp))[::-1]
        k, j = 0, at.size
    x = np.empty((3, at.size, n))                   # q, qd, qdd at every index of at
    np.take(q, at, axis=0, out=x[0])
    np.take(qd, at, axis=0, out=x[1])
    np.take(qdd, at, axis=0, out=x[2])
    ends = np.abs(x[0, :2] - np.asarray(points)[[-1, 0]]).max(axis=1)
    if ends[1] > _END_TOL:
        raise ProtocolError(f"{name} does not start at the requested start")
    if isinstance(request, JointRequest) and ends[0] > _END_TOL:
        raise ProtocolError(f"{name} does not end at the requested point")
    ta = t[at]
    if np.abs(ta[1:j] - at[1:j] * dt).max() > 1e-9 * max(1.0, m * dt):   # all but m − 1
        raise ProtocolError(f"{name} is not sampled every {dt:g} s from 0")
    sample = at[:j]
    tau = np.asarray(robot.rne(x[0, :j], x[1, :j], x[2, :j], armature=True,
                               friction=True)).reshape(j, n)
    tol = 1e-6 * max([1.0] + [float(v) for v in np.ravel(robot.tau_max) if math.isfinite(v)])
    if np.abs(tau - traj.tau[sample]).max() > tol:
        raise ProtocolError(f"{name}'s torques are not those of its motion")
    T = np.asarray(robot.fkine(x[0, :j])).reshape(j, 4, 4)
    if np.abs(T - traj.T[sample]).max() > _POSE_TOL:
        raise ProtocolError(f"{name}'s tool poses are not those of its joint angles")
    if not isinstance(request, JointRequest):
        miss = float(np.linalg.norm(T[0, :3, 3] - request.poses[-1][:3, 3]))
        if miss > max(10.0 * request.tol, 1e-4):
            raise ProtocolError(f"{name} ends {miss * 1000:.3f} mm from the requested end")
    if not k:
        return
    # an acceleration is compared only where the blends span several samples: a blend of
    # 2·tacc < 8·dt turns the acceleration on and off between two samples, where no
    # difference quotient of the speed can bound it (docs/control.md)
    blends = getattr(request, "blends", None)
    both = min(request.tacc, np.inf if blends is None else float(np.min(blends))) >= 4.0 * dt
    ts = ta[j:].reshape(k, 4)
    h = ts[:, 1:] - ts[:, :-1]                                      # (k, 3)
    h0, h1 = h[:, 0:1], h[:, 1:2]
    c3 = 1.0 / (ts[:, 3:] - ts[:, :1])                              # 1/(3·h3), (k, 1)
    r = 2 if both else 1
    xs = x[:r, j:].reshape(r, k, 4, n)              # q (and qd) at i−1 … i+2
    dx = x[1:r + 1, 3:j]                            # qd (and qdd) at i, (r, k, n)
    lim = (np.array([[[np.max(robot.qd_max)]], [[np.max(robot.qdd_max)]]]) if both
           else np.max(robot.qd_max))
    d = xs[:, :, 1:] - xs[:, :, :-1]                                # (r, k, 3, n)
    back = d[:, :, 0] / h0
    fwd = d[:, :, 1] / h1
    # a rate may leave [min, max] of the two quotients where it peaks, by up to
    # h²/6·|x⁽³⁾| with x⁽³⁾ the third derivative of x, taken from the third difference of
    # x alone (so a changed dx cannot widen its own tolerance); twice that is allowed:
    # h3²/3·|Δ³x|/h3³ = |Δ³x|/(3·h3). dx lies in [lo − slack, hi + slack] with
    # slack = (hi − lo) + that + 1e-3·lim ⇔ |dx − (lo + hi)/2| ≤ (hi − lo)/2 + slack
    third = np.abs(d[:, :, 2] - 2.0 * d[:, :, 1] + d[:, :, 0]) * c3
    bound = 1.5 * np.abs(fwd - back) + third + 1e-3 * lim
    bad = (np.abs(dx - 0.5 * (back + fwd)) > bound).any(axis=(1, 2))
    if bad.any():
        what = "speeds" if bad[0] else "accelerations"
        raise ProtocolError(f"{name}'s joint {what} are not the rates of its motion")


__all__ = ["Precompute", "Answer", "parse_address", "trapezoid_path", "validate_request",
           "cartesian_trapezoid", "verify_sampled", "VERIFY_SAMPLES", "SystemSamples",
           "max_motion_time", "max_wait_time", "link_max_samples", "LINK_REPLY_BYTES",
           "MAX_MOTION_SAMPLES", "MAX_MOTION_S",
           "MAX_WAIT_S", "MAX_WAIT_SAMPLES", "CartesianRequest",
           "CircularRequest", "JointRequest"]
