"""The controller's own target-side profiles (docs/motion.md, "Fallback profiles") — the fallback when the
compute server is lost.

Both are straight lines in joint space, ``q(t) = q0 + Δ·σ(t)`` with one normalised path
coordinate σ from 0 to 1 shared by all joints, so every joint arrives at the same time.
With ``Δ_j = q1_j − q0_j`` the joint limits become limits on σ:
``σ̇_max = min_j qd_max_j/|Δ_j|``, ``σ̈_max = min_j qdd_max_j/|Δ_j|``.
"""

from __future__ import annotations

import math

import numpy as np

from robolang.errors import InputError, MotionRefused
from robolang.motion.trajectory import Trajectory, sample_times

__all__ = ["trapezoid", "rectangular"]


def _vec(x, n, name, positive=False, broadcast=False):
    try:
        a = np.array(x, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be numbers") from exc
    if broadcast and a.size == 1 and n > 1:
        a = np.full(n, a[0])
    if n is not None and a.shape != (n,):
        raise InputError(f"{name} must have {n} values, got {a.size}")
    if np.any(np.isnan(a)) or (not positive and not np.all(np.isfinite(a))):
        raise InputError(f"{name} must be finite")
    if positive and np.any(a <= 0):
        raise InputError(f"{name} must be positive")
    return a


def _setup(q0, q1, dt, time):
    q0 = _vec(q0, None, "q0")
    q1 = _vec(q1, q0.size, "q1")
    dt = float(dt)
    if not np.isfinite(dt) or dt <= 0:
        raise InputError(f"dt must be finite and positive, got {dt}")
    if time is not None and (not np.isfinite(time) or time < 0):
        raise InputError(f"time must be None or a finite time >= 0, got {time}")
    return q0, q1, q1 - q0, dt


def _sigma_limit(delta, lim):
    moving = np.abs(delta) > 1e-12          # below that a joint is taken as not moving
    if not moving.any():
        return math.inf
    return float(np.min(lim[moving] / np.abs(delta[moving])))


def _too_short(kind, time, need):
    if not math.isfinite(need * 1000.0):  # too large for any finite time (e.g. 1e308 degrees)
        return MotionRefused(
            f"the move is too large for the joint {kind} limits at any time",
            kind=kind, time=0.0, joint=None, value=time, limit=None, min_time=None)
    need_up = math.ceil(need * 1000.0 - 1e-6) / 1000.0
    return MotionRefused(
        f"{time:.3f} s is too short for this move within the joint {kind} limits; "
        f"the shortest time that passes is {need_up:.3f} s",
        kind=kind, time=0.0, joint=None, value=time, limit=need, min_time=need_up)


def _build(t, q0, delta, s, sd, sdd):
    return Trajectory(t, q0 + s[:, None] * delta, sd[:, None] * delta, sdd[:, None] * delta)


def trapezoid(q0, q1, *, qd_max, qdd_max, dt=0.001, time=None) -> Trajectory:
    """Synchronised trapezoidal velocity profile with limited acceleration.

    σ accelerates at ``A`` for ``tb``, cruises at ``v = A·tb``, decelerates for ``tb``.
    Fastest (``time=None``): ``tb = V/A``, ``T = 1/V + V/A`` when ``V²/A ≤ 1``, else a
    triangle ``tb = √(1/A)``, ``T = 2·tb``. For a given ``T`` the acceleration stays ``A``
    and ``v = (A·T − √(A²T² − 4A))/2`` (the smaller root of ``v·T − v²/A = 1``).

    Parameters
    ----------
    q0, q1 : (n,) arrays
        Start and target joints.
    qd_max, qdd_max : (n,) arrays (or scalars)
        Joint speed and acceleration limits, positive.
    dt : float
    time : float or None
        Duration; None for the fastest motion within the limits.

    Returns
    -------
    Trajectory
        Ends exactly on ``q1`` at rest; tau and T None.

    Raises
    ------
    MotionRefused
        ``time`` shorter than the fastest motion (``min_time`` says how long it must be).
    """
    q0, q1, delta, dt = _setup(q0, q1, dt, time)
    n = q0.size
    V = _sigma_limit(delta, _vec(qd_max, n, "qd_max", positive=True, broadcast=True))
    A = _sigma_limit(delta, _vec(qdd_max, n, "qdd_max", positive=True, broadcast=True))
    if math.isinf(V):                       # nothing moves
        T = 0.0 if time is None else float(time)
        t = sample_times(T, dt)
        z = np.zeros(t.size)
        traj = _build(t, q0, delta, z, z, z)
        if t.size > 1:
            traj.q[-1] = q1
        return traj
    tri = V * V / A > 1.0
    Tmin = 2.0 * math.sqrt(1.0 / A) if tri else 1.0 / V + V / A
    if time is None:
        T = Tmin
    else:
        T = float(time)
        if T < Tmin * (1.0 - 1e-12):
            raise _too_short("acceleration" if tri else "velocity", T, Tmin)
    disc = max(A * A * T * T - 4.0 * A, 0.0)
    v = min((A * T - math.sqrt(disc)) / 2.0, V)
    tb = v / A
    t = sample_times(T, dt)
    s = np.where(t < tb, 0.5 * A * t * t,
                 np.where(t <= T - tb, v * (t - 0.5 * tb), 1.0 - 0.5 * A * (T - t) ** 2))
    sd = np.where(t < tb, A * t, np.where(t <= T - tb, v, A * (T - t)))
    sdd = np.where(t < tb, A, np.where(t <= T - tb, 0.0, -A))
    s[-1], sd[-1], sdd[-1] = 1.0, 0.0, 0.0
    traj = _build(t, q0, delta, s, sd, sdd)
    traj.q[-1] = q1
    return traj


def rectangular(q0, q1, *, qd_max, dt=0.001, time=None) -> Trajectory:
    """Synchronised rectangular velocity profile (manual jogging; infinite acceleration).

    σ moves at the constant speed ``1/T`` from t = 0; fastest ``T = 1/V``. The velocity
    steps are not representable as samples: ``qd = Δ/T`` on ``[0, T)`` and 0 at ``T``;
    ``qdd`` is 0 everywhere (the impulses at the ends are left out).

    Parameters
    ----------
    q0, q1 : (n,) arrays
    qd_max : (n,) array or scalar
    dt : float
    time : float or None

    Returns
    -------
    Trajectory

    Raises
    ------
    MotionRefused
        ``time`` shorter than ``1/V``.
    """
    q0, q1, delta, dt = _setup(q0, q1, dt, time)
    V = _sigma_limit(delta, _vec(qd_max, q0.size, "qd_max", positive=True, broadcast=True))
    Tmin = 0.0 if math.isinf(V) else 1.0 / V
    if time is None:
        T = Tmin
    else:
        T = float(time)
        if T < Tmin * (1.0 - 1e-12):
            raise _too_short("velocity", T, Tmin)
    t = sample_times(T, dt)
    if T == 0.0:
        z = np.zeros(t.size)
        traj = _build(t, q0, delta, z, z, z)
        if t.size > 1:
            traj.q[-1] = q1
        return traj
    s = t / T
    sd = np.full(t.size, 1.0 / T)
    s[-1], sd[-1] = 1.0, 0.0
    traj = _build(t, q0, delta, s, sd, np.zeros(t.size))
    traj.q[-1] = q1
    return traj
