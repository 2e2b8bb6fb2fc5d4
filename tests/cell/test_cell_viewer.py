"""The viewer draws the cell of the last "scene" marker (docs/scene.md, *The viewer*)."""

import time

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
