"""Parser: every statement, case, comments, numbering, the argument-sign rule, precedence."""

import pytest

from robolang.errors import ProgramError
from robolang.lang import ast, format_line, parse, parse_line, tokenize
from robolang.lang.ast import BinOp, Num, Paren, UnOp, Var
from robolang.lang.errors import ProgramSyntaxError, ProgramSyntaxErrors

THESIS = """\
10 IPRETRAJ
20 JVIA 928.58 0.00 1122.93 5.97 -78.21 2.0
30 JPOS 794.20 4.76 718.94 5.97 -78.21 3.0
40 CVIA 879.46 -165.49 1381.27 5.11 -77.89 1.0
50 CPOS 594.14 554.94 1160.23 5.20 -77.73 4.0
60 QPRETRAJ
70 STOP
"""


def n(v):
    return Num(float(v), str(v))


def one(text):
    line = parse_line(text)
    assert len(line.stmts) == 1, line.stmts
    return line.stmts[0]


def values(stmt):
    """Motion arguments as plain numbers (evaluating + - * and unary signs)."""
    def ev(e):
        if isinstance(e, Num):
            return e.value
        if isinstance(e, Paren):
            return ev(e.expr)
        if isinstance(e, UnOp):
            return -ev(e.operand) if e.op == "-" else ev(e.operand)
        if isinstance(e, BinOp):
            a, b = ev(e.left), ev(e.right)
            return {"+": a + b, "-": a - b, "*": a * b, "/": a / b}[e.op]
        raise AssertionError(e)
    return [ev(a) for a in stmt.args]


def test_thesis_example_parses_unchanged():
    prog = parse(THESIS, "thesis.rob")
    assert prog.numbers == (10, 20, 30, 40, 50, 60, 70)
    ops = [ln.stmts[0].op for ln in prog.lines]
    assert ops == ["IPRETRAJ", "JVIA", "JPOS", "CVIA", "CPOS", "QPRETRAJ", "STOP"]
    assert values(prog.get(40).stmts[0]) == [879.46, -165.49, 1381.27, 5.11, -77.89, 1.0]
    # LIST gives back the text exactly (numbers as written: 0.00, 2.0)
    assert prog.text() == THESIS


@pytest.mark.parametrize("text, expected", [
    ("JPOS 800 -5 1 2 3 4", [800, -5, 1, 2, 3, 4]),        # sign after a space: new value
    ("JPOS 800 - 5 1 2 3 4 5", [795, 1, 2, 3, 4, 5]),      # spaced minus: subtraction
    ("JPOS 800-5 1 2 3 4 5", [795, 1, 2, 3, 4, 5]),        # no spaces: subtraction
    ("JPOS 800- 5 1 2 3 4 5", [795, 1, 2, 3, 4, 5]),       # space after only: subtraction
    ("JPOS 800, -5, 1, 2, 3, 4", [800, -5, 1, 2, 3, 4]),   # commas
    ("JPOS 800,-5,1,2,3,4", [800, -5, 1, 2, 3, 4]),
    ("JPOS 800 +5 1 2 3 4", [800, 5, 1, 2, 3, 4]),
    ("JPOS 2 * -5 1 2 3 4 5", [-10, 1, 2, 3, 4, 5]),       # sign after an operator
    ("JPOS (800 -5) 1 2 3 4 5", [795, 1, 2, 3, 4, 5]),     # inside parentheses: binary
    ("JPOS -1 -2 -3 -4 -5 -6", [-1, -2, -3, -4, -5, -6]),
    ("JPOS 1 --2 3 4 5 6", [1, 2, 3, 4, 5, 6]),
    ("JPOS 1 (2) 3 4 5 6", [1, 2, 3, 4, 5, 6]),
])
def test_argument_sign_rule(text, expected):
    assert values(one(text)) == expected


def test_sign_rule_only_in_argument_lists():
    # outside motion arguments a spaced or unspaced minus is always subtraction
    assert one("X = A -5") == ast.Let("X", BinOp("-", Var("A"), n(5)))
    assert one("PRINT A -5").items == (BinOp("-", Var("A"), n(5)),)
    assert one("FOR I = 10 TO 1 STEP -1").step == UnOp("-", n(1))
    # after THEN the rule applies again to a motion
    s = one("IF A THEN JPOS 1 -2 3 4 5 6")
    assert values(s.body[0]) == [1, -2, 3, 4, 5, 6]


def test_keywords_case_insensitive_and_names_upper():
    a = parse_line("10 jpos x 2 3 4 5 6 : Print sin(30); a$ : goto 10")
    b = parse_line("10 JPOS X 2 3 4 5 6 : PRINT SIN(30); A$ : GOTO 10")
    assert a == b
    assert format_line(a) == "10 JPOS X 2 3 4 5 6 : PRINT SIN(30); A$ : GOTO 10"


def test_keyword_prefix_is_a_name():
    assert one("PRINTER = 1") == ast.Let("PRINTER", n(1))
    assert one("REMARK = 2") == ast.Let("REMARK", n(2))
    assert one("JPOSX = 3") == ast.Let("JPOSX", n(3))


def test_comments():
    line = parse_line("10 REM a comment: GOTO 20")
    assert line.stmts == (ast.Rem(" a comment: GOTO 20"),)
    line = parse_line("20 JPOS 1 2 3 4 5 6 ' to the table")
    assert line.comment == "' to the table" and len(line.stmts) == 1
    assert parse_line("30 ' only a comment").stmts == ()
    assert one("PRINT \"it's\"") == ast.Print((ast.Str("it's"),))
    assert one('PRINT "say ""hi"""') == ast.Print((ast.Str('say "hi"'),))


def test_every_statement():
    assert one("LET X = 1") == ast.Let("X", n(1))
    assert one("X = 1") == ast.Let("X", n(1))
    assert one("PRINT").items == ()
    assert one('PRINT "A"; X, Y;').items == (ast.Str("A"), ";", Var("X"), ",", Var("Y"), ";")
    assert one("? X") == ast.Print((Var("X"),))
    assert one("GOTO 100") == ast.Goto(100)
    assert one("GOSUB 200") == ast.Gosub(200)
    assert one("RETURN") == ast.Simple("RETURN")
    assert one("IF X THEN 50") == ast.If(Var("X"), target=50)
    assert one("IF X GOTO 50") == ast.If(Var("X"), target=50)
    assert one("IF X THEN Y = 1 : GOTO 5") == ast.If(Var("X"), body=(ast.Let("Y", n(1)),
                                                                     ast.Goto(5)))
    assert one("FOR I = 1 TO 10") == ast.For("I", n(1), n(10))
    assert one("FOR I = 1 TO 10 STEP 2").step == n(2)
    assert one("NEXT") == ast.Next()
    assert one("NEXT I, J") == ast.Next(("I", "J"))
    for op in ("END", "STOP", "IPRETRAJ", "QPRETRAJ"):
        assert one(op) == ast.Simple(op)
    for op in ("JPOS", "JVIA", "CPOS", "CVIA", "JANG"):
        assert one(f"{op} 1 2 3 4 5 6") == ast.Motion(op, tuple(n(k) for k in range(1, 7)))
    assert len(one("CCIRC 1 2 3 4 5 6 7 8 9 10 11").args) == 11
    assert one("HOME") == ast.Motion("HOME", ())
    assert one("HOME 3") == ast.Motion("HOME", (n(3),))
    assert one("TACC 0.2") == ast.Motion("TACC", (n("0.2"),))
    assert one("WAIT 1.5") == ast.Motion("WAIT", (n("1.5"),))
    assert one("GRIP OPEN") == ast.Grip(False)
    assert one("GRIP CLOSE") == ast.Grip(True)
    assert one("HERE X Y Z A B") == ast.Here(("X", "Y", "Z", "A", "B"))
    assert one("HERE X, Y") == ast.Here(("X", "Y"))


def test_several_statements_and_if_takes_rest_of_line():
    line = parse_line("10 A = 1 : B = 2 : IF A THEN C = 3 : D = 4")
    assert len(line.stmts) == 3
    assert len(line.stmts[2].body) == 2


@pytest.mark.parametrize("text, tree", [
    ("1 + 2 * 3", BinOp("+", n(1), BinOp("*", n(2), n(3)))),
    ("1 - 2 - 3", BinOp("-", BinOp("-", n(1), n(2)), n(3))),
    ("2 ^ 3 ^ 2", BinOp("^", n(2), BinOp("^", n(3), n(2)))),
    ("-2 ^ 2", UnOp("-", BinOp("^", n(2), n(2)))),
    ("2 ^ -1", BinOp("^", n(2), UnOp("-", n(1)))),
    ("-2 * 3", BinOp("*", UnOp("-", n(2)), n(3))),
    ("(1 + 2) * 3", BinOp("*", Paren(BinOp("+", n(1), n(2))), n(3))),
    ("1 < 2 AND 3 > 2 OR 0", BinOp("OR", BinOp("AND", BinOp("<", n(1), n(2)),
                                                 BinOp(">", n(3), n(2))), n(0))),
    ("NOT 1 = 2", UnOp("NOT", BinOp("=", n(1), n(2)))),
    ("1 + 2 <> 3", BinOp("<>", BinOp("+", n(1), n(2)), n(3))),
    ("SIN(30) * 2", BinOp("*", ast.Call("SIN", (n(30),)), n(2))),
    ("ATN2(1, 2)", ast.Call("ATN2", (n(1), n(2)))),
])
def test_precedence(text, tree):
    assert one("X = " + text).expr == tree


def test_numbers():
    assert one("X = 1E3").expr.value == 1000.0
    assert one("X = .5").expr.value == 0.5
    assert one("X = 2.").expr.value == 2.0
    assert one("X = 1.5e-2").expr.value == 0.015


def test_unnumbered_file_numbered_by_ten():
    prog = parse("IPRETRAJ\n\nJPOS 1 2 3 4 5 6\n' a comment\nSTOP\n")
    assert prog.numbers == (10, 20, 30, 40)
    assert prog.get(30).stmts == () and prog.get(30).comment == "' a comment"


def test_numbered_lines_sorted_and_file_comments():
    prog = parse("' header\n30 STOP\n10 X = 1\n\n20 PRINT X\n")
    assert prog.numbers == (10, 20, 30)
    assert prog.get(10).file_line == 3


def test_duplicate_line_number():
    with pytest.raises(ProgramSyntaxError) as e:
        parse("10 X = 1\n20 Y = 2\n10 Z = 3\n", "d.rob")
    assert str(e.value).startswith("d.rob:3:1: syntax error: line number 10 is used twice "
                                   "(first on line 1)")


def test_mixed_numbering_is_an_error():
    with pytest.raises(ProgramSyntaxError, match="no line number"):
        parse("10 X = 1\nY = 2\n")


def test_all_syntax_errors_of_a_file_are_reported():
    with pytest.raises(ProgramSyntaxErrors) as e:
        parse("10 JPOS 1 2\n20 PRINT (\n30 GOTO\n", "m.rob")
    assert [x.line for x in e.value.errors] == [1, 2, 3]
    assert e.value.text.endswith("3 syntax errors")
    assert isinstance(e.value, ProgramError)


def test_line_number_only_means_delete():
    line = parse_line("30")
    assert line.number == 30 and line.stmts == () and line.comment is None


def test_tokenize_for_highlighting():
    spans = tokenize('10 jpos x -5 3 4 5 6 \' c\n20 PRINT "a" @')
    kinds = [(s.kind, s.text) for s in spans]
    assert kinds[:4] == [("lineno", "10"), ("keyword", "jpos"), ("name", "x"),
                         ("operator", "-")]
    assert ("comment", "' c") in kinds
    assert kinds[-1] == ("error", "@")
    text = '10 jpos x -5 3 4 5 6 \' c\n20 PRINT "a" @'
    for s in spans:
        assert text[s.start:s.end] == s.text
    assert tokenize('PRINT "unclosed')[-1].kind == "error"


def test_the_parser_does_not_import_the_program_module():
    """One direction only: program.py builds on parser.py, never the other way round
    (not even inside a function), so the two modules have no import cycle."""
    import ast as pyast
    from pathlib import Path
    import robolang.lang.parser as parser_mod
    tree = pyast.parse(Path(parser_mod.__file__).read_text(encoding="utf-8"))
    imported = {node.module for node in pyast.walk(tree) if isinstance(node, pyast.ImportFrom)}
    assert "program" not in imported and "robolang.lang.program" not in imported


def test_zone_statement_parses_like_tacc():
    from robolang.lang import parse
    prog = parse("10 ZONE 50\n20 zone 2*10 : ZONE 0\n")
    assert prog.get(10).stmts[0] == ast.Motion("ZONE", (n("50"),))
    assert prog.get(20).stmts[0].op == "ZONE" and prog.get(20).stmts[1].op == "ZONE"
    assert "ZONE 50" in prog.list()
