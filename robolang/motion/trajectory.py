"""The sampled trajectory value and helpers shared by every planner."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robolang.errors import InputError

__all__ = ["Trajectory", "with_dynamics", "sample_times", "sample_count", "check_sample_count",
           "differentiate", "format_count", "MAX_SAMPLES"]

#: Most samples any planner allocates: 2,000,000 (33 min at 1 kHz; a joint motion of the
#: IRB-6 peaks near 0.7 kB per sample while it is computed, about 1.4 GB at this bound).
MAX_SAMPLES = 2_000_000


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A motion sampled in time (SI units, DH joint angles).

    Attributes
    ----------
    t : (m,) array
        Sample times from 0 to the duration, the last one exactly the duration.
    q, qd, qdd : (m, n) arrays
        Joint positions, velocities and accelerations.
    tau : (m, n) array or None
        Feedforward joint torques (``robot.rne`` with armature and friction), if computed.
    T : (m, 4, 4) array or None
        Tool poses ``robot.fkine(q)``, if computed.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray | None = None
    T: np.ndarray | None = None

    def __post_init__(self):
        m = self.t.shape[0]
        for name in ("q", "qd", "qdd", "tau"):
            a = getattr(self, name)
            if a is not None and (a.ndim != 2 or a.shape[0] != m or a.shape != self.q.shape):
                raise InputError(f"Trajectory.{name} must have shape (m, n) = {self.q.shape}")
        if self.T is not None and self.T.shape != (m, 4, 4):
            raise InputError("Trajectory.T must have shape (m, 4, 4)")

    @property
    def duration(self) -> float:
        """Time of the last sample, s."""
        return float(self.t[-1])

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.q.shape[1])

    def __len__(self) -> int:
        return int(self.t.shape[0])


def sample_count(T: float, dt: float) -> float:
    """Number of samples of :func:`sample_times` ``(T, dt)``, computed without allocating.

    ``m = max(floor(T/dt + 1/2), 1) + 1`` for ``T > 0`` (1 for ``T = 0``). A float, so that
    absurd requests (``T/dt`` beyond any integer array) come out as a large or infinite
    number rather than an overflow.
    """
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        steps = np.float64(T) / np.float64(dt) + 0.5
    if not np.isfinite(steps):
        return math.inf
    return float(max(math.floor(steps), 1 if T > 0 else 0) + 1)


def format_count(m: float) -> str:
    """A sample count for a message: ``1,234,567`` (``1.2e+20`` beyond 10¹⁵)."""
    return f"{int(m):,}" if m < 1e15 else f"{m:.3g}"


def check_sample_count(T: float, dt: float, max_samples: int = MAX_SAMPLES, *,
                       why: str | None = None) -> int:
    """Refuse a motion of duration ``T`` sampled every ``dt`` with more than ``max_samples``
    samples; return its sample count. ``why`` (e.g. "the server's reply limit") is said
    after the limit.

    Raises
    ------
    InputError
        Saying the count, the limit and what to change.
    """
    m = sample_count(T, dt)
    if m > max_samples:
        because = f" ({why})" if why else ""
        raise InputError(f"motion of {T:.6g} s at dt {dt:.6g} s needs {format_count(m)} "
                         f"samples; at most {format_count(max_samples)} are allowed{because}; "
                         f"split it into shorter motions or use a larger dt")
    return int(m)


def sample_times(T: float, dt: float) -> np.ndarray:
    """Sample times ``arange(0, T + dt/2, dt)`` with the last sample set exactly to ``T``.

    Returns
    -------
    (m,) array, m ≥ 2 when T > 0 (a single sample 0 when T = 0).

    Raises
    ------
    InputError
        When m would exceed :data:`MAX_SAMPLES` (nothing is allocated).
    """
    check_sample_count(T, dt, MAX_SAMPLES)
    m = max(int(math.floor(T / dt + 0.5)), 1 if T > 0 else 0)
    t = np.arange(m + 1, dtype=np.float64) * dt
    t[-1] = T
    return t


def differentiate(t, q):
    """Velocities and accelerations of sampled positions, at rest at both ends.

    Three-point finite differences on the (possibly non-uniform at the end) grid:
    ``qd_i = (h1²·q_{i+1} − h2²·q_{i−1} + (h2² − h1²)·q_i) / (h1·h2·(h1 + h2))`` and
    ``qdd_i = 2·((q_{i+1} − q_i)/h2 − (q_i − q_{i−1})/h1) / (h1 + h2)``, with
    ``h1 = t_i − t_{i−1}``, ``h2 = t_{i+1} − t_i``; ``qd = qdd = 0`` at the first and last
    sample (the motions start and end at rest).

    Parameters
    ----------
    t : (m,) array
    q : (m, n) array

    Returns
    -------
    qd, qdd : (m, n) arrays
    """
    qd = np.zeros_like(q)
    qdd = np.zeros_like(q)
    m = q.shape[0]
    if m < 3:
        return qd, qdd
    # interior samples 1 … m−2 in chunks whose temporaries stay in the cache (every sample's
    # values depend on its neighbours alone: the same floats as one pass over all samples)
    for lo in range(1, m - 1, _DIFF_CHUNK):
        hi = min(lo + _DIFF_CHUNK, m - 1)
        _differentiate_rows(t, q, qd, qdd, lo, hi)
    return qd, qdd


#: Samples per chunk of :func:`differentiate` (docs/performance.md, "Trajectory engine").
_DIFF_CHUNK = 16384


def _differentiate_rows(t, q, qd, qdd, lo, hi):
    """:func:`differentiate`'s formulas at the samples ``lo … hi−1`` (``1 ≤ lo < hi ≤ m−1``),
    written into ``qd`` and ``qdd``."""
    h1 = (t[lo:hi] - t[lo - 1:hi - 1])[:, None]
    h2 = (t[lo + 1:hi + 1] - t[lo:hi])[:, None]
    qm, q0, qp = q[lo - 1:hi - 1], q[lo:hi], q[lo + 1:hi + 1]
    # the formulas above, each product once, into reused buffers (bit-equal to writing
    # them out as one expression)
    a, b, hs = h1 * h1, h2 * h2, h1 + h2
    v, tmp = qd[lo:hi], np.empty_like(q0)
    np.multiply(a, qp, out=v)
    v -= np.multiply(b, qm, out=tmp)
    v += np.multiply(b - a, q0, out=tmp)
    v /= h1 * h2 * hs
    acc = qdd[lo:hi]
    np.subtract(qp, q0, out=acc)
    acc /= h2
    np.subtract(q0, qm, out=tmp)
    tmp /= h1
    acc -= tmp
    acc *= 2.0
    acc /= hs


def with_dynamics(robot, traj: Trajectory, *, poses: bool = True) -> Trajectory:
    """The trajectory with feedforward torques and tool poses filled in.

    ``tau = robot.rne(q, qd, qdd, armature=True, friction=True)`` (batched Newton–Euler,
    docs/control.md) and, when ``poses``, ``T = robot.fkine(q)`` (the compute server leaves the
    poses to the controller, which derives them once: docs/protocol.md §4).

    Returns
    -------
    Trajectory
        A new value; ``traj`` is unchanged.
    """
    if traj.q.shape[1] != robot.n:
        raise InputError(f"trajectory has {traj.q.shape[1]} joints, the robot {robot.n}")
    tau = np.asarray(robot.rne(traj.q, traj.qd, traj.qdd, armature=True, friction=True),
                     dtype=np.float64).reshape(traj.q.shape)
    T = np.asarray(robot.fkine(traj.q), dtype=np.float64).reshape(-1, 4, 4) if poses else None
    return Trajectory(traj.t, traj.q, traj.qd, traj.qdd, tau, T)
