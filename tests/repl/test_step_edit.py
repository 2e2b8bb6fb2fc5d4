"""The REPL's STEP, EDIT n and HERE P1 (docs/repl.md), on the recording machine."""

from robolang.lang.values import Position
from robolang.repl.session import Repl
from tests.lang.recording import RecordingMachine


def session(*lines):
    out = []
    repl = Repl(RecordingMachine(), write=lambda t, s="": out.append(t))
    for t in lines:
        repl.handle(t)
    return repl, "".join(out)


PROGRAM = ("10 X = 1", "20 PRINT X", "30 JPOS 800 0 1000 5 -78 2")


def test_step_runs_one_statement_at_a_time():
    repl, out = session(*PROGRAM, "STEP", "STEP", "STEP")
    assert out == ("STEP: next 20 PRINT X\n1\nSTEP: next 30 JPOS 800 0 1000 5 -78 2\n"
                   "STEP: the program ended in 30\n")
    assert repl.machine.calls == [("jpos", (800.0, 0.0, 1000.0, 5.0, -78.0), 2.0)]


def test_step_then_cont_finishes_the_program():
    repl, out = session(*PROGRAM, "STEP", "CONT")
    assert out == "STEP: next 20 PRINT X\n1\n"
    assert len(repl.machine.calls) == 1 and not repl.interp.can_continue


def test_step_inside_a_while_loop_and_a_block_if():
    repl, out = session("10 I = 0", "20 WHILE I < 2", "30 I = I + 1", "40 WEND",
                        *["STEP"] * 4)
    assert out.split("\n")[:4] == ["STEP: next 20 WHILE I < 2", "STEP: next 30 I = I + 1",
                                   "STEP: next 40 WEND", "STEP: next 20 WHILE I < 2"]


def test_edit_puts_the_line_in_the_input_buffer():
    repl, out = session(*PROGRAM, "EDIT 30")
    assert repl.edit_buffer == "30 JPOS 800 0 1000 5 -78 2" and out == ""
    repl, out = session(*PROGRAM, "EDIT 40")
    assert "?UNDEFINED LINE: EDIT 40: there is no line 40" in out     # as RUN 40 says
    repl, out = session(*PROGRAM, "EDIT")
    assert "?EDIT needs the number of a program line, e.g. EDIT 10" in out


def test_here_p1_teaches_the_pose_at_the_prompt():
    repl, out = session("JPOS 800 100 1000 5 -78 2", "HERE P1", "PRINT P1.Y")
    assert repl.interp.variables["P1"] == Position((800.0, 100.0, 1000.0, 5.0, -78.0))
    assert out == "100\n"
    repl.handle("10 HERE X")
    repl.handle("RUN")
    assert repl.interp.variables["X"] == 800.0   # a program's HERE X still reads x alone


def test_help_on_every_new_word():
    from robolang.repl.help import Help
    h = Help()
    for word in ("ELSE ENDIF WHILE WEND DIM ON RESUME ERR ERL SPEED APPRO DEPART DOUT DIN "
                 "WAITDI BASE POS HERE JHERE OFFSET RELTOOL EDIT STEP SETDI JOG TOOL ZONE ROBOT "
                 "BOX CYLINDER SPHERE REMOVE CLEARANCE FLOOR LIMITS").split():
        first = h.topic(word).split("\n")[0]
        assert word in first.replace(",", " ").replace("(", " ").replace(")", " ").split(), \
            (word, first)


def test_arrays_of_a_stopped_program_are_seen_at_the_prompt():
    repl, out = session("10 DIM A(2) : A(1) = 7", "20 STOP", "30 PRINT A(1) + 1", "RUN",
                        "PRINT A(1)", "A(1) = 9", "CONT")
    assert out == "STOP IN 20\n7\n10\n"


def test_jog_command():
    import pytest
    import robolang.control as control
    out = []
    c = control.Controller(check_only=True, output=lambda s: None)
    repl = Repl(c, write=lambda t, s="": out.append(t))
    try:
        for t in ("JOG 3, 5", "JOG 3", "JOG 9 1"):
            repl.handle(t)
        assert c.jhere()[2] == pytest.approx(5.0)
        text = "".join(out)
        assert "?JOG takes an axis and degrees, e.g. JOG 2, -5; got '3'" in text
        assert "?JOG: the axes are 1 to 5, got 9" in text
    finally:
        c.close()


def test_jog_mode_keys_steps_and_the_lower_limit():
    # the shoulder's limits are ±40° (docs/language.md, joint limits): 10° steps down
    # from 0 reach -30°, the fourth stops 0.01° inside -40°, the fifth only says so
    import pytest
    import robolang.control as control
    out = []
    c = control.Controller(check_only=True, output=lambda s: None)
    repl = Repl(c, write=lambda t, s="": out.append(t))
    try:
        repl.handle("SPEED 50")
        repl.handle("JOG")
        mode = repl.jog_mode
        assert mode is not None and "".join(out) == ""
        assert mode.key("9") and mode.message == "the axes are 1 to 5"
        for k in ("2", "]", "-", "-", "-"):
            assert mode.key(k)
        assert c.jref()[1] == pytest.approx(-30.0)
        mode.key("down")
        assert c.jref()[1] == pytest.approx(-39.99)
        assert mode.message == "axis 2 (shoulder) stopped at its limit -40.00 deg"
        mode.key("-")
        assert mode.message == "axis 2 (shoulder) is at its limit -40.00 deg"
        for k in ("[", "[", "[", "+"):     # the step bottoms out at 0.1°
            mode.key(k)
        assert c.jref()[1] == pytest.approx(-39.89)
        assert mode.status().startswith("JOG axis 2 (shoulder)  step 0.1°  SPEED 50 %")
        assert mode.moves == 5 and not mode.key("escape")
        assert mode.leave() == ("left JOG mode after 5 moves: joints 0.00 -39.89 0.00 0.00 "
                                "0.00 deg; HERE P1 teaches this pose")
    finally:
        c.close()
