"""URDF robots (UR5, Panda, a hand-written file) against Pinocchio's own model of the same file.

The reference models are built here directly with ``pin.buildModelFromUrdf`` and Pinocchio's
algorithms, never through robolang's class.
"""

from importlib import metadata

import numpy as np
import pinocchio as pin
import pytest

from robolang.errors import ModelError
from robolang.robot import from_arrays, load
from robolang.robot import descriptions

try:
    metadata.distribution("example-robot-data")
    HAVE_ERD = True
except metadata.PackageNotFoundError:
    HAVE_ERD = False

needs_erd = pytest.mark.skipif(not HAVE_ERD, reason="pip install -e '.[robots]'")

ROBOTS = {"ur5": ("ur_description/urdf/ur5_robot.urdf", "tool0", ()),
          "panda": ("panda_description/urdf/panda.urdf", "panda_hand_tcp",
                    ("panda_finger_joint1", "panda_finger_joint2"))}


def reference(name):
    """Pinocchio's model of the same URDF file, fingers locked at 0 (the documented rule)."""
    rel, frame, locked = ROBOTS[name]
    path = descriptions.robots_dir() / rel
    model = pin.buildModelFromUrdf(str(path))
    if locked:
        ids = [model.getJointId(j) for j in locked]
        model = pin.buildReducedModel(model, ids, pin.neutral(model))
    return model, model.createData(), model.getFrameId(frame)


def samples(model, seed, N=6):
    rng = np.random.default_rng(seed)
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    return rng.uniform(lo, hi, (N, model.nq)), rng.normal(size=(N, model.nv)), \
        rng.normal(size=(N, model.nv))


@needs_erd
@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_kinematics_equal_pinocchio(name):
    robot = load(name)
    model, data, fid = reference(name)
    q, _, _ = samples(model, 1)
    T, J = robot.fkine(q), robot.jacob0(q)
    for k in range(q.shape[0]):
        pin.forwardKinematics(model, data, q[k])
        pin.updateFramePlacements(model, data)
        assert np.abs(T[k] - data.oMf[fid].homogeneous).max() < 1e-9
        Jref = pin.computeFrameJacobian(model, data, q[k], fid, pin.LOCAL_WORLD_ALIGNED)
        assert np.abs(J[k] - Jref).max() < 1e-9
    assert np.abs(robot.fkine(q[0]) - T[0]).max() == 0.0 and robot.jacob0(q[0]).shape == (6, robot.n)


@needs_erd
@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_dynamics_equal_pinocchio(name):
    robot = load(name)
    model, data, _ = reference(name)
    q, qd, qdd = samples(model, 2)
    tau = robot.rne(q, qd, qdd)
    g = robot.gravload(q)
    M = robot.inertia(q)
    for k in range(q.shape[0]):
        assert np.abs(tau[k] - pin.rnea(model, data, q[k], qd[k], qdd[k])).max() < 1e-9
        assert np.abs(g[k] - pin.computeGeneralizedGravity(model, data, q[k])).max() < 1e-9
        Mref = pin.crba(model, data, q[k])
        Mref = np.triu(Mref) + np.triu(Mref, 1).T
        assert np.abs(M[k] - Mref).max() < 1e-9
    qdd_back = robot.accel(q, qd, tau)
    assert np.abs(qdd_back - qdd).max() < 1e-8
    # gravity elsewhere: Pinocchio's model with that gravity
    model.gravity = pin.Motion(np.array([0.0, 9.81, 0.0]), np.zeros(3))
    data = model.createData()
    assert np.abs(robot.gravload(q[0], gravity=(0, 9.81, 0))
                  - pin.computeGeneralizedGravity(model, data, q[0])).max() < 1e-9


@needs_erd
def test_panda_is_the_arm_with_fixed_fingers_and_the_urdf_drive_terms():
    robot = load("panda")
    assert robot.n == 7 and robot.names == tuple(f"panda_joint{i}" for i in range(1, 8))
    assert robot.locked == {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}
    assert robot.tool_frame == "panda_hand_tcp"
    # panda.urdf: <dynamics damping="0.003" friction="0.0"> on every arm joint
    assert np.array_equal(robot.drive_terms.viscous, np.full(7, 0.003))
    assert np.array_equal(robot.drive_terms.coulomb, np.zeros(7))
    assert robot.drive_terms.missing == ("armature",)
    # <limit effort velocity> of the file; Franka's published accelerations
    assert np.array_equal(robot.tau_max, [87, 87, 87, 87, 12, 12, 12])
    assert np.array_equal(robot.qd_max, [2.175] * 4 + [2.61] * 3)
    assert np.array_equal(robot.qdd_max, [15, 7.5, 10, 12.5, 15, 20, 20])
    assert np.array_equal(robot.qlim[:, 3], [-3.0718, -0.0698])
    q, qd = np.full(7, 0.1), np.array([1.0, -1.0, 2.0, 0.0, 0.5, -0.5, 1e-12])
    z = np.zeros(7)
    extra = robot.rne(q, qd, z, friction=True) - robot.rne(q, qd, z)
    assert np.abs(extra - 0.003 * np.array([1.0, -1.0, 2.0, 0.0, 0.5, -0.5, 0.0])).max() < 1e-12


@needs_erd
def test_ur5_limits_tool_frame_and_default_acceleration():
    robot = load("ur5")
    assert robot.tool_frame == "tool0" and robot.n == 6
    assert np.array_equal(robot.qd_max, [3.15, 3.15, 3.15, 3.2, 3.2, 3.2])
    assert np.array_equal(robot.tau_max, [150, 150, 150, 28, 28, 28])
    assert np.allclose(robot.qdd_max, robot.qd_max / 0.2)        # documented default
    assert robot.drive_terms.missing == ("armature",)          # damping/friction="0.0" given
    assert np.array_equal(robot.rne(np.zeros(6), np.ones(6), np.zeros(6), friction=True),
                          robot.rne(np.zeros(6), np.ones(6), np.zeros(6)))
    wrist = load("ur5", tool_frame="wrist_3_link")
    model, data, _ = reference("ur5")
    q = np.array([0.1, -1.0, 1.2, -0.3, 0.4, 0.5])
    pin.framesForwardKinematics(model, data, q)
    assert np.abs(wrist.fkine(q) - data.oMf[model.getFrameId("wrist_3_link")].homogeneous).max() < 1e-12
    with pytest.raises(ModelError, match="no frame 'flange'"):
        load("ur5", tool_frame="flange")


@needs_erd
def test_wire_form_round_trip_and_fingerprint():
    robot = load("panda")
    back = from_arrays(*robot.to_arrays())
    assert back.fingerprint() == robot.fingerprint() and back.n == 7
    q = np.linspace(-0.5, 0.5, 7)
    assert np.array_equal(back.fkine(q), robot.fkine(q))
    assert load("ur5").fingerprint() != load("ur10").fingerprint()


def test_missing_extra_is_one_sentence_with_the_install_command(monkeypatch):
    def missing(name):
        raise metadata.PackageNotFoundError(name)
    monkeypatch.setattr(descriptions.metadata, "distribution", missing)
    with pytest.raises(ModelError) as info:
        load("ur5")
    msg = str(info.value)
    assert "pip install -e '.[robots]'" in msg and "\n" not in msg
    assert msg.count(". ") == 0


TWO_LINK = """<?xml version="1.0"?>
<robot name="planar">
  <link name="base"/>
  <link name="upper"><inertial><origin xyz="0.25 0 0"/><mass value="2"/>
    <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
  <link name="fore"><inertial><origin xyz="0.3 0 0"/><mass value="1"/>
    <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
  <link name="hand"/>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="40" velocity="2"/></joint>
  <joint name="elbow" type="revolute"><parent link="upper"/><child link="fore"/>
    <origin xyz="0.5 0 0"/><axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="20" velocity="3"/></joint>
  <joint name="wrist" type="fixed"><parent link="fore"/><child link="hand"/><origin xyz="0.3 0 0"/></joint>
</robot>
"""


def test_own_urdf_file_by_path(tmp_path):
    f = tmp_path / "planar.urdf"
    f.write_text(TWO_LINK)
    robot = load(str(f))
    assert robot.name == "planar" and robot.names == ("shoulder", "elbow")
    assert robot.tool_frame == "hand"                      # no tool0: the last link
    assert set(robot.drive_terms.missing) == {"armature", "viscous", "coulomb"}
    assert np.array_equal(robot.qdd_max, [2 / 0.2, 3 / 0.2])
    # by hand: shoulder 90°, elbow −90° → hand at (0.3, 0.5, 0), pointing along +x
    T = robot.fkine([np.pi / 2, -np.pi / 2])
    assert np.abs(T[:3, 3] - [0.3, 0.5, 0.0]).max() < 1e-15
    assert np.abs(T[:3, :3] - np.eye(3)).max() < 1e-15
    # Jacobian by hand at q = 0: hand at (0.8, 0, 0): columns [z × p; z]
    J = robot.jacob0([0.0, 0.0])
    assert np.abs(J - np.array([[0, 0], [0.8, 0.3], [0, 0], [0, 0], [0, 0], [1, 1]])).max() < 1e-15
    # gravity along −y at q = 0, point masses at x = 0.25 and 0.8 (0.3 past the elbow):
    # g1 = 9.81·(2·0.25 + 1·0.8), g2 = 9.81·1·0.3
    g = robot.gravload([0.0, 0.0], gravity=(0, -9.81, 0))
    assert np.abs(g - 9.81 * np.array([2 * 0.25 + 0.8, 0.3])).max() < 1e-12


@pytest.mark.parametrize("text, match", [
    ("<robot", "not well-formed"),
    ("<model/>", "root element must be <robot>"),
    (TWO_LINK.replace('type="revolute"><parent link="upper"', 'type="continuous"><parent link="upper"'),
     "not a revolute or prismatic joint with limits"),
])
def test_bad_urdf_is_a_model_error(tmp_path, text, match):
    f = tmp_path / "bad.urdf"
    f.write_text(text)
    with pytest.raises(ModelError, match=match):
        load(str(f))
    with pytest.raises(ModelError, match="cannot read the URDF"):
        load(str(tmp_path / "absent.urdf"))
