"""The generated straight-line RNEA (robolang.robot.rnea_program) against Pinocchio's own
``rnea``, sample by sample, on every built-in model, other bases and gravities, chunked
batches, and the robot's ``rne`` on the long-batch path (docs/performance.md, "Trajectory
engine")."""

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import robolang.robot.dynamics as dynamics
import robolang.robot.rnea_program as rp
from robolang.robot import load
from robolang.robot.dh import rotx, rotz, transl
from robolang.robot.irb6 import IRB6
from robolang.robot.robot import Robot
from robolang.robot.rnea_program import rnea_program

MODELS = ("irb6", "puma560", "stanford", "ur5", "panda")


@pytest.fixture(scope="module")
def models():
    out = {}
    for name in MODELS:
        robot = load(name)
        out[name] = (robot, robot._dynamics._get(False, (0.0, 0.0, -9.81))[0])
    return out


def _pinocchio(model, q, qd, qdd):
    data = model.createData()
    return np.array([pin.rnea(model, data, q[k], qd[k], qdd[k]) for k in range(q.shape[0])])


def _states(seed, N, n, scale=(3.0, 3.0, 10.0)):
    rng = np.random.default_rng(seed)
    return [rng.uniform(-s, s, (N, n)) for s in scale]


@given(name=st.sampled_from(MODELS), seed=st.integers(0, 2**32 - 1),
       N=st.integers(1, 40))
@settings(max_examples=60, deadline=None)
def test_program_equals_pinocchio_rnea(models, name, seed, N):
    robot, model = models[name]
    q, qd, qdd = _states(seed, N, robot.n)
    prog = rnea_program(model)
    assert prog is not None
    ref = _pinocchio(model, q, qd, qdd)
    got = prog(q, qd, qdd)
    assert got.shape == (N, robot.n)
    assert np.abs(got - ref).max() <= 1e-12 * max(1.0, np.abs(ref).max())


@given(seed=st.integers(0, 2**32 - 1), gx=st.floats(-10, 10), gy=st.floats(-10, 10),
       gz=st.floats(-10, 10), a=st.floats(-3, 3), b=st.floats(-3, 3))
@settings(max_examples=30, deadline=None)
def test_program_with_any_base_and_gravity(seed, gx, gy, gz, a, b):
    """A tilted, shifted base and gravity in any direction, standard and modified DH (the
    IRB-6's and the Stanford arm's tables): still Pinocchio's torques."""
    base = transl(0.1, -0.2, 0.3) @ rotz(a) @ rotx(b)
    for dyn in (IRB6().dyn, load("stanford").dyn):
        for convention in ("standard", "modified"):
            robot = Robot.from_dyn(dyn, base=base, convention=convention)
            _check(robot, (gx, gy, gz), seed)


def _check(robot, gravity, seed):
    model = robot._dynamics._get(False, gravity)[0]
    q, qd, qdd = _states(seed, 7, robot.n)
    ref = _pinocchio(model, q, qd, qdd)
    got = rnea_program(model)(q, qd, qdd)
    assert np.abs(got - ref).max() <= 1e-12 * max(1.0, np.abs(ref).max())


def test_chunks_and_padding(models, monkeypatch):
    """Batches split over several chunks (a short last one padded) give the same torques."""
    robot, model = models["irb6"]
    monkeypatch.setattr(rp, "CHUNK", 300)
    q, qd, qdd = _states(5, 1001, robot.n)
    prog = rnea_program(model)
    ref = _pinocchio(model, q, qd, qdd)
    assert np.abs(prog(q, qd, qdd) - ref).max() <= 1e-12 * np.abs(ref).max()
    # a second call of another length reuses or rebuilds buffers, never mixes them up
    assert np.abs(prog(q[:257], qd[:257], qdd[:257]) - ref[:257]).max() <= 1e-12 * np.abs(
        ref).max()


def test_rne_of_a_long_batch_uses_the_program_and_matches_per_sample(models):
    """robot.rne from _PROGRAM_MIN samples on (the program) equals rne sample by sample
    (Pinocchio's rnea), drive terms included."""
    robot, model = models["irb6"]
    N = dynamics._PROGRAM_MIN + 17
    q, qd, qdd = _states(9, N, robot.n)
    assert robot._dynamics._program(model, (0.0, 0.0, -9.81)) is not None
    big = robot.rne(q, qd, qdd, armature=True, friction=True)
    one = np.array([robot.rne(q[k], qd[k], qdd[k], armature=True, friction=True)
                    for k in range(N)])
    assert np.abs(big - one).max() <= 1e-12 * np.abs(one).max()


def test_folding_leaves_out_zero_parameters(models):
    """The IRB-6's axis-aligned joints, centres of mass on one axis and diagonal inertias
    fold away: far fewer operations than a model with every parameter non-zero, and no
    sine or cosine of the waist angle (its axis is along gravity)."""
    robot, model = models["irb6"]
    prog = rnea_program(model)
    full = model.copy()
    rng = np.random.default_rng(0)
    for j in range(1, full.njoints):
        A = rng.uniform(0.1, 1.0, (3, 3))
        full.inertias[j] = pin.Inertia(1.0 + j, rng.uniform(0.1, 0.3, 3), A @ A.T)
    dense = rnea_program(full)
    assert prog.n_ops < 0.75 * dense.n_ops
    assert 0 not in {j for j, _, _ in prog._trig}


def test_no_program_for_other_joints():
    """A joint that is not an axis-aligned revolute or prismatic one (here spherical)
    leaves the model to Pinocchio."""
    model = pin.Model()
    j = model.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    model.appendBodyToJoint(j, pin.Inertia.Random(), pin.SE3.Identity())
    assert rnea_program(model) is None


@pytest.mark.parametrize("name", ["irb6", "puma560", "stanford"])
def test_long_batch_rne_against_the_robotics_toolbox(name):
    """A second implementation: the Toolbox's batched rne of the same DH model, on a
    batch long enough for the program."""
    rtb = pytest.importorskip("roboticstoolbox",
                              reason="roboticstoolbox-python (extra 'bench') is not installed")
    from spatialmath import SE3
    robot = load(name)
    links = [(rtb.PrismaticDH if r[4] else rtb.RevoluteDH)(
        alpha=r[0], a=r[1], **({"theta": r[2], "offset": r[3]} if r[4] else
                               {"d": r[3], "offset": r[2]}),
        m=r[5], r=r[6:9], I=r[9:15], Jm=r[15], G=r[16], B=r[17], Tc=[r[18], r[19]])
        for r in robot.dyn]
    peer = rtb.DHRobot(links, tool=SE3(robot.tool, check=False))
    q, qd, qdd = _states(11, dynamics._PROGRAM_MIN + 3, robot.n, (1.0, 1.0, 3.0))
    if name == "stanford":
        q[:, 2] = 0.5 + 0.2 * q[:, 2]
    ref = peer.rne(q, qd, qdd)
    got = robot.rne(q, qd, qdd, armature=True, friction=True)
    assert np.abs(got - ref).max() <= 1e-9 * max(1.0, np.abs(ref).max())


def test_a_batchs_torques_do_not_depend_on_what_the_process_traced_before():
    """robolang.robot.dynamics: whether a batch runs the program depends on its length
    alone, so the same motion gives the same bits in a fresh process (a compute-server
    job) as in one that traced the model before (a run and a prefetched run record the
    same motion bit for bit)."""
    robot = load("puma560")
    g = (0.0, 0.31, -9.7)          # a gravity no other test uses: a model of its own
    model = robot._dynamics._get(False, g)[0]
    assert not rp.program_traced(model)
    N = dynamics._PROGRAM_MIN + 5
    q, qd, qdd = _states(4, N, robot.n)
    first = robot.rne(q, qd, qdd, gravity=g)
    assert rp.program_traced(model)
    second = load("puma560").rne(q, qd, qdd, gravity=g)
    assert np.array_equal(first, second)
    want = _pinocchio(model, q, qd, qdd)
    np.testing.assert_allclose(first, want, rtol=0, atol=1e-12 * np.abs(want).max())


def test_a_twin_robot_reuses_the_program():
    """Another robot of the same content (a compute-server job builds its robot from the
    INIT) finds the program traced for the first."""
    g = (0.0, -0.27, -9.75)
    a, b = load("stanford"), load("stanford")
    ma = a._dynamics._get(False, g)[0]
    assert not rp.program_traced(ma)
    z = np.zeros((dynamics._PROGRAM_MIN, a.n))
    a.rne(z, z, z, gravity=g)
    assert rp.program_traced(ma)
    mb = b._dynamics._get(False, g)[0]
    assert mb is not ma and rp.program_traced(mb)
    assert b._dynamics._program(mb, g) is a._dynamics._program(ma, g)


def test_the_zygote_traces_the_default_robot_before_it_is_ready_and_the_rest_when_idle():
    """docs/protocol.md: the server's zygote traces the IRB-6's program before it says it
    is ready and the other built-in robots' once it is idle, so that its jobs (forked
    after) find them."""
    import subprocess
    import sys
    code = ("from robolang.server.worker import _preload, _idle_preload\n"
            "from robolang.robot import load\n"
            "from robolang.robot.rnea_program import program_traced\n"
            "def model(name):\n"
            "    return load(name)._dynamics._get(False, (0.0, 0.0, -9.81))[0]\n"
            "_preload()\n"
            "before = program_traced(model('irb6')), program_traced(model('puma560'))\n"
            "_idle_preload()\n"
            "print(*before, program_traced(model('puma560')))\n"
            "import os, sys; sys.stdout.flush(); os._exit(0)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, check=True).stdout
    assert out.split() == ["True", "False", "True"]
