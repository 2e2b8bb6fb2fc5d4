"""Synthetic recordings for the viewer tests: a joint trajectory with the Recording's fields."""

from __future__ import annotations

import numpy as np

from robolang.control.recording import Recording

PROGRAM = """10 IPRETRAJ
20 JVIA 928.58 0.00 1122.93 5.97 -78.21 2.0
30 JPOS 794.20 4.76 718.94 5.97 -78.21 3.0
40 QPRETRAJ
50 STOP
"""


def synth_recording(robot, *, duration=2.0, dt=0.001, lag=0.02, seed=0) -> Recording:
    """A smooth joint motion (cosine blend between two joint vectors inside the limits).

    ``q`` is ``q_ref`` delayed by ``lag`` seconds, ``tau`` the gravity load, the
    gripper closes half way, the line steps 20 → 30.
    """
    rng = np.random.default_rng(seed)
    lo, hi = robot.dh_bounds()
    q0 = robot.home() if hasattr(robot, "home") else np.clip(0.0, lo, hi) + 0.1 * robot.sigma
    span = np.where(np.isfinite(hi - lo), 0.25 * (hi - lo), 0.5)
    q1 = q0 + rng.uniform(-1, 1, robot.n) * np.minimum(span, 0.6)
    t = np.arange(0.0, duration + dt / 2, dt)
    s = lambda tt: 0.5 - 0.5 * np.cos(np.pi * np.clip(tt / duration, 0, 1))
    q_ref = q0 + s(t)[:, None] * (q1 - q0)
    q = q0 + s(t - lag)[:, None] * (q1 - q0)
    tau = robot.gravload(q)
    grip = (t > duration / 2).astype(float)
    line = np.where(t < duration / 2, 20, 30)
    meta, arrays = robot.to_arrays()
    tool = robot.fkine(np.stack([q0, q1]))[:, :3, 3]
    markers = [{"kind": "via", "position": list(tool[0]), "line": 20},
               {"kind": "target", "position": list(tool[1]), "line": 30}]
    events = [{"t": 0.0, "kind": "motion", "text": "JVIA", "line": 20},
              {"t": duration / 2, "kind": "motion", "text": "JPOS", "line": 30}]
    return Recording("synthetic", PROGRAM, meta, arrays, t, q_ref, q, tau, tau.copy(), grip,
                     line, events, markers, {"motions": 2, "duration (s)": duration})
