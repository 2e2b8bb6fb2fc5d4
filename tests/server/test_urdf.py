"""URDF robots on the compute server (docs/protocol.md §3 INIT, docs/security.md §3): the
URDF travels as text, bounded before it is parsed; no file named in it is opened; a UR5
against a separate server process computes what the in-process engine computes.
"""

from __future__ import annotations

import errno
import os

import numpy as np
import pytest

from robolang.errors import InputError, ModelError, ProtocolError
from robolang.motion import CartesianRequest, JointRequest, compute
from robolang.robot import load
from robolang.robot.urdf_robot import URDFRobot
from robolang.scene.plan import PlanRefused
from robolang.server import Client, start_local_server
from robolang.server import messages as M
from robolang.server import protocol as P
from robolang.server.protocol import Message

from .conftest import connect, read_one


def _needs_robots():
    """The built-in URDF arms need the ``robots`` extra (example-robot-data)."""
    from importlib import metadata
    try:
        metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        pytest.skip("pip install -e '.[robots]'")


def arm_urdf(mesh_files=()) -> str:
    """A two-joint arm (hand-written); each link's collision geometry is a mesh whose file
    is one of ``mesh_files``."""
    meshes = list(mesh_files) + ["package://nowhere/meshes/none.stl"] * 3

    def link(name, i):
        return f"""
  <link name="{name}">
    <inertial><mass value="{1.0 + i}"/><origin xyz="0 0 0.1"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><geometry><mesh filename="{meshes[i]}"/></geometry></visual>
    <collision><geometry><mesh filename="{meshes[i]}" scale="1 1 1"/></geometry></collision>
  </link>"""

    return f"""<?xml version="1.0"?>
<robot name="arm2">{link("base", 0)}{link("upper", 1)}{link("lower", 2)}
  <link name="tool0"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="upper"/>
    <origin xyz="0 0 0.3"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" velocity="2" effort="100"/></joint>
  <joint name="j2" type="revolute"><parent link="upper"/><child link="lower"/>
    <origin xyz="0 0 0.4"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" velocity="2" effort="100"/></joint>
  <joint name="flange" type="fixed"><parent link="lower"/><child link="tool0"/>
    <origin xyz="0 0 0.3"/></joint>
</robot>
"""


@pytest.fixture(scope="module")
def server():
    proc, host, port = start_local_server(timeout=30)
    yield proc
    assert proc.stop() == 0


def _same(a, b, tol=1e-12):
    for name in ("t", "q", "qd", "qdd", "tau", "T"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=0, atol=tol,
                                   err_msg=name)


def test_a_ur5_computes_on_a_separate_server_what_it_computes_here(server):
    _needs_robots()
    ur5 = load("ur5")
    q0 = np.asarray(ur5.home(), dtype=float)
    q1 = q0 + np.array([0.3, -0.2, 0.25, 0.1, 0.2, 0.3])
    T0 = ur5.fkine(q0)
    T1 = T0.copy()
    T1[:3, 3] += [0.05, 0.08, -0.06]
    with Client(server.host, server.port, timeout=30) as c:
        ready = c.init(ur5)
        assert ready == {"n": 6, "names": list(ur5.names)}
        joint = JointRequest(np.array([q0, q1]), np.array([1.5]), tacc=0.3)
        _same(c.compute(joint), compute(ur5, joint))
        line = CartesianRequest(np.array([T0, T1]), np.array([1.2]), q0, tacc=0.3)
        _same(c.compute(line), compute(ur5, line))


def test_no_file_a_urdf_names_is_opened(server, tmp_path):
    """A FIFO as a mesh: opening it for reading would block the server until a writer came
    (INIT would time out), and while a reader holds it a non-blocking writer gets in; a
    writer with no reader gets ENXIO."""
    fifo = tmp_path / "mesh.stl"
    os.mkfifo(fifo)
    urdf = arm_urdf([str(fifo), "/etc/passwd", str(tmp_path / "missing.stl")])
    robot = URDFRobot(urdf)          # builds here without a mesh too
    with Client(server.host, server.port, timeout=10) as c:
        assert c.init(robot)["n"] == 2
        req = JointRequest(np.array([[0.0, 0.0], [0.5, -0.4]]), np.array([1.0]))
        _same(c.compute(req), compute(robot, req))
    with pytest.raises(OSError) as nobody:
        os.close(os.open(fifo, os.O_WRONLY | os.O_NONBLOCK))
    assert nobody.value.errno == errno.ENXIO
    assert not (tmp_path / "missing.stl").exists()


def _init_frame(params, rid=2):
    return P.encode(Message("INIT", rid, params, {}))


def _raw_init(server, params):
    s = connect(server, timeout=20)
    s.sendall(P.encode(Message("HELLO", 1, {"client": "test"})))
    assert read_one(s).type == "HELLO"
    s.sendall(_init_frame(params))
    reply = read_one(s, timeout=20)
    s.sendall(P.encode(Message("PING", 3)))
    assert read_one(s).type == "PONG"            # the connection lives on
    return reply


def test_a_urdf_over_the_bound_is_refused_before_it_is_parsed(server):
    # not XML at all: were it parsed, the answer would be bad-robot
    text = "<robot" + "x" * M.MAX_WIRE_URDF_BYTES
    chunks = [text[i:i + M.URDF_CHUNK] for i in range(0, len(text), M.URDF_CHUNK)]
    reply = _raw_init(server, {"kind": "urdf", "urdf": chunks, "locked_names": [],
                               "locked_values": []})
    assert reply.type == "ERROR" and reply.params["code"] == "too-large"
    assert reply.params["message"] == (f"a URDF of {len(text)} bytes: the compute server reads "
                                       f"at most {M.MAX_WIRE_URDF_BYTES}")


def test_the_client_refuses_a_urdf_larger_than_the_link_carries():
    urdf = arm_urdf().replace("<robot name=\"arm2\">",
                              "<robot name=\"arm2\"><!--" + "c" * M.MAX_WIRE_URDF_BYTES + "-->")
    robot = URDFRobot(urdf)
    with pytest.raises(ModelError, match=r"^the URDF of arm2 has \d+ bytes; the compute-server "
                                         r"link carries at most 49152"):
        M.init_message(robot, 1)


def test_malformed_xml_is_bad_robot_with_a_sentence(server):
    reply = _raw_init(server, {"kind": "urdf", "urdf": ["<robot name='x'><link></robot>"],
                               "locked_names": [], "locked_values": []})
    assert reply.type == "ERROR" and reply.params["code"] == "bad-robot"
    assert reply.params["message"].startswith(
        "robot description rejected: ModelError: the URDF is not well-formed XML: mismatched "
        "tag: line 1, column")
    bad = _raw_init(server, {"kind": "urdf", "urdf": [arm_urdf()], "locked_names": ["j9"],
                             "locked_values": []})
    assert bad.params["code"] == "bad-robot"
    assert "locked joints need 'locked_names' (strings) and 'locked_values'" in \
        bad.params["message"]


def test_the_wire_form_carries_no_dict_and_round_trips():
    robot = URDFRobot(arm_urdf(), locked={})
    msg = M.init_message(robot, 1)
    assert all(len(c) <= M.URDF_CHUNK for c in msg.params["urdf"])
    P.encode(msg)                                  # every parameter is a scalar or a list
    back = M.robot_from_message(P.decode(P.encode(msg)))
    assert back.urdf == robot.urdf and back.names == robot.names
    with pytest.raises(ProtocolError):
        M.robot_from_message(Message("INIT", 1, {"kind": "urdf", "urdf": ["x" * (
            M.MAX_WIRE_URDF_BYTES + 1)]}, {}))


# ------------------------------------------------------------------ collision shapes

#: A cube of 0.08 m about the origin as an ASCII STL (12 triangles), written by hand.
def cube_stl(h=0.04) -> str:
    v = [(x, y, z) for x in (-h, h) for y in (-h, h) for z in (-h, h)]
    faces = [(0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5), (0, 4, 5), (0, 5, 1),
             (2, 3, 7), (2, 7, 6), (0, 2, 6), (0, 6, 4), (1, 5, 7), (1, 7, 3)]
    out = ["solid cube"]
    for f in faces:
        out.append("facet normal 0 0 0\n outer loop")
        out += [f"  vertex {v[i][0]} {v[i][1]} {v[i][2]}" for i in f]
        out.append(" endloop\nendfacet")
    return "\n".join(out + ["endsolid cube\n"])


def shapes_urdf(mesh: str | None) -> str:
    """arm2 with primitive collision shapes, the last link's a mesh when ``mesh`` is given."""
    last = (f'<mesh filename="{mesh}"/>' if mesh else '<box size="0.08 0.08 0.08"/>')
    text = (arm_urdf()
            .replace('<mesh filename="package://nowhere/meshes/none.stl" scale="1 1 1"/>',
                     "@", 3)
            .replace("@", '<cylinder radius="0.08" length="0.2"/>', 1)
            .replace("@", '<sphere radius="0.07"/>', 1)
            .replace("@", last, 1))
    # the lower link's shape 0.4 m out along the link, so that it swings round the base
    head, _, tail = text.rpartition("<collision><geometry>")
    return head + '<collision><origin xyz="0 0 0.4"/><geometry>' + tail


def local_collision(robot, urdf, package_dirs=()):
    """The robot's collision model built here by Pinocchio from the URDF (meshes read
    here, by the client)."""
    import pinocchio as pin
    from robolang.scene import from_pinocchio
    geom = pin.buildGeomFromUrdfString(robot._model, urdf, pin.GeometryType.COLLISION,
                                       package_dirs=list(package_dirs))
    return from_pinocchio(robot._model, geom, q_ref=robot.home())


OBSTACLE = "Block"


def _cell():
    from robolang.scene import Box, Scene
    # where the lower link's shape is at q = (0, 0.6): 0.4·(sin 0.6, 0, cos 0.6) + (0, 0, 0.7)
    return Scene((Box(OBSTACLE, (0.226, 0.0, 1.030), (0.06, 0.06, 0.06)),), floor=False)


QS, QG = np.array([-1.2, 0.6]), np.array([1.2, 0.6])


def test_a_robot_without_dh_plans_with_the_shapes_it_sends(server):
    from robolang.scene import World
    from robolang.scene.check import first_collision
    from robolang.scene.plan import ompl_available, plan_motion
    if not ompl_available():
        pytest.skip("OMPL (the scene extra) is not installed")
    urdf = shapes_urdf(None)
    robot = URDFRobot(urdf)
    cm = local_collision(robot, urdf)
    world = World(cm, _cell())
    want, p = plan_motion(robot, world, QS, QG, seed=2, budget_s=5.0)
    with Client(server.host, server.port, timeout=30) as c:
        c.init(robot)
        got, waypoints = c.plan(QS, QG, _cell(), seed=2, budget=5.0, collision=cm)
    np.testing.assert_array_equal(waypoints, p.waypoints)     # primitives travel exactly
    np.testing.assert_array_equal(got.q, want.q)
    from robolang.motion import joint_via
    direct = joint_via([QS, QG], [3.0], dt=0.001)
    assert first_collision(world, direct.q, t=direct.t).other == OBSTACLE
    assert first_collision(world, got.q, t=got.t) is None


def test_a_mesh_travels_as_its_vertices_and_the_server_takes_their_hull(server, tmp_path):
    from robolang.scene import World
    from robolang.scene.check import first_collision
    from robolang.scene.plan import ompl_available
    if not ompl_available():
        pytest.skip("OMPL (the scene extra) is not installed")
    (tmp_path / "cube.stl").write_text(cube_stl())
    urdf = shapes_urdf(str(tmp_path / "cube.stl"))
    robot = URDFRobot(urdf)
    cm = local_collision(robot, urdf)
    params, arrays = M.collision_to_arrays(cm)
    assert arrays["shapes"][:, 1].tolist() == [1, 2, 4]       # cylinder, sphere, convex
    assert arrays["vertices"].shape[0] >= 8
    with Client(server.host, server.port, timeout=30) as c:
        c.init(robot)
        got, _ = c.plan(QS, QG, _cell(), seed=0, budget=5.0, collision=cm)
        # the hull's centre on the block's: 30 + 40 mm deep (by hand, the half sizes)
        with pytest.raises(PlanRefused, match=r"^goal in collision: link 'j2' hits Block "
                                              r"\(penetration 70 mm\)$"):
            c.plan(QS, np.array([0.0, 0.6]), _cell(), budget=1.0, collision=cm)
    # the hull of a cube is the cube: the path keeps clear of the block for the mesh too
    assert first_collision(World(cm, _cell()), got.q, t=got.t) is None


def _plan_with_shapes(server, robot, shapes, vertices, links):
    s = connect(server, timeout=30)
    s.sendall(P.encode(Message("HELLO", 1, {"client": "test"})))
    read_one(s)
    s.sendall(P.encode(M.init_message(robot, 2)))
    assert read_one(s, timeout=30).type == "READY"
    msg = M.plan_message(QS, QG, _cell(), 3, budget=1.0)
    msg.params["links"] = links
    msg.arrays.update(shapes=np.asarray(shapes, dtype=float),
                      vertices=np.asarray(vertices, dtype=float).reshape(-1, 3))
    s.sendall(P.encode(msg))
    reply = read_one(s, timeout=30)
    s.sendall(P.encode(Message("PING", 4)))
    assert read_one(s).type == "PONG"
    return reply


def _row(joint=1, kind=0, sizes=(0.1, 0.1, 0.1), first=0, count=0):
    return [joint, kind, *sizes, 1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, first, count]


CUBE = [[x, y, z] for x in (-0.1, 0.1) for y in (-0.1, 0.1) for z in (-0.1, 0.1)]


@pytest.mark.parametrize("shapes, vertices, links, match", [
    ([_row(kind=4, sizes=(0, 0, 0), count=M.MAX_SHAPE_VERTICES + 1)],
     np.zeros((M.MAX_SHAPE_VERTICES + 1, 3)), ["l"],
     r"a convex hull takes 4 … 4096 vertices"),
    ([_row(kind=4, sizes=(0, 0, 0), count=8)], np.zeros((M.MAX_VERTICES + 1, 3)), ["l"],
     r"65537 vertices of collision shapes: the compute server takes at most 65536"),
    ([_row(kind=4, sizes=(0, 0, 0), first=4, count=8)], CUBE, ["l"],
     r"within the 8 rows of 'vertices', got rows 4 … 11"),
    ([_row()] * (M.MAX_SHAPES + 1), np.zeros((0, 3)), ["l"] * (M.MAX_SHAPES + 1),
     r"a robot of 257 collision shapes: the compute server takes at most 256"),
    ([_row(sizes=(-0.1, 0.1, 0.1))], np.zeros((0, 3)), ["l"],
     r"shape 1 \('l'\): sizes must be positive"),
    ([_row(joint=7)], np.zeros((0, 3)), ["l"], r"joint must be 0 \(the base\) … 2, got 7"),
    ([_row(kind=9)], np.zeros((0, 3)), ["l"], r"kind must be 0 … 4"),
    ([_row(kind=4, sizes=(0, 0, 0), count=4)], [[0, 0, 0]] * 4, ["l"],
     r"no convex hull of its vertices"),
    ([_row()], np.zeros((0, 3)), [], r"'links' must be 1 link names"),
    ([_row()[:5] + [2, 0, 0, 0, 1, 0, 0, 0, 1] + [0, 0, 0, 0, 0]], np.zeros((0, 3)), ["l"],
     r"its rotation is not a rotation matrix"),
])
def test_bad_collision_shapes_get_a_clear_error(server, shapes, vertices, links, match):
    import re
    robot = URDFRobot(shapes_urdf(None))
    reply = _plan_with_shapes(server, robot, shapes, vertices, links)
    assert reply.type == "ERROR" and reply.params["code"] == "bad-request", reply.params
    assert re.search(match, reply.params["message"]), reply.params["message"]


def test_nan_vertices_are_refused_by_the_framing(server):
    robot = URDFRobot(shapes_urdf(None))
    v = np.array(CUBE, dtype=float)
    v[3, 1] = np.nan
    reply = _plan_with_shapes(server, robot, [_row(kind=4, sizes=(0, 0, 0), count=8)], v, ["l"])
    assert reply.params["code"] == "bad-array"
    assert reply.params["message"] == "array 'vertices' contains a NaN"


def test_without_shapes_a_urdf_robot_is_refused_with_a_sentence(server):
    robot = URDFRobot(shapes_urdf(None))
    with Client(server.host, server.port, timeout=30) as c:
        c.init(robot)
        with pytest.raises(InputError, match=r"arm2 \(urdf\) has no DH table: its plan request "
                                             r"must carry its collision shapes"):
            c.plan(QS, QG, _cell(), budget=1.0)
