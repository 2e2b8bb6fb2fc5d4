"""Paul's joint-space via motion with 4th-order transitions (docs/motion.md).

Timing rule
-----------
Points ``P_0 … P_k``, segment times ``T_1 … T_k``, total ``T = ΣT_i``. The straight lines
pass the *corners* ``(s_i, P_i)`` with ``s_0 = tacc``, ``s_i = T_1 + … + T_i`` for the vias and
``s_k = T − tacc``: the first and last lines are shortened by tacc so that the rest
transitions lie in ``[0, 2·tacc]`` and ``[T − 2·tacc, T]``. Every corner gets a transition of
half-width tacc centred on ``s_i``; with the line velocities ``v_in`` before and ``v_out`` after
(both 0 at rest), ``h = (t − s_i + tacc)/(2·tacc)`` and ``Δv = v_out − v_in``, Paul's
polynomial is

    q   = P_i + v_in·(t − s_i) + Δv·tacc·(2 − h)·h³
    qd  = v_in + Δv·(3h² − 2h³)
    qdd = 3·Δv·h·(1 − h)/tacc

which is the thesis' ``((ΔC·tacc/T1 + ΔB)(2 − h)h² − 2ΔB)h + B + ΔB`` with ``ΔB = −v_in·tacc``
and ``ΔC/T1 = v_out``. At ``t = s_i`` it passes ``3/16·tacc·Δv`` from ``P_i``; it meets the lines
with equal position, velocity and zero acceleration at ``h = 0`` and ``h = 1``.
"""

from __future__ import annotations

import numpy as np

from robolang.errors import InputError, MotionRefused
from robolang.motion.trajectory import Trajectory, sample_times

__all__ = ["joint_via", "corner_times", "quartic", "check_timing"]


def check_timing(times, tacc, dt, *, name="times"):
    """Validate segment times, tacc and dt; return ``times`` as a float64 (k,) array."""
    try:
        times = np.array(times, dtype=np.float64).reshape(-1)
        tacc = float(tacc)
        dt = float(dt)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name}, tacc and dt must be numbers") from exc
    if times.size == 0:
        raise InputError(f"{name} must hold at least one segment time")
    if not np.all(np.isfinite(times)) or np.any(times <= 0):
        raise InputError(f"{name} must be finite and positive, got {times.tolist()}")
    if not np.isfinite(tacc) or tacc <= 0:
        raise InputError(f"tacc must be finite and positive, got {tacc}")
    if not np.isfinite(dt) or dt <= 0:
        raise InputError(f"dt must be finite and positive, got {dt}")
    return times, tacc, dt


def corner_times(times, tacc):
    """Corner times ``s (k+1,)`` of the timing rule; refuse a tacc that does not fit.

    Every line must be at least ``2·tacc`` long so that the transitions do not overlap:
    ``T_1 ≥ 3·tacc`` and ``T_k ≥ 3·tacc`` (``T_1 ≥ 4·tacc`` for one segment), ``T_i ≥ 2·tacc``
    for the others.

    Raises
    ------
    MotionRefused
        ``kind='tacc'``, with ``limit`` the largest tacc that fits and ``min_time`` the
        shortest time of the offending segment for this tacc.
    """
    k = times.size
    s = np.concatenate([[0.0], np.cumsum(times)])
    s[0] = tacc
    s[-1] -= tacc
    need = np.full(k, 2.0)
    need[0] += 1.0
    need[-1] += 1.0
    fit = times / need
    bad = np.nonzero(np.diff(s) < 2.0 * tacc * (1.0 - 1e-12))[0]
    if bad.size:
        i = int(bad[0])
        largest = float(fit.min())
        raise MotionRefused(
            f"tacc {tacc:.3f} s is too long for segment {i + 1} of {times[i]:.3f} s "
            f"(it needs at least {need[i] * tacc:.3f} s); the largest tacc that fits is "
            f"{largest:.4f} s",
            kind="tacc", time=float(s[i] - tacc if i else 0.0), joint=None,
            value=tacc, limit=largest, min_time=float(need[i] * tacc))
    return s


def quartic(tau, vin, vout, tacc):
    """Offset, velocity and acceleration of Paul's transition about a corner.

    Parameters
    ----------
    tau : (m,) array
        Time from the corner; outside ``|tau| ≤ tacc`` the result is the straight line.
    vin, vout : (m, d) arrays
        Line velocities before and after the corner.

    Returns
    -------
    off, vel, acc : (m, d) arrays
        ``off = v_in·τ + Δv·(tacc·(2 − h)·h³ + max(τ − tacc, 0))`` with h clipped to [0, 1],
        so that ``off = v_out·τ`` after the transition.
    """
    h = np.clip((tau + tacc) / (2.0 * tacc), 0.0, 1.0)[:, None]
    tcol = tau[:, None]
    dv = vout - vin
    off = vin * tcol + dv * (tacc * (2.0 - h) * h ** 3 + np.maximum(tcol - tacc, 0.0))
    vel = vin + dv * (h * h * (3.0 - 2.0 * h))
    acc = dv * (3.0 * h * (1.0 - h) / tacc)
    return off, vel, acc


def nearest_corner(t, s):
    """Index ``(m,)`` of the corner nearest to every sample time."""
    mids = 0.5 * (s[:-1] + s[1:])
    return np.searchsorted(mids, t, side="right")


def joint_via(points, times, *, tacc=0.2, dt=0.001) -> Trajectory:
    """Paul's joint-space via motion, timed by docs/motion.md's rule.

    Parameters
    ----------
    points : (k+1, n) array
        Start, via points and end, joint coordinates (rad / m).
    times : (k,) array
        Segment times, s.
    tacc : float
        Half-width of every transition, s.
    dt : float
        Sample time, s.

    Returns
    -------
    Trajectory
        At rest on ``points[0]`` at t = 0 and on ``points[-1]`` at t = sum(times);
        ``tau`` and ``T`` are None (see :func:`with_dynamics`).

    Raises
    ------
    InputError
        Bad shapes or values.
    MotionRefused
        ``kind='tacc'`` when tacc is too long for a segment.
    """
    times, tacc, dt = check_timing(times, tacc, dt)
    try:
        P = np.array(points, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError("points must be a numeric (k+1, n) array") from exc
    k = times.size
    if P.ndim != 2 or P.shape[0] != k + 1 or P.shape[1] < 1:
        raise InputError(f"points must have shape ({k + 1}, n) for {k} segment times, "
                         f"got {P.shape}")
    if not np.all(np.isfinite(P)):
        raise InputError("points contain NaN or infinite values")
    s = corner_times(times, tacc)
    n = P.shape[1]
    V = np.zeros((k + 2, n))
    V[1:-1] = np.diff(P, axis=0) / np.diff(s)[:, None]
    t = sample_times(float(times.sum()), dt)
    c = nearest_corner(t, s)
    off, qd, qdd = quartic(t - s[c], V[c], V[c + 1], tacc)
    q = P[c] + off
    q[0], qd[0], qdd[0] = P[0], 0.0, 0.0
    q[-1], qd[-1], qdd[-1] = P[-1], 0.0, 0.0
    return Trajectory(t, q, qd, qdd)
