"""Digital I/O in the viewer: the inputs and outputs at the shown time of a recorded
conveyor run, the state table, and inputs set from the viewer of a live REPL session."""

import os
import subprocess
import sys
import threading
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from robolang.control.recording import Recording
from robolang.errors import RobolangError
from robolang.viewer import Viewer
from robolang.viewer.io import IOTimeline, LiveInputs, io_changes

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def conveyor(tmp_path_factory):
    """programs/conveyor.rob run with programs/conveyor.inputs, saved and loaded."""
    out = tmp_path_factory.mktemp("conveyor") / "conveyor.npz"
    subprocess.run([sys.executable, "-m", "robolang", "run", "programs/conveyor.rob",
                    "--inputs", "programs/conveyor.inputs", "--save", str(out)],
                   cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)}, check=True,
                   timeout=300, capture_output=True)
    return Recording.load(out)


#: (time s, input 1, output 2), by hand from programs/conveyor.inputs (part at the sensor
#: 1.0–5.0 and 12.0–15.0 s) and the program: after WAITDI sees the part, APPRO 2 s + CPOS
#: 1 s + WAIT 0.3 s + DEPART 1 s = 4.3 s to DOUT 2, 1 (5.3 s, 16.3 s), the same 4.3 s again
#: to DOUT 2, 0 (9.6 s, 20.6 s); the third part never comes.
EXPECTED = [(0.5, 0, 0), (3.0, 1, 0), (5.2, 0, 0), (7.0, 0, 1), (9.5, 0, 1), (11.0, 0, 0),
            (13.0, 1, 0), (14.9, 1, 0), (16.0, 0, 0), (18.0, 0, 1), (25.0, 0, 0)]


def test_conveyor_inputs_and_outputs_at_the_shown_time(conveyor):
    with Viewer(port=0, verbose=False) as viewer:
        viewer.load(conveyor)
        for t, din1, dout2 in EXPECTED:
            viewer.show_time(t)
            want = np.zeros((2, 16), dtype=int)
            want[0, 0], want[1, 1] = din1, dout2
            np.testing.assert_array_equal(viewer.io_state, want, err_msg=f"t = {t}")
            html = viewer.io_view.content
            assert f'title="DIN 1 = {din1}"' in html and f'title="DOUT 2 = {dout2}"' in html
            assert html.count("= 1\"") == din1 + dout2


def test_changes_are_sorted_by_time_and_the_state_kept_after_each():
    """Events come in recording order, not time order (a scheduled input is recorded when
    the program next reads the inputs); other events are not I/O."""
    events = [{"t": 1.0, "kind": "input", "text": "input 3 = 1"},
              {"t": 5.3, "kind": "output", "text": "DOUT 16 = 1"},
              {"t": 5.0, "kind": "input", "text": "input 3 = 0"},
              {"t": 2.0, "kind": "notice", "text": "input 4 = 1"},
              {"t": 6.0, "kind": "output", "text": "DOUT 17 = 1"}]
    assert io_changes(events) == [(1.0, 0, 3, 1), (5.0, 0, 3, 0), (5.3, 1, 16, 1)]
    io = IOTimeline(events)
    assert io.at(0.99)[0, 2] == 0 and io.at(1.0)[0, 2] == 1 and io.at(4.9)[0, 2] == 1
    assert io.at(5.0)[0, 2] == 0 and io.at(5.2)[1, 15] == 0 and io.at(5.3)[1, 15] == 1
    assert io.last().sum() == 1 and IOTimeline().last().sum() == 0


def test_live_inputs_wait_while_the_machine_is_busy():
    got, errors = [], []

    def setdi(n, v):
        if n == 9:
            raise RobolangError("no controller")
        got.append((n, v, threading.current_thread().name))

    live = LiveInputs(setdi, on_error=errors.append)
    live.request(2, 1)                       # idle: set at once
    assert got == [(2, 1, threading.current_thread().name)]
    ready, done = threading.Event(), threading.Event()

    def program():
        with live.busy():
            ready.set()
            done.wait(5)
            live.drain()                     # between two statements

    th = threading.Thread(target=program, name="program")
    th.start()
    ready.wait(5)
    live.request(5, 1)                       # busy: queued
    live.request(9, 1)
    assert len(got) == 1
    done.set()
    th.join(5)
    assert got[1] == (5, 1, "program") and len(errors) == 1


def test_an_input_set_in_the_viewer_reaches_the_repl_program():
    """VIEW in the REPL attaches the viewer's inputs: a click on DIN 3 (the checkbox's
    update from a client) is the controller's setdi — DIN(3) reads 1 — and the panel shows
    it; the recording has the input event."""
    from tests.repl.conftest import Session, lines

    made = []

    def factory():
        made.append(Viewer(port=0, verbose=False))
        return made[-1]

    sess = Session()
    sess.repl._viewer_factory = factory
    try:
        sess.type(lines("VIEW"))
        viewer = made[0]
        assert len(viewer.cb_din) == 16
        cb = viewer.cb_din[2]
        cb.value = True                       # the browser's tick …
        viewer._on_din(SimpleNamespace(client=object()), 3, cb)   # … and its update event
        assert sess.controller.din(3) == 1
        sess.type(lines("PRINT 5 * DIN(3) + 3 * DIN(4)"))
        assert sess.out.endswith("\n5\n")          # DIN(3) = 1, DIN(4) = 0
        viewer.show_time(1e9)
        assert viewer.io_state[0, 2] == 1 and viewer.io_state[0].sum() == 1
        events = [e for e in sess.controller.recorder.events if e["kind"] == "input"]
        assert events and events[-1]["text"] == "input 3 = 1"
    finally:
        for v in made:
            v.close()
