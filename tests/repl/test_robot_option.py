"""The REPL on a 6-axis robot (``robolang repl --robot ur5``, docs/repl.md): JPOS, HERE,
JHERE, JOG and STATUS speak the UR5's form, x y z a b c and six joint angles.

Expected poses come from Pinocchio's own model of the UR5's URDF file."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from robolang.errors import ModelError

ROOT = Path(__file__).resolve().parents[2]

try:
    from robolang.robot.descriptions import urdf_path
    UR5_URDF = urdf_path("ur5")
except ModelError as exc:  # the robots extra
    pytest.skip(f"needs the robots extra: {exc}", allow_module_level=True)


def tool0(q_deg):
    model = pin.buildModelFromUrdf(str(UR5_URDF))
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.radians(q_deg))
    return data.oMf[model.getFrameId("tool0")]


def kuka(a, b, c):
    """Rz(a)·Ry(b)·Rx(c) (degrees), by Pinocchio: rpyToMatrix(r, p, y) = Rz(y)·Ry(p)·Rx(r)."""
    return pin.rpy.rpyToMatrix(*np.radians([c, b, a]))


def test_here_jhere_jpos_jog_and_status_on_the_ur5():
    text = ("JPOS 400 200 400 0 0 180 2\nPRINT HERE\nPRINT JHERE\nJOG 2 5\nWAIT 1\nPRINT JHERE\n"
            "HERE X Y Z A B C\nPRINT X; \" \"; Y; \" \"; Z; \" \"; A; \" \"; B; \" \"; C\n"
            "STATUS\nBYE\n")
    p = subprocess.run([sys.executable, "-m", "robolang", "repl", "--robot", "ur5", "--plant",
                        "exact", "--no-cache"], input=text, capture_output=True, text=True,
                       cwd=ROOT, timeout=300)
    assert p.returncode == 0, p.stderr
    lines = [ln for ln in p.stdout.splitlines() if not ln.startswith("note:")]
    here, jhere, jogged, read = (np.array(lines[k].split(), dtype=float) for k in range(4))
    # PRINT HERE: the target's six values, to the exact plant's 0.01 mm / 0.01°
    assert here.shape == (6,) and np.abs(here - [400, 200, 400, 0, 0, 180]).max() <= 0.02
    # PRINT JHERE: six joint angles whose pose (Pinocchio) is that target
    assert jhere.shape == (6,)
    M = tool0(jhere)
    assert np.abs(M.translation * 1000 - [400, 200, 400]).max() < 0.5
    assert np.linalg.norm(pin.log3(kuka(0, 0, 180).T @ M.rotation)) < np.radians(0.02)
    # JOG 2 5: axis 2 (shoulder_lift_joint) 5° further, the others where they were (read
    # after a WAIT: the jog's rectangular profile stops abruptly, the servos then settle)
    assert np.abs(jogged - jhere - [0, 5, 0, 0, 0, 0]).max() <= 0.02
    # HERE X Y Z A B C reads the jogged pose: Pinocchio's pose of the jogged angles
    assert read.shape == (6,)
    J = tool0(jogged)
    assert np.abs(read[:3] - J.translation * 1000).max() < 0.5
    assert np.linalg.norm(pin.log3(kuka(*read[3:]).T @ J.rotation)) < np.radians(0.02)
    status = p.stdout
    assert "joints      q1 " in status and " q6 " in status and "joints DH" not in status
    assert "(x y z mm, a b c deg; HERE reads it)" in status
