"""The drive transform and the Cartesian via poses entry by entry against their previous
implementation (tests/motion/reference_drive.py), and the planners' bit-equal rewrites
(Paul's quartic, differentiate) against the formulas written out (docs/performance.md,
"Trajectory engine")."""

import numpy as np
from hypothesis import given, settings, strategies as st
from hypothesis.extra.numpy import arrays

from robolang.motion import joint_via
from robolang.motion.cartesian import via_poses
from robolang.motion.drive import drive_matrix, drive_rows, rows_to_poses
from robolang.motion.paul import quartic
from robolang.motion.trajectory import differentiate, sample_times
from tests.motion.reference_drive import drive_matrix_reference, via_poses_reference
from tests.motion.test_drive import pose, quats, vecs

SET = settings(max_examples=80, deadline=None)


@SET
@given(arrays(np.float64, (9, 5), elements=st.floats(-4, 4)),
       arrays(np.float64, (9,), elements=st.floats(-4, 4)))
def test_drive_matrix_equals_the_previous_implementation(p, psi):
    assert np.abs(drive_matrix(p, psi) - drive_matrix_reference(p, psi)).max() <= 1e-15 * 8
    D = drive_rows(np.ascontiguousarray(p.T), psi)
    assert np.array_equal(rows_to_poses(D), drive_matrix(p, psi))


@SET
@given(st.floats(-4, 4), st.floats(-4, 4), st.floats(-4, 4))
def test_constant_angles_take_their_trig_once(theta, phi, psi):
    """A line of constant orientation: the one sine and cosine of each angle, broadcast,
    gives what the angles sample by sample give."""
    p = np.tile([0.1, 0.2, 0.3, theta, phi], (5, 1))
    p[:, :3] *= np.arange(5)[:, None]
    ref = drive_matrix_reference(p, np.full(5, psi))
    assert np.abs(drive_matrix(p, np.full(5, psi)) - ref).max() <= 1e-15 * 8


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(quats, vecs), min_size=2, max_size=5),
       st.lists(st.floats(0.9, 3.0), min_size=4, max_size=4),
       st.floats(0.05, 0.2), st.booleans())
def test_via_poses_equal_the_previous_implementation(frames, seg, tacc, per_via):
    P = np.array([pose(q, p) for q, p in frames])
    k = P.shape[0] - 1
    times = np.array(seg[:k])
    blends = np.linspace(0.05, 0.15, k - 1) if per_via and k > 1 else None
    t = sample_times(float(times.sum()), 0.01)
    got = via_poses(P, times, tacc, t, blends)
    ref = via_poses_reference(P, times, tacc, t, blends)
    assert np.abs(got - ref).max() <= 1e-12
    assert np.array_equal(got[:, 3], np.broadcast_to([0.0, 0.0, 0.0, 1.0], (t.size, 4)))


def _quartic_written_out(tau, vin, vout, tacc):
    """Paul's transition as one expression per output (the formulas of quartic's docstring)."""
    h = np.clip((tau + tacc) / (2.0 * tacc), 0.0, 1.0)[:, None]
    tcol = tau[:, None]
    tc = tacc[:, None] if isinstance(tacc, np.ndarray) else tacc
    dv = vout - vin
    off = vin * tcol + dv * (tc * (2.0 - h) * h ** 3 + np.maximum(tcol - tc, 0.0))
    vel = vin + dv * (h * h * (3.0 - 2.0 * h))
    acc = dv * (3.0 * h * (1.0 - h) / tc)
    return off, vel, acc


@SET
@given(arrays(np.float64, (40,), elements=st.floats(-1, 1)),
       arrays(np.float64, (40, 3), elements=st.floats(-5, 5)),
       arrays(np.float64, (40, 3), elements=st.floats(-5, 5)),
       st.floats(0.01, 0.5), st.booleans())
def test_quartic_is_bit_equal_to_the_formulas(tau, vin, vout, tacc, per_sample):
    tc = np.linspace(tacc, 2 * tacc, 40) if per_sample else tacc
    for got, ref in zip(quartic(tau, vin, vout, tc), _quartic_written_out(tau, vin, vout, tc)):
        assert np.array_equal(got, ref)


@SET
@given(arrays(np.float64, (30, 4), elements=st.floats(-3, 3)), st.floats(0.1, 1.0))
def test_differentiate_is_bit_equal_to_the_formulas(q, T):
    t = sample_times(T, T / 28.6)          # the last step shorter: a non-uniform end
    q = q[:t.size]
    qd, qdd = differentiate(t, q)
    h1 = (t[1:-1] - t[:-2])[:, None]
    h2 = (t[2:] - t[1:-1])[:, None]
    qm, q0, qp = q[:-2], q[1:-1], q[2:]
    ref_v = (h1 * h1 * qp - h2 * h2 * qm + (h2 * h2 - h1 * h1) * q0) / (h1 * h2 * (h1 + h2))
    ref_a = 2.0 * ((qp - q0) / h2 - (q0 - qm) / h1) / (h1 + h2)
    assert np.array_equal(qd[1:-1], ref_v) and np.array_equal(qdd[1:-1], ref_a)
    assert not qd[[0, -1]].any() and not qdd[[0, -1]].any()


def test_joint_via_takes_the_rows_of_its_corners():
    """np.take gathers the same corner rows as indexing: the motion passes its points."""
    P = np.array([[0.0, 0.0], [1.0, -1.0], [0.5, 2.0]])
    tr = joint_via(P, [2.0, 2.0], tacc=0.2, dt=0.01)
    assert np.array_equal(tr.q[0], P[0]) and np.array_equal(tr.q[-1], P[-1])
    mid = np.searchsorted(tr.t, 1.0)                  # on the first line, halfway
    assert np.allclose(tr.q[mid], P[0] + (P[1] - P[0]) * (1.0 - 0.2) / (2.0 - 0.2), atol=1e-12)


def test_joint_via_in_chunks_is_bit_equal(monkeypatch):
    """Evaluated chunk by chunk (here 7 samples) the motion is the one evaluated at once."""
    import robolang.motion.paul as paul
    P = np.array([[0.0, 0.0, 0.1], [1.0, -1.0, 0.3], [0.5, 2.0, -0.2], [0.0, 0.5, 0.0]])
    whole = joint_via(P, [1.0, 1.5, 1.2], tacc=0.2, dt=0.01, blends=[0.1, 0.25])
    monkeypatch.setattr(paul, "_CHUNK", 7)
    parts = joint_via(P, [1.0, 1.5, 1.2], tacc=0.2, dt=0.01, blends=[0.1, 0.25])
    for name in ("t", "q", "qd", "qdd"):
        assert np.array_equal(getattr(parts, name), getattr(whole, name))


def test_fkine_in_chunks_is_bit_equal(monkeypatch):
    import robolang.robot.robot as robot_mod
    from robolang.robot import load
    for name in ("irb6", "stanford"):
        robot = load(name)
        q = np.random.default_rng(3).uniform(0.1, 1.0, (50, robot.n))
        whole = robot.fkine(q)
        monkeypatch.setattr(robot_mod, "_FK_CHUNK", 8)
        assert np.array_equal(robot.fkine(q), whole)
        monkeypatch.undo()
