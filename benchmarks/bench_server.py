"""Benchmark: compute-server round trip for a 10-second trajectory (not a test).

Starts a real server process on a free loopback port, initialises it with the
IRB-6 and measures, for a 10 s joint via motion and a 10 s Cartesian via motion
sampled at 1 kHz (10 001 samples):

- the local ``robolang.motion.compute`` time (plan + torques + check),
- the round trip ``Client.compute`` (request → server compute → reply → Trajectory),
- the overhead: round trip minus the server's own compute time (``server.compute_s``),
  i.e. encoding, the socket and decoding; and the reply size,
- encode + decode of the reply alone, in-process (no socket),
- a PING round trip.

Run: ``python benchmarks/bench_server.py [--repeat N] [--robot irb6]``; prints a
Markdown table (medians over N runs).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from robolang.motion import CartesianRequest, JointRequest, compute  # noqa: E402
from robolang.robot import load  # noqa: E402
from robolang.server import Client, start_local_server  # noqa: E402
from robolang.server import messages as M, protocol as P  # noqa: E402


def requests(robot):
    """A 10 s joint motion through two via points and a 10 s Cartesian motion."""
    q0 = robot.home() if hasattr(robot, "home") else robot.qlim.mean(axis=0)
    sign = np.where(np.arange(robot.n) % 2 == 0, 1.0, -1.0)
    points = np.array([q0, q0 + 0.3 * sign, q0 - 0.2 * sign, q0])
    joint = JointRequest(points, np.array([3.0, 4.0, 3.0]), tacc=0.2, dt=0.001)
    q1 = q0 + 0.1 * sign
    T0 = robot.fkine(q1)
    T1, T2 = T0.copy(), T0.copy()
    T1[:3, 3] += [0.10, 0.05, -0.05]
    T2[:3, 3] += [0.05, -0.08, 0.02]
    cart = CartesianRequest(np.array([T0, T1, T2]), np.array([5.0, 5.0]), q1, dt=0.001)
    return {"joint via, 10 s": joint, "Cartesian via, 10 s": cart}


def median_time(fn, repeat):
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=10)
    ap.add_argument("--robot", default="irb6")
    args = ap.parse_args(argv)
    robot = load(args.robot)
    proc, host, port = start_local_server(timeout=30)
    try:
        with Client(host, port, timeout=60) as client:
            client.init(robot)
            ping = median_time(client.ping, 50 * args.repeat)
            rows = []
            for name, req in requests(robot).items():
                local_traj = compute(robot, req)
                remote_traj = client.compute(req)
                err = max(float(np.max(np.abs(getattr(local_traj, f) - getattr(remote_traj, f))))
                          for f in ("t", "q", "qd", "qdd", "tau", "T"))
                local = median_time(lambda: compute(robot, req), args.repeat)
                rts, overheads = [], []
                for _ in range(args.repeat):
                    t = time.perf_counter()
                    client.compute(req)
                    rts.append(time.perf_counter() - t)
                    overheads.append(rts[-1] - client.last_compute_seconds)
                remote, over = statistics.median(rts), statistics.median(overheads)
                msg = M.trajectory_message(local_traj, 1)
                frame = P.encode(msg)
                codec = median_time(lambda: P.decode(P.encode(msg), P.Limits(
                    max_payload_bytes=64 * P.MIB)), args.repeat)
                rows.append((name, len(local_traj), local, remote, over,
                             len(frame), codec, err))
    finally:
        proc.stop()
    print(f"robot {robot.name}, {args.repeat} runs (median), server process on {host}, "
          f"PING round trip {ping * 1e3:.3f} ms\n")
    print("| motion | samples | local compute | server round trip | transport overhead | reply size "
          "| encode+decode | max diff |")
    print("|---|---|---|---|---|---|---|---|")
    for name, m, local, remote, over, size, codec, err in rows:
        print(f"| {name} | {m} | {local * 1e3:.1f} ms | {remote * 1e3:.1f} ms | "
              f"{over * 1e3:.1f} ms | {size / 1e6:.2f} MB | {codec * 1e3:.2f} ms | {err:.1e} |")


if __name__ == "__main__":
    main()
