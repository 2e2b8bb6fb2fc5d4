"""Controller semantics: pending vias, check-only mode, stop requests, recording, observers."""

import time

import numpy as np
import pytest
from hypothesis import assume, given, settings, strategies as st

from robolang.control import Controller, Recording
from robolang.control.experiments import THESIS, run_thesis
from robolang.errors import InputError, Interrupted, RobolangError

A = (794.20, 4.76, 718.94, 5.97, -78.21)
B = (928.58, 0.00, 1122.93, 5.97, -78.21)


def test_jvia_pending_at_cpos_is_an_input_error(robot):
    c = Controller(robot)
    c.jvia(B, 2.0)
    with pytest.raises(InputError, match="JVIA point wait for a JPOS"):
        c.cpos(A, 3.0)
    assert c.status()["pending_vias"] == 0           # dropped, as the interpreter does
    c.cvia(B, 2.0)
    with pytest.raises(InputError, match="CVIA point wait for a CPOS"):
        c.jpos(A, 3.0)
    c.close()


def test_qpretraj_drops_pending_vias_with_a_warning(robot, server, sink):
    c = Controller(robot, server=server, output=sink)
    c.ipretraj()
    c.jvia(B, 2.0)
    c.qpretraj()
    assert sink.count("QPRETRAJ drops 1 pending via point") == 1
    assert c.status()["pending_vias"] == 0 and c.status()["server"] == "off"
    c.close()


def test_check_only_fills_the_cache_and_jumps(robot, server):
    c = Controller(robot, server=server, check_only=True)
    try:
        run_thesis(c, settle=0.0)
        rec = c.recording()
        assert len(rec.t) == 0                       # the servos never ran
        assert len(c.cache) == 2                     # through the same precompute path
        here = np.array(c.here()[:3])
        assert np.linalg.norm(here - np.array(THESIS[4][1][:3])) < 1e-6
        assert c.status()["time_s"] == pytest.approx(10.0)
    finally:
        c.close()


def test_should_stop_interrupts_and_holds(robot):
    polls = {"n": 0}

    def stop():
        polls["n"] += 1
        return polls["n"] > 1500

    c = Controller(robot, should_stop=stop)
    with pytest.raises(Interrupted) as info:
        c.jpos(A, 3.0)                               # trapezoid (no IPRETRAJ): 3 s
    assert info.value.time == pytest.approx(1.5, abs=0.002)
    held = np.array(c.here())
    c.should_stop = None
    c.wait(0.3)
    assert np.linalg.norm(np.array(c.here()[:3]) - held[:3]) < 0.1   # holds, mm
    assert np.max(np.abs(c._x[5:])) < 1e-3                           # at rest
    assert c.report()["motions"][0]["interrupted"] is True
    c.close()


def test_recording_roundtrip_and_observers(robot, server, tmp_path):
    class Obs:
        def __init__(self):
            self.calls = []

        def on_start(self, robot, program):
            self.calls.append("start")

        def on_samples(self, t, q_ref, q, grip, line):
            assert q.shape == q_ref.shape == (len(t), 5)
            self.calls.append("samples")

        def on_event(self, ev):
            self.calls.append(ev["kind"])

        def on_marker(self, mk):
            self.calls.append(mk["kind"])

        def on_finish(self, rec):
            self.calls.append("finish")

    class Broken:
        def on_samples(self, *a):
            raise RuntimeError("viewer crashed")

    obs = Obs()
    out = []
    c = Controller(robot, server=server, observers=[Broken(), obs], output=out.append,
                   name="thesis", program="10 IPRETRAJ\n")
    c.line = 20
    c.ipretraj()
    c.grip(True)
    c.jpos(A, 3.0)
    c.notice("HELLO")
    c.close()
    assert obs.calls[0] == "start" and obs.calls[-1] == "finish"
    assert {"samples", "motion", "target", "grip"} <= set(obs.calls)
    assert sum("observer Broken.on_samples failed" in o for o in out) == 1
    rec = c.recording()
    assert set(np.unique(rec.line)) == {20} and np.all(rec.grip == 1.0)
    path = tmp_path / "run.npz"
    rec.save(path)
    back = Recording.load(path)
    for name in ("t", "q_ref", "q", "tau", "tau_ff", "grip", "line"):
        assert np.array_equal(getattr(back, name), getattr(rec, name))
    assert back.report == rec.report and back.markers == rec.markers
    assert {"kind": "notice", "text": "HELLO", "line": 20} in [
        {k: e[k] for k in ("kind", "text", "line")} for e in back.events]
    assert back.robot().fingerprint() == robot.fingerprint()
    (tmp_path / "bad.npz").write_bytes(b"junk")
    with pytest.raises(RobolangError):
        Recording.load(tmp_path / "bad.npz")


def test_realtime_paces_to_wall_clock(robot):
    c = Controller(robot, realtime=True)
    start = time.monotonic()
    c.wait(0.3)
    assert time.monotonic() - start >= 0.29
    c.close()


def test_status_and_report_shape(robot):
    c = Controller(robot)
    c.home()
    s = c.status()
    assert s["q_abb_deg"] == pytest.approx([0.0] * 5, abs=0.01)   # servo error at rest
    assert s["gripper"] == "open" and s["server"] == "off"
    rep = c.report()
    assert rep["program"]["motions"] == 1 and len(rep["program"]["max_error_deg"]) == 5
    c.close()


def test_realtime_feeds_observers_in_chunks(robot):
    class Count:
        n = 0

        def on_samples(self, t, q_ref, q, grip, line):
            Count.n += 1
            assert len(t) <= 50

    c = Controller(robot, realtime=True, observers=[Count()])
    c.wait(0.2)
    c.close()
    assert Count.n == 4          # 200 samples in chunks of 50 (50 ms of simulated time)


@settings(max_examples=15, deadline=None)
@given(st.lists(st.floats(-0.8, 0.8), min_size=5, max_size=5))
def test_language_units_roundtrip_at_the_boundary(robot, frac):
    """A target made from ABB angles inside the limits: JPOS then here() gives it back
    (mm, ABB degrees), and JANG of those angles ends on the same pose (check-only jumps)."""
    from robolang.robot.irb6 import abb_to_dh
    a = np.degrees(np.array(frac) * robot.qlim[1])          # ABB degrees, inside the box
    q = abb_to_dh(np.radians(a))
    assume(robot.singularity_margins(q)["shoulder axis"] >= 0.1)
    p = robot.fkine(q)[:3, 3] * 1000.0
    target = (p[0], p[1], p[2], a[3], a[4])
    c = Controller(robot, check_only=True)
    c.jpos(target, 10.0)
    assert np.allclose(c.here(), target, atol=1e-6)
    c.jang(tuple(a), 10.0)
    assert np.allclose(c.status()["q_abb_deg"], a, atol=1e-3)
    assert np.allclose(c.here()[:3], p, atol=1e-6)
    c.close()
