"""URDF robots in the viewer: drawn with their visual meshes where Pinocchio puts the links,
rebuilt from a recording, meshes only from this machine, a clear sentence without yourdfpy."""

import sys
import textwrap

import numpy as np
import pinocchio as pin
import pytest

from robolang.control.recording import Recorder, Recording
from robolang.errors import ModelError
from robolang.robot import load
from robolang.robot.meshes import MISSING_YOURDFPY, load_visual
from robolang.viewer import Viewer
from robolang.viewer.geometry import quat_to_matrix
from robolang.viewer.scene import MeshRobotView, RobotView

from .synth import synth_recording

pytest.importorskip("yourdfpy")
try:
    UR5 = load("ur5")
except ModelError as exc:  # the robots extra
    pytest.skip(f"needs the robots extra: {exc}", allow_module_level=True)


@pytest.fixture(scope="module")
def viewer():
    v = Viewer(port=0, verbose=False)
    yield v
    v.close()


def _pose(handle) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = quat_to_matrix(np.asarray(handle.wxyz))
    T[:3, 3] = handle.position
    return T


def _scene_link_poses(view: MeshRobotView) -> dict[str, np.ndarray]:
    """World pose of every URDF link node, composed along its scene path from the nodes'
    own (local) poses: mesh root (the base) · each joint frame on the way."""
    local = {h.name: _pose(h) for h in view.urdf._joint_frames}
    root = _pose(view.mesh_root)
    out = {}
    for name in local:
        parts = name.split("/")
        T = root.copy()
        for k in range(len(parts)):
            prefix = "/".join(parts[: k + 1])
            if prefix in local:
                T = T @ local[prefix]
        out[parts[-1]] = T
    return out


def test_ur5_meshes_stand_where_pinocchio_puts_the_links(viewer):
    """At sampled times the URDF link nodes' world poses equal Pinocchio's placements of
    those links (a model built directly from the same URDF file) times the robot's base."""
    from robolang.robot.descriptions import urdf_path

    rec = synth_recording(UR5, duration=1.0)
    viewer.load(rec)
    assert isinstance(viewer.actual, MeshRobotView) and len(viewer.actual.urdf._meshes) > 5
    model = pin.buildModelFromUrdf(str(urdf_path("ur5")))
    data = model.createData()
    for t in (0.1, 0.55, 1.0):
        i = viewer.show_time(t)
        q = np.zeros(model.nq)
        for name, value in zip(UR5.names, rec.q[i]):
            q[model.joints[model.getJointId(name)].idx_q] = value
        pin.framesForwardKinematics(model, data, q)
        poses = _scene_link_poses(viewer.actual)
        assert len(poses) >= 6
        for link, T in poses.items():
            ref = UR5.base @ data.oMf[model.getFrameId(link)].homogeneous
            np.testing.assert_allclose(T, ref, atol=1e-9)


def test_the_recording_says_which_robot_and_view_rebuilds_it(tmp_path, viewer):
    """A UR5 run saved and loaded: the recording names the robot (kind, built-in name, the
    URDF text), ``Recording.robot()`` is the UR5 again, and the viewer draws its meshes."""
    rec = synth_recording(UR5, duration=0.5)
    rec.save(tmp_path / "ur5.npz")
    back = Recording.load(tmp_path / "ur5.npz")
    assert back.robot_meta["kind"] == "urdf" and back.robot_meta["model_key"] == "ur5"
    robot = back.robot()
    assert back.robot_meta["urdf"] == robot.urdf == UR5.urdf
    np.testing.assert_allclose(robot.fkine(rec.q[::50]), UR5.fkine(rec.q[::50]), atol=1e-12)
    viewer.load(back)
    assert isinstance(viewer.actual, MeshRobotView)
    assert isinstance(viewer.reference, MeshRobotView)


def _user_robot(tmp_path):
    """A two-joint URDF in tmp/mypkg/urdf with meshes beside it: one relative, one by
    package://, one on the web (never fetched)."""
    import trimesh

    meshes = tmp_path / "mypkg" / "meshes"
    meshes.mkdir(parents=True)
    trimesh.creation.box((0.1, 0.1, 0.4)).export(meshes / "upper.stl")
    trimesh.creation.box((0.08, 0.08, 0.3)).export(meshes / "lower.stl")
    udir = tmp_path / "mypkg" / "urdf"
    udir.mkdir()
    (udir / "arm.urdf").write_text(textwrap.dedent("""\
        <?xml version="1.0"?>
        <robot name="arm">
          <link name="base"><visual><geometry><mesh filename="http://example.invalid/base.stl"/></geometry></visual></link>
          <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
            <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="2"/></joint>
          <link name="l1"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
            <visual><origin xyz="0 0 0.2"/><geometry><mesh filename="../meshes/upper.stl"/></geometry></visual></link>
          <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
            <origin xyz="0 0 0.4"/><axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="10" velocity="2"/></joint>
          <link name="l2"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
            <visual><origin xyz="0 0 0.15"/><geometry><mesh filename="package://mypkg/meshes/lower.stl"/></geometry></visual></link>
        </robot>
        """))
    return udir / "arm.urdf"


def test_a_user_urdf_is_drawn_with_the_meshes_beside_it(tmp_path, viewer, capsys):
    """Meshes next to the URDF (relative and package://) are drawn, from a recording too
    (its ``robot_dir``); a web address is not fetched: the viewer says so once."""
    path = _user_robot(tmp_path)
    robot = load(str(path))
    assert robot.urdf_dir == str(path.parent.resolve())
    rec = Recorder(robot, robot.n, name="arm")
    q = np.array([[0.0, 0.0], [0.5, -0.4]])
    rec.samples(np.array([0.0, 0.1]), q, q, np.zeros((2, 2)), np.zeros((2, 2)), [1, 1], [10, 10])
    recording = rec.recording({})
    recording.save(tmp_path / "arm.npz")
    back = Recording.load(tmp_path / "arm.npz")
    assert back.robot_dir == robot.urdf_dir
    viewer.load(back)
    view = viewer.actual
    assert isinstance(view, MeshRobotView)
    assert len(view.urdf._meshes) == 2
    assert view.missing_meshes == ("http://example.invalid/base.stl",)
    err = capsys.readouterr().err
    assert err.count("not on this machine") == 1 and "http://example.invalid/base.stl" in err
    # without the directory (a URDF given as text) the relative meshes are not found
    urdf = load_visual(type(robot)(robot.urdf))
    assert len(urdf.robolang_missing_meshes) == 3


def test_without_yourdfpy_one_sentence_and_the_robot_from_its_shapes(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "yourdfpy", None)
    with pytest.raises(ModelError) as info:
        load_visual(UR5)
    assert str(info.value) == MISSING_YOURDFPY
    assert "pip install -e '.[robots]'" in str(info.value)
    with Viewer(port=0, verbose=False, robot=UR5) as v:
        assert type(v.actual) is RobotView
        v.show_time(0.0)
    assert capsys.readouterr().err.count(MISSING_YOURDFPY) == 1


def test_dh_robots_have_no_urdf_visual():
    assert load_visual(load("irb6")) is None and load_visual(load("puma560")) is None


def test_the_pandas_own_hand_shows_the_gripper_state(viewer):
    """The Panda's fingers (prismatic, 0 to 0.04 m in its URDF) are its gripper: open at
    grip 0 (0.04 m), closed at grip 1 (0 m); no primitive gripper is added. The UR5, which
    has no hand, gets the primitive one (palm and two fingers)."""
    panda = load("panda")
    rec = synth_recording(panda, duration=1.0)       # grip 0 before 0.5 s, 1 after
    viewer.load(rec)
    view = viewer.actual
    assert isinstance(view, MeshRobotView) and view.parts == []
    names = list(view.urdf._urdf.actuated_joint_names)
    finger = names.index("panda_finger_joint1")
    assert view._hand.tolist() == [n == "panda_finger_joint1" for n in names]
    viewer.show_time(0.2)
    assert view.urdf._urdf.cfg[finger] == pytest.approx(0.04)
    viewer.show_time(0.9)
    assert view.urdf._urdf.cfg[finger] == pytest.approx(0.0)
    viewer.load(synth_recording(UR5, duration=0.5))
    assert sorted(p.name for p in viewer.actual.parts) == ["finger_left", "finger_right", "palm"]


def test_a_mesh_ghost_shows_only_when_it_stands_apart(viewer):
    """The UR5's ghost (its meshes, translucent) is hidden while the reference's frames are
    within 10 mm of the robot's, shown once the *Ghost error ×* scale takes them further."""
    rec = synth_recording(UR5, duration=1.0, lag=0.005)
    viewer.load(rec)
    i = viewer.show_time(0.5)
    gap = np.linalg.norm(UR5.fkine_all(rec.q_ref[i])[:, :3, 3]
                         - UR5.fkine_all(rec.q[i])[:, :3, 3], axis=1).max()
    assert 0.0 < gap < 0.01
    assert not viewer.reference.visible
    k = 2.0 * 0.01 / gap                                 # the ghost drawn 20 mm away
    viewer.sl_error.value = k
    viewer.show_time(0.5)
    assert viewer.reference.visible
    viewer.sl_error.value = 1.0
    viewer.show_time(0.5)
    assert not viewer.reference.visible


def _links_in_box(q, centre, size):
    """The UR5 links whose URDF <collision> shapes touch the box (m) at ``q``: Pinocchio and
    coal directly on the URDF file, not robolang.scene."""
    import coal

    from robolang.robot.descriptions import robots_dir, urdf_path
    model = pin.buildModelFromUrdf(str(urdf_path("ur5")))
    geom = pin.buildGeomFromUrdf(model, str(urdf_path("ur5")), pin.GeometryType.COLLISION,
                                 package_dirs=[str(robots_dir().parent.parent)])
    data, gdata = model.createData(), geom.createData()
    qm = np.zeros(model.nq)
    for name, value in zip(UR5.names, q):
        qm[model.joints[model.getJointId(name)].idx_q] = value
    pin.updateGeometryPlacements(model, data, geom, gdata, qm)
    box, place = coal.Box(*size), coal.Transform3s(np.eye(3), np.asarray(centre, float))
    out = set()
    for i, go in enumerate(geom.geometryObjects):
        M = gdata.oMg[i]
        if coal.collide(go.geometry, coal.Transform3s(M.rotation, M.translation), box, place,
                        coal.CollisionRequest(), coal.CollisionResult()):
            out.add(model.frames[go.parentFrame].name)
    return out, model, data


def test_a_ur5_link_in_an_obstacle_is_drawn_red(viewer):
    """A box where the UR5's wrist stands half way through a run: at that time the viewer's
    red links are the links whose URDF collision shapes touch the box (coal directly), each
    drawn by a red copy posed where Pinocchio puts the link; at the start, with the wrist
    elsewhere, none is red and the copies are hidden."""
    from robolang.viewer.cellview import RED

    rec = synth_recording(UR5, duration=1.0)
    i_mid = int(np.argmin(np.abs(rec.t - 0.5)))
    wrist = UR5.fkine(rec.q[i_mid])[:3, 3]
    centre, size = wrist, (0.08, 0.08, 0.08)
    rec.markers.append({"kind": "scene", "t": 0.0, "floor": False, "clearance": 0.0,
                        "obstacles": [{"shape": "box", "name": "Block", "centre": list(centre),
                                       "size": list(size)}]})
    viewer.load(rec)
    i = viewer.show_time(0.5)
    want, model, data = _links_in_box(rec.q[i], centre, size)
    assert "wrist_3_link" in want
    assert viewer.red_links == frozenset(want)
    view = viewer.actual
    assert set(view.red_links) == want
    qm = np.zeros(model.nq)
    for name, value in zip(UR5.names, rec.q[i]):
        qm[model.joints[model.getJointId(name)].idx_q] = value
    pin.framesForwardKinematics(model, data, qm)
    for link in want:
        node = view.red_nodes[link]
        if node is None:            # a link without a visual mesh
            continue
        assert node.visible and tuple(node.color) == RED
        ref = data.oMf[model.getFrameId(link)].homogeneous
        np.testing.assert_allclose(_pose(view.mesh_root) @ _pose(node), UR5.base @ ref, atol=1e-9)
    i0 = viewer.show_time(0.0)
    assert _links_in_box(rec.q[i0], centre, size)[0] == set()
    assert viewer.red_links == frozenset()
    assert all(not n.visible for n in view.red_nodes.values() if n is not None)
