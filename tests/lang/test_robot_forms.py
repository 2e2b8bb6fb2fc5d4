"""Targets of the robot's form (docs/language.md, *Robots*): ROBOT "NAME", the counts of
6-axis targets (6 numbers: target, 7: target and time; the IRB-6's 6: target and time),
joint angles one per joint, positions and their components A B C."""

import pytest

from robolang.lang import Interpreter, parse, parse_line
from robolang.lang.errors import ProgramSyntaxError, ProgramSyntaxErrors
from robolang.lang.machine import DEFAULT_FORM, RobotForm
from tests.lang.recording import RecordingMachine

#: the forms written out by hand: the UR5's and the Panda's
UR5 = RobotForm(("X", "Y", "Z", "A", "B", "C"), 6, "UR5", "ur5")
PANDA = RobotForm(("X", "Y", "Z", "A", "B", "C"), 7, "PANDA", "panda")


class Raw(RecordingMachine):
    """Records JPOS as the interpreter calls it (``t`` None: no time given)."""

    def jpos(self, target, t=None):
        self.calls.append(("jpos", tuple(target), t))


def run(text, form):
    m = Raw()
    Interpreter(parse(text, robot=form), m, output=lambda s: None).run()
    return m.calls


def test_six_numbers_are_a_target_and_seven_add_the_time_on_a_6_axis_robot():
    assert run("10 JPOS 400 200 400 0 0 180\n", UR5) == [
        ("jpos", (400.0, 200.0, 400.0, 0.0, 0.0, 180.0), None)]
    assert run("10 JPOS 400 200 400 0 0 180 2\n", UR5) == [
        ("jpos", (400.0, 200.0, 400.0, 0.0, 0.0, 180.0), 2.0)]


def test_six_numbers_are_still_target_and_time_on_the_irb6():
    assert run("10 JPOS 800 -250 800 -85 0 3\n", DEFAULT_FORM) == [
        ("jpos", (800.0, -250.0, 800.0, -85.0, 0.0), 3.0)]


def test_a_target_with_too_few_values_names_the_robots_form():
    with pytest.raises(ProgramSyntaxError) as e:
        parse("10 IPRETRAJ\n20 JPOS 400 200 400 0 180\n", robot=UR5)
    assert e.value.message == "the UR5 takes a target x y z a b c (6 values), got 5"
    assert e.value.line == 2


def test_too_many_values_and_jang_name_the_forms():
    with pytest.raises(ProgramSyntaxError) as e:
        parse("10 CPOS 1 2 3 4 5 6 7 8\n", robot=UR5)
    assert e.value.message == "CPOS takes x y z a b c [t] (6 or 7 values), got 8"
    with pytest.raises(ProgramSyntaxError) as e:
        parse("10 JANG 0 -45 0 -135 0 90\n", robot=PANDA)
    assert e.value.message == ("the PANDA takes one angle per joint q1 q2 q3 q4 q5 q6 q7 "
                               "(7 values), got 6")


def test_the_irb6_messages_are_unchanged():
    with pytest.raises(ProgramSyntaxError) as e:
        parse_line("10 JPOS 1 2 3 4")
    assert e.value.message == "JPOS takes x y z t4 t5 [t] (5 or 6 values), got 4"


def test_robot_after_a_motion_names_both_lines():
    with pytest.raises(ProgramSyntaxError) as e:
        parse('10 JPOS 800 -250 800 -85 0 3\n20 ROBOT "UR5"\n', robot=UR5)
    assert e.value.message == ("ROBOT at line 20 comes after the motion at line 10; ROBOT "
                               "must come before the first motion")


def test_robot_statement_selects_the_form_by_its_name():
    seen = []

    def resolve(name):
        seen.append(name)
        return UR5 if name == "UR5" else None

    program = parse('10 ROBOT "UR5"\n20 JPOS 400 200 400 0 0 180 2\n', robot=resolve)
    assert seen == ["UR5"] and program.form == UR5
    with pytest.raises(ProgramSyntaxErrors):   # a second ROBOT, and one inside an IF
        parse('10 ROBOT "UR5"\n20 ROBOT "UR5"\n30 IF 1 THEN ROBOT "UR5"\n', robot=resolve)


def test_robot_of_another_robot_than_the_fixed_form_is_refused():
    with pytest.raises(ProgramSyntaxError, match="read for the IRB-6"):
        parse('10 ROBOT "UR5"\n', robot=DEFAULT_FORM)


def test_positions_hold_the_robots_form():
    text = ("10 P = POS(400, 200, 400, 10, 20, 170)\n20 Q = OFFSET(P, 0, -400, 0)\n"
            "30 JPOS Q 2\n40 PRINT Q.A\n50 PRINT Q.B\n60 PRINT Q.C\n")
    out = []
    m = Raw()
    Interpreter(parse(text, robot=UR5), m, output=out.append).run()
    assert m.calls == [("jpos", (400.0, -200.0, 400.0, 10.0, 20.0, 170.0), 2.0)]
    assert "".join(out).split() == ["10", "20", "170"]
    with pytest.raises(ProgramSyntaxError, match="POS takes 6 values, got 5"):
        parse("10 P = POS(400, 200, 400, 0, 180)\n", robot=UR5)


def test_the_sign_hint_only_when_the_sign_can_make_this_robots_count():
    # '800 - 5' split at its sign gives 5 values: the IRB-6's target, not the UR5's 6 (or
    # 7 with the time), so the sign rule is no help; the message names the UR5's form
    with pytest.raises(ProgramSyntaxError) as e:
        parse("10 JPOS 800 - 5 900 5 -78\n", robot=UR5)
    assert e.value.message == "the UR5 takes a target x y z a b c (6 values), got 4"
    assert e.value.hint == "a position may stand for a target's 6 values: JPOS P1 2"
    # split, '400 - 5' gives the UR5's 6: then the sign is the likely fault
    with pytest.raises(ProgramSyntaxError) as e:
        parse("10 JPOS 400 - 5 200 400 0 0\n", robot=UR5)
    assert e.value.hint.startswith("'400 - 5' is one value (a difference)")
    # on the IRB-6 the same 4 values split give its 5: the hint as before
    with pytest.raises(ProgramSyntaxError) as e:
        parse_line("10 JPOS 800 - 5 900 5 -78")
    assert e.value.hint.startswith("'800 - 5' is one value (a difference)")
