"""The robots' shapes (robolang.robot.shapes): drawn and collision-checked exactly as before
they moved into the robot layer, and no robot-specific branch left in the viewer or scene.

tests/robot/data/shapes_before.json.gz was written by the implementation these shapes
replaced (robolang/viewer/geometry.py's robot_parts, linkage_parts, linkage_poses and
robolang/scene/collision.py's robot_collision_model before the move), for the IRB-6
(standard, modified, with a TCP), the Puma 560 and the Stanford arm at fixed random
configurations inside their limits: every part's world pose, the parallelogram's poses and
the collision model's shapes, links, pairs, joint map and shape placements.
"""

import gzip
import json
import pathlib
import re

import numpy as np
import pinocchio as pin
import pytest

from robolang.robot import load
from robolang.robot.irb6 import IRB6, abb_to_dh
from robolang.robot.shapes import part_world_poses
from robolang.scene import robot_collision_model

ROOT = pathlib.Path(__file__).resolve().parents[2]
BEFORE = json.loads(gzip.decompress((pathlib.Path(__file__).parent / "data"
                                     / "shapes_before.json.gz").read_bytes()))
ROBOTS = {"irb6": lambda: load("irb6"), "irb6_modified": lambda: IRB6(convention="modified"),
          "irb6_tcp": lambda: IRB6(tcp=0.12), "puma560": lambda: load("puma560"),
          "stanford": lambda: load("stanford")}


def _configs(robot, rng, N=6):
    u = rng.uniform(0, 1, (N, robot.n))
    if robot.kind == "irb6":
        lo, hi = robot.qlim
        return abb_to_dh(lo + u * (hi - lo))
    lo, hi = robot.dh_bounds()
    lo, hi = np.where(np.isfinite(lo), lo, -np.pi), np.where(np.isfinite(hi), hi, np.pi)
    return lo + u * (hi - lo)


def _all_configs():
    """The configurations of the stored data: one generator, the robots in the stored order."""
    rng = np.random.default_rng(20261216)
    return {name: _configs(ROBOTS[name](), rng) for name in BEFORE}


CONFIGS = _all_configs()


@pytest.mark.parametrize("name", list(ROBOTS))
def test_drawing_is_the_one_from_before_the_move(name):
    robot, before = ROBOTS[name](), BEFORE[name]
    q = CONFIGS[name]
    shapes = robot.shapes()
    assert [[p.name, p.kind, p.frame, list(p.size), p.role] for p in shapes.parts] == \
        before["parts"]
    assert [[p.name, p.kind, list(p.size), p.role] for p in shapes.linkage] == before["linkage"]
    F = robot.fkine_all(q)
    W = part_world_poses(shapes.parts, F, np.linspace(0, 1, len(q)))
    np.testing.assert_allclose(W, before["world"], atol=1e-12, rtol=0)
    poses = shapes.linkage_poses(F)
    assert sorted(poses) == sorted(before["linkage_world"])
    for k, v in poses.items():
        np.testing.assert_allclose(v, before["linkage_world"][k], atol=1e-12, rtol=0)


@pytest.mark.parametrize("name", list(ROBOTS))
@pytest.mark.parametrize("grip", [0.0, 1.0])
def test_collision_model_is_the_one_from_before_the_move(name, grip):
    robot, before = ROBOTS[name](), BEFORE[name][f"collision{int(grip)}"]
    cm = robot_collision_model(robot, grip=grip)
    assert [o.name for o in cm.geometry.geometryObjects] == before["names"]
    assert list(cm.links) == before["links"]
    assert [int(o.parentJoint) for o in cm.geometry.geometryObjects] == before["parents"]
    assert [list(p) for p in cm.self_pairs] == before["self_pairs"]
    assert sorted(cm.floor_rest) == before["floor_rest"]
    np.testing.assert_allclose(cm.q_map, before["q_map"], atol=0)
    np.testing.assert_allclose(cm.rate_weight, before["rate_weight"], atol=1e-12, rtol=0)
    data, gd = cm.model.createData(), pin.GeometryData(cm.geometry)
    for qi, world in zip(CONFIGS[name], before["world"]):
        pin.updateGeometryPlacements(cm.model, data, cm.geometry, gd, cm.model_q(qi))
        got = [gd.oMg[i].homogeneous for i in range(cm.geometry.ngeoms)]
        np.testing.assert_allclose(got, world, atol=1e-12, rtol=0)


def test_viewer_and_scene_have_no_robot_specific_branch():
    """docs/architecture.md: a robot carries its own shapes; the viewer's geometry and the
    scene's collision model ask it, and the scene does not import the viewer."""
    for rel in ("robolang/viewer/geometry.py", "robolang/viewer/scene.py",
                "robolang/scene/collision.py"):
        code = (ROOT / rel).read_text()
        assert not re.search(r"kind\s*==\s*[\"']irb6|_irb6|IRB6_", code), rel
    for path in (ROOT / "robolang/scene").glob("*.py"):
        assert not re.search(r"from \.\.viewer|robolang\.viewer", path.read_text()), path.name


def test_a_urdf_robots_chain_shapes_follow_its_frames():
    """The cylinders of a URDF robot run from each frame's origin to the next one's."""
    try:
        robot = load("ur5")
    except Exception as exc:  # the optional extra
        pytest.skip(f"needs the robots extra: {exc}")
    q = robot.home() + 0.3
    F = robot.fkine_all(q)
    segs = [p for p in robot.shapes().parts if p.name.startswith("seg")]
    assert segs
    for p in segs:
        k = p.frame
        mid = (F[k] @ p.pose)[:3, 3]
        np.testing.assert_allclose(mid, (F[k, :3, 3] + F[k + 1, :3, 3]) / 2, atol=1e-12)
        assert abs(p.size[1] - np.linalg.norm(F[k + 1, :3, 3] - F[k, :3, 3])) < 1e-12
