"""Cartesian motions: straight lines via Paul's drive transform, circular arcs, and the
inverse kinematics along a path (every sample, or sparse with a measured error).

Blend at a via point (docs/motion.md, "Cartesian via motion")
------------------------------
Relative to the via pose ``B = P_c`` the incoming line ``P_{c−1}·D_c(r)`` has the drive
parameters ``(τ/d_c)·(R_Bᵀ R_{c−1} [x y z]_c, θ_c, φ_c)`` with the fixed axis angle
``ψ_A = ψ_c − φ_c`` (``Ro(−φ)·Ra(α; ψ)·Ro(φ) = Ra(α; ψ − φ)``), and the outgoing line
``B·D_{c+1}(r)`` has ``(τ/d_{c+1})·(x y z θ φ)_{c+1}`` with ``ψ_C = ψ_{c+1}``: both are linear in
time, so the five parameters ``x y z θ φ`` go through Paul's quartic exactly as joint angles do
(:func:`robolang.motion.paul.quartic`) and the lines are reproduced exactly outside the
transitions. ψ moves from ψ_A to ψ_C during the transition with the smooth step
``10h³ − 15h⁴ + 6h⁵`` (zero first and second derivative at both ends) rather than linearly:
a linear ψ makes the angular velocity jump at the transition edges by about ``θ̇·Δψ/2``
whenever the motion turns the approach vector, and docs/motion.md asks for continuous velocity and
acceleration. (ψ_A, θ) and (ψ_A + π, −θ) describe the same rotation; the pair closer to ψ_C
is used.
"""

from __future__ import annotations

import re

import numpy as np

from robolang.errors import InputError, MotionRefused, UnreachableError
from robolang.motion.drive import (check_pose, drive_matrix, drive_params, drive_rows,
                                   rows_to_poses)
from robolang.motion.paul import (check_blends, check_timing, corner_tacc, corner_times,
                                  joint_via, nearest_corner)
from robolang.motion.trajectory import Trajectory, differentiate, sample_times

__all__ = ["cartesian_via", "circular", "via_poses", "arc_poses", "solve_path"]

_EPS = 1e-12


def _wrap(a):
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def _smoothstep5(h):
    return h * h * h * (10.0 + h * (-15.0 + 6.0 * h))


def _corner_rates(P, prm, d):
    """Drive-parameter rates before/after every corner, in the corner's frame.

    Returns Vin, Vout (k+1, 5) and psiA, psiC (k+1,) (see the module notes).
    """
    k = prm.shape[0]
    Vin = np.zeros((k + 1, 5))
    Vout = np.zeros((k + 1, 5))
    psiA = np.zeros(k + 1)
    psiC = np.zeros(k + 1)
    for c in range(k + 1):
        if c > 0:
            p = prm[c - 1]
            Vin[c, :3] = P[c, :3, :3].T @ P[c - 1, :3, :3] @ p[:3] / d[c - 1]
            Vin[c, 3:] = p[3:5] / d[c - 1]
            psiA[c] = p[5] - p[4]
        if c < k:
            Vout[c] = prm[c, :5] / d[c]
            psiC[c] = prm[c, 5]
        turn_in, turn_out = abs(Vin[c, 3]) > _EPS, abs(Vout[c, 3]) > _EPS
        if not turn_in:
            psiA[c] = psiC[c]
        elif not turn_out:
            psiC[c] = psiA[c]
        else:
            if abs(_wrap(psiC[c] - psiA[c])) > 0.5 * np.pi:
                Vin[c, 3] = -Vin[c, 3]
                psiA[c] += np.pi
            psiC[c] = psiA[c] + _wrap(psiC[c] - psiA[c])
    return Vin, Vout, psiA, psiC


#: Samples per chunk of a Cartesian path's evaluation (path poses, IK): a chunk's temporaries
#: (a few dozen ``(chunk,)`` rows) stay in the cache whatever the path's length, so the cost
#: per sample does not grow with it (docs/performance.md, "Trajectory engine").
_PATH_CHUNK = 16384


def via_poses(poses, times, tacc, t, blends=None):
    """Tool poses of a Cartesian via motion at the sample times.

    Parameters
    ----------
    poses : (k+1, 4, 4) array
        Start, via and end poses.
    times : (k,) array
        Segment times, s (timing rule of :mod:`robolang.motion.paul`).
    t : (m,) array
        Sample times.
    blends : (k-1,) array, optional
        Half-width of the transition at every via, s (None: tacc).

    Returns
    -------
    (m, 4, 4) array, exactly ``poses[0]`` and ``poses[-1]`` at the ends.
    """
    return _via_chunks(poses, times, tacc, t, blends)(0, t.size)


def _via_chunks(poses, times, tacc, t, blends):
    """The per-motion part of :func:`via_poses` (corner times, drive parameters and rates),
    and a function ``(a, b) -> (b − a, 4, 4)`` giving the poses of the samples ``t[a:b]``
    (every sample's pose depends on its time alone, so chunks give the same floats as the
    whole path; the first and last sample are ``poses[0]`` and ``poses[-1]`` exactly)."""
    k = times.size
    tc = corner_tacc(tacc, blends, k)
    s = corner_times(times, tc)
    d = np.diff(s)
    prm = np.array([drive_params(poses[i], poses[i + 1]) for i in range(k)])
    Vin, Vout, psiA, psiC = _corner_rates(poses, prm, d)
    # the corners' top rows entry by entry, (3, 4, k+1)
    cols = np.ascontiguousarray(poses[:, :3, :].transpose(1, 2, 0))
    m = t.size

    def poses_of(a, b):
        out = rows_to_poses(_via_rows(t[a:b], s, tc, Vin, Vout, psiA, psiC, cols))
        if a == 0:
            out[0] = poses[0]
        if b == m:
            out[-1] = poses[-1]
        return out

    return poses_of


def _via_rows(t, s, tc, Vin, Vout, psiA, psiC, cols):
    """Top rows ``(3, 4, m)`` of the poses at the sample times ``t (m,)``: the corner's
    pose times Paul's drive transform of the blended parameters."""
    c = nearest_corner(t, s, tc)
    tau = t - s[c]
    ts = tc[c] if isinstance(tc, np.ndarray) else tc
    # Paul's offset (robolang.motion.paul.quartic, its position only) on (5, m) rows
    h = np.clip((tau + ts) / (2.0 * ts), 0.0, 1.0)
    vin = np.take(Vin.T, c, axis=1)
    g = ts * (2.0 - h) * h ** 3 + np.maximum(tau - ts, 0.0)
    off = vin * tau
    off += (np.take(Vout.T, c, axis=1) - vin) * g
    psi = psiA[c] + (psiC[c] - psiA[c]) * _smoothstep5(h)
    D = drive_rows(off, psi)
    # poses[c]·D entry by entry: rotation rows times D's columns, plus the corner's origin
    P = np.take(cols, c, axis=2)
    E = np.empty_like(D)
    tmp = np.empty_like(t)
    for i in range(3):                  # 3 × 4 entries, each an (m,) row
        for j in range(4):
            e = E[i, j]
            np.multiply(P[i, 0], D[0, j], out=e)
            e += np.multiply(P[i, 1], D[1, j], out=tmp)
            e += np.multiply(P[i, 2], D[2, j], out=tmp)
        E[i, 3] += P[i, 3]
    return E


def arc_geometry(p1, p2, p3):
    """Centre, radius, in-plane unit vectors u, w and the swept angle of the circle
    through three points, travelled p1 → p2 → p3.

    ``c = p3 + ((|a|²·b − |b|²·a) × (a × b)) / (2·|a × b|²)`` with ``a = p1 − p3``,
    ``b = p2 − p3``; the normal ``n ∝ (p2 − p1) × (p3 − p1)`` makes the travel
    counter-clockwise, ``u = (p1 − c)/R``, ``w = n × u``.
    """
    a, b = p1 - p3, p2 - p3
    axb = np.cross(a, b)
    den = 2.0 * float(axb @ axb)
    scale = max(float(a @ a), float(b @ b), 1e-300)
    if den <= 1e-18 * scale * scale:
        raise InputError("the three points of a circle must be distinct and not collinear")
    centre = p3 + np.cross((a @ a) * b - (b @ b) * a, axb) / den
    R = float(np.linalg.norm(p1 - centre))
    nrm = np.cross(p2 - p1, p3 - p1)
    nrm /= np.linalg.norm(nrm)
    u = (p1 - centre) / R
    w = np.cross(nrm, u)
    e = p3 - centre
    sweep = float(np.arctan2(e @ w, e @ u) % (2.0 * np.pi))
    return centre, R, u, w, nrm, sweep


def arc_poses(start, via, end, time, tacc, dt):
    """Sample times and tool poses of a circular motion (see :func:`circular`)."""
    p1, p2, p3 = start[:3, 3], via[:3, 3], end[:3, 3]
    centre, R, u, w, _, sweep = arc_geometry(p1, p2, p3)
    prof = joint_via(np.array([[0.0], [sweep]]), [time], tacc=tacc, dt=dt)
    phi = prof.q[:, 0]
    t = prof.t
    out = np.zeros((t.size, 4, 4))
    out[:, :3, 3] = centre + R * (np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * w)
    prm = drive_params(start, end)
    r = phi / sweep
    rot = r[:, None] * np.array([0.0, 0.0, 0.0, prm[3], prm[4]])
    out[:, :3, :3] = start[:3, :3] @ drive_matrix(rot, np.full(t.size, prm[5]))[:, :3, :3]
    out[:, 3, 3] = 1.0
    out[0], out[-1] = start, end
    return t, out


def _ik(robot, poses, q0, **kwargs):
    return np.asarray(robot.ikine(poses, q0=q0, **kwargs),
                      dtype=np.float64).reshape(poses.shape[0], -1)


def _first_unreachable(robot, poses, q0):
    """Index of the first pose whose IK fails (bisection on prefixes of the path)."""
    lo, hi = 0, poses.shape[0]          # prefix poses[:lo] solvable, poses[:hi] not
    while hi - lo > 1:
        mid = (lo + hi) // 2
        try:
            _ik(robot, poses[:mid], q0)
            lo = mid
        except UnreachableError:
            hi = mid
    return hi - 1


def _failed_index(exc, m):
    """The batch index an UnreachableError names (attribute ``index`` or the robot layer's
    "pose i of N" wording), else None."""
    i = getattr(exc, "index", None)
    if i is None:
        found = re.search(r"pose (\d+) of (\d+)", str(exc))
        if found and int(found.group(2)) == m:
            i = int(found.group(1))
    return int(i) if i is not None and 0 <= int(i) < m else None


_PROBE = 50      # samples between probe poses
_CHUNK = 8       # probe poses per IK call


def _probe_reach(robot, poses, q0, t):
    """Cheap reachability test before the full IK (a failing numerical IK is slow).

    Every 50th pose is solved, 8 at a time, warm-started along the path; in the first
    window that fails the first unreachable sample is found by bisection with single-pose
    IK from the last good probe (assuming the path stays out once it has left).
    """
    m = poses.shape[0]
    knots = np.unique(np.concatenate([np.arange(0, m, _PROBE), [m - 1]]))
    start = q0
    for c0 in range(0, knots.size, _CHUNK):
        chunk = knots[c0:c0 + _CHUNK]
        try:
            # probe poses lie _PROBE samples apart: the joint-step bound between
            # neighbouring samples does not apply (the full solve checks continuity)
            start = _ik(robot, poses[chunk], start, max_step=np.inf)[-1]
            continue
        except UnreachableError as exc:
            j = _failed_index(exc, chunk.size)
            if j is None:
                _refuse_reach(robot, poses, q0, t, exc)
            good = start if j == 0 else _ik(robot, poses[chunk[:j]], start)[-1]
            lo = (chunk[j - 1] if j else (knots[c0 - 1] if c0 else -1))
            hi = chunk[j]                    # lo solvable (or before the start), hi not
            while hi - lo > 1:
                mid = (lo + hi) // 2
                try:
                    _ik(robot, poses[mid:mid + 1], good)
                    lo = mid
                except UnreachableError:
                    hi = mid
            _refuse_at(poses, t, int(hi), exc)


def _refuse_at(poses, t, i, exc):
    """Refuse the path at sample ``i`` for the IK's reason (``exc.reason``, docs/robots.md,
    "Inverse kinematics"): a joint limit is ``kind='limit'`` naming the joint, a singularity
    (not reachable continuously from the previous sample) ``kind='singularity'``, anything
    else (no configuration reaches the pose) ``kind='reach'``."""
    x, y, z = poses[i, :3, 3] * 1000.0
    detail = re.sub(r"^(the pose|pose \d+ of \d+) (is out of reach( of [^:]+)?)?"
                    r"( within its joint limits| along the path)?:? ?", "", str(exc))
    where = f"at t = {t[i]:.3f} s: the tool pose at x {x:.1f} y {y:.1f} z {z:.1f} mm"
    reason = getattr(exc, "reason", None)
    if reason == "limit":
        raise MotionRefused(
            f"the path reaches a joint limit {where} needs a joint beyond its limits "
            f"({detail})", kind="limit", time=float(t[i]), joint=getattr(exc, "joint", None),
            value=None, limit=None) from exc
    if reason == "singular":
        raise MotionRefused(
            f"the path passes a singularity {where} is not reached continuously from the "
            f"sample before ({detail})", kind="singularity", time=float(t[i]), joint=None,
            value=None, limit=None) from exc
    raise MotionRefused(
        f"the path leaves the workspace {where} is out of reach ({detail})",
        kind="reach", time=float(t[i]), joint=None, value=None, limit=None) from exc


def _refuse_reach(robot, poses, q0, t, exc):
    i = _failed_index(exc, poses.shape[0])
    if i is None:
        i = _first_unreachable(robot, poses, q0)
    _refuse_at(poses, t, i, exc)


def _spline(x, y, xs):
    """Cubic spline through knots ``(x (K,), y (K, n))`` with zero end slopes (clamped),
    evaluated at ``xs (m,)``; moments from the tridiagonal system, Thomas algorithm."""
    K = x.size
    hk = np.diff(x)
    sl = np.diff(y, axis=0) / hk[:, None]
    a = np.zeros(K)
    b = np.zeros(K)
    cc = np.zeros(K)
    r = np.zeros_like(y)
    b[0], cc[0], r[0] = 2.0 * hk[0], hk[0], 6.0 * sl[0]
    b[-1], a[-1], r[-1] = 2.0 * hk[-1], hk[-1], -6.0 * sl[-1]
    a[1:-1], cc[1:-1] = hk[:-1], hk[1:]
    b[1:-1] = 2.0 * (hk[:-1] + hk[1:])
    r[1:-1] = 6.0 * (sl[1:] - sl[:-1])
    for i in range(1, K):          # forward sweep (a loop over knots, not samples)
        f = a[i] / b[i - 1]
        b[i] -= f * cc[i - 1]
        r[i] -= f * r[i - 1]
    M = np.zeros_like(y)
    M[-1] = r[-1] / b[-1]
    for i in range(K - 2, -1, -1):
        M[i] = (r[i] - cc[i] * M[i + 1]) / b[i]
    j = np.clip(np.searchsorted(x, xs, side="right") - 1, 0, K - 2)
    H = hk[j][:, None]
    A = ((x[j + 1] - xs)[:, None]) / H
    B = 1.0 - A
    return (A * y[j] + B * y[j + 1]
            + ((A ** 3 - A) * M[j] + (B ** 3 - B) * M[j + 1]) * H * H / 6.0)


def solve_path(robot, poses, t, q0, *, ik_step=None, tol=1e-4):
    """Joint positions along a tool path.

    Parameters
    ----------
    poses : (m, 4, 4) array
    t : (m,) array
    q0 : (n,) array
        Start joints; picks the IK branch and must solve ``poses[0]``.
    ik_step : float or None
        None: IK at every sample. Otherwise sparse IK: solve every ``ik_step`` seconds,
        interpolate in joint space (clamped cubic spline, so q, qd, qdd stay continuous),
        measure the tool-position error at every sample and add knots in every interval
        where it exceeds ``tol`` (m) until none does.

    Returns
    -------
    q : (m, n) array

    Raises
    ------
    MotionRefused
        ``kind='reach'`` at the first unreachable sample.
    """
    m = t.size
    if not getattr(robot, "ik_closed_form", False):  # a failing numerical IK is slow
        _probe_reach(robot, poses, q0, t)
    try:
        if ik_step is None or m < 4:
            q = _ik(robot, poses, q0)
        else:
            q = _sparse(robot, poses, t, q0, ik_step, tol)
    except UnreachableError as exc:
        _refuse_reach(robot, poses, q0, t, exc)
    return _check_start(q, q0)


def _check_start(q, q0):
    """``q`` with ``q[0] = q0``, after checking that q0 is the first pose's solution."""
    start_err = np.abs(q[0] - q0).max()
    if start_err > 1e-5:
        raise InputError(
            f"q0 does not solve the start pose on the chosen IK branch (differs by "
            f"{start_err:.3g}); pass the joints the robot is at and its pose")
    q[0] = q0
    return q


def _sparse(robot, poses, t, q0, ik_step, tol):
    m = t.size
    dt = float(t[1] - t[0])
    step = max(int(round(float(ik_step) / dt)), 1)
    knots = np.unique(np.concatenate([np.arange(0, m, step), [m - 1]]))
    target = poses[:, :3, 3]
    while True:
        qk = _ik(robot, poses[knots], q0)
        q = _spline(t[knots], qk, t)
        q[knots] = qk
        err = np.linalg.norm(np.asarray(robot.fkine(q))[:, :3, 3] - target, axis=1)
        bad = np.nonzero(err > tol)[0]
        if bad.size == 0:
            return q
        j = np.unique(np.searchsorted(knots, bad, side="right") - 1)
        lo, hi = knots[j], knots[np.minimum(j + 1, knots.size - 1)]
        mids = (lo + hi) // 2
        new = np.setdiff1d(mids, knots)
        if new.size == 0:            # every offending interval is a single step
            return _ik(robot, poses, q0)
        knots = np.union1d(knots, new)


def _check_q0(robot, q0):
    try:
        q0 = np.array(q0, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise InputError("q0 must be n numbers") from exc
    if q0.shape != (robot.n,) or not np.all(np.isfinite(q0)):
        raise InputError(f"q0 must be {robot.n} finite joint values, got shape {q0.shape}")
    return q0


def _solve_chunked(robot, poses_of, t, q0):
    """:func:`solve_path` with IK at every sample for a robot whose IK is closed form and
    solves every pose on its own (``robot.ik_closed_form``, ``robot.ik_per_pose``): the
    path's poses and their solutions chunk by chunk (:data:`_PATH_CHUNK` samples, from
    ``poses_of(a, b)``), then the robot's continuity step (``robot.ik_unwrap``) over the
    whole path if a step between neighbouring samples (``q0`` first) reaches π, the one case
    where it changes anything. The same floats as solving the whole path at once; None if a
    chunk fails (the caller then solves the whole path, which finds and reports the first
    failing sample as before).

    Returns
    -------
    q : (m, n) array or None
    """
    m = t.size
    q = np.empty((m, robot.n))
    prev, jump = q0, False
    try:
        for a in range(0, m, _PATH_CHUNK):
            b = min(a + _PATH_CHUNK, m)
            qc = q[a:b]
            qc[...] = _ik(robot, poses_of(a, b), q0, continuous=False)
            # NaN counts as a jump, as in the robot's own test
            jump = (jump or not np.abs(qc[0] - prev).max() < np.pi
                    or not np.abs(np.diff(qc, axis=0)).max(initial=0.0) < np.pi)
            prev = qc[-1]
    except (UnreachableError, InputError):
        return None
    if jump:
        q = np.array(robot.ik_unwrap(q0, q), dtype=np.float64)
    return _check_start(q, q0)


def _finish(robot, t, poses_of, q0, ik_step, tol):
    """IK along the path whose poses of samples ``a..b−1`` are ``poses_of(a, b)``, then the
    differences: in chunks when the robot's IK allows (:func:`_solve_chunked`), else over
    the whole path (:func:`solve_path`)."""
    q = None
    if ((ik_step is None or t.size < 4) and getattr(robot, "ik_closed_form", False)
            and getattr(robot, "ik_per_pose", False)):
        q = _solve_chunked(robot, poses_of, t, q0)
    if q is None:
        q = solve_path(robot, poses_of(0, t.size), t, q0, ik_step=ik_step, tol=tol)
    qd, qdd = differentiate(t, q)
    return Trajectory(t, q, qd, qdd, None, None)


def cartesian_via(robot, poses, times, *, q0, tacc=0.2, dt=0.001, tol=1e-4,
                  ik_step=None, blends=None) -> Trajectory:
    """Straight lines in space between tool poses, blended at the vias (docs/motion.md).

    Parameters
    ----------
    robot : robolang.robot.Robot
    poses : (k+1, 4, 4) array
        ``poses[0]`` is the start pose (the pose at ``q0``), then vias and the end.
    times : (k,) array
        Segment times, s, with the timing rule of :func:`robolang.motion.joint_via`.
    q0 : (n,) array
        Start joints; pick the IK branch.
    tacc, dt : float
        Transition half-width and sample time, s.
    tol : float
        Tool-position error allowed by sparse IK, m (only with ``ik_step``).
    ik_step : float or None
        Sparse IK step, s (None: IK at every sample).
    blends : (k-1,) array, optional
        Half-width of the transition at every via, s (None: tacc at every via; the start
        and the stop keep tacc).

    Returns
    -------
    Trajectory
        q from IK, qd and qdd by differences of q (:func:`differentiate`); tau, T None
        (see :func:`robolang.motion.with_dynamics`).
    """
    times, tacc, dt = check_timing(times, tacc, dt)
    P = check_pose(poses, "poses", batch=True)
    if P.shape[0] != times.size + 1:
        raise InputError(f"need {times.size + 1} poses for {times.size} segment times, "
                         f"got {P.shape[0]}")
    q0 = _check_q0(robot, q0)
    _check_ik_opts(tol, ik_step)
    blends = check_blends(blends, times.size)
    t = sample_times(float(times.sum()), dt)
    return _finish(robot, t, _via_chunks(P, times, tacc, t, blends), q0, ik_step, tol)


def circular(robot, start, via, end, time, *, q0, tacc=0.2, dt=0.001, tol=1e-4,
             ik_step=None) -> Trajectory:
    """A circular arc in space through three points.

    The tool centre runs on the circle through the positions of ``start``, ``via`` and
    ``end`` (in that order); the arc angle follows Paul's rest-to-rest profile
    (:func:`joint_via` on one coordinate: quartic ramps in ``[0, 2·tacc]`` and
    ``[time − 2·tacc, time]``, constant speed between, continuous acceleration); the
    orientation is blended from ``start`` to ``end`` with the rotation part of the drive
    transform at ``r = swept angle / total angle`` (the via orientation is not used).

    Parameters
    ----------
    start, via, end : (4, 4) arrays
    time : float
        Duration, s.
    q0 : (n,) array
        Start joints.

    Returns
    -------
    Trajectory
    """
    _, tacc, dt = check_timing([time], tacc, dt, name="time")
    S = check_pose(start, "start")
    V = check_pose(via, "via")
    E = check_pose(end, "end")
    q0 = _check_q0(robot, q0)
    _check_ik_opts(tol, ik_step)
    t, poses = arc_poses(S, V, E, float(time), tacc, dt)
    return _finish(robot, t, lambda a, b: poses[a:b], q0, ik_step, tol)


def _check_ik_opts(tol, ik_step):
    if not np.isfinite(tol) or tol <= 0:
        raise InputError(f"tol must be finite and positive, got {tol}")
    if ik_step is not None and (not np.isfinite(ik_step) or ik_step <= 0):
        raise InputError(f"ik_step must be None or positive, got {ik_step}")
