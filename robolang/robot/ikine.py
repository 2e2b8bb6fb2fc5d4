"""Numerical inverse kinematics for any robot: damped Gauss–Newton along a path, batched.

The step is Levenberg–Marquardt with Sugihara's error-dependent damping
(T. Sugihara, "Solvability-unconcerned inverse kinematics by the
Levenberg–Marquardt method", IEEE T-RO 27(5), 2011), in its minimum-norm form so that a
redundant arm (the Panda's 7 joints) moves no more than the pose asks::

    Δq = Jᵀ·(J·Jᵀ + λ·I)⁻¹·e,     λ = ½‖e‖² + λ₀,     e = [p* − p ; log(R*·Rᵀ)]

(``(JᵀJ + λI)⁻¹Jᵀe`` for arms with fewer than six joints). λ vanishes with the error, so
near a solution the iteration is Gauss–Newton and converges quadratically.

A batch is a path (docs/robots.md, "Inverse kinematics"). Its first pose is solved from
``q0`` (with restarts from other guesses before it is called unreachable). The rest is solved
coarse to fine: every :data:`COARSE`-th pose first, recursively, down to at most
:data:`TRACK_MAX` poses that are *tracked* in order; then all the other poses of a level at
once, each from the quintic interpolation (in the pose index) of its coarse neighbours'
solutions, which along a sampled path is within one Newton step of the solution.

Tracking works in chunks: every pose of a chunk starts from the first-order prediction
``q_prev + J(q_prev)⁺·e(pose, q_prev)`` off the previous solution (one Jacobian and one
factorisation for the chunk) and all poses of the chunk iterate together, vectorised
(:class:`robolang.robot.chain.SerialChain`). A chunk whose poses all converge within
:data:`CHUNK_ITER` iterations with joint steps under the bound is accepted and the next one is
twice as long (up to :data:`CHUNK_MAX`); otherwise the converged prefix is kept and the rest
retried in shorter chunks, down to one pose. A fine pose that fails (no convergence, or a
jump) hands the rest of its level to the tracker, so the first failing pose is found in path
order. Joint limits are enforced on every step (:func:`_clamped_step`). Each solution is thus
connected to its predecessor (no 2π jumps, no branch flips); a pose that still fails on its
own is refused with its index and the reason (``"unreachable"``, ``"limit"``,
``"singular"``).

A step whose Taylor bound on the new error is already under the tolerance ends the pose's
iteration without another evaluation (:func:`_newton`).
"""

from __future__ import annotations

import numpy as np

from ..errors import UnreachableError
from ._arrays import batch_poses, batch_vectors
from .dh import rotation_log

#: Random restarts (besides zeros and mid-limits) before a first pose is called unreachable
#: (all iterate together, as one batch).
N_RESTARTS = 100
#: Damping floor λ₀ (m², rad²-like): keeps the step defined at a singularity.
LAMBDA0 = 1e-12
#: Damping below which a six-joint step is plain Newton (rad²-like; ½‖e‖² at ‖e‖ ≈ 1e-5).
UNDAMPED = 1e-10
#: Largest plain Newton step (rad or m) taken as it is; larger ones are damped.
UNDAMPED_STEP = 1e-2
#: Newton iterations a chunk may take before it is split.
CHUNK_ITER = 8
#: Coarse-to-fine: every COARSE-th pose of a long path is solved first, recursively down
#: to at most TRACK_MAX poses, which are tracked sequentially.
COARSE = 8
TRACK_MAX = 16
#: Nodes of the Lagrange interpolation that gives a fine pose its guess (6: quintic).
INTERP_NODES = 6
#: Newton iterations a fine pose may take from its interpolated guess.
FINE_ITER = 4
#: Fine poses iterated together (larger batches fall out of the CPU cache).
FINE_BLOCK = 512
#: First and longest chunk (poses).
CHUNK_FIRST, CHUNK_MAX = 16, 256
#: Default largest joint step between consecutive poses of a path (rad or m).
MAX_STEP = 0.5
#: σ_min(J) below which an unconverged pose counts as singular rather than out of reach.
SINGULAR_SIGMA = 1e-5


def pose_error(T_goal: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Twist-like error ``[p* − p ; log(R*·Rᵀ)]`` in the world frame, ``(N, 6)``."""
    return _error(T_goal[:, :3, :3], T_goal[:, :3, 3], T[:, :3, :3], T[:, :3, 3])


def _error(Rg, pg, R, p):
    """``[p* − p ; log(R*·Rᵀ)]``, ``(K, 6)``: the rotation vector from ``w = vee(dR − dRᵀ)``
    (= 2·sin θ·axis) and ``tr dR − 1`` (= 2·cos θ); near θ = π by :func:`rotation_log`."""
    dR = Rg @ np.swapaxes(R, 1, 2)
    e = np.empty((dR.shape[0], 6))
    np.subtract(pg, p, out=e[:, :3])
    e[:, 3] = dR[:, 2, 1] - dR[:, 1, 2]
    e[:, 4] = dR[:, 0, 2] - dR[:, 2, 0]
    e[:, 5] = dR[:, 1, 0] - dR[:, 0, 1]
    s = np.sqrt(np.einsum("ij,ij->i", e[:, 3:], e[:, 3:]))        # 2·sin θ
    c = dR[:, 0, 0] + dR[:, 1, 1] + dR[:, 2, 2] - 1.0               # 2·cos θ
    scale = np.divide(np.arctan2(s, c), s, out=np.full(s.shape, 0.5), where=s > 1e-12)
    e[:, 3:] *= scale[:, None]
    far = c < -1.99                                                 # θ within ~6° of π
    if far.any():
        e[far, 3:] = rotation_log(dR[far])
    return e


def _step(J: np.ndarray, e: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """Damped least-squares steps for a batch: ``J (K, 6, n)``, ``e (K, 6)``, ``λ (K,)``.

    With six joints and every λ below :data:`UNDAMPED` the step is Newton's ``J⁻¹·e``
    (one 6×6 solve, no ``J·Jᵀ``); the certificate in :func:`_newton` checks it either way,
    and a singular ``J`` falls back to the damped form.
    """
    n = J.shape[2]
    if n == 6 and lam.max() < UNDAMPED:
        try:
            d = np.linalg.solve(J, e[:, :, None])[:, :, 0]
            big = np.abs(d).max(axis=1) > UNDAMPED_STEP     # near a singularity: damp those
            if big.any():
                d[big] = _step(J[big], e[big], lam[big] + UNDAMPED)
            return d
        except np.linalg.LinAlgError:
            pass
    Jt = np.swapaxes(J, 1, 2)
    if n >= 6:
        A = J @ Jt
        A[:, range(6), range(6)] += lam[:, None]
        return (Jt @ np.linalg.solve(A, e[:, :, None]))[:, :, 0]
    A = Jt @ J
    A[:, range(n), range(n)] += lam[:, None]
    return np.linalg.solve(A, (Jt @ e[:, :, None]))[:, :, 0]


def _clamped_step(J, e, lam, q, lo, hi) -> np.ndarray:
    """``q + Δq`` inside the box: a joint the step would push out of its limits stops at the
    limit, and the others are solved again for what that leaves of the error (its Jacobian
    column removed) — so a redundant arm reaches around a limit instead of stalling on it."""
    raw = q + _step(J, e, lam)
    qn = np.clip(raw, lo, hi)
    hit = raw != qn
    rows = np.flatnonzero(hit.any(axis=1))
    if rows.size:
        h = hit[rows]
        fixed = np.where(h, qn[rows] - q[rows], 0.0)              # the limited joints' moves
        Jr = J[rows] * ~h[:, None, :]
        er = e[rows] - (J[rows] @ fixed[:, :, None])[:, :, 0]
        free = _step(Jr, er, lam[rows] + LAMBDA0)
        qn[rows] = np.clip(q[rows] + fixed + np.where(h, 0.0, free), lo, hi)
    return qn


def _newton(chain, Rg, pg, q, lo, hi, *, tol, iters, second=None):
    """Damped Gauss–Newton on a batch from the guesses ``q (K, n)`` (clamped to ``lo, hi``).

    Poses leave the batch as they converge; the Jacobian is evaluated only for those left.
    ``second`` is the certificate's bound ρ + 1 (default the chain's, for revolute joints;
    :func:`_second_order` adds the prismatic joints' travel).
    Returns ``(q, converged (K,), position error (K,), orientation error (K,))``.
    """
    second = chain.second_order if second is None else second
    q = np.clip(q, lo, hi)
    K = q.shape[0]
    ep = np.full(K, np.inf)
    er = np.full(K, np.inf)
    active = None                       # all poses (no copies until some converge)
    qa, Rga, pga = q, Rg, pg
    for it in range(iters + 1):
        R, p, frames = chain.fk(qa)
        e = _error(Rga, pga, R, p)
        epa = np.sqrt(np.einsum("ij,ij->i", e[:, :3], e[:, :3]))
        era = np.sqrt(np.einsum("ij,ij->i", e[:, 3:], e[:, 3:]))
        if active is None:
            ep, er = epa, era
        else:
            ep[active], er[active] = epa, era
        left = (epa >= tol) | (era >= tol)
        if it == iters or not left.any():
            break
        if not left.all():
            sel = np.flatnonzero(left)
            if active is None:
                ep, er = epa.copy(), era.copy()
            active = sel if active is None else active[sel]
            qa, e, p, Rga, pga = qa[sel], e[sel], p[sel], Rga[sel], pga[sel]
            epa, era = epa[sel], era[sel]
            frames = chain.select(frames, sel)
        J = chain.jacobian(frames, p)
        e2 = epa ** 2 + era ** 2
        lam = 0.5 * e2 + LAMBDA0
        qn = _clamped_step(J, e, lam, qa, lo, hi)
        # Certified convergence (Taylor's theorem, docs/robots.md "Inverse kinematics"):
        # with the step d taken and r = e − J·d the residual of the linear model, the new
        # errors are at most |r_p| + (ρ+1)·|d|₁² (position) and |r_R| + 2|d|₁² + 2|e|·|d|₁
        # (orientation) — ρ bounds every joint-to-tool distance, joint axes are unit
        # vectors. A pose whose bounds are under tol is done without another evaluation.
        d = qn - qa
        r = e - (J @ d[:, :, None])[:, :, 0]
        d1 = np.abs(d).sum(axis=1)
        bp = np.sqrt(np.einsum("ij,ij->i", r[:, :3], r[:, :3])) + second * d1 ** 2
        br = (np.sqrt(np.einsum("ij,ij->i", r[:, 3:], r[:, 3:])) + 2.0 * d1 ** 2
              + 2.0 * np.sqrt(e2) * d1)
        if active is None:
            q = qn
            ep, er = bp.copy(), br.copy()
            act = np.arange(K)
        else:
            q[active] = qn
            ep[active], er[active] = bp, br
            act = active
        open_ = (bp >= tol) | (br >= tol)
        if not open_.any():
            break
        if open_.all():
            qa = qn
            continue
        sel = np.flatnonzero(open_)
        active = act[sel]
        qa, Rga, pga = qn[sel], Rga[sel], pga[sel]
    return q, (ep < tol) & (er < tol), ep, er


def _second_order(robot, chain) -> float:
    """ρ + 1 of the certificate: the chain's link offsets plus the largest travel of each
    prismatic joint (its extension lengthens the joint-to-tool distances); inf (no
    certificate) when a prismatic joint has no finite limit."""
    pr = robot.sigma == 1
    if not pr.any():
        return chain.second_order
    travel = np.maximum(np.abs(robot.qlim[0][pr]), np.abs(robot.qlim[1][pr]))
    return float(chain.second_order + travel.sum())


def _wrap_near(q: np.ndarray, ref: np.ndarray, rev: np.ndarray, lo, hi) -> np.ndarray:
    """Shift revolute angles by multiples of 2π to lie nearest ``ref``; where that leaves
    the limits, the next shift (±2π) inside them, else the value unshifted."""
    d = q - ref
    w = ref + np.where(rev, (d + np.pi) % (2 * np.pi) - np.pi, d)
    out = np.where((q >= lo) & (q <= hi), q, w)
    for shift in (2 * np.pi, -2 * np.pi, 0.0):
        c = w + np.where(rev, shift, 0.0)
        out = np.where((c >= lo) & (c <= hi), c, out)
    return out


def _default_q0(robot) -> np.ndarray:
    """The robot's home pose where it has one, else the middle of its joint box (or 0)."""
    if hasattr(robot, "home"):
        return np.asarray(robot.home(), dtype=float)
    lo, hi = _box(robot)
    return np.where(np.isfinite(lo) & np.isfinite(hi), 0.5 * (lo + hi), 0.0)


def _box(robot) -> tuple[np.ndarray, np.ndarray]:
    """The joint-value box IK clamps to: :attr:`qlim` where the limits are on the joint
    values (``robot.qlim_on_joints``), else none (the IRB-6's limits are on ABB angles)."""
    if not getattr(robot, "qlim_on_joints", True):
        return np.full(robot.n, -np.inf), np.full(robot.n, np.inf)
    return robot.qlim[0], robot.qlim[1]


def ikine_path(robot, T, q0=None, *, tol: float = 1e-10, max_iter: int = 100,
               max_step: float = MAX_STEP) -> np.ndarray:
    """Numerical IK of one pose or a path of poses (see the module docstring).

    Parameters
    ----------
    robot : Robot
        Any robot with a kinematic chain (``robot.kinematic_chain()``).
    T : array_like, shape (4, 4) or (N, 4, 4)
        Tool poses in the world frame; a batch is a path, solved in order.
    q0 : array_like, shape (n,), optional
        Start guess for the first pose (default: the middle of the limits).
    tol : float
        Convergence threshold, applied separately to the position error (m) and the
        orientation error (rad): ``‖p* − p‖ < tol`` and ``‖log(R*·Rᵀ)‖ < tol``.
    max_iter : int
        Iterations allowed for a pose solved on its own (the first one, or a retried one).
    max_step : float
        Largest joint step between consecutive poses of the path (rad or m); a larger one
        means the path passes a singularity (or would flip branch) and is refused.

    Returns
    -------
    q : ndarray, shape (n,) or (N, n)
        Inside the joint limits, each sample next to its predecessor.

    Raises
    ------
    UnreachableError
        With ``index`` (the first pose that fails, None for a single pose), ``reason``
        (``"unreachable"``, ``"limit"`` or ``"singular"``) and ``joint`` (for a limit).
    """
    Tb, single = batch_poses(T)
    N = Tb.shape[0]
    q0 = _default_q0(robot) if q0 is None else batch_vectors(q0, robot.n, "q0")[0][0]
    chain = robot.kinematic_chain()
    lo, hi = _box(robot)
    rev = robot.sigma == 0
    Rg, pg = Tb[:, :3, :3], Tb[:, :3, 3]
    ctx = _Context(robot, chain, Rg, pg, lo, hi, rev, tol, max_iter, max_step, N, single)

    q = np.empty((N, robot.n))
    q[0] = ctx.first(q0)
    if N > 1:
        q[1:] = _solve(ctx, np.arange(1, N), q[0], 0)
    return q[0] if single else q


def _solve(ctx, idx: np.ndarray, prev: np.ndarray, t_prev: int) -> np.ndarray:
    """Solutions ``(len(idx), n)`` of the path poses ``idx`` (ascending), continuing from
    ``prev``, the solution of pose ``t_prev``.

    Long paths are solved coarse to fine: every :data:`COARSE`-th pose first (recursively),
    then all the others at once, each from the quintic interpolation (in the pose index)
    of its coarse neighbours' solutions — close enough for one or two Newton steps. A fine pose
    that does not converge, or leaves its guess or its neighbour by more than the continuity
    bound, hands the rest of the path to the sequential tracker.
    """
    m = idx.size
    if m <= TRACK_MAX:
        return _track(ctx, idx, prev, ctx.max_step * _spacing(idx, t_prev))
    sel = np.unique(np.append(np.arange(COARSE - 1, m, COARSE), m - 1))
    try:
        qc = _solve(ctx, idx[sel], prev, t_prev)
    except UnreachableError:   # find the first failing pose itself, in path order
        return _track(ctx, idx, prev, ctx.max_step * _spacing(idx, t_prev))
    fine = np.ones(m, dtype=bool)
    fine[sel] = False
    nodes_t = np.concatenate([[t_prev], idx[sel]]).astype(float)
    nodes_q = np.vstack([prev[None], qc])
    guess = _interpolate(nodes_t, nodes_q, idx[fine].astype(float))
    f = idx[fine]
    qf = np.empty_like(guess)
    ok = np.empty(f.size, dtype=bool)
    for b in range(0, f.size, FINE_BLOCK):   # blocks that stay in the cache
        s = slice(b, b + FINE_BLOCK)
        qf[s], ok[s], _, _ = _newton(ctx.chain, ctx.Rg[f[s]], ctx.pg[f[s]], guess[s], ctx.lo,
                                     ctx.hi, tol=ctx.tol, iters=FINE_ITER, second=ctx.second)
    q = np.empty((m, prev.size))
    q[sel], q[fine] = qc, qf
    good = np.ones(m, dtype=bool)
    good[fine] = ok & (np.abs(qf - guess).max(axis=1) <= ctx.max_step)
    bound = ctx.max_step * _spacing(idx, t_prev)
    steps = np.abs(np.diff(np.vstack([prev[None], q]), axis=0)).max(axis=1)
    good &= steps <= bound
    if not good.all():
        b = int(np.argmin(good))
        start = prev if b == 0 else q[b - 1]
        t0 = t_prev if b == 0 else int(idx[b - 1])
        q[b:] = _track(ctx, idx[b:], start, ctx.max_step * _spacing(idx[b:], t0))
    return q


def _spacing(idx: np.ndarray, t_prev: int) -> np.ndarray:
    """Index distance of each pose from its predecessor on this level, ``(len(idx),)``."""
    return np.diff(np.concatenate([[t_prev], idx]))


def _interpolate(nodes_t: np.ndarray, nodes_q: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Lagrange interpolation (quintic) through the :data:`INTERP_NODES` nodes around each
    ``t`` (fewer if there are fewer nodes): ``nodes_t (M,)`` ascending, ``nodes_q (M, n)``,
    ``t (F,)`` → ``(F, n)``."""
    M = nodes_t.size
    k = min(INTERP_NODES, M)
    seg = np.searchsorted(nodes_t, t)                     # nodes_t[seg-1] < t <= nodes_t[seg]
    base = np.clip(seg - k // 2, 0, M - k)
    ids = base[:, None] + np.arange(k)                    # (F, k)
    tk = nodes_t[ids]
    w = np.ones((t.size, k))
    for j in range(k):
        for i in range(k):
            if i != j:
                w[:, j] *= (t - tk[:, i]) / (tk[:, j] - tk[:, i])
    return np.einsum("fk,fkn->fn", w, nodes_q[ids])


def _track(ctx, idx: np.ndarray, prev: np.ndarray, bound: np.ndarray) -> np.ndarray:
    """Sequential chunked tracking of the poses ``idx`` from ``prev`` (module docstring);
    ``bound (len(idx),)`` is each pose's largest joint step from its predecessor."""
    chain, lo, hi = ctx.chain, ctx.lo, ctx.hi
    m = idx.size
    q = np.empty((m, prev.size))
    i, K = 0, CHUNK_FIRST
    while i < m:
        k = min(K, m - i)
        ids = idx[i:i + k]
        Rg, pg = ctx.Rg[ids], ctx.pg[ids]
        R, p, J = chain.fk_jac(prev[None])
        e = _error(Rg, pg, np.broadcast_to(R, (k, 3, 3)), np.broadcast_to(p, (k, 3)))
        guess = prev + _predict(J[0], e)
        qc, ok, _, _ = _newton(chain, Rg, pg, guess, lo, hi, tol=ctx.tol, iters=CHUNK_ITER,
                               second=ctx.second)
        steps = np.abs(np.diff(np.vstack([prev[None], qc]), axis=0)).max(axis=1)
        good = ok & (steps <= bound[i:i + k])
        j = k if good.all() else int(np.argmin(good))
        if j:
            q[i:i + j] = qc[:j]
            i += j
            prev = q[i - 1]
        if j == k:
            K = min(2 * K, CHUNK_MAX)
        elif k > 1:
            K = max(1, min(j, k // 4))
        else:
            q[i] = prev = ctx.alone(int(ids[0]), prev, float(bound[i]))
            i += 1
    return q


def _predict(J: np.ndarray, e: np.ndarray) -> np.ndarray:
    """First-order steps ``J⁺·e_k`` for many errors ``e (k, 6)`` about one Jacobian ``(6, n)``."""
    n = J.shape[1]
    lam = LAMBDA0 + 1e-9
    if n >= 6:
        A = J @ J.T + lam * np.eye(6)
        return (J.T @ np.linalg.solve(A, e.T)).T
    A = J.T @ J + lam * np.eye(n)
    return np.linalg.solve(A, J.T @ e.T).T


class _Context:
    """What solving a pose on its own needs, and the refusal when it fails."""

    def __init__(self, robot, chain, Rg, pg, lo, hi, rev, tol, max_iter, max_step, N, single):
        self.robot, self.chain, self.Rg, self.pg = robot, chain, Rg, pg
        self.lo, self.hi, self.rev = lo, hi, rev
        self.tol, self.max_iter, self.max_step = tol, max_iter, max_step
        self.N, self.single = N, single
        self.second = _second_order(robot, chain)

    def _solve(self, i, starts, lo, hi):
        k = starts.shape[0]
        Rg = np.broadcast_to(self.Rg[i], (k, 3, 3))
        pg = np.broadcast_to(self.pg[i], (k, 3))
        return _newton(self.chain, Rg, pg, starts, lo, hi, tol=self.tol, iters=self.max_iter,
                       second=self.second)

    def first(self, q0: np.ndarray) -> np.ndarray:
        """Pose 0 from ``q0``, then from restarts; wrapped next to ``q0``."""
        q, ok, _, _ = self._solve(0, q0[None], self.lo, self.hi)
        if ok[0]:
            return _wrap_near(q[0], q0, self.rev, self.lo, self.hi)
        guesses = _restarts(self.robot, q0)
        if guesses.size:   # clamped to the box, and free (accepted if it ends inside)
            for lo, hi in ((self.lo, self.hi), (-np.inf, np.inf)):
                q, ok, _, _ = self._solve(0, guesses, lo, hi)
                q = _wrap_near(q, q0, self.rev, self.lo, self.hi)
                ok &= np.all((q >= self.lo) & (q <= self.hi), axis=1)
                if ok.any():
                    return q[int(np.argmax(ok))]
        return self.diagnose(0, q0, np.vstack([q0[None], guesses]), check_step=False)

    def alone(self, i: int, prev: np.ndarray, bound: float) -> np.ndarray:
        """Pose ``i`` from its predecessor's solution with the full iteration budget;
        ``bound`` is the largest joint step allowed from ``prev``."""
        q, ok, _, _ = self._solve(i, prev[None], self.lo, self.hi)
        if ok[0] and np.abs(q[0] - prev).max() <= bound:
            return q[0]
        return self.diagnose(i, prev, prev[None], check_step=True, bound=bound)

    def diagnose(self, i, ref, starts, *, check_step, bound=None) -> np.ndarray:
        """Pose ``i`` failed inside the box: solve it without the box to find why and raise
        :class:`UnreachableError` — or return that solution if it is inside the limits
        after all (the box only stopped an intermediate iterate)."""
        robot = self.robot
        inf = np.full(robot.n, np.inf)
        q, ok, ep, er = self._solve(i, starts, -inf, inf)       # without the limits
        where = "the pose" if self.single else f"pose {i} of {self.N}"
        index = None if self.single else i
        if ok.any():
            k = int(np.argmax(ok))
            qi = _wrap_near(q[k], ref, self.rev, -inf, inf)
            out = (qi < self.lo - 1e-12) | (qi > self.hi + 1e-12)
            if out.any():
                j = int(np.argmax(out))
                unit = "m" if robot.sigma[j] else "rad"
                raise UnreachableError(
                    f"{where} is out of reach of {robot.name} within its joint limits: joint "
                    f"{robot.names[j]} would need {qi[j]:.4f} {unit}, limits "
                    f"[{self.lo[j]:.4f}, {self.hi[j]:.4f}] {unit}",
                    index=index, reason="limit", joint=robot.names[j])
            step = np.abs(qi - ref).max()
            if check_step and step > bound:
                raise UnreachableError(
                    f"{where} is out of reach of {robot.name} along the path: it needs a "
                    f"joint step of {step:.3f} > {bound:g} before pose {i} (the path passes a "
                    f"singularity or jumps)", index=index, reason="singular")
            return qi
        if check_step:   # reachable elsewhere, but not continuously from the previous pose?
            g = _restarts(robot, ref)
            qg, okg, _, _ = self._solve(i, g, self.lo, self.hi)
            if okg.any():
                step = np.abs(qg[int(np.argmax(okg))] - ref).max()
                raise UnreachableError(
                    f"{where} is out of reach of {robot.name} along the path: the pose is "
                    f"reachable only on another branch (a joint {step:.3f} away), the path "
                    f"passes a singularity before pose {i}", index=index, reason="singular")
        k = int(np.argmin(ep + er))
        J = self.chain.fk_jac(q[k][None])[2][0]
        sigma = np.linalg.svd(J, compute_uv=False)[-1] if robot.n >= 6 else \
            np.linalg.svd(J, compute_uv=False)[robot.n - 1]
        reason = "singular" if sigma < SINGULAR_SIGMA and ep[k] < 1e-3 else "unreachable"
        detail = " (at a singularity)" if reason == "singular" else ""
        raise UnreachableError(
            f"{where} is out of reach of {robot.name}{detail}: best position error "
            f"{ep[k] * 1000:.3f} mm, orientation error {np.degrees(er[k]):.3f} deg after "
            f"{self.max_iter} iterations", index=index, reason=reason)


def _restarts(robot, q0, k: int = N_RESTARTS) -> np.ndarray:
    """Other initial guesses for a pose that failed from ``q0``: zeros, the middle of the
    limits and ``k`` seeded random configurations inside them (deterministic)."""
    lo, hi = _box(robot)
    lo = np.where(np.isfinite(lo), lo, -np.pi)
    hi = np.where(np.isfinite(hi), hi, np.pi)
    rng = np.random.default_rng(20240611)
    guesses = np.vstack([np.zeros(robot.n), 0.5 * (lo + hi), rng.uniform(lo, hi, (k, robot.n))])
    return guesses[np.any(np.abs(guesses - q0) > 1e-12, axis=1)]


def ikine_dls(robot, T, q0=None, *, tol: float = 1e-10, max_iter: int = 100,
              max_step: float = MAX_STEP) -> np.ndarray:
    """Numerical inverse kinematics by damped least squares (:func:`ikine_path`)."""
    return ikine_path(robot, T, q0, tol=tol, max_iter=max_iter, max_step=max_step)
