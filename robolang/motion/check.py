"""Checks before anything moves (docs/motion.md, "Checks"): reach, joint position, velocity, acceleration,
torque and — for Cartesian motions — singularity margins.

A refusal is a :class:`robolang.errors.MotionRefused` naming the *earliest* violation
(time, joint by name, value, limit; the message in degrees / mm, the attributes in SI).
For velocity, acceleration and torque it also gives ``min_time``: the shortest duration of
the motion, time-scaled as a whole (``q(t/s)``: velocity ×1/s, acceleration ×1/s², torque
``rne(q, qd/s, qdd/s²)`` — searched by bisection on s), that passes all three.
:func:`robolang.motion.compute` refines it to the offending segment of a request.
"""

from __future__ import annotations

import math

import numpy as np

from robolang.errors import InputError, MotionRefused

__all__ = ["check", "first_violation", "rest_violation", "default_singular_margin",
           "DEFAULT_MANIPULABILITY", "POS_TOL", "RATE_RTOL"]

#: Yoshikawa manipulability threshold for a robot that names no margins of its own.
DEFAULT_MANIPULABILITY = 1e-3

_ORDER = ("reach", "position", "velocity", "acceleration", "torque", "singularity")
#: Tolerance of the position limits, rad (m for prismatic joints): a target exactly on a
#: limit passes although IK and blends leave it 1e-12 off; far below the printed 0.01°.
POS_TOL = 1e-9
#: Relative tolerance of the speed, acceleration and torque limits.
RATE_RTOL = 1e-9


def default_singular_margin(robot) -> dict[str, float]:
    """The singularity margins :func:`compute` uses for Cartesian motions on ``robot``: the
    robot's own (``robot.singular_margin``: names of ``robot.singularity_margins`` or
    ``"manipulability"`` → threshold), else the manipulability threshold."""
    return dict(getattr(robot, "singular_margin", None)
                or {"manipulability": DEFAULT_MANIPULABILITY})


def _units(robot):
    sigma = np.asarray(getattr(robot, "sigma", np.zeros(robot.n)), dtype=int)
    return sigma


def _fmt(x, prismatic, order):
    """Human units: degrees for revolute joints, mm for prismatic; order 0 pos, 1 vel, 2 acc,
    3 torque."""
    if order == 3:
        return f"{x:.1f} {'N' if prismatic else 'N·m'}"
    suffix = ("", "/s", "/s²")[order]
    if prismatic:
        return f"{x * 1000.0:.1f} mm{suffix}"
    return f"{math.degrees(x):.2f} deg{suffix}"


def _fmt_excess(x, prismatic, order):
    """An amount over a limit: as :func:`_fmt`, but with 3 significant digits when the
    usual precision would round a real excess to zero."""
    text = _fmt(x, prismatic, order)
    shown = x if order == 3 else (x * 1000.0 if prismatic else math.degrees(x))
    if x != 0 and round(abs(shown), 1 if (order == 3 or prismatic) else 2) == 0:
        unit = text.split(" ", 1)[1]
        text = f"{shown:.3g} {unit}"
    return text


def _first(over):
    """First (sample, joint) where the boolean (m, n) array is True, or None."""
    rows = np.nonzero(over.any(axis=1))[0]
    if rows.size == 0:
        return None
    i = int(rows[0])
    return i, int(np.nonzero(over[i])[0][0])


def _torque_ok(robot, traj, s):
    tau = np.asarray(robot.rne(traj.q, traj.qd / s, traj.qdd / (s * s),
                               armature=True, friction=True))
    return bool(np.all(np.abs(tau) <= robot.tau_max))


def _scale_factor(robot, traj):
    """Smallest time factor s ≥ 1 with velocity, acceleration and torque inside the limits,
    or None when no slowing down helps (torque over the limit even at rest)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        sv = np.nanmax(np.abs(limit_rates(robot, traj.qd)) / robot.qd_max, initial=0.0)
        sa = math.sqrt(np.nanmax(np.abs(limit_rates(robot, traj.qdd)) / robot.qdd_max,
                                 initial=0.0))
    s = max(1.0, float(sv), sa)
    if np.all(np.isinf(robot.tau_max)) or _torque_ok(robot, traj, s):
        return s
    hi = 2.0 * s
    while not _torque_ok(robot, traj, hi):
        hi *= 2.0
        if hi > 1e4 * s:
            return None
    lo = s
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if _torque_ok(robot, traj, mid) else (mid, hi)
        if hi - lo < 1e-6 * hi:
            break
    return hi


def limit_map(robot):
    """Linear part ``A (n, n)`` of ``robot.limit_coords`` (affine: identity for most robots,
    the ABB-angle map for the IRB-6), so that velocities and accelerations in the limit
    coordinates are ``qd·Aᵀ``, ``qdd·Aᵀ``.

    Raises
    ------
    InputError
        If ``limit_coords`` is not affine (checked at two points).
    """
    n = robot.n
    L = lambda q: np.asarray(robot.limit_coords(q), dtype=np.float64).reshape(-1, n)
    b = L(np.zeros((1, n)))[0]
    A = (L(np.eye(n)) - b).T
    probe = np.linspace(-1.0, 1.3, n)[None]
    if not np.allclose(L(probe)[0], A @ probe[0] + b, atol=1e-9):
        raise InputError("robot.limit_coords must be affine for the velocity checks")
    return A


def limit_rates(robot, x) -> np.ndarray:
    """Joint rates or accelerations ``(m, n)`` in the coordinates ``qd_max``/``qdd_max``
    apply to: ``robot.limit_rates`` (ABB axis rates for the IRB-6), or the linear part of
    ``robot.limit_coords`` for a robot without it."""
    if hasattr(robot, "limit_rates"):
        return np.asarray(robot.limit_rates(x), dtype=np.float64).reshape(x.shape)
    return x @ limit_map(robot).T


def _violations(robot, traj, singular_margin):
    """Candidate violations ``(first sample over, kind order, kind, joint index or name,
    value, limit)``, at most one per kind; ``value`` is the joint's peak for that kind (the
    worst sample), so ``value − limit`` is the amount."""
    q, out = traj.q, []
    bad = ~np.all(np.isfinite(q), axis=1)
    if bad.any():
        i = int(np.argmax(bad))
        out.append((i, 0, "reach", None, None, None))
        q = np.where(np.isfinite(q), q, 0.0)
    L = np.asarray(robot.limit_coords(q), dtype=np.float64).reshape(q.shape)
    lo, hi = robot.qlim
    f = _first((L < lo - POS_TOL) | (L > hi + POS_TOL))
    if f is not None:
        i, j = f
        excess = np.maximum(lo[j] - L[:, j], L[:, j] - hi[j])
        k = int(np.argmax(excess))               # the peak: how far past the limit it goes
        lim = lo[j] if L[k, j] < lo[j] else hi[j]
        out.append((i, 1, "position", j, float(L[k, j]), float(lim)))
    checks = [("velocity", limit_rates(robot, traj.qd), robot.qd_max),
              ("acceleration", limit_rates(robot, traj.qdd), robot.qdd_max)]
    if traj.tau is not None:
        checks.append(("torque", traj.tau, robot.tau_max))
    for order, (kind, x, lim) in enumerate(checks, start=2):
        f = _first(np.abs(x) > lim * (1.0 + RATE_RTOL))
        if f is not None:
            i, j = f
            k = int(np.argmax(np.abs(x[:, j])))
            out.append((i, order, kind, j, float(x[k, j]), float(lim[j])))
    if singular_margin:
        for name, thr in sorted(singular_margin.items()):
            if name == "manipulability":
                val = np.asarray(robot.manipulability(q)).reshape(-1)
            else:
                val = np.asarray(robot.singularity_margins(q)[name]).reshape(-1)
            below = np.nonzero(val < thr)[0]
            if below.size:
                i = int(below[0])
                out.append((i, 5, "singularity", name, float(val[i]), float(thr)))
    return out


def _message(robot, t, kind, j, value, limit, min_time, *, closed_form=False):
    """The refusal text of a violation starting at time ``t`` (s); ``closed_form``: a peak of
    the continuous motion (no "shortest time" suffix: the caller adds it)."""
    t = float(t)
    sigma = _units(robot)
    if kind == "reach":
        return f"the motion leaves the workspace at t = {t:.3f} s (no joint solution)"
    if kind == "singularity":
        if j == "manipulability":
            return (f"the motion passes a singular configuration at t = {t:.3f} s: "
                    f"manipulability {value:.3g} below the threshold {limit:.3g}")
        shown = (f"{value * 1000.0:.1f} mm", f"{limit * 1000.0:.1f} mm") if j != "elbow" \
            else (f"{math.degrees(value):.2f} deg", f"{math.degrees(limit):.2f} deg")
        return (f"the motion passes within {shown[0]} of the {j} singularity at "
                f"t = {t:.3f} s (margin {shown[1]})")
    name = robot.names[j]
    pris = bool(sigma[j])
    order = {"position": 0, "velocity": 1, "acceleration": 2, "torque": 3}[kind]
    over = abs(value - limit) if kind == "position" else abs(value) - limit
    msg = (f"joint '{name}' {kind} exceeds the limit {_fmt(limit, pris, order)} at "
           f"t = {t:.3f} s, by up to {_fmt_excess(over, pris, order)} "
           f"(peak {_fmt(value, pris, order)})")
    if kind in ("velocity", "acceleration", "torque") and not closed_form:
        if min_time is None:
            msg += "; no slower timing passes (over the limit even at rest)"
        else:
            msg += f"; the shortest time that passes is {min_time:.3f} s"
    return msg


def rest_violation(robot, traj):
    """What any motion joining the trajectory's two rest points in its duration T must reach,
    whatever its samples: per joint (limit coordinates) peak speed ``≥ D/T`` and peak
    acceleration ``≥ 4·D/T²`` (D the distance). Returns ``(kind, joint, bound, limit,
    needed_time)`` for the first bound over its limit, or None.

    The acceleration bound: reaching D/2 by T/2 from rest needs ``a·(T/2)²/2 ≥ D/2``.
    """
    T = traj.duration
    if len(traj) < 1 or T <= 0:
        return None
    ends = np.asarray(robot.limit_coords(traj.q[[0, -1]]), dtype=np.float64).reshape(2, -1)
    D = np.abs(ends[1] - ends[0])
    vmax, amax = np.asarray(robot.qd_max, float), np.asarray(robot.qdd_max, float)
    for kind, bound, lim, need in (("velocity", D / T, vmax, D / vmax),
                                   ("acceleration", 4.0 * D / (T * T), amax,
                                    2.0 * np.sqrt(D / amax))):
        over = np.nonzero(bound > lim * (1.0 + RATE_RTOL))[0]
        if over.size:
            j = int(over[0])
            return kind, j, float(bound[j]), float(lim[j]), float(np.max(need))
    return None


def first_violation(robot, traj, *, singular_margin=None):
    """The earliest violation as ``(sample, kind, joint index or margin name, value, limit)``
    or None; :func:`check` without the message and the ``min_time`` search."""
    if traj.q.shape[1] != robot.n:
        raise InputError(f"trajectory has {traj.q.shape[1]} joints, the robot {robot.n}")
    if singular_margin is not None and not isinstance(singular_margin, dict):
        raise InputError("singular_margin must be a dict of margin name -> threshold or None")
    found = _violations(robot, traj, singular_margin)
    if not found:
        return None
    i, _, kind, j, value, limit = min(found, key=lambda v: (v[0], v[1]))
    return i, kind, j, value, limit


def check(robot, traj, *, singular_margin=None) -> None:
    """Refuse a trajectory that the robot cannot follow.

    Parameters
    ----------
    robot : robolang.robot.Robot
    traj : Trajectory
        Checked for finite (reachable) positions and — all in ``robot.limit_coords`` space
        (ABB angles for the IRB-6, whose speed limits are those of its absolute axes) —
        ``robot.qlim``, ``|qd| ≤ qd_max``, ``|qdd| ≤ qdd_max``; and, when ``traj.tau`` is
        set, the joint torques ``|tau| ≤ tau_max``.
    singular_margin : dict[str, float] or None
        Singularity test (Cartesian motions): names of ``robot.singularity_margins`` or
        ``"manipulability"`` mapped to the smallest allowed value (m / rad / Yoshikawa
        measure). None: no test. :func:`default_singular_margin` gives the defaults.

    Raises
    ------
    MotionRefused
        The earliest violation (ties in the order reach, position, velocity, acceleration,
        torque, singularity): ``time`` when it starts, ``joint``, ``value`` the peak of that
        quantity for that joint (the worst sample; for singularities the first below the
        margin), ``limit``, ``min_time``.
    """
    first = first_violation(robot, traj, singular_margin=singular_margin)
    if first is None:
        rest = rest_violation(robot, traj)
        if rest is None:
            return
        kind, j, bound, limit, need = rest
        pris = bool(_units(robot)[j])
        order = 1 if kind == "velocity" else 2
        need = math.ceil(need * 1000.0 - 1e-6) / 1000.0
        raise MotionRefused(
            f"joint '{robot.names[j]}' {kind} exceeds the limit {_fmt(limit, pris, order)}: "
            f"any motion between these rest points in {traj.duration:.6g} s reaches at least "
            f"{_fmt(bound, pris, order)}; it needs at least {need:.3f} s",
            kind=kind, time=0.0, joint=robot.names[j], value=bound, limit=limit,
            min_time=need)
    i, kind, j, value, limit = first
    min_time = None
    if kind in ("velocity", "acceleration", "torque"):
        s = _scale_factor(robot, traj)
        if s is not None:
            min_time = math.ceil(traj.duration * s * 1000.0 - 1e-6) / 1000.0
    joint = robot.names[j] if isinstance(j, int) else j
    raise MotionRefused(_message(robot, traj.t[i], kind, j, value, limit, min_time),
                        kind=kind, time=float(traj.t[i]), joint=joint, value=value,
                        limit=limit, min_time=min_time)
