"""The planner's fast state check against the exact one (docs/scene.md, *The fast state check*).

``World.segment_in_collision`` skips coal's exact check for the pairs its broad phase
shows free; its verdicts must be exactly those of ``World.in_collision_model`` (every
pair through coal), on single configurations and on segments checked in any order, for
the IRB-6 in a cell, the Puma 560 and a UR5 (URDF meshes) in a scene. The reference is
the exact check itself, state by state.
"""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robolang.control.cell import Cell
from robolang.robot import load
from robolang.robot.irb6 import abb_to_dh
from robolang.scene import Box, Cylinder, Scene, Sphere, World, robot_collision_model

CELL = (Box("TABLE", (0.9, -0.6, 0.35), (0.6, 0.5, 0.7)),
        Box("PILLAR", (0.95, 0.0, 0.9), (0.1, 0.3, 1.8), 0.4),
        Box("WALL", (-0.9, 0.0, 0.9), (0.002, 2.0, 1.8)),
        Sphere("LAMP", (0.0, 0.0, 2.2), 0.15),
        Cylinder("POST", (0.0, 0.7, 0.5), 0.08, 1.0))


def _worlds():
    irb6, puma, ur5 = load("irb6"), load("puma560"), load("ur5")
    ur5_model = Cell(ur5).world(0.0).collision
    out = {}
    for clearance in (0.0, 0.03):
        scene = Scene(CELL, clearance=clearance)
        out[("irb6", clearance)] = (irb6, World(robot_collision_model(irb6), scene))
        out[("puma560", clearance)] = (puma, World(robot_collision_model(puma), scene))
        # the UR5's shoulder stands within 30 mm of the floor: the clearance case without it
        out[("ur5", clearance)] = (ur5, World(ur5_model, Scene(CELL, floor=not clearance,
                                                               clearance=clearance)))
    return out


@pytest.fixture(scope="module")
def worlds():
    return _worlds()


KEYS = [(r, c) for r in ("irb6", "puma560", "ur5") for c in (0.0, 0.03)]


def _configs(robot, world, rng, k):
    lo, hi = robot.qlim
    c = rng.uniform(lo, hi, size=(k, robot.n))
    L0 = robot.limit_coords(np.zeros((1, robot.n)))[0]
    L = robot.limit_coords(np.eye(robot.n)) - L0
    q = np.linalg.solve(L.T, (c - L0).T).T
    return world.collision.model_q(q)


@pytest.mark.parametrize("key", KEYS)
@settings(max_examples=4, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 2**32 - 1))
def test_single_configurations_get_the_exact_verdict(worlds, key, seed):
    robot, world = worlds[key]
    qm = _configs(robot, world, np.random.default_rng(seed), 250)
    exact = np.array([world.in_collision_model(x) for x in qm])
    fast = np.array([world.segment_in_collision(x, x, [0.0]) == 0 for x in qm])
    assert 0.05 < exact.mean() < 0.95          # both verdicts are exercised
    assert np.array_equal(fast, exact)


@pytest.mark.parametrize("key", KEYS)
@settings(max_examples=4, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 2**32 - 1), length=st.sampled_from([0.02, 0.1, 0.5]))
def test_segments_get_the_exact_first_state(worlds, key, seed, length):
    robot, world = worlds[key]
    rng = np.random.default_rng(seed)
    ends = _configs(robot, world, rng, 2 * 25)
    for a, b in zip(ends[::2], ends[1::2]):
        b = a + (b - a) * length
        t = rng.permutation(np.arange(40) / 39.0)
        exact = next((i for i, x in enumerate(t) if world.in_collision_model(a + (b - a) * x)),
                     -1)
        assert world.segment_in_collision(a, b, t) == exact
        assert world.segment_in_collision(a, b, t, samples=1) == exact


def test_the_broad_phase_bounds_are_below_coal_distances(worlds):
    """Every pair's bound is at most coal's signed distance (the bound the check relies on)."""
    import pinocchio as pin

    for key in KEYS:
        robot, world = worlds[key]
        qm = _configs(robot, world, np.random.default_rng(7), 60)
        env_lb, self_lb = world._broad.bounds(qm)
        model, data = world.collision.model, world.collision.model.createData()
        for r, x in enumerate(qm):
            for gm, lb, ok in ((world._env, env_lb[r], world._broad.env_ok),
                               (world._self, self_lb[r], world._broad.self_ok)):
                gd = gm.createData()
                pin.computeDistances(model, data, gm, gd, x)
                d = np.array([res.min_distance for res in gd.distanceResults])
                free = ok & (d > 0)
                assert np.all(lb[free] <= d[free] + 1e-9), key


def test_the_broad_phase_clears_most_pairs(worlds):
    """Not a speed test: the broad phase must actually leave pairs out (else it is dead)."""
    robot, world = worlds[("irb6", 0.0)]
    qm = _configs(robot, world, np.random.default_rng(3), 100)
    env_lb, self_lb = world._broad.bounds(qm)
    assert np.mean(env_lb > world._broad.env_margin) > 0.5
    assert np.mean(self_lb > world._broad.self_margin) > 0.5


def test_plans_are_those_of_omples_discrete_validator(require_ompl, monkeypatch):
    """The segment validator checks OMPL's states and gives its verdicts: the same paths."""
    import importlib

    planning = importlib.import_module("robolang.scene.plan")

    irb6 = load("irb6")
    scene = Scene(CELL[:4])
    world = World(robot_collision_model(irb6), scene)
    qa = abb_to_dh(np.deg2rad([-60, 10, 0, 0, 0]))
    qb = abb_to_dh(np.deg2rad([60, 10, 0, 0, 0]))
    fast = [planning.plan(irb6, scene, qa, qb, seed=s, budget_s=10.0, world=world).waypoints
            for s in range(3)]
    monkeypatch.setattr(planning, "_segment_validator",
                        lambda ob, si, *args: si.getMotionValidator())
    slow = [planning.plan(irb6, scene, qa, qb, seed=s, budget_s=10.0, world=world).waypoints
            for s in range(3)]
    for a, b in zip(fast, slow):
        np.testing.assert_array_equal(a, b)
