"""Collision models: distances against closed forms, the IRB-6 against the viewer's shapes."""

import numpy as np
import pytest

from robolang.robot import load
from robolang.robot.irb6 import IRB6, abb_to_dh
from robolang.scene import Box, Scene, Sphere, World, robot_collision_model
from robolang.viewer.geometry import linkage_poses, part_world_poses, robot_parts

from .conftest import RADIUS, point_robot, sphere_box_distance


def test_point_robot_distances_match_the_closed_form():
    box = Box("B", (0.5, -0.2, 0.4), (0.3, 0.2, 0.6))
    world = World(point_robot(), Scene((box,), floor=False))
    rng = np.random.default_rng(1)
    p = rng.uniform([-0.2, -0.8, -0.3], [1.2, 0.4, 1.1], size=(200, 3))
    # a sample of points inside the box and just outside it as well
    p[:40] = rng.uniform(np.subtract(box.centre, 0.15), np.add(box.centre, 0.15), (40, 3))
    expected = sphere_box_distance(p, box.centre, box.size)
    got = np.array([world.distances(x)[0] for x in p])
    assert np.abs(got - expected).max() < 1e-6
    assert (expected < 0).any() and (expected > 0).any()
    hit = world.in_collision_batch(p)
    assert np.array_equal(hit, expected < 0)


def test_rotated_box_and_the_floor():
    # a box turned 45° about z: the corner points along x at √2·0.1 from the centre
    world = World(point_robot(), Scene((Box("B", (0, 0, 0.5), (0.2, 0.2, 0.2), np.pi / 4),)))
    d = world.distances([0.5, 0.0, 0.5])[0]
    assert d == pytest.approx(0.5 - np.sqrt(2) * 0.1 - RADIUS, abs=1e-6)
    # the floor is the half space z ≤ 0: at height 0.02 the ball is 30 mm in
    c = world.contact([2.0, 2.0, 0.02])
    assert c.other == "FLOOR" and c.distance == pytest.approx(0.02 - RADIUS, abs=1e-6)
    assert World(point_robot(), Scene(floor=False)).contact([2.0, 2.0, 0.02]) is None


def test_clearance_makes_near_configurations_collide():
    sc = Scene((Sphere("S", (1.0, 0, 0.5), 0.1),), floor=False)
    at = [1.0 - 0.1 - RADIUS - 0.02, 0.0, 0.5]        # 20 mm away
    assert not World(point_robot(), sc).in_collision(at)
    assert World(point_robot(), sc.with_clearance(0.03)).in_collision(at)
    assert not World(point_robot(), sc.with_clearance(0.01)).in_collision(at)


def _model_world_poses(cm, robot, q):
    """World poses (N, G, 4, 4) of the collision shapes, from Pinocchio's kinematics."""
    import pinocchio as pin
    data, gd = cm.model.createData(), cm.geometry.createData()
    out = []
    for x in cm.model_q(q):
        pin.updateGeometryPlacements(cm.model, data, cm.geometry, gd, x)
        out.append([robot.base @ m.homogeneous for m in gd.oMg])
    return np.array(out)


@pytest.mark.parametrize("name", ["irb6", "puma560", "stanford"])
def test_shapes_sit_where_the_viewer_draws_them(name):
    robot = load(name)
    cm = robot_collision_model(robot)
    lo, hi = robot.dh_bounds()
    lo = np.where(np.isfinite(lo), lo, -np.pi)
    hi = np.where(np.isfinite(hi), hi, np.pi)
    q = np.random.default_rng(2).uniform(lo, hi, size=(20, robot.n))
    frames = robot.fkine_all(q)
    parts = robot_parts(robot)
    viewer = part_world_poses(parts, frames)                         # (N, P, 4, 4)
    ours = _model_world_poses(cm, robot, q)
    assert [g.name for g in cm.geometry.geometryObjects][:len(parts)] == [p.name for p in parts]
    assert np.abs(ours[:, :len(parts)] - viewer).max() < 1e-9
    link = linkage_poses(robot, frames)
    for k, g in enumerate(cm.geometry.geometryObjects[len(parts):], len(parts)):
        # the parallelogram parts: same centre and axis (a square section's roll is free)
        assert np.abs(ours[:, k, :3, 3] - link[g.name][:, :3, 3]).max() < 1e-9
        assert np.abs(np.abs(np.einsum("ni,ni->n", ours[:, k, :3, 2],
                                       link[g.name][:, :3, 2])) - 1).max() < 1e-9
    assert len(link) == (3 if name == "irb6" else 0)


def test_displacement_bound_holds_for_every_shape_corner(irb6, irb6_model):
    """No point moves farther than the bound between two configurations (the premise of
    the no-tunnelling argument), checked on the corners of every shape's bounding box."""
    cm = irb6_model
    lo, hi = irb6.dh_bounds()
    rng = np.random.default_rng(3)
    qa = rng.uniform(lo, hi, size=(30, 5))
    qb = qa + rng.normal(0, 0.05, size=(30, 5))
    corners = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T   # (8, 3)
    pa, pb = _model_world_poses(cm, irb6, qa), _model_world_poses(cm, irb6, qb)
    bound = np.array([cm.displacement_bound(np.stack([a, b]))[0] for a, b in zip(qa, qb)])
    for k, g in enumerate(cm.geometry.geometryObjects):
        shape = g.geometry
        shape.computeLocalAABB()
        half = np.maximum(np.abs(shape.aabb_local.min_), np.abs(shape.aabb_local.max_))
        pts = corners * half                                           # (8, 3) local
        xa = np.einsum("nij,pj->npi", pa[:, k, :3, :3], pts) + pa[:, k, None, :3, 3]
        xb = np.einsum("nij,pj->npi", pb[:, k, :3, :3], pts) + pb[:, k, None, :3, 3]
        moved = np.linalg.norm(xb - xa, axis=2).max(axis=1)
        assert np.all(moved <= bound + 1e-12), g.name


def test_adjacent_links_are_never_a_self_pair(irb6_model):
    cm = irb6_model
    parent = [g.parentJoint for g in cm.geometry.geometryObjects]
    for i, j in cm.self_pairs:
        a, b = parent[i], parent[j]
        assert a != b and cm.model.parents[a] != b and cm.model.parents[b] != a


def test_home_is_free_and_the_robot_stands_on_the_floor(irb6, irb6_model):
    world = World(irb6_model, Scene())
    assert world.contact(irb6.home()) is None
    names = {irb6_model.geometry.geometryObjects[i].name for i in irb6_model.floor_rest}
    assert "pedestal" in names


def test_self_collision_upper_arm_folded_onto_the_column():
    # with its limits opened up, the IRB-6 can hang its upper arm down beside the
    # column: lower arm vertical (a2 = 0) and the upper arm 90° below horizontal
    wide = np.deg2rad([[-170, -100, -100, -100, -180], [170, 100, 100, 100, 180]])
    robot = IRB6(qlim=wide)
    world = World(robot_collision_model(robot), Scene())
    c = world.contact(abb_to_dh(np.deg2rad([0, 0, 90, 0, 0])))
    assert c is not None and c.self_collision and c.distance < 0
    assert {c.link, c.other} & {"column"} and {c.link, c.other} & {"upper arm", "wrist",
                                                                    "flange", "gripper"}
    assert world.contact(abb_to_dh(np.deg2rad([0, 0, 30, 0, 0]))) is None
