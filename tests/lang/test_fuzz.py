"""Property tests: random and mutated programs only ever raise robolang errors; canonical
formatting reparses to the same tree; evaluation agrees with Python on the same tree.
The token soup covers every statement form, the blocks, positions, arrays, ON ERROR and
SPEED included."""

import math
import os
from pathlib import Path

from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

from robolang.errors import RobolangError
from robolang.lang import Interpreter, format_line, parse, parse_line, tokenize
from tests.lang.recording import RecordingMachine
from tests.lang.timeless import ForkingMachine
from tests.lang.test_parser import THESIS

PROGRAMS = [THESIS] + [p.read_text() for p in
                       sorted((Path(__file__).parents[2] / "programs").glob("*.rob"))]

# ROBOLANG_FUZZ=N runs N examples per test (default 150 keeps the file fast)
N = int(os.environ.get("ROBOLANG_FUZZ", "150"))
FUZZ = settings(max_examples=N, deadline=None,
                suppress_health_check=[HealthCheck.too_slow])

WORDS = ["10", "20", "30", " ", " ", "  ", "\n", "JPOS", "JVIA", "CPOS", "CVIA", "CCIRC",
         "JANG", "HOME", "TACC", "WAIT", "GRIP", "OPEN", "CLOSE", "HERE", "IPRETRAJ",
         "QPRETRAJ", "STOP", "END", "IF", "THEN", "GOTO", "GOSUB", "RETURN", "FOR", "TO",
         "STEP", "NEXT", "PRINT", "LET", "REM", "X", "Y", "A$", "I", "=", "<>", "<", "+",
         "-", "*", "/", "^", "(", ")", ",", ";", ":", "'", '"', "1", "0", "2.5", "-78.21",
         "SIN", "SQR", "ATN2", "AND", "NOT", "?", "1E400", "#", "\t", "1E308", "1E-400",
         "INT(", "EXP(", "(" * 120, ")" * 120, "-" * 120, "+1" * 120, "NOT " * 60,
         "IF 1 THEN " * 30,
         # the structured, position, array, error and speed forms (docs/language.md)
         "ELSE", "ENDIF", "WHILE", "WEND", "DIM", "ON", "ERROR", "RESUME", "SPEED", "ZONE",
         "ZONE 50",
         "APPRO", "DEPART", "POS(", "OFFSET(", "RELTOOL(", "DIN(", "JHERE", "P1", "P",
         ".X", ".T5", ".Q1", "A(", "P(1)", "ERR", "ERL", "IF X THEN", "WHILE I < 3",
         "ON ERROR GOTO 10", "RESUME NEXT", "DIM A(3)", "P1 = POS(800, 0, 1000, 5, -78)",
         "JPOS P1", "A(2) = P1", "P1.Y = 5", "IF 1 THEN X = 1 ELSE X = 2",
         "WHILE 1 : " * 20, "ELSE IF 1 THEN " * 20, "FOR I = 1 TO 3", "I = HERE",
         "NEXT I", "I = POS(1, 2, 3, 4, 5)", "DOUT 1, 1", "WAITDI 1, 1, 1", "TOOL 0 0 50",
         "BASE 0 0 0 0", "APPRO P1, 10", "DEPART 10",
         # the rest of the structured language's forms, and check mode's unknown inputs
         "JPOS P1, 2", "CCIRC P1 P(1) 3", "J1 = JHERE", "JANG J1 2", "PRINT P1",
         "ON ERROR GOTO 0", "RESUME", "RESUME 20", "IF DIN(1) = 1 THEN",
         "WHILE DIN(2) = 0", "WAITDI 2, 0", "SPEED 50", "JPOS 800 0 1000 5 -78",
         "IF DIN(3) THEN 10 ELSE 20", "X = DIN(1) + DIN(2)", "HERE X Y",
         # the cell, AVOID and ROBOT (docs/language.md, *Scene and collisions*, *Robots*)
         "BOX", "BOX W 800 0 500 100 100 100", "BOX W 1 2 3 4 5 6 45", "CYLINDER",
         "CYLINDER C 0 700 500 50 1000", "SPHERE", "SPHERE S 600 -400 300 50", "REMOVE",
         "REMOVE W", "CLEARANCE", "CLEARANCE 20", "FLOOR", "FLOOR OFF", "FLOOR ON", "AVOID",
         "JPOS P1 AVOID", "JPOS 800 0 1000 5 -78 2 AVOID", "ROBOT", 'ROBOT "UR5"',
         'ROBOT "NOSUCH"', "ZONE 0", "ZONE -1"]

#: the limits, spelled out (tests/lang/test_limits.py has their exact messages)
EDGES = ["10 PRINT 1E400", "10 PRINT -1E400", "10 PRINT INT(1E400)", "10 PRINT 1E300*1E300",
         "10 PRINT " + "(" * 5000 + "1" + ")" * 5000, "10 PRINT " + "(" * 4000 + "1",
         "10 PRINT " + "-" * 5000 + "1", "10 PRINT " + "9" * 1_000_000,
         "10 PRINT " + "+".join(["1"] * 500_000), "10 X = 1E308 : Y = X * X : PRINT Y"]


def run_safely(text):
    """Parse and run — as a run, as a check, and as a check exploring the inputs; only
    robolang errors may escape."""
    try:
        prog = parse(text, "fuzz.rob")
    except RobolangError:
        return
    out = []
    for collect, explore in ((False, False), (True, False), (True, True)):
        # trace: every statement is formatted, as `robolang run` does
        interp = Interpreter(prog, ForkingMachine(), output=out.append, max_steps=300,
                             collect_errors=collect, max_gosub=50,
                             trace=(lambda e: str(e)) if collect else None,
                             explore=explore, max_rounds=3)
        try:
            interp.run()
        except RobolangError:
            pass


@FUZZ
@given(st.lists(st.sampled_from(WORDS), max_size=40))
def test_random_token_soup(words):
    text = " ".join(words)
    run_safely(text)
    spans = tokenize(text)
    assert all(text[s.start:s.end] == s.text for s in spans)


def test_edges_are_robolang_errors_only():
    for text in EDGES:
        run_safely(text)
        tokenize(text)


@FUZZ
@given(st.text(alphabet=st.characters(codec="utf-8", exclude_categories=["Cs"]),
               max_size=80))
@example("10 PRINT " + "-" * 300 + "1")
@example("10 PRINT " + "SIN(" * 250 + "1" + ")" * 250)
def test_random_characters(text):
    run_safely(text)
    tokenize(text)


@st.composite
def mutated(draw):
    text = draw(st.sampled_from(PROGRAMS))
    for _ in range(draw(st.integers(1, 4))):
        if not text:
            break
        i = draw(st.integers(0, len(text) - 1))
        kind = draw(st.sampled_from(["delete", "insert", "replace", "dup"]))
        if kind == "delete":
            text = text[:i] + text[i + 1:]
        elif kind == "insert":
            text = text[:i] + draw(st.sampled_from(WORDS)) + text[i:]
        elif kind == "replace":
            text = text[:i] + draw(st.sampled_from(WORDS)) + text[i + 1:]
        else:
            j = min(len(text), i + draw(st.integers(1, 30)))
            text = text[:j] + text[i:j] + text[j:]
    return text


@FUZZ
@given(mutated())
def test_mutated_programs(text):
    run_safely(text)


@FUZZ
@given(mutated())
def test_canonical_format_reparses_to_same_line(text):
    for raw in text.split("\n"):
        try:
            line = parse_line(raw)
        except RobolangError:
            continue
        again = parse_line(format_line(line))
        assert again == line, format_line(line)


# -- expressions: robolang evaluation == Python evaluation of the same tree -------------

# (robolang text, the same text in Python syntax: ^ -> **, numbers as floats)
leaf = st.one_of(st.integers(0, 50).map(lambda i: (str(i), f"{i}.0")),
                 st.sampled_from(["0.5", "2.25", "1E2", ".5", "X", "Y"]).map(
                     lambda s: (s, s)))


def combine(children):
    binary = st.tuples(children, st.sampled_from(["+", "-", "*", "/", "^"]), children,
                       st.sampled_from([" ", ""])).map(
        lambda t: (f"{t[0][0]}{t[3]}{t[1]}{t[3]}{t[2][0]}",
                   f"{t[0][1]} {'**' if t[1] == '^' else t[1]} {t[2][1]}"))
    unary = children.map(lambda c: (f"-{c[0]}", f"-{c[1]}"))
    paren = children.map(lambda c: (f"({c[0]})", f"({c[1]})"))
    return st.one_of(binary, unary, paren)


exprs = st.recursive(leaf, combine, max_leaves=8)


def py_eval(src):
    # Python's precedence for + - * / ** and unary minus is robolang's (docs/language.md)
    return eval(src, {"__builtins__": {}}, {"X": 3.0, "Y": -1.5})


@settings(max_examples=2 * N, deadline=None)
@given(exprs)
def test_expression_value_matches_python(pair):
    text, _ = pair
    line = parse_line(f"Z = {text}")
    # an independent evaluation of the parsed tree with Python operators
    expected = _py_tree(line.stmts[0].expr)
    assume(expected is not None)
    interp = Interpreter(parse(f"10 X = 3 : Y = -1.5\n20 Z = {text}\n"), RecordingMachine())
    interp.run()
    got = interp.variables["Z"]
    assert math.isclose(got, expected, rel_tol=1e-12, abs_tol=1e-12)


def _py_tree(e):
    """Evaluate a parsed tree with Python semantics; None where robolang must refuse."""
    from robolang.lang import ast
    try:
        if isinstance(e, ast.Num):
            return e.value
        if isinstance(e, ast.Var):
            return {"X": 3.0, "Y": -1.5}[e.name]
        if isinstance(e, ast.Paren):
            return _py_tree(e.expr)
        if isinstance(e, ast.UnOp):
            v = _py_tree(e.operand)
            return None if v is None else -v
        a, b = _py_tree(e.left), _py_tree(e.right)
        if a is None or b is None:
            return None
        r = {"+": lambda: a + b, "-": lambda: a - b, "*": lambda: a * b,
             "/": lambda: a / b, "^": lambda: a ** b}[e.op]()
        if isinstance(r, complex) or not math.isfinite(r):
            return None
        return float(r)
    except (ZeroDivisionError, OverflowError):
        return None


@settings(max_examples=N, deadline=None)
@given(exprs)
def test_spaced_expressions_parse_like_python(pair):
    """The parser's precedence and associativity agree with Python's for + - * / ** and
    unary minus: the parsed tree evaluates like Python evaluates the same text."""
    text, py = pair
    line = parse_line(f"Z = {text}")
    mine = _py_tree(line.stmts[0].expr)
    try:
        ref = py_eval(py)
    except (ZeroDivisionError, OverflowError):
        ref = None
    if isinstance(ref, complex) or (isinstance(ref, float) and not math.isfinite(ref)):
        ref = None
    assume(mine is not None and ref is not None)    # an error either way: not this test's
    assert math.isclose(mine, ref, rel_tol=1e-9, abs_tol=1e-9)
