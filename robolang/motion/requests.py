"""Motion requests and ``compute``: plan, add dynamics, check.

A request plus the robot's description is everything that determines a trajectory; the
compute server and the precompute cache both work on requests. :func:`request_to_arrays`
is their canonical wire/cache form: a kind, float parameters and float64 C-contiguous
arrays, both dicts in sorted key order.
"""

from __future__ import annotations

import math
from dataclasses import MISSING, dataclass, fields, replace

import numpy as np

from robolang.errors import InputError, MotionRefused
from robolang.motion.cartesian import cartesian_via, circular
from robolang.motion.check import check as check_traj
from robolang.motion.check import default_singular_margin
from robolang.motion.paul import joint_via
from robolang.motion.shortest import kinematic_violation, shortest_time
from robolang.motion.trajectory import (MAX_SAMPLES, Trajectory, check_sample_count,
                                        sample_count, with_dynamics)

__all__ = ["JointRequest", "CartesianRequest", "CircularRequest", "compute", "check_request",
           "kinematic_refusal",
           "request_to_arrays", "request_from_arrays", "request_duration", "request_samples",
           "MAX_SAMPLES", "MIN_DT", "MAX_DT"]

#: Smallest sample period a request may ask for, s (100 kHz).
MIN_DT = 1e-5
#: Largest sample period a request may ask for, s (10 Hz).
MAX_DT = 0.1


def _array(x, name, shape):
    """float64, C-contiguous, read-only copy of ``x`` with ``shape`` (None = any length)."""
    try:
        a = np.array(x, dtype=np.float64, order="C")
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be numeric") from exc
    if a.ndim != len(shape) or any(s is not None and s != d for s, d in zip(shape, a.shape)):
        want = "(" + ", ".join("k" if s is None else str(s) for s in shape) + ")"
        raise InputError(f"{name} must have shape {want}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{name} contains NaN or infinite values")
    a.setflags(write=False)
    return a


def _float(x, name, *, positive=True):
    if isinstance(x, (bool, np.bool_)):     # JSON true is not the number 1
        raise InputError(f"{name} must be a number, got {x!r}")
    try:
        v = float(x)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be a number") from exc
    if not math.isfinite(v) or (positive and v <= 0):
        raise InputError(f"{name} must be finite and positive, got {v}")
    return v


@dataclass(frozen=True, eq=False)
class JointRequest:
    """A joint-space via motion: ``points (k+1, n)`` (start first), ``times (k,)``;
    ``blends (k-1,)`` the half-width of the transition at every via (None: tacc)."""

    points: np.ndarray
    times: np.ndarray
    tacc: float = 0.2
    dt: float = 0.001
    blends: np.ndarray | None = None

    def __post_init__(self):
        t = _array(self.times, "times", (None,))
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "points", _array(self.points, "points", (t.size + 1, None)))
        _common(self)


@dataclass(frozen=True, eq=False)
class CartesianRequest:
    """A Cartesian via motion: ``poses (k+1, 4, 4)`` (start first), ``times (k,)``,
    start joints ``q0 (n,)``; ``ik_step`` 0 means IK at every sample; ``blends (k-1,)``
    the half-width of the transition at every via (None: tacc)."""

    poses: np.ndarray
    times: np.ndarray
    q0: np.ndarray
    tacc: float = 0.2
    dt: float = 0.001
    tol: float = 1e-4
    ik_step: float = 0.0
    blends: np.ndarray | None = None

    def __post_init__(self):
        t = _array(self.times, "times", (None,))
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "poses", _array(self.poses, "poses", (t.size + 1, 4, 4)))
        object.__setattr__(self, "q0", _array(self.q0, "q0", (None,)))
        _common(self)


@dataclass(frozen=True, eq=False)
class CircularRequest:
    """A circular arc: ``poses (3, 4, 4)`` = start, via, end; duration ``time``; ``q0 (n,)``."""

    poses: np.ndarray
    time: float
    q0: np.ndarray
    tacc: float = 0.2
    dt: float = 0.001
    tol: float = 1e-4
    ik_step: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "poses", _array(self.poses, "poses", (3, 4, 4)))
        object.__setattr__(self, "q0", _array(self.q0, "q0", (None,)))
        object.__setattr__(self, "time", _float(self.time, "time"))
        _common(self)


def _common(req):
    if hasattr(req, "times") and req.times.size == 0:
        raise InputError("times must hold at least one segment time, got none")
    if getattr(req, "blends", None) is not None:
        # one half-width per via; an empty array (no vias) is the same as None, so that a
        # request has one canonical form (docs/motion.md, "Blends per via")
        b = _array(req.blends, "blends", (req.times.size - 1,))
        if np.any(b <= 0):
            raise InputError(f"blends must be positive, got {b.tolist()}")
        object.__setattr__(req, "blends", b if b.size else None)
    for name in ("tacc", "dt", "tol"):
        if hasattr(req, name):
            object.__setattr__(req, name, _float(getattr(req, name), name))
    if not MIN_DT <= req.dt <= MAX_DT:
        raise InputError(f"dt must be between {MIN_DT:g} s and {MAX_DT:g} s, got {req.dt:g} s")
    if hasattr(req, "ik_step"):
        v = _float(req.ik_step, "ik_step", positive=False)
        if v < 0:
            raise InputError(f"ik_step must be >= 0, got {v}")
        object.__setattr__(req, "ik_step", v)


_KINDS = {"joint": JointRequest, "cartesian": CartesianRequest, "circular": CircularRequest}
_KIND_OF = {cls: kind for kind, cls in _KINDS.items()}


def request_to_arrays(req):
    """Canonical form of a request.

    Returns
    -------
    kind : str
        ``"joint"``, ``"cartesian"`` or ``"circular"``.
    params : dict[str, float]
        Scalar fields, sorted by name.
    arrays : dict[str, np.ndarray]
        Array fields as float64 C-contiguous arrays, sorted by name.
    """
    kind = _KIND_OF.get(type(req))
    if kind is None:
        raise InputError(f"not a motion request: {type(req).__name__}")
    params, arrays = {}, {}
    for f in sorted(fields(req), key=lambda f: f.name):
        v = getattr(req, f.name)
        if v is None:                   # an optional array left out (blends)
            continue
        if isinstance(v, np.ndarray):
            arrays[f.name] = np.ascontiguousarray(v, dtype=np.float64)
        else:
            params[f.name] = float(v)
    return kind, params, arrays


def request_duration(req) -> float:
    """Duration of a request's motion, s: ``Σ times`` (``time`` for a circular motion);
    ``inf`` when the sum overflows."""
    with np.errstate(over="ignore"):
        return float(np.sum(_times(req)))


def request_samples(req) -> float:
    """Samples ``m = floor(Σ times / dt + 1/2) + 1`` of the trajectory a request plans,
    computed from the request alone (nothing is allocated; a float, ``inf`` if absurd)."""
    return sample_count(request_duration(req), req.dt)


def _limit(max_samples) -> int:
    """The sample limit in force: ``max_samples`` (None: MAX_SAMPLES), at most MAX_SAMPLES."""
    if max_samples is None:
        return MAX_SAMPLES
    if isinstance(max_samples, bool) or not isinstance(max_samples, (int, np.integer)) \
            or max_samples < 1:
        raise InputError(f"max_samples must be a positive integer, got {max_samples!r}")
    return min(int(max_samples), MAX_SAMPLES)


def _check_size(req, limit, why=None):
    return check_sample_count(request_duration(req), req.dt, limit, why=why)


def request_from_arrays(kind, params, arrays, *, max_samples=None, why=None):
    """Inverse of :func:`request_to_arrays`; validates kind, names, shapes and values.

    Parameters
    ----------
    kind : str
    params : dict[str, float]
    arrays : dict[str, np.ndarray]
    max_samples : int, optional
        Largest trajectory (samples, see :func:`request_samples`) the request may plan;
        :data:`MAX_SAMPLES` by default (and at most).
    why : str, optional
        Where ``max_samples`` comes from, for the message (e.g. a server's reply limit).

    Raises
    ------
    InputError
        Unknown kind, missing or unknown fields, wrong shapes, non-finite values, dt outside
        ``[MIN_DT, MAX_DT]``, more samples than ``max_samples``.
    """
    cls = _KINDS.get(kind) if isinstance(kind, str) else None
    if cls is None:
        raise InputError(f"unknown request kind {kind!r}; expected one of {sorted(_KINDS)}")
    if not isinstance(params, dict) or not isinstance(arrays, dict):
        raise InputError("params and arrays must be dicts")
    names = {f.name for f in fields(cls)}
    given = set(params) | set(arrays)
    if set(params) & set(arrays):
        raise InputError(f"fields given twice: {sorted(set(params) & set(arrays))}")
    unknown = given - names
    if unknown:
        raise InputError(f"unknown fields for a {kind} request: {sorted(unknown)}")
    required = {f.name for f in fields(cls) if f.default is MISSING}
    missing = required - given
    if missing:
        raise InputError(f"missing fields for a {kind} request: {sorted(missing)}")
    for name, v in arrays.items():
        if not isinstance(v, np.ndarray):
            raise InputError(f"array field {name} must be a numpy array")
    req = cls(**params, **arrays)
    _check_size(req, _limit(max_samples), why)
    return req


def _plan(robot, req) -> Trajectory:
    if isinstance(req, JointRequest):
        if req.points.shape[1] != robot.n:
            raise InputError(f"points have {req.points.shape[1]} joints, the robot {robot.n}")
        return joint_via(req.points, req.times, tacc=req.tacc, dt=req.dt, blends=req.blends)
    # an IK step longer than the motion solves the two ends only, exactly as the motion's
    # length does (and keeps ik_step / dt finite)
    step = min(req.ik_step, request_duration(req)) or None
    if isinstance(req, CartesianRequest):
        return cartesian_via(robot, req.poses, req.times, q0=req.q0, tacc=req.tacc,
                             dt=req.dt, tol=req.tol, ik_step=step, blends=req.blends)
    if isinstance(req, CircularRequest):
        return circular(robot, req.poses[0], req.poses[1], req.poses[2], req.time,
                        q0=req.q0, tacc=req.tacc, dt=req.dt, tol=req.tol, ik_step=step)
    raise InputError(f"not a motion request: {type(req).__name__}")


def _margin(robot, req):
    return None if isinstance(req, JointRequest) else default_singular_margin(robot)


def _times(req):
    return np.array([req.time]) if isinstance(req, CircularRequest) else np.array(req.times)


def _with_times(req, times):
    if isinstance(req, CircularRequest):
        return replace(req, time=float(times[0]))
    return replace(req, times=times)


def _refusal(robot, request, *, kind, time, joint, value, limit, text, segment,
             max_samples):
    """A timing refusal (``kind`` tacc, velocity, acceleration or torque) whose message ends
    with the shortest time of the offending segment that passes every check
    (:func:`robolang.motion.shortest.shortest_time`), or why there is none."""
    times = _times(request)
    name = robot.names[joint] if isinstance(joint, (int, np.integer)) else joint
    if segment is None and kind == "tacc":      # tacc itself too short: no time helps
        return MotionRefused(text, kind=kind, time=time, joint=name, value=value,
                             limit=limit, min_time=None)
    cands = (segment,) if isinstance(segment, (int, np.integer)) or segment is None \
        else tuple(segment)
    found, why = [], None
    for cand in cands:          # the candidate needing the smaller increase wins
        try:
            new, (seg,) = shortest_time(robot, request, cand, max_samples=max_samples)
        except MotionRefused as exc:
            why = why or exc.message
        else:
            found.append((float(new[seg]) - times[seg], seg, float(new[seg])))
    if not found:
        best = None
        text += f"; {why}"
    else:
        _, seg, best = min(found)
        text += (f"; the shortest time of segment {seg + 1} that passes is {best:.3f} s "
                 f"(now {_seconds(times[seg])} s)")
    return MotionRefused(text, kind=kind, time=time, joint=name, value=value, limit=limit,
                         min_time=best)


def _seconds(x: float) -> str:
    """A time for a message: 3 decimals, more significant digits below 10 ms."""
    return f"{x:.3f}" if x >= 0.01 else f"{x:.3g}"


def kinematic_refusal(robot, request, *, max_samples=None):
    """The sampling-independent refusal of a request, or None.

    :func:`robolang.motion.shortest.kinematic_violation` (timing rules; for a joint motion
    the closed-form speed and acceleration peaks), as a :class:`MotionRefused` naming the
    shortest passing time of the offending segment.
    """
    v = kinematic_violation(robot, request)
    if v is None:
        return None
    if v["kind"] == "tacc":
        text = v["message"]
    else:
        from robolang.motion.check import _message
        text = _message(robot, v["time"], v["kind"], v["joint"], v["value"], v["limit"],
                        None, closed_form=True)
    segment = v["segment"]
    if "corner" in v:           # a blend: slowing either of its two lines may help
        segment = tuple(i for i in (v["corner"] - 1, v["corner"])
                        if 0 <= i < _times(request).size)
    return _refusal(robot, request, kind=v["kind"], time=v["time"], joint=v["joint"],
                    value=v["value"], limit=v["limit"], text=text, segment=segment,
                    max_samples=max_samples)


def check_request(robot, request, traj, *, max_samples=None, kinematic=True) -> None:
    """Refuse a request's trajectory that the robot cannot follow.

    First what holds whatever the sampling (:func:`kinematic_refusal`), then
    :func:`robolang.motion.check` on the samples (Cartesian motions with the robot's
    default singularity margins). A refusal for speed, acceleration, torque or timing
    names the shortest time of the offending segment that passes every check.

    ``kinematic=False`` skips the first part (the caller has just run it).

    Raises
    ------
    MotionRefused
    """
    exc = kinematic_refusal(robot, request, max_samples=max_samples) if kinematic else None
    if exc is not None:
        raise exc
    try:
        check_traj(robot, traj, singular_margin=_margin(robot, request))
    except MotionRefused as exc:
        if exc.kind not in ("velocity", "acceleration", "torque") or exc.min_time is None:
            raise
        text = exc.message.split("; the shortest time")[0]
        raise _refusal(robot, request, kind=exc.kind, time=exc.time, joint=exc.joint,
                       value=exc.value, limit=exc.limit, text=text,
                       segment=_segments_at(request, exc.time),
                       max_samples=max_samples) from None


def _segments_at(request, t) -> tuple:
    """The segment holding time t and, within its blend of a via, the one on the other
    side."""
    times = _times(request)
    cum = np.cumsum(times)
    seg = int(np.clip(np.searchsorted(cum, t, side="left"), 0, cum.size - 1))
    out = [seg]
    b = getattr(request, "blends", None)
    half = (lambda via: request.tacc) if b is None else (lambda via: float(b[via]))
    if seg > 0 and t - cum[seg - 1] <= half(seg - 1):
        out.append(seg - 1)
    if seg < times.size - 1 and cum[seg] - t <= half(seg):
        out.append(seg + 1)
    return tuple(out)


def compute(robot, request, *, check=True, max_samples=None, poses=True) -> Trajectory:
    """Plan a request, add torques and tool poses, and check it.

    Before anything is allocated the request's sample count
    ``m = floor(Σ times / dt + 1/2) + 1`` is compared with ``max_samples``.

    Parameters
    ----------
    robot : robolang.robot.Robot
    request : JointRequest | CartesianRequest | CircularRequest
    check : bool
        Run :func:`robolang.motion.check` (Cartesian motions with the robot's default
        singularity margins).
    max_samples : int, optional
        Largest trajectory to plan, in samples (:data:`MAX_SAMPLES` = 2,000,000 by default,
        and at most); the search for the shortest passing time stays within it too.
    poses : bool
        Fill in the tool poses ``T`` (the compute server does not: docs/protocol.md §4).

    Returns
    -------
    Trajectory
        With ``tau`` and ``T``.

    Raises
    ------
    MotionRefused
        The first violation; for a motion that is merely too fast ``min_time`` is the
        shortest time of the offending segment that passes (found by re-planning).
    InputError
        A malformed request, or one of more than ``max_samples`` samples (the message
        says the count, the limit and what to change).
    """
    if not isinstance(request, (JointRequest, CartesianRequest, CircularRequest)):
        raise InputError(f"not a motion request: {type(request).__name__}")
    limit = _limit(max_samples)
    _check_size(request, limit)
    n = request.points.shape[1] if isinstance(request, JointRequest) else request.q0.size
    if n != robot.n:
        what = "points have" if isinstance(request, JointRequest) else "q0 has"
        raise InputError(f"{what} {n} joints, the robot {robot.n}")
    if check:
        exc = kinematic_refusal(robot, request, max_samples=limit)
        if exc is not None:
            raise exc
    traj = with_dynamics(robot, _plan(robot, request), poses=poses)
    if check:
        check_request(robot, request, traj, max_samples=limit, kinematic=False)
    return traj
