"""Paul's drive transform: D(0) = I, TA·D(1) = TB, and the parametrisation."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from robolang.errors import InputError
from robolang.motion import drive_params, drive_transform

SET = settings(max_examples=60, deadline=None)


def pose(quat, p):
    w, x, y, z = np.asarray(quat) / np.linalg.norm(quat)
    R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, p
    return T


quats = st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(
    lambda q: np.linalg.norm(q) > 0.1)
vecs = st.lists(st.floats(-2, 2), min_size=3, max_size=3)


@SET
@given(quats, vecs, quats, vecs)
def test_identities(qa, pa, qb, pb):
    TA, TB = pose(qa, pa), pose(qb, pb)
    prm = drive_params(TA, TB)
    np.testing.assert_allclose(drive_transform(prm, 0.0), np.eye(4), atol=1e-15)
    np.testing.assert_allclose(TA @ drive_transform(prm, 1.0), TB, atol=1e-12)
    assert 0.0 <= prm[3] <= np.pi


@SET
@given(quats, vecs, quats, vecs, st.floats(0, 1))
def test_translation_is_linear_and_rotation_minimal(qa, pa, qb, pb, r):
    TA, TB = pose(qa, pa), pose(qb, pb)
    prm = drive_params(TA, TB)
    D = drive_transform(prm, np.array([r, 1.0]))
    assert D.shape == (2, 4, 4)
    pos = (TA @ D[0])[:3, 3]
    np.testing.assert_allclose(pos, TA[:3, 3] + r * (TB[:3, 3] - TA[:3, 3]), atol=1e-12)
    # the approach vector turns in the plane of the start and end approach vectors
    a = (TA @ D[0])[:3, 2]
    n = np.cross(TA[:3, 2], TB[:3, 2])
    if np.linalg.norm(n) > 1e-6:
        assert abs(a @ n) / np.linalg.norm(n) < 1e-9


@pytest.mark.parametrize("R", [np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, -1.0, 1.0]),
                               np.eye(3)])
def test_degenerate_rotations(R):
    TB = np.eye(4)
    TB[:3, :3] = R
    prm = drive_params(np.eye(4), TB)
    np.testing.assert_allclose(drive_transform(prm, 1.0), TB, atol=1e-12)


def test_bad_input():
    with pytest.raises(InputError, match="shape"):
        drive_params(np.eye(3), np.eye(4))
    bad = np.eye(4)
    bad[0, 0] = 2.0
    with pytest.raises(InputError, match="rotation"):
        drive_params(np.eye(4), bad)
    with pytest.raises(InputError):
        drive_transform([0, 0, 0, np.nan, 0, 0], 0.5)
