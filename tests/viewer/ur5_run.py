"""A recorded UR5 run for the viewer tests, made by the whole chain.

:data:`UR5_RECORDING` is what the tests use: :func:`cli_recording`, a recording of
``robolang run --robot ur5 programs/ur5_pick_place.rob --save FILE`` (the whole chain:
language, controller, compute server, servo, plant, recorder).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from robolang.control.recording import Recording

ROOT = Path(__file__).resolve().parents[2]
PROGRAM = "programs/ur5_pick_place.rob"


def cli_recording(tmp_path) -> Recording:
    """A recording of ``robolang run --robot ur5 programs/ur5_pick_place.rob --save``."""
    out = Path(tmp_path) / "ur5.npz"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    subprocess.run([sys.executable, "-m", "robolang", "run", "--robot", "ur5", PROGRAM,
                    "--save", str(out)], cwd=ROOT, env=env, check=True, timeout=300,
                   capture_output=True)
    return Recording.load(out)


UR5_RECORDING = cli_recording
