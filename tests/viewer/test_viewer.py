"""The viser scene: nodes exist, link poses equal the forward kinematics, live feed, replay."""

import time
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robolang.control.recording import Recorder
from robolang.errors import InputError, RobolangError
from robolang.robot import load
from robolang.viewer import Viewer, program_html, run_view
from robolang.viewer import geometry as geo

from .synth import PROGRAM, synth_recording


_IRB6 = load("irb6")
_REC = synth_recording(_IRB6, duration=1.0)
_REC.name = "synthetic-1s"


@pytest.fixture(scope="module")
def viewer():
    v = Viewer(port=0, verbose=False)
    yield v
    v.close()


def dh_frames(robot, q):
    """Base, link and tool frames ``(n+2, 4, 4)`` by multiplying the DH matrices one by one.

    An independent reference for the scene: written from the DH definition (standard
    ``Rz(θ)·Tz(d)·Tx(a)·Rx(α)``, modified ``Rx(α)·Tx(a)·Rz(θ)·Tz(d)``), not from the robot's
    or the viewer's code.
    """
    def rz(t):
        c, s = np.cos(t), np.sin(t)
        return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])

    def rx(t):
        c, s = np.cos(t), np.sin(t)
        return np.array([[1.0, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1]])

    def tr(x, z):
        T = np.eye(4)
        T[0, 3], T[2, 3] = x, z
        return T

    frames = [np.asarray(robot.base, dtype=float)]
    for (alpha, a, theta, d), sigma, qi in zip(robot.dh, robot.sigma, q):
        th, dd = (qi + theta, d) if sigma == 0 else (theta, qi + d)
        A = (rz(th) @ tr(0, dd) @ tr(a, 0) @ rx(alpha) if robot.convention == "standard"
             else rx(alpha) @ tr(a, 0) @ rz(th) @ tr(0, dd))
        frames.append(frames[-1] @ A)
    frames.append(frames[-1] @ robot.tool)
    return np.array(frames)


def test_dh_frames_reference_by_hand():
    """The reference itself, at a pose worked out by hand: the IRB-6 at home (all ABB
    angles 0) has its flange centre at (765, 0, 1150) mm, pointing along +x (docs/irb6.md)."""
    F = dh_frames(_IRB6, _IRB6.home())
    np.testing.assert_allclose(F[-1][:3, 3], [0.765, 0.0, 1.150], atol=1e-9)
    np.testing.assert_allclose(F[-1][:3, 2], [1.0, 0.0, 0.0], atol=1e-9)


def _pose(node):
    R = geo.quat_to_matrix(np.asarray(node.wxyz))
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, node.position
    return T


@pytest.mark.parametrize("name", ["irb6", "puma560", "stanford"])
def test_scene_nodes_exist_and_link_poses_equal_fkine(viewer, name):
    robot = load(name)
    rec = synth_recording(robot, duration=1.0)
    viewer.load(rec)
    nodes = viewer.server.scene._handle_from_node_name
    for prefix in ("/actual", "/reference"):
        for k in range(robot.n + 2):
            assert f"{prefix}/frame{k}" in nodes
        for p in geo.robot_parts(robot):
            assert f"{prefix}/frame{p.frame}/{p.name}" in nodes
        for p in geo.linkage_parts(robot):
            assert f"{prefix}/{p.name}" in nodes
    for t in (0.0, 0.1234, 0.5, 0.77777, 1.0, 5.0):
        i = viewer.show_time(t)
        assert i == min(int(np.floor(t * 1000 + 1e-9)), len(rec.t) - 1)
        F, G = dh_frames(robot, rec.q[i]), dh_frames(robot, rec.q_ref[i])
        for k in range(robot.n + 2):
            np.testing.assert_allclose(_pose(viewer.actual.frames[k]), F[k], atol=1e-6)
            np.testing.assert_allclose(_pose(viewer.reference.frames[k]), G[k], atol=1e-6)
        for nm, T in geo.linkage_poses(robot, F[None]).items():
            np.testing.assert_allclose(_pose(viewer.actual.linkage_nodes[nm]), T[0], atol=1e-6)
        assert {"/grid", "/trace", "/markers/via0", "/markers/target1"} <= set(nodes)
        # the tool path ends at the tool
        seg = np.asarray(nodes["/trace"].points)
        np.testing.assert_allclose(seg[-1, 1], F[-1, :3, 3], atol=1e-5)


@settings(max_examples=25, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(t=st.floats(-0.5, 1.5, allow_nan=False))
def test_link_poses_equal_fkine_at_any_time(viewer, t):
    """Any displayed time shows the last sample at or before it (clamped to the run)."""
    robot, rec = _IRB6, _REC
    if viewer.robot is None or viewer.robot.name != "irb6" or viewer.name != "synthetic-1s":
        viewer.load(rec)
    i = viewer.show_time(t)
    assert rec.t[i] <= max(t, 0.0) + 1e-12 and (i == len(rec.t) - 1 or rec.t[i + 1] > t)
    F = dh_frames(robot, rec.q[i])
    for k in range(robot.n + 2):
        np.testing.assert_allclose(_pose(viewer.actual.frames[k]), F[k], atol=1e-6)


def test_gripper_and_program_line_follow_the_run(viewer):
    robot = load("irb6")
    rec = synth_recording(robot, duration=1.0)
    viewer.load(rec)
    fl = viewer.actual.part_nodes["finger_left"]
    part = {p.name: p for p in viewer.actual.parts}["finger_left"]
    viewer.show_time(0.2)  # open
    np.testing.assert_allclose(fl.position, part.pose[:3, 3] + part.open_shift)
    assert "line 20" in viewer.status.content and "open" in viewer.status.content
    assert "&#9654; 20 JVIA" in viewer.program_view.content
    viewer.show_time(0.8)  # closed
    np.testing.assert_allclose(fl.position, part.pose[:3, 3])
    assert "closed" in viewer.status.content
    assert "&#9654; 30 JPOS" in viewer.program_view.content
    assert viewer.sl_time.max == pytest.approx(1.0)
    assert viewer.sl_time.value == pytest.approx(0.8)


def test_program_html_highlights_basic_number_or_text_line():
    assert "&#9654; 30 JPOS" in program_html(PROGRAM, 30)
    assert "&#9654; 10 IPRETRAJ" in program_html(PROGRAM, 10)
    assert "&#9654; b" in program_html("a\nb\n", 2)
    assert "&#9654;" not in program_html(PROGRAM, -1)
    assert "&lt;x&gt;" in program_html("<x>", -1)


def test_playback_runs_at_the_chosen_speed(viewer):
    robot = load("irb6")
    viewer.load(synth_recording(robot, duration=3.0))
    viewer.speed = 10.0
    t0 = time.monotonic()
    assert viewer.wait_played(timeout=5.0)
    assert 0.2 < time.monotonic() - t0 < 1.5  # 3 s of run at 10×: ~0.3 s
    viewer.speed = 1.0
    _click(viewer.btn_restart)
    time.sleep(0.5)
    assert viewer.playing and 0.3 < viewer.time < 0.8
    _click(viewer.btn_play)  # pause
    paused = viewer.time
    time.sleep(0.3)
    assert not viewer.playing and viewer.time == paused


def _click(button):
    """Run a GUI button's click callbacks as viser does for a browser click."""
    for cb in button._impl.update_cb:
        cb(SimpleNamespace(client=None, client_id=None, target=button))


def test_live_feed_through_the_recorder(viewer):
    """The Controller's Recorder drives the viewer; chunks arrive, the end shows the recording."""
    robot = load("irb6")
    rec = synth_recording(robot, duration=1.0)
    recorder = Recorder(robot, robot.n, observers=[viewer], name="live", program=PROGRAM)
    warnings = []
    recorder._warn = warnings.append
    for a in range(0, len(rec.t), 100):
        b = a + 100
        recorder.samples(rec.t[a:b], rec.q_ref[a:b], rec.q[a:b], rec.tau[a:b], rec.tau_ff[a:b],
                         rec.grip[a:b], rec.line[a:b])
        if a == 300:
            s = viewer.timeline.snapshot()
            assert len(s.t) == 400 and not viewer.finished
    recorder.marker("target", [0.8, 0.0, 0.7], 30)
    recorder.event(0.5, "notice", "cache miss", 30)
    final = recorder.recording({"motions": 1})
    recorder.finish(final)
    assert not warnings
    s = viewer.timeline.snapshot()
    np.testing.assert_array_equal(s.q, rec.q)
    assert s.tau is not None and viewer.finished and viewer.report == {"motions": 1}
    assert viewer.markers[-1]["position"] == [0.8, 0.0, 0.7]
    viewer.show_time(0.9)
    np.testing.assert_allclose(_pose(viewer.actual.frames[-1]), robot.fkine(rec.q[900]), atol=1e-6)
    time.sleep(0.2)  # panels are drawn by the playback thread
    assert "cache miss" in viewer.events_view.content
    assert {"joints", "error", "torque"} <= set(viewer.plots)


def test_observer_calls_are_fast_and_a_bad_chunk_is_an_input_error(viewer):
    robot = load("puma560")
    viewer.on_start(robot, "")
    t0 = time.perf_counter()
    for k in range(200):
        t = k * 0.05 + np.arange(50) * 0.001
        viewer.on_samples(t, np.zeros((50, 6)), np.zeros((50, 6)), np.zeros(50), np.full(50, -1))
    assert time.perf_counter() - t0 < 0.5
    with pytest.raises(InputError):
        viewer.on_samples(np.zeros(3), np.zeros((3, 5)), np.zeros((3, 5)), np.zeros(3), np.zeros(3))


def test_two_robots_in_turn_rebuild_the_scene(viewer):
    viewer.load(synth_recording(load("stanford"), duration=0.5))
    time.sleep(0.2)
    assert viewer.robot.name == "stanford" and len(viewer.actual.frames) == 8
    assert len(viewer.plots["joints"].data) == 7  # t and six joints
    rec = synth_recording(load("irb6"), duration=0.5)
    rec.markers = rec.markers[:1]
    viewer.load(rec)
    time.sleep(0.2)
    nodes = viewer.server.scene._handle_from_node_name
    assert "/actual/frame7" not in nodes and "/actual/rod" in nodes
    assert "/markers/via0" in nodes and "/markers/target1" not in nodes
    assert len(viewer.plots["joints"].data) == 6


def test_workspace_on_demand(viewer):
    viewer.load(synth_recording(load("irb6"), duration=0.5))
    assert viewer._workspace is None
    viewer.cb_workspace.value = True
    time.sleep(0.3)
    assert viewer._workspace is not None and viewer._workspace.visible
    viewer.cb_workspace.value = False
    time.sleep(0.2)
    assert not viewer._workspace.visible


def test_run_view_replays_a_saved_recording(tmp_path, capsys):
    path = tmp_path / "run.npz"
    synth_recording(load("irb6"), duration=0.5).save(path)
    args = SimpleNamespace(run_file=str(path), speed=2.0, host="127.0.0.1", port=0, seconds=0.3)
    assert run_view(args) == 0
    out = capsys.readouterr().out
    assert "robolang viewer: http://127.0.0.1:" in out and "replaying" in out


def test_run_view_errors(tmp_path):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a recording")
    args = SimpleNamespace(run_file=str(bad), speed=1.0, host="127.0.0.1", port=0, seconds=0.1)
    with pytest.raises(RobolangError, match="cannot read recording"):
        run_view(args)
    args.speed = 20.0
    with pytest.raises(InputError, match="speed"):
        run_view(args)


def test_finish_without_clients_closes_at_once_and_close_is_idempotent():
    v = Viewer(port=0, verbose=False)
    v.load(synth_recording(load("irb6"), duration=5.0))
    t0 = time.monotonic()
    v.finish(hold=False)
    assert time.monotonic() - t0 < 2.5
    v.close()  # again: no error


@pytest.mark.parametrize("host, port", [("192.0.2.1", 8080), ("no such host.invalid", 8080),
                                        ("127.0.0.1", 70000), ("127.0.0.1", -1)])
def test_viewer_refuses_an_address_it_cannot_listen_on(host, port):
    t0 = time.monotonic()
    with pytest.raises(InputError):
        Viewer(host=host, port=port, verbose=False)
    assert time.monotonic() - t0 < 10


def test_a_failing_update_is_logged_once_and_playback_goes_on(caplog, monkeypatch):
    v = Viewer(port=0, verbose=False)
    try:
        v.load(synth_recording(load("irb6"), duration=2.0))
        calls = []

        def broken(s, i):
            calls.append(i)
            raise RuntimeError("boom")

        monkeypatch.setattr(v, "_update_status", broken)
        with caplog.at_level("ERROR", logger="robolang.viewer.app"):
            time.sleep(0.6)
        assert len(calls) > 3 and v._thread.is_alive() and v.time > 0.3
        assert sum("viewer update failed" in r.getMessage() for r in caplog.records) == 1
    finally:
        v.close()
