"""KUKA x y z a b c poses, checked against matrices derived by hand (docs/robots.md)."""

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from robolang.errors import InputError
from robolang.robot import XYZABC, load, pose_from_xyzabc, xyzabc_from_pose

C30, S30 = np.sqrt(3) / 2, 0.5


def test_tool_straight_down():
    T = pose_from_xyzabc([0.4, 0.2, 0.4, 0.0, 0.0, np.pi])
    assert np.abs(T - np.array([[1, 0, 0, 0.4], [0, -1, 0, 0.2], [0, 0, -1, 0.4],
                                [0, 0, 0, 1]])).max() < 1e-15


def test_worked_example_of_the_docs():
    """a = 90°, b = 30°, c = 180° (docs/robots.md): Rz(90°)·Ry(30°)·Rx(180°) by hand."""
    v = np.array([0.4, 0.2, 0.4, np.pi / 2, np.pi / 6, np.pi])
    R = np.array([[0.0, 1.0, 0.0], [C30, 0.0, -S30], [-S30, 0.0, -C30]])
    T = pose_from_xyzabc(v)
    assert np.abs(T[:3, :3] - R).max() < 1e-15 and np.array_equal(T[:3, 3], v[:3])
    back = xyzabc_from_pose(T)
    assert np.abs(back - v).max() < 1e-15


def test_single_rotations():
    a = 0.7
    Rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    Ry = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    Rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    for v, R in (([0, 0, 0, a, 0, 0], Rz), ([0, 0, 0, 0, a, 0], Ry), ([0, 0, 0, 0, 0, a], Rx)):
        assert np.abs(pose_from_xyzabc(v)[:3, :3] - R).max() < 1e-15
    # order: z first, then the new y, then the new x (intrinsic) = Rz·Ry·Rx
    assert np.abs(pose_from_xyzabc([0, 0, 0, a, a, a])[:3, :3] - Rz @ Ry @ Rx).max() < 1e-15


def test_gimbal_lock_puts_the_vertical_rotation_in_a():
    for b in (np.pi / 2, -np.pi / 2):
        T = pose_from_xyzabc([0, 0, 0, 0.5, b, 0.2])
        v = xyzabc_from_pose(T)
        assert v[5] == 0.0 and abs(v[4] - b) < 1e-12
        # b = +90°: only a − c is fixed (0.3); b = −90°: a + c (0.7)
        assert abs(v[3] - (0.3 if b > 0 else 0.7)) < 1e-12
        assert np.abs(pose_from_xyzabc(v) - T).max() < 1e-12


angle = st.floats(-np.pi, np.pi, allow_nan=False)


@given(st.floats(-2, 2), angle, st.floats(-np.pi / 2, np.pi / 2), angle)
@settings(max_examples=100, deadline=None)
def test_round_trip(x, a, b, c):
    v = np.array([x, -x, 0.5, a, b, c])
    T = pose_from_xyzabc(v)
    assert np.abs(pose_from_xyzabc(xyzabc_from_pose(T)) - T).max() < 1e-9
    assume(abs(abs(b) - np.pi / 2) > 1e-6 and abs(abs(a) - np.pi) > 1e-9 and abs(abs(c) - np.pi) > 1e-9)
    assert np.abs(xyzabc_from_pose(T) - v).max() < 1e-9


def test_batches_and_bad_input():
    v = np.array([[0, 0, 0, 0, 0, np.pi], [1, 2, 3, 0.1, 0.2, 0.3]])
    T = pose_from_xyzabc(v)
    assert T.shape == (2, 4, 4) and np.array_equal(T[1], pose_from_xyzabc(v[1]))
    assert xyzabc_from_pose(T).shape == (2, 6)
    with pytest.raises(InputError, match="x y z a b c"):
        pose_from_xyzabc([1, 2, 3])
    with pytest.raises(InputError, match="non-finite"):
        pose_from_xyzabc([0, 0, 0, np.nan, 0, 0])


def test_robots_carry_their_target_form():
    irb6 = load("irb6")
    assert irb6.target_form.names == ("x", "y", "z", "t4", "t5")
    assert irb6.target_form.units == ("m", "m", "m", "rad", "rad") and len(irb6.target_form) == 5
    assert load("puma560").target_form == XYZABC
    assert XYZABC.names == ("x", "y", "z", "a", "b", "c")
