"""The servo loop's numbers are those of the straightforward loop, bit for bit.

``ServoLoop.run`` is written for speed (docs/control.md, "The servo loop"): one matrix-vector
product for the feedback and the friction's products of q̇, preallocated buffers.
:func:`reference_run` is the loop it replaced, one elementwise operation
after another, kept here as the second implementation: both must give the same ``q``,
``tau``, saturation flags, stop sample and final state exactly — the Python loop and the
compiled one (test_servo_compiled.py compares those two on more cases).
"""

import os

import numpy as np
import pinocchio as pin
import pytest

from robolang.control import Plant, ServoLoop, plant_robot, tune_gains
from robolang.control.servo import compiled_loop_available

IMPLS = ["python", "compiled"]


def make_loop(plant, gains, tau_max, impl):
    """``ServoLoop`` with the loop ``impl``; the compiled one fails in CI when not built."""
    if impl == "compiled" and not compiled_loop_available():
        if os.environ.get("CI", "").strip().lower() in ("true", "1", "yes"):
            pytest.fail("CI=true but robolang.control._servoloop is not built")
        pytest.skip("robolang.control._servoloop is not built (no C compiler at install)")
    loop = ServoLoop(plant, gains, tau_max, impl=impl)
    assert loop.impl == impl
    return loop


def reference_run(loop, x, q_ref, qd_ref, tau_ff, should_stop=None):
    """The servo law and the semi-implicit Euler plant, one operation at a time.

    Returns ``(q (k, n), tau (k, n), saturated (k, n), stopped)``; ``x`` changed in place.
    """
    g, plant = loop.gains, loop.plant
    c = q_ref * g.Kp + qd_ref * (g.Kd + g.Kff) + tau_ff
    m, n = c.shape
    K = np.hstack([np.diag(g.Kp), np.diag(g.Kd)])
    tm = np.asarray(plant.robot.tau_max, dtype=float)
    hi = np.where(np.isfinite(tm), tm, 1e300)
    q, qd = x[:n], x[n:]
    Q, T = np.empty((m, n)), np.empty((m, n))
    stopped = None
    for k in range(m):
        if should_stop is not None and should_stop():
            stopped = k
            break
        u = np.minimum(np.maximum(c[k] - np.dot(K, x), -hi), hi)
        T[k] = u
        Q[k] = q
        th = np.tanh(qd * plant.inv_eps)
        fr = plant.viscous * qd + plant.coulomb_mean * th
        if not plant.symmetric:
            fr = fr + plant.coulomb_skew * np.abs(th)
        f = u - fr
        for _ in range(plant.substeps):
            a = pin.aba(plant.model, plant.data, q, qd, f)
            qd += a * plant.h
            q += qd * plant.h
    if stopped is not None:
        Q, T = Q[:stopped], T[:stopped]
    return Q, T, np.abs(T) >= hi * (1.0 - 1e-12), stopped


def stretch(robot, m=1500, amp=0.6, w=3.0):
    """A fast sinusoid around home: saturates the motors part of the time."""
    t = np.arange(m) * 1e-3
    q_ref = robot.home() + amp * np.sin(w * t)[:, None]
    qd_ref = amp * w * np.cos(w * t)[:, None] * np.ones(robot.n)
    tau = robot.rne(q_ref, qd_ref, 0 * q_ref, armature=True, friction=True)
    return q_ref, qd_ref, tau


def compare(loop, robot, q_ref, qd_ref, tau, stop_after=None):
    x0 = np.concatenate([robot.home() + 0.05, np.zeros(robot.n)])

    def poll():
        calls = [0]

        def stop():
            calls[0] += 1
            return calls[0] > stop_after
        return None if stop_after is None else stop

    xa, xb = x0.copy(), x0.copy()
    q, tau_a, sat, stopped = reference_run(loop, xa, q_ref, qd_ref, tau, poll())
    run = loop.run(xb, q_ref, qd_ref, tau, should_stop=poll())
    np.testing.assert_array_equal(run.q, q)
    np.testing.assert_array_equal(run.tau, tau_a)
    np.testing.assert_array_equal(run.saturated, sat)
    np.testing.assert_array_equal(xb, xa)
    assert run.stopped == stopped
    return run


@pytest.mark.parametrize("impl", IMPLS)
@pytest.mark.parametrize("substeps", [1, 2, 3])
@pytest.mark.parametrize("plant", ["masses", "payload", "exact"])
def test_loop_matches_the_reference_bit_for_bit(robot, plant, substeps, impl):
    loop = make_loop(Plant(plant_robot(robot, plant), substeps=substeps), tune_gains(robot),
                     robot.tau_max, impl)
    run = compare(loop, robot, *stretch(robot))
    assert run.saturated.any() and not run.saturated.all()    # both branches of the clip


@pytest.mark.parametrize("impl", IMPLS)
def test_asymmetric_coulomb_friction_matches(robot, impl):
    """Tc+ ≠ −Tc−: the skew term of the friction."""
    dyn = robot.dyn.copy()
    dyn[:, 19] = -0.5 * dyn[:, 18]               # Tc− half of Tc+ in size
    plant = Plant(plant_robot(robot, _with_dyn(robot, dyn)))
    assert not plant.symmetric
    loop = make_loop(plant, tune_gains(robot), robot.tau_max, impl)
    compare(loop, robot, *stretch(robot, amp=0.05, w=1.0))


@pytest.mark.parametrize("impl", IMPLS)
def test_stop_request_matches(robot, impl):
    loop = make_loop(Plant(plant_robot(robot, "masses")), tune_gains(robot), robot.tau_max,
                     impl)
    run = compare(loop, robot, *stretch(robot, m=400), stop_after=123)
    assert run.stopped == 123 and len(run.q) == 123


def test_empty_stretch_leaves_the_state(robot):
    loop = ServoLoop(Plant(plant_robot(robot, "masses")), tune_gains(robot), robot.tau_max)
    q_ref, qd_ref, tau = stretch(robot, m=0)
    x = np.concatenate([robot.home(), np.ones(robot.n)])
    run = loop.run(x, q_ref, qd_ref, tau)
    assert run.q.shape == (0, robot.n) and run.tau.shape == (0, robot.n)
    np.testing.assert_array_equal(x, np.concatenate([robot.home(), np.ones(robot.n)]))


def _with_dyn(robot, dyn):
    from robolang.robot import from_arrays
    meta, arrays = robot.to_arrays()
    arrays = dict(arrays)
    arrays["dyn"] = dyn
    return from_arrays(meta, arrays)
