"""URDF robots on the compute server (docs/protocol.md §3 INIT, docs/security.md §3): the
URDF travels as text, bounded before it is parsed; no file named in it is opened; a UR5
against a separate server process computes what the in-process engine computes.
"""

from __future__ import annotations

import errno
import os

import numpy as np
import pytest

from robolang.errors import ModelError, ProtocolError
from robolang.motion import CartesianRequest, JointRequest, compute
from robolang.robot import load
from robolang.robot.urdf_robot import URDFRobot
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
