"""ON ERROR GOTO, RESUME, RESUME NEXT, RESUME n, ON ERROR GOTO 0, ERR and ERL
(docs/language.md, *Error handling*). Expected outputs are worked out by hand."""

import pytest

from robolang.errors import MotionRefused
from robolang.lang import Interpreter, parse, parse_line
from robolang.lang.errors import ERROR_NUMBERS, RUNTIME_CODES, ProgramRuntimeError, ProgramSyntaxError
from tests.lang.recording import RecordingMachine


def run(src, machine=None, **kw):
    m = machine or RecordingMachine()
    out, trace = [], []
    interp = Interpreter(parse(src, "p.rob"), m, output=out.append,
                         trace=lambda e: trace.append(str(e)), **kw)
    res = interp.run()
    return res, m, "".join(out), interp, trace


def test_err_and_erl_start_at_zero():
    assert run("10 PRINT ERR; ERL\n")[2] == "00\n"


def test_unreachable_target_is_trapped_and_resume_next_goes_on():
    src = ("10 ON ERROR GOTO 100\n20 JPOS 5000 0 1000 5 -78 2\n30 PRINT \"on\"\n"
           "40 JPOS 800 0 1000 5 -78 2\n50 END\n100 PRINT ERR; \" \"; ERL\n110 RESUME NEXT\n")
    res, m, out, interp, trace = run(src)
    assert out == "102 20\non\n"      # OUT OF REACH is 102 (docs/language.md's table)
    assert res.status == "end" and m.calls == [("jpos", (800.0, 0.0, 1000.0, 5.0, -78.0), 2.0)]
    assert [e.code for e in interp.trapped] == ["OUT OF REACH"]
    assert any(t.startswith("20 trap ?OUT OF REACH IN 20: ") and
               t.endswith("; ERR 102, ON ERROR GOTO 100") for t in trace)


def test_resume_retries_the_failed_statement_after_the_handler_fixes_it():
    src = ("10 ON ERROR GOTO 100\n20 X = 5000\n30 JPOS X 0 1000 5 -78 2\n40 END\n"
           "100 X = X - 1000 : N = N + 1 : RESUME\n")
    # 5000, 4000, 3000, 2000 are out of the recording machine's reach (1500 mm from
    # (0, 0, 700)); 1000 is inside: three... four retries, then the move
    res, m, _, interp, _ = run("5 N = 0\n" + src)
    assert interp.variables["N"] == 4
    assert m.calls == [("jpos", (1000.0, 0.0, 1000.0, 5.0, -78.0), 2.0)]


def test_resume_line_and_a_trapped_language_error():
    src = "10 ON ERROR GOTO 100\n20 X = 1 / 0\n30 PRINT \"skipped\"\n40 PRINT \"here\"\n50 END\n100 RESUME 40\n"
    _, _, out, interp, _ = run(src)
    assert out == "here\n" and interp._err == (11, 20)


def test_an_error_inside_the_handler_ends_the_run():
    src = "10 ON ERROR GOTO 100\n20 X = 1 / 0\n30 END\n100 Y = Z\n110 RESUME NEXT\n"
    with pytest.raises(ProgramRuntimeError) as e:
        run(src)
    assert e.value.code == "UNDEFINED VARIABLE" and e.value.lineno == 100


def test_on_error_goto_0_in_the_handler_reports_the_original_error():
    src = "10 ON ERROR GOTO 100\n20 X = 1 / 0\n30 END\n100 ON ERROR GOTO 0\n"
    with pytest.raises(ProgramRuntimeError) as e:
        run(src)
    assert (e.value.code, e.value.lineno) == ("DIVISION BY ZERO", 20)


def test_an_error_ended_by_on_error_goto_0_is_a_problem_once_in_a_check():
    # trapped at 20, then the handler's ON ERROR GOTO 0 ends the check with it: one
    # problem, and no longer among the errors the program handled
    src = "10 ON ERROR GOTO 100\n20 X = 1 / 0\n30 END\n100 ON ERROR GOTO 0\n"
    res, _, _, interp, _ = run(src, collect_errors=True)
    assert [(p.code, p.lineno) for p in res.problems] == [("DIVISION BY ZERO", 20)]
    assert interp.trapped == []
    # trapped at 20 and RESUMEd, then trapped again at 30 and ended: 20 stays handled
    src = ("10 ON ERROR GOTO 100\n20 X = 1 / 0\n30 Y = 1 / 0\n40 END\n"
           "100 IF ERL = 30 THEN ON ERROR GOTO 0\n110 RESUME NEXT\n")
    res, _, _, interp, _ = run(src, collect_errors=True)
    assert [(p.code, p.lineno) for p in res.problems] == [("DIVISION BY ZERO", 30)]
    assert [(e.code, e.lineno) for e in interp.trapped] == [("DIVISION BY ZERO", 20)]


def test_on_error_goto_0_turns_trapping_off():
    src = "10 ON ERROR GOTO 100\n20 ON ERROR GOTO 0\n30 X = 1 / 0\n100 RESUME NEXT\n"
    with pytest.raises(ProgramRuntimeError) as e:
        run(src)
    assert e.value.lineno == 30


def test_resume_without_error():
    with pytest.raises(ProgramRuntimeError) as e:
        run("10 RESUME\n")
    assert str(e.value).startswith("?RESUME WITHOUT ERROR IN 10: no error is being handled")


def test_too_many_steps_is_not_trappable():
    with pytest.raises(ProgramRuntimeError) as e:
        run("10 ON ERROR GOTO 100\n20 GOTO 20\n100 RESUME NEXT\n", max_steps=50)
    assert e.value.code == "TOO MANY STEPS"


def test_handler_line_that_does_not_exist():
    res, *_ = run("10 ON ERROR GOTO 999\n", collect_errors=True)
    assert [str(p).split("\n")[0] for p in res.problems] == [
        "?UNDEFINED LINE IN 10: ON ERROR GOTO 999: there is no line 999"]


def test_check_mode_follows_the_handler_and_lists_no_problem():
    src = ("10 ON ERROR GOTO 100\n20 JPOS 5000 0 1000 5 -78 2\n30 JPOS 800 0 1000 5 -78 2\n"
           "40 END\n100 RESUME NEXT\n")
    res, m, _, interp, _ = run(src, collect_errors=True)
    assert res.ok and [e.lineno for e in interp.trapped] == [20]
    assert m.calls == [("jpos", (800.0, 0.0, 1000.0, 5.0, -78.0), 2.0)]


def test_a_machine_refusal_keeps_its_figures_for_the_handler():
    m = RecordingMachine(fail_on={"jpos": MotionRefused("too fast", kind="velocity",
                                                        min_time=2.5)})
    src = "10 ON ERROR GOTO 100\n20 JPOS 800 0 1000 5 -78 1\n30 END\n100 PRINT ERR : RESUME NEXT\n"
    _, _, out, interp, _ = run(src, m)
    assert out == "104\n" and interp.trapped[0].cause.min_time == 2.5


def test_err_and_erl_cannot_be_assigned():
    with pytest.raises(ProgramSyntaxError):
        parse_line("10 ERR = 1")


def test_every_runtime_code_has_a_number():
    assert set(ERROR_NUMBERS) == set(RUNTIME_CODES)
    assert len(set(ERROR_NUMBERS.values())) == len(ERROR_NUMBERS)


def test_a_trapping_loop_keeps_a_bounded_list_of_trapped_errors():
    """A handler that RESUMEs into the failing line forever must not grow memory: the
    interpreter keeps one trapped error per line and code (at most MAX_TRAPPED) and counts
    every trap (a run of programs/cell.rob without OMPL grew to 14 GB this way)."""
    from robolang.lang import Interpreter, parse
    from robolang.lang.interpreter import MAX_TRAPPED

    prog = parse("10 ON ERROR GOTO 100\n20 X = 1 / 0\n30 END\n100 RESUME\n", "t.rob")
    interp = Interpreter(prog, None, output=lambda s: None, max_steps=3000)
    try:
        interp.run()
    except Exception:
        pass
    assert interp.trapped_count > 900
    assert len(interp.trapped) == 1 <= MAX_TRAPPED
