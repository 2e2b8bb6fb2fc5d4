"""Regul: five independent joint servos and the fixed-rate loop that runs them on the plant.

Each joint j gets (docs/control.md, "The servos and their gains")::

    u_j = Kp_j·e_j + Kd_j·ė_j + Kff_j·v_j + τff_j,     e = q_ref − q,  ė = q̇_ref − q̇,  v = q̇_ref

saturated at the motor torque limit ``|u_j| ≤ τ_max_j`` and held for one servo period.
``τff`` is the precomputed torque of the trajectory (``rne`` with armature and friction on
the *controller's* model) when torque feedforward is on, else 0; ``Kff·v`` is the velocity
feedforward, which with ``Kff = G²·B`` cancels the viscous friction the reference asks for.

Tuning (:func:`tune_gains`, docs/control.md): each joint is treated as a double integrator
with the largest diagonal inertia ``m_j = max_q M_a,jj(q)`` the model shows over a grid of
the workspace (armature included). A critically damped second-order loop of natural
frequency ``ω_j = 2π·f_j`` gives ``Kp = m·ω²``, ``Kd = 2·ζ·m·ω`` with ``ζ = 1``. The
discrete loop keeps ``ω·dt`` ≤ 0.15 (well inside the stability region of a 1 kHz loop).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..errors import InputError

try:  # the clip ufunc itself: min(max(u, lo), hi) in one call, without np.clip's wrapper
    from numpy._core.umath import clip as _clip
except ImportError:  # pragma: no cover - numpy 1.x
    from numpy.core.umath import clip as _clip

try:  # the compiled loop (optional, built at install: README.md, "Set-up")
    from . import _servoloop
except ImportError:
    _servoloop = None

#: The interface of ``_servoloop`` this module calls; a build of another version is not used.
SERVOLOOP_API = 1
#: Environment variable choosing the servo loop when ``ServoLoop(impl=None)``:
#: ``python`` forces the Python loop, ``compiled`` requires the compiled one, ``auto`` (or
#: unset) takes the compiled loop when it is built.
SERVO_LOOP_ENV = "ROBOLANG_SERVO_LOOP"
SERVO_LOOP_CHOICES = ("auto", "compiled", "python")


def compiled_loop_available() -> bool:
    """True when ``robolang.control._servoloop`` is built and of this module's interface."""
    return _servoloop is not None and getattr(_servoloop, "API_VERSION", None) == SERVOLOOP_API


#: Closed-loop natural frequencies (Hz) of a robot without its own ``servo_bandwidth_hz``:
#: arm joints, wrist joints.
DEFAULT_BANDWIDTH_HZ = (15.0, 15.0, 15.0, 20.0, 20.0)
DEFAULT_DAMPING = 1.0


@dataclass(frozen=True)
class Gains:
    """Servo gains per joint, each (n,): ``Kp`` N·m/rad, ``Kd`` N·m·s/rad, ``Kff`` N·m·s/rad.

    ``inertia`` (kg·m²) and ``bandwidth_hz`` record how they were chosen.
    """

    Kp: np.ndarray
    Kd: np.ndarray
    Kff: np.ndarray
    inertia: np.ndarray | None = None
    bandwidth_hz: np.ndarray | None = None

    def as_dict(self) -> dict:
        """JSON-able form (lists of floats)."""
        return {k: (None if v is None else [float(x) for x in np.asarray(v)])
                for k, v in (("Kp", self.Kp), ("Kd", self.Kd), ("Kff", self.Kff),
                             ("inertia", self.inertia), ("bandwidth_hz", self.bandwidth_hz))}


def workspace_samples(robot, count: int = 7) -> np.ndarray:
    """A deterministic grid of joint values over the limit box, ``(N, n)`` DH angles.

    ``count`` values per coordinate of :meth:`robot.limit_coords` for the joints that
    change the inertia (2…n−1); joint 1 and the last joint do not (they are 0).
    """
    lo, hi = robot.qlim
    lo = np.where(np.isfinite(lo), lo, -np.pi)
    hi = np.where(np.isfinite(hi), hi, np.pi)
    axes = [np.array([0.5 * (lo[j] + hi[j])]) if j in (0, robot.n - 1)
            else np.linspace(lo[j], hi[j], count) for j in range(robot.n)]
    L = np.array(np.meshgrid(*axes, indexing="ij")).reshape(robot.n, -1).T
    # the limits are a box in the robot's limit coordinates (the IRB-6's ABB angles)
    return np.asarray(robot.from_limit_coords(L), dtype=float)


def tune_gains(robot, *, bandwidth_hz=None, damping=DEFAULT_DAMPING,
               dt: float = 0.001, samples=None) -> Gains:
    """Gains from the reflected inertia and a bandwidth target (see the module notes).

    Parameters
    ----------
    robot : Robot
        The controller's model.
    bandwidth_hz : float or (n,) array_like, optional
        Closed-loop natural frequency per joint, Hz (default the robot's
        ``servo_bandwidth_hz``, else :data:`DEFAULT_BANDWIDTH_HZ`).
    damping : float
        Damping ratio ζ.
    dt : float
        Servo period; ``2π·f·dt`` must stay ≤ 0.15.
    samples : (N, n) array, optional
        Joint values over which the largest diagonal inertia is taken (default
        :func:`workspace_samples`).

    Returns
    -------
    Gains
    """
    if bandwidth_hz is None:
        bandwidth_hz = getattr(robot, "servo_bandwidth_hz", DEFAULT_BANDWIDTH_HZ)
    f = np.broadcast_to(np.asarray(bandwidth_hz, dtype=float), (robot.n,)).copy()
    if np.any(~np.isfinite(f)) or np.any(f <= 0):
        raise InputError("bandwidths must be positive frequencies in Hz")
    w = 2.0 * np.pi * f
    if np.any(w * dt > 0.15):
        raise InputError(f"bandwidth {f.max():g} Hz is too high for a servo period of "
                         f"{dt * 1000:g} ms (2π·f·dt must be <= 0.15)")
    Q = workspace_samples(robot) if samples is None else np.asarray(samples, dtype=float)
    Mq = np.asarray(robot.inertia(Q, armature=True)).reshape(-1, robot.n, robot.n)
    if getattr(robot, "servo_inertia", "diagonal") == "effective":
        # the smallest inertia a joint meets with the others free, 1/(M⁻¹)_jj: coupled
        # joints (the Panda's axes 1 and 3 near-parallel) stay stable (docs/control.md)
        m = (1.0 / np.diagonal(np.linalg.inv(Mq), axis1=1, axis2=2)).min(axis=0)
    else:
        m = np.diagonal(Mq, axis1=1, axis2=2).max(axis=0)
    m = np.maximum(m, 1e-6)
    Kp = m * w * w
    Kd = 2.0 * float(damping) * m * w
    Kff = np.asarray(robot.G, dtype=float) ** 2 * np.asarray(robot.B, dtype=float)
    return Gains(Kp, Kd, Kff, m, f)


@dataclass
class ServoRun:
    """What one stretch of servo samples produced (m samples, n joints).

    ``q (m, n)`` measured joint angles at the sample instants, ``tau (m, n)`` the applied
    (saturated) torque, ``saturated (m, n)`` where it was clipped, ``stopped`` the
    number of samples run if a stop request cut it short (else None).
    """

    q: np.ndarray
    tau: np.ndarray
    saturated: np.ndarray
    stopped: int | None = None


class ServoLoop:
    """The servo law on a :class:`~robolang.control.plant.Plant`, sample by sample.

    The feedforward and reference parts are vectorised over the whole stretch
    beforehand (``c_k = Kp·q_ref,k + (Kd + Kff)·v_k + τff_k``); the per-sample loop is
    ``u = c_k − [Kp Kd]·x``, a clip, and the plant step.

    Two implementations give the same numbers bit for bit (docs/control.md, "The servo
    loop"): the compiled loop ``robolang.control._servoloop`` when it is built, else the
    Python loop, which is the reference.

    Parameters
    ----------
    plant : Plant
    gains : Gains
    tau_max : (n,) array_like
        Motor torque limits, N·m (inf: none).
    impl : {"auto", "compiled", "python"}, optional
        Which loop runs; default the :data:`SERVO_LOOP_ENV` environment variable, else
        ``"auto"`` (compiled when built). ``"compiled"`` refuses when it is not built.
    """

    def __init__(self, plant, gains: Gains, tau_max, *, impl: str | None = None):
        self.plant = plant
        self.gains = gains
        n = plant.robot.n
        self.n = n
        self.K = np.hstack([np.diag(gains.Kp), np.diag(gains.Kd)])   # (n, 2n)
        # D·x = [Kp·q + Kd·q̇; G²B·q̇; q̇/ε] (3n,): the servo's feedback and the two products
        # of q̇ the friction needs, in one matrix-vector product. A row with one nonzero
        # entry gives exactly the elementwise product (sums of exact zeros), so the loop's
        # numbers are those of separate multiplications (docs/control.md, "The servo loop").
        zero = np.zeros((n, n))
        self._D = np.vstack([self.K, np.hstack([zero, np.diag(plant.viscous)]),
                             np.hstack([zero, np.diag(np.full(n, plant.inv_eps))])])
        tm = np.asarray(tau_max, dtype=float)
        self.hi = np.where(np.isfinite(tm), tm, 1e300)
        self.lo = -self.hi
        self.impl = _choose_impl(impl)
        self._compiled = None
        if self.impl == "compiled":
            f64 = (lambda a: np.ascontiguousarray(a, dtype=float))
            self._compiled = _servoloop.Loop(
                f64(gains.Kp), f64(gains.Kd), f64(plant.viscous), f64(plant.coulomb_mean),
                None if plant.symmetric else f64(plant.coulomb_skew), float(plant.inv_eps),
                f64(self.lo), f64(self.hi), float(plant.h), plant.substeps, np.tanh, pin.aba,
                plant.model, plant.data)

    def run(self, x: np.ndarray, q_ref: np.ndarray, qd_ref: np.ndarray, tau_ff: np.ndarray,
            *, should_stop=None) -> ServoRun:
        """Run ``m`` samples from the state ``x = [q; q̇]`` (changed in place).

        Parameters
        ----------
        x : (2n,) float64 array
        q_ref, qd_ref, tau_ff : (m, n) arrays
            Setpoints and torque feedforward (zeros when it is off).
        should_stop : callable() -> bool, optional
            Polled before every sample; True ends the stretch there.
        """
        n = self.n
        if (not isinstance(x, np.ndarray) or x.dtype != np.float64 or x.shape != (2 * n,)
                or not x.flags.c_contiguous or not x.flags.writeable):
            raise InputError(f"the servo state must be a writable contiguous float64 array "
                             f"of shape ({2 * n},), got {getattr(x, 'shape', type(x))}")
        g = self.gains
        c = q_ref * g.Kp + qd_ref * (g.Kd + g.Kff) + tau_ff          # (m, n)
        m = c.shape[0]
        if c.shape != (m, n):
            raise InputError(f"setpoints must have shape (m, {n}), got {c.shape}")
        Q = np.empty((m, n))
        T = np.empty((m, n))
        start, stopped = 0, None
        if self._compiled is not None:
            c = np.ascontiguousarray(c)
            start, asked = self._compiled.run(x, c, T, Q, np.empty(2 * n), should_stop)
            if asked:
                stopped = start
        if stopped is None and start < m:
            # the Python loop: all of it, or from a sample whose state is not finite (the
            # compiled loop hands such states over: docs/control.md, "The servo loop")
            stopped = self._run_python(x, c, Q, T, start, should_stop)
        if stopped is not None:
            Q, T = Q[:stopped], T[:stopped]
        sat = np.abs(T) >= self.hi * (1.0 - 1e-12)
        return ServoRun(Q, T, sat, stopped)

    def _run_python(self, x, c, Q, T, start, should_stop):
        """The per-sample loop in Python from sample ``start``; the stop sample or None."""
        m, n = c.shape
        D, lo, hi = self._D, self.lo, self.hi
        plant = self.plant
        model, data, aba = plant.model, plant.data, pin.aba
        sub = range(plant.substeps)
        h = np.full(n, plant.h)                 # array × array beats array × float
        cmean = plant.coulomb_mean
        skew = None if plant.symmetric else plant.coulomb_skew
        tanh, clip, dot, copyto = np.tanh, _clip, np.dot, np.copyto
        mul, add, subtract, absolute = np.multiply, np.add, np.subtract, np.abs
        q, qd = x[:n], x[n:]
        y = np.empty(3 * n)
        kx, vq, th = y[:n], y[n:2 * n], y[2 * n:]
        f, tmp, cth = np.empty(n), np.empty(n), np.empty(n)
        # the per-sample loop (docs/control.md, "The servo loop"): preallocated buffers, no
        # temporaries, out= given positionally (cheaper than as a keyword), rows taken by
        # iteration (cheaper than indexing)
        for k, ck, u, qk in zip(range(start, m), c[start:], T[start:], Q[start:]):
            if should_stop is not None and should_stop():
                return k
            dot(D, x, y)                        # u = c_k − [Kp Kd]·x, saturated
            subtract(ck, kx, u)
            clip(u, lo, hi, u)
            copyto(qk, q)
            tanh(th, th)                        # friction G²B·q̇ + Tc·tanh(q̇/ε), held
            mul(cmean, th, cth)
            add(vq, cth, f)
            if skew is not None:
                add(f, skew * absolute(th), f)
            subtract(u, f, f)
            for _ in sub:                       # semi-implicit Euler substeps
                a = aba(model, data, q, qd, f)
                mul(a, h, tmp)
                add(qd, tmp, qd)
                mul(qd, h, tmp)
                add(q, tmp, q)
        return None


def _choose_impl(impl: str | None) -> str:
    """``"compiled"`` or ``"python"``: the loop ``impl`` (or :data:`SERVO_LOOP_ENV`) asks for."""
    source = "impl"
    if impl is None:
        impl, source = os.environ.get(SERVO_LOOP_ENV, "").strip().lower() or "auto", \
            SERVO_LOOP_ENV
    if impl not in SERVO_LOOP_CHOICES:
        raise InputError(f"{source}={impl!r}: the servo loop must be one of "
                         f"{', '.join(SERVO_LOOP_CHOICES)}")
    if impl == "python" or (impl == "auto" and not compiled_loop_available()):
        return "python"
    if not compiled_loop_available():
        why = ("is not built" if _servoloop is None else
               f"is of interface {getattr(_servoloop, 'API_VERSION', None)}, not "
               f"{SERVOLOOP_API} (a stale build)")
        raise InputError(f"{source}=compiled: robolang.control._servoloop {why}; build it "
                         f"with a C compiler and Python's headers (README.md, 'Set-up') or use "
                         f"{SERVO_LOOP_ENV}=python")
    return "compiled"
