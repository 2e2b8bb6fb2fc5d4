"""Interpreter semantics on the recording machine."""

import math

import pytest

from robolang.errors import UnreachableError
from robolang.lang import Interpreter, parse, parse_line
from robolang.lang.errors import ProgramRuntimeError
from tests.lang.recording import HOME, RecordingMachine
from tests.lang.test_parser import THESIS


def make(source, machine=None, **kw):
    machine = machine or RecordingMachine()
    out = []
    interp = Interpreter(parse(source, "t.rob"), machine, output=out.append, **kw)
    return interp, machine, out


def run(source, machine=None, **kw):
    interp, machine, out = make(source, machine, **kw)
    result = interp.run()
    return result, machine, "".join(out), interp


def test_thesis_calls_in_language_units():
    result, m, out, _ = run(THESIS)
    assert result.status == "stop" and result.lineno == 70 and out == ""
    assert m.calls == [
        ("ipretraj",),
        ("jvia", (928.58, 0.0, 1122.93, 5.97, -78.21), 2.0),
        ("jpos", (794.20, 4.76, 718.94, 5.97, -78.21), 3.0),
        ("cvia", (879.46, -165.49, 1381.27, 5.11, -77.89), 1.0),
        ("cpos", (594.14, 554.94, 1160.23, 5.20, -77.73), 4.0),
        ("qpretraj",),
    ]
    assert m.notices == []


def test_arithmetic_and_functions_in_degrees():
    src = ("10 PRINT 1 + 2 * 3; \" \"; 2 ^ 3 ^ 2; \" \"; -2 ^ 2; \" \"; 7 / 2\n"
           "20 PRINT SIN(30); \" \"; COS(60); \" \"; TAN(45); \" \"; ATN(1); \" \"; SIN(180)\n"
           "30 PRINT SQR(16); \" \"; ABS(-3); \" \"; INT(-2.5); \" \"; SGN(-4); \" \"; "
           "ATN2(1, -1)\n"
           "40 PRINT 1 < 2; 2 < 1; 1 = 1 AND 0; NOT 0; 1 <> 1 OR 1\n"
           "50 PRINT 1 / 3; \" \"; 1E20; \" \"; EXP(0); LOG(1)\n")
    _, _, out, _ = run(src)
    assert out.splitlines() == ["7 512 -4 3.5", "0.5 0.5 1 45 0", "4 3 -3 -1 135",
                                "10011", "0.333333 1e+20 10"]


def test_print_separators_and_zones():
    _, _, out, _ = run('10 PRINT "A", "B"; "C"\n20 PRINT "X";\n30 PRINT "Y"\n40 PRINT\n')
    assert out == "A" + " " * 13 + "BC\nXY\n\n"


def test_strings():
    _, _, out, _ = run('10 A$ = "robo" : B$ = A$ + "lang"\n20 IF B$ = "robolang" THEN '
                       'PRINT B$\n')
    assert out == "robolang\n"


def test_goto_gosub_return_if():
    src = """\
10 N = 0
20 GOSUB 100
30 IF N < 3 THEN 20
40 PRINT "N="; N
50 END
100 N = N + 1 : PRINT N; : RETURN
"""
    res, _, out, _ = run(src)
    assert out == "123N=3\n" and res.status == "end" and res.lineno == 50


def test_if_false_skips_rest_of_line():
    _, _, out, _ = run('10 IF 0 THEN PRINT "a" : PRINT "b"\n20 PRINT "c"\n')
    assert out == "c\n"


def test_for_loops():
    src = """\
10 FOR I = 1 TO 3
20 FOR J = 10 TO 0 STEP -5 : PRINT I * J; " "; : NEXT J
30 NEXT I
40 PRINT
50 FOR K = 0 TO 1 STEP 0.1 : C = C + 1 : NEXT : PRINT C; K
60 FOR Z = 5 TO 1 : PRINT "never" : NEXT Z : PRINT "skipped"
"""
    _, _, out, _ = run("5 C = 0\n" + src)
    lines = out.splitlines()
    assert lines[0] == "10 5 0 20 10 0 30 15 0 "
    assert lines[1] == "111.1"  # 11 iterations (0, 0.1, ..., 1.0), K ends at 1.1
    assert lines[2] == "skipped"


def test_next_with_two_names_and_for_reentry():
    src = "10 FOR I = 1 TO 2 : FOR J = 1 TO 2 : PRINT I; J; \" \"; : NEXT J, I\n"
    _, _, out, _ = run(src)
    assert out == "11 12 21 22 "


def test_zero_trip_loop_without_next():
    with pytest.raises(ProgramRuntimeError) as e:
        run("10 FOR I = 2 TO 1\n20 PRINT I\n")
    assert e.value.code == "FOR WITHOUT NEXT"


def test_gosub_depth_bounded():
    with pytest.raises(ProgramRuntimeError) as e:
        run("10 GOSUB 10\n")
    assert e.value.code == "GOSUB TOO DEEP"


def test_motions_before_ipretraj_pass_through_and_repeats_are_noticed():
    # the trapezoid before IPRETRAJ is the machine's business (its own notice)
    res, m, _, _ = run("10 JPOS 700 0 1000 0 0 2\n20 QPRETRAJ\n30 IPRETRAJ\n40 IPRETRAJ\n"
                       "50 JPOS 720 0 1000 0 0 2\n60 QPRETRAJ\n")
    assert res.status == "end"
    assert [c[0] for c in m.calls] == ["jpos", "ipretraj", "jpos", "qpretraj"]
    assert m.notices == ["line 20: QPRETRAJ without IPRETRAJ does nothing",
                         "line 40: IPRETRAJ again; the generator is already running"]


def test_via_rules():
    # TACC and HERE and PRINT are allowed between a via and its POS
    res, m, _, _ = run("10 IPRETRAJ\n20 JVIA 700 0 1000 0 0 1\n30 TACC 0.3\n40 HERE X\n"
                       "50 JVIA 710 0 1000 0 0 1\n60 JPOS 720 0 1000 0 0 1\n70 QPRETRAJ\n")
    assert res.status == "end"
    assert [c[0] for c in m.calls] == ["ipretraj", "jvia", "tacc", "here", "jvia", "jpos",
                                       "qpretraj"]
    # JVIA points are consumed by any joint-space move: JPOS, JANG, HOME
    for pos in ("JPOS 700 0 1000 0 0 1", "JANG 0 0 0 0 0 1", "HOME", "HOME 2"):
        res, m, _, _ = run(f"10 JVIA 700 0 1000 0 0 1\n20 {pos}\n30 END\n")
        assert res.status == "end", pos
    for bad, code in [("GRIP CLOSE", "PENDING VIA"), ("WAIT 1", "PENDING VIA"),
                      ("CVIA 700 0 1000 0 0 1", "VIA MISMATCH"), ("END", "PENDING VIA"),
                      ("CPOS 700 0 1000 0 0 1", "VIA MISMATCH"), ("STOP", "PENDING VIA"),
                      ("IPRETRAJ", "PENDING VIA"), ("QPRETRAJ", "PENDING VIA"),
                      ("CCIRC 700 0 1000 0 0 710 0 1000 0 0 1", "VIA MISMATCH")]:
        with pytest.raises(ProgramRuntimeError) as e:
            run(f"10 JVIA 700 0 1000 0 0 1\n20 {bad}\n30 JPOS 700 0 1000 0 0 1\n")
        assert e.value.code == code and e.value.lineno == 20, bad
    for bad in ("JPOS 700 0 1000 0 0 1", "JANG 0 0 0 0 0 1", "HOME", "JVIA 1 2 3 4 5 6"):
        with pytest.raises(ProgramRuntimeError) as e:
            run(f"10 CVIA 700 0 1000 0 0 1\n20 {bad}\n")
        assert e.value.code == "VIA MISMATCH" and e.value.lineno == 20, bad


def test_via_error_discards_machine_vias_and_sets_line():
    class M(RecordingMachine):
        line = -1

        def __init__(self):
            super().__init__()
            self.discarded = 0
            self.lines = []

        def discard_vias(self):
            self.discarded += 1
            return 1

        def jvia(self, target, t):
            self.lines.append(self.line)
            super().jvia(target, t)

    m = M()
    res, _, _, _ = run("10 X = 1\n20 JVIA 700 0 1000 0 0 1\n30 CPOS 700 0 900 0 0 1\n"
                       "40 JPOS 700 0 1000 0 0 1\n", m, collect_errors=True)
    assert [p.code for p in res.problems] == ["VIA MISMATCH"]
    assert m.discarded == 1 and m.lines == [20] and m.line == 40
    # after the mismatch the JPOS at 40 has no via points left
    assert [c[0] for c in m.calls] == ["jvia", "jpos"]


def test_interrupted_motion_is_a_break_and_cont_reruns_it():
    from robolang.errors import Interrupted
    m = RecordingMachine(fail_on={"jpos": Interrupted("stop requested", time=0.4)})
    interp, _, out = make('10 PRINT "a"\n20 JPOS 700 0 1100 0 0 1\n30 PRINT "b"\n', m)
    res = interp.run()
    assert res.status == "break" and res.lineno == 20 and interp.can_continue
    res = interp.cont()
    assert res.status == "end" and "".join(out) == "a\nb\n"
    assert [c[0] for c in m.calls] == ["jpos"]


def test_here_grip_wait_home_jang_ccirc_tacc():
    src = """\
10 JPOS 800 10 900 5 -80 2
20 HERE X Y Z A B
30 PRINT X; Y; Z; A; B
40 GRIP CLOSE : WAIT 0.5 : GRIP OPEN
50 JANG 10 0 0 0 0 2 : HOME : HOME 3 : TACC 0.1
60 CCIRC 700 100 1000 0 0 700 200 1000 0 0 3
"""
    res, m, out, interp = run(src)
    assert out == "800109005-80\n"
    assert interp.variables["Z"] == 900.0
    assert m.calls[2:] == [("grip", True), ("wait", 0.5), ("grip", False),
                           ("jang", (10.0, 0.0, 0.0, 0.0, 0.0), 2.0), ("home", None),
                           ("home", 3.0), ("tacc", 0.1),
                           ("ccirc", (700.0, 100.0, 1000.0, 0.0, 0.0),
                            (700.0, 200.0, 1000.0, 0.0, 0.0), 3.0)]


def test_here_rounds_to_hundredths():
    class M(RecordingMachine):
        def here(self):
            return (800.00812, 1.25e-14, 999.9241, 0.00984, -3e-23)

    _, _, out, interp = run("10 HERE X Y Z A B : PRINT X; \" \"; Y; \" \"; Z; \" \"; A; \" \"; B\n",
                            M())
    assert out == "800.01 0 999.92 0.01 0\n"


def test_expressions_as_motion_arguments():
    _, m, _, _ = run("10 R = 100 : FOR A = 0 TO 90 STEP 90\n"
                     "20 JPOS 700 + R * COS(A) R * SIN(A) 1000 0 -78 1\n30 NEXT\n")
    assert m.calls == [("jpos", (800.0, 0.0, 1000.0, 0.0, -78.0), 1.0),
                       ("jpos", (700.0, 100.0, 1000.0, 0.0, -78.0), 1.0)]


def test_stop_and_cont():
    src = '10 PRINT "a"\n20 STOP\n30 PRINT "b"\n'
    interp, m, out = make(src)
    assert interp.run().status == "stop" and interp.can_continue
    res = interp.cont()
    assert res.status == "end" and "".join(out) == "a\nb\n"
    with pytest.raises(ProgramRuntimeError) as e:
        interp.cont()
    assert e.value.code == "CAN'T CONTINUE"


def test_immediate_statements_after_stop_keep_cont():
    interp, m, out = make('10 X = 1\n20 STOP\n30 PRINT X * 10\n')
    interp.run()
    interp.execute("PRINT X")
    interp.execute("X = 5")
    assert interp.can_continue
    assert interp.cont().status == "end"
    assert "".join(out) == "1\n50\n"
    # an immediate GOTO into the program replaces the stopped position
    interp.run()
    interp.execute("GOTO 30")
    assert not interp.can_continue


def test_break_request_and_cont():
    calls = {"n": 0}

    def stop():
        calls["n"] += 1
        return calls["n"] == 5

    interp, m, out = make("10 I = 0\n20 I = I + 1\n30 IF I < 10 THEN 20\n",
                          should_stop=stop)
    res = interp.run()
    assert res.status == "break" and res.lineno == 30 and interp.variables["I"] == 2
    res = interp.cont()
    assert res.status == "end" and interp.variables["I"] == 10


def test_edit_prevents_cont():
    interp, _, _ = make("10 STOP\n20 END\n")
    interp.run()
    interp.program.enter("15 PRINT 1")
    assert not interp.can_continue
    with pytest.raises(ProgramRuntimeError):
        interp.cont()


def test_step_bound():
    with pytest.raises(ProgramRuntimeError) as e:
        run("10 GOTO 10\n", max_steps=1000)
    assert e.value.headline == "?TOO MANY STEPS IN 10: stopped after 1000 statements (an " \
                               "endless loop?)"


def test_collect_mode_goes_on_after_motion_errors():
    src = """\
10 IPRETRAJ
20 JPOS 5000 0 1000 0 0 2
30 JPOS 700 0 1500 0 0 0.01
40 JVIA 700 0 900 0 0 1
50 CPOS 700 0 800 0 0 1
60 GOTO 999
70 JPOS 700 0 1000 0 0 2
80 QPRETRAJ
"""
    res, m, _, interp = run(src, collect_errors=True)
    codes = [(p.code, p.lineno) for p in res.problems]
    # the static check reports GOTO 999 first; the run then reaches it and stops
    assert codes == [("UNDEFINED LINE", 60), ("OUT OF REACH", 20), ("TOO FAST", 30),
                     ("VIA MISMATCH", 50)]
    assert res.status == "error" and res.lineno == 60
    assert all(c[0] != "jpos" or c[1][2] != 1000 for c in m.calls)   # line 70 never ran


def test_collect_mode_step_bound():
    res, _, _, _ = run("10 JPOS 700 0 1000 0 0 1\n20 GOTO 10\n", collect_errors=True,
                       max_steps=100)
    assert res.status == "error" and res.problems[-1].code == "TOO MANY STEPS"


def test_immediate_lines_keep_variables():
    interp, m, out = make("10 X = 5\n20 PRINT X * 2\n")
    interp.run()
    interp.execute("PRINT X + 1")
    interp.execute(parse_line("X = 100 : GOTO 20"))
    assert "".join(out) == "10\n6\n200\n"
    with pytest.raises(ProgramRuntimeError) as e:
        interp.execute("PRINT NOPE")
    assert e.value.headline == "?UNDEFINED VARIABLE: NOPE is used before it is given a value"


def test_run_from_a_line():
    interp, _, out = make('10 PRINT "a"\n20 PRINT "b"\n')
    interp.run(20)
    assert "".join(out) == "b\n"
    with pytest.raises(ProgramRuntimeError) as e:
        interp.run(15)
    assert e.value.code == "UNDEFINED LINE"


def test_trace_events():
    events = []
    run("10 X = 1 : IF X THEN JPOS 700 0 1000 0 -78.21 2\n", trace=events.append)
    assert [str(e) for e in events] == [
        "10 stmt X = 1",
        "10 stmt IF X THEN (true)",
        "10 stmt JPOS 700 0 1000 0 -78.21 2",
        "10 machine JPOS (700.000 0.000 1000.000 0.000 -78.210) 2.000",
        "10 end end",
    ]


def test_machine_error_in_here():
    m = RecordingMachine(fail_on={"home": UnreachableError("home blocked")})
    with pytest.raises(ProgramRuntimeError) as e:
        run("10 HOME\n", m)
    assert e.value.code == "OUT OF REACH"


def test_renum_rewrites_targets():
    prog = parse("5 GOTO 17\n17 IF X THEN 5\n23 GOSUB 17 : IF 1 THEN GOTO 5\n30 GOTO 999\n")
    mapping = prog.renum(100, 10)
    assert mapping == {5: 100, 17: 110, 23: 120, 30: 130}
    assert prog.list() == ("100 GOTO 110\n110 IF X THEN 100\n"
                           "120 GOSUB 110 : IF 1 THEN GOTO 100\n130 GOTO 999")


def test_program_editing():
    prog = parse("10 PRINT 1\n20 PRINT 2\n")
    prog.enter("15 print 1.50")
    prog.enter("20")
    assert prog.list() == "10 PRINT 1\n15 PRINT 1.50"
    assert prog.list(15, 15) == "15 PRINT 1.50"
    assert prog.delete(0, 100) == 2 and len(prog) == 0


def test_home_position_of_double():
    assert HOME[0] == 700.0 and math.isfinite(HOME[2])


def test_zone_calls_the_machine_and_refuses_a_negative_distance():
    res, m, _, _ = run("10 ZONE 25\n20 JVIA 700 0 1000 0 0 1\n30 ZONE 0\n"
                       "40 JPOS 800 0 1000 0 0 1\n")
    assert ("zone", 25.0) in m.calls and ("zone", 0.0) in m.calls
    with pytest.raises(ProgramRuntimeError) as e:
        run("10 ZONE -5\n")
    assert e.value.code == "ILLEGAL QUANTITY" and "ZONE needs a distance >= 0 mm" in str(e.value)
