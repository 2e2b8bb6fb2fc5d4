"""Cartesian via motions, circular arcs and sparse IK."""

import numpy as np
import pytest

from robolang.errors import InputError, MotionRefused
from robolang.motion import cartesian_via, circular, drive_params, drive_transform
from robolang.motion.paul import corner_times

from .conftest import EXAMPLE, PUMA_Q0, irb6_target


def rot(axis, ang):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    R = np.eye(4)
    R[:3, :3] = np.eye(3) + np.sin(ang) * K + (1 - np.cos(ang)) * K @ K
    return R


def puma_poses(puma):
    T0 = puma.fkine(PUMA_Q0)
    T1 = T0 @ rot([1, 0, 0], 0.3)
    T1[:3, 3] = T0[:3, 3] + [0.10, 0.15, -0.05]
    T2 = T0 @ rot([0, 1, 1], -0.4)
    T2[:3, 3] = T0[:3, 3] + [0.20, 0.0, 0.05]
    return np.array([T0, T1, T2])


def assert_on_lines(P, t, poses, times, tacc, atol=1e-6):
    """Samples outside the transitions lie on the straight segments."""
    s = corner_times(np.asarray(times, float), tacc)
    c = np.argmin(np.abs(t[:, None] - s[None, :]), axis=1)
    straight = np.abs(t - s[c]) > tacc + 1e-9
    seg = np.clip(np.searchsorted(s, t) - 1, 0, len(times) - 1)
    worst = 0.0
    for i in range(len(times)):
        sel = straight & (seg == i)
        a, b = poses[i, :3, 3], poses[i + 1, :3, 3]
        length = np.linalg.norm(b - a)
        d = P[sel] - a
        if length > 0:
            u = (b - a) / length
            off = d - (d @ u)[:, None] * u
        else:                   # the tool turns on the spot: it stays at a
            off = d
        worst = max(worst, np.abs(off).max(initial=0.0))
        # and at the right place along the line
        r = (t[sel] - s[i]) / (s[i + 1] - s[i])
        np.testing.assert_allclose(P[sel], a + r[:, None] * (b - a), atol=atol)
    assert worst < atol
    return straight


def assert_smooth(plan, tacc):
    """q, qd, qdd continuous: halving dt halves the largest jump between samples (a jump in
    the function would stay), and the jumps are bounded by dt x the next derivative."""
    a, b = plan(0.001), plan(0.0005)
    for tr in (a, b):
        h = np.diff(tr.t)[:, None]
        assert np.all(np.abs(np.diff(tr.q, axis=0)) <= 1.01 * h * np.abs(tr.qd).max(0) + 1e-12)
        assert np.all(np.abs(np.diff(tr.qd, axis=0)) <= 1.01 * h * np.abs(tr.qdd).max(0) + 1e-9)
    for name in ("qd", "qdd"):
        ja = np.abs(np.diff(getattr(a, name), axis=0)).max(axis=0)
        jb = np.abs(np.diff(getattr(b, name), axis=0)).max(axis=0)
        # numerical IK converges to ~1e-10: differences of q carry that noise / dt^2
        noise = 8e-10 / 0.0005 ** (2 if name == "qdd" else 1)
        assert np.all(jb <= 0.6 * ja + noise), (name, ja, jb)


def test_puma_straight_lines_rest_and_corner(puma):
    poses = puma_poses(puma)
    times, tacc = [1.0, 1.2], 0.2
    tr = cartesian_via(puma, poses, times, q0=PUMA_Q0, tacc=tacc)
    assert tr.t[-1] == 2.2
    T = puma.fkine(tr.q)
    P = T[:, :3, 3]
    assert_on_lines(P, tr.t, poses, times, tacc)
    np.testing.assert_array_equal(tr.q[0], PUMA_Q0)
    np.testing.assert_allclose(T[-1], poses[-1], atol=1e-9)
    assert np.all(tr.qd[[0, -1]] == 0) and np.all(tr.qdd[[0, -1]] == 0)
    # the via is passed 3/16·tacc·Δv from it, at its time (the translation blends like a joint)
    s = corner_times(np.array(times), tacc)
    v_in = (poses[1, :3, 3] - poses[0, :3, 3]) / (s[1] - s[0])
    v_out = (poses[2, :3, 3] - poses[1, :3, 3]) / (s[2] - s[1])
    j = int(round(s[1] / 0.001))
    np.testing.assert_allclose(P[j] - poses[1, :3, 3], 3 / 16 * tacc * (v_out - v_in), atol=1e-9)
    assert_smooth(lambda dt: cartesian_via(puma, poses, times, q0=PUMA_Q0, tacc=tacc, dt=dt),
                  tacc)


def test_orientation_follows_the_drive_transform_on_lines(puma):
    poses = puma_poses(puma)
    tr = cartesian_via(puma, poses, [1.0, 1.2], q0=PUMA_Q0, tacc=0.2)
    T = puma.fkine(tr.q)
    prm = drive_params(poses[1], poses[2])
    s = corner_times(np.array([1.0, 1.2]), 0.2)
    j = int(round(1.7 / 0.001))           # on the second line
    r = (tr.t[j] - s[1]) / (s[2] - s[1])
    np.testing.assert_allclose(T[j], poses[1] @ drive_transform(prm, r), atol=1e-8)


def test_irb6_thesis_example_cartesian_part(irb6):
    q_jpos = irb6.ikine(irb6_target(irb6, *EXAMPLE[1]), q0=irb6.home())
    poses = np.array([irb6.fkine(q_jpos), irb6_target(irb6, *EXAMPLE[2]),
                      irb6_target(irb6, *EXAMPLE[3])])
    tr = cartesian_via(irb6, poses, [1.0, 4.0], q0=q_jpos)
    P = irb6.fkine(tr.q)[:, :3, 3]
    assert_on_lines(P, tr.t, poses, [1.0, 4.0], 0.2)
    np.testing.assert_allclose(P[-1], poses[-1, :3, 3], atol=1e-9)
    assert_smooth(lambda dt: cartesian_via(irb6, poses, [1.0, 4.0], q0=q_jpos, dt=dt), 0.2)


def test_sparse_ik_error_under_tol_and_refined(puma):
    poses = puma_poses(puma)
    full = cartesian_via(puma, poses, [1.0, 1.2], q0=PUMA_Q0)
    target = puma.fkine(full.q)[:, :3, 3]
    for tol in (1e-4, 1e-8):
        sp = cartesian_via(puma, poses, [1.0, 1.2], q0=PUMA_Q0, ik_step=0.2, tol=tol)
        err = np.linalg.norm(puma.fkine(sp.q)[:, :3, 3] - target, axis=1)
        assert err.max() <= tol
    coarse = cartesian_via(puma, poses, [1.0, 1.2], q0=PUMA_Q0, ik_step=0.2, tol=1e-2)
    err = np.linalg.norm(puma.fkine(coarse.q)[:, :3, 3] - target, axis=1)
    assert 1e-8 < err.max() <= 1e-2          # the coarse step really is coarser


def test_unreachable_is_refused_with_the_time(puma):
    poses = puma_poses(puma)[:2].copy()
    poses[1, :3, 3] = [1.5, 0.0, 0.6]
    with pytest.raises(MotionRefused) as e:
        cartesian_via(puma, poses, [2.0], q0=PUMA_Q0)
    assert e.value.kind == "reach" and 0 < e.value.time < 2.0
    assert "leaves the workspace at t =" in str(e.value) and "mm is out of reach" in str(e.value)


def test_bad_input(puma):
    poses = puma_poses(puma)
    with pytest.raises(InputError, match="q0 does not solve"):
        cartesian_via(puma, poses, [1.0, 1.2], q0=PUMA_Q0 + 0.1)
    with pytest.raises(InputError, match="need 2 poses for 1 segment"):
        cartesian_via(puma, poses, [1.0], q0=PUMA_Q0)
    with pytest.raises(InputError, match="q0 must be 6"):
        cartesian_via(puma, poses, [1.0, 1.2], q0=[0.0])
    bad = poses.copy()
    bad[1, 3, 3] = 2.0
    with pytest.raises(InputError, match="last row"):
        cartesian_via(puma, bad, [1.0, 1.2], q0=PUMA_Q0)


def arc_case(puma):
    T0 = puma.fkine(PUMA_Q0)
    n = np.array([0.3, -0.2, 1.0])
    n /= np.linalg.norm(n)
    u = np.cross(n, [1.0, 0, 0])
    u /= np.linalg.norm(u)
    w = np.cross(n, u)
    R = 0.12
    c = T0[:3, 3] - R * u
    pts = [c + R * (np.cos(a) * u + np.sin(a) * w) for a in np.radians([0, 60, 150])]
    poses = []
    for p, a in zip(pts, [0.0, 0.1, 0.3]):
        T = T0 @ rot([0, 0, 1], a)
        T[:3, 3] = p
        poses.append(T)
    return poses, c, R, n


def test_circle_through_three_points(puma):
    (S, V, E), c, R, n = arc_case(puma)
    time, tacc = 2.0, 0.3
    tr = circular(puma, S, V, E, time, q0=PUMA_Q0, tacc=tacc)
    T = puma.fkine(tr.q)
    P = T[:, :3, 3]
    np.testing.assert_allclose(np.linalg.norm(P - c, axis=1), R, atol=1e-9)
    np.testing.assert_allclose((P - c) @ n, 0.0, atol=1e-9)
    speed = np.linalg.norm(np.diff(P, axis=0), axis=1) / np.diff(tr.t)
    assert np.linalg.norm(P - V[:3, 3], axis=1).min() <= speed.max() * 0.001
    mid = (tr.t[1:] > 2 * tacc + 0.01) & (tr.t[1:] < time - 2 * tacc - 0.01)
    np.testing.assert_allclose(speed[mid], R * np.radians(150) / (time - 2 * tacc), rtol=1e-6)
    assert speed.max() <= R * np.radians(150) / (time - 2 * tacc) * (1 + 1e-6)
    np.testing.assert_allclose(T[-1], E, atol=1e-9)
    assert tr.t[-1] == time and np.all(tr.qd[[0, -1]] == 0)
    assert_smooth(lambda dt: circular(puma, S, V, E, time, q0=PUMA_Q0, tacc=tacc, dt=dt), tacc)


def test_circle_rejects_collinear_points(puma):
    T0 = puma.fkine(PUMA_Q0)
    V, E = T0.copy(), T0.copy()
    V[0, 3] += 0.05
    E[0, 3] += 0.1
    with pytest.raises(InputError, match="collinear"):
        circular(puma, T0, V, E, 1.0, q0=PUMA_Q0)


def test_a_path_that_jumps_is_refused_as_a_singularity_at_its_sample():
    """Two reachable poses 90° of waist apart in consecutive samples: the IK reaches the
    second only with a joint step over its bound (docs/robots.md, "Inverse kinematics":
    reason "singular"), so the path is refused as a singularity at that sample's time."""
    from robolang.motion.cartesian import solve_path
    from robolang.robot import load
    ur5 = load("ur5")
    a = ur5.target_pose([0.4, 0.0, 0.4, 0.0, 0.0, np.pi])
    b = ur5.target_pose([0.0, 0.4, 0.4, 0.0, 0.0, np.pi])
    poses = np.array([a] * 10 + [b] * 10)
    t = np.arange(20) * 0.001
    q0 = ur5.ikine(a)
    with pytest.raises(MotionRefused) as e:
        solve_path(ur5, poses, t, q0)
    assert e.value.kind == "singularity" and e.value.time == pytest.approx(0.010)
    assert str(e.value).startswith("the path passes a singularity at t = 0.010 s: the tool "
                                   "pose at x 0.0 y 400.0 z 400.0 mm is not reached "
                                   "continuously"), str(e.value)
