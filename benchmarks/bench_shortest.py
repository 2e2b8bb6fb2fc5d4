"""Shortest feasible time, side by side with Ruckig on the same point-to-point moves.

    python benchmarks/bench_shortest.py [--moves 20] [--repeat 7]

For rest-to-rest moves of the IRB-6 (random targets inside the joint limits, in its ABB
limit coordinates, where ``qd_max``/``qdd_max`` apply) it times
``robolang.motion.shortest_time`` (Paul's profile, tacc 0.2 s: closed-form speed and
acceleration bounds, then the torque check by rne on the samples) — with the robot's
torque limits, and with torque limits lifted (the kinematic bound alone) — and Ruckig's
``Ruckig.calculate`` (time-optimal, jerk-limited, no torque model) with the same speed and
acceleration limits and the peak jerk of Paul's blends, ``3/2·qd_max/tacc²``. Also a 4-segment
joint motion (Ruckig's community version has no intermediate waypoints) and a case where
torque decides (a robot with weak drives). Best of ``--repeat`` per move, median over moves,
spread (min–max of the per-move bests) printed. Not a test.
"""

from __future__ import annotations

import argparse
import os
import time
from dataclasses import replace

import numpy as np

from robolang.motion import JointRequest, shortest_time
from robolang.robot import load
from robolang.robot.irb6 import abb_to_dh


def best_of(fn, repeat):
    best, out = np.inf, None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def weak_copy(robot, factor):
    from robolang.robot.irb6 import IRB6
    meta, arrays = robot.to_arrays()
    arrays = dict(arrays, tau_max=np.asarray(arrays["tau_max"]) * factor)
    return IRB6.from_arrays(meta, arrays)


def stats(label, xs, unit=1e6, suffix="µs"):
    xs = np.asarray(xs) * unit
    print(f"  {label:<44} median {np.median(xs):9.1f} {suffix}  "
          f"(min {xs.min():.1f}, max {xs.max():.1f})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--moves", type=int, default=20)
    ap.add_argument("--repeat", type=int, default=7)
    a = ap.parse_args()
    rng = np.random.default_rng(1)
    robot = load("irb6")
    free = weak_copy(robot, np.inf)
    lo, hi = np.degrees(robot.qlim) * 0.8
    tacc = 0.2
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs; "
          f"{a.moves} moves, best of {a.repeat}")
    try:
        from ruckig import InputParameter, Result, Ruckig, Trajectory
    except ImportError:
        Ruckig = None
        print("ruckig not installed (pip install ruckig): robolang figures only")
    ours, kin, rk, dur_ours, dur_rk = [], [], [], [], []
    for _ in range(a.moves):
        A, B = rng.uniform(lo, hi), rng.uniform(lo, hi)
        req = JointRequest(np.stack([abb_to_dh(np.radians(A)), abb_to_dh(np.radians(B))]),
                           [1.0], tacc=tacc)
        t, (times, _) = best_of(lambda: shortest_time(robot, req, 0), a.repeat)
        ours.append(t)
        dur_ours.append(times[0])
        t, _ = best_of(lambda: shortest_time(free, req, 0), a.repeat)
        kin.append(t)
        if Ruckig is not None:
            otg = Ruckig(5)
            inp = InputParameter(5)
            inp.current_position = list(np.radians(A))
            inp.target_position = list(np.radians(B))
            inp.max_velocity = list(robot.qd_max)
            inp.max_acceleration = list(robot.qdd_max)
            inp.max_jerk = list(1.5 * robot.qd_max / tacc ** 2)
            traj = Trajectory(5)

            def solve():
                res = otg.calculate(inp, traj)
                assert res in (Result.Working, Result.Finished)
                return traj.duration
            t, d = best_of(solve, a.repeat)
            rk.append(t)
            dur_rk.append(d)
    print("point-to-point, time to answer:")
    stats("robolang shortest_time (kinematic + torque)", ours)
    stats("robolang shortest_time (kinematic only)", kin)
    if rk:
        stats("Ruckig calculate (jerk-limited)", rk)
        r = np.asarray(ours) / np.asarray(rk)
        print(f"  ratio robolang/Ruckig: median {np.median(r):.1f}x (min {r.min():.1f}, "
              f"max {r.max():.1f}); kinematic only {np.median(np.asarray(kin) / rk):.1f}x")
        d = np.asarray(dur_ours) / np.asarray(dur_rk)
        print(f"  duration found: robolang/Ruckig median {np.median(d):.3f} "
              f"(min {d.min():.3f}, max {d.max():.3f}); median robolang "
              f"{np.median(dur_ours):.3f} s, Ruckig {np.median(dur_rk):.3f} s")
    # a 4-segment joint motion: segment 3 free, the kinematic bound decides
    pts = np.array([abb_to_dh(np.radians([x, 0, 0, 0, 0])) for x in (-90, -42, 6, 36, 84)])
    req4 = JointRequest(pts, [0.95, 0.8, 0.1, 0.95], tacc=0.15)
    t4, (times4, _) = best_of(lambda: shortest_time(robot, req4, 2), a.repeat)
    t4k, _ = best_of(lambda: shortest_time(free, req4, 2), a.repeat)
    print(f"4-segment joint motion (segment 3 free), kinematic bound decides: "
          f"{t4 * 1e3:.3f} ms ({t4k * 1e3:.3f} ms without the torque check), "
          f"T3 = {times4[2]:.3f} s")
    weak = weak_copy(robot, 0.3)
    reqw = replace(req4, times=np.array([2.0, 2.0, 0.1, 2.0]))
    tw, (timesw, _) = best_of(lambda: shortest_time(weak, reqw, 2), a.repeat)
    print(f"4-segment joint motion, torque decides (drives at 30 %): {tw * 1e3:.3f} ms, "
          f"T3 = {timesw[2]:.3f} s")


if __name__ == "__main__":
    main()
