"""Inverse dynamics of a whole batch as a straight-line program generated from the model.

Pinocchio's RNEA costs ≈ 0.6 µs per sample here, one sample after another
(docs/performance.md, "Trajectory engine"). The same recursive Newton–Euler equations,
traced once per model on symbolic values, give a list of elementwise operations on
``(N,)`` rows of samples: every product with a zero parameter, every multiplication by
±1 and every sum with 0 is folded away while tracing (a DH or URDF model is full of
them: axis-aligned joints, centres of mass on one axis, diagonal inertias) and every
repeated operation on the same operands is computed once. The program runs over chunks
of samples with a fixed set of reused buffers (no temporaries per operation).

Supported: a kinematic tree of axis-aligned revolute and prismatic joints (Pinocchio's
``JointModelR{X,Y,Z}`` and ``JointModelP{X,Y,Z}``), any placements, inertias and gravity —
the model Pinocchio itself runs (:func:`robolang.robot.dynamics.build_model`). Anything
else has no program and keeps Pinocchio. The equations, in the frame of joint i with
``R, p`` its placement in its parent's frame composed with the joint motion, ``z`` the
joint axis and ``a₀ = −g``:

    ω_i = Rᵀω_p + z·q̇,  ω̇_i = Rᵀω̇_p + z·q̈ + (Rᵀω_p) × z·q̇      (revolute)
    a_i = Rᵀ(a_p + ω̇_p × p + ω_p × (ω_p × p))  [+ z·q̈ + 2·ω_i × z·q̇, prismatic]
    F_i = m·(a_i + ω̇_i × c + ω_i × (ω_i × c)),  N_i = I_c·ω̇_i + ω_i × (I_c·ω_i)
    f_i = F_i + Σ R_j·f_j,  n_i = N_i + c × F_i + Σ (R_j·n_j + p_j × R_j·f_j)   (children j)
    τ_i = z·n_i (revolute), z·f_i (prismatic)

It agrees with Pinocchio's ``rnea`` to rounding (tested to 1e-12 N·m); model constants
within 1e-15 (relative) of 0 or ±1 — the rounding residue of cos 90° in a rotation — are
taken as exactly 0 or ±1.
"""

from __future__ import annotations

import threading

import numpy as np

__all__ = ["RneaProgram", "program_traced", "rnea_program"]

#: Most samples per chunk: memory stays bounded (tens of buffer rows of this length)
#: whatever the batch length, and the per-operation dispatch is paid once per chunk.
CHUNK = 16384

_AXIS = {"X": 0, "Y": 1, "Z": 2}
_NO_ARG = object()      # the missing second operand of a negation


class _Reg:
    """A register: an ``(n,)`` row of the program (an input, a sine or cosine, a result)."""

    __slots__ = ("id",)

    def __init__(self, i):
        self.id = i


class _Tracer:
    """Records folded elementwise operations; constants are Python floats."""

    def __init__(self):
        self.n = 0
        self.code = []          # (op, a, b, dst): op "mul" | "add" | "sub" | "neg"
        self.memo = {}

    def reg(self):
        r = _Reg(self.n)
        self.n += 1
        return r

    def _emit(self, op, a, b):
        key = (op, _key(a), _key(b))
        if op in ("mul", "add"):           # commutative: one entry for both orders
            key = (op,) + tuple(sorted(key[1:], key=repr))
        hit = self.memo.get(key)
        if hit is None:
            hit = self.memo[key] = self.reg()
            self.code.append((op, a, b, hit))
        return hit

    def mul(self, a, b):
        ca, cb = isinstance(a, float), isinstance(b, float)
        if ca and cb:
            return a * b
        if (ca and a == 0.0) or (cb and b == 0.0):
            return 0.0
        if ca and a == 1.0:
            return b
        if cb and b == 1.0:
            return a
        if ca and a == -1.0:
            return self.neg(b)
        if cb and b == -1.0:
            return self.neg(a)
        return self._emit("mul", a, b)

    def add(self, a, b):
        ca, cb = isinstance(a, float), isinstance(b, float)
        if ca and cb:
            return a + b
        if ca and a == 0.0:
            return b
        if cb and b == 0.0:
            return a
        return self._emit("add", a, b)

    def sub(self, a, b):
        ca, cb = isinstance(a, float), isinstance(b, float)
        if ca and cb:
            return a - b
        if cb and b == 0.0:
            return a
        if ca and a == 0.0:
            return self.neg(b)
        return self._emit("sub", a, b)

    def neg(self, a):
        if isinstance(a, float):
            return -a
        return self._emit("neg", a, None)

    # vectors are 3-tuples of values, matrices 3-tuples of rows
    def vadd(self, u, v):
        return tuple(self.add(a, b) for a, b in zip(u, v))

    def dot(self, u, v):
        out = 0.0
        for a, b in zip(u, v):
            out = self.add(out, self.mul(a, b))
        return out

    def cross(self, u, v):
        return (self.sub(self.mul(u[1], v[2]), self.mul(u[2], v[1])),
                self.sub(self.mul(u[2], v[0]), self.mul(u[0], v[2])),
                self.sub(self.mul(u[0], v[1]), self.mul(u[1], v[0])))

    def scale(self, s, u):
        return tuple(self.mul(s, a) for a in u)

    def matvec(self, M, u):
        return tuple(self.dot(row, u) for row in M)

    def tmatvec(self, M, u):
        return tuple(self.dot((M[0][j], M[1][j], M[2][j]), u) for j in range(3))


def _key(a):
    return ("c", a) if isinstance(a, float) else ("r", a.id) if a is not None else None


def _clean(x, scale=1.0):
    """A model constant, 0 when within 1e-15·scale of it (rounding residue)."""
    x = float(x)
    return 0.0 if abs(x) <= 1e-15 * scale else x


def _clean_rot(x):
    """A rotation entry, exactly 0 or ±1 when within 1e-15 of it (cos 90° and the like)."""
    x = float(x)
    for v in (0.0, 1.0, -1.0):
        if abs(x - v) <= 1e-15:
            return v
    return x


def _live(code, outputs):
    """The operations some output depends on (dead ones dropped), in order."""
    need = {o for o in outputs if isinstance(o, int)}
    kept = []
    for op, a, b, dst in reversed(code):
        if dst.id in need:
            kept.append((op, a, b, dst))
            for x in (a, b):
                if isinstance(x, _Reg):
                    need.add(x.id)
    return kept[::-1]


class RneaProgram:
    """The folded RNEA of one Pinocchio model (see the module notes).

    Attributes
    ----------
    n_ops : int
        Elementwise operations per sample (after folding, sines and cosines not counted).
    """

    def __init__(self, nv, code, n_regs, inputs, trig, outputs):
        self.nv = nv
        self._code = code
        self._n_regs = n_regs
        self._inputs = inputs            # (kind 0/1/2 = q/qd/qdd, joint, reg id)
        self._trig = trig                # (joint, reg id, is_sin)
        self._outputs = outputs          # per joint: reg id or a float
        self.n_ops = len(code)
        self._alloc()
        self._plans = {}
        # the buffers are shared by every call: one call at a time (a controller's mover
        # thread and its planning may use one robot)
        self._lock = threading.Lock()

    def _alloc(self):
        """Buffer rows by liveness: a register's row is reused after its last read."""
        last = {}
        for k, (_, a, b, _dst) in enumerate(self._code):
            for x in (a, b):
                if isinstance(x, _Reg):
                    last[x.id] = k
        keep = {o for o in self._outputs if isinstance(o, int)}
        fixed = [r for _, _, r in self._inputs] + [r for _, r, _ in self._trig]
        row = {}
        for i, r in enumerate(fixed):
            row[r] = i
        free, top = [], len(fixed)
        for k, (_, a, b, dst) in enumerate(self._code):
            for x in (a, b):        # rows whose value is read for the last time here
                if (isinstance(x, _Reg) and last.get(x.id) == k and x.id not in keep
                        and x.id not in fixed and x.id in row):
                    free.append(row[x.id])
            if free:
                row[dst.id] = free.pop()
            else:
                row[dst.id] = top
                top += 1
        self._n_rows = top
        ufunc = {"mul": np.multiply, "add": np.add, "sub": np.subtract, "neg": np.negative}
        # (ufunc, a, a is a row, b, b is a row, out row): rows by index, constants as floats
        self._ops = [(ufunc[op], row[a.id] if isinstance(a, _Reg) else a, isinstance(a, _Reg),
                      _NO_ARG if b is None else row[b.id] if isinstance(b, _Reg) else b,
                      isinstance(b, _Reg), row[dst.id]) for op, a, b, dst in self._code]
        self._input_rows = [(kind, j, row[r]) for kind, j, r in self._inputs]
        qrow = {j: row[r] for kind, j, r in self._inputs if kind == 0}
        self._trig_rows = [(qrow[j], row[r], np.sin if is_sin else np.cos)
                           for j, r, is_sin in self._trig]
        self._out_rows = [row[o] if isinstance(o, int) else o for o in self._outputs]

    def _plan(self, m):
        """Bound ufunc calls over buffers of ``m`` samples (cached per chunk length)."""
        plan = self._plans.get(m)
        if plan is not None:
            return plan
        buf = np.zeros((self._n_rows, m))
        rows = list(buf)
        calls = []
        for f, a, ra, b, rb, o in self._ops:
            x = rows[a] if ra else a
            if b is _NO_ARG:
                calls.append((f, x, rows[o]))
            else:
                calls.append((f, x, rows[b] if rb else b, rows[o]))
        inputs = [(kind, j, rows[i]) for kind, j, i in self._input_rows]
        trig = [(rows[qi], rows[i], fn) for qi, i, fn in self._trig_rows]
        outs = [rows[o] if isinstance(o, int) else o for o in self._out_rows]
        # per joint its q̇ and q̈ rows, for the drive terms
        rates = [(next(r for k, jj, r in inputs if k == 1 and jj == j),
                  next(r for k, jj, r in inputs if k == 2 and jj == j)) for j in range(self.nv)]
        if len(self._plans) >= 2:          # a few MB each: keep the last lengths only
            self._plans.clear()
        plan = self._plans[m] = (inputs, trig, calls, outs, rates, np.empty((2, m)))
        return plan

    def __call__(self, q, qd, qdd, drive=None) -> np.ndarray:
        """Joint torques ``(N, nv)`` of samples ``q, qd, qdd (N, nv)``, plus the drive
        terms of ``drive`` (:class:`robolang.robot.dynamics.DriveTerms`) when given, with
        the operations of :func:`robolang.robot.dynamics.add_drive_terms` on each joint's
        row (the same floats)."""
        with self._lock:
            return self._run(q, qd, qdd, drive)

    def _run(self, q, qd, qdd, drive):
        N = q.shape[0]
        tau = np.empty((N, self.nv))          # C order, as Pinocchio's batch gives it
        src = (q, qd, qdd)
        # equal chunks of at most CHUNK samples, their length rounded up to 256 (few
        # distinct buffer sets; the padding, zeros, is computed and dropped)
        chunks = -(-N // CHUNK)
        step = -(-(-(-N // chunks)) // 256) * 256
        for lo in range(0, N, step):
            hi = min(lo + step, N)
            n = hi - lo
            inputs, trig, calls, outs, rates, scratch = self._plan(step)
            for kind, j, row in inputs:
                row[:n] = src[kind][lo:hi, j]
                if n < step:
                    row[n:] = 0.0
            for qrow, row, fn in trig:
                fn(qrow, out=row)
            for call in calls:
                if len(call) == 3:
                    call[0](call[1], out=call[2])
                else:
                    call[0](call[1], call[2], out=call[3])
            if drive is None or (drive.armature is None and drive.friction is None):
                for j, o in enumerate(outs):
                    tau[lo:hi, j] = o[:n] if isinstance(o, np.ndarray) else o
                continue
            t, tmp = scratch
            for j, o in enumerate(outs):
                vel, acc = rates[j]
                t[:] = o
                if drive.armature is not None:
                    t += np.multiply(drive.armature[j], acc, out=tmp)
                if drive.friction is not None:
                    visc, cp, cm = drive.friction
                    coulomb = np.multiply(np.greater(vel, drive.standstill), cp[j], out=tmp)
                    coulomb += np.less(vel, -drive.standstill) * cm[j]
                    t += np.multiply(visc[j], vel) + coulomb
                tau[lo:hi, j] = t[:n]
        return tau


#: Programs by model content (:func:`_model_key`), most recent last: a process that builds
#: the same robot again — every compute-server job builds its robot from the INIT it is
#: sent — reuses the program traced once (≈ 4–8 ms), e.g. in the server's zygote.
_PROGRAMS: dict = {}
MAX_PROGRAMS = 16


def _model_key(model) -> bytes:
    """The model's content: joint kinds, tree, placements, inertias, gravity."""
    parts = [repr([model.joints[j].shortname() for j in range(1, model.njoints)]).encode(),
             np.asarray(model.parents, dtype=np.int64).tobytes(),
             np.asarray(model.gravity.linear, dtype=float).tobytes()]
    for j in range(1, model.njoints):
        parts.append(np.asarray(model.jointPlacements[j].homogeneous, dtype=float).tobytes())
        parts.append(np.asarray(model.inertias[j].toDynamicParameters(), dtype=float).tobytes())
    return b"\0".join(parts)


def program_traced(model) -> bool:
    """Whether this process has traced the program of ``model``'s content already."""
    return _model_key(model) in _PROGRAMS


def rnea_program(model):
    """The :class:`RneaProgram` of a Pinocchio model, or None when a joint is not an
    axis-aligned revolute or prismatic one (or a joint has more than one dof).

    Traced once per model content in a process (a bounded table of the last
    :data:`MAX_PROGRAMS`); a program is a pure function of that content, and its calls are
    serialised by its own lock."""
    key = _model_key(model)
    if key in _PROGRAMS:
        program = _PROGRAMS.pop(key)
    else:
        program = _trace(model)
        if len(_PROGRAMS) >= MAX_PROGRAMS:
            _PROGRAMS.pop(next(iter(_PROGRAMS)))
    _PROGRAMS[key] = program
    return program


def _trace(model):
    import pinocchio as pin
    tr = _Tracer()
    njoints = model.njoints
    kinds = []
    for j in range(1, njoints):
        name = model.joints[j].shortname()
        if not (name.startswith("JointModelR") or name.startswith("JointModelP")) or \
                name[-1] not in _AXIS or len(name) != len("JointModelRZ"):
            return None
        kinds.append((name[len("JointModel")], _AXIS[name[-1]]))
    if model.nq != model.nv or model.nv != njoints - 1:
        return None
    idx_v = [model.joints[j].idx_v for j in range(1, njoints)]
    inputs, trig = [], []
    q, qd, qdd = {}, {}, {}
    for j in range(1, njoints):
        for kind, store in enumerate((q, qd, qdd)):
            r = tr.reg()
            store[j] = r
            inputs.append((kind, idx_v[j - 1], r.id))
    trig_regs = {}

    def sincos(j):
        if j not in trig_regs:
            s, c = tr.reg(), tr.reg()
            trig_regs[j] = (s, c)
            trig.append((idx_v[j - 1], s.id, True))
            trig.append((idx_v[j - 1], c.id, False))
        return trig_regs[j]

    def joint_rot(j, kind, ax):
        """The joint's own rotation as a symbolic 3×3 (identity for a slide)."""
        I = [[1.0 if a == b else 0.0 for b in range(3)] for a in range(3)]
        if kind == "P":
            return tuple(tuple(r) for r in I)
        s, c = sincos(j)
        i1, i2 = [(1, 2), (2, 0), (0, 1)][ax]     # the plane turned about the axis
        R = I
        R[i1][i1], R[i1][i2], R[i2][i1], R[i2][i2] = c, tr.neg(s), s, c
        return tuple(tuple(r) for r in R)

    parents = [int(p) for p in model.parents]
    g = np.asarray(model.gravity.linear, dtype=float)
    gs = max(float(np.abs(g).max()), 1e-300)
    a0 = tuple(_clean(-v, gs) for v in g)
    w, wd, acc = {0: (0.0,) * 3}, {0: (0.0,) * 3}, {0: a0}
    frames = {}
    F, Nm, lever = {}, {}, {}
    for j in range(1, njoints):
        kind, ax = kinds[j - 1]
        M = model.jointPlacements[j]
        Mr = tuple(tuple(_clean_rot(x) for x in row) for row in np.asarray(M.rotation))
        ps = max(float(np.abs(M.translation).max()), 1e-300)
        pt = tuple(_clean(x, ps) for x in np.asarray(M.translation))
        Rj = joint_rot(j, kind, ax)
        z = tuple(1.0 if a == ax else 0.0 for a in range(3))
        p = pt
        if kind == "P":          # the slide moves the origin along Mr's axis column
            p = tr.vadd(pt, tr.scale(q[j], tuple(Mr[a][ax] for a in range(3))))
        frames[j] = (Mr, Rj, p)
        par = parents[j]
        wp, wdp, ap = w[par], wd[par], acc[par]
        # parent's quantities at this joint's origin, then into this joint's frame
        a_at = tr.vadd(ap, tr.vadd(tr.cross(wdp, p), tr.cross(wp, tr.cross(wp, p))))
        def to_child(u):
            return tr.tmatvec(Rj, tr.tmatvec(Mr, u))
        wi0 = to_child(wp)
        ai = to_child(a_at)
        if kind == "R":
            wi = tr.vadd(wi0, tr.scale(qd[j], z))
            wdi = tr.vadd(tr.vadd(to_child(wdp), tr.scale(qdd[j], z)),
                          tr.cross(wi0, tr.scale(qd[j], z)))
        else:
            wi = wi0
            wdi = to_child(wdp)
            ai = tr.vadd(tr.vadd(ai, tr.scale(qdd[j], z)),
                         tr.scale(2.0, tr.cross(wi, tr.scale(qd[j], z))))
        w[j], wd[j], acc[j] = wi, wdi, ai
        Y = model.inertias[j]
        m = float(Y.mass)
        cs = max(float(np.abs(Y.lever).max()), 1e-300)
        c = tuple(_clean(x, cs) for x in np.asarray(Y.lever))
        Ic_ = np.asarray(Y.inertia, dtype=float)
        Is = max(float(np.abs(Ic_).max()), 1e-300)
        Ic = tuple(tuple(_clean(x, Is) for x in row) for row in Ic_)
        ac = tr.vadd(ai, tr.vadd(tr.cross(wdi, c), tr.cross(wi, tr.cross(wi, c))))
        F[j] = tr.scale(m, ac)
        Nm[j] = tr.vadd(tr.matvec(Ic, wdi), tr.cross(wi, tr.matvec(Ic, wi)))
        lever[j] = c
    f, n = {}, {}
    tau = [0.0] * model.nv
    children = {j: [k for k in range(1, njoints) if parents[k] == j] for j in range(njoints)}
    for j in range(njoints - 1, 0, -1):
        fj = F[j]
        nj = tr.vadd(Nm[j], tr.cross(lever[j], F[j]))
        for k in children[j]:
            Mr, Rj, p = frames[k]
            fk = tr.matvec(Mr, tr.matvec(Rj, f[k]))
            nk = tr.matvec(Mr, tr.matvec(Rj, n[k]))
            fj = tr.vadd(fj, fk)
            nj = tr.vadd(nj, tr.vadd(nk, tr.cross(p, fk)))
        f[j], n[j] = fj, nj
        kind, ax = kinds[j - 1]
        out = (nj if kind == "R" else fj)[ax]
        tau[idx_v[j - 1]] = out.id if isinstance(out, _Reg) else float(out)
    del pin
    code = _live(tr.code, tau)
    used = {x.id for _, a, b, _ in code for x in (a, b) if isinstance(x, _Reg)}
    used |= {o for o in tau if isinstance(o, int)}
    trig = [t for t in trig if t[1] in used]
    return RneaProgram(model.nv, code, tr.n, inputs, trig, tau)
