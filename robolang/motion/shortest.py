"""Sampling-independent timing checks and the shortest feasible segment times.

Three things decide whether a motion is fast enough for the robot, whatever its samples:

* the **timing rules** (:func:`timing_violation`): every segment at least
  :data:`MIN_SEGMENT_PERIODS` sample periods long, tacc at least one sample period, and
  Paul's blends fitting their segments (:func:`robolang.motion.paul.corner_times`);
* for a joint via motion, the **closed-form peaks** of Paul's quartic blends
  (:func:`joint_peaks`): between blends the speed is the line speed, a blend only moves
  monotonically from one line speed to the next, and its acceleration
  ``3·Δv·h(1 − h)/tacc`` peaks at ``¾·|Δv|/tacc`` — exact continuous-time maxima, in the
  robot's limit coordinates (``robot.limit_rates``);
* torques from ``rne`` on the samples (continuous in time, so the sampled maximum converges
  to the true one; only the segment under search is re-evaluated).

:func:`shortest_time` returns the shortest segment times (1 ms grid) that pass all of them:
in closed form for the kinematic part of a joint motion, then by bracketing only the
offending segment for torque; Cartesian and circular motions are bracketed with re-plans.
docs/motion.md ("Shortest feasible time") gives the derivation.
"""

from __future__ import annotations

import math
import time as _time

import numpy as np

from robolang.errors import InputError, MotionRefused
from robolang.motion.paul import corner_tacc, corner_times, nearest_corner, quartic, segment_need

__all__ = ["shortest_time", "timing_violation", "joint_peaks", "kinematic_violation",
           "MIN_SEGMENT_PERIODS", "CPU_BUDGET_S", "RATE_RTOL"]

#: Shortest segment, in sample (servo) periods: below it a segment's samples cannot show
#: its blends (a 1 ms segment at 1 kHz is two samples, both at rest).
MIN_SEGMENT_PERIODS = 4
#: CPU seconds one :func:`shortest_time` call may spend before it gives up.
CPU_BUDGET_S = 2.0
#: Relative tolerance of every rate / torque comparison (far below the printed 0.01).
RATE_RTOL = 1e-9
#: The grid of the times :func:`shortest_time` names, s.
GRID = 1e-3


class OverBudget(Exception):
    """The search spent more than its CPU budget."""


def _ms_up(x: float) -> float:
    """``x`` rounded up to the 1 ms grid (a hair of float noise below a grid point is on it)."""
    return math.ceil(x / GRID - 1e-6) * GRID


def _times(req) -> np.ndarray:
    return np.array([req.time]) if hasattr(req, "time") else np.array(req.times, dtype=float)


def _corners(request, k: int) -> np.ndarray:
    """Half-width of every corner ``(k+1,)``: tacc at the motion's ends, the request's
    per-via ``blends`` (tacc without them) at the vias."""
    b = getattr(request, "blends", None)
    out = np.full(k + 1, float(request.tacc))
    if b is not None:
        out[1:-1] = b
    return out


def _ends(k: int) -> np.ndarray:
    """Per segment, how many motion ends (each shortens its line by tacc) it holds."""
    c = np.zeros(k)
    c[0] += 1.0
    c[-1] += 1.0
    return c


def timing_violation(times, tacc: float, dt: float, blends=None):
    """The first segment that breaks a timing rule, or None.

    Rules: ``tacc ≥ dt``; every segment time ``≥ MIN_SEGMENT_PERIODS·dt``; every line of
    Paul's timing rule at least ``2·tacc`` (:func:`robolang.motion.paul.corner_times`:
    ``T_1, T_k ≥ 3·tacc``, ``≥ 4·tacc`` for one segment, ``2·tacc`` between). With
    per-via ``blends (k-1,)`` every blend is at least ``dt`` too and a segment needs the
    half-widths of its two corners (plus tacc per motion end it holds).

    Returns
    -------
    None or (segment index, kind, message, min_time_of_the_rule)
        ``kind`` is ``"tacc"`` (a timing rule; the lang layer's TIME TOO SHORT); segment and
        time are None when tacc itself is too short (no segment time helps).
    """
    times = np.asarray(times, dtype=float)
    if tacc < dt * (1.0 - 1e-9):
        return (None, "tacc", f"tacc {tacc:.6g} s is shorter than one servo period; the "
                f"smallest tacc that passes is {dt:.6g} s", None)
    if blends is not None and np.any(np.asarray(blends) < dt * (1.0 - 1e-9)):
        j = int(np.argmax(np.asarray(blends) < dt * (1.0 - 1e-9)))
        return (None, "tacc", f"the blend of via {j + 1} ({float(blends[j]):.6g} s) is "
                f"shorter than one servo period; the smallest blend that passes is "
                f"{dt:.6g} s", None)
    short = np.nonzero(times < MIN_SEGMENT_PERIODS * dt * (1.0 - 1e-9))[0]
    if blends is not None:
        return _via_timing(times, corner_tacc(tacc, blends, times.size), dt, short)
    need = tacc * (2.0 + _ends(times.size))
    if times.size == 1:
        need[0] = 4.0 * tacc
    rule = np.nonzero(times < need * (1.0 - 1e-12))[0]
    cands = _short_segment(times, dt, short)
    if rule.size:
        i = int(rule[0])
        fit = float(np.min(times / (need / tacc)))
        cands.append((i, "tacc", f"tacc {tacc:.3f} s is too long for segment {i + 1} of "
                      f"{times[i]:.3f} s (its blends need {need[i]:.3f} s); the largest tacc "
                      f"that fits is {fit:.4f} s", float(need[i])))
    return min(cands, key=lambda c: c[0]) if cands else None


def _short_segment(times, dt, short) -> list:
    """The candidate violation of the first segment shorter than MIN_SEGMENT_PERIODS servo
    periods (``short``: their indices), as a list of at most one."""
    if not short.size:
        return []
    i = int(short[0])
    return [(i, "tacc", f"segment {i + 1} of {times[i]:.6g} s is shorter than "
             f"{MIN_SEGMENT_PERIODS} servo periods ({MIN_SEGMENT_PERIODS * dt:.6g} s)",
             MIN_SEGMENT_PERIODS * dt)]


def _via_timing(times, tc, dt, short):
    """:func:`timing_violation` with one half-width per corner ``tc (k+1,)``."""
    need = segment_need(tc, times.size)
    rule = np.nonzero(times < need * (1.0 - 1e-12))[0]
    cands = _short_segment(times, dt, short)
    if rule.size:
        i = int(rule[0])
        cands.append((i, "tacc", f"the blends of segment {i + 1} of {times[i]:.3f} s need "
                      f"{need[i]:.3f} s (half-widths {tc[i]:.3f} s and {tc[i + 1]:.3f} s at "
                      f"its ends, TACC {tc[0]:.3f} s at the motion's ends)", float(need[i])))
    return min(cands, key=lambda c: c[0]) if cands else None


def _rate_map(robot, x):
    from robolang.motion.check import limit_rates
    return limit_rates(robot, np.atleast_2d(np.asarray(x, dtype=float)))


def joint_peaks(robot, points, times, tacc, blends=None, *, limit_coords=True):
    """Exact peak speed of every line and peak acceleration of every blend of Paul's joint
    via motion, in the robot's limit coordinates (in joint coordinates with
    ``limit_coords=False``).

    Parameters
    ----------
    points : (k+1, n) array
        Joint points (DH), start first.
    times : (k,) array
    tacc : float
    blends : (k-1,) array, optional
        Per-via half-widths (None: tacc at every via).

    Returns
    -------
    corners : (k+1,) array
        Corner times ``s`` of the timing rule.
    W : (k, n) array
        Line velocities in limit coordinates (the peak speed of line i is ``|W[i]|``).
    A : (k+1, n) array
        Peak acceleration ``¾·|W[c] − W[c−1]|/τ_c`` of every blend (``W`` is 0 before the
        start and after the end; ``τ_c`` the corner's half-width).

    Raises
    ------
    MotionRefused
        ``kind='tacc'`` when the blends do not fit (:func:`corner_times`).
    """
    times = np.asarray(times, dtype=float)
    tc = float(tacc) if blends is None else corner_tacc(float(tacc), blends, times.size)[:, None]
    s = corner_times(times, tc if blends is None else tc[:, 0])
    D = np.diff(np.asarray(points, dtype=float), axis=0)
    if limit_coords:
        D = _rate_map(robot, D)
    W = D / np.diff(s)[:, None]
    Wz = np.concatenate([np.zeros((1, W.shape[1])), W, np.zeros((1, W.shape[1]))])
    return s, W, 0.75 * np.abs(np.diff(Wz, axis=0)) / tc


def kinematic_violation(robot, request):
    """The first timing, speed or acceleration violation of a request that holds whatever
    the sampling, or None.

    Timing rules for every request; for a :class:`~robolang.motion.JointRequest` also the
    closed-form peaks of :func:`joint_peaks` against ``qd_max``/``qdd_max`` (tolerance
    :data:`RATE_RTOL`).

    Returns
    -------
    None or dict
        ``kind`` ("tacc", "velocity", "acceleration"), ``segment`` (index of the segment to
        slow; ``corner`` too for a blend), ``time`` (s, when the earliest violation starts),
        ``joint`` (index or None), ``value`` (that joint's peak over the motion),
        ``limit``, ``message`` (for "tacc") and ``rule_time`` (for "tacc": the rule's minimum).
    """
    times = _times(request)
    blends = getattr(request, "blends", None)
    tv = timing_violation(times, request.tacc, request.dt, blends)
    if tv is not None:
        i, kind, msg, need = tv
        if need is None:          # tacc below one period: no segment time helps
            return {"kind": kind, "segment": None, "time": 0.0, "joint": None,
                    "value": float(request.tacc), "limit": float(request.dt),
                    "message": msg, "rule_time": None}
        start = float(np.sum(times[:i]))
        return {"kind": kind, "segment": i, "time": start, "joint": None,
                "value": float(times[i]), "limit": need, "message": msg, "rule_time": need}
    if not hasattr(request, "points"):
        return None
    tacc = request.tacc if blends is None else _corners(request, times.size)
    s, W, A = joint_peaks(robot, request.points, times, request.tacc, blends)
    vmax = np.asarray(robot.qd_max, dtype=float) * (1.0 + RATE_RTOL)
    amax = np.asarray(robot.qdd_max, dtype=float) * (1.0 + RATE_RTOL)
    found = []
    over_v = np.abs(W) > vmax
    if over_v.any():
        # the line speed is reached where the incoming blend ends; it is first exceeded on
        # that blend, where qd = v_in + Δv·(3h² − 2h³) crosses the limit (monotone in h);
        # of every (line, joint) over, the earliest crossing
        ii, jj = np.nonzero(over_v)
        Wp = np.concatenate([np.zeros((1, W.shape[1])), W[:-1]])
        h = _crossing(Wp[ii, jj], W[ii, jj], np.asarray(robot.qd_max, float)[jj])
        ti = tacc[ii] if isinstance(tacc, np.ndarray) else tacc
        t0 = s[ii] - ti + 2.0 * ti * h
        b = int(np.lexsort((jj, t0))[0])
        i, j = int(ii[b]), int(jj[b])
        found.append((float(t0[b]), 0, {"kind": "velocity", "segment": i,
                                        "time": max(float(t0[b]), 0.0), "joint": j,
                                        "value": float(W[np.argmax(np.abs(W[:, j])), j]),
                                        "limit": float(robot.qd_max[j])}))
    over_a = A > amax
    if over_a.any():
        # 3|Δv|h(1 − h)/tacc > amax from h = (1 − √(1 − 4·amax·tacc/(3|Δv|)))/2, where
        # amax·tacc/(3|Δv|) = amax/(4·peak); of every (corner, joint) over, the earliest
        cc, jj = np.nonzero(over_a)
        ratio = 0.25 * np.asarray(robot.qdd_max, float)[jj] / A[cc, jj]
        h = 0.5 * (1.0 - np.sqrt(np.maximum(1.0 - 4.0 * ratio, 0.0)))
        tcc = tacc[cc] if isinstance(tacc, np.ndarray) else tacc
        t0 = s[cc] - tcc + 2.0 * tcc * h
        b = int(np.lexsort((jj, t0))[0])
        c, j = int(cc[b]), int(jj[b])
        Wz = np.concatenate([np.zeros((1, W.shape[1])), W, np.zeros((1, W.shape[1]))])
        top = int(np.argmax(A[:, j]))                   # the joint's peak, at any corner
        sign = np.sign(Wz[top + 1, j] - Wz[top, j])
        found.append((float(t0[b]), 1, {"kind": "acceleration",
                                        "segment": min(c, W.shape[0] - 1), "corner": c,
                                        "time": max(float(t0[b]), 0.0), "joint": j,
                                        "value": float(sign * A[top, j]),
                                        "limit": float(robot.qdd_max[j])}))
    if not found:
        return None
    return min(found, key=lambda f: (f[0], f[1]))[2]


def _crossing(vin, vout, vmax):
    """Per element, the h in [0, 1] where ``|vin + (vout − vin)(3h² − 2h³)|`` first reaches
    vmax (0 where ``|vin|`` already does); vectorised bisection of a monotone function,
    50 steps. Arrays of equal shape in and out."""
    vin, vout, vmax = (np.asarray(x, dtype=float) for x in (vin, vout, vmax))
    lo, hi = np.zeros_like(vin), np.ones_like(vin)
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        below = np.abs(vin + (vout - vin) * mid * mid * (3.0 - 2.0 * mid)) < vmax
        lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
    return np.where(np.abs(vin) >= vmax, 0.0, hi)


# ---------------------------------------------------------------- joint motions, closed form
def _line_interval(D, w_prev, w_next, vmax, amax, tacc, tacc_next=None):
    """Feasible interval ``(u_lo, u_hi)`` of ``u = 1/L`` (L the line length of one segment)
    for the speed ``|D·u| ≤ vmax`` and both neighbouring blends
    ``¾·|D·u − w|/τ ≤ amax``, with the other lines fixed; also ``L ≥ 2·tacc``
    (``L ≥ τ_prev + τ_next`` when the corners' half-widths ``tacc``, ``tacc_next`` differ).

    Parameters
    ----------
    D : (n,) array
        The segment's displacement in limit coordinates.
    w_prev, w_next : (n,) arrays
        Line velocities before and after (0 at a motion end).
    """
    tn = tacc if tacc_next is None else tacc_next
    u_lo, u_hi = 0.0, 1.0 / (2.0 * tacc) if tacc_next is None else 1.0 / (tacc + tn)
    # a tiny displacement (down to subnormals) bounds u by a huge or infinite value: that is
    # its right answer, so the overflow is not reported
    with np.errstate(over="ignore"):
        moving = np.abs(D) > 0
        if moving.any():
            u_hi = min(u_hi, float(np.min(vmax[moving] / np.abs(D[moving]))))
        b = (4.0 / 3.0) * tacc * amax
        for w, tw in ((w_prev, tacc), (w_next, tn)):
            if tw is not tacc:
                b = (4.0 / 3.0) * tw * amax
            if np.any(np.abs(w[~moving]) > b[~moving]):
                return 1.0, 0.0                          # the fixed neighbour alone breaks it
            if moving.any():
                Dm, wm, bm = D[moving], w[moving], b[moving]
                a1, a2 = (wm - bm) / Dm, (wm + bm) / Dm
                u_lo = max(u_lo, float(np.max(np.minimum(a1, a2))))
                u_hi = min(u_hi, float(np.min(np.maximum(a1, a2))))
    return u_lo, u_hi


def _joint_kinematic_min(robot, request, times, i):
    """Feasible times ``(shortest, longest)`` of joint segment i (the others fixed) for the
    timing rules and the closed-form speed and acceleration peaks, unrounded (longest is
    ``inf`` unless a neighbouring blend caps it); None if no time passes."""
    P = np.asarray(request.points, dtype=float)
    tacc, dt = request.tacc, request.dt
    k = times.size
    D = _rate_map(robot, np.diff(P, axis=0))
    ends = _ends(k)
    L = times - tacc * ends
    W = D / np.where(L > 0, L, np.inf)[:, None]
    zero = np.zeros(P.shape[1])
    w_prev = W[i - 1] if i > 0 else zero
    w_next = W[i + 1] if i < k - 1 else zero
    if getattr(request, "blends", None) is None:
        u_lo, u_hi = _line_interval(D[i], w_prev, w_next, np.asarray(robot.qd_max, float),
                                    np.asarray(robot.qdd_max, float), tacc)
    else:
        tc = _corners(request, k)
        u_lo, u_hi = _line_interval(D[i], w_prev, w_next, np.asarray(robot.qd_max, float),
                                    np.asarray(robot.qdd_max, float), tc[i], tc[i + 1])
    if u_hi <= 0 or u_lo > u_hi * (1.0 + 1e-12):
        return None
    T = 1.0 / u_hi + tacc * ends[i]
    return max(T, MIN_SEGMENT_PERIODS * dt), (1.0 / u_lo + tacc * ends[i]) if u_lo > 0 else math.inf


def _joint_window(request, times, t0, t1):
    """Samples of Paul's joint motion with ``times`` in ``[t0, t1]`` — exactly the samples
    :func:`robolang.motion.joint_via` would give there (same grid, same formula)."""
    P = np.asarray(request.points, dtype=float)
    dt = request.dt
    tacc = corner_tacc(request.tacc, getattr(request, "blends", None), times.size)
    s = corner_times(times, tacc)
    V = np.zeros((times.size + 2, P.shape[1]))
    V[1:-1] = np.diff(P, axis=0) / np.diff(s)[:, None]
    T = float(times.sum())
    m = max(int(math.floor(T / dt + 0.5)), 1)
    i0 = max(int(math.floor(t0 / dt)), 0)
    i1 = min(int(math.ceil(t1 / dt)), m)
    t = np.arange(i0, i1 + 1, dtype=float) * dt
    if i1 == m:
        t[-1] = T
    c = nearest_corner(t, s, tacc)
    tcs = tacc[c] if isinstance(tacc, np.ndarray) else tacc
    off, qd, qdd = quartic(t - s[c], V[c], V[c + 1], tcs)
    q = P[c] + off
    if i0 == 0:
        q[0], qd[0], qdd[0] = P[0], 0.0, 0.0
    if i1 == m:
        q[-1], qd[-1], qdd[-1] = P[-1], 0.0, 0.0
    return q, qd, qdd


def _torque_ok(robot, q, qd, qdd) -> bool:
    return _torque_margin(robot, q, qd, qdd)[0]


def _torque_margin(robot, q, qd, qdd) -> tuple[bool, float]:
    """Whether every sampled torque is within ``tau_max`` (tolerance :data:`RATE_RTOL`), and
    the largest ``|τ|/τmax`` (a guide for the search's next guess, never its decision)."""
    if np.all(np.isinf(robot.tau_max)):
        return True, 0.0
    tau = np.abs(np.asarray(robot.rne(q, qd, qdd, armature=True, friction=True)))
    tau_max = np.asarray(robot.tau_max, dtype=float)
    ok = bool(np.all(tau <= tau_max * (1.0 + RATE_RTOL)))
    return ok, float(np.max(tau.max(axis=0) / tau_max))


def _segment_window(request, times, i):
    """Time window ``[t0, t1]`` whose samples depend on segment i's time: its line and the
    blends at both of its corners."""
    if getattr(request, "blends", None) is None:
        s = corner_times(times, request.tacc)
        return max(s[i] - request.tacc, 0.0), min(s[i + 1] + request.tacc, float(times.sum()))
    tc = _corners(request, times.size)
    s = corner_times(times, tc)
    return max(s[i] - tc[i], 0.0), min(s[i + 1] + tc[i + 1], float(times.sum()))


# ---------------------------------------------------------------- the search
class _Search:
    def __init__(self, robot, request, max_samples, budget):
        self.robot, self.req = robot, request
        self.max_samples = max_samples
        self.wall0 = _time.perf_counter()
        self.cpu0 = _time.thread_time()
        self.budget = budget
        self.evaluations = 0

    def tick(self):
        """Refuse to go on past the CPU budget (this thread's CPU time; it never exceeds
        the wall time, so the cheap wall clock is read first)."""
        self.evaluations += 1
        if (_time.perf_counter() - self.wall0 > self.budget
                and _time.thread_time() - self.cpu0 > self.budget):
            raise OverBudget(f"the search for the shortest time took more than its CPU "
                             f"budget of {self.budget:g} s")

    def fits(self, times) -> bool:
        from robolang.motion.requests import MAX_SAMPLES
        from robolang.motion.trajectory import sample_count
        lim = MAX_SAMPLES if self.max_samples is None else self.max_samples
        return sample_count(float(np.sum(times)), self.req.dt) <= lim

    def joint_ok(self, times, windows=None, *, kinematic=True) -> bool:
        """Timing rules and closed-form peaks (unless ``kinematic=False``), and torques on
        the samples in ``windows`` (a list of ``(t0, t1)``; None: all samples)."""
        return self.joint_margin(times, windows, kinematic=kinematic)[0]

    def joint_margin(self, times, windows=None, *, kinematic=True) -> tuple[bool, float]:
        """:meth:`joint_ok` and the largest sampled ``|τ|/τmax`` (0 when no torque was
        sampled, ``inf`` when a kinematic check failed)."""
        self.tick()
        if not self.fits(times):
            raise InputError("slower than the sample limit allows")
        req = _with_times(self.req, times)
        if kinematic and kinematic_violation(self.robot, req) is not None:
            return False, math.inf
        if np.all(np.isinf(self.robot.tau_max)):
            return True, 0.0               # no torque limit: nothing to sample
        if self.torque_bounded(req, times):
            return True, 0.0               # torque cannot decide: nothing to sample
        if windows is None:
            windows = [(0.0, float(times.sum()))]
        parts = [_joint_window(req, times, t0, t1) for t0, t1 in windows if t1 >= t0]
        if not parts:
            return True, 0.0
        q, qd, qdd = (np.concatenate(c) for c in zip(*parts))
        return _torque_margin(self.robot, q, qd, qdd)

    def torque_bounded(self, req, times) -> bool:
        """Whether the robot's configuration-free torque bound (``robot.torque_bound``) at
        the motion's closed-form joint peaks stays within ``tau_max``: then no sample of
        the motion can exceed a torque limit, and none needs sampling."""
        bound = getattr(self.robot, "torque_bound", None)
        if bound is None:
            return False
        _, W, A = joint_peaks(self.robot, req.points, times, req.tacc,
                              getattr(req, "blends", None), limit_coords=False)
        b = bound(np.abs(W).max(axis=0), A.max(axis=0))
        return bool(np.all(b <= np.asarray(self.robot.tau_max, dtype=float)))

    def planned_ok(self, times) -> bool:
        """Full re-plan (Cartesian, circular): timing rules and sampled speed, acceleration and
        torque."""
        from robolang.motion.check import _violations
        from robolang.motion.requests import _plan
        from robolang.motion.trajectory import with_dynamics
        self.tick()
        if not self.fits(times):
            raise InputError("slower than the sample limit allows")
        req = _with_times(self.req, times)
        if kinematic_violation(self.robot, req) is not None:
            return False
        try:
            traj = with_dynamics(self.robot, _plan(self.robot, req))
        except MotionRefused as exc:
            if exc.kind in ("tacc", "velocity", "acceleration", "torque"):
                return False
            raise
        return not any(v[2] in ("velocity", "acceleration", "torque")
                       for v in _violations(self.robot, traj, None))


def _with_times(req, times):
    from dataclasses import replace
    if hasattr(req, "time"):
        return replace(req, time=float(times[0]))
    return replace(req, times=np.asarray(times, dtype=float))


def _bracket(ok, lo: float, hi: float | None = None, *, grow: float = 1.5, cap: float = 64.0):
    """Smallest time on the 1 ms grid in ``[lo, cap·lo]`` with ``ok``, assuming ``ok`` is
    monotone there; None if ``ok(cap·lo)`` fails. ``hi`` is a first guess for a passing time."""
    lo = _ms_up(lo)
    if ok(lo):
        return lo
    top = cap * max(lo, GRID)
    x = _ms_up(max(hi if hi is not None else lo * grow, lo + GRID))
    while not ok(x):
        lo = x
        if x >= top:
            return None
        x = _ms_up(min(x * grow, top))
    a, b = round(lo / GRID), round(x / GRID)           # ok(a·GRID) false, ok(b·GRID) true
    while b - a > 1:
        mid = (a + b) // 2
        a, b = (a, mid) if ok(mid * GRID) else (mid, b)
    return b * GRID


def _bracket_guided(ok, lo: float, *, grow: float = 1.5, cap: float = 64.0):
    """:func:`_bracket` for a check that also reports a margin ``r`` (pass: ``r ≤ 1``, by
    the check's own test; ``inf``: no guide): the same answer — the smallest time on the
    1 ms grid in ``[lo, cap·lo]`` that passes, ``ok`` assumed monotone — with the next guess
    from ``r ≈ α + β/x²`` (torque ≈ a static part plus a part with the accelerations, which
    scale as 1/x²) through the two nearest evaluations, bisection when the guess does not
    halve the bracket."""
    lo = _ms_up(lo)
    passed, r_lo = ok(lo)
    if passed:
        return lo
    top = cap * max(lo, GRID)

    def guess(x0, r0, x1, r1):
        """The x where the fit through (x0, r0), (x1, r1) reaches 1, or None."""
        if not (math.isfinite(r0) and math.isfinite(r1)) or x0 == x1:
            return None
        u0, u1 = 1.0 / (x0 * x0), 1.0 / (x1 * x1)
        beta = (r0 - r1) / (u0 - u1)
        alpha = r0 - beta * u0
        if beta <= 0 or alpha >= 1.0:
            return None
        return math.sqrt(beta / (1.0 - alpha))

    # a first passing time: the fit through (lo, r_lo) with α = 0, else growth
    x = (_ms_up(min(lo * math.sqrt(r_lo) * 1.02, top)) if math.isfinite(r_lo) and r_lo > 1.0
         else lo * grow)
    x = max(x, lo + GRID)
    xa, ra = lo, r_lo
    while True:
        passed, r = ok(x)
        if passed:
            break
        g = guess(xa, ra, x, r)
        xa, ra = x, r
        if x >= top:
            return None
        x = _ms_up(min(max(g * 1.02 if g else x * grow, x * 1.05, x + GRID), top))
    xb, rb = x, r
    a, b = round(xa / GRID), round(xb / GRID)          # ok(a·GRID) fails, ok(b·GRID) passes
    poor = 0
    while b - a > 1:
        g = guess(xa, ra, xb, rb) if poor < 2 else None
        m = (a + b) // 2 if g is None else min(max(round(g / GRID), a + 1), b - 1)
        width = b - a
        passed, r = ok(m * GRID)
        if passed:
            b, xb, rb = m, m * GRID, r
        else:
            a, xa, ra = m, m * GRID, r
        # two guesses in a row that did not halve the bracket: bisect once
        poor = 0 if g is None or 2 * (b - a) <= width else poor + 1
    return b * GRID


def shortest_time(robot, request, segments=None, *, max_samples=None,
                  cpu_budget=CPU_BUDGET_S):
    """The shortest times of some segments of a request that pass every timing check.

    Every check whose outcome depends on the timing passes at the returned times: the
    timing rules (:func:`timing_violation`), speed and acceleration (closed form for joint
    motions, :func:`joint_peaks`; sampled for Cartesian and circular ones) and torque
    (``rne`` on the samples). The other segments keep their times.

    Parameters
    ----------
    robot : robolang.robot.Robot
    request : JointRequest | CartesianRequest | CircularRequest
        Times of the segments to choose are only placeholders (any positive value).
    segments : int or sequence of int, optional
        Segments to choose (0-based). None: the segment the first violation asks to slow
        (the request must then fail a check). One segment is searched exactly on the
        1 ms grid; several share one factor on their speed-bound times (then rounded up).
    max_samples : int, optional
        The search never plans beyond this many samples (default ``MAX_SAMPLES``).
    cpu_budget : float
        CPU seconds the search may spend (:data:`CPU_BUDGET_S`; the calling thread's
        ``time.thread_time``).

    Returns
    -------
    times : (k,) array
        The request's segment times with the chosen ones replaced; chosen times are on
        the 1 ms grid, and 1 ms less (one segment) fails a check.
    chosen : tuple of int
        The segments chosen.

    Raises
    ------
    MotionRefused
        ``kind='timing'``: no time of the chosen segments passes (slowing them alone
        does not help, the sample limit is reached, or the CPU budget ran out); the message
        says which.
    """
    times = _times(request)
    k = times.size
    search = _Search(robot, request, max_samples, cpu_budget)
    if segments is None:
        segments = (_offending_segment(robot, request, search),)
    elif isinstance(segments, (int, np.integer)):
        segments = (int(segments),)
    chosen = tuple(sorted({int(i) for i in segments}))
    if not chosen or min(chosen) < 0 or max(chosen) >= k:
        raise InputError(f"segments must be indices 0..{k - 1}, got {segments!r}")
    try:
        if len(chosen) == 1:
            best = _one_segment(robot, request, times, chosen[0], search)
            if best is None:
                raise MotionRefused(f"slowing segment {chosen[0] + 1} alone does not pass",
                                    kind="timing", min_time=None)
            out = times.copy()
            out[chosen[0]] = best
            return out, chosen
        return _common_factor(robot, request, times, chosen, search), chosen
    except InputError:
        lim = "MAX_SAMPLES" if max_samples is None else f"{max_samples:,}"
        raise MotionRefused(f"no slower timing of segment(s) "
                            f"{', '.join(str(i + 1) for i in chosen)} passes within "
                            f"{lim} samples", kind="timing", min_time=None) from None
    except OverBudget as exc:
        raise MotionRefused(str(exc), kind="timing", min_time=None) from None


def _offending_segment(robot, request, search) -> int:
    """The segment the first violation asks to slow: the kinematic one's, else the segment
    holding the first torque (or sampled) violation."""
    v = kinematic_violation(robot, request)
    if v is not None:
        return int(v["segment"])
    from robolang.motion.check import _violations
    from robolang.motion.requests import _plan
    from robolang.motion.trajectory import with_dynamics
    traj = with_dynamics(robot, _plan(robot, request))
    found = [f for f in _violations(robot, traj, None)
             if f[2] in ("velocity", "acceleration", "torque")]
    if not found:
        raise InputError("the request passes every timing check; name the segments to choose")
    t_bad = float(traj.t[min(found)[0]])
    cum = np.cumsum(_times(request))
    return int(np.clip(np.searchsorted(cum, t_bad, side="left"), 0, cum.size - 1))


def _one_segment(robot, request, times, i, search):
    if hasattr(request, "points"):
        kin = _joint_kinematic_min(robot, request, times, i)
        if kin is None:
            return None
        lo, top = kin
        if not math.isfinite(top):
            top = math.inf

        def ok(x):
            tt = times.copy()
            tt[i] = x
            if x > top * (1.0 + 1e-12):
                return False, math.inf
            return search.joint_margin(tt, [_segment_window(request, tt, i)])
        best = _bracket_guided(ok, lo)
        if best is None:
            return None
        # the search saw only the samples segment i moves; the others once, at the end
        tt = times.copy()
        for _ in range(3):
            tt[i] = best
            t0, t1 = _segment_window(request, tt, i)
            if t0 <= 0.0 and t1 >= float(tt.sum()):
                return best
            if search.joint_ok(tt, [(0.0, t0 - 0.5 * request.dt),
                                    (t1 + 0.5 * request.dt, float(tt.sum()))],
                               kinematic=False):
                return best
            best = _ms_up(best + GRID)
        return None
    return _one_planned(robot, request, times, i, search)


def _rest_bound(robot, dq, tacc_ends, dt):
    """Speed-bound time of a joint displacement ``dq (n,)``: ``max_j |L·dq|_j/qd_max_j``
    plus the blends at motion ends, at least MIN_SEGMENT_PERIODS·dt."""
    D = np.abs(_rate_map(robot, dq)[0])
    return max(float(np.max(D / np.asarray(robot.qd_max, float))) + tacc_ends,
               MIN_SEGMENT_PERIODS * dt)


def _planned_points(robot, request):
    """Joint points (k+1, n) of a Cartesian / circular request's poses (closed-form IK from q0)."""
    q = [np.asarray(request.q0, dtype=float)]
    for T in request.poses[1:]:
        q.append(np.asarray(robot.ikine(T, q0=q[-1]), dtype=float))
    return np.stack(q)


def _one_planned(robot, request, times, i, search):
    def ok(x):
        tt = times.copy()
        tt[i] = x
        return search.planned_ok(tt)
    lo = max(_rule_min(request, times, i), MIN_SEGMENT_PERIODS * request.dt)
    try:
        P = _planned_points(robot, request)
        if hasattr(request, "time"):
            lo = max(lo, _rest_bound(robot, P[-1] - P[0], 2 * request.tacc, request.dt))
        else:
            lo = max(lo, _rest_bound(robot, P[i + 1] - P[i], request.tacc * _ends(times.size)[i],
                                     request.dt))
    except (InputError, ValueError):
        pass
    return _bracket(ok, lo, lo * 1.25)


def _rule_min(request, times, i) -> float:
    if getattr(request, "blends", None) is not None:
        return float(segment_need(_corners(request, times.size), times.size)[i])
    need = request.tacc * (2.0 + _ends(times.size))
    if times.size == 1:
        need[0] = 4.0 * request.tacc
    return float(need[i])


def _common_factor(robot, request, times, chosen, search):
    """Several free segments: base times from the speed bound and the timing rules, one
    factor λ ≥ 1 on all of them (bracketed), then each rounded up to 1 ms."""
    ends = _ends(times.size)
    if hasattr(request, "points"):
        P = np.asarray(request.points, dtype=float)
    else:
        P = _planned_points(robot, request)
    base = times.copy()
    for i in chosen:
        base[i] = max(_rest_bound(robot, P[i + 1] - P[i], request.tacc * ends[i], request.dt),
                      _rule_min(request, times, i))
    joint = hasattr(request, "points")

    def at(lam):
        tt = times.copy()
        for i in chosen:
            tt[i] = _ms_up(base[i] * lam)
        return tt

    def ok(lam):
        tt = at(lam)
        return search.joint_ok(tt, None) if joint else search.planned_ok(tt)
    lo, hi = 1.0, 1.0
    if not ok(1.0):
        while True:
            hi *= 1.5
            if hi > 64.0:
                raise MotionRefused(f"slowing segments {', '.join(str(i + 1) for i in chosen)} "
                                    f"up to 64x does not pass", kind="timing", min_time=None)
            if ok(hi):
                break
            lo = hi
        while hi - lo > 1e-3 * hi:
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if ok(mid) else (mid, hi)
    return at(hi)
