"""Real-browser tests: headless Chromium renders the viewer; the robot's pixels are where it stands.

Chromium (Debian's ``chromium``; ``.ci/install-chromium.sh`` installs it) is driven through
the DevTools protocol in real time. The viewer's own camera report (viser clients send
their camera pose, field of view and image size) lets the test project points of the
robot into the screenshot and require ABB-orange pixels there.
"""

import io
import os
import threading
import time

import numpy as np
import pytest

from robolang.robot import load
from robolang.viewer import Viewer
from robolang.viewer import geometry as geo

from .browser import CameraSpy, chromium, orange_mask, orange_near, project, red_mask
from .synth import synth_recording

#: In CI (``CI=true``, as .ci/run sets it) a missing Chromium fails these tests: they must run.
IN_CI = os.environ.get("CI", "").strip().lower() in ("true", "1", "yes")

pytestmark = pytest.mark.skipif(chromium() is None and not IN_CI,
                                reason="needs Debian's chromium (.ci/install-chromium.sh)")


@pytest.fixture(autouse=True)
def _chromium_present():
    if chromium() is None:
        pytest.fail("CI=true but Chromium is missing: install it with .ci/install-chromium.sh "
                    "(the browser tests must not skip in CI)")

PROGRAM = """10 IPRETRAJ
20 JVIA 928.58 0.00 1122.93 5.97 -78.21 2.0
30 JPOS 794.20 4.76 718.94 5.97 -78.21 3.0
40 JPOS 928.58 0.00 1122.93 5.97 -78.21 2.0
50 QPRETRAJ
60 STOP
"""


def _img(png: bytes) -> np.ndarray:
    import imageio.v3 as iio
    return iio.imread(io.BytesIO(png))[..., :3].astype(int)


def _until(cond, timeout, step=0.1):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = cond()
        if value:
            return value
        time.sleep(step)
    return cond()


def _shot_showing(browser, spy, points, timeout=25.0, save=None):
    """Screenshots until every world point (N, 3) projects onto orange; returns the last frame."""
    assert _until(lambda: spy.camera is not None, timeout), "the client never reported its camera"
    end = time.monotonic() + timeout
    while True:
        img = _img(browser.screenshot(save))
        with spy.lock:
            cam = dict(spy.camera)
        uv = project(cam, points)
        hit = orange_near(orange_mask(img), uv)
        if hit.all() or time.monotonic() > end:
            return img, uv, hit
        time.sleep(0.3)


def test_replay_renders_the_robot_where_it_stands(tmp_path):
    from .cdp import Browser

    robot = load("irb6")
    rec = synth_recording(robot, duration=1.0)
    with Viewer(port=0, verbose=False) as viewer:
        spy = CameraSpy(viewer.server)
        viewer.load(rec)
        i = viewer.show_time(0.6)
        F = robot.fkine_all(rec.q[i])
        # the orange links: column, lower arm, upper arm (mid-points) and the parallelogram rod
        body = [(k, (p0 + p1) / 2) for k, p0, p1 in geo.link_segments(robot)][:3]
        pts = np.array([F[k, :3, :3] @ p + F[k, :3, 3] for k, p in body]
                       + [geo.linkage_poses(robot, F[None])["rod"][0, :3, 3]])
        with Browser(chromium(), viewer.url) as tab1, Browser(chromium(), viewer.url) as tab2:
            assert _until(lambda: viewer.client_count() == 2, 20), "two tabs did not both connect"
            img, uv, hit = _shot_showing(tab1, spy, pts, save=str(tmp_path / "replay.png"))
        assert spy.connected >= 2
        assert hit.all(), f"no robot colour at projected points {uv[~hit]} (see {tmp_path})"
        mask = orange_mask(img)
        assert 1500 < mask.sum() < 0.25 * mask.size   # a robot, not an orange screen
        # background far from the robot is not orange
        H, W = mask.shape
        lo = np.clip(uv.min(axis=0) - 150, 0, [W, H]).astype(int)
        assert not mask[:, : lo[0]].any() and not mask[H - 40:, :].any()
        assert viewer.client_count() == 0 or _until(lambda: viewer.client_count() == 0, 10)


def test_running_program_in_the_browser_and_closing_it_does_not_stop_the_program(tmp_path):
    from robolang.control import Controller
    from robolang.lang import Interpreter, parse

    from .cdp import Browser

    with Viewer(port=0, verbose=False) as viewer:
        spy = CameraSpy(viewer.server)
        controller = Controller(realtime=True, observers=[viewer], name="browser-test",
                                program=PROGRAM)
        outcome = {}

        def run():
            try:
                outcome["result"] = Interpreter(parse(PROGRAM, "browser.rob"), controller).run()
            except BaseException as exc:  # reported below
                outcome["error"] = exc
            finally:
                controller.close()

        program = threading.Thread(target=run, daemon=True)
        program.start()
        column = np.array([[0.0, 0.0, 0.3], [0.0, 0.0, 0.5]])  # on the waist axis: any pose
        with Browser(chromium(), viewer.url) as tab:
            assert _until(lambda: viewer.client_count() == 1, 20), "the browser did not connect"
            img, uv, hit = _shot_showing(tab, spy, column, save=str(tmp_path / "live.png"))
            running = program.is_alive()
            samples = len(viewer.timeline.snapshot().t)
        assert hit.all(), f"no robot colour on the column at {uv} (see {tmp_path})"
        assert orange_mask(img).sum() > 1500
        assert running and samples > 0, "the screenshot should catch the program running"
        program.join(timeout=40)  # the browser is gone; the program goes on to its end
        assert not program.is_alive()
        assert "error" not in outcome, outcome.get("error")
        rec = controller.recording()
        assert viewer.finished and len(viewer.timeline.snapshot().t) == len(rec.t)
        # the last frame stays: the viewer shows the recording's final pose
        viewer.show_time(rec.t[-1])
        np.testing.assert_allclose(viewer.actual.frames[-1].position,
                                   controller.robot.fkine(rec.q[-1])[:3, 3], atol=1e-6)


def test_a_link_in_an_obstacle_is_red_in_the_browser(tmp_path):
    """A cell run (tests/cell/test_cell_viewer.py's program): at 3.2 s the fingers stand
    21 mm deep in a slab — red pixels where they project; at 3.7 s the slab is gone and
    no pixel is red."""
    from tests.cell.test_cell_viewer import _red_run

    from .cdp import Browser

    rec = _red_run()
    with Viewer(port=0, verbose=False) as viewer:
        spy = CameraSpy(viewer.server)
        viewer.load(rec)
        robot = viewer.robot
        i = viewer.show_time(3.2)
        assert "gripper" in viewer.red_links
        F = robot.fkine_all(rec.q[i])
        fingers = [p for p in geo.robot_parts(robot) if p.name.startswith("finger")]
        # the finger boxes' centres (above the slab's top: 1.6 r below the flange)
        pts = np.array([(F[p.frame] @ p.pose)[:3, 3] for p in fingers])
        with Browser(chromium(), viewer.url) as tab:
            assert _until(lambda: spy.camera is not None, 25), "no camera report"

            def red_at_fingers():
                img = _img(tab.screenshot(str(tmp_path / "red.png")))
                with spy.lock:
                    cam = dict(spy.camera)
                return orange_near(red_mask(img), project(cam, pts), radius=10).all()
            assert _until(red_at_fingers, 25, step=0.3), f"no red at the fingers ({tmp_path})"
            viewer.show_time(3.7)
            assert viewer.red_links == frozenset()

            def no_red():
                return not red_mask(_img(tab.screenshot(str(tmp_path / "clear.png")))).any()
            assert _until(no_red, 25, step=0.3), f"red pixels after the slab left ({tmp_path})"


def _hide_all_but_the_robot(viewer):
    """Targets, via points, tool path and ghost off: what changes on screen is the robot."""
    for cb in (viewer.cb_markers, viewer.cb_trace, viewer.cb_ghost):
        cb.value = False
    with viewer._lock:
        viewer._mark("visibility")


def _settled_shot(tab, path, *, timeout=25.0):
    """A screenshot once two in a row (0.5 s apart) are equal: the browser has drawn the
    last scene update."""
    last = _img(tab.screenshot(path))
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        time.sleep(0.5)
        img = _img(tab.screenshot(path))
        if np.array_equal(img, last):
            return img
        last = img
    return last


def test_a_ur5_run_is_drawn_with_its_meshes_and_moves(tmp_path):
    """A UR5 run (tests/viewer/ur5_run.py: ``robolang run --robot ur5
    programs/ur5_pick_place.rob --save``). The robot's pixels are those that differ from a screenshot with the
    robot hidden; at two times of the timeline they lie inside the projected bounding box
    of the arm at that time (its frame origins, 60 px margin), the box holds a robot's
    worth of them, none is ABB orange (the primitive drawing's colour: the arm is the URDF's
    meshes), and they move between the two times."""
    from .cdp import Browser
    from .ur5_run import UR5_RECORDING

    rec = UR5_RECORDING(tmp_path)
    assert rec.robot_meta["kind"] == "urdf" and rec.robot_meta["model_key"] == "ur5"
    with Viewer(port=0, verbose=False) as viewer:
        spy = CameraSpy(viewer.server)
        viewer.load(rec)
        robot = viewer.robot
        _hide_all_but_the_robot(viewer)
        viewer.show_time(0.0)
        with Browser(chromium(), viewer.url) as tab:
            assert _until(lambda: spy.camera is not None, 25), "no camera report"
            masks, boxes = [], []
            for t in (1.5, rec.t[-1]):
                i = viewer.show_time(t)
                with viewer._lock:       # the same time, the same panels: only the robot gone
                    viewer.actual.visible = False
                background = _settled_shot(tab, str(tmp_path / f"background_{t:.1f}.png"))
                with viewer._lock:
                    viewer.actual.visible = True
                img = _settled_shot(tab, str(tmp_path / f"ur5_{t:.1f}.png"))
                with spy.lock:
                    cam = dict(spy.camera)
                uv = project(cam, robot.fkine_all(rec.q[i])[:, :3, 3])
                lo, hi = uv.min(axis=0) - 60, uv.max(axis=0) + 60
                mask = np.abs(img - background).max(axis=2) > 40
                mask[:170, :330] = False            # viser's software-WebGL notice
                H, W = mask.shape
                v, u = np.nonzero(mask)
                inside = (u >= lo[0]) & (u <= hi[0]) & (v >= lo[1]) & (v <= hi[1])
                assert inside.sum() > 1500, f"no robot in its box at t = {t} ({tmp_path})"
                assert inside.mean() > 0.97, f"robot pixels outside its box at t = {t}"
                assert not orange_mask(img)[mask].any(), "orange: primitives, not meshes"
                masks.append(mask)
                boxes.append((lo, hi))
    moved = (masks[0] ^ masks[1]).sum()
    assert moved > 0.5 * min(masks[0].sum(), masks[1].sum()), "the robot did not move"


_CHECKBOX_OF = """(() => {{ const w = document.createTreeWalker(document.body, NodeFilter.SHOW_TEXT);
  while (w.nextNode()) {{ const n = w.currentNode;
    if (n.textContent.trim() === {label!r}) {{ let e = n.parentElement;
      for (let k = 0; k < 6 && e; k++, e = e.parentElement) {{
        const box = e.querySelector('input[type=checkbox]');
        if (box) {{ const r = box.getBoundingClientRect();
                   if (r.width > 0) return [r.x + r.width / 2, r.y + r.height / 2]; }} }} }} }}
  return null; }})()"""


def test_a_click_on_an_input_in_the_browser_reaches_the_repl_controller():
    """A REPL session with VIEW: in Chromium, open the I/O panel and click the checkbox of
    DIN 3 — the controller's input 3 is 1 and the panel's indicator shows it."""
    from tests.repl.conftest import Session, lines

    from .cdp import Browser

    made = []

    def factory():
        made.append(Viewer(port=0, verbose=False))
        return made[-1]

    sess = Session()
    sess.repl._viewer_factory = factory
    try:
        sess.type(lines("VIEW"))
        viewer = made[0]
        with Browser(chromium(), viewer.url) as tab:
            assert _until(lambda: viewer.client_count() == 1, 20), "the browser did not connect"
            find = _CHECKBOX_OF.format(label="DIN 3")

            def opened():          # the panel is collapsed: open it (again, until it shows)
                if tab.evaluate(find) is None and tab.click_text("I/O"):
                    time.sleep(1.0)
                return tab.evaluate(find)
            xy = _until(opened, 30, step=0.5)
            assert xy, "no DIN 3 checkbox"
            assert sess.controller.din(3) == 0
            tab.click_at(*xy)
            assert _until(lambda: sess.controller.din(3) == 1, 10), "the click did not arrive"
            assert _until(lambda: 'title="DIN 3 = 1"' in viewer.io_view.content, 10)
            assert sess.controller.din(4) == 0
    finally:
        for v in made:
            v.close()
