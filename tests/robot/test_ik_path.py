"""Numerical IK along paths on the UR5 and the Panda: accuracy, continuity, limits, refusals.

Accuracy is measured here by hand: position ``‖p − p*‖`` and the rotation angle from
``‖R − R*‖_F = 2√2·sin(θ/2)``.
"""

from importlib import metadata

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from robolang.errors import UnreachableError
from robolang.robot import load

try:
    metadata.distribution("example-robot-data")
    HAVE_ERD = True
except metadata.PackageNotFoundError:
    HAVE_ERD = False

pytestmark = pytest.mark.skipif(not HAVE_ERD, reason="pip install -e '.[robots]'")


@pytest.fixture(scope="module")
def arms():
    return {name: load(name) for name in ("ur5", "panda")}


def errors(robot, q, T):
    """Position (m) and orientation (rad) errors of ``fkine(q)`` against ``T``, ``(N,)`` each."""
    F = robot.fkine(q)
    ep = np.linalg.norm(F[:, :3, 3] - T[:, :3, 3], axis=1)
    fro = np.linalg.norm(F[:, :3, :3] - T[:, :3, :3], axis=(1, 2))
    er = 2 * np.arcsin(np.clip(fro / (2 * np.sqrt(2)), 0, 1))
    return ep, er


def rotz(a):
    c, s = np.cos(a), np.sin(a)
    R = np.zeros(np.shape(a) + (3, 3))
    R[..., 0, 0], R[..., 0, 1], R[..., 1, 0], R[..., 1, 1], R[..., 2, 2] = c, -s, s, c, 1
    return R


def line(T0, N=1000):
    u = np.linspace(0, 1, N)
    s = 3 * u ** 2 - 2 * u ** 3
    T = np.repeat(T0[None], N, axis=0)
    T[:, :3, 3] += s[:, None] * np.array([-0.2, 0.15, -0.1])
    T[:, :3, :3] = T0[:3, :3] @ rotz(0.8 * s)        # and a turn about the tool axis
    return T


def circle(T0, N=1000, r=0.1):
    phi = np.linspace(0, 2 * np.pi, N)
    T = np.repeat(T0[None], N, axis=0)
    T[:, 0, 3] += r * (np.cos(phi) - 1)
    T[:, 1, 3] += r * np.sin(phi)
    T[:, :3, :3] = rotz(0.5 * np.sin(phi)) @ T0[:3, :3]  # swinging about the world vertical
    return T


@pytest.mark.parametrize("name", ["ur5", "panda"])
@pytest.mark.parametrize("shape", [line, circle])
def test_path_converges_continuous_inside_limits(arms, name, shape):
    robot = arms[name]
    q0 = robot.home()
    T = shape(robot.fkine(q0))
    q = robot.ikine(T, q0=q0)
    ep, er = errors(robot, q, T)
    assert ep.max() < 1e-9 and er.max() < 1e-9
    assert np.abs(q[0] - q0).max() < 1e-6                  # starts at the home branch
    assert np.abs(np.diff(q, axis=0)).max() < 0.01         # no jumps (0.3 mm per sample)
    assert np.all(q >= robot.qlim[0]) and np.all(q <= robot.qlim[1])


def test_unreachable_sample_is_named_with_its_index(arms):
    """A line out of the UR5's reach: refused at a pose within the bound of the summed link
    offsets, every pose before it solves."""
    robot = arms["ur5"]
    q0 = robot.home()
    T0 = robot.fkine(q0)
    N = 400
    T = np.repeat(T0[None], N, axis=0)
    T[:, 0, 3] += np.linspace(0, 1.5, N)
    chain = robot.kinematic_chain()
    reach = np.linalg.norm(chain._pp, axis=1).sum() + np.linalg.norm(chain._pe)
    beyond = int(np.argmax(np.linalg.norm(T[:, :3, 3], axis=1) > reach))
    with pytest.raises(UnreachableError) as info:
        robot.ikine(T, q0=q0)
    i = info.value.index
    assert info.value.reason == "unreachable" and 0 < i <= beyond
    assert f"pose {i} of {N}" in str(info.value) and "out of reach" in str(info.value)
    q = robot.ikine(T[:i], q0=q0)
    ep, er = errors(robot, q, T[:i])
    assert ep.max() < 1e-9 and er.max() < 1e-9


def test_joint_limit_is_refused_with_the_joint():
    """Shoulder pan limited to ±0.5 rad; a path that turns it from 0 to 1 rad in 200 steps
    leaves the limit at pose 101 (0.505 rad)."""
    robot = load("ur5", qlim=np.array([[-0.5] + [-6.0] * 5, [0.5] + [6.0] * 5]))
    q = np.repeat(robot.home()[None], 201, axis=0)
    q[:, 0] = np.linspace(0, 1, 201)
    with pytest.raises(UnreachableError) as info:
        robot.ikine(robot.fkine(q), q0=q[0])
    e = info.value
    assert (e.index, e.reason, e.joint) == (101, "limit", "shoulder_pan_joint")
    assert "pose 101 of 201" in str(e) and "joint limits" in str(e)


def test_no_two_pi_jump_at_the_wrist_limit(arms):
    """Wrist 3 starts at 6.0 rad (limit 2π) and the tool turns on about its own axis: the
    path is refused where wrist 3 would pass 2π, not continued at −2π + … ."""
    robot = arms["ur5"]
    q = np.repeat(robot.home()[None], 101, axis=0)
    q[:, 5] = 6.0 + np.linspace(0, 0.5, 101)              # passes 2π after 0.2832 rad
    first = int(np.argmax(q[:, 5] > 2 * np.pi))
    with pytest.raises(UnreachableError) as info:
        robot.ikine(robot.fkine(q), q0=q[0])
    assert (info.value.index, info.value.reason) == (first, "limit")
    ok = robot.ikine(robot.fkine(q[:first]), q0=q[0])
    assert np.abs(ok - q[:first]).max() < 1e-8            # the same, continuous angles


def margin_q(robot, u):
    lo, hi = robot.qlim
    return lo + (0.05 + 0.9 * np.asarray(u)) * (hi - lo)


@pytest.mark.parametrize("name", ["ur5", "panda"])
@given(u=st.lists(st.floats(0, 1), min_size=7, max_size=7))
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
def test_ik_of_fk_reaches_the_pose(arms, name, u):
    robot = arms[name]
    q = margin_q(robot, u[:robot.n])
    J = robot.jacob0(q)
    assume(np.linalg.svd(J, compute_uv=False)[-1] > 1e-2)    # away from singularities
    T = robot.fkine(q)
    qs = robot.ikine(T)
    ep, er = errors(robot, qs[None], T[None])
    assert ep[0] < 1e-9 and er[0] < 1e-9
    assert np.all(qs >= robot.qlim[0]) and np.all(qs <= robot.qlim[1])


def test_panda_pose_in_a_corner_of_its_limits(arms):
    """Five joints 5 % from a limit (found by the property above): reachable inside the
    limits from random restarts, though not from home."""
    robot = arms["panda"]
    lo, hi = robot.qlim
    q = lo + (0.05 + 0.9 * np.array([0.5, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0])) * (hi - lo)
    T = robot.fkine(q)
    qs = robot.ikine(T)
    ep, er = errors(robot, qs[None], T[None])
    assert ep[0] < 1e-9 and er[0] < 1e-9
    assert np.all(qs >= lo) and np.all(qs <= hi)


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_jump_in_the_path_is_refused_as_singular(arms, name):
    """Poses 50… are a reachable pose far from the path (joints 1–4 turned by 2, 0.3, −0.4,
    0.5 rad): continuing there needs a joint step over max_step (0.5 rad)."""
    robot = arms[name]
    h = robot.home()
    q = np.repeat(h[None], 100, axis=0)
    q[:, 0] += np.linspace(0, 0.05, 100)
    q[50:, :4] = h[:4] + np.array([2.0, 0.3, -0.4, 0.5])
    with pytest.raises(UnreachableError) as info:
        robot.ikine(robot.fkine(q), q0=h)
    assert (info.value.index, info.value.reason) == (50, "singular")
    assert "pose 50 of 100" in str(info.value) and "joint step" in str(info.value)
