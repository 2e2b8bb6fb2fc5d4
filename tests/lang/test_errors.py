"""Exact error messages for typical mistakes (syntax and runtime)."""

import pytest

from robolang.errors import MotionRefused, ServerUnavailable, UnreachableError
from robolang.lang import Interpreter, parse
from robolang.lang.errors import ProgramRuntimeError, ProgramSyntaxError
from tests.lang.recording import RecordingMachine

SYNTAX = [
    ("30 JPOS 1 2 3 4",
     """p.rob:1:4: syntax error: JPOS takes x y z t4 t5 [t] (5 or 6 values), got 4
    30 JPOS 1 2 3 4
       ^
hint: a position may stand for a target's five values: JPOS P1 2"""),
    ("30 JPOS 800 - 5 1 2 3",
     """p.rob:1:4: syntax error: JPOS takes x y z t4 t5 [t] (5 or 6 values), got 4
    30 JPOS 800 - 5 1 2 3
       ^
hint: '800 - 5' is one value (a difference); write -5 with no space after the sign to start a new value"""),
    ("30 CPOS 1 -2 3 4 5 6 7",
     """p.rob:1:22: syntax error: CPOS takes x y z t4 t5 [t] (5 or 6 values), got 7
    30 CPOS 1 -2 3 4 5 6 7
                         ^
hint: a '-' with a space before it and none after it starts a new value; write 800 - 5 or 800-5 to subtract"""),
    ("40 IF X > 5 PRINT X",
     """p.rob:1:13: syntax error: expected GOTO, THEN or an operator, got 'PRINT'
    40 IF X > 5 PRINT X
                ^
hint: write IF condition THEN statement (or THEN line-number)"""),
    ("50 GOTO",
     """p.rob:1:8: syntax error: expected a line number, got the end of the line
    50 GOTO
           ^
hint: GOTO takes a line number, e.g. GOTO 100"""),
    ("60 FOR I = 1 10",
     """p.rob:1:14: syntax error: expected TO or an operator, got '10'
    60 FOR I = 1 10
                 ^
hint: write FOR I = 1 TO 10 (STEP 2 is optional)"""),
    ("70 JMOVE 1 2 3",
     """p.rob:1:4: syntax error: unknown statement 'JMOVE'
    70 JMOVE 1 2 3
       ^
hint: a statement starts with a keyword (IF, GOTO, GOSUB, RETURN, FOR, NEXT, ...) or is an assignment 'name = value'"""),
    ('80 PRNT "hi"',
     """p.rob:1:4: syntax error: unknown statement 'PRNT'
    80 PRNT "hi"
       ^
hint: did you mean PRINT?"""),
    ('90 PRINT "abc',
     """p.rob:1:10: syntax error: this string is not closed
    90 PRINT "abc
             ^
hint: end the string with " on the same line"""),
    ("100 X = (1 + 2",
     """p.rob:1:15: syntax error: expected ')', got the end of the line
    100 X = (1 + 2
                  ^"""),
    ("110 GRIP 1",
     """p.rob:1:10: syntax error: expected CLOSE or OPEN, got '1'
    110 GRIP 1
             ^
hint: write GRIP OPEN or GRIP CLOSE"""),
    ("120 X = 1 # note",
     """p.rob:1:11: syntax error: unexpected character '#'
    120 X = 1 # note
              ^
hint: comments start with ' or REM"""),
    ("130 PRINT A B",
     """p.rob:1:13: syntax error: expected an operator, ',', ';' or the end of the statement, got 'B'
    130 PRINT A B
                ^
hint: separate PRINT items with ';' or ','"""),
    ("140 CCIRC 1 2 3 4 5 6",
     """p.rob:1:5: syntax error: CCIRC takes xv yv zv t4v t5v x y z t4 t5 [t] (10 or 11 values), got 6
    140 CCIRC 1 2 3 4 5 6
        ^
hint: a position may stand for a target's five values: CCIRC P1 P1 2"""),
    ("10.5 END",
     """p.rob:1:1: syntax error: a line number must be a whole number, got 10.5
    10.5 END
    ^"""),
]


@pytest.mark.parametrize("source, message", SYNTAX)
def test_syntax_error_text(source, message):
    with pytest.raises(ProgramSyntaxError) as e:
        parse(source + "\n", "p.rob")
    assert str(e.value) == message
    assert e.value.file == "p.rob" and e.value.line == 1 and e.value.column >= 1


def run(source, machine=None, **kw):
    machine = machine or RecordingMachine()
    out = []
    interp = Interpreter(parse(source, "r.rob"), machine, output=out.append, **kw)
    return interp, interp.run(), "".join(out)


RUNTIME = [
    ("10 A = 0\n20 PRINT 1 / A\n", "?DIVISION BY ZERO IN 20: 1 / A\n    20 PRINT 1 / A"),
    ("10 GOTO 500\n", "?UNDEFINED LINE IN 10: GOTO 500: there is no line 500\n    10 GOTO 500"),
    ("10 GOSUB 30\n20 END\n30 RETURN\n40 RETURN\n", None),  # fine: no error
    ("10 RETURN\n", "?RETURN WITHOUT GOSUB IN 10\n    10 RETURN"),
    ("10 NEXT I\n", "?NEXT WITHOUT FOR IN 10: no FOR I is running\n    10 NEXT I"),
    ("10 NEXT\n", "?NEXT WITHOUT FOR IN 10\n    10 NEXT"),
    ('10 A = "x" + 1\n', "?TYPE MISMATCH IN 10: '+' between a string and a number\n"
                         '    10 A = "x" + 1'),
    ('10 A = "x"\n', "?TYPE MISMATCH IN 10: A holds a number, got a string\n    10 A = \"x\""),
    ("10 PRINT Q\n", "?UNDEFINED VARIABLE IN 10: Q is used before it is given a value\n"
                     "    10 PRINT Q"),
    ("10 X = SQR(-4)\n", "?ILLEGAL QUANTITY IN 10: SQR(-4): no square root of a negative "
                         "number\n    10 X = SQR(-4)"),
    ("10 X = 10 ^ 400\n", "?OVERFLOW IN 10: 10 ^ 400\n    10 X = 10 ^ 400"),
    ("10 FOR I = 1 TO 2 STEP 0\n20 NEXT\n", "?ILLEGAL QUANTITY IN 10: STEP 0 never ends the "
                                           "loop\n    10 FOR I = 1 TO 2 STEP 0"),
    ("10 JPOS 700 0 1000 0 0 0\n", "?ILLEGAL QUANTITY IN 10: JPOS needs a segment time > 0 s, "
                                   "got 0\n    10 JPOS 700 0 1000 0 0 0"),
    ("10 JVIA 700 0 1000 0 0 1\n20 CPOS 700 0 900 0 0 1\n",
     "?VIA MISMATCH IN 20: JVIA point(s) from line 10 need a JPOS, got CPOS; end the joint "
     "move with JPOS first\n    20 CPOS 700 0 900 0 0 1"),
    ("10 IPRETRAJ\n20 CVIA 700 0 1000 0 0 1\n30 QPRETRAJ\n",
     "?PENDING VIA IN 30: QPRETRAJ while CVIA point(s) from line 20 wait for a CPOS\n"
     "    30 QPRETRAJ"),
    ("10 JVIA 700 0 1000 0 0 1\n", "?PENDING VIA IN 10: the program ends while JVIA point(s) "
                                   "from line 10 wait for a JPOS\n    10 JVIA 700 0 1000 0 0 1"),
    ("10 JPOS 5000 0 1000 0 0 1\n",
     "?OUT OF REACH IN 10: target (5000, 0, 1000) mm is outside the workspace\n"
     "    10 JPOS 5000 0 1000 0 0 1"),
    ("10 JPOS 700 0 1500 0 0 0.1\n",
     "?TOO FAST IN 10: speed too high (joint q1, 5000 against the limit 2000); "
     "the shortest time that passes is 0.25 s\n    10 JPOS 700 0 1500 0 0 0.1"),
]


@pytest.mark.parametrize("source, message", RUNTIME)
def test_runtime_error_text(source, message):
    if message is None:
        assert run(source)[1].status == "end"
        return
    with pytest.raises(ProgramRuntimeError) as e:
        run(source)
    assert str(e.value) == message
    assert e.value.file == "r.rob" and e.value.lineno is not None


def test_machine_limit_refusal_keeps_joint_value_limit():
    m = RecordingMachine(fail_on={"jpos": MotionRefused(
        "upper arm (a3) would reach 47.2 deg, the limit is 40.0 deg", kind="position",
        joint="elbow", value=47.2, limit=40.0, time=1.25)})
    with pytest.raises(ProgramRuntimeError) as e:
        run("10 IPRETRAJ\n20 JPOS 700 0 1000 0 0 2\n", m)
    err = e.value
    assert err.headline == ("?LIMIT IN 20: upper arm (a3) would reach 47.2 deg, the limit is "
                            "40.0 deg")
    assert err.cause.joint == "elbow" and err.cause.limit == 40.0


def test_bare_refusal_gets_the_figures_and_tacc_is_time_too_short():
    m = RecordingMachine(fail_on={"jpos": MotionRefused(
        "joint limit", kind="position", joint="elbow", value=47.2, limit=40.0, time=1.25,
        detailed=False)})
    with pytest.raises(ProgramRuntimeError) as e:
        run("10 JPOS 700 0 1000 0 0 2\n", m)
    assert e.value.headline == ("?LIMIT IN 10: joint limit (joint elbow, 47.2 against the "
                                "limit 40, at t = 1.25 s)")
    # a tacc refusal's min_time is the blends' minimum, not a time known to pass the
    # robot's limits: "at least ... for TACC t", never "the shortest time that passes"
    m = RecordingMachine(fail_on={"jpos": MotionRefused(
        "tacc 0.200 s is too long for segment 1 of 0.050 s", kind="tacc", limit=0.0125,
        value=0.2, min_time=0.8, detailed=False)})
    with pytest.raises(ProgramRuntimeError) as e:
        run("10 JPOS 700 0 1000 0 0 0.05\n", m)
    assert e.value.headline == ("?TIME TOO SHORT IN 10: tacc 0.200 s is too long for segment 1 "
                                "of 0.050 s; the segment needs at least 0.80 s for TACC 0.2 s")
    m = RecordingMachine(fail_on={"jpos": MotionRefused(
        "segment 1 is too short for its blends (it needs at least 0.800 s)", kind="tacc",
        value=0.2, min_time=0.8)})
    with pytest.raises(ProgramRuntimeError) as e:
        run("10 JPOS 700 0 1000 0 0 0.05\n", m)
    assert e.value.headline == ("?TIME TOO SHORT IN 10: segment 1 is too short for its blends "
                                "(it needs at least 0.800 s)")
    # a speed refusal's min_time is a passing time (the motion engine re-planned it)
    m = RecordingMachine(fail_on={"jpos": MotionRefused(
        "too fast", kind="velocity", min_time=1.14, detailed=False)})
    with pytest.raises(ProgramRuntimeError) as e:
        run("10 JPOS 700 0 1000 0 0 0.5\n", m)
    assert e.value.headline.endswith("; the shortest time that passes is 1.14 s")


def test_server_unavailable_at_ipretraj():
    m = RecordingMachine(fail_on={"ipretraj": ServerUnavailable("no server at 127.0.0.1:5000")})
    with pytest.raises(ProgramRuntimeError) as e:
        run("10 IPRETRAJ\n", m)
    assert e.value.headline == "?SERVER UNAVAILABLE IN 10: no server at 127.0.0.1:5000"


def test_unreachable_from_machine_and_column():
    m = RecordingMachine(fail_on={"cpos": UnreachableError("wrist centre 1300 mm away")})
    with pytest.raises(ProgramRuntimeError) as e:
        run("10 X = 1\n20 CPOS 700 0 1000 0 0 2\n", m)
    assert e.value.code == "OUT OF REACH" and e.value.line == 2 and e.value.column == 4


def test_refusal_kind_is_an_enum_with_the_language_code():
    from robolang.errors import RefusalKind
    e = MotionRefused("x", kind="velocity")
    assert e.kind is RefusalKind.VELOCITY and e.kind == "velocity"
    assert e.kind.code == "TOO FAST" and RefusalKind.TACC.code == "TIME TOO SHORT"
    assert MotionRefused("x", kind="from-a-newer-server").kind is RefusalKind.OTHER
    assert RefusalKind.OTHER.code == "MOTION REFUSED"
    import json
    assert json.dumps({"kind": e.kind}) == '{"kind": "velocity"}'


def test_a_detailed_refusal_is_taken_as_it_is_never_sniffed():
    """The message is not searched for digits or words: a refusal robolang raises states
    its own figures (detailed), so nothing is added even when it has no digit."""
    m = RecordingMachine(fail_on={"jpos": MotionRefused(
        "too fast for the wrist", kind="velocity", joint="wrist", value=3.0, limit=2.0,
        min_time=1.5)})
    with pytest.raises(ProgramRuntimeError) as e:
        run("10 JPOS 700 0 1000 0 0 0.5\n", m)
    assert e.value.headline == "?TOO FAST IN 10: too fast for the wrist"
    assert (e.value.kind, e.value.joint, e.value.amount, e.value.limit) == (
        "velocity", "wrist", 3.0, 2.0)


@pytest.mark.parametrize("exc, code, number", [
    (MotionRefused("the wrist passes a singular configuration", kind="singularity"),
     "SINGULAR", 106),
    (MotionRefused("refused for a reason of its own", kind="from-a-newer-server"),
     "MOTION REFUSED", 107),
])
def test_the_other_refusals_have_their_codes_and_are_trappable(exc, code, number):
    """docs/language.md's error table: SINGULAR (106) and MOTION REFUSED (107) from a
    refusal's kind; ON ERROR traps them with ERR the table's number."""
    m = RecordingMachine(fail_on={"cpos": exc})
    with pytest.raises(ProgramRuntimeError) as e:
        run("10 CPOS 700 0 1000 0 0 2\n", m)
    assert e.value.code == code
    out = []
    prog = parse("10 ON ERROR GOTO 100\n20 CPOS 700 0 1000 0 0 2\n30 END\n"
                 "100 PRINT ERR; \" \"; ERL\n110 RESUME NEXT\n")
    Interpreter(prog, RecordingMachine(fail_on={"cpos": exc}), output=out.append).run()
    assert "".join(out) == f"{number} 20\n"


def test_a_malformed_server_answer_is_server_error():
    from robolang.errors import ProtocolError
    m = RecordingMachine(fail_on={"jpos": ProtocolError("the answer's length field is 2^40")})
    with pytest.raises(ProgramRuntimeError) as e:
        run("10 JPOS 700 0 1000 0 0 2\n", m)
    assert e.value.code == "SERVER ERROR"
    assert e.value.headline.startswith("?SERVER ERROR IN 10: ")
