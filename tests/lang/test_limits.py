"""Edge cases at the limits of the language: huge numbers, overflow, deep nesting, very long
lines, endless loops under `robolang check`. Each must end in a robolang error with a clear
message (never an OverflowError, RecursionError or MemoryError), and quickly."""

import argparse
import math
import subprocess
import sys
import time
from pathlib import Path

import pytest

from robolang.control.controller import Controller
from robolang.errors import ProgramError, RobolangError
from robolang.lang import Interpreter, parse, parse_line, tokenize
from robolang.lang.errors import ProgramRuntimeError, ProgramSyntaxError
from robolang.lang.interpreter import format_number
from robolang.lang.parser import MAX_DEPTH, MAX_LINE_LENGTH
from tests.lang.recording import RecordingMachine

ROOT = Path(__file__).resolve().parents[2]
MB = 1_000_000

#: (program line, the error class it must raise, a piece of its message)
EDGE_CASES = [
    ("10 PRINT 1E400", ProgramSyntaxError, "number too large: the largest is 1.8e308"),
    ("10 PRINT -1E400", ProgramSyntaxError, "number too large"),
    ("10 PRINT INT(1E400)", ProgramSyntaxError, "number too large"),
    ("10 FOR I = 1 TO 1E400", ProgramSyntaxError, "number too large"),
    ("10 JPOS 800 0 1000 5 -78 1E400", ProgramSyntaxError, "number too large"),
    ("10 PRINT 1E300*1E300", ProgramRuntimeError, "?OVERFLOW IN 10: 1E300 * 1E300"),
    ("10 PRINT -1E300*1E300", ProgramRuntimeError, "?OVERFLOW IN 10"),
    ("10 X = 1E308 : PRINT X + X", ProgramRuntimeError, "?OVERFLOW IN 10: X + X"),
    ("10 PRINT EXP(1000)", ProgramRuntimeError, "?OVERFLOW IN 10: EXP(1000)"),
    ("10 PRINT 10 ^ 400", ProgramRuntimeError, "?OVERFLOW IN 10"),
    ("10 PRINT " + "(" * 5000 + "1" + ")" * 5000, ProgramSyntaxError, "line too long"),
    ("10 PRINT " + "(" * 4000 + "1" + ")" * 4000, ProgramSyntaxError, "nested too deeply"),
    ("10 PRINT " + "-" * 5000 + "1", ProgramSyntaxError, "nested too deeply"),
    ("10 PRINT " + "NOT " * 1000 + "1", ProgramSyntaxError, "nested too deeply"),
    ("10 PRINT " + "SIN(" * 1000 + "1" + ")" * 1000, ProgramSyntaxError, "nested too deeply"),
    ("10 PRINT " + "2^" * 1000 + "1", ProgramSyntaxError, "nested too deeply"),
    ("10 PRINT " + "+".join(["1"] * 3000), ProgramSyntaxError, "nested too deeply"),
    ("10 " + "IF 1 THEN " * 500 + "PRINT 1", ProgramSyntaxError, "nested too deeply"),
    ("10 JPOS " + "-" * 3000 + "800 0 1000 5 -78 2", ProgramSyntaxError, "nested too deeply"),
    ("10 PRINT " + "9" * MB, ProgramSyntaxError, "line too long: 1,000,009 characters"),
    ("10 PRINT " + "+".join(["1"] * (MB // 2)), ProgramSyntaxError, "line too long"),
    ("10 REM " + "x" * MB, ProgramSyntaxError, "line too long"),
]


def _run_everywhere(src):
    """Parse and run ``src`` every way a user can: plain, traced (every statement is
    formatted), in check mode and as an immediate line; return the first error."""
    first = None
    for kw in ({}, {"trace": lambda e: str(e)}, {"collect_errors": True}):
        try:
            interp = Interpreter(parse(src + "\n", "edge.rob"), RecordingMachine(),
                                 output=lambda s: None, **kw)
            result = interp.run()
            if result.problems:
                first = first or result.problems[0]
        except RobolangError as exc:
            first = first or exc
    body = src.split(" ", 1)[1]
    try:
        Interpreter(parse(""), RecordingMachine(), output=lambda s: None).execute(body)
    except RobolangError:
        pass
    return first


@pytest.mark.parametrize("src, cls, text", EDGE_CASES,
                         ids=[f"{c[0][:24]}...{len(c[0])}" for c in EDGE_CASES])
def test_edge_case_is_a_clear_robolang_error(src, cls, text):
    start = time.perf_counter()
    err = _run_everywhere(src)
    assert time.perf_counter() - start < 5.0
    assert isinstance(err, cls) and isinstance(err, ProgramError), repr(err)
    assert text in str(err)
    assert len(str(err)) < 1000  # a long line is shown cut, not in full


def test_number_too_large_points_at_the_literal():
    with pytest.raises(ProgramSyntaxError) as e:
        parse_line("10 PRINT 2 * -1E400")
    assert e.value.column == 15 and str(e.value).splitlines()[-1] == " " * 18 + "^"
    # the largest finite number is fine, and so is a literal that underflows to 0
    assert parse_line("10 PRINT 1.7976931348623157E308").stmts[0].items[0].value == \
        sys.float_info.max
    with pytest.raises(ProgramSyntaxError, match="number too large"):
        parse_line("10 PRINT 1.8E308")
    assert parse_line("10 PRINT 1E-400").stmts[0].items[0].value == 0.0


def _printed(src):
    out = []
    Interpreter(parse(src), RecordingMachine(), output=out.append).run()
    return "".join(out)


def test_large_but_finite_values_print():
    assert _printed("10 PRINT INT(1E308)\n") == "1e+308\n"
    assert _printed("10 PRINT -1E308 ; 1E-400\n") == "-1e+3080\n"
    assert _printed("10 X = 1E308 : PRINT X - X\n") == "0\n"


def test_print_of_an_infinite_value_is_overflow():
    interp = Interpreter(parse("10 END\n"), RecordingMachine(), output=lambda s: None)
    interp.run()
    for v in (math.inf, -math.inf, math.nan):
        interp.variables["X"] = v  # e.g. from a machine that reported it
        with pytest.raises(ProgramRuntimeError) as e:
            interp.execute("PRINT X")
        assert e.value.code == "OVERFLOW"
        with pytest.raises(ProgramRuntimeError) as e:
            interp.execute("PRINT INT(X)")
        assert e.value.code in ("OVERFLOW", "ILLEGAL QUANTITY")


def test_format_number_never_raises():
    assert [format_number(v) for v in (math.inf, -math.inf, math.nan)] == ["INF", "-INF",
                                                                            "NAN"]
    assert format_number(1e308) == "1e+308" and format_number(-0.0) == "0"


def _nested(depth, kind):
    if kind == "paren":
        return "(" * depth + "1" + ")" * depth
    if kind == "minus":
        return "-" * depth + "1"
    if kind == "sum":
        return "+".join(["1"] * (depth + 1))  # n operators chain n levels
    raise ValueError(kind)


@pytest.mark.parametrize("kind", ["paren", "minus", "sum"])
def test_nesting_bound_is_exact_and_the_deepest_allowed_runs(kind):
    """MAX_DEPTH levels parse, format, compare, evaluate and trace; one more is refused."""
    src = f"10 X = {_nested(MAX_DEPTH, kind)}\n20 PRINT X\n"
    trace = []
    out = []
    prog = parse(src)
    assert prog == parse(src) and hash(prog.lines[0].stmts[0].expr) is not None
    Interpreter(prog, RecordingMachine(), output=out.append, trace=trace.append).run()
    want = {"paren": 1, "minus": 1 if MAX_DEPTH % 2 == 0 else -1, "sum": MAX_DEPTH + 1}[kind]
    assert out == [f"{want}\n"] and len(str(trace[0])) > MAX_DEPTH
    with pytest.raises(ProgramSyntaxError, match="nested too deeply"):
        parse(f"10 X = {_nested(MAX_DEPTH + 1, kind)}\n")


def test_long_line_is_refused_fast_and_shown_cut():
    line = "10 PRINT " + "+".join(["1"] * (MB // 2))
    start = time.perf_counter()
    with pytest.raises(ProgramSyntaxError) as e:
        parse(line)
    assert time.perf_counter() - start < 0.5
    assert e.value.column == MAX_LINE_LENGTH + 1
    shown, caret = str(e.value).splitlines()[1:3]
    assert shown.startswith("    ...") and shown.endswith("...") and len(shown) < 200
    assert shown[caret.index("^")] in "1+"
    # a line of exactly the bound is parsed
    ok = "10 REM " + "x" * (MAX_LINE_LENGTH - 7)
    assert len(ok) == MAX_LINE_LENGTH and parse_line(ok).number == 10


def test_tokenize_a_long_line_is_fast_and_never_raises():
    line = "10 PRINT " + "1+" * MB
    start = time.perf_counter()
    spans = tokenize(line + "\n20 END")
    assert time.perf_counter() - start < 0.5
    assert spans[0].kind == "error" and spans[0].end == len(line)
    assert [s.text for s in spans[1:]] == ["20", "END"]


def test_deep_parens_on_a_short_enough_line_are_a_syntax_error_when_unclosed():
    with pytest.raises(ProgramSyntaxError):
        parse("10 PRINT " + "(" * 4900 + "1\n")


# -- through the real controller (check_only: nothing moves) ----------------------------

CONTROLLER_CASES = [
    "10 X = 1E300 * 1E300\n20 JPOS 800 0 1000 5 -78 X\n",
    "10 JPOS 1E308 0 1000 5 -78 2\n",
    "10 JPOS 800 0 1000 5 -78 1E9\n",
    "10 IPRETRAJ\n20 JPOS 800 0 1000 5 -78 1E9\n30 QPRETRAJ\n",
    "10 WAIT 1E308\n",
    # before IPRETRAJ the controller's trapezoid takes its shortest time instead (a note)
    pytest.param("10 JPOS 650 100 900 5 -78 1E-300\n", id="trapezoid-1E-300"),
    "10 IPRETRAJ\n20 JPOS 650 100 900 5 -78 1E-300\n30 QPRETRAJ\n",
    "10 X = -1E308\n20 JANG X X X X X 2\n",
]


@pytest.fixture
def controller():
    """A fresh controller per case, so no case depends on what an earlier one left."""
    c = Controller(check_only=True, output=lambda s: None)
    yield c
    c.close()


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@pytest.mark.parametrize("src", CONTROLLER_CASES)
def test_edge_cases_through_the_controller_are_robolang_errors(src, controller):
    for collect in (False, True):
        interp = Interpreter(parse(src), controller, output=lambda s: None,
                             collect_errors=collect, max_steps=100)
        try:
            result = interp.run()
        except ProgramRuntimeError as exc:
            assert exc.code != "MACHINE ERROR", str(exc)
            continue
        assert result.problems or "IPRETRAJ" not in src and "1E-300" in src, src
        assert all(isinstance(p, ProgramError) for p in result.problems)


# -- check mode: deduplicated problems, bounded runs -----------------------------------


def test_check_mode_counts_a_repeated_problem_once():
    src = ("10 X = 0\n20 X = X + 1\n30 JPOS 700 1000 * X 1000 0 0 1\n"
           "40 IF X < 500 THEN 20\n")
    interp = Interpreter(parse(src), RecordingMachine(), output=lambda s: None,
                         collect_errors=True)
    result = interp.run()
    assert [(p.code, p.lineno) for p in result.problems] == [("OUT OF REACH", 30)]
    p = result.problems[0]
    assert p.repeats == 498  # X = 2 .. 500 (X = 1 is within reach)
    assert p.summary().splitlines()[0] == p.headline + " (and 498 more times)"
    assert p.summary().splitlines()[1] == "    30 JPOS 700 1000 * X 1000 0 0 1"
    assert str(p) == p.text  # the error itself is unchanged


def test_check_mode_static_problem_is_not_counted_twice():
    interp = Interpreter(parse("10 GOTO 500\n"), RecordingMachine(), output=lambda s: None,
                         collect_errors=True)
    result = interp.run()
    assert len(result.problems) == 1 and result.problems[0].repeats == 0


def robolang(*args, timeout=120):
    return subprocess.run([sys.executable, "-m", "robolang", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout)


def test_check_of_an_endless_motion_loop_finishes_fast_with_deduplicated_problems(tmp_path):
    prog = tmp_path / "endless.rob"
    prog.write_text("10 IPRETRAJ\n20 X = 0\n30 X = X + 1\n40 JPOS 800 1000*X 1000 5 -78 2\n"
                    "50 JPOS 800 0 1000 5 -78 2\n60 GOTO 30\n")
    start = time.perf_counter()
    p = robolang("check", str(prog), "--no-cache")
    assert time.perf_counter() - start < 60
    assert p.returncode == 1 and "Traceback" not in p.stdout + p.stderr
    lines = p.stdout.splitlines()
    assert lines[0].startswith("?OUT OF REACH IN 40: ")
    assert lines[0].endswith(" (and 999 more times)")
    assert lines[1] == "    40 JPOS 800 1000 * X 1000 5 -78 2"
    assert lines[2] == ("endless.rob: the check stopped at line 60 after 2,000 motions (an "
                        "endless loop?); the rest of the program was not checked")
    assert lines[3] == "endless.rob: 1 problem; 1000 motions passed the check; nothing moved"
    assert len(lines) == 4


def test_check_stops_after_fifty_problems(tmp_path):
    prog = tmp_path / "many.rob"
    prog.write_text("".join(f"{10 * k} JPOS {3000 + k} 0 1000 0 0 1\n" for k in range(1, 61)))
    p = robolang("check", str(prog), "--no-cache")
    assert p.returncode == 1
    assert p.stdout.count("?OUT OF REACH IN ") == 50
    assert "many.rob: the check stopped at line 510 after 50 problems" in p.stdout
    assert p.stdout.splitlines()[-1] == ("many.rob: 50 problems; 0 motions passed the check; "
                                         "nothing moved")


def test_check_of_a_long_loop_of_good_motions_is_incomplete_not_ok(tmp_path, monkeypatch,
                                                                   capsys):
    from robolang import app

    prog = tmp_path / "long.rob"
    prog.write_text("10 IPRETRAJ\n20 FOR I = 1 TO 1E6\n30 JPOS 800 0 1000 5 -78 2\n"
                    "40 JPOS 800 100 1000 5 -78 2\n50 NEXT I\n")
    monkeypatch.setattr(app, "CHECK_MAX_MOTIONS", 300)
    args = argparse.Namespace(file=str(prog), server=None, cache_dir=None, no_cache=True)
    assert app.check_command(args) == app.EXIT_PROGRAM
    out = capsys.readouterr().out.splitlines()
    assert out == [
        "long.rob: the check stopped at line 50 after 300 motions (an endless loop?); the "
        "rest of the program was not checked",
        "long.rob: no problem in the part checked, but the check is incomplete; 300 motions "
        "passed the check; nothing moved"]


# -- the REPL's needs: CONT after immediate lines, via points after a failed run --------


def test_immediate_for_loop_keeps_the_stopped_program_resumable():
    out = []
    prog = parse("10 FOR I = 1 TO 3\n20 PRINT I\n30 IF I = 2 THEN STOP\n40 NEXT I\n"
                 "50 PRINT \"done\"\n")
    interp = Interpreter(prog, RecordingMachine(), output=out.append)
    assert interp.run().status == "stop" and out == ["1\n", "2\n"]
    interp.execute("FOR J = 7 TO 8 : PRINT J : NEXT J")
    interp.execute("FOR I = 5 TO 5 : NEXT I")  # the program's FOR I is not ended by it
    interp.execute("I = 2")
    with pytest.raises(ProgramRuntimeError):
        interp.execute("PRINT 1 / 0")
    assert interp.can_continue and interp.lineno == 30
    assert interp.cont().status == "end"
    assert out == ["1\n", "2\n", "7\n", "8\n", "3\n", "done\n"]


def test_immediate_goto_into_the_program_ends_the_stop():
    prog = parse("10 STOP\n20 PRINT 1\n")
    interp = Interpreter(prog, RecordingMachine(), output=lambda s: None)
    interp.run()
    interp.execute("GOTO 20")
    assert not interp.can_continue


def test_a_failed_run_leaves_no_pending_via_points():
    m = RecordingMachine()
    prog = parse("10 JVIA 700 0 900 0 0 1\n20 X = 1 / 0\n")
    interp = Interpreter(prog, m, output=lambda s: None)
    with pytest.raises(ProgramRuntimeError):
        interp.run()
    assert interp._pending == []
    # an immediate CPOS afterwards is not a VIA MISMATCH against the failed run's JVIA
    interp.execute("CPOS 700 0 1000 0 0 1")
