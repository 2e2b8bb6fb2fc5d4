"""A prismatic joint speaks mm in the REPL as JANG and JHERE speak it (docs/repl.md,
STATUS and JOG mode): the Stanford arm's third joint ('reach') slides 12 … 50 in =
304.8 … 1270 mm (docs/robots.md); the STATUS line and the switches read as the run
report words them."""

import pytest

from robolang.control import Controller
from robolang.repl import Repl, format_status
from robolang.robot import load


@pytest.fixture
def stanford():
    out = []
    c = Controller(load("stanford"), check_only=True, output=lambda s: None)
    repl = Repl(c, write=lambda t, s="": out.append(t), robot="stanford")
    yield c, repl, out
    c.close()


def test_status_gives_the_prismatic_joint_in_mm(stanford):
    c, repl, out = stanford
    repl.handle("JANG 10 0 400 0 0 0 2")
    text = format_status(c.status())
    (joints,) = [ln for ln in text.splitlines() if ln.startswith("joints")]
    assert joints == ("joints      q1    10.000 deg  q2     0.000 deg  q3   400.000 mm  "
                      "q4     0.000 deg  q5     0.000 deg  q6     0.000 deg")
    assert c.status()["q_joint_deg"][2] == pytest.approx(400.0)      # mm, not deg of m
    # the switches as the run report words them: on / off (docs/repl.md's STATUS)
    assert "torque_ff   on" in text.splitlines() and "check_only  on" in text.splitlines()


def test_jog_mode_steps_and_stops_the_prismatic_joint_in_mm(stanford):
    c, repl, out = stanford
    repl.handle("JANG 0 0 1265 0 0 0 2")
    repl.handle("JOG")
    mode = repl.jog_mode
    for k in ("3", "]"):                 # the reach, 10 mm steps
        assert mode.key(k)
    assert mode.status().startswith("JOG axis 3 (reach)  step 10 mm  SPEED 100 %")
    mode.key("+")                        # 10 mm up from 1265 stops 0.01 mm inside 1270
    assert c.jref()[2] == pytest.approx(1269.99)
    assert mode.message == "axis 3 (reach) stopped at its limit 1270.00 mm"
    mode.key("+")
    assert mode.message == "axis 3 (reach) is at its limit 1270.00 mm"
    assert "q3  1269.99 mm" in mode.status()
    assert mode.leave().startswith("left JOG mode after 1 move: joints 0.00 deg 0.00 deg "
                                   "1269.99 mm 0.00 deg")
