"""BASE: a work frame in which targets are given and HERE answers (docs/language.md,
*Frames*). Expected values are worked out by hand: a frame at (100, 50, 0) mm turned 90°
about z maps the work point (0, -700, z) to the base point (800, 50, z)."""

import pytest

from robolang.errors import InputError
from robolang.lang import Interpreter, parse
from tests.lang.recording import RecordingMachine


@pytest.fixture
def controller():
    import robolang.control as control
    c = control.Controller(check_only=True, output=lambda s: None)
    yield c
    c.close()


def test_targets_are_given_in_the_work_frame(controller):
    c = controller
    c.base(100, 50, 0, 90)
    c.jpos((0, -700, 1000, 5, -78), 3)
    assert c.status()["tool_mm"] == pytest.approx([800.0, 50.0, 1000.0], abs=1e-3)
    assert c.here() == pytest.approx((0.0, -700.0, 1000.0, 5.0, -78.0), abs=1e-6)
    assert c.report()["motions"][-1]["target"] == [0.0, -700.0, 1000.0, 5.0, -78.0]
    c.base(0, 0, 0, 0)                                   # restored
    assert c.here() == pytest.approx((800.0, 50.0, 1000.0, 5.0, -78.0), abs=1e-6)


def test_here_at_home_in_a_turned_frame(controller):
    # home is (765, 0, 1150) in the base frame; relative to (100, 50, 0): (665, -50);
    # turned by -90 degrees: (-50, -665)
    controller.base(100, 50, 0, 90)
    assert controller.here() == pytest.approx((-50.0, -665.0, 1150.0, 0.0, 0.0), abs=1e-6)


def test_reltool_answers_in_the_work_frame(controller):
    # (0, -700) is (800, 50) in the base frame; 100 mm back along the horizontal tool
    # axis, radially: (800, 50) * (1 - 100 / |(800, 50)|), then back to the work frame
    controller.base(100, 50, 0, 90)
    r = (800 ** 2 + 50 ** 2) ** 0.5
    bx, by = 800 * (1 - 100 / r), 50 * (1 - 100 / r)
    want = (by - 50, -(bx - 100), 1000.0, 0.0, 0.0)
    assert controller.reltool((0, -700, 1000, 0, 0), (0, 0, -100)) == pytest.approx(want)


def test_bad_base(controller):
    with pytest.raises(InputError):
        controller.base(0, 0, 0, float("nan"))


def test_base_statement_reaches_the_machine():
    m = RecordingMachine()
    Interpreter(parse("10 BASE 100, 50, 0, 90\n20 BASE 0 0 0 0\n"), m).run()
    assert m.calls == [("base", 100.0, 50.0, 0.0, 90.0), ("base", 0.0, 0.0, 0.0, 0.0)]


def test_jog_moves_one_axis_at_the_jog_speed():
    import robolang.control as control
    from robolang.errors import MotionRefused
    c = control.Controller(output=lambda s: None)
    try:
        c.jog(1, 10)        # 10 deg at 0.25 * 95 deg/s: 0.421 s (whole servo periods)
        assert c.status()["time_s"] == pytest.approx(10 / (0.25 * 95), abs=1e-3)
        assert c.jhere()[0] == pytest.approx(10.0, abs=0.01)
        assert c.jhere()[1:3] == pytest.approx((0.0, 0.0), abs=0.01)   # the others stay
        c.jog(2, -5, 50)    # 5 deg at 0.25 * 100 * 50 %: 0.4 s
        assert c.status()["time_s"] == pytest.approx(10 / 23.75 + 0.4, abs=2e-3)
        with pytest.raises(MotionRefused) as e:
            c.jog(2, -40)   # -5 - 40 is past the shoulder's -40 deg
        assert "would reach -45.00 deg, outside its limits -40.00" in str(e.value)
    finally:
        c.close()


def test_tool_makes_targets_and_here_the_tool_centre(controller):
    # t4 = -85 at y = 0: the tool axis is (cos -85°, 0, sin -85°); the TCP 150 mm along
    # it from the flange (800, 0, 900) is (813.073, 0, 750.571)
    import math
    c = controller
    c.jpos((800, 0, 900, -85, 0), 2)
    c.tool(0, 0, 150)
    tcp = (800 + 150 * math.cos(math.radians(-85)), 0.0, 900 + 150 * math.sin(math.radians(-85)))
    assert c.here()[:3] == pytest.approx(tcp, abs=1e-6)
    c.cpos((tcp[0], 0.0, tcp[2] - 100, -85, 0), 1.5)     # the TCP 100 mm straight down
    assert c.here()[:3] == pytest.approx((tcp[0], 0.0, tcp[2] - 100), abs=1e-6)
    c.tool(0, 0, 0)
    assert c.here()[:3] == pytest.approx((800.0, 0.0, 800.0), abs=1e-6)  # the flange


def test_tool_off_the_tool_axis_turns_the_waist(controller):
    # at t5 = 0 the wrist's y axis is the arm plane's normal M = (−sin q1, cos q1, 0)
    # (docs/irb6.md): TOOL 0 50 0 puts the TCP 50 mm along M from the flange, so at the
    # flange pose (800, 0, 900, −85, 0) HERE is (800, 50, 900)
    import math
    import numpy as np
    c = controller
    c.jpos((800, 0, 900, -85, 0), 2)
    c.tool(0, 50, 0)
    assert c.here() == pytest.approx((800.0, 50.0, 900.0, -85.0, 0.0), abs=1e-6)
    # a target 150 mm to the side: the waist turns to atan2(150, 800) − asin(50/√(800² + 150²))
    c.jpos((800, 150, 900, -85, 0), 2)
    assert c.here() == pytest.approx((800.0, 150.0, 900.0, -85.0, 0.0), abs=1e-6)
    q1 = math.atan2(150, 800) - math.asin(50 / math.hypot(800, 150))
    assert c.jhere()[0] == pytest.approx(math.degrees(q1), abs=1e-6)
    flange = np.asarray(c._flange.fkine(np.asarray(c._q_end)))[:3, 3] * 1000.0
    M = np.array([-math.sin(q1), math.cos(q1), 0.0])
    assert np.allclose(np.array([800.0, 150.0, 900.0]) - flange, 50.0 * M, atol=1e-6)
    with pytest.raises(InputError) as e:
        controller.tool(800, 800, 0)
    assert "at most 1000 mm from the tool axis" in str(e.value)
