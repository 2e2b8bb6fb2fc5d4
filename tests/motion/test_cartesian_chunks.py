"""A Cartesian path is evaluated in chunks (path poses, IK, differences) with the same floats
as the whole path at once (docs/performance.md, "Trajectory engine"): the reference here is
the whole-path pipeline written out — every pose (``via_poses``), the IK of the whole batch
in one call (continuity from q0 along it), and the three-point differences as one
expression each."""

import numpy as np
import pytest
from hypothesis import assume, given, settings, strategies as st

import robolang.motion.cartesian as cart
import robolang.motion.trajectory as traj_mod
from robolang.errors import MotionRefused, UnreachableError
from robolang.motion import cartesian_via, circular
from robolang.motion.cartesian import via_poses
from robolang.motion.paul import check_blends

from .conftest import irb6_target

SET = settings(max_examples=25, deadline=None)

targets = st.tuples(st.floats(0.55, 0.95), st.floats(-0.3, 0.3), st.floats(0.8, 1.25),
                    st.floats(-20, 20), st.floats(-90, 90))


def differences(t, q):
    """The three-point formulas of :func:`robolang.motion.trajectory.differentiate`, each
    written as one expression over all interior samples."""
    qd, qdd = np.zeros_like(q), np.zeros_like(q)
    h1 = (t[1:-1] - t[:-2])[:, None]
    h2 = (t[2:] - t[1:-1])[:, None]
    qm, q0, qp = q[:-2], q[1:-1], q[2:]
    qd[1:-1] = (h1 * h1 * qp - h2 * h2 * qm + (h2 * h2 - h1 * h1) * q0) / (h1 * h2 * (h1 + h2))
    qdd[1:-1] = ((qp - q0) / h2 - (q0 - qm) / h1) * 2.0 / (h1 + h2)
    return qd, qdd


def whole_path(robot, poses, times, q0, tacc, dt, blends=None):
    """q, qd, qdd of the whole path at once."""
    times = np.asarray(times, float)
    t = np.arange(int(np.floor(times.sum() / dt + 0.5)) + 1) * dt
    t[-1] = times.sum()
    P = via_poses(np.asarray(poses, float), times, tacc, t,
                  check_blends(blends, times.size))
    q = np.array(robot.ikine(P, q0=q0), dtype=float)
    q[0] = q0
    return (t, q) + differences(t, q)


def assert_same(a, b):
    assert a.shape == b.shape
    assert a.tobytes() == b.tobytes(), np.abs(a - b).max()


def chunked(chunk, fn):
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(cart, "_PATH_CHUNK", chunk, raising=False)
        mp.setattr(traj_mod, "_DIFF_CHUNK", chunk, raising=False)
        return fn()


@SET
@given(st.lists(targets, min_size=2, max_size=4), st.integers(1, 97),
       st.sampled_from([0.01, 0.013, 0.007]))
def test_chunks_give_the_whole_paths_floats(irb6, tgs, chunk, dt):
    poses = np.array([irb6.target_to_pose(np.array(p[:3]), np.radians(p[3]),
                                          np.radians(p[4])) for p in tgs])
    q0 = irb6.ikine(poses[0], q0=irb6.home())
    poses[0] = irb6.fkine(q0)
    times = np.full(len(tgs) - 1, 1.0)
    try:
        t, q, qd, qdd = whole_path(irb6, poses, times, q0, 0.2, dt)
    except UnreachableError:
        assume(False)
    assume(t.size > chunk)            # at least two chunks
    tr = chunked(chunk, lambda: cartesian_via(irb6, poses, times, q0=q0, tacc=0.2, dt=dt))
    for got, want in zip((tr.t, tr.q, tr.qd, tr.qdd), (t, q, qd, qdd)):
        assert_same(got, want)


def around_the_waist(robot, angles=(20, 100, 175, 200)):
    """Poses at 800 mm from the base axis, at these azimuths (degrees), so the lines
    between them keep ≥ 600 mm from it while the waist turns past 180°."""
    return np.array([irb6_target(robot, 800 * np.cos(np.radians(a)),
                                 800 * np.sin(np.radians(a)), 1000, 10 + a / 10,
                                 -60 + a / 5) for a in angles])


def test_waist_past_180_degrees_across_chunk_boundaries(irb6):
    poses = around_the_waist(irb6)
    q0 = irb6.ikine(poses[0], q0=irb6.home())
    times, dt = [3.0, 2.0, 3.0], 0.002
    t, q, qd, qdd = whole_path(irb6, poses, times, q0, 0.2, dt)
    # the first sample whose azimuth is past 180° (where atan2 wraps to −π)
    k = int(np.argmax(q[:, 0] > np.pi))
    assert k > 0
    for chunk in (k, k - 1, k + 1, 1, 2, 17, 4096):
        tr = chunked(chunk, lambda: cartesian_via(irb6, poses, times, q0=q0, dt=dt))
        assert_same(tr.q, q)
        assert_same(tr.qd, qd)
        assert_same(tr.qdd, qdd)
    # by hand: the waist ends at the last target's azimuth, 200°, not −160°
    assert abs(tr.q[-1, 0] - np.radians(200.0)) < 1e-9
    assert np.abs(np.diff(tr.q[:, 0])).max() < 0.01


def test_the_ik_is_given_at_most_a_chunk_of_poses(irb6, monkeypatch):
    """The working set is bounded: no IK call (nor the poses it is given) spans the path."""
    poses = around_the_waist(irb6)
    q0 = irb6.ikine(poses[0], q0=irb6.home())
    whole = cartesian_via(irb6, poses, [3.0, 2.0, 3.0], q0=q0, dt=0.004)     # 2,001 samples
    sizes = []
    ikine = irb6.ikine

    def spy(T, q0=None, **kw):
        sizes.append(np.shape(T)[0] if np.ndim(T) == 3 else 1)
        return ikine(T, q0=q0, **kw)

    monkeypatch.setattr(irb6, "ikine", spy)
    monkeypatch.setattr(cart, "_PATH_CHUNK", 300, raising=False)
    tr = cartesian_via(irb6, poses, [3.0, 2.0, 3.0], q0=q0, dt=0.004)
    assert max(sizes) <= 300 and sum(sizes) == 2001
    assert_same(tr.q, whole.q)


def test_circle_in_chunks(irb6):
    poses = around_the_waist(irb6, (20, 100, 190))
    q0 = irb6.ikine(poses[0], q0=irb6.home())
    whole = circular(irb6, *poses, 4.0, q0=q0, dt=0.002)
    tr = chunked(7, lambda: circular(irb6, *poses, 4.0, q0=q0, dt=0.002))
    for name in ("q", "qd", "qdd"):
        assert_same(getattr(tr, name), getattr(whole, name))
    assert abs(tr.q[-1, 0] - np.radians(190.0)) < 1e-9


def test_a_refusal_in_a_later_chunk_is_the_whole_paths(irb6):
    """A path that comes too close to the shoulder: the same refusal (time, place, reason)
    whatever the chunks."""
    poses = np.array([irb6_target(irb6, 800, 50, 1000, 10, -60),
                      irb6_target(irb6, -700, 300, 900, 30, 20)])
    q0 = irb6.ikine(poses[0], q0=irb6.home())
    msgs = []
    for chunk in (5, 64, 1_000_000):
        with pytest.raises(MotionRefused) as err:
            chunked(chunk, lambda: cartesian_via(irb6, poses, [3.0], q0=q0, dt=0.002))
        msgs.append((str(err.value), err.value.kind, err.value.time))
    assert msgs[0] == msgs[1] == msgs[2]
    assert msgs[0][1] == "reach"


def test_ik_unwrap_is_the_continuity_step(irb6):
    """``ikine(T, q0)`` is ``ik_unwrap(q0, ikine(T, q0, continuous=False))`` (the IRB-6's IK
    solves each pose alone), on a batch whose waist passes 180°."""
    poses = around_the_waist(irb6)
    q0 = irb6.ikine(poses[0], q0=irb6.home())
    t = np.linspace(0.0, 8.0, 801)
    P = via_poses(poses, np.array([3.0, 2.0, 3.0]), 0.2, t)
    raw = irb6.ikine(P, q0=q0, continuous=False)
    assert np.abs(raw[:, 0]).max() <= np.pi          # each pose alone: atan2's range
    assert raw[:, 0].min() < -2.5                     # past 180°: the −π side
    assert_same(irb6.ik_unwrap(q0, raw), irb6.ikine(P, q0=q0))
    # and pose by pose
    for i in (0, 400, 800):
        assert_same(irb6.ikine(P[i:i + 1], q0=q0, continuous=False), raw[i:i + 1])
    assert irb6.ik_per_pose


@settings(max_examples=40, deadline=None)
@given(st.integers(3, 60), st.integers(1, 70), st.integers(1, 4),
       st.floats(0.1, 1.0), st.integers(0, 2 ** 31))
def test_differentiate_in_chunks(m, chunk, n, last, seed):
    """:func:`differentiate` over chunks equals the one-expression formulas bit for bit,
    with a shorter last step."""
    rng = np.random.default_rng(seed)
    t = np.arange(m) * 0.01
    t[-1] = t[-2] + 0.01 * last
    q = rng.normal(size=(m, n))
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(traj_mod, "_DIFF_CHUNK", chunk, raising=False)
        qd, qdd = traj_mod.differentiate(t, q)
    want_qd, want_qdd = differences(t, q)
    assert_same(qd, want_qd)
    assert_same(qdd, want_qdd)
