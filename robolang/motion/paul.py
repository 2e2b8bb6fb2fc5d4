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

The half-width may differ per via (``blends``, docs/motion.md "Blends per via"): corner i
then has its own ``τ_i`` in the formulas above, the start and the stop keep tacc.
"""

from __future__ import annotations

import numpy as np

from robolang.errors import InputError, MotionRefused
from robolang.motion.trajectory import Trajectory, sample_times

#: Samples per chunk of :func:`joint_via`'s evaluation (its temporaries, a few (chunk, n)
#: arrays, stay within the cache).
_CHUNK = 16384

__all__ = ["joint_via", "corner_times", "corner_tacc", "quartic", "check_timing",
           "check_blends", "segment_need"]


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


def check_blends(blends, k, *, name="blends"):
    """Validate per-via blend half-widths: None, or ``(k − 1,)`` finite positive seconds.

    Returns None (every via blends with tacc; also for an empty array) or a float64
    ``(k − 1,)`` array.
    """
    if blends is None:
        return None
    try:
        b = np.array(blends, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be numbers") from exc
    if b.size != k - 1:
        raise InputError(f"{name} must hold one half-width per via point ({k - 1}), "
                         f"got {b.size}")
    if not np.all(np.isfinite(b)) or np.any(b <= 0):
        raise InputError(f"{name} must be finite and positive, got {b.tolist()}")
    return b if b.size else None


def corner_tacc(tacc, blends, k):
    """The half-width of every corner: the scalar ``tacc`` when ``blends`` is None, else
    the ``(k+1,)`` array ``[tacc, blends…, tacc]`` (the motion's start and end keep tacc,
    via i blends with ``blends[i − 1]``; docs/motion.md, "Blends per via")."""
    if blends is None:
        return tacc
    return np.concatenate([[float(tacc)], np.asarray(blends, dtype=float), [float(tacc)]])


def segment_need(tacc, k):
    """Least time ``(k,)`` of every segment for its blends not to overlap: the half-widths
    of its two corners plus tacc per motion end it holds (``T_1 ≥ 2·τ_0 + τ_1``, between
    vias ``τ_{i−1} + τ_i``, one segment ``4·tacc``); ``tacc`` scalar or per corner."""
    tc = np.broadcast_to(np.asarray(tacc, dtype=float), (k + 1,))
    need = tc[:-1] + tc[1:]
    need = need.copy()
    need[0] += tc[0]
    need[-1] += tc[-1]
    return need


def corner_times(times, tacc):
    """Corner times ``s (k+1,)`` of the timing rule; refuse a tacc that does not fit.

    Every line must be at least ``2·tacc`` long so that the transitions do not overlap:
    ``T_1 ≥ 3·tacc`` and ``T_k ≥ 3·tacc`` (``T_1 ≥ 4·tacc`` for one segment), ``T_i ≥ 2·tacc``
    for the others. ``tacc`` may also be one half-width per corner ``(k+1,)``
    (:func:`corner_tacc`): then line i must be at least ``τ_{i−1} + τ_i`` long.

    Raises
    ------
    MotionRefused
        ``kind='tacc'``, with ``limit`` the largest tacc that fits and ``min_time`` the
        shortest time of the offending segment for this tacc.
    """
    k = times.size
    if isinstance(tacc, np.ndarray):
        return _corner_times_per_via(times, np.asarray(tacc, dtype=float))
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


def _corner_times_per_via(times, tc):
    """:func:`corner_times` with one half-width per corner ``tc (k+1,)``."""
    k = times.size
    if tc.shape != (k + 1,):
        raise InputError(f"need {k + 1} corner half-widths for {k} segments, got {tc.shape}")
    s = np.concatenate([[0.0], np.cumsum(times)])
    s[0] = tc[0]
    s[-1] -= tc[-1]
    bad = np.nonzero(np.diff(s) < (tc[:-1] + tc[1:]) * (1.0 - 1e-12))[0]
    if bad.size:
        i = int(bad[0])
        need = segment_need(tc, k)
        raise MotionRefused(
            f"the blends of segment {i + 1} of {times[i]:.3f} s need {need[i]:.3f} s "
            f"(half-widths {tc[i]:.3f} s and {tc[i + 1]:.3f} s at its ends)",
            kind="tacc", time=float(s[i] - tc[i] if i else 0.0), joint=None,
            value=float(tc[0]), limit=None, min_time=float(need[i]))
    return s


def quartic(tau, vin, vout, tacc, out=None):
    """Offset, velocity and acceleration of Paul's transition about a corner.

    Parameters
    ----------
    tau : (m,) array
        Time from the corner; outside ``|tau| ≤ tacc`` the result is the straight line.
    vin, vout : (m, d) arrays
        Line velocities before and after the corner.
    tacc : float or (m,) array
        Half-width of the transition (per sample when the corners differ).
    out : three (m, d) arrays, optional
        Where to write ``off, vel, acc`` (default: new arrays).

    Returns
    -------
    off, vel, acc : (m, d) arrays
        ``off = v_in·τ + Δv·(tacc·(2 − h)·h³ + max(τ − tacc, 0))`` with h clipped to [0, 1],
        so that ``off = v_out·τ`` after the transition.
    """
    # the per-sample factors on (m,) rows, then one pass per (m, d) result (same
    # operations in the same order as the formulas above: bit-equal to writing them out)
    h = np.clip((tau + tacc) / (2.0 * tacc), 0.0, 1.0)
    g = tacc * (2.0 - h) * h ** 3 + np.maximum(tau - tacc, 0.0)
    w = h * h * (3.0 - 2.0 * h)
    a = 3.0 * h * (1.0 - h) / tacc
    dv = vout - vin
    off, vel, acc = (np.empty_like(dv) for _ in range(3)) if out is None else out
    tmp = np.empty_like(dv)
    np.multiply(vin, tau[:, None], out=off)
    off += np.multiply(dv, g[:, None], out=tmp)
    np.multiply(dv, w[:, None], out=vel)
    vel += vin
    np.multiply(dv, a[:, None], out=acc)
    return off, vel, acc


def nearest_corner(t, s, tacc=None):
    """Index ``(m,)`` of the corner whose transition (or half of the line next to it)
    holds every sample time: the boundaries are the midpoints of the lines between the
    transitions, ``(s_{i−1} + s_i)/2 + (τ_{i−1} − τ_i)/2`` (the midpoints of the corner
    times when the half-widths are equal)."""
    mids = 0.5 * (s[:-1] + s[1:])
    if isinstance(tacc, np.ndarray):
        mids = mids + 0.5 * (tacc[:-1] - tacc[1:])
    return np.searchsorted(mids, t, side="right")


def joint_via(points, times, *, tacc=0.2, dt=0.001, blends=None) -> Trajectory:
    """Paul's joint-space via motion, timed by docs/motion.md's rule.

    Parameters
    ----------
    points : (k+1, n) array
        Start, via points and end, joint coordinates (rad / m).
    times : (k,) array
        Segment times, s.
    tacc : float
        Half-width of every transition, s (of the start and the stop only when
        ``blends`` is given).
    dt : float
        Sample time, s.
    blends : (k-1,) array, optional
        Half-width of the transition at every via point, s (docs/motion.md, "Blends per
        via"); None: tacc at every via.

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
    tc = corner_tacc(tacc, check_blends(blends, k), k)
    s = corner_times(times, tc)
    n = P.shape[1]
    V = np.zeros((k + 2, n))
    V[1:-1] = np.diff(P, axis=0) / np.diff(s)[:, None]
    t = sample_times(float(times.sum()), dt)
    c = nearest_corner(t, s, tc)
    tcs = np.take(tc, c) if isinstance(tc, np.ndarray) else tc
    m = t.size
    q, qd, qdd = np.empty((m, n)), np.empty((m, n)), np.empty((m, n))
    # in chunks of samples whose temporaries stay in the cache (the cost per sample stays
    # that of a short motion up to MAX_SAMPLES); np.take gathers the same rows as V[c],
    # several times faster
    for lo in range(0, m, _CHUNK):
        hi = min(lo + _CHUNK, m)
        cs = c[lo:hi]
        quartic(t[lo:hi] - np.take(s, cs), np.take(V, cs, axis=0), np.take(V, cs + 1, axis=0),
                tcs[lo:hi] if isinstance(tcs, np.ndarray) else tcs,
                out=(q[lo:hi], qd[lo:hi], qdd[lo:hi]))
        q[lo:hi] += np.take(P, cs, axis=0)
    q[0], qd[0], qdd[0] = P[0], 0.0, 0.0
    q[-1], qd[-1], qdd[-1] = P[-1], 0.0, 0.0
    return Trajectory(t, q, qd, qdd)
