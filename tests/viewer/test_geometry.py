"""The primitive-shape robot model: parts follow the DH frames, the parallelogram closes."""

import numpy as np
import pytest
import viser.transforms as vtf
from hypothesis import given, settings
from hypothesis import strategies as st

from robolang.robot import load
from robolang.robot.irb6 import IRB6, abb_to_dh
from robolang.viewer import geometry as geo

ROBOTS = {"irb6": load("irb6"), "irb6-modified": IRB6(convention="modified"),
          "puma560": load("puma560"), "stanford": load("stanford")}

unit = st.lists(st.floats(-1.0, 1.0), min_size=6, max_size=6)


def _q_inside(robot, u):
    """Joint values inside the limits from u in [-1, 1]^6."""
    u = np.asarray(u[: robot.n])
    if robot.kind == "irb6":
        lo, hi = robot.qlim
        return abb_to_dh(lo + (u + 1) / 2 * (hi - lo))
    lo, hi = robot.dh_bounds()
    lo, hi = np.where(np.isfinite(lo), lo, -np.pi), np.where(np.isfinite(hi), hi, np.pi)
    return lo + (u + 1) / 2 * (hi - lo)


def _world(frames, k, p):
    return frames[k, :3, :3] @ p + frames[k, :3, 3]


@pytest.mark.parametrize("name", ["irb6", "irb6-modified", "puma560"])
@settings(max_examples=25, deadline=None)
@given(u=unit)
def test_link_segments_chain_from_base_to_tool(name, u):
    """For revolute arms the segments form one connected polyline base origin → tool origin
    that visits every joint-axis frame origin."""
    robot = ROBOTS[name]
    frames = robot.fkine_all(_q_inside(robot, u))
    pts = [(_world(frames, k, p0), _world(frames, k, p1)) for k, p0, p1 in geo.link_segments(robot)]
    np.testing.assert_allclose(pts[0][0], frames[0, :3, 3], atol=1e-12)
    np.testing.assert_allclose(pts[-1][1], frames[-1, :3, 3], atol=1e-12)
    for (_, b), (a, _) in zip(pts[:-1], pts[1:]):
        np.testing.assert_allclose(a, b, atol=1e-12)
    vertices = np.array([p[0] for p in pts] + [pts[-1][1]])
    for j in range(robot.n):
        o = frames[geo.joint_frame_index(robot, j), :3, 3]
        assert np.min(np.linalg.norm(vertices - o, axis=1)) < 1e-9


def test_irb6_segments_have_the_real_dimensions():
    lengths = sorted(round(float(np.linalg.norm(p1 - p0)), 6)
                     for _, p0, p1 in geo.link_segments(ROBOTS["irb6"]))
    assert lengths == [0.095, 0.45, 0.67, 0.7]


@settings(max_examples=20, deadline=None)
@given(u=unit)
def test_stanford_prismatic_rod_lies_on_joint_axis(u):
    robot = ROBOTS["stanford"]
    frames = robot.fkine_all(_q_inside(robot, u))
    k, p0, p1 = [s for s in geo.link_segments(robot) if s[0] == 3][0]
    a, b = _world(frames, k, p0), _world(frames, k, p1)
    z = frames[2, :3, 2]  # joint 3 slides along z2 through o2
    d = (b - a) / np.linalg.norm(b - a)
    assert abs(abs(d @ z) - 1) < 1e-9
    o2 = frames[2, :3, 3]
    assert np.linalg.norm(np.cross(o2 - a, z)) < 1e-9  # o2 on the rod's line …
    # … between its ends (an end reaches o2 with the joint at its limit): it slides through
    assert (o2 - a) @ (b - o2) >= -1e-12


@settings(max_examples=30, deadline=None)
@given(u=unit)
def test_irb6_parallelogram_closes(u):
    """Rod ∥ lower arm with its length, crank and lever ∥ upper arm: a parallelogram."""
    robot = ROBOTS["irb6"]
    frames = robot.fkine_all(_q_inside(robot, u)[None])
    P = geo.linkage_poses(robot, frames)
    S, E, W = frames[0, 1, :3, 3], frames[0, 2, :3, 3], frames[0, 3, :3, 3]
    lower = (E - S) / np.linalg.norm(E - S)
    upper = (W - E) / np.linalg.norm(W - E)
    assert abs(P["rod"][0, :3, 2] @ lower) == pytest.approx(1, abs=1e-12)
    assert abs(P["crank"][0, :3, 2] @ upper) == pytest.approx(1, abs=1e-12)
    assert abs(P["lever"][0, :3, 2] @ upper) == pytest.approx(1, abs=1e-12)
    rod = {p.name: p for p in geo.linkage_parts(robot)}["rod"]
    assert rod.size[1] == pytest.approx(np.linalg.norm(E - S))
    # the rod's ends are the crank's and lever's outer ends
    c = {p.name: p for p in geo.linkage_parts(robot)}["crank"].size[2]
    end = lambda T, L, sgn: T[0, :3, 3] + sgn * L / 2 * T[0, :3, 2]
    np.testing.assert_allclose(end(P["rod"], rod.size[1], -1), end(P["crank"], c, 1), atol=1e-12)
    np.testing.assert_allclose(end(P["rod"], rod.size[1], 1), end(P["lever"], c, 1), atol=1e-12)


@pytest.mark.parametrize("name", list(ROBOTS))
def test_part_world_poses_follow_frames_and_gripper(name):
    robot = ROBOTS[name]
    parts = geo.robot_parts(robot)
    q = np.random.default_rng(3).uniform(-0.5, 0.5, (4, robot.n))
    frames = robot.fkine_all(q)
    closed = geo.part_world_poses(parts, frames, np.ones(4))
    opened = geo.part_world_poses(parts, frames, np.zeros(4))
    for j, p in enumerate(parts):
        np.testing.assert_allclose(closed[:, j], frames[:, p.frame] @ p.pose, atol=1e-12)
    names = [p.name for p in parts]
    L, R = names.index("finger_left"), names.index("finger_right")
    gap = lambda X: np.linalg.norm(X[:, L, :3, 3] - X[:, R, :3, 3], axis=1)
    shift = np.linalg.norm(parts[L].open_shift)
    np.testing.assert_allclose(gap(opened) - gap(closed), 2 * shift, atol=1e-12)
    assert len(set(names)) == len(names)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(lambda v: np.linalg.norm(v) > 0.1))
def test_quaternion_matches_viser(v):
    w = np.asarray(v) / np.linalg.norm(v)
    R = vtf.SO3(w).as_matrix()
    q = geo.quat_wxyz(R)
    np.testing.assert_allclose(geo.quat_to_matrix(q), R, atol=1e-12)
    assert min(np.linalg.norm(q - w), np.linalg.norm(q + w)) < 1e-9


def test_segment_pose_runs_along_segment():
    rng = np.random.default_rng(0)
    p0, p1 = rng.normal(size=(50, 3)), rng.normal(size=(50, 3))
    T, L = geo.segment_pose(p0, p1)
    np.testing.assert_allclose(T[:, :3, 3] + L[:, None] / 2 * T[:, :3, 2], p1, atol=1e-12)
    np.testing.assert_allclose(T[:, :3, :3] @ np.swapaxes(T[:, :3, :3], 1, 2),
                               np.broadcast_to(np.eye(3), (50, 3, 3)), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(T[:, :3, :3]), 1.0)


@pytest.mark.parametrize("name", ["irb6", "puma560"])
def test_workspace_points_are_reachable_tool_positions(name):
    robot = ROBOTS[name]
    pts = geo.workspace_points(robot, count=4000)
    assert len(pts) > 1000
    reach = geo.robot_scale(robot)
    assert np.all(np.linalg.norm(pts - robot.base[:3, 3], axis=1) <= reach + 1e-9)
    if name == "irb6":  # within the arm's reach from the shoulder
        l1, l2, l3 = robot.lengths
        d = np.linalg.norm(pts - [0.0, 0.0, l1], axis=1)
        assert d.max() <= l2 + l3 + robot.tool_length + 1e-9


@pytest.mark.parametrize("name", ["irb6", "puma560"])
def test_workspace_profile_is_the_farthest_point_per_sector(name):
    """Brute force: in each angular sector about the centroid, the profile holds the farthest point."""
    robot = ROBOTS[name]
    bins = 24
    prof = geo.workspace_profile(robot, count=3000, bins=bins)
    p = geo.workspace_points(robot, count=3000)
    rz = np.column_stack([np.hypot(p[:, 0], p[:, 1]), p[:, 2]])
    c = rz.mean(axis=0)
    expected = []
    for b in range(bins):
        a0, a1 = -np.pi + 2 * np.pi * b / bins, -np.pi + 2 * np.pi * (b + 1) / bins
        ang = np.arctan2(rz[:, 1] - c[1], rz[:, 0] - c[0])
        inside = (ang >= a0) & (ang < a1)
        if inside.any():
            d = np.linalg.norm(rz[inside] - c, axis=1)
            expected.append(rz[inside][np.argmax(d)])
    np.testing.assert_allclose(prof, np.array(expected), atol=1e-12)
    seg = geo.workspace_outline(robot, count=3000)
    assert seg.shape[1:] == (2, 3) and np.all(np.isfinite(seg))
    rho = np.hypot(seg[..., 0], seg[..., 1])
    assert rho.max() == pytest.approx(geo.workspace_profile(robot, count=3000)[:, 0].max())
