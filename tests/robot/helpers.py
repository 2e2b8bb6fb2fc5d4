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


RTOL = 1e-9


def close(a, b, rtol=RTOL):
    """Relative agreement, scaled by the magnitude of the reference (at least 1)."""
    a, b = np.asarray(a), np.asarray(b)
    scale = max(1.0, float(np.abs(b).max()))
    return np.abs(a - b).max() <= rtol * scale


def samples(robot, seed=0, N=12):
    rng = np.random.default_rng(seed)
    q = random_q(robot, rng, N)
    return q, rng.normal(size=q.shape), rng.normal(size=q.shape)
