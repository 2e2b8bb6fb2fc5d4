"""Planned motions (``JPOS … AVOID``) on a real compute-server process over loopback:
the scene travels with the request (docs/protocol.md §3, "Planned motions";
docs/scene.md, *Planning on the compute server*).

The expected trajectories come from the in-process engine (``plan_motion`` in this
process, the controller's own planner) and from the geometry: the direct move hits the
pillar, the planned one keeps clear of it (``first_collision``, checked here).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from robolang.errors import MotionRefused, ProtocolError
from robolang.motion import joint_via
from robolang.robot import load
from robolang.robot.irb6 import abb_to_dh
from robolang.scene import Box, Cylinder, Scene, Sphere, World, robot_collision_model
from robolang.scene.check import first_collision
from robolang.scene.plan import PlanRefused, ompl_available, plan_motion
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

pytestmark = pytest.mark.skipif(not ompl_available(), reason="OMPL (the scene extra) is "
                                                             "not installed")

QA = abb_to_dh(np.deg2rad([-60, 10, 0, 0, 0]))
QB = abb_to_dh(np.deg2rad([60, 10, 0, 0, 0]))
PILLAR = Box("PILLAR", (0.95, 0.0, 0.9), (0.1, 0.3, 1.8))
SCENE = Scene((PILLAR, Sphere("Lamp", (0.0, 0.0, 2.4), 0.1),
               Cylinder("Post", (-0.9, 0.9, 0.5), 0.05, 1.0)), floor=True, clearance=0.005)


@pytest.fixture(scope="module")
def irb6():
    return load("irb6")


@pytest.fixture(scope="module")
def plan_server():
    proc, host, port = start_local_server(timeout=30, args=("--max-request-mib", "1"))
    yield proc
    assert proc.stop() == 0


@pytest.fixture(scope="module")
def client(plan_server, irb6):
    c = Client(plan_server.host, plan_server.port, timeout=20)
    c.init(irb6)
    yield c
    c.close()


def local(irb6, scene, q0, q1, *, grip=0.0, **kw):
    world = World(robot_collision_model(irb6, grip=grip), scene)
    return world, plan_motion(irb6, world, q0, q1, **kw)


def test_the_server_plans_what_the_controller_would_plan(irb6, client):
    world, (want, p) = local(irb6, SCENE, QA, QB, seed=3, budget_s=5.0)
    got, waypoints = client.plan(QA, QB, SCENE, seed=3, budget=5.0)
    np.testing.assert_array_equal(waypoints, p.waypoints)
    for name in ("t", "q", "qd", "qdd"):
        np.testing.assert_array_equal(getattr(got, name), getattr(want, name))
    np.testing.assert_allclose(got.tau, want.tau, rtol=0, atol=1e-9)
    np.testing.assert_allclose(got.T, want.T, rtol=0, atol=1e-12)   # derived by the client
    # the geometry: the direct move hits the pillar, the planned one does not
    direct = joint_via([QA, QB], [3.0], dt=0.001)
    assert first_collision(world, direct.q, t=direct.t).other == "PILLAR"
    assert first_collision(world, got.q, t=got.t) is None
    assert waypoints.shape[0] >= 3
    assert client.last_compute_seconds is not None


def test_a_time_and_speed_travel_with_the_request(irb6, client):
    _, (want, _) = local(irb6, SCENE, QA, QB, seed=0, budget_s=5.0, t=9.0)
    got, _ = client.plan(QA, QB, SCENE, seed=0, budget=5.0, t=9.0)
    assert got.duration == pytest.approx(9.0, abs=1e-9)
    np.testing.assert_array_equal(got.q, want.q)
    _, (slow, _) = local(irb6, SCENE, QA, QB, seed=0, budget_s=5.0, speed=50.0, dt=0.002)
    got, _ = client.plan(QA, QB, SCENE, seed=0, budget=5.0, speed=50.0, dt=0.002)
    np.testing.assert_array_equal(got.t, slow.t)
    assert np.all(np.diff(got.t)[:-1] == pytest.approx(0.002))   # the last sits on the end
    _, (full, _) = local(irb6, SCENE, QA, QB, seed=0, budget_s=5.0)
    assert slow.duration > 1.5 * full.duration             # SPEED 50: the segments twice


def test_the_grip_state_is_the_fingers_pose(irb6, client):
    _, (want, p) = local(irb6, SCENE, QA, QB, grip=1.0, seed=1, budget_s=5.0)
    got, waypoints = client.plan(QA, QB, SCENE, grip=1.0, seed=1, budget=5.0)
    np.testing.assert_array_equal(waypoints, p.waypoints)
    np.testing.assert_array_equal(got.q, want.q)


def test_refusals_travel_with_their_reason(irb6, client):
    in_pillar = abb_to_dh(np.deg2rad([0, 10, 0, 0, 0]))      # the gripper inside the pillar
    with pytest.raises(PlanRefused, match=r"^goal in collision: link '[a-z ]+' hits PILLAR "
                                          r"\(penetration \d+ mm\)$") as goal:
        client.plan(QA, in_pillar, SCENE, budget=1.0)
    assert goal.value.reason == "goal" and goal.value.kind == "collision"
    with pytest.raises(PlanRefused, match=r"^start in collision: ") as start:
        client.plan(in_pillar, QB, SCENE, budget=1.0)
    assert start.value.reason == "start"
    with pytest.raises(MotionRefused, match=r"^the shortest time of the planned path is "
                                            r"\d+\.\d{3} s, more than the 0\.5 s given") as fast:
        client.plan(QA, QB, SCENE, t=0.5, budget=5.0)
    assert fast.value.kind == "velocity" and fast.value.min_time > 0.5
    # the link is still good
    client.plan(QA, QB, SCENE, budget=5.0)


def test_the_server_bounds_the_planning_budget(irb6):
    proc, host, port = start_local_server(timeout=30, args=("--plan-budget", "0.0001"))
    try:
        with Client(host, port, timeout=20) as c:
            assert c.server_info["max_plan_budget"] == pytest.approx(1e-4)
            c.init(irb6)
            with pytest.raises(PlanRefused, match=r"^no path within the planning budget of "
                                                  r"0\.0001 s \(RRT-Connect, seed 0; ") as e:
                c.plan(QA, QB, SCENE, budget=30.0)
            assert e.value.reason == "budget" and e.value.kind == "planning"
    finally:
        proc.stop()


# ------------------------------------------------------------------ bad payloads

def _session(server, irb6):
    s = connect(server, timeout=20)
    s.sendall(P.encode(Message("HELLO", 1, {"client": "test"})))
    assert read_one(s).type == "HELLO"
    s.sendall(P.encode(M.init_message(irb6, 2)))
    assert read_one(s, timeout=20).type == "READY"
    return s


def _plan_frame(rid, obstacles, names, **extra):
    params = {"names": names, "floor": True, "clearance": 0.0, "time": None, "speed": 100.0,
              "dt": 0.001, "grip": 0.0, "seed": 0, "budget": 1.0}
    params.update(extra)
    arrays = {"obstacles": np.asarray(obstacles, dtype=float), "q0": QA, "q1": QB}
    return P.encode(Message("COMPUTE", rid, params, arrays, M.PLAN_KIND))


def _nan_frame(rid):
    """A plan request whose box has a NaN size (encoded by hand: the encoder sends what
    it is given)."""
    return _plan_frame(rid, [[0, 1, 0, 1, np.nan, 0.1, 0.1, 0]], ["Box1"])


BOX = [0, 1.0, 0.0, 1.0, 0.1, 0.1, 0.1, 0.0]


@pytest.mark.parametrize("frame, code, match", [
    (lambda rid: _plan_frame(rid, [BOX] * 257, [f"B{i}" for i in range(257)]),
     "bad-request", r"a scene of 257 obstacles: the compute server plans among at most 256"),
    (_nan_frame, "bad-array", r"array 'obstacles' contains a NaN"),
    (lambda rid: _plan_frame(rid, [[0, 1, 0, 1, -0.1, 0.1, 0.1, 0]], ["Box1"]),
     "bad-request", r"obstacle 1 \('Box1'\): sizes must be positive lengths of at most "
                    r"1000 m, got \[-0\.1, 0\.1, 0\.1\]"),
    (lambda rid: _plan_frame(rid, [[0, 1, 0, 1, np.inf, 0.1, 0.1, 0]], ["Box1"]),
     "bad-request", r"obstacle 1 \('Box1'\): every value must be finite"),
    (lambda rid: _plan_frame(rid, [[2, 1, 0, 1, 5000.0, 0, 0, 0]], ["Ball"]),
     "bad-request", r"obstacle 1 \('Ball'\): sizes must be positive lengths of at most 1000 m"),
    (lambda rid: _plan_frame(rid, [[7, 1, 0, 1, 0.1, 0.1, 0.1, 0]], ["Odd"]),
     "bad-request", r"kind must be 0 \(box\), 1 \(cylinder\) or 2 \(sphere\), got 7"),
    (lambda rid: _plan_frame(rid, [BOX[:7]], ["Box1"]),
     "bad-request", r"'obstacles' of shape \(k, 8\)"),
    (lambda rid: _plan_frame(rid, [BOX], []),
     "bad-request", r"'names': 1 obstacle names"),
    (lambda rid: _plan_frame(rid, [BOX], ["1abc"]),
     "bad-request", r"an obstacle name is a letter or _"),
    (lambda rid: _plan_frame(rid, [BOX, BOX], ["Same", "SAME"]),
     "bad-request", r"two obstacles are called 'Same' and 'SAME'"),
    (lambda rid: _plan_frame(rid, [BOX], ["Box1"], clearance=-0.01),
     "bad-request", r"'clearance' must be a distance in 0 … 1000 m"),
    (lambda rid: _plan_frame(rid, [BOX], ["Box1"], seed=-1),
     "bad-request", r"'seed' must be an integer in 0 … 4294967294"),
    (lambda rid: _plan_frame(rid, [BOX], ["Box1"], speed=0.0),
     "bad-request", r"'speed' must be a number in \[1, 100\]"),
    (lambda rid: _plan_frame(rid, [BOX], ["Box1"], time=1e5),
     "bad-request", r"samples.*reply limit"),
    (lambda rid: _plan_frame(rid, [BOX], ["Box1"], walls=3),
     "bad-request", r"unknown fields \['walls'\]"),
])
def test_bad_scene_payloads_get_a_clear_error(plan_server, irb6, frame, code, match):
    s = _session(plan_server, irb6)
    s.sendall(frame(3))
    reply = read_one(s, timeout=20)
    assert reply.type == "ERROR" and reply.params["code"] == code, reply.params
    assert __import__("re").search(match, reply.params["message"]), reply.params["message"]
    s.sendall(P.encode(Message("PING", 4)))     # the connection and the server live on
    assert read_one(s).type == "PONG"


def test_an_oversize_obstacle_array_is_refused_before_it_is_read(plan_server, irb6):
    s = _session(plan_server, irb6)
    rows = (2 * P.MIB) // 64                     # 2 MiB of obstacles, above the 1 MiB limit
    s.sendall(_plan_frame(3, np.tile(BOX, (rows, 1)), ["B"] * 0)[:P.PREFIX_SIZE + 64])
    reply = read_one(s, timeout=20)
    assert reply.type == "ERROR" and reply.params["code"] == "too-large"
    with Client(plan_server.host, plan_server.port, timeout=20) as c:   # the server lives on
        c.init(irb6)
        c.plan(QA, QB, Scene((PILLAR,)), budget=5.0)


def test_the_client_rejects_an_answer_without_waypoints(irb6):
    traj = joint_via([QA, QB], [1.0], dt=0.01)
    from robolang.motion import with_dynamics
    reply = M.trajectory_message(with_dynamics(irb6, traj), 5)
    with pytest.raises(ProtocolError, match=r"a planned TRAJECTORY needs finite waypoints"):
        M.plan_from_message(reply, irb6)
    reply.arrays["waypoints"] = np.array([QA])
    with pytest.raises(ProtocolError, match=r"2 ≤ k ≤ 10000"):
        M.plan_from_message(reply, irb6)


def test_scene_arrays_round_trip_in_order():
    scene = Scene((Sphere("A", (0.1, 0.2, 0.3), 0.05), PILLAR,
                   Cylinder("c", (0, 0, 0.5), 0.1, 1.0), Box("Turned", (1, 1, 1), (1, 2, 3),
                                                             yaw=math.radians(30))),
                  floor=False, clearance=0.02)
    params, arrays = M.scene_to_arrays(scene)
    assert arrays["obstacles"].shape == (4, 8)
    np.testing.assert_array_equal(arrays["obstacles"][3],
                                  [0, 1, 1, 1, 1, 2, 3, math.radians(30)])
    assert M.scene_from_arrays(params, arrays) == scene
    empty = M.scene_to_arrays(Scene())
    assert empty[1]["obstacles"].shape == (0, 8)
    assert M.scene_from_arrays(*empty) == Scene()


def test_the_zygote_is_ready_before_the_planner_is_imported():
    """docs/protocol.md: the zygote imports the planner and OMPL only once idle; a job
    forked before that (the first spare) still plans, importing them itself."""
    import subprocess
    import sys
    code = ("import sys; from robolang.server.worker import _preload; _preload(); "
            "print(sorted(m for m in sys.modules if m.startswith(('ompl', 'robolang.scene'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=60, check=True).stdout
    assert out.strip() == "[]"


def test_plans_before_and_after_the_zygote_loads_the_planner_agree(irb6):
    proc, host, port = start_local_server(timeout=30)
    try:
        c = Client(host, port, timeout=20)
        c.init(irb6)              # answered before the zygote has been idle for 0.5 s
        first, wp1 = c.plan(QA, QB, SCENE, seed=5, budget=5.0)
        import time
        time.sleep(2.0)           # idle: the zygote imports the planner, forks a new spare
        second, wp2 = c.plan(QA, QB, SCENE, seed=5, budget=5.0)
        c.close()
    finally:
        assert proc.stop() == 0
    np.testing.assert_array_equal(wp1, wp2)
    np.testing.assert_array_equal(first.q, second.q)
