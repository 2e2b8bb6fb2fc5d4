"""SPEED and motions without a time (the interpreter's side: ``machine.speed(n)``,
``t=None``), RELTOOL, APPRO and DEPART (docs/language.md, *Speed*, *Positions*,
*Relative moves*). Expected targets are worked out by hand: with t4 = -90 the tool axis
points straight down, with t4 = 0 horizontally away from the base axis."""

import pytest

from robolang.lang import Interpreter, parse
from robolang.lang.errors import ProgramRuntimeError, ProgramSyntaxError
from tests.lang.recording import RecordingMachine
from tests.lang.timeless import TimelessMachine


def run(src, machine=None, **kw):
    m = machine or TimelessMachine()
    out, trace = [], []
    interp = Interpreter(parse(src, "p.rob"), m, output=out.append,
                         trace=lambda e: trace.append(str(e)), **kw)
    res = interp.run()
    return res, m, "".join(out), trace


def test_speed_and_timeless_motions_reach_the_machine():
    src = "10 SPEED 50\n20 JPOS 800 0 1000 5 -78\n30 P = POS(800, 100, 1000, 5, -78)\n40 JPOS P\n50 JPOS P 2\n60 HOME\n"
    _, m, _, trace = run(src)
    assert m.calls == [("speed", 50.0), ("jpos", (800.0, 0.0, 1000.0, 5.0, -78.0), None),
                       ("jpos", (800.0, 100.0, 1000.0, 5.0, -78.0), None),
                       ("jpos", (800.0, 100.0, 1000.0, 5.0, -78.0), 2.0), ("home", None)]
    assert "10 machine SPEED 50.000" in trace
    assert "20 machine JPOS (800.000 0.000 1000.000 5.000 -78.000)" in trace


@pytest.mark.parametrize("n", ["0", "101", "-5"])
def test_speed_outside_1_to_100(n):
    with pytest.raises(ProgramRuntimeError) as e:
        run(f"10 SPEED {n}\n")
    assert e.value.code == "ILLEGAL QUANTITY"
    assert e.value.detail == f"SPEED takes a percentage 1 to 100, got {n}"


class NoSpeedMachine(RecordingMachine):
    speed = None  # a machine without SPEED


def test_a_machine_without_speed_says_so():
    with pytest.raises(ProgramRuntimeError) as e:
        run("10 SPEED 50\n", NoSpeedMachine())
    assert str(e.value).startswith("?MACHINE ERROR IN 10: this machine has no SPEED")


def test_reltool_moves_along_the_tool_axis():
    src = ("10 P = RELTOOL(POS(800, 0, 1000, -90, 0), 0, 0, -100)\n20 PRINT P\n"
           "30 Q = RELTOOL(POS(800, 0, 1000, 0, 0), 0, 0, 50)\n40 PRINT Q\n")
    _, _, out, _ = run(src)
    assert out == "800 0 1100 -90 0\n850 0 1000 0 0\n"


def test_appro_and_depart():
    src = ("10 P = POS(800, 0, 700, -90, 0)\n20 APPRO P, 100, 2\n30 CPOS P 1\n"
           "40 DEPART 150, 1\n50 APPRO 800 0 700 -90 0 20\n")
    _, m, _, _ = run(src)
    moves = [c for c in m.calls if c[0] in ("jpos", "cpos")]
    assert [(c[0], tuple(round(v, 6) + 0.0 for v in c[1]), c[2]) for c in moves] == [
        ("jpos", (800.0, 0.0, 800.0, -90.0, 0.0), 2.0),   # 100 mm above P
        ("cpos", (800.0, 0.0, 700.0, -90.0, 0.0), 1.0),
        ("cpos", (800.0, 0.0, 850.0, -90.0, 0.0), 1.0),   # straight up 150 mm
        ("jpos", (800.0, 0.0, 720.0, -90.0, 0.0), None)]  # time-less


def test_appro_counts_and_via_rule():
    with pytest.raises(ProgramSyntaxError) as e:
        parse("10 APPRO 800 0 700 -90 0\n")
    assert "APPRO takes x y z t4 t5 d [t] (6 or 7 values), got 5" in str(e.value)
    with pytest.raises(ProgramRuntimeError) as e:
        run("10 JVIA 800 0 1000 5 -78 1\n20 DEPART 10, 1\n")
    assert e.value.detail == "DEPART while JVIA point(s) from line 10 wait for a JPOS"
