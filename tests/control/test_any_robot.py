"""The controller and the language on robots other than the IRB-6 (docs/robots.md,
"In the language"): 6-axis targets x y z a b c, JANG in the robot's own joint angles, TOOL
with any offset, the servo gains and the collision shapes of URDF robots.

Expected values come from Pinocchio's own model built directly from the URDF file and
from Pinocchio's roll-pitch-yaw matrices, never from robolang's kinematics."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from robolang.control import Controller
from robolang.control.cell import Cell
from robolang.errors import RobolangError
from robolang.lang import Interpreter, parse
from robolang.robot import load
from robolang.robot.descriptions import urdf_path
from robolang.scene import CollisionRefused

ROOT = Path(__file__).resolve().parents[2]


def kuka(a, b, c):
    """Rz(a)·Ry(b)·Rx(c) (rad), by Pinocchio: rpyToMatrix(r, p, y) = Rz(y)·Ry(p)·Rx(r)."""
    return pin.rpy.rpyToMatrix(c, b, a)


def pinocchio_tool(name, frame, q):
    """The pose of ``frame`` at ``q`` in Pinocchio's model of the robot's URDF file."""
    model = pin.buildModelFromUrdf(str(urdf_path(name)))
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.asarray(q, dtype=float))
    return data.oMf[model.getFrameId(frame)]


TARGETS = [(400, 200, 400, 0, 0, 180), (350, -250, 300, 30, 20, 170),
           (450, 100, 250, -60, -15, -160)]


@pytest.fixture(scope="module")
def ur5_run():
    """Each JPOS of TARGETS run (checked, with the compute server) on the UR5, and the
    joint angles the controller ends each at (JHERE, degrees, unrounded)."""
    robot = load("ur5")
    ends = []
    with Controller(robot, check_only=True) as c:
        for k, tg in enumerate(TARGETS):
            text = ('10 ROBOT "UR5"\n' + ("20 IPRETRAJ\n" if k == 0 else "")
                    + f"30 JPOS {' '.join(str(v) for v in tg)} 2\n")
            Interpreter(parse(text), c, output=lambda s: None).run()
            ends.append(np.radians(c.jhere()))
        sources = [m["source"] for m in c.report()["motions"]]
    return ends, sources


@pytest.mark.parametrize("k", range(len(TARGETS)))
def test_jpos_xyzabc_ends_at_that_pose_on_the_ur5(ur5_run, k):
    ends, sources = ur5_run
    assert sources[k] == "server"            # the compute server took the URDF robot
    x, y, z, a, b, c = TARGETS[k]
    M = pinocchio_tool("ur5", "tool0", ends[k])
    assert np.linalg.norm(M.translation - np.array([x, y, z]) / 1000.0) < 1e-6
    R = kuka(*np.radians([a, b, c]))
    assert np.linalg.norm(pin.log3(R.T @ M.rotation)) < 1e-6


def test_zero_zero_180_points_the_tool_straight_down(ur5_run):
    ends, _ = ur5_run
    M = pinocchio_tool("ur5", "tool0", ends[0])
    assert np.allclose(M.rotation[:, 2], [0.0, 0.0, -1.0], atol=1e-6)


def test_jang_takes_the_urdf_joint_angles_and_jhere_gives_them_back():
    robot = load("panda")
    q = (10.0, -40.0, 5.0, -130.0, 3.0, 95.0, 40.0)
    with Controller(robot, check_only=True) as c:
        c.jang(q, 2.0)
        assert np.allclose(c.jhere(), q, atol=1e-9)
        here = c.here()
    M = pinocchio_tool("panda", "panda_hand_tcp", np.radians(q + (0.0, 0.0)))
    assert np.allclose(np.array(here[:3]) / 1000.0, M.translation, atol=1e-9)
    assert np.linalg.norm(pin.log3(kuka(*np.radians(here[3:])).T @ M.rotation)) < 1e-9


def test_tool_offset_moves_the_tcp_in_the_flange_frame():
    robot = load("ur5")
    d = np.array([10.0, -20.0, 150.0])
    with Controller(robot, check_only=True) as c:
        c.tool(*d)
        here = c.here()
    M = pinocchio_tool("ur5", "tool0", robot.home())
    assert np.allclose(np.array(here[:3]) / 1000.0, M.act(d / 1000.0), atol=1e-9)


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_a_motion_into_the_floor_is_refused_by_the_urdf_collision_shapes(name):
    robot = load(name)
    cell = Cell(robot)
    home = robot.home()
    cell.check(np.array([home, home]), np.array([0.0, 0.001]), 0.0)   # at rest: clean
    low = robot.ikine(robot.target_pose([0.45, 0.0, -0.05, 0.0, 0.0, np.pi]), q0=home)
    with pytest.raises(CollisionRefused, match="FLOOR"):
        cell.check(np.array([home, low]), np.array([0.0, 1.0]), 0.0)


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_servo_on_urdf_robots_tracks_without_saturation(name):
    """The default gains (the smallest effective inertia, docs/control.md) keep the Panda's
    coupled axes 1 and 3 stable: from the largest diagonal inertia they saturate."""
    robot = load(name)
    with Controller(robot) as c:
        c.jpos((450, -150, 350, 0, 0, 180), 1.5)
        c.jpos((450, 150, 300, 0, 0, 180), 1.5)
        p = c.report()["program"]
    assert p["clean"], p
    assert p["max_tool_error_mm"] < 5.0


def test_check_refuses_a_wrong_count_naming_the_robots_form(tmp_path):
    prog = tmp_path / "five.rob"
    prog.write_text("10 JPOS 400 200 400 0 180\n20 JPOS 400 200 400 0 0 180\n")
    for cmd in ("check", "run"):
        p = subprocess.run([sys.executable, "-m", "robolang", cmd, "--robot", "ur5",
                            str(prog), "--no-cache"], cwd=ROOT, capture_output=True,
                           text=True, timeout=300)
        assert p.returncode == 1
        assert "the UR5 takes a target x y z a b c (6 values), got 5" in p.stderr
        assert "Traceback" not in p.stderr and "motion" not in p.stdout


def test_robot_statement_and_a_different_robot_option_are_refused(tmp_path):
    prog = tmp_path / "ur5.rob"
    prog.write_text('10 ROBOT "UR5"\n20 JPOS 400 200 400 0 0 180 2\n')
    p = subprocess.run([sys.executable, "-m", "robolang", "check", "--robot", "panda",
                        str(prog), "--no-cache"], cwd=ROOT, capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 1
    assert 'the program selects ROBOT "UR5", but --robot panda was given' in p.stderr


def test_irb6_targets_are_refused_on_a_6_axis_controller():
    with Controller(load("ur5"), check_only=True) as c:
        with pytest.raises(RobolangError, match=r"a target \(x y z a b c\) must be 6 numbers"):
            c.jpos((400, 200, 400, 0, 180), 2.0)


def test_base_turn_adds_to_a_and_here_answers_in_the_work_frame():
    """BASE x y z φ: a target's a is taken in the work frame (a + φ in the base frame);
    HERE gives the work-frame target back."""
    robot = load("ur5")
    with Controller(robot, check_only=True) as c:
        c.base(50.0, -30.0, 20.0, 30.0)
        c.jpos((400.0, 100.0, 380.0, 20.0, 10.0, 170.0), 2.0)
        here = c.here()
        q = np.radians(c.jhere())
    M = pinocchio_tool("ur5", "tool0", q)
    # the work-frame point turned by 30° about z and moved by the frame's origin
    c30, s30 = np.cos(np.pi / 6), np.sin(np.pi / 6)
    p = np.array([50.0 + c30 * 400.0 - s30 * 100.0, -30.0 + s30 * 400.0 + c30 * 100.0,
                  20.0 + 380.0])
    assert np.allclose(M.translation, p / 1000.0, atol=1e-9)
    R = kuka(*np.radians([20.0 + 30.0, 10.0, 170.0]))
    assert np.linalg.norm(pin.log3(R.T @ M.rotation)) < 1e-9
    assert np.allclose(here, (400.0, 100.0, 380.0, 20.0, 10.0, 170.0), atol=1e-6)


def _wall_hits(q, wall_centre, wall_size):
    """Which samples ``q (M, 6)`` put a UR5 collision shape into the wall box (m), by
    Pinocchio and coal directly on the URDF file's <collision> geometry."""
    import coal
    from robolang.robot.descriptions import robots_dir
    model = pin.buildModelFromUrdf(str(urdf_path("ur5")))
    geom = pin.buildGeomFromUrdf(model, str(urdf_path("ur5")), pin.GeometryType.COLLISION,
                                 package_dirs=[str(robots_dir().parent.parent)])
    data, gdata = model.createData(), geom.createData()
    box = coal.Box(*wall_size)
    place = coal.Transform3s(np.eye(3), np.asarray(wall_centre, dtype=float))
    hits = np.zeros(len(q), dtype=bool)
    for k, qk in enumerate(q):
        pin.updateGeometryPlacements(model, data, geom, gdata, qk)
        for i, go in enumerate(geom.geometryObjects):
            req, res = coal.CollisionRequest(), coal.CollisionResult()
            if coal.collide(go.geometry, coal.Transform3s(gdata.oMg[i].rotation,
                                                           gdata.oMg[i].translation),
                            box, place, req, res):
                hits[k] = True
                break
    return hits


def test_ur5_cell_direct_jpos_is_refused_and_avoid_finds_the_way():
    """A UR5 cell through the language (docs/scene.md, "JPOS … AVOID"): a wall between two
    poses; the direct JPOS is refused by the URDF's collision shapes at its line, JPOS …
    AVOID plans round it and ends at the target (Pinocchio's model of the file), and no
    sample the servos were sent touches the wall (Pinocchio and coal directly)."""
    from robolang.lang.errors import ProgramRuntimeError
    robot = load("ur5")
    start = "10 ROBOT \"UR5\"\n20 JPOS 450 -250 250 0 0 180 2\n30 BOX Wall 450 0 200 300 20 400\n"
    with Controller(robot, check_only=True, output=lambda s: None) as c:
        with pytest.raises(ProgramRuntimeError) as info:
            Interpreter(parse(start + "40 JPOS 450 250 250 0 0 180 2\n"), c,
                        output=lambda s: None).run()
    assert info.value.code == "COLLISION" and info.value.lineno == 40
    assert "hits Wall" in info.value.detail
    trace = []
    with Controller(robot, plant="exact", trace=trace.append, output=lambda s: None) as c:
        res = Interpreter(parse(start + "40 JPOS 450 250 250 0 0 180 AVOID\n"), c,
                          output=lambda s: None).run()
        assert res.status == "end"
        rec = c.recording()
    q_end = rec.q_ref[-1]
    assert any(line.startswith("JPOS AVOID") for line in trace)
    M = pinocchio_tool("ur5", "tool0", q_end)
    assert np.linalg.norm(M.translation - [0.45, 0.25, 0.25]) < 1e-6
    assert np.linalg.norm(pin.log3(kuka(0.0, 0.0, np.pi).T @ M.rotation)) < 1e-6
    planned = rec.q_ref[rec.line == 40]
    assert len(planned) > 100
    assert not _wall_hits(planned[::10], (0.45, 0.0, 0.2), (0.3, 0.02, 0.4)).any()
    # the direct joint path (straight in joint space) does touch the wall, by the same check
    direct = np.linspace(planned[0], planned[-1], 50)
    assert _wall_hits(direct, (0.45, 0.0, 0.2), (0.3, 0.02, 0.4)).any()


def test_status_names_the_joint_angles_for_every_robot():
    """``status()["q_deg"]`` is the language's joint angles (JHERE) of any robot and
    ``q_joint_deg`` the model's joint values: on the UR5 both are the JANG angles given;
    on the IRB-6 the first are the ABB angles given, the second its DH angles (docs/irb6.md,
    "ABB angles": q2 = 90° − a2, q3 = a2 − 90° − a3, q4 = a3 + a4 − 90°); the older keys
    stay."""
    q = (10.0, -80.0, 70.0, -80.0, -90.0, 5.0)
    with Controller(load("ur5"), check_only=True) as c:
        c.jang(q, 2.0)
        s = c.status()
    assert s["q_deg"] == pytest.approx(q, abs=1e-3)
    assert s["q_joint_deg"] == pytest.approx(q, abs=1e-3)
    abb = (0.0, 20.0, 10.0, 0.0, 0.0)
    with Controller(load("irb6"), check_only=True) as c:
        c.jang(abb, 2.0)
        s = c.status()
    assert s["q_deg"] == pytest.approx(abb, abs=1e-3) and s["q_abb_deg"] == s["q_deg"]
    assert s["q_joint_deg"] == pytest.approx([0.0, 70.0, -80.0, -80.0, 0.0], abs=1e-3)
    assert s["q_dh_deg"] == s["q_joint_deg"]


def _refusal(text):
    """The runtime error of ``text`` run on a check-only UR5 Controller (compute server)."""
    from robolang.lang.errors import ProgramRuntimeError
    with Controller(load("ur5"), check_only=True, output=lambda s: None) as c:
        with pytest.raises(ProgramRuntimeError) as info:
            Interpreter(parse(text), c, output=lambda s: None).run()
    return info.value


def _time_and_point(detail):
    import re
    m = re.search(r"at t = (\d+\.\d{3}) s: the tool pose at x (\S+) y (\S+) z (\S+) mm", detail)
    assert m, detail
    return float(m.group(1)), np.array([float(v) for v in m.group(2, 3, 4)])


def test_cpos_through_a_joint_limit_names_the_line_time_and_joint():
    """From shoulder_pan_joint at 350° a CPOS turning the tool 30° about the base needs the
    joint past its +360° limit (the URDF's ±2π) part-way: ?LIMIT at the line, the time of
    the first sample beyond it, the joint by name; the point lies on the chord."""
    err = _refusal('10 ROBOT "UR5"\n15 IPRETRAJ\n20 JANG 350 -90 90 -90 -90 0 3\n'
                   "30 HERE X, Y, Z, A, B, C\n40 R = SQR(X*X + Y*Y) : T = ATN2(Y, X) + 30\n"
                   "60 CPOS R*COS(T) R*SIN(T) Z A+30 B C 2\n")
    assert err.code == "LIMIT" and err.lineno == 60
    assert "the path reaches a joint limit at t = " in err.detail
    assert "joint shoulder_pan_joint would need" in err.detail
    t, p = _time_and_point(err.detail)
    assert 0.0 < t < 2.0
    # the chord from the start (pan 350°) to 30° further, at the start's radius and height
    M = pinocchio_tool("ur5", "tool0", np.radians([350, -90, 90, -90, -90, 0]))
    a = M.translation * 1000.0
    r, phi = np.hypot(a[0], a[1]), np.arctan2(a[1], a[0]) + np.radians(30.0)
    b = np.array([r * np.cos(phi), r * np.sin(phi), a[2]])
    s = np.dot(p - a, b - a) / np.dot(b - a, b - a)
    assert 0.0 < s < 1.0 and np.linalg.norm(a + s * (b - a) - p) < 0.2


def test_cpos_out_of_reach_mid_line_names_the_line_time_and_point():
    """A line at y = 0 over the base passes the UR5's unreachable inner cylinder: the tool
    (pointing down) cannot come nearer the base axis than the shoulder's offset d4 =
    0.13585 − 0.1197 + 0.093 = 0.10915 m (the URDF's joint origins); ?OUT OF REACH at the
    first sample inside it."""
    err = _refusal('10 ROBOT "UR5"\n15 IPRETRAJ\n20 JPOS 300 0 400 0 0 180 2\n'
                   "30 CPOS -300 0 400 0 0 180 4\n")
    assert err.code == "OUT OF REACH" and err.lineno == 30
    assert "the path leaves the workspace at t = " in err.detail
    t, p = _time_and_point(err.detail)
    assert 0.0 < t < 4.0 and 108.0 < p[0] <= 109.15 and abs(p[1]) < 0.1


def test_cpos_through_the_wrist_singularity_names_the_line_and_time():
    """The tool pointing along +y (c = −90°) on a line along y: the wrist axes 4 and 6 line
    up part-way (manipulability below the robot's margin, docs/motion.md): ?SINGULAR."""
    err = _refusal('10 ROBOT "UR5"\n15 IPRETRAJ\n20 JPOS 400 -300 400 0 0 -90 3\n'
                   "30 CPOS 400 300 400 0 0 -90 3\n")
    assert err.code == "SINGULAR" and err.lineno == 30
    assert "singular configuration at t = " in err.detail and "manipulability" in err.detail


def test_a_full_ccirc_circle_on_the_ur5_is_continuous_and_on_the_circle():
    """Two CCIRCs, a whole circle of radius 200 mm about (400, 0, 400) mm with the tool down,
    8,000 samples through the compute server's numerical IK (docs/robots.md, "Inverse
    kinematics"): every sample on the circle with the tool down (Pinocchio's model of the
    URDF, to 1e-9), joint steps below 0.01 rad per 1 ms sample (no 2π jump, no branch flip),
    the polar angle about the centre never going back, and after the full turn the arm back
    in the joint angles it started with — the same branch."""
    text = ('10 ROBOT "UR5"\n15 IPRETRAJ\n20 JPOS 600 0 400 0 0 180 2\n'
            "30 CCIRC 400 200 400 0 0 180 200 0 400 0 0 180 4\n"
            "40 CCIRC 400 -200 400 0 0 180 600 0 400 0 0 180 4\n")
    with Controller(load("ur5"), plant="exact", output=lambda s: None) as c:
        assert Interpreter(parse(text), c, output=lambda s: None).run().status == "end"
        rec = c.recording()
        assert [m["source"] for m in c.report()["motions"]] == ["server"] * 3
    q = rec.q_ref[np.isin(rec.line, [30, 40])]
    assert q.shape[0] >= 7900
    assert np.abs(np.diff(q, axis=0)).max() < 0.01
    assert np.abs(q[-1] - q[0]).max() < 1e-6
    model = pin.buildModelFromUrdf(str(urdf_path("ur5")))
    data, fid = model.createData(), model.getFrameId("tool0")
    P, rot = np.empty((q.shape[0], 3)), np.empty(q.shape[0])
    for k, qk in enumerate(q):
        pin.framesForwardKinematics(model, data, qk)
        M = data.oMf[fid]
        P[k] = M.translation
        rot[k] = np.linalg.norm(pin.log3(np.diag([1.0, -1.0, -1.0]).T @ M.rotation))
    assert np.abs(np.hypot(P[:, 0] - 0.4, P[:, 1]) - 0.2).max() < 1e-9
    assert np.abs(P[:, 2] - 0.4).max() < 1e-9 and rot.max() < 1e-9
    phi = np.unwrap(np.arctan2(P[:, 1], P[:, 0] - 0.4))
    assert np.all(np.diff(phi) > -1e-9) and phi[-1] - phi[0] == pytest.approx(2 * np.pi, abs=1e-6)
