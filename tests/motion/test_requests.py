"""Requests, their canonical array form, compute, with_dynamics, the thesis example."""

import numpy as np
import pytest

from robolang.errors import InputError
from robolang.motion import (CartesianRequest, CircularRequest, JointRequest, compute,
                             joint_via, request_from_arrays, request_to_arrays, with_dynamics)

from .conftest import EXAMPLE, PUMA_Q0, irb6_target


def requests(puma):
    T0 = puma.fkine(PUMA_Q0)
    T1, T2 = T0.copy(), T0.copy()
    T1[:3, 3] += [0.05, 0.05, 0.0]
    T2[:3, 3] += [0.1, 0.0, 0.02]
    return [JointRequest([PUMA_Q0, PUMA_Q0 + 0.1], [1.0]),
            CartesianRequest(np.array([T0, T1, T2]), [1.0, 1.0], PUMA_Q0, tacc=0.1),
            CircularRequest(np.array([T0, T1, T2]), 2.0, PUMA_Q0)]


def test_canonical_round_trip(puma):
    for req in requests(puma):
        kind, params, arrays = request_to_arrays(req)
        assert list(params) == sorted(params) and list(arrays) == sorted(arrays)
        assert all(isinstance(v, float) for v in params.values())
        for a in arrays.values():
            assert a.dtype == np.float64 and a.flags.c_contiguous
        back = request_from_arrays(kind, params, arrays)
        k2, p2, a2 = request_to_arrays(back)
        assert (k2, p2) == (kind, params) and list(a2) == list(arrays)
        for name in arrays:
            np.testing.assert_array_equal(a2[name], arrays[name])
        # and it plans to the same trajectory
        np.testing.assert_array_equal(compute(puma, back).q, compute(puma, req).q)


@pytest.mark.parametrize("kind, params, arrays, msg", [
    ("spline", {}, {}, "unknown request kind"),
    ("joint", {"tacc": 0.2}, {"points": np.zeros((2, 6))}, "missing fields"),
    ("joint", {"speed": 1.0}, {"points": np.zeros((2, 6)), "times": np.ones(1)}, "unknown"),
    ("joint", {}, {"points": np.zeros((3, 6)), "times": np.ones(1)}, "shape"),
    ("joint", {}, {"points": np.zeros((2, 6)), "times": np.array([np.nan])}, "NaN"),
    ("joint", {"dt": -1.0}, {"points": np.zeros((2, 6)), "times": np.ones(1)}, "positive"),
    ("joint", {}, {"points": [[0.0], [1.0]], "times": np.ones(1)}, "numpy array"),
    ("circular", {"time": 1.0}, {"poses": np.zeros((2, 4, 4)), "q0": np.zeros(6)}, "shape"),
])
def test_from_arrays_validates(kind, params, arrays, msg):
    with pytest.raises(InputError, match=msg):
        request_from_arrays(kind, params, arrays)


def test_requests_are_immutable(puma):
    req = requests(puma)[0]
    with pytest.raises(ValueError):
        req.points[0, 0] = 1.0
    with pytest.raises(AttributeError):
        req.tacc = 0.1


def test_with_dynamics_is_rne_and_fkine(puma):
    tr = with_dynamics(puma, joint_via([PUMA_Q0, PUMA_Q0 + 0.3], [1.5]))
    np.testing.assert_array_equal(
        tr.tau, puma.rne(tr.q, tr.qd, tr.qdd, armature=True, friction=True))
    np.testing.assert_array_equal(tr.T, puma.fkine(tr.q))


def test_thesis_example_program_computes_and_checks(irb6):
    """SPEC §1: JVIA, JPOS, CVIA, CPOS from home, inside the IRB-6's limits."""
    home = irb6.home()
    q = [irb6.ikine(irb6_target(irb6, *tg), q0=home) for tg in EXAMPLE[:2]]
    jpos = compute(irb6, JointRequest(np.array([home, q[0], q[1]]), [2.0, 3.0]))
    np.testing.assert_array_equal(jpos.q[-1], q[1])
    assert jpos.t[-1] == 5.0 and jpos.tau.shape == (5001, 5) and jpos.T.shape == (5001, 4, 4)
    poses = np.array([jpos.T[-1], irb6_target(irb6, *EXAMPLE[2]), irb6_target(irb6, *EXAMPLE[3])])
    cpos = compute(irb6, CartesianRequest(poses, [1.0, 4.0], jpos.q[-1]))
    np.testing.assert_allclose(cpos.T[-1][:3, 3], poses[-1][:3, 3], atol=1e-12)
    assert cpos.t[-1] == 5.0
    # feedforward torques hold the arm against gravity at the end
    np.testing.assert_allclose(cpos.tau[-1], irb6.gravload(cpos.q[-1]), atol=1e-9)
