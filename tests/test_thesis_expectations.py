"""The thesis program's golden output and run, against expectations derived by hand.

tests/golden/thesis.out records what ``robolang run programs/thesis.rob --trace`` prints;
test_golden.py checks the program still prints it. This file checks that what it records
is right, from the program text alone (no robolang code computes the expectations):

    10 IPRETRAJ
    20 JVIA 928.58 0.00 1122.93 5.97 -78.21 2.0
    30 JPOS 794.20 4.76 718.94 5.97 -78.21 3.0
    40 CVIA 879.46 -165.49 1381.27 5.11 -77.89 1.0
    50 CPOS 594.14 554.94 1160.23 5.20 -77.73 4.0
    60 QPRETRAJ
    70 STOP

Times, by hand: the joint move (lines 20-30) starts at rest at 0 s and takes 2.0 + 3.0 s, so
it passes the via of line 20 at 2.0 s and stops on the target of line 30 at 5.0 s; the
Cartesian move (lines 40-50) follows at once and takes 1.0 + 4.0 s: via of line 40 at 6.0 s,
the target of line 50 at 10.0 s, where the run ends (10.000 s simulated).

Where, by hand (docs/motion.md, "Paul's transition"): an end point is reached exactly (the
robot within its tracking error, 0.5 mm); a via is passed ``3/16·tacc·Δv`` from it at its
time, with tacc = 0.2 s (the default, docs/language.md) and the line velocities
``v_i = (P_i − P_{i−1})/(s_i − s_{i−1})``, corners at ``s_0 = tacc``, ``s_1 = T_1``,
``s_2 = T − tacc``. For the Cartesian via of line 40 (positions in mm, relative to the move's
start at 5.0 s):

    P0 = (794.20, 4.76, 718.94), P1 = (879.46, -165.49, 1381.27), P2 = (594.14, 554.94, 1160.23)
    v1 = (P1 − P0)/(1.0 − 0.2) = ( 106.575, -212.8125,  827.9125) mm/s
    v2 = (P2 − P1)/(4.8 − 1.0) = ( -75.0842, 189.5868, -58.1684) mm/s
    3/16·0.2·(v2 − v1)         = (  -6.8122,  15.0900, -33.2280) mm
    so at 6.0 s the tool is at (872.648, -150.400, 1348.042) mm, 37.1 mm from P1.

The joint via of line 20 bends the same way in joint space (the joint values of the
targets from the inverse kinematics): the reference passes the formula's point at 2.0 s and
the robot within its tracking error (0.05°).
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from robolang.control.recording import Recording
from robolang.robot import load

ROOT = Path(__file__).resolve().parent.parent
GOLDEN = ROOT / "tests" / "golden" / "thesis.out"

#: line: (x, y, z mm, t4, t5 deg, the time the program gives for reaching it, s)
TARGETS = {
    20: (928.58, 0.00, 1122.93, 5.97, -78.21, 2.0),
    30: (794.20, 4.76, 718.94, 5.97, -78.21, 5.0),
    40: (879.46, -165.49, 1381.27, 5.11, -77.89, 6.0),
    50: (594.14, 554.94, 1160.23, 5.20, -77.73, 10.0),
}
#: Where the tool is at 6.0 s, passing the Cartesian via of line 40 (worked out above), mm.
CVIA_PASS = np.array([872.648, -150.400, 1348.042])
END_TOL_MM = 0.5          # an end point: the robot's tracking error, well under a millimetre
VIA_TOL_MM = 0.5          # the Cartesian pass point: same
END_TOL_DEG = 0.1         # t4 t5 as the golden prints them (0.1°)


def test_golden_reached_lines_match_the_program_targets():
    text = GOLDEN.read_text(encoding="utf-8")
    reached = [tuple(map(float, m.groups())) for m in re.finditer(
        r"^  reached (\S+) (\S+) (\S+) (\S+) (\S+);", text, re.M)]
    assert len(reached) == 2                      # JPOS of line 30, CPOS of line 50
    for got, line in zip(reached, (30, 50)):
        x, y, z, t4, t5, _ = TARGETS[line]
        assert np.linalg.norm(np.subtract(got[:3], (x, y, z))) < END_TOL_MM, (line, got)
        assert abs(got[3] - t4) <= END_TOL_DEG + 0.05 and abs(got[4] - t5) <= END_TOL_DEG + 0.05
    assert "10000 samples, simulated 10.000 s" in text        # 2 + 3 + 1 + 4 s at 1 ms
    assert "2 segments, 5.000 s" in text and text.count("2 segments, 5.000 s") == 2
    m = re.search(r"^robot at x (\S+) y (\S+) z (\S+) mm, t4 (\S+) t5 (\S+) deg$", text, re.M)
    assert m and np.linalg.norm(np.subtract(list(map(float, m.groups()))[:3],
                                            TARGETS[50][:3])) < END_TOL_MM


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("thesis")
    proc = subprocess.run([sys.executable, "-m", "robolang", "run", "programs/thesis.rob",
                           "--trace", "--cache-dir", str(tmp / "cache"), "--save",
                           str(tmp / "run.npz")],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    # the run that makes the recording is the golden run
    golden = GOLDEN.read_text(encoding="utf-8").split("--- stderr ---")[0]
    assert proc.stdout == golden
    return Recording.load(tmp / "run.npz")


def _tool_mm(rec, t):
    robot = load("irb6")
    i = int(np.argmin(np.abs(rec.t - t)))
    assert abs(rec.t[i] - t) < 1e-3
    return robot.fkine(rec.q[i])[:3, 3] * 1000.0, i


def test_end_points_reached_at_the_times_the_program_gives(recording):
    for line in (30, 50):
        x, y, z, *_, t = TARGETS[line]
        p, i = _tool_mm(recording, t)
        assert np.linalg.norm(p - (x, y, z)) < END_TOL_MM, (line, p)
    assert recording.t[-1] == pytest.approx(10.0, abs=1e-3)


def test_cartesian_via_passed_where_the_hand_formula_says(recording):
    p, _ = _tool_mm(recording, TARGETS[40][5])
    assert np.linalg.norm(p - CVIA_PASS) < VIA_TOL_MM, p
    # and not on the via itself: the blend cuts the corner by the 37.1 mm worked out above
    assert np.linalg.norm(p - TARGETS[40][:3]) > 30.0


def test_joint_via_passed_where_the_hand_formula_says(recording):
    """The same formula in joint space: home → via (line 20) → target (line 30), the joint
    values of the targets from the closed-form inverse kinematics (tested against the
    Robotics Toolbox in tests/robot), corners at 0.2, 2.0 and 4.8 s."""
    robot = load("irb6")

    def joints(line):
        x, y, z, t4, t5, _ = TARGETS[line]
        return robot.ikine(robot.target_to_pose(np.array([x, y, z]) / 1000.0,
                                                np.radians(t4), np.radians(t5)))
    q0, q1, q2 = robot.home(), joints(20), joints(30)
    v1, v2 = (q1 - q0) / (2.0 - 0.2), (q2 - q1) / (4.8 - 2.0)
    expected = q1 + 3 / 16 * 0.2 * (v2 - v1)
    i = int(np.argmin(np.abs(recording.t - TARGETS[20][5])))
    np.testing.assert_allclose(np.degrees(recording.q_ref[i]), np.degrees(expected), atol=1e-6)
    np.testing.assert_allclose(np.degrees(recording.q[i]), np.degrees(expected), atol=0.05)
