"""Positions, components, arrays (docs/language.md, *Positions*, *Arrays*). Expected values
are worked out by hand from the program text."""

import pytest

from robolang.lang import Interpreter, parse, parse_line
from robolang.lang.errors import ProgramRuntimeError, ProgramSyntaxError
from robolang.lang.values import Position
from tests.lang.recording import HOME, RecordingMachine


def run(src, machine=None, **kw):
    m = machine or RecordingMachine()
    out = []
    interp = Interpreter(parse(src, "p.rob"), m, output=out.append, **kw)
    res = interp.run()
    return res, m, "".join(out), interp


def error(src, machine=None):
    with pytest.raises(ProgramRuntimeError) as e:
        run(src, machine)
    return e.value


def test_pos_components_and_print():
    src = ("10 P1 = POS(800, 0, 1000, 5, -78)\n20 P1.Y = 150 : P1.T5 = P1.T5 + 8\n"
           "30 PRINT P1 : PRINT P1.X + P1.Y; \" \"; P1.T4\n")
    _, _, out, interp = run(src)
    assert out == "800 150 1000 5 -70\n950 5\n"
    assert interp.variables["P1"] == Position((800.0, 150.0, 1000.0, 5.0, -70.0))


@pytest.mark.parametrize("stmt", ["JPOS P1 2", "JPOS P1, 2", "JPOS (P1) 2"])
def test_motion_takes_a_position_for_its_five_values(stmt):
    _, m, _, _ = run(f"10 P1 = POS(800, 0, 1000, 5, -78)\n20 {stmt}\n")
    assert m.calls == [("jpos", (800.0, 0.0, 1000.0, 5.0, -78.0), 2.0)]


def test_every_motion_statement_takes_positions():
    src = ("10 A = POS(800, 0, 1000, 5, -78) : B = POS(850, 50, 1000, 5, -78)\n"
           "20 JVIA A 1 : JPOS B 1 : CVIA A 1 : CPOS B 1 : CCIRC A B 2\n"
           "30 J = JHERE : JANG J 2\n")
    _, m, _, _ = run(src)
    a, b = (800.0, 0.0, 1000.0, 5.0, -78.0), (850.0, 50.0, 1000.0, 5.0, -78.0)
    assert m.calls[:5] == [("jvia", a, 1.0), ("jpos", b, 1.0), ("cvia", a, 1.0),
                           ("cpos", b, 1.0), ("ccirc", a, b, 2.0)]
    assert m.calls[-1][0] == "jang" and m.calls[-1][2] == 2.0


def test_here_as_a_value_and_the_old_here_statement():
    src = "10 P = HERE\n20 HERE X Y Z A B\n30 PRINT P : PRINT X; Y; Z; A; B\n"
    _, _, out, _ = run(src)
    x, y, z, a, b = HOME   # the recording machine starts at HOME
    assert out == "700 0 1000 5 -78\n700010005-78\n"
    assert (x, y, z, a, b) == (700.0, 0.0, 1000.0, 5.0, -78.0)


def test_offset_moves_in_the_base_frame():
    _, _, out, _ = run("10 P = OFFSET(POS(800, 0, 1000, 5, -78), 10, -20, 30)\n20 PRINT P\n")
    assert out == "810 -20 1030 5 -78\n"


def test_position_comparison():
    src = ("10 A = POS(1, 2, 3, 4, 5) : B = POS(1, 2, 3, 4, 5)\n"
           "20 PRINT A = B; A <> B : B.Z = 0 : PRINT A = B\n")
    assert run(src)[2] == "10\n0\n"


@pytest.mark.parametrize("src, detail", [
    ("10 P = POS(1, 2, 3, 4, 5)\n20 X = P + 1\n",
     "'+' between a position and a number; OFFSET(P, dx, dy, dz) moves a position"),
    ("10 P = POS(1, 2, 3, 4, 5)\n20 X = SIN(P)\n", "SIN needs numbers, got a position"),
    ("10 P = POS(1, 2, 3, 4, 5)\n20 IF P THEN 10\n",
     "IF needs a number or a comparison, got a position"),
    ("10 X = 5\n20 PRINT X.Y\n", "X.Y: X holds a number, not a position"),
    ("10 X = 5\n20 X.Y = 1\n", "X.Y: X holds a number, not a position"),
    ("10 P = POS(1, 2, 3, 4, 5)\n20 PRINT P.Q1\n",
     "P.Q1: P is a position, whose components are X Y Z T4 T5"),
    ("10 P = POS(800, 0, 1000, 5, -78)\n20 JANG P 2\n",
     "JANG argument 1 is a position; JANG takes a joint position"),
    ("10 J = JHERE\n20 JPOS J 2\n", "JPOS argument 1 is a joint position; JPOS takes a position"),
    ("10 P = POS(800, 0, 1000, 5, -78)\n20 JPOS 800 P 2\n",
     "JPOS takes x y z t4 t5 [t], a position standing for each target's five values; got 2 numbers and 1 position"),
    ("10 P = POS(1, 2, 3, 4, 5)\n20 P$ = P\n", "P$ holds a string, got a position"),
])
def test_type_mismatch(src, detail):
    err = error(src)
    assert err.code == "TYPE MISMATCH" and err.lineno == 20 and err.detail == detail
    assert str(err).startswith("?TYPE MISMATCH IN 20: ")


def test_arrays_of_numbers_and_positions():
    src = ("10 DIM W(3), P(3), N$(1)\n20 FOR I = 0 TO 3 : W(I) = I * I : "
           "P(I) = POS(700 + 50 * I, 0, 900, 0, -85) : NEXT I\n"
           "30 P(2).Z = 950 : PRINT W(3); \" \"; W(0); \" \"; P(2); \" [\"; N$(1); \"]\"\n"
           "40 JPOS P(2) 1\n")
    _, m, out, _ = run(src)
    assert out == "9 0 800 0 950 0 -85 []\n"
    assert m.calls == [("jpos", (800.0, 0.0, 950.0, 0.0, -85.0), 1.0)]


@pytest.mark.parametrize("src, code, detail", [
    ("10 DIM A(3)\n20 A(4) = 1\n", "SUBSCRIPT OUT OF RANGE", "A(4): A() has subscripts 0 to 3"),
    ("10 DIM A(3)\n20 PRINT A(-1)\n", "SUBSCRIPT OUT OF RANGE", "A(-1): A() has subscripts 0 to 3"),
    ("10 DIM A(3)\n20 PRINT A(1.5)\n", "SUBSCRIPT OUT OF RANGE", "A(1.5): A() has subscripts 0 to 3"),
    ("10 X = 1\n20 PRINT B(1)\n", "UNDEFINED VARIABLE", "B() is used before DIM B(n)"),
    ("10 DIM A(3)\n20 DIM A(5)\n", "REDIM'D ARRAY", "A() was dimensioned before (3)"),
    ("10 X = 1\n20 DIM A(-1)\n", "ILLEGAL QUANTITY",
     "DIM A(-1): the size must be a whole number 0 to 100,000"),
    ("10 DIM N$(2)\n20 N$(1) = 5\n", "TYPE MISMATCH", "N$() holds strings, got a number"),
])
def test_array_errors(src, code, detail):
    err = error(src)
    assert (err.code, err.lineno, err.detail) == (code, 20, detail)


def test_subscript_needs_no_space_so_motion_arguments_keep_their_meaning():
    # "X (Y)" is two arguments, as before arrays existed
    _, m, _, _ = run("10 X = 800 : Y = 0\n20 JPOS X (Y) 1000 5 -78 2\n")
    assert m.calls == [("jpos", (800.0, 0.0, 1000.0, 5.0, -78.0), 2.0)]


def test_position_count_errors_are_syntax_errors_when_all_numbers():
    with pytest.raises(ProgramSyntaxError):
        parse_line("10 POS(1, 2)")
    with pytest.raises(ProgramSyntaxError) as e:
        parse_line("10 X = POS(1, 2)")
    assert "POS takes 5 values, got 2" in str(e.value)


@pytest.mark.parametrize("text, message, hint", [
    ("10 X = A (2)", "expected an operator or the end of the statement, got '('",
     "an array element is written with no space before '(': A(...)"),
    ("10 DIM A", "expected '(', got the end of the line",
     "write DIM A(10): the elements A(0) to A(10)"),
    ("10 WHILE", "expected an expression, got the end of the line",
     "write WHILE condition, and WEND at the end of the loop"),
    ("10 ON ERROR 100", "expected GOTO, got '100'",
     "write ON ERROR GOTO line (ON ERROR GOTO 0 turns trapping off)"),
    ("10 RESUME X", "expected NEXT, a number or the end of the statement, got 'X'",
     "write RESUME, RESUME NEXT or RESUME line"),
    ("10 P1 .X = 4", "write the component right after the name, with no space: P1.X", None),
])
def test_syntax_messages_of_the_new_forms(text, message, hint):
    with pytest.raises(ProgramSyntaxError) as e:
        parse_line(text)
    assert e.value.message == message and e.value.hint == hint


def test_a_position_in_a_loop_variable_is_a_type_mismatch_at_next():
    err = error("10 FOR I = 1 TO 3\n20 I = POS(1, 2, 3, 4, 5)\n30 NEXT I\n")
    assert (err.code, err.lineno, err.detail) == (
        "TYPE MISMATCH", 30, "the loop variable I holds a position, not a number")
