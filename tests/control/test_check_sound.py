"""What `check` passes the robot can do (docs/control.md "Checks before the servos",
"Setpoint guard", "SPEED"); expected values derived by hand from the IRB-6's limits."""

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from robolang.control import Controller
from robolang.control.precompute import Answer
from robolang.control.servo import ServoLoop
from robolang.errors import InputError, MotionRefused
from robolang.motion import Trajectory, with_dynamics

ROOT = Path(__file__).resolve().parents[2]


def robolang_check(tmp_path, text):
    prog = tmp_path / "p.rob"
    prog.write_text(text)
    proc = subprocess.run([sys.executable, "-m", "robolang", "check", str(prog), "--cache-dir",
                           str(tmp_path / "cache")], cwd=ROOT, capture_output=True, text=True,
                          timeout=120)
    return proc.returncode, proc.stdout + proc.stderr


def test_check_refuses_the_impossible_at_its_line(tmp_path):
    rc, out = robolang_check(tmp_path, "10 IPRETRAJ\n20 TACC 0.0001\n"
                             "30 JPOS 900 0 1000 5 -78 0.0006\n40 WAIT 1\n50 STOP\n")
    assert rc == 1
    assert "?ILLEGAL QUANTITY IN 20: TACC must be at least one servo period" in out
    assert "smallest TACC that passes is 0.001 s" in out
    # the refused TACC ends the check where it ends the run (docs/language.md, Check mode)
    assert "p.rob: not reached, so not checked: the motion of line 30" in out
    rc, out = robolang_check(tmp_path, "10 IPRETRAJ\n30 JPOS 900 0 1000 5 -78 0.0006\n"
                             "40 WAIT 1\n50 STOP\n")
    assert rc == 1 and "?TIME TOO SHORT IN 30:" in out
    rc, out = robolang_check(tmp_path, "10 IPRETRAJ\n20 TACC 1E-9\n"
                             "30 JPOS 900 0 1000 5 -78 1E-6\n40 STOP\n")
    assert rc == 1 and "IN 20:" in out and "IN 30:" not in out
    rc, out = robolang_check(tmp_path, "10 IPRETRAJ\n30 JPOS 900 0 1000 5 -78 1E-6\n40 STOP\n")
    assert rc == 1 and "IN 30:" in out
    # after a JPOS to 900 0 1000: the tacc rule alone (0.8 s) is not the answer; 0.848 s is (the waist
    # turns atan2(550, 600) = 42.51° at 95 deg/s on a line of T - 0.4 s)
    rc, out = robolang_check(tmp_path, "10 IPRETRAJ\n20 JPOS 900 0 1000 5 -78 2\n"
                             "30 JPOS 600 550 1150 5 -78 0.05\n40 STOP\n")
    assert rc == 1 and "IN 30:" in out
    assert "the shortest time of segment 1 that passes is 0.848 s" in out
    rc, out = robolang_check(tmp_path, "10 IPRETRAJ\n20 JPOS 900 0 1000 5 -78 2\n"
                             "30 JPOS 600 550 1150 5 -78 0.848\n40 STOP\n")
    assert rc == 0, out


def test_wrist_angles_outside_their_limits_are_illegal_quantities(robot):
    with Controller(robot, check_only=True) as c:
        with pytest.raises(InputError, match=r"t5 = 1e\+20 deg is outside the wrist roll "
                                             r"limits -180 … 180 deg"):
            c.jpos((900, 0, 1000, 5, 1e20), 2)
        with pytest.raises(InputError, match="t4 = 91 deg"):
            c.jpos((900, 0, 1000, 91, 0), 2)
        assert c.report()["motions"] == []


def test_motion_limit_is_the_same_with_and_without_the_generator(robot, server):
    # 500 s: more than the link carries (64 MiB / 168 bytes = 399,457 samples, 399.455 s)
    msgs = []
    for up in (False, True):
        with Controller(robot, server=server, check_only=True) as c:
            if up:
                c.ipretraj()
            with pytest.raises(InputError) as e:
                c.jpos((900, 0, 1000, 5, -78), 500)
            msgs.append(str(e.value))
    assert msgs[0] == msgs[1] and "at most 399.455 s" in msgs[0]


def test_target_exactly_on_a_limit_passes(robot, server):
    with Controller(robot, server=server, check_only=True) as c:
        c.ipretraj()
        c.jpos((800, 0, 900, -90, 0), 2)
        c.cpos((800, 0, 800, -90, 0), 2)        # t4 stays on its -90° limit all the way
        assert len(c.report()["motions"]) == 2


def _jump(c):
    """A trajectory no check passed: the waist jumps 40° in one servo period."""
    q0 = c._q_end.copy()
    q1 = q0 + np.array([math.radians(40.0), 0, 0, 0, 0])
    t = np.array([0.0, 0.001, 0.002])
    q = np.stack([q0, q1, q1])
    return with_dynamics(c.robot, Trajectory(t, q, np.zeros_like(q), np.zeros_like(q)))


def test_setpoint_guard_holds_the_robot(robot):
    c = Controller(robot)
    try:
        bad = _jump(c)
        c.precompute.trajectory = lambda request, points: Answer(bad, "cache", "hit", 0.0)
        x0 = c._x.copy()
        with pytest.raises(MotionRefused, match="setpoint guard: joint 'waist' would step 40 "
                                                "deg in one servo period") as e:
            c.jpos((900, 0, 1000, 5, -78), 2)
        assert e.value.kind == "velocity"
        assert np.array_equal(c._x, x0) and c.status()["time_s"] == 0.0   # nothing streamed
    finally:
        c.close()


def test_report_counts_torque_saturation_and_is_not_clean(robot):
    from robolang.app import format_report
    c = Controller(robot)
    try:
        c.servo = ServoLoop(c.plant, c.gains, robot.tau_max * 0.05)     # weak drives
        c.jpos((900, 0, 1000, 5, -78), 2)
        p = c.report()["program"]
        assert p["torque_saturated_s"] >= max(p["saturated_samples"]) * c.dt > 0
        assert p["clean"] is False
        assert "NOT CLEAN" in format_report(c.report())
    finally:
        c.close()


def test_clean_run_is_clean(robot):
    with Controller(robot) as c:
        c.jpos((900, 0, 1000, 5, -78), 2)
        p = c.report()["program"]
        assert p["clean"] and p["limit_violations"] == 0 and p["torque_saturated_s"] == 0


def test_speed_and_timeless_motions(robot, sink):
    with Controller(robot, check_only=True, trace=sink) as c:
        for bad in (0, 100.5, float("nan"), "x"):
            with pytest.raises(InputError, match="between 1 and 100|number of percent"):
                c.speed(bad)
        # from home (ABB 0) the waist turns 40°: a line of T - 2·tacc at 95 deg/s,
        # T = 40/95 + 0.4 = 0.8211 -> 0.822 s (above the one-segment rule 4·tacc = 0.8 s);
        # its blends 0.75·95/0.2 = 356 < 400 deg/s²
        c.jang((40, 0, 0, 0, 0))
        assert "0.822 s" in sink.lines[-1] and "(time 0.822 s, shortest at SPEED 100)" in \
            sink.lines[-1]
        c.speed(50)
        c.jang((0, 0, 0, 0, 0))
        assert "(time 1.644 s, shortest at SPEED 50)" in sink.lines[-1]
        c.jang((40, 0, 0, 0, 0), 3.0)                          # a given time is kept
        assert "3.000 s" in sink.lines[-1] and "shortest" not in sink.lines[-1]


def test_timeless_cartesian_motion_and_home_at_low_speed(robot, server, sink):
    out = []
    with Controller(robot, server=server, check_only=True, trace=sink, output=out.append) as c:
        c.ipretraj()
        c.line = 30
        c.cpos((900, 200, 1000, 5, -78))
        line = sink.lines[-1]
        assert "shortest at SPEED 100" in line and "checked" in line
        assert any(o.startswith("note: CPOS at line 30 runs (time ") for o in out)
        chosen = c.report()["motions"][-1]["duration_s"]
        c.speed(1)
        c.home()                      # 100x the shortest: longer than HOME's historic default
        assert "shortest at SPEED 1)" in sink.lines[-1]
    # the same straight line 2 ms faster is refused by the check
    with Controller(robot, server=server, check_only=True) as c:
        c.ipretraj()
        with pytest.raises(MotionRefused):
            c.cpos((900, 200, 1000, 5, -78), chosen - 0.002)


def test_limit_stats_counts_actual_samples_past_the_limits(robot):
    from robolang.control.report import limit_stats
    from robolang.robot.irb6 import abb_to_dh
    dt = 0.001
    lim = np.degrees(robot.qlim[1, 1])                      # shoulder upper limit, ABB deg
    abb = np.zeros((4, 5))
    abb[:, 1] = [lim - 0.05, lim, lim + 0.005, lim + 0.02]  # only the last is 0.01° past
    q = abb_to_dh(np.radians(abb))
    assert limit_stats(robot, q[0], q, np.zeros((4, 5), bool), dt)["limit_violations"] == 1
    # waist steps: 0.5 % and 2 % over its speed limit in one servo period
    v = np.degrees(robot.qd_max[0]) * dt
    abb = np.zeros((3, 5))
    abb[:, 0] = np.cumsum([0.0, 1.005 * v, 1.02 * v])
    q = abb_to_dh(np.radians(abb))
    sat = np.zeros((3, 5), bool)
    sat[1:, 2] = True
    out = limit_stats(robot, q[0], q, sat, dt)
    assert out["limit_violations"] == 1 and out["torque_saturated_s"] == pytest.approx(0.002)
