"""Distance blends (ZONE): from a zone around every via point to its blend half-width.

A via with a zone of radius ``d`` (m) is blended by distance, as RAPID's zonedata and UR's
blend radius do: Paul's transition at the via starts when the tool centre point (TCP) is
``d`` from it on the faster of the two lines that meet there (docs/motion.md, "Distance
blends").

Per segment i (1-based, between points ``P_{i−1}`` and ``P_i``) the TCP covers the
straight-line distance ``L_i = |p_i − p_{i−1}|`` in its line time
``ℓ_i = T_i − tacc·e_i`` (``e_i`` the motion ends segment i holds: the start and the stop
shorten their lines by tacc, docs/motion.md "Paul's transition"), at the speed
``v_i = L_i/ℓ_i``. Via i (between segments i and i+1) then blends with the half-width

    τ_i = max(d_i / max(v_i, v_{i+1}), dt)

so that its transition starts ``v_i·τ_i ≤ d_i`` before the via and ends
``v_{i+1}·τ_i ≤ d_i`` after it, with equality on the faster line; the whole transition
stays inside the sphere of radius ``d_i`` about the via (docs/motion.md proves it). A via
without a zone (``d_i = 0``) keeps the time blend ``τ_i = tacc``.

For a Cartesian motion ``L_i`` and ``v_i`` are exact (the TCP runs on those lines). For a
joint motion the TCP does not run on straight lines; ``L_i`` is then the straight-line
distance between the TCP positions of the points, an estimate of the distance the TCP
travels.

Zones must not overlap: on every segment the two blends at its ends must fit in its
length, ``x_left + x_right ≤ L_i``, where a zone via counts its radius ``d`` and a via
without a zone, the motion's start and its stop count the distance their time blend of
tacc covers along the segment, ``v_i·tacc``. :func:`zone_overlap` names the first
segment that breaks it and the largest zone (the same for every zone via of the motion)
that fits every segment.
"""

from __future__ import annotations

import math

import numpy as np

from robolang.errors import InputError

__all__ = ["segment_speeds", "zone_blends", "zone_overlap", "largest_zone"]

#: Relative slack of the overlap comparison (float noise of a zone that exactly fits).
_RTOL = 1e-9


def _ends(k: int) -> np.ndarray:
    e = np.zeros(k)
    e[0] += 1.0
    e[-1] += 1.0
    return e


def _check(positions, times, zones):
    p = np.asarray(positions, dtype=float)
    t = np.asarray(times, dtype=float).reshape(-1)
    z = np.asarray(zones, dtype=float).reshape(-1)
    k = t.size
    if p.shape != (k + 1, 3) or z.shape != (k - 1,):
        raise InputError(f"zones need ({k + 1}, 3) positions and {k - 1} zones for {k} "
                         f"segments, got {p.shape} and {z.shape}")
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(z)) and np.all(z >= 0)):
        raise InputError("zones must be finite and >= 0, positions finite")
    return p, t, z


def segment_speeds(positions, times, tacc):
    """Straight-line TCP lengths ``L (k,)`` (m) and line speeds ``v (k,)`` (m/s).

    Parameters
    ----------
    positions : (k+1, 3) array
        TCP positions of the start, the vias and the end, m.
    times : (k,) array
        Segment times, s.
    tacc : float
        Half-width of the start's and the stop's blends, s.
    """
    p = np.asarray(positions, dtype=float)
    t = np.asarray(times, dtype=float).reshape(-1)
    L = np.linalg.norm(np.diff(p, axis=0), axis=1)
    line = t - tacc * _ends(t.size)
    with np.errstate(divide="ignore", invalid="ignore"):
        v = np.where(line > 0, L / np.where(line > 0, line, 1.0), np.inf)
    return L, v


def zone_blends(positions, times, tacc, zones, dt):
    """Blend half-width of every via ``(k-1,)`` s: ``max(d/max(v_in, v_out), dt)`` for a
    zone ``d > 0``, tacc without one (see the module notes).

    Parameters
    ----------
    positions : (k+1, 3) array
        TCP positions (m) of the start, vias and end.
    times : (k,) array
        Segment times, s.
    tacc : float
        TACC, s (the start, the stop and every via without a zone).
    zones : (k-1,) array
        Zone radius of every via, m (0: a time blend).
    dt : float
        Servo period, s: the smallest half-width.
    """
    p, t, z = _check(positions, times, zones)
    _, v = segment_speeds(p, t, tacc)
    fast = np.maximum(v[:-1], v[1:])
    with np.errstate(divide="ignore", invalid="ignore"):
        tau = np.where(fast > 0, z / np.where(fast > 0, fast, 1.0), np.inf)
    return np.where(z > 0, np.maximum(tau, dt), float(tacc))


def _extents(L, v, tacc, z):
    """Per segment the blend lengths at its left and right corner and whether each is a
    zone: ``(left (k,), right (k,), left_zone (k,), right_zone (k,))``."""
    timed = v * tacc                              # what a time blend covers on segment i
    zl = np.concatenate([[0.0], z])               # the corner before segment i
    zr = np.concatenate([z, [0.0]])               # the corner after it
    with np.errstate(invalid="ignore"):
        left = np.where(zl > 0, zl, np.where(np.isfinite(timed), timed, 0.0))
        right = np.where(zr > 0, zr, np.where(np.isfinite(timed), timed, 0.0))
    return left, right, zl > 0, zr > 0


def largest_zone(positions, times, tacc, zones) -> float:
    """The largest zone ``z`` (m) that, given to every via of ``zones`` that has one,
    fits every segment: on each segment with a zone corner
    ``z·(zone corners) + (the time blends' lengths) ≤ L``. 0 when none fits."""
    p, t, z = _check(positions, times, zones)
    L, v = segment_speeds(p, t, tacc)
    left, right, lz, rz = _extents(L, v, tacc, z)
    count = lz.astype(float) + rz.astype(float)
    fixed = np.where(lz, 0.0, left) + np.where(rz, 0.0, right)
    has = count > 0
    if not has.any():
        return math.inf
    return max(float(np.min((L[has] - fixed[has]) / count[has])), 0.0)


def zone_overlap(positions, times, tacc, zones):
    """The first segment on which a zone overlaps the blend at the segment's other end,
    or None.

    Returns
    -------
    None or dict
        ``segment`` (0-based), ``left`` / ``right`` (the corners: -1 the motion's start,
        ``k - 1`` its end, else the via index 0…k-2), ``left_length`` / ``right_length``
        (m: a zone's radius or a time blend's distance), ``left_zone`` / ``right_zone``
        (bool), ``length`` (the segment's L, m), ``largest`` (:func:`largest_zone`, m).
    """
    p, t, z = _check(positions, times, zones)
    L, v = segment_speeds(p, t, tacc)
    left, right, lz, rz = _extents(L, v, tacc, z)
    bad = np.nonzero((lz | rz) & (left + right > L * (1.0 + _RTOL) + 1e-12))[0]
    if bad.size == 0:
        return None
    i = int(bad[0])
    k = t.size
    return {"segment": i, "left": i - 1, "right": i if i < k - 1 else k - 1,
            "left_length": float(left[i]), "right_length": float(right[i]),
            "left_zone": bool(lz[i]), "right_zone": bool(rz[i]), "length": float(L[i]),
            "largest": largest_zone(p, t, tacc, z)}


def passes_timing(robot, request) -> bool:
    """Whether a request passes every check whose outcome depends on its timing: the
    timing rules and, for a joint motion, the closed-form speed and acceleration peaks
    (:func:`robolang.motion.shortest.kinematic_violation`), then the sampled speed,
    acceleration and torque of its plan. Other refusals (reach, limits) are not timing
    and propagate from the plan or are left to the motion's own check."""
    from robolang.errors import MotionRefused
    from robolang.motion.check import _violations
    from robolang.motion.requests import _plan
    from robolang.motion.shortest import kinematic_violation
    from robolang.motion.trajectory import with_dynamics
    if kinematic_violation(robot, request) is not None:
        return False
    try:
        traj = with_dynamics(robot, _plan(robot, request), poses=False)
    except MotionRefused as exc:
        if exc.kind in ("tacc", "velocity", "acceleration", "torque"):
            return False
        raise
    return not any(v[2] in ("velocity", "acceleration", "torque")
                   for v in _violations(robot, traj, None))
