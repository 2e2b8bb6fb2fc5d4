"""A recorded UR5 run for the viewer tests, made by the real engine.

:data:`UR5_RECORDING` is what the tests use: :func:`cli_recording`, a recording of
``robolang run --robot ur5 programs/ur5_pick_place.rob --save FILE`` (the whole chain:
language, controller, compute server, servo, plant, recorder). :func:`engine_recording`
records a joint via motion of ``load("ur5")`` computed by robolang.motion directly through
the Recorder, for tests that need no program.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from robolang.control.recording import Recorder, Recording
from robolang.motion import joint_via, with_dynamics
from robolang.robot import load

ROOT = Path(__file__).resolve().parents[2]
PROGRAM = "programs/ur5_pick_place.rob"
#: Joint targets (rad) of the engine run: the UR5's home, a reach to the front left, a
#: reach to the right.
POINTS = np.array([[0.0, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0],
                   [0.9, -1.0, 1.2, -1.8, -1.57, 0.4],
                   [-0.8, -1.9, 1.9, -1.6, -1.57, -0.3]])
TIMES = (1.5, 1.5)


def engine_recording(tmp_path=None) -> Recording:
    """A UR5 run from the real engine: ``joint_via`` through :data:`POINTS`, torques by
    ``with_dynamics``, recorded by a :class:`Recorder` (line 20 the first move, 30 the
    second; the gripper closes at the via point). ``tmp_path`` is unused (the CLI
    variant's signature)."""
    robot = load("ur5")
    traj = with_dynamics(robot, joint_via(POINTS, TIMES, tacc=0.2, dt=0.002))
    rec = Recorder(robot, robot.n, name="ur5-engine",
                   program="10 ROBOT \"ur5\"\n20 JANG ...\n30 JANG ...\n")
    line = np.where(traj.t < TIMES[0], 20, 30)
    grip = (traj.t >= TIMES[0]).astype(float)
    for k, p in enumerate(POINTS[1:]):
        rec.marker("target", robot.fkine(p)[:3, 3], 20 + 10 * k)
    rec.samples(traj.t, traj.q, traj.q, traj.tau, traj.tau, grip, line)
    return rec.recording({"motions": 2, "duration (s)": float(traj.t[-1])})


def cli_recording(tmp_path) -> Recording:
    """A recording of ``robolang run --robot ur5 programs/ur5_pick_place.rob --save``."""
    out = Path(tmp_path) / "ur5.npz"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    subprocess.run([sys.executable, "-m", "robolang", "run", "--robot", "ur5", PROGRAM,
                    "--save", str(out)], cwd=ROOT, env=env, check=True, timeout=300,
                   capture_output=True)
    return Recording.load(out)


UR5_RECORDING = cli_recording
