"""Shared helpers of the robot-layer tests."""

import numpy as np


def random_q(robot, rng, N):
    """Random joint values inside the limits (DH coordinates), ``(N, n)``."""
    lo, hi = robot.qlim
    lo = np.where(np.isfinite(lo), lo, -np.pi)
    hi = np.where(np.isfinite(hi), hi, np.pi)
    c = rng.uniform(lo, hi, (N, robot.n))
    if robot.kind == "irb6":
        from robolang.robot.irb6 import abb_to_dh
        return abb_to_dh(c)
    return c
