"""Planning with OMPL's RRT-Connect and timing the path (docs/scene.md)."""

import numpy as np
import pytest

from robolang.motion import joint_via
from robolang.robot.irb6 import IRB6, abb_to_dh
from robolang.scene import Box, Scene, World, robot_collision_model
from robolang.scene.check import first_collision
from robolang.scene.plan import PlanRefused, plan, timed_path

from .conftest import point_robot

pytestmark = pytest.mark.usefixtures("require_ompl")

# the arm swings its waist from −60° to 60°; a pillar in front of the robot blocks it
QA = abb_to_dh(np.deg2rad([-60, 10, 0, 0, 0]))
QB = abb_to_dh(np.deg2rad([60, 10, 0, 0, 0]))
PILLAR = Box("PILLAR", (0.95, 0.0, 0.9), (0.1, 0.3, 1.8))


@pytest.fixture(scope="module")
def world(irb6_model):
    return World(irb6_model, Scene((PILLAR,)))


def test_plan_goes_around_a_wall_that_the_direct_move_hits(irb6, world):
    direct = joint_via([QA, QB], [3.0], dt=0.001)
    hit = first_collision(world, direct.q, t=direct.t)
    assert hit is not None and hit.other == "PILLAR"
    p = plan(irb6, world.scene, QA, QB, seed=1, budget_s=5.0, world=world)
    assert np.allclose(p.waypoints[0], QA) and np.allclose(p.waypoints[-1], QB)
    assert len(p.waypoints) >= 3
    # every straight segment between waypoints is free (checked exactly)
    assert first_collision(world, p.waypoints, 1.0) is None
    traj = timed_path(irb6, world, p.waypoints)
    assert np.allclose(traj.q[0], QA) and np.allclose(traj.q[-1], QB)
    assert first_collision(world, traj.q, t=traj.t) is None
    # and, sample by sample, through the batched (threaded) check as well
    assert not world.in_collision_batch(traj.q).any()
    # within the ABB axis limits, as the robot layer states them
    c = np.degrees(irb6.limit_coords(traj.q))
    assert np.all(c >= np.degrees(irb6.qlim[0]) - 1e-6)
    assert np.all(c <= np.degrees(irb6.qlim[1]) + 1e-6)
    v = np.degrees(np.abs(irb6.limit_rates(traj.qd)))
    assert np.all(v <= np.degrees(irb6.qd_max) * (1 + 1e-9))


def test_same_seed_same_path(irb6, world):
    a = plan(irb6, world.scene, QA, QB, seed=7, budget_s=5.0, world=world)
    b = plan(irb6, world.scene, QA, QB, seed=7, budget_s=5.0, world=world)
    assert np.array_equal(a.waypoints, b.waypoints) and a.length == b.length


def test_start_in_collision(irb6, world):
    q = abb_to_dh(np.deg2rad([0, 10, 0, 0, 0]))            # gripper inside the pillar
    with pytest.raises(PlanRefused, match=r"^start in collision: link '[a-z ]+' hits PILLAR") \
            as info:
        plan(irb6, world.scene, q, QB, seed=0, budget_s=1.0, world=world)
    assert info.value.reason == "start" and info.value.kind == "collision" and info.value.collision.other == "PILLAR"


def test_goal_in_collision(irb6, world):
    q = abb_to_dh(np.deg2rad([0, 10, 0, 0, 0]))
    with pytest.raises(PlanRefused, match=r"^goal in collision: link '[a-z ]+' hits PILLAR") \
            as info:
        plan(irb6, world.scene, QA, q, seed=0, budget_s=1.0, world=world)
    assert info.value.reason == "goal"


def test_goal_within_the_clearance(irb6):
    # at home the tool points along x; the fingertips (viewer's parts) end at x_tip:
    # a wall 65 mm beyond them is 65 mm away, so a 100 mm clearance refuses that goal
    from robolang.viewer.geometry import robot_parts
    finger = next(p for p in robot_parts(irb6) if p.name == "finger_left")
    x_tip = irb6.fkine(irb6.home())[0, 3] + finger.pose[2, 3] + finger.size[2] / 2
    wall = Box("WALL", (x_tip + 0.065 + 0.01, 0.0, 1.15), (0.02, 1.0, 1.0))
    with pytest.raises(PlanRefused, match=r"^goal in collision: link 'gripper' comes within "
                                          r"65 mm of WALL \(clearance 100 mm\)$"):
        plan(irb6, Scene((wall,)), QA, irb6.home(), seed=0, budget_s=1.0, clearance=0.1)


class PointRobot:
    """The planner's view of the point robot of conftest: three prismatic joints whose
    limit coordinates are the joint values themselves, within ±1.5 m."""

    n = 3
    names = ("x", "y", "z")
    qlim = np.array([[-1.5, -1.5, 0.1], [1.5, 1.5, 1.5]])

    @staticmethod
    def limit_coords(q):
        return np.asarray(q, dtype=float)


def test_no_path_within_the_budget():
    # the ball starts inside a closed box of 2 mm walls: both ends are free, no path exists
    c, h = np.array([0.0, 0.0, 0.6]), 0.2
    walls = []
    for k in range(3):
        for sign in (-1, 1):
            centre = c.copy()
            centre[k] += sign * h
            size = np.full(3, 2 * h)
            size[k] = 0.002
            walls.append(Box(f"W{k}{'P' if sign > 0 else 'N'}", tuple(centre), tuple(size)))
    world = World(point_robot(), Scene(tuple(walls)))
    start, goal = c, np.array([0.8, 0.0, 0.6])
    assert world.contact(start) is None and world.contact(goal) is None
    with pytest.raises(PlanRefused, match=r"^no path within the planning budget of 0\.2 s "
                                          r"\(RRT-Connect, seed 0") as info:
        plan(PointRobot(), world.scene, start, goal, seed=0, budget_s=0.2, world=world)
    assert info.value.reason == "budget" and info.value.kind == "planning"


def test_narrow_gap_is_found():
    # a wall across y = 0 with a 130 mm slot; the ball (Ø 100 mm, pad 10 mm) fits through
    gap, wall = 0.13, []
    for k, sign in enumerate((-1, 1)):
        wall.append(Box(f"WALL{k}", (sign * (gap / 2 + 1.0), 0.0, 0.8), (2.0, 0.002, 1.6)))
    wall.append(Box("TOP", (0.0, 0.0, 0.8 + 0.6), (gap, 0.002, 1.2 - 0.0)))
    wall.append(Box("BOTTOM", (0.0, 0.0, 0.0), (gap, 0.002, 0.2 + 0.2)))
    # the slot: |x| < 65 mm, 0.2 < z < 0.8
    world = World(point_robot(), Scene(tuple(wall)))
    start, goal = np.array([0.8, -0.8, 1.2]), np.array([-0.8, 0.8, 1.2])
    direct = np.linspace(start, goal, 2)
    assert first_collision(world, direct, 1.0) is not None
    p = plan(PointRobot(), world.scene, start, goal, seed=3, budget_s=10.0, world=world)
    assert first_collision(world, p.waypoints, 1.0) is None
    # the path crosses y = 0 inside the slot
    P = p.waypoints
    k = np.flatnonzero(np.sign(P[:-1, 1]) != np.sign(P[1:, 1]))[0]
    f = -P[k, 1] / (P[k + 1, 1] - P[k, 1])
    x = P[k] + f * (P[k + 1] - P[k])
    assert abs(x[0]) < gap / 2 - 0.05 + 1e-9 and 0.2 + 0.05 <= x[2] <= 0.8 - 0.05 + 1e-9


def test_outside_the_joint_limits(irb6, world):
    q = abb_to_dh(np.deg2rad([-60, 50, 0, 0, 0]))
    with pytest.raises(PlanRefused, match=r"start outside the joint limits: shoulder is 50\.00°"):
        plan(irb6, world.scene, q, QB, seed=0, budget_s=1.0, world=world)


def test_planned_path_keeps_the_clearance(irb6, irb6_model):
    world = World(irb6_model, Scene((PILLAR,), clearance=0.05))
    p = plan(irb6, world.scene, QA, QB, seed=2, budget_s=5.0, world=world)
    assert first_collision(world, p.waypoints, 1.0) is None
    # the same path in a world with 60 mm would not necessarily be free; with 50 mm it is
    traj = timed_path(irb6, world, p.waypoints)
    assert first_collision(world, traj.q, t=traj.t) is None


def test_self_collision_along_a_motion():
    wide = np.deg2rad([[-170, -100, -100, -100, -180], [170, 100, 100, 100, 180]])
    robot = IRB6(qlim=wide)
    world = World(robot_collision_model(robot), Scene())
    q = np.linspace(abb_to_dh(np.deg2rad([0, 0, 30, 0, 0])),
                    abb_to_dh(np.deg2rad([0, 0, 90, 0, 0])), 7)
    hit = first_collision(world, q, 0.5)
    assert hit is not None and hit.self_collision
    assert {hit.link, hit.other} == {"column", "upper arm"} and hit.depth > 0
    assert 0.0 < hit.time < 3.0
    assert hit.message().startswith(f"link '{hit.link}' hits link '{hit.other}' at t = ")


def test_six_axis_robot_in_a_scene():
    """The Puma 560 (six joints, limits a box in its joint angles) swings its waist past a
    pillar: the direct move hits it, the planned path does not, and the timed
    trajectory is free as well."""
    from robolang.robot import load
    puma = load("puma560")
    cell = Scene((Box("PILLAR", (0.6, 0.0, 0.4), (0.1, 0.1, 0.8)),))
    world = World(robot_collision_model(puma), cell)
    q0 = np.array([0.0, np.pi / 4, -np.pi, 0.0, np.pi / 4, 0.0])
    qa, qb = q0.copy(), q0.copy()
    qa[0], qb[0] = -1.0, 1.0
    hit = first_collision(world, np.stack([qa, qb]), 1.0)
    assert hit is not None and hit.other == "PILLAR"
    p = plan(puma, cell, qa, qb, seed=0, budget_s=5.0, world=world)
    assert first_collision(world, p.waypoints, 1.0) is None
    traj = timed_path(puma, world, p.waypoints)
    assert first_collision(world, traj.q, t=traj.t) is None
    assert np.all(traj.q >= puma.qlim[0] - 1e-9) and np.all(traj.q <= puma.qlim[1] + 1e-9)


@pytest.mark.usefixtures("require_toppra")
def test_time_optimal_timing_rides_a_limit(irb6, world):
    """toppra's timing of the planned path keeps every limit and, being time-optimal,
    rides one of them almost all the time; it is faster than the vias timing."""
    p = plan(irb6, world.scene, QA, QB, seed=1, budget_s=5.0, world=world)
    fast = timed_path(irb6, world, p.waypoints, method="toppra")
    slow = timed_path(irb6, world, p.waypoints, method="vias")
    assert first_collision(world, fast.q, t=fast.t) is None
    assert np.allclose(fast.q[0], QA) and np.allclose(fast.q[-1], QB, atol=1e-9)
    v = np.abs(irb6.limit_rates(fast.qd)) / irb6.qd_max          # (m, n), ABB axes
    a = np.abs(irb6.limit_rates(fast.qdd)) / irb6.qdd_max
    tau = np.abs(fast.tau) / irb6.tau_max
    assert v.max() <= 1.0 and tau.max() <= 1.0
    assert a[1:-1].max() <= 1.0 + 1e-6
    active = np.maximum(np.maximum(v, a), tau).max(axis=1)      # the tightest limit, (m,)
    assert np.mean(active[1:-1] > 0.9) > 0.8
    assert fast.duration < slow.duration


@pytest.mark.parametrize("kwargs, match", [
    ({"budget_s": 0.0}, "budget_s must be a positive"),
    ({"seed": -1}, "seed must be an integer"),
    ({"pad": 0.0}, "pad must be a positive"),
    ({"simplification": "best"}, "simplification is 'shortcut', 'max' or 'reduce'"),
])
def test_bad_planner_arguments(irb6, world, kwargs, match):
    from robolang.errors import InputError
    with pytest.raises(InputError, match=match):
        plan(irb6, world.scene, QA, QB, world=world, **kwargs)
