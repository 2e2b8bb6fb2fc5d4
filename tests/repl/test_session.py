"""The REPL driven through a real prompt-toolkit PromptSession (pipe input, dummy output)
on the real Controller of the simulated IRB-6."""

from __future__ import annotations

import os
import signal

import numpy as np
import pytest

from robolang.lang import parse
from robolang.repl.session import Repl

from .conftest import Session, lines

PROGRAM = [
    '10 REM count and move',
    '20 FOR I = 1 TO 3',
    '30 GOSUB 100',
    '40 NEXT I',
    '50 JPOS 800 0 1000 5 -78 2',
    '60 PRINT "done"',
    '70 END',
    '100 PRINT "i ="; I',
    '110 IF I = 2 THEN 130',
    '120 RETURN',
    '130 PRINT "two"',
    '140 RETURN',
]
LISTED = """\
10 REM count and move
20 FOR I = 1 TO 3
30 GOSUB 100
40 NEXT I
50 JPOS 800 0 1000 5 -78 2
60 PRINT "done"
70 END
100 PRINT "i ="; I
110 IF I = 2 THEN 130
120 RETURN
130 PRINT "two"
140 RETURN
"""
RUN_OUT = "i =1\ni =2\ntwo\ni =3\ndone\n"


def tool(sess) -> np.ndarray:
    return np.array(sess.controller.status()["tool_mm"])


def test_type_a_program_list_and_run(sess):
    # typed out of order and in lower case; LIST gives the canonical text in line order
    typed = PROGRAM[6:] + PROGRAM[:6]
    sess.type(lines(*(t.lower() if "PRINT" not in t else t for t in typed)), lines("LIST"))
    assert sess.out == LISTED
    sess.clear()
    sess.type(lines("RUN", "BYE"))
    assert sess.out.endswith(RUN_OUT)
    assert np.allclose(tool(sess), [800, 0, 1000], atol=2.0)  # the JPOS ran on the robot
    assert sess.repl.done and sess.repl.errors == 0


def test_immediate_mode_prints_and_moves_now(sess):
    sess.type(lines("PRINT 2*3", "X = 4", "PRINT X ^ 2; \"mm\"", "JPOS 800 0 1000 5 -78 2"))
    assert sess.out.startswith("6\n16mm\n")
    assert np.allclose(tool(sess), [800, 0, 1000], atol=2.0)
    assert len(sess.repl.program) == 0  # nothing was stored
    assert sess.controller.status()["time_s"] == pytest.approx(2.0, abs=0.01)


def test_bare_number_deletes_and_delete_range(sess):
    sess.type(lines(*PROGRAM, "130", "DELETE 100-120", "DELETE 60", "LIST"))
    assert sess.out == "10 REM count and move\n20 FOR I = 1 TO 3\n30 GOSUB 100\n40 NEXT I\n" \
                       "50 JPOS 800 0 1000 5 -78 2\n70 END\n140 RETURN\n"
    sess.clear()
    sess.type(lines("LIST 20-40", "LIST -10", "LIST 140-"))
    assert sess.out == "20 FOR I = 1 TO 3\n30 GOSUB 100\n40 NEXT I\n10 REM count and move\n" \
                       "140 RETURN\n"


def test_renum_rewrites_targets_and_the_program_runs_the_same(sess):
    sess.type(lines(*PROGRAM, "RENUM 1000,5", "LIST"))
    assert sess.out == """\
1000 REM count and move
1005 FOR I = 1 TO 3
1010 GOSUB 1035
1015 NEXT I
1020 JPOS 800 0 1000 5 -78 2
1025 PRINT "done"
1030 END
1035 PRINT "i ="; I
1040 IF I = 2 THEN 1050
1045 RETURN
1050 PRINT "two"
1055 RETURN
"""
    sess.clear()
    sess.type(lines("RUN", "RENUM", "LIST 30-30"))
    assert sess.out == RUN_OUT + "30 GOSUB 80\n"


def test_save_and_load_round_trip(sess, tmp_path):
    path = tmp_path / "count.rob"
    sess.type(lines(*PROGRAM, f'SAVE "{path}"'))
    assert path.read_text() == LISTED
    assert parse(path.read_text()).text() == LISTED
    sess.clear()
    sess.type(lines("NEW", "LIST", f'LOAD "{tmp_path / "count"}"', "LIST", "RUN"))
    assert sess.out == f"loaded 12 lines from {path}\n" + LISTED + RUN_OUT
    # SAVE without a name writes to the file last loaded
    sess.clear()
    sess.type(lines('60 PRINT "finished"', "SAVE"))
    assert 'PRINT "finished"' in path.read_text()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["count.rob"]  # no temp files


def test_save_is_atomic_when_the_write_fails(sess, tmp_path, monkeypatch):
    path = tmp_path / "keep.rob"
    path.write_text("10 PRINT 1\n")
    sess.type(lines(*PROGRAM))

    def broken_replace(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", broken_replace)
    sess.type(lines(f'SAVE "{path}"'))
    assert path.read_text() == "10 PRINT 1\n"            # the old file, untouched
    assert [p.name for p in tmp_path.iterdir()] == ["keep.rob"]  # temp file removed
    assert "?cannot save to" in sess.out and "No space left" in sess.out
    assert sess.repl.program.text() == LISTED           # the program is kept


def test_load_of_a_bad_file_keeps_the_program(sess, tmp_path):
    bad = tmp_path / "bad.rob"
    bad.write_text("10 PRINT 1\n20 JPOS 1 2 3 4\n")
    sess.type(lines(*PROGRAM, f'LOAD "{bad}"', f'LOAD "{tmp_path / "missing.rob"}"'))
    assert "bad.rob:2:4: syntax error: JPOS takes x y z t4 t5 [t] (5 or 6 values), got 4" in sess.out
    assert "?no file" in sess.out
    assert sess.repl.program.text() == LISTED


def test_error_at_a_line_then_fix_then_successful_run(sess):
    sess.type(lines("10 JPOS 800 0 1000 5 -78 2", "20 X = 0",
                    "30 PRINT 10 / X", "40 CPOS 800 100 1000 5 -78 2", "RUN"))
    assert "?DIVISION BY ZERO IN 30: 10 / X\n    30 PRINT 10 / X\n" in sess.out
    before = tool(sess)
    assert np.allclose(before, [800, 0, 1000], atol=2.0)  # the robot stays where it got to
    assert len(sess.repl.program) == 4                  # the program is kept
    sess.clear()
    sess.type(lines("20 X = 4", "RUN"))
    assert sess.out == "2.5\n"
    assert np.allclose(tool(sess), [800, 100, 1000], atol=2.0)


def test_syntax_error_is_shown_and_nothing_is_stored(sess):
    sess.type(lines("10 JPOS 800 0 1000 5", "20 PRNT 1", "LIST"))
    assert "JPOS takes x y z t4 t5 [t] (5 or 6 values), got 4" in sess.out
    assert "unknown statement 'PRNT'" in sess.out and "did you mean PRINT?" in sess.out
    assert len(sess.repl.program) == 0 and sess.repl.errors == 2


def test_motion_refusal_keeps_program_and_robot(sess):
    sess.type(lines("JPOS 800 0 1000 5 -78 2", "10 JPOS 5000 0 1000 5 -78 2", "RUN"))
    assert "IN 10:" in sess.out and sess.out.count("?") == 1
    assert np.allclose(tool(sess), [800, 0, 1000], atol=2.0)
    assert len(sess.repl.program) == 1


def test_completion_of_a_partial_keyword_in_the_prompt(sess):
    def has_completions(session):  # complete-while-typing has answered for this text
        b = session.default_buffer
        st = b.complete_state
        return st is not None and st.original_document.text == b.text and \
            len(st.completions) > 0

    def text_is(want):
        return lambda session: session.default_buffer.text == want

    sess.type("PRI", has_completions, "\t", text_is("PRINT"), " 2*3\r",
              "10 gos", has_completions, "\t", text_is("10 GOSUB"), " 100\r", "LIST\r")
    assert sess.out == "6\n10 GOSUB 100\n"


def test_ctrl_c_during_a_long_motion_then_cont(tmp_path):
    """Ctrl-C (a real SIGINT to this process, 1.5 s of simulated time into a 10 s
    motion) stops the motion between setpoints; the robot holds; BREAK IN 40; the
    variables can be inspected; CONT finishes the motion and the program."""
    fired = []

    def press_ctrl_c(s):
        if s.polls == 1500 and not fired:
            fired.append(s.polls)
            os.kill(os.getpid(), signal.SIGINT)

    s = Session(should_stop=press_ctrl_c)
    try:
        s.type(lines('10 PRINT "start"', "20 X = 7", "30 JPOS 800 0 1000 5 -78 1",
                     "40 JPOS 700 200 900 5 -78 10", '50 PRINT "done"; X', "RUN"))
        assert s.out == "start\nBREAK IN 40\n"
        assert fired
        held = tool(s)
        t_break = s.controller.status()["time_s"]
        assert 1.0 < t_break < 3.0                 # stopped early in the 10 s motion
        assert np.linalg.norm(held - [700, 200, 900]) > 20  # not at the target
        assert np.linalg.norm(held - [800, 0, 1000]) < 60   # near where it was
        s.clear()
        s.type(lines("PRINT X", "STATUS"))
        assert s.out.startswith("7\n") and "stopped, CONT resumes" in s.out
        # the robot holds: after the stop the servo keeps it at rest where it stopped
        rec = s.controller.recording()
        qd = np.degrees(np.diff(rec.q[-21:], axis=0)) / s.controller.dt
        assert np.abs(qd).max() < 0.1                                    # deg/s
        assert np.degrees(np.abs(rec.q[-1] - rec.q[-100])).max() < 0.05  # deg
        s.clear()
        s.type(lines("CONT"))
        assert s.out == "done7\n"
        assert np.allclose(tool(s), [700, 200, 900], atol=2.0)
        s.clear()
        s.type(lines("CONT"))
        assert "?CAN'T CONTINUE" in s.out
    finally:
        s.repl.close()


def test_request_break_from_a_timer_thread_stops_between_setpoints():
    """The break request may come from another thread (a timer, a GUI)."""
    import threading

    fired = threading.Event()

    def fire(s):
        s.repl.request_break()
        fired.set()

    def arm(s):
        if s.polls == 1:
            threading.Timer(0.0, fire, args=(s,)).start()
        if s.polls == 1000:  # give the timer thread its turn by then
            assert fired.wait(10)

    s = Session(should_stop=arm)
    try:
        s.type(lines("10 JPOS 800 0 1000 5 -78 5", "RUN"))
        assert s.out.endswith("BREAK IN 10\n")
        assert s.controller.status()["time_s"] <= 1.0 + 0.1 + 1e-9   # + the 0.1 s hold
    finally:
        s.repl.close()


def test_ctrl_c_at_the_prompt_abandons_the_line_and_ctrl_d_exits(sess):
    sess.type("PRINT 1", "\x03", "PRINT 5\r", "\x04", "PRINT 9\r")
    assert sess.out == "5\n"
    assert sess.repl.errors == 0


def test_bye_and_exit(sess):
    sess.type(lines("EXIT", "PRINT 9"))
    assert sess.repl.done and sess.out == ""


def test_tron_troff(sess):
    sess.type(lines("10 FOR I = 1 TO 2", "20 PRINT I", "30 NEXT", "TRON", "RUN", "TROFF", "RUN"))
    assert sess.out == "[10][20]1\n[30][20]2\n[30]\n1\n2\n"


def test_status_lists_pose_tool_gripper_link_cache_time(sess):
    sess.type(lines("GRIP CLOSE", "JANG 10 0 0 0 0 2", "STATUS"))
    out = sess.out
    for word in ("joints ABB", "joints DH", "tool", "gripper     closed", "server      off",
                 "cache", "sim time    2.0 s"):
        assert word in out, word
    abb = [float(v) for v in out.split("joints ABB")[1].split("deg")[0].split()[1::2]]
    assert np.allclose(abb, [10, 0, 0, 0, 0], atol=0.05)


def test_stop_then_cont(sess):
    sess.type(lines('10 PRINT "a"', "20 STOP", '30 PRINT "b"', "RUN", "CONT"))
    assert sess.out == "a\nSTOP IN 20\nb\n"


def test_edit_after_break_refuses_cont(sess):
    sess.type(lines("10 STOP", "20 PRINT 1", "RUN", "20 PRINT 2", "CONT"))
    assert "?CAN'T CONTINUE" in sess.out


def test_help(sess):
    sess.type(lines("HELP", "HELP jpos", "HELP LIST", "HELP NOSUCH"))
    out = sess.out
    assert "Commands:" in out and "RENUM [start[,step]]" in out
    assert "JPOS x y z t4 t5 t" in out and "joint space" in out   # from docs/language.md
    assert "LIST [from[-to]]" in out
    assert "no help on 'NOSUCH'" in out


def test_commands_with_bad_arguments_are_errors_not_crashes(sess):
    sess.type(lines(*PROGRAM, "LIST x", "RENUM 10,0", "DELETE", "RUN 55", "SAVE", "CONT 3",
                    "LOAD \"unclosed", "LIST"))
    out = sess.out
    assert out.count("?") >= 7
    assert out.endswith(LISTED)


def test_internal_error_keeps_the_session():
    class Broken:
        line = -1

        def jpos(self, target, t):
            raise RuntimeError("boom")

        def status(self):
            return {}

    out = []
    repl = Repl(machine=Broken(), write=lambda t, s="": out.append(t))
    repl.handle("10 JPOS 800 0 1000 5 -78 2")
    repl.handle("RUN")
    repl.handle("PRINT 1")
    text = "".join(out)
    assert "?INTERNAL ERROR: RuntimeError: boom" in text and text.endswith("1\n")
    assert len(repl.program) == 1


def test_history_file_and_auto_suggest(tmp_path, sess):
    from prompt_toolkit.auto_suggest import AutoSuggestFromHistory

    from robolang.repl import ui

    hist_path = tmp_path / "sub" / "history"
    hist = ui.open_history(str(hist_path))
    with __import__("prompt_toolkit.input", fromlist=["x"]).create_pipe_input() as inp:
        from prompt_toolkit.output import DummyOutput

        session = ui.make_prompt_session(sess.repl, history=hist, input=inp,
                                         output=DummyOutput())
        assert isinstance(session.auto_suggest, AutoSuggestFromHistory)
        inp.send_text("PRINT 41 + 1\r\x04")
        ui.interactive(sess.repl, session)
    assert "PRINT 41 + 1" in hist_path.read_text()
    assert sess.out == "42\n"
    # a new session on the same file suggests from it
    again = ui.open_history(str(hist_path))
    assert "PRINT 41 + 1" in list(again.load_history_strings())


def test_default_history_is_in_the_user_data_directory(monkeypatch, tmp_path):
    import platformdirs

    from robolang.repl import ui

    monkeypatch.setattr(platformdirs, "user_data_dir", lambda *a, **k: str(tmp_path / "d"))
    assert ui.default_history_path() == tmp_path / "d" / "history"


def test_toolbar_shows_link_state_and_time(sess):
    sess.type(lines("JPOS 800 0 1000 5 -78 2"))
    bar = sess.repl.toolbar()
    assert "server off" in bar and "robot idle" in bar and "t = 2.000 s" in bar
    sess.type(lines("10 STOP", "RUN"))
    assert "stopped (CONT)" in sess.repl.toolbar()


def test_view_starts_the_viewer_on_the_live_robot(sess):
    import robolang.viewer as viewer_mod
    made = []

    def factory():
        v = viewer_mod.Viewer(port=0, verbose=False)
        made.append(v)
        return v

    sess.repl._viewer_factory = factory
    sess.type(lines("VIEW", "JPOS 800 0 1000 5 -78 1", "VIEW"))
    assert len(made) == 1
    v = made[0]
    assert sess.out.count(f"viewer: {v.url}") == 2
    snap = v.timeline.snapshot()
    assert snap.duration == pytest.approx(1.0, abs=0.01)    # the motion streamed to it


def test_ctrl_c_stops_an_endless_loop_between_statements():
    import threading
    import time

    s = Session()

    def press_when_running():
        end = time.monotonic() + 20
        while not (s.repl.running and s.repl.interp.variables.get("N", 0) > 100):
            if time.monotonic() > end:
                return
            time.sleep(0.01)
        s.repl.request_break()

    try:
        presser = threading.Thread(target=press_when_running)
        presser.start()
        s.type(lines("5 N = 0", "10 N = N + 1", "20 GOTO 10", "RUN"))
        presser.join()
        assert "BREAK IN 10" in s.out or "BREAK IN 20" in s.out
        assert s.repl.interp.variables["N"] > 100 and s.repl.interp.can_continue
    finally:
        s.repl.close()


def test_a_failed_run_leaves_no_via_point_behind(sess):
    sess.type(lines("10 JVIA 900 0 1100 5 -78 2", "20 PRINT 1/0", "30 JPOS 800 0 1000 5 -78 2",
                    "RUN"))
    assert "?DIVISION BY ZERO IN 20" in sess.out
    assert sess.controller.status()["pending_vias"] == 0
    assert "1 pending via point of the stopped program dropped" in sess.notes
    # the next motion goes straight to its target (in 2 s), not through the old via point
    sess.type(lines("JPOS 800 100 1000 5 -78 2"))
    assert sess.controller.report()["motions"][-1]["duration_s"] == pytest.approx(2.0)
