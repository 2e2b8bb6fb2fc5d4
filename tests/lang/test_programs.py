"""The programs in programs/: they parse, run on the recording machine, and every target
they reach lies inside the IRB-6's workspace and joint limits (closed-form IK)."""

import re
from pathlib import Path

import numpy as np
import pytest

from robolang.lang import Interpreter, parse
from robolang.robot import irb6, load
from tests.lang.recording import RecordingMachine
from tests.lang.test_parser import THESIS

DIR = Path(__file__).parents[2] / "programs"
#: the IRB-6's programs (the recording machine is an IRB-6 double; the programs of other
#: robots, ROBOT "UR5" ..., run on their own controller in test_programs_controller.py)
PROGRAMS = sorted(p for p in DIR.glob("*.rob") if 'ROBOT "' not in p.read_text())
FAILING = {"fails_check.rob"}
#: programs that send unreachable targets on purpose and recover with ON ERROR: they run
#: on a machine that refuses what the IRB-6 refuses (closed-form IK and joint limits)
RECOVERS = {"error_recovery.rob"}


class IRB6Machine(RecordingMachine):
    """The recording machine, refusing targets outside the IRB-6's reach or limits."""

    def _target(self, target):
        from robolang.errors import MotionRefused
        from robolang.robot import irb6, load

        target = super()._target(target)
        robot = load("irb6")
        T = robot.target_to_pose(np.array(target[:3]) / 1000.0, np.radians(target[3]),
                                 np.radians(target[4]))
        a = np.degrees(irb6.dh_to_abb(robot.ikine(T)))   # raises UnreachableError
        lo, hi = irb6.QLIM_ABB_DEG
        if np.any(a < lo) or np.any(a > hi):
            raise MotionRefused("joint limit", kind="position")
        return target


def test_enough_programs_and_thesis_unchanged():
    assert len(PROGRAMS) >= 9
    assert (DIR / "thesis.rob").read_text() == THESIS


MOTION_LINE = re.compile(r"^(\d+) +(JPOS|JVIA|CPOS|CVIA|CCIRC|JANG|HOME)\b", re.M)


def run(path):
    m = IRB6Machine(reach=5000.0) if path.name in RECOVERS else RecordingMachine(reach=1300.0)
    if path.with_suffix(".inputs").exists():
        m.inputs = {n: 1 for n in range(1, 17)}  # every WAITDI ... 1 is met at once
    out = []
    interp = Interpreter(parse(path.read_text(), path.name), m, output=out.append,
                         collect_errors=True, max_steps=100_000,
                         trace=lambda e: e.kind == "machine" and m.lines.add(e.lineno))
    m.lines = set()
    return interp.run(), m, "".join(out), interp


@pytest.mark.parametrize("path", PROGRAMS, ids=lambda p: p.name)
def test_program_runs(path):
    result, m, out, interp = run(path)
    if path.name in FAILING:
        codes = [p.code for p in result.problems]
        assert codes == ["OUT OF REACH", "TOO FAST", "VIA MISMATCH"]
    else:
        assert result.problems == [], [str(p) for p in result.problems]
        assert result.status in ("end", "stop")
        motion_lines = {int(n) for n, _ in MOTION_LINE.findall(path.read_text())}
        assert motion_lines <= m.lines, sorted(motion_lines - m.lines)   # every motion ran


def targets(m):
    """Cartesian targets (x y z t4 t5) and JANG angles the program sent."""
    cart, joints = [], []
    for c in m.calls:
        if c[0] in ("jpos", "jvia", "cpos", "cvia"):
            cart.append(c[1])
        elif c[0] == "ccirc":
            cart += [c[1], c[2]]
        elif c[0] == "jang":
            joints.append(c[1])
    return cart, joints


@pytest.mark.parametrize("path", [p for p in PROGRAMS if p.name not in FAILING],
                         ids=lambda p: p.name)
def test_targets_inside_irb6_workspace(path):
    robot = load("irb6")
    _, m, _, _ = run(path)
    cart, joints = targets(m)
    lo, hi = irb6.QLIM_ABB_DEG
    margin = 2.0  # degrees inside every limit
    for t in cart:
        T = robot.target_to_pose(np.array(t[:3]) / 1000.0, np.radians(t[3]), np.radians(t[4]))
        a = np.degrees(irb6.dh_to_abb(robot.ikine(T)))
        assert np.all(a >= lo + margin) and np.all(a <= hi - margin), (t, a)
    for q in joints:
        assert np.all(np.array(q) >= lo + margin) and np.all(np.array(q) <= hi - margin), q
