"""Block IF / ELSE / ENDIF, one-line IF ... THEN ... ELSE, WHILE / WEND (docs/language.md,
*Blocks*): what runs, nesting, GOTO out of blocks, and unbalanced blocks refused before
anything moves with both lines named. Expected outputs are worked out by hand."""

import pytest

from robolang.lang import Interpreter, format_line, parse, parse_line
from robolang.lang.errors import ProgramSyntaxError
from tests.lang.recording import RecordingMachine


def run(src, **kw):
    m = RecordingMachine()
    out, trace = [], []
    interp = Interpreter(parse(src, "p.rob"), m, output=out.append,
                         trace=lambda e: trace.append(str(e)), **kw)
    res = interp.run()
    return res, m, "".join(out), trace


def test_block_if_takes_one_branch():
    src = ("10 FOR I = 1 TO 3\n20 IF I = 2 THEN\n30 PRINT \"two\"\n40 ELSE\n"
           "50 PRINT \"not two\"; I\n60 ENDIF\n70 NEXT I\n")
    _, _, out, _ = run(src)
    assert out == "not two1\ntwo\nnot two3\n"


def test_block_if_without_else_and_nested_blocks():
    src = """10 I = 0 : N = 0
20 WHILE I < 4
30 IF I > 0 THEN
40 IF I = 2 THEN
50 N = N + 10
60 ELSE
70 N = N + 1
80 ENDIF
90 ENDIF
100 I = I + 1
110 WEND
120 PRINT N; " "; I
"""
    # I = 0: nothing; 1: +1; 2: +10; 3: +1  -> N = 12, I = 4
    _, _, out, _ = run(src)
    assert out == "12 4\n"


def test_while_false_at_first_skips_the_body_and_traces_the_outcome():
    res, _, out, trace = run("10 WHILE 0\n20 PRINT \"never\"\n30 WEND\n40 PRINT \"after\"\n")
    assert out == "after\n" and res.status == "end"
    assert trace[:2] == ["10 stmt WHILE 0 (false)", "40 stmt PRINT \"after\""]


def test_while_on_one_line_and_motions_inside():
    src = "10 K = 0 : WHILE K < 3 : JPOS 800 0 1000 + 10 * K 5 -78 1 : K = K + 1 : WEND\n"
    _, m, _, _ = run(src)
    zs = [c[1][2] for c in m.calls if c[0] == "jpos"]
    assert zs == [1000.0, 1010.0, 1020.0]


def test_goto_out_of_a_while_leaves_it():
    src = "10 I = 0\n20 WHILE 1\n30 I = I + 1\n40 IF I = 5 THEN 70\n50 WEND\n60 PRINT \"no\"\n70 PRINT I\n"
    _, _, out, _ = run(src)
    assert out == "5\n"


@pytest.mark.parametrize("x, want", [(1, "a\n"), (0, "b\n")])
def test_one_line_if_then_else(x, want):
    _, _, out, _ = run(f'10 X = {x}\n20 IF X THEN PRINT "a" ELSE PRINT "b"\n')
    assert out == want


@pytest.mark.parametrize("x, want", [(1, "t\n"), (0, "e\n")])
def test_if_then_line_else_line(x, want):
    src = f'10 X = {x}\n20 IF X THEN 40 ELSE 50\n30 END\n40 PRINT "t" : END\n50 PRINT "e"\n'
    _, _, out, _ = run(src)
    assert out == want


@pytest.mark.parametrize("a, b, want", [(1, 1, "x"), (1, 0, "y"), (0, 1, "z"), (0, 0, "z")])
def test_else_binds_to_the_nearest_if(a, b, want):
    src = (f'10 A = {a} : B = {b} : W$ = "z"\n'
           f'20 IF A THEN IF B THEN W$ = "x" ELSE W$ = "y"\n30 PRINT W$\n')
    _, _, out, _ = run(src)
    assert out == want + "\n"


def test_else_branch_statements_after_colon_belong_to_it():
    _, _, out, _ = run('10 IF 0 THEN PRINT 1 : PRINT 2 ELSE PRINT 3 : PRINT 4\n20 PRINT 5\n')
    assert out == "3\n4\n5\n"
    _, _, out, _ = run('10 IF 1 THEN PRINT 1 : PRINT 2 ELSE PRINT 3 : PRINT 4\n20 PRINT 5\n')
    assert out == "1\n2\n5\n"


@pytest.mark.parametrize("text", [
    "10 IF X > 1 THEN", "10 IF X THEN PRINT 1 ELSE PRINT 2", "10 IF X THEN 100 ELSE GOTO 200",
    "10 WHILE I < 3 : I = I + 1 : WEND", "10 ELSE", "10 ENDIF", "10 WEND",
    "10 IF A THEN IF B THEN X = 1 ELSE X = 2"])
def test_canonical_text_reparses(text):
    line = parse_line(text)
    assert format_line(line) == text
    assert parse_line(format_line(line)) == line


UNBALANCED = [
    ("10 WHILE X < 3\n20 IF X THEN\n30 WEND\n40 ENDIF\n",
     "p.rob:3:4: syntax error: WEND in line 30 does not close the IF of line 20; end that "
     "block with ENDIF first"),
    ("10 X = 1\n20 WEND\n", "p.rob:2:4: syntax error: WEND in line 20 has no open WHILE to close"),
    ("10 IF X THEN\n20 ELSE\n30 ELSE\n40 ENDIF\n",
     "p.rob:3:4: syntax error: a second ELSE in line 30 for the IF of line 10 (its ELSE is "
     "in line 20)"),
    ("10 WHILE 1\n20 PRINT 1\n30 END\n",
     "p.rob:1:4: syntax error: the WHILE of line 10 has no WEND (the program ends at line 30)"),
    ("10 IF X THEN\n20 WHILE 1\n30 ELSE\n",
     "p.rob:3:4: syntax error: ELSE in line 30 is inside the WHILE of line 20; end the loop "
     "with WEND first"),
    ("10 ENDIF\n", "p.rob:1:4: syntax error: ENDIF in line 10 has no open IF ... THEN block "
                   "to close"),
]


@pytest.mark.parametrize("src, first", UNBALANCED)
def test_unbalanced_blocks_are_refused_naming_the_lines(src, first):
    with pytest.raises(ProgramSyntaxError) as e:
        parse(src, "p.rob")
    assert str(e.value).split("\n")[0] == first


def test_unbalanced_program_built_in_the_repl_refuses_to_run_before_any_motion():
    from robolang.lang import Program
    prog = Program()
    for t in ("10 JPOS 800 0 1000 5 -78 2", "20 WHILE 1", "30 PRINT 1"):
        prog.enter(t)
    m = RecordingMachine()
    with pytest.raises(ProgramSyntaxError) as e:
        Interpreter(prog, m).run()
    assert "the WHILE of line 20 has no WEND" in str(e.value)
    assert m.calls == []                              # nothing moved


def test_block_words_inside_a_one_line_if_are_refused():
    with pytest.raises(ProgramSyntaxError) as e:
        parse_line("10 IF X THEN PRINT 1 : WEND")
    assert "WEND cannot be part of a one-line IF" in str(e.value)


def test_immediate_line_with_a_whole_loop():
    interp = Interpreter(parse(""), RecordingMachine(), output=(out := []).append)
    interp.execute("I = 0 : WHILE I < 3 : PRINT I; : I = I + 1 : WEND")
    assert "".join(out) == "012"
    with pytest.raises(ProgramSyntaxError):
        interp.execute("WHILE 1 : PRINT 1")


def test_renum_rewrites_else_targets():
    prog = parse("5 IF X THEN 7 ELSE 9\n7 PRINT 1\n9 PRINT 2\n")
    prog.renum(100, 10)
    assert prog.list() == "100 IF X THEN 110 ELSE GOTO 120\n110 PRINT 1\n120 PRINT 2"
