"""Collision-free joint paths with OMPL's RRT-Connect, and a timed trajectory along them.

:func:`plan` searches the robot's limit coordinates (the box of ``qlim``) with
OMPL's RRT-Connect and simplifies the path with OMPL's path simplifier; a state
is valid when the robot keeps the clearance plus a *planning pad* from every
obstacle and does not touch itself, and the straight segments are checked at OMPL's
states for a resolution at which the pad covers the travel between two checked states, with
a broad phase that leaves coal only the pairs it cannot bound away (docs/scene.md). OMPL's random generator is seeded, so the same problem and seed
give the same path. :func:`timed_path` turns the waypoints into a trajectory
with Paul's joint vias (robolang.motion.joint_via) or time-optimally with toppra,
and checks it again against the scene (exactly,
:func:`~robolang.scene.check.first_collision`) and the robot's limits
(robolang.motion.check).
"""

from __future__ import annotations

import collections
import functools
import math
import time as _time
from dataclasses import dataclass

import numpy as np

from ..errors import InputError, MotionRefused
from .check import first_collision
from .collision import World, robot_collision_model
from .model import Scene

__all__ = ["Plan", "PlanRefused", "plan", "plan_motion", "timed_path", "ompl_available",
           "toppra_available", "PAD", "PLAN_SCALE", "NO_PLANNER"]

#: Extra distance (m) planned states keep from obstacles beyond the clearance, so that the
#: straight segments between OMPL's checked states keep the clearance itself.
PAD = 0.01

#: The vias' segment-time factor on the speed limits at SPEED 100 (docs/scene.md).
PLAN_SCALE = 1.25

#: Why :func:`plan` cannot plan without the ``scene`` extra (docs/scene.md).
NO_PLANNER = "OMPL is not installed (pip install 'robolang[scene]')"


def ompl_available() -> bool:
    """Whether OMPL's Python bindings (the ``ompl`` package, extra ``scene``) import."""
    try:
        import ompl.base  # noqa: F401
        import ompl.geometric  # noqa: F401
    except ImportError:
        return False
    return True


class PlanRefused(MotionRefused):
    """No collision-free path: ``reason`` is ``'start'`` or ``'goal'`` (in collision,
    ``collision`` the :class:`~robolang.scene.check.Collision`), ``'budget'`` (no path
    within the planning budget), ``'position'`` (outside the joint limits),
    ``'unavailable'`` (OMPL, or toppra for :func:`timed_path`, is not installed) or
    ``'toppra'`` (toppra found no timing). ``kind`` is the refusal's
    :class:`~robolang.errors.RefusalKind`: ``collision`` for an end in collision,
    ``position`` outside the limits, ``no_planner`` when a planner is not installed,
    else ``planning``."""

    #: The reasons a refusal may carry (on the compute-server link too).
    REASONS = ("start", "goal", "position", "budget", "unavailable", "toppra")
    _KINDS = {"start": "collision", "goal": "collision", "position": "position",
              "unavailable": "no_planner"}

    def __init__(self, message, *, kind, collision=None, time=None):
        super().__init__(message, kind=self._KINDS.get(kind, "planning"), time=time)
        self.reason = kind
        self.collision = collision


@dataclass(frozen=True, eq=False)
class Plan:
    """A collision-free joint path.

    Attributes
    ----------
    waypoints : ndarray, shape (k, n)
        Joint vectors from the start to the goal (DH joint coordinates); the straight
        joint-space segments between them keep the clearance.
    length : float
        Length of the path in the limit coordinates (rad / m, Euclidean).
    planning_time : float
        Wall time (s) of :func:`plan`: the checks of both ends, the search and the
        simplification (and building the World when none was given).
    seed : int
    """

    waypoints: np.ndarray
    length: float
    planning_time: float
    seed: int


def _limit_map(robot):
    """Affine map ``c = L q + c0`` of :meth:`Robot.limit_coords` and its inverse."""
    n = robot.n
    c0 = np.asarray(robot.limit_coords(np.zeros((1, n))), dtype=float)[0]
    L = (np.asarray(robot.limit_coords(np.eye(n)), dtype=float) - c0).T
    probe = np.random.default_rng(0).normal(size=(4, n))
    if not np.allclose(robot.limit_coords(probe), probe @ L.T + c0, atol=1e-9):
        raise InputError(f"{getattr(robot, 'name', 'robot')}: its limit coordinates are not "
                         f"an affine map of the joint angles; the planner needs one")
    return L, c0, np.linalg.inv(L)


def _world(robot, scene, clearance, world):
    if world is not None:
        return world
    scene = scene if clearance is None else scene.with_clearance(clearance)
    return World(robot_collision_model(robot), scene)


def _endpoint(world, robot, q, which):
    q = np.asarray(q, dtype=float).reshape(-1)
    if q.shape != (robot.n,) or not np.all(np.isfinite(q)):
        raise InputError(f"the {which} must be {robot.n} finite joint values, got {q!r}")
    c = robot.limit_coords(q[None])[0]
    lo, hi = robot.qlim
    bad = np.flatnonzero((c < lo - 1e-9) | (c > hi + 1e-9))
    if bad.size:
        j = int(bad[0])
        sigma = getattr(robot, "sigma", np.zeros(robot.n, dtype=int))

        def fmt(x):
            return f"{x * 1000:.1f} mm" if sigma[j] else f"{math.degrees(x):.2f}°"

        raise PlanRefused(f"{which} outside the joint limits: {robot.names[j]} is "
                          f"{fmt(c[j])}, limits {fmt(lo[j])} … {fmt(hi[j])}", kind="position")
    hit = first_collision(world, q[None], 1.0)
    if hit is not None:
        raise PlanRefused(f"{which} in collision: {hit.message(with_time=False)}", kind=which,
                          collision=hit)
    return q, c


@functools.lru_cache(maxsize=512)
def _bisection_order(nd: int) -> np.ndarray:
    """``j = 1 … nd − 1`` in the order OMPL's discrete motion validator checks them
    (the middle first, then the middles of the halves, breadth first), shape (nd − 1,)."""
    order, queue = [], collections.deque([(1, nd - 1)] if nd >= 2 else [])
    while queue:
        lo, hi = queue.popleft()
        mid = (lo + hi) // 2
        order.append(mid)
        if lo < mid:
            queue.append((lo, mid - 1))
        if hi > mid:
            queue.append((mid + 1, hi))
    out = np.array(order, dtype=float)
    out.setflags(write=False)          # cached: shared by every call
    return out


def _segment_validator(ob, si, space, world, M, m0, n):
    """OMPL's discrete motion validator with the segment's states checked as one batch.

    The same states as ``ompl::base::DiscreteMotionValidator`` (the end, then the
    interpolations ``s1 + (s2 − s1)·j/nd`` for ``j = 1 … nd − 1`` in its bisection order,
    ``nd`` the space's valid segment count) and the same verdict — all of them valid — so
    the same plans; :meth:`World.segment_in_collision` checks them (the limit coordinates
    map affinely to the model's configuration, ``M c + m0``, so a segment stays straight).

    Parameters
    ----------
    ob : module
        ``ompl.base``.
    si, space
        The problem's space information and state space (n dimensions).
    world : World
        The padded world the states must be free in.
    M : ndarray, shape (nq, n)
    m0 : ndarray, shape (nq,)
        Model configuration ``M c + m0`` of limit coordinates ``c``.
    n : int

    Returns
    -------
    ompl.base.MotionValidator
    """

    class SegmentValidator(ob.MotionValidator):
        def checkMotion(self, s1, s2, *last):
            if last:
                raise NotImplementedError("the planners used check motions without a "
                                          "last valid state")
            a = M @ [s1[i] for i in range(n)] + m0
            b = M @ [s2[i] for i in range(n)] + m0
            nd = space.validSegmentCount(s1, s2)
            t = np.concatenate([[1.0], _bisection_order(nd) / float(nd)])
            return world.segment_in_collision(a, b, t) < 0

    return SegmentValidator(si)


def plan(robot, scene: Scene, q_start, q_goal, *, seed: int = 0, budget_s: float = 1.0,
         clearance: float | None = None, world: World | None = None, pad: float = PAD,
         simplification: str = "shortcut") -> Plan:
    """A collision-free joint path from ``q_start`` to ``q_goal`` (OMPL RRT-Connect).

    Parameters
    ----------
    robot : robolang.robot.Robot
    scene : Scene
    q_start, q_goal : array_like, shape (n,)
        DH joint coordinates (rad / m).
    seed : int
        Seed of OMPL's random generator: the same problem and seed give the same path.
    budget_s : float
        Wall time (s) the search may take; the simplification runs to its end after it.
    clearance : float, optional
        Distance (m) to keep from obstacles (default: the scene's).
    world : World, optional
        A prepared robot-in-scene (saves building it; ``scene`` and ``clearance`` are then
        not used).
    pad : float
        Extra distance (m) planned states keep from obstacles (see module docstring).
    simplification : {"shortcut", "max", "reduce"}
        OMPL's path simplification: ``"shortcut"`` (default) reduces the vertices,
        shortcuts partially and reduces again; ``"max"`` is ``simplifyMax`` (shorter
        paths, three to four times the time); ``"reduce"`` only reduces the vertices.

    Returns
    -------
    Plan

    Raises
    ------
    PlanRefused
        ``kind='start'`` / ``'goal'``: that end is in collision (or within the clearance);
        ``'position'``: outside the joint limits; ``'budget'``: no path found within
        ``budget_s``; ``'unavailable'``: OMPL is not installed.
    InputError
        Bad arguments.
    """
    if not (isinstance(budget_s, (int, float)) and math.isfinite(budget_s) and budget_s > 0):
        raise InputError(f"budget_s must be a positive number of seconds, got {budget_s!r}")
    if not isinstance(seed, (int, np.integer)) or not 0 <= seed < 2 ** 32 - 1:
        # OMPL's RNG seed is a 32-bit unsigned int (docs/scene.md, Planning)
        raise InputError(f"seed must be an integer 0 to {2 ** 32 - 2}, got {seed!r}")
    if not (isinstance(pad, (int, float)) and math.isfinite(pad) and pad > 0):
        raise InputError(f"pad must be a positive distance (m), got {pad!r}")
    if simplification not in ("shortcut", "max", "reduce"):
        raise InputError(f"simplification is 'shortcut', 'max' or 'reduce', got "
                         f"{simplification!r}")
    if not ompl_available():
        raise PlanRefused(NO_PLANNER, kind="unavailable")
    t0 = _time.perf_counter()
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    world = _world(robot, scene, clearance, world)
    qs, cs = _endpoint(world, robot, q_start, "start")
    qg, cg = _endpoint(world, robot, q_goal, "goal")
    L, c0, Linv = _limit_map(robot)
    n = robot.n
    lo, hi = robot.qlim
    # states valid when the robot keeps clearance + pad from obstacles (self: no contact)
    padded = World(world.collision, world.scene.with_clearance(world.clearance + pad),
                   threads=1)

    # limit coordinates straight to the collision model's configuration
    M = world.collision.q_map @ Linv
    m0 = world.collision.q_offset - M @ c0
    index = range(n)

    def valid(state) -> bool:
        return not padded.in_collision_model(M @ [state[i] for i in index] + m0)

    # the pad covers half the travel between checked states: |Δx| ≤ w·|Δq| ≤ ‖w_c‖·|Δc|
    w_c = np.abs(world.collision.q_map @ Linv).T @ world.collision.rate_weight
    step = 2.0 * pad / float(np.linalg.norm(w_c))
    extent = float(np.linalg.norm(hi - lo))

    level = ou.getLogLevel()
    ou.setLogLevel(ou.LogLevel.LOG_NONE)       # OMPL's own progress lines
    try:
        ou.RNG.setSeed(int(seed) + 1)            # OMPL's seed 0 means "from the clock"
        space = ob.RealVectorStateSpace(n)
        bounds = ob.RealVectorBounds(n)
        for j in range(n):
            bounds.setLow(j, float(lo[j]))
            bounds.setHigh(j, float(hi[j]))
        space.setBounds(bounds)
        ss = og.SimpleSetup(space)
        ss.setStateValidityChecker(valid)
        si = ss.getSpaceInformation()
        si.setStateValidityCheckingResolution(min(0.5, step / extent))
        si.setMotionValidator(_segment_validator(ob, si, space, padded, M, m0, n))
        start, goal = space.allocState(), space.allocState()
        for j in range(n):
            start[j] = float(cs[j])
            goal[j] = float(cg[j])
        ss.setStartAndGoalStates(start, goal)
        ss.setPlanner(og.RRTConnect(si))
        status = ss.solve(float(budget_s))
        if not ss.haveExactSolutionPath():
            raise PlanRefused(f"no path within the planning budget of {budget_s:.3g} s "
                              f"(RRT-Connect, seed {seed}; {status.asString()})",
                              kind="budget")
        path = ss.getSolutionPath()
        simplify = ss.getPathSimplifier()
        if simplification == "max":
            simplify.simplifyMax(path)
        elif simplification == "shortcut":
            simplify.reduceVertices(path)
            simplify.partialShortcutPath(path)
            simplify.reduceVertices(path)
        else:
            simplify.reduceVertices(path)
        elapsed = _time.perf_counter() - t0
        C = np.array([[path.getState(i)[j] for j in range(n)]
                      for i in range(path.getStateCount())])
    finally:
        ou.setLogLevel(level)
    C[0], C[-1] = cs, cg
    Q = (C - c0) @ Linv.T
    Q[0], Q[-1] = qs, qg
    length = float(np.sum(np.linalg.norm(np.diff(C, axis=0), axis=1)))
    return Plan(Q, length, elapsed, int(seed))


def plan_motion(robot, world: World, q_start, q_goal, *, t=None, speed: float = 100.0,
                dt: float = 0.001, seed: int = 0, budget_s: float = 1.0):
    """``JPOS … AVOID``: a planned path (:func:`plan`) timed into a checked trajectory.

    The one definition of a planned motion, used by the controller (planning in its own
    process) and by the compute server (planning in a job): the same robot, world, ends and
    seed give the same trajectory on either side (docs/scene.md, *Planning on the compute
    server*).

    Parameters
    ----------
    robot : robolang.robot.Robot
    world : World
        The robot (gripper state included) in the scene.
    q_start, q_goal : array_like, shape (n,)
        DH joint coordinates.
    t : float, optional
        Duration (s). None: the vias' shortest timing scaled by ``100 / speed``; else the
        path is timed to last ``t`` s, and a ``t`` shorter than the shortest timing is
        refused with it as ``min_time``.
    speed : float
        SPEED (1–100, %) for ``t`` None.
    dt : float
        Sample time (s).
    seed, budget_s
        As :func:`plan`.

    Returns
    -------
    (robolang.motion.Trajectory, Plan)
        The trajectory with torques (:func:`timed_path`) and the plan it follows.

    Raises
    ------
    PlanRefused
        Start or goal in collision, no path within the budget, no planner.
    MotionRefused
        ``t`` too short (``kind='velocity'``).
    """
    p = plan(robot, world.scene, q_start, q_goal, seed=seed, budget_s=budget_s, world=world)
    P = p.waypoints
    if t is None:
        return timed_path(robot, world, P, dt=dt, scale=PLAN_SCALE * 100.0 / speed), p
    fast = timed_path(robot, world, P, dt=dt, scale=PLAN_SCALE)
    if fast.duration > t + 1e-9:
        raise MotionRefused(f"the shortest time of the planned path is "
                            f"{fast.duration:.3f} s, more than the {t:g} s given",
                            kind="velocity",
                            min_time=math.ceil(fast.duration * 1000.0) / 1000.0)
    # the factor on the speed-limited times that makes the segments add up to t
    base = float(np.sum(_segment_times(robot, P, PLAN_SCALE)[0]))
    extra = fast.duration - base              # what the blends add to the segments
    lo, hi = PLAN_SCALE, PLAN_SCALE * max(2.0, 2.0 * t / max(fast.duration, 1e-9))
    while float(np.sum(_segment_times(robot, P, hi)[0])) + extra < t:
        hi *= 2.0
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if float(np.sum(_segment_times(robot, P, mid)[0])) + extra <= t:
            lo = mid
        else:
            hi = mid
    traj = timed_path(robot, world, P, dt=dt, scale=lo)
    if traj.duration > t + 1e-6:
        raise MotionRefused(f"the planned path cannot be timed to {t:g} s (it needs "
                            f"{traj.duration:.3f} s with its stops)", kind="velocity",
                            min_time=math.ceil(traj.duration * 1000.0) / 1000.0)
    return traj, p


def _segment_times(robot, waypoints, scale, *, stops=False):
    """Segment times (s) and the blend half-width tacc (s) for speed and acceleration.

    The straight part of segment i lasts ``scale ×`` the slowest joint's travel over its
    speed limit; each segment is long enough for Paul's timing rule (docs/motion.md:
    ``2·tacc`` in the middle, ``3·tacc`` first and last, ``4·tacc`` alone — every segment
    alone when the motion ``stops`` at each waypoint).
    """
    dc = np.abs(np.diff(robot.limit_coords(waypoints), axis=0))          # (k-1, n)
    qd, qdd = robot.qd_max, robot.qdd_max
    tacc = 1.5 * float(np.max(qd / qdd))
    k = dc.shape[0]
    need = np.full(k, 4.0 if stops else 2.0)
    if not stops:
        need[0] += 1.0
        need[-1] += 1.0
    times = np.maximum(np.max(dc / qd, axis=1) * scale + 2.0 * tacc, need * tacc)
    return times, tacc


def toppra_available() -> bool:
    """Whether toppra (extra ``scene``) imports."""
    try:
        import toppra  # noqa: F401
    except ImportError:
        return False
    return True


def timed_path(robot, world: World, waypoints, *, method: str = "vias", dt: float = 0.001,
               scale: float = 1.25, attempts: int = 4):
    """A trajectory through the waypoints of a :class:`Plan`, checked again.

    ``method="vias"``: Paul's joint vias (``robolang.motion.joint_via``) through all the
    waypoints, with segment times from the speed limits (times ``scale``) and blends long
    enough for the acceleration limits. The blends cut the corners, so the trajectory is
    checked again against the scene; if it collides, the motion stops at every waypoint
    instead (straight segments, as planned).

    ``method="toppra"``: a cubic spline through the waypoints in the limit coordinates,
    timed by toppra (time-optimal under the speed, acceleration and — rigid body and
    armature, without friction — torque limits, each at 99 % of the limit); if the spline
    leaves the planned segments into a collision, the vias method is used instead.

    Either is then given its torques (``with_dynamics``) and checked against the robot's
    limits (``robolang.motion.check``); on a violation it is slowed down (vias: segment
    times × 1.5; toppra: limits × 0.85) and tried again.

    Parameters
    ----------
    robot : robolang.robot.Robot
    world : World
    waypoints : array_like, shape (k, n)
    method : {"vias", "toppra"}
    dt : float
        Sample time (s).
    scale : float
        Factor (≥ 1) on the speed-limited segment times (vias).
    attempts : int
        Slow-downs tried on a limit violation.

    Returns
    -------
    robolang.motion.Trajectory
        With torques and tool poses (``with_dynamics``).

    Raises
    ------
    robolang.scene.check.CollisionRefused
        Even the stop-at-every-waypoint motion collides (the waypoints were not planned
        in this world).
    MotionRefused
        The robot's limits are still violated after ``attempts`` slow-downs
        (``kind='unavailable'`` for toppra when it is not installed).
    """
    from ..motion import check, with_dynamics

    P = np.asarray(waypoints, dtype=float)
    if P.ndim != 2 or P.shape[0] < 2 or P.shape[1] != robot.n:
        raise InputError(f"waypoints must have shape (k ≥ 2, {robot.n}), got {P.shape}")
    if method not in ("vias", "toppra"):
        raise InputError(f"method is 'vias' or 'toppra', got {method!r}")
    if method == "toppra" and not toppra_available():
        raise PlanRefused("no time-optimal parameterisation: toppra is not installed "
                          "(pip install 'robolang[scene]')", kind="unavailable")
    last = None
    for attempt in range(attempts + 1):
        traj = None
        if method == "toppra":
            traj = _toppra(robot, P, 0.99 * 0.85 ** attempt, dt)
            if first_collision(world, traj.q, t=traj.t) is not None:
                method, traj = "vias", None
        if traj is None:
            traj = _vias(robot, world, P, scale * 1.5 ** attempt, dt)
        traj = with_dynamics(robot, traj)
        try:
            check(robot, traj)
            return traj
        except MotionRefused as exc:
            last = exc
    raise last


def _vias(robot, world, P, scale, dt):
    """Paul's vias through ``P``, or a stop at every waypoint when the blends collide."""
    from ..motion import joint_via
    from .check import CollisionRefused

    times, tacc = _segment_times(robot, P, scale)
    traj = joint_via(P, times, tacc=tacc, dt=dt)
    if first_collision(world, traj.q, t=traj.t) is None:
        return traj
    times, tacc = _segment_times(robot, P, scale, stops=True)
    traj = _concatenate([joint_via(P[i:i + 2], times[i:i + 1], tacc=tacc, dt=dt)
                         for i in range(len(P) - 1)])
    hit = first_collision(world, traj.q, t=traj.t)
    if hit is not None:
        raise CollisionRefused(hit)
    return traj


def _toppra(robot, P, factor, dt):
    """toppra's time-optimal timing of a cubic spline through ``P`` in limit coordinates."""
    import toppra
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    from ..motion import Trajectory
    from ..motion.trajectory import sample_times

    _, c0, Linv = _limit_map(robot)
    C = robot.limit_coords(P)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(C, axis=0), axis=1))])
    path = toppra.SplineInterpolator(s / s[-1], C)

    def box(x):
        return np.column_stack([-factor * x, factor * x])

    def inv_dyn(c, cd, cdd):          # torques of limit-coordinate states (rad, rad/s, rad/s²)
        single = np.ndim(c) == 1
        q = (np.atleast_2d(c) - c0) @ Linv.T
        tau = robot.rne(q, np.atleast_2d(cd) @ Linv.T, np.atleast_2d(cdd) @ Linv.T,
                        armature=True)
        return tau[0] if single else tau

    limits = [constraint.JointVelocityConstraint(box(robot.qd_max)),
              constraint.JointAccelerationConstraint(box(robot.qdd_max)),
              constraint.JointTorqueConstraint(inv_dyn, box(robot.tau_max), np.zeros(robot.n))]
    timed = algo.TOPPRA(limits, path, parametrizer="ParametrizeConstAccel").compute_trajectory()
    if timed is None:
        raise MotionRefused("toppra found no parameterisation of the path within the "
                            "robot's limits", kind="toppra")
    t = sample_times(float(timed.duration), dt)
    q = (timed(t) - c0) @ Linv.T
    qd, qdd = timed(t, 1) @ Linv.T, timed(t, 2) @ Linv.T
    qd[0] = qd[-1] = qdd[0] = qdd[-1] = 0.0
    return Trajectory(t, q, qd, qdd)


def _concatenate(parts):
    """One trajectory of motions that each start and end at rest, one after the other."""
    from ..motion import Trajectory

    t, q, qd, qdd = [], [], [], []
    offset = 0.0
    for i, p in enumerate(parts):
        sl = slice(0 if i == 0 else 1, None)
        t.append(p.t[sl] + offset)
        q.append(p.q[sl])
        qd.append(p.qd[sl])
        qdd.append(p.qdd[sl])
        offset += float(p.t[-1])
    return Trajectory(np.concatenate(t), np.concatenate(q), np.concatenate(qd),
                      np.concatenate(qdd), None, None)
