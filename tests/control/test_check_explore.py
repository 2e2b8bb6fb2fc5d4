"""`robolang check` explores the control flow over unknown inputs (docs/language.md,
"Check mode"): both branches of an IF on DIN, WAITDI coming and timing out, ON ERROR
handlers entered from each WAITDI, loops on an input bounded, re-converging paths checked
once. The expected problems, paths and motion counts are worked out by hand from each
program (the comments say how); every target refused is 1500 mm out, beyond the IRB-6's
reach (docs/language.md, "Joint limits"), every other one well inside it."""

import json

import pytest

from robolang import cli

FAR = "1500 0 1000 5 -78 2"          # out of reach (the wrist centre 1435 mm out)


def check(tmp_path, capsys, text, *args):
    prog = tmp_path / "p.rob"
    prog.write_text(text)
    code = cli.main(["check", str(prog), "--no-cache", *args])
    out = capsys.readouterr()
    return code, out.out, out.err


def problem_lines(out):
    return [ln for ln in out.splitlines() if ln.startswith("?")]


def test_the_branch_the_inputs_do_not_take_is_checked(tmp_path, capsys):
    # without inputs DIN(1) reads 0 in a run, so the old check took the THEN branch only
    code, out, _ = check(tmp_path, capsys, f"""\
10 JPOS 800 0 1000 5 -78 2
20 IF DIN(1) = 0 THEN
30 JPOS 800 100 1000 5 -78 2
40 ELSE
50 JPOS {FAR}
60 ENDIF
70 END
""")
    assert code == 1
    assert problem_lines(out) == [
        "?OUT OF REACH IN 50 (when DIN(1) = 1 at line 20): the pose is out of reach: the "
        "wrist centre is 1435.3 mm from the shoulder axis, beyond the arm's reach (1120.0 mm)"]
    # line 10, then line 30 on the path DIN(1) = 0; line 50 refused on the other
    assert "p.rob: 1 problem; 2 motions passed the check on 2 paths; nothing moved" in out


def test_both_branches_of_an_if_din_else_are_refused_at_their_lines(tmp_path, capsys):
    code, out, _ = check(tmp_path, capsys, f"""\
10 IF DIN(1) = 1 THEN
20 JPOS {FAR}
30 ELSE
40 JPOS 1500 100 1000 5 -78 2
50 ENDIF
""")
    assert code == 1
    heads = [ln.split(":")[0] for ln in problem_lines(out)]
    assert heads == ["?OUT OF REACH IN 40 (when DIN(1) = 0 at line 10)",
                     "?OUT OF REACH IN 20 (when DIN(1) = 1 at line 10)"]


def test_a_waitdi_timeout_handler_is_checked_from_each_waitdi(tmp_path, capsys):
    # the old check timed out at line 20 (no input ever comes), whose handler ENDs; the
    # reject move at 110 is reached only when input 1 came and the WAITDI at 40 timed out
    code, out, _ = check(tmp_path, capsys, f"""\
10 ON ERROR GOTO 100
20 WAITDI 1, 1, 5
30 JPOS 800 0 1000 5 -78 2
40 WAITDI 2, 1, 5
50 END
100 IF ERL = 20 THEN END
110 JPOS {FAR}
120 END
""")
    assert code == 1
    heads = [ln.split(":")[0] for ln in problem_lines(out)]
    assert heads == ["?OUT OF REACH IN 110 (when input 1 = 1 at line 20, WAITDI timeout at "
                     "line 40)"]
    trapped = [ln.split(":")[1] for ln in out.splitlines() if ln.startswith("trapped")]
    assert trapped == [" ?TIMEOUT IN 20 (when WAITDI timeout at line 20)",
                       " ?TIMEOUT IN 40 (when input 1 = 1 at line 20, WAITDI timeout at line 40)"]
    # paths: timeout at 20; came at 20 and at 40; came at 20, timeout at 40
    assert "1 problem; 1 motion passed the check on 3 paths" in out


def test_a_while_on_din_ends_with_its_bound_reported(tmp_path, capsys):
    text = """\
10 X = 700
20 WHILE DIN(1) = 0
30 X = X + 10
40 JPOS X 0 1000 5 -78 1
50 WEND
60 JPOS 800 0 1000 5 -78 2
"""
    code, out, _ = check(tmp_path, capsys, text, "--max-rounds", "3")
    assert code == 1
    assert ("p.rob: the loop through line 20 on an unknown input was explored up to its 3rd "
            "round; later rounds were not checked") in out
    # three rounds of line 40 on the longest path (X = 710, 720, 730); the loop left after
    # 0, 1 and 2 rounds, each then checking line 60 (from a different pose): 6 motions
    assert ("p.rob: no problem in the part checked, but the check is incomplete; 6 motions "
            "passed the check on 4 paths; nothing moved") in out
    code, out, _ = check(tmp_path, capsys, text, "--json")
    doc = json.loads(out)
    assert doc["complete"] is False and doc["ok"] is False
    assert doc["explored"]["cuts"] == [
        {"kind": "rounds", "line": 20, "bound": 10, "count": 1,
         "text": "the loop through line 20 on an unknown input was explored up to its 10th "
                 "round; later rounds were not checked"}]
    assert doc["motions_checked"] == 20


def test_a_loop_that_waits_without_changing_anything_ends_when_its_state_repeats(
        tmp_path, capsys):
    # the old check read DIN(2) = 0 for ever and stopped after 200,000 statements
    code, out, _ = check(tmp_path, capsys, """\
10 WHILE DIN(2) = 0
20 WAIT 0.1
30 WEND
40 JPOS 800 0 1000 5 -78 2
""")
    assert (code, out) == (0, "p.rob: OK, 1 motion checked on 2 paths, nothing moved\n")


def test_paths_that_reconverge_are_checked_once(tmp_path, capsys):
    # on the path DIN(1) = 1 the motion of line 30 is refused, so the robot stays where
    # line 10 left it: at line 40 that path's state is the other's, and lines 50-70 are
    # not checked again — 4 motions pass (10, 50, 60, 70), not 7. Reading input 2 at line
    # 15 changes no state: it makes no path of its own
    code, out, _ = check(tmp_path, capsys, f"""\
10 JPOS 800 0 1000 5 -78 2
15 PRINT "input 2 is "; DIN(2)
20 IF DIN(1) = 1 THEN
30 JPOS {FAR}
40 ENDIF
50 JPOS 800 100 1000 5 -78 2
60 JPOS 800 0 1000 5 -78 2
70 JPOS 800 -100 1000 5 -78 2
""", "--json")
    doc = json.loads(out)
    assert [(p["line"], p["when"]) for p in doc["problems"]] == [
        (30, ["DIN(1) = 1 at line 20"])]
    assert doc["motions_checked"] == 4
    assert doc["explored"]["paths"] == 2 and doc["explored"]["merged"] == 1


@pytest.mark.parametrize("name, paths", [("conveyor", 4), ("error_recovery", 1)])
def test_the_course_programs_are_checked_fully(capsys, name, paths):
    code = cli.main(["check", f"programs/{name}.rob", "--no-cache", "--json"])
    doc = json.loads(capsys.readouterr().out)
    assert code == 0 and doc["complete"] and doc["problems"] == []
    assert doc["unreached_lines"] == []
    assert doc.get("explored", {"paths": 1})["paths"] == paths


def test_with_inputs_the_check_follows_that_schedule(capsys):
    code = cli.main(["check", "programs/conveyor.rob", "--no-cache", "--json", "--inputs",
                     "programs/conveyor.inputs"])
    doc = json.loads(capsys.readouterr().out)
    # two parts (6 motions each), the third times out, HOME: one path, as the run
    assert code == 0 and doc["motions_checked"] == 13 and "explored" not in doc


def test_an_error_ended_by_on_error_goto_0_is_listed_once(tmp_path, capsys):
    # the handler turns trapping off: the division at 20 ends the check as it ends the
    # run — a problem, not also "trapped by ON ERROR"
    code, out, _ = check(tmp_path, capsys, "10 ON ERROR GOTO 100\n20 X = 1 / 0\n30 END\n"
                                           "100 ON ERROR GOTO 0\n")
    assert code == 1
    assert out.splitlines() == ["?DIVISION BY ZERO IN 20: 1 / 0", "    20 X = 1 / 0",
                                "p.rob: 1 problem; 0 motions passed the check; nothing moved"]


def test_check_formats_no_statement_to_count_its_motions(tmp_path, capsys, monkeypatch):
    # the 2,000-motion bound is counted by the interpreter (Interpreter.motion_calls), not
    # by a trace that formatted each of the 3 × 50 statements run on the first path
    from robolang.lang import ast
    calls = []
    original = ast.format_stmt
    monkeypatch.setattr(ast, "format_stmt", lambda s: calls.append(s) or original(s))
    code, out, _ = check(tmp_path, capsys, "10 FOR I = 1 TO 50\n20 A = DIN(1)\n30 NEXT I\n")
    assert code == 0 and "p.rob: OK, 0 motions checked on 51 paths, nothing moved" in out
    assert calls == []


def test_the_interpreter_counts_the_motion_statements_it_sends():
    # JPOS, APPRO (a joint move) and HOME reach the machine; the refused JPOS counts too
    # (the check's bound is on motions computed, passed or refused); PRINT does not
    from robolang.lang import Interpreter, parse
    from tests.lang.recording import RecordingMachine
    interp = Interpreter(parse("10 JPOS 800 0 1000 5 -78 2\n20 APPRO 800 0 1000 5 -78 50 2\n"
                               f"30 JPOS 5000 0 1000 5 -78 2\n40 PRINT 1\n50 HOME 2\n", "p.rob"),
                         RecordingMachine(), output=lambda s: None, collect_errors=True)
    interp.run()
    assert interp.motion_calls == 4
