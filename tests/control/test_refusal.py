"""Refusals reach the caller as errors with the numbers; nothing moves, nothing is cached."""

import numpy as np
import pytest

from robolang.control import Controller
from robolang.errors import InputError, MotionRefused, UnreachableError

T2 = (794.20, 4.76, 718.94, 5.97, -78.21)


@pytest.fixture
def ctl(robot, server):
    c = Controller(robot, server=server)
    c.ipretraj()
    yield c
    c.close()


def test_out_of_reach_target(ctl):
    before = ctl.here()
    with pytest.raises(UnreachableError, match=r"out of reach: the wrist centre is \d+\.\d mm"):
        ctl.jpos((3000.0, 0.0, 700.0, 0.0, 0.0), 2.0)
    assert ctl.here() == before and len(ctl.cache) == 0


def test_joint_limit_target_refused_before_planning(ctl):
    before = ctl.here()
    with pytest.raises(MotionRefused) as info:
        ctl.jang((100.0, 60.0, 0.0, 0.0, 0.0), 3.0)   # shoulder limit ±40° (ABB)
    exc = info.value
    assert exc.kind == "position" and exc.joint == "shoulder"
    # the target itself, in ABB degrees, with the limit
    assert exc.value > exc.limit and exc.limit == pytest.approx(np.radians(40.0))
    assert "'shoulder' 60 deg is outside its limits -40.00 … 40.00 deg" in str(exc)
    assert ctl.here() == before and len(ctl.cache) == 0
    assert ctl.report()["motions"] == []


def test_too_fast_motion_names_the_shortest_time(ctl):
    with pytest.raises(MotionRefused) as info:
        ctl.jpos((4.76, 794.20, 718.94, 5.97, -78.21), 1.0)    # 90° of waist in 1 s
    assert info.value.kind in ("velocity", "acceleration", "torque")
    assert info.value.min_time is not None and info.value.min_time > 0.9
    assert "shortest time" in str(info.value)


def test_bad_arguments_are_input_errors(ctl):
    with pytest.raises(InputError):
        ctl.jpos((1.0, 2.0, 3.0), 1.0)
    with pytest.raises(InputError):
        ctl.jpos(T2, -1.0)
    with pytest.raises(InputError):
        ctl.jpos((float("nan"), 0, 0, 0, 0), 1.0)
    with pytest.raises(InputError):
        Controller(server="nonsense")


def test_cartesian_path_through_the_base_axis_is_refused(ctl):
    """Both ends reachable, the straight line between them is not: refused before moving."""
    before = ctl.here()
    with pytest.raises((MotionRefused, UnreachableError)) as info:
        ctl.cpos((-794.20, 4.76, 718.94, 5.97, -78.21), 4.0)
    assert "singularity" in str(info.value) or "reach" in str(info.value)
    assert ctl.here() == before and len(ctl.cache) == 0


def test_refusal_reaches_the_program_with_its_line(robot, server):
    from robolang.lang import Interpreter, parse
    from robolang.lang.errors import ProgramRuntimeError
    text = ("10 IPRETRAJ\n20 JPOS 794.20 4.76 718.94 5.97 -78.21 3.0\n"
            "30 JPOS 1500 0 1000 0 0 2\n40 QPRETRAJ\n")
    c = Controller(robot, server=server)
    try:
        with pytest.raises(ProgramRuntimeError) as info:
            Interpreter(parse(text, "reach.rob"), c, output=lambda s: None).run()
    finally:
        c.close()
    msg = str(info.value)
    assert "30" in msg and "out of reach" in msg and "mm" in msg
    assert len(c.report()["motions"]) == 1
