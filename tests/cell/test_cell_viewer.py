"""The viewer draws the cell of the last "scene" marker (docs/scene.md, *The viewer*)."""

import time
from pathlib import Path

import numpy as np

from robolang.control import Controller
from robolang.lang import Interpreter, parse
from robolang.robot import load

import robolang.viewer as viewer_mod
from tests.viewer.synth import synth_recording  # noqa: E402


def test_obstacles_of_the_program_are_drawn_where_they_stand():
    c = Controller(check_only=True, output=lambda s: None)
    Interpreter(parse("10 BOX Wall 800 0 675 400 20 350 90\n20 CYLINDER Post 0 900 500 50 1000\n"
                      "30 SPHERE Ball -500 -500 300 100: SPHERE Gone 0 0 2000 10\n"
                      "40 REMOVE gone\n"), c).run()
    scenes = [m for m in c.recording().markers if m["kind"] == "scene"]
    c.close()
    assert len(scenes) == 5 and [o["name"] for o in scenes[-1]["obstacles"]] == [
        "Wall", "Post", "Ball"]
    rec = synth_recording(load("irb6"), duration=0.5)
    rec.markers = list(rec.markers) + scenes
    v = viewer_mod.Viewer(port=0, verbose=False)
    try:
        v.load(rec)
        time.sleep(0.3)
        nodes = v.server.scene._handle_from_node_name
        wall, post, ball = (nodes[f"/markers/cell/{k}_{n}"] for k, n in
                            enumerate(("Wall", "Post", "Ball")))
        assert not any(n.startswith("/markers/cell/") and "Gone" in n for n in nodes)
        np.testing.assert_allclose(wall.position, (0.8, 0.0, 0.675))
        # turned 90 degrees about z: the quaternion (cos 45°, 0, 0, sin 45°)
        np.testing.assert_allclose(wall.wxyz, (np.sqrt(0.5), 0, 0, np.sqrt(0.5)), atol=1e-9)
        np.testing.assert_allclose(post.position, (0.0, 0.9, 0.5))
        np.testing.assert_allclose(ball.position, (-0.5, -0.5, 0.3))
    finally:
        v.close()


# ---------------------------------------------------------------------- red links, plans
#: fingertip face below the flange target with the tool straight down, mm (by hand, as in
#: tests/cell/test_cell.py: the finger box is 2.2 r long, centred 1.6 r along the tool
#: axis, r = 0.035 · scale, so its far face is 2.7 r = 180.97 mm from the tool frame)
FINGER = 180.9675
TIP = 800.0 - FINGER          # fingertip z with the flange at z = 800, mm: 619.03
assert 10.0 < TIP - 589.0 < 50.0 and TIP < 640.0   # Plate top 589 mm, Slab bottom 640 mm

#: Plate top 30 mm below the fingertips; Slab through them (640 … 660 mm, 21 mm deep)
RED_PROGRAM = f"""10 JPOS 800 0 800 -90 0 2
20 BOX Plate 800 0 579 400 400 20
30 CLEARANCE 50
40 WAIT 0.5
50 CLEARANCE 10
60 WAIT 0.5
70 BOX Slab 800 0 650 400 400 20
80 WAIT 0.5
90 REMOVE Slab
100 WAIT 0.5
"""


def _red_run():
    c = Controller(output=lambda s: None, trace=lambda s: None)
    Interpreter(parse(RED_PROGRAM), c).run()
    rec = c.recording()
    c.close()
    return rec


def _violating_links(robot, q, grip, obstacles, clearance):
    """Links within ``clearance`` (m) of an obstacle or touching another link, from the
    pair distances of robolang.scene (``World.pair_distance``: coal distance queries, not
    the viewer's collision requests), in a World built from the program's own numbers."""
    from robolang.scene import Scene, World, robot_collision_model
    from robolang.scene.collision import Contact

    w = World(robot_collision_model(robot, grip=grip), Scene(tuple(obstacles), True, clearance))
    links = set(w.collision.links)
    out = set()
    for link in links:
        for other in w.obstacle_names:
            c = Contact(link, other, False, 0.0)
            if w._pairs_of(c)[2] and w.pair_distance(q, c) < clearance:
                out.add(link)
        for other in links - {link}:
            c = Contact(link, other, True, 0.0)
            if w._pairs_of(c)[2] and w.pair_distance(q, c) < 0.0:
                out.add(link)
    return out


def test_links_inside_the_clearance_or_in_an_obstacle_are_red_at_that_time():
    from robolang.scene import Box
    from robolang.viewer import geometry as geo
    from robolang.viewer.cellview import RED

    rec = _red_run()
    robot = viewer_mod.recording_robot(rec)
    plate = Box("Plate", (0.8, 0.0, 0.579), (0.4, 0.4, 0.02))
    slab = Box("Slab", (0.8, 0.0, 0.650), (0.4, 0.4, 0.02))
    # the cell of each moment, by hand from the program: (time, obstacles, clearance m,
    # must be red?) — 2.0 s the JPOS ends; each WAIT is 0.5 s
    cases = [(1.0, None, None, False),             # no scene statement yet
             (2.2, [plate], 0.050, True),          # 30 mm gap < 50 mm clearance
             (2.7, [plate], 0.010, False),         # 30 mm gap > 10 mm
             (3.2, [plate, slab], 0.010, True),    # the fingers 21 mm deep in the slab
             (3.7, [plate], 0.010, False)]         # the slab removed
    v = viewer_mod.Viewer(port=0, verbose=False)
    try:
        v.load(rec)
        for t, obstacles, clearance, red in cases:
            i = v.show_time(t)
            q, grip = rec.q[i], rec.grip[i]
            if obstacles is None:
                assert v.red_links == frozenset(), t
                continue
            # the flange where the hand figure puts it (the robot stands still)
            flange = robot.fkine(q[None])[0]
            assert abs(flange[2, 3] * 1000.0 - 800.0) < 0.5, t
            if red:
                assert "gripper" in v.red_links, t
            g = 1.0 if grip >= 0.5 else 0.0
            expected = _violating_links(robot, q, g, obstacles, clearance)
            assert bool(expected) == red, (t, expected)
            assert set(v.red_links) == expected, t
            # the red links' parts are drawn red, every other part in its own colour
            parts = {p.name: p for p in geo.robot_parts(robot) + geo.linkage_parts(robot)}
            nodes = {**v.actual.part_nodes, **v.actual.linkage_nodes}
            for name, node in nodes.items():
                want = RED if name in v.actual.red else geo.COLORS[parts[name].role]
                assert tuple(node.color) == tuple(want), (t, name)
            if red:     # the fingers are what comes near (or into) the boxes
                assert {"finger_left", "finger_right"} <= set(v.actual.red), v.actual.red
        # the cell drawn is the cell at the shown time: the slab only while it stands
        names = lambda: {n for n in v.server.scene._handle_from_node_name
                         if n.startswith("/markers/cell/")}
        v.show_time(3.2)
        time.sleep(0.1)
        assert any(n.endswith("_Slab") for n in names())
        v.show_time(3.7)
        assert not any(n.endswith("_Slab") for n in names()) and any(
            n.endswith("_Plate") for n in names())
        v.show_time(1.0)
        assert not names()
    finally:
        v.close()


def test_a_planned_path_is_drawn_with_its_waypoints_and_survives_save(tmp_path):
    from robolang.control.recording import Recording
    from robolang.viewer.app import PLAN_COLOR

    text = (Path(__file__).resolve().parents[2] / "programs" / "cell.rob").read_text()
    c = Controller(check_only=True, output=lambda s: None, trace=lambda s: None)
    Interpreter(parse(text), c, output=lambda s: None).run()
    rec = c.recording()
    c.close()
    plans = [m for m in rec.markers if m["kind"] == "plan"]
    # lines 220 and 230 of programs/cell.rob: over the fixture (800 -250 800 mm) to the
    # other side of the wall (800 250 800) and back, the flange straight down (no TOOL)
    assert [m["line"] for m in plans] == [220, 230]
    ends = [((0.8, -0.25, 0.8), (0.8, 0.25, 0.8)), ((0.8, 0.25, 0.8), (0.8, -0.25, 0.8))]
    for m, (a, b) in zip(plans, ends):
        W = np.asarray(m["waypoints"])
        assert W.shape[0] >= 3 and W.shape[1] == 3     # round the wall: not straight
        np.testing.assert_allclose(W[0], a, atol=1e-4)
        np.testing.assert_allclose(W[-1], b, atol=1e-4)
        np.testing.assert_allclose(m["position"], a, atol=1e-4)
    path = tmp_path / "cell.npz"
    rec.save(path)
    back = Recording.load(path)
    assert [m for m in back.markers if m["kind"] == "plan"] == plans
    v = viewer_mod.Viewer(port=0, verbose=False)
    try:
        v.load(back)
        time.sleep(0.3)
        nodes = v.server.scene._handle_from_node_name
        for m in plans:
            k = back.markers.index(m)
            line = nodes[f"/markers/plan{k}"]
            W = np.asarray(m["waypoints"])
            # the polyline: one segment from each waypoint to the next
            np.testing.assert_allclose(np.asarray(line.points), np.stack([W[:-1], W[1:]], 1),
                                       atol=1e-6)
            for j, w in enumerate(W):
                np.testing.assert_allclose(nodes[f"/markers/plan{k}_wp{j}"].position, w,
                                           atol=1e-6)
            assert tuple(nodes[f"/markers/plan{k}_wp0"].color) == PLAN_COLOR
    finally:
        v.close()
