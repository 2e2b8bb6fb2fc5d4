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
from robolang.motion.check import _violations as violations
from robolang.motion.check import default_singular_margin
from robolang.motion.paul import joint_via
from robolang.motion.trajectory import (MAX_SAMPLES, Trajectory, check_sample_count,
                                        sample_count, with_dynamics)

__all__ = ["JointRequest", "CartesianRequest", "CircularRequest", "compute",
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
    try:
        v = float(x)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be a number") from exc
    if not math.isfinite(v) or (positive and v <= 0):
        raise InputError(f"{name} must be finite and positive, got {v}")
    return v


@dataclass(frozen=True, eq=False)
class JointRequest:
    """A joint-space via motion: ``points (k+1, n)`` (start first), ``times (k,)``."""

    points: np.ndarray
    times: np.ndarray
    tacc: float = 0.2
    dt: float = 0.001

    def __post_init__(self):
        t = _array(self.times, "times", (None,))
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "points", _array(self.points, "points", (t.size + 1, None)))
        _common(self)


@dataclass(frozen=True, eq=False)
class CartesianRequest:
    """A Cartesian via motion: ``poses (k+1, 4, 4)`` (start first), ``times (k,)``,
    start joints ``q0 (n,)``; ``ik_step`` 0 means IK at every sample."""

    poses: np.ndarray
    times: np.ndarray
    q0: np.ndarray
    tacc: float = 0.2
    dt: float = 0.001
    tol: float = 1e-4
    ik_step: float = 0.0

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
        return joint_via(req.points, req.times, tacc=req.tacc, dt=req.dt)
    # an IK step longer than the motion solves the two ends only, exactly as the motion's
    # length does (and keeps ik_step / dt finite)
    step = min(req.ik_step, request_duration(req)) or None
    if isinstance(req, CartesianRequest):
        return cartesian_via(robot, req.poses, req.times, q0=req.q0, tacc=req.tacc,
                             dt=req.dt, tol=req.tol, ik_step=step)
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


def _passes(robot, req, max_samples):
    """True when the request has no velocity, acceleration or torque violation.

    Raises
    ------
    InputError
        When the slowed request would plan more than ``max_samples`` samples.
    """
    _check_size(req, max_samples)
    try:
        traj = with_dynamics(robot, _plan(robot, req))
    except MotionRefused as exc:          # e.g. tacc or reach: not a timing question
        return exc.kind not in ("velocity", "acceleration", "torque")
    found = violations(robot, traj, None)
    return not any(v[2] in ("velocity", "acceleration", "torque") for v in found)


def _segment_min_time(robot, req, exc, max_samples):
    """Shortest time of one segment that passes the dynamic limits, the others unchanged.

    Candidates: the segment holding the violation and, when it lies within tacc of a via
    point, the segment on the other side. For each: grow the segment time from the
    whole-motion estimate (at most 16×, and never beyond ``max_samples`` samples) until
    the motion passes, then bisect to 1 ms. Returns ``(segment index, time)`` with the
    smaller increase, or ``(index, None)``.
    """
    times = _times(req)
    cum = np.cumsum(times)
    seg = int(np.clip(np.searchsorted(cum, exc.time, side="left"), 0, times.size - 1))
    cands = [seg]
    if seg > 0 and exc.time - cum[seg - 1] <= req.tacc:
        cands.append(seg - 1)
    if seg < times.size - 1 and cum[seg] - exc.time <= req.tacc:
        cands.append(seg + 1)
    factor = exc.min_time / times.sum() if exc.min_time else 2.0
    best = (seg, None)
    for i in cands:
        found = _search_segment(robot, req, times, i, factor, max_samples)
        if found is not None and (best[1] is None or found - times[i] < best[1] - times[best[0]]):
            best = (i, found)
    return best


def _search_segment(robot, req, times, i, factor, max_samples):
    base = times[i]

    def ok(x):
        tt = times.copy()
        tt[i] = x
        return _passes(robot, _with_times(req, tt), max_samples)

    hi = base * max(factor, 1.0 + 1e-3)
    try:
        while not ok(hi):
            hi *= 2.0
            if hi > 16.0 * base * max(factor, 1.0):
                return None
    except InputError:          # slower than the sample limit allows
        return None
    lo = base
    while hi - lo > 1e-3:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if ok(mid) else (mid, hi)
    return math.ceil(hi * 1000.0 - 1e-6) / 1000.0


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
    traj = with_dynamics(robot, _plan(robot, request), poses=poses)
    if not check:
        return traj
    try:
        check_traj(robot, traj, singular_margin=_margin(robot, request))
    except MotionRefused as exc:
        if exc.kind not in ("velocity", "acceleration", "torque") or exc.min_time is None:
            raise
        seg, best = _segment_min_time(robot, request, exc, limit)
        msg = exc.message.split("; the shortest time")[0]
        if best is None:
            msg += (f"; slowing segment {seg + 1} alone does not pass (up to 16x, within "
                    f"{limit:,} samples)")
        else:
            msg += (f"; the shortest time of segment {seg + 1} that passes is "
                    f"{best:.3f} s (now {_times(request)[seg]:.3f} s)")
        raise MotionRefused(msg, kind=exc.kind, time=exc.time, joint=exc.joint,
                            value=exc.value, limit=exc.limit, min_time=best) from None
    return traj
