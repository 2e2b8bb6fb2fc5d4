"""Benchmark: compute-server round trip for a 10-second trajectory (not a test).

Starts a real server process on a free loopback port, initialises it with the
IRB-6 and measures, for a 10 s joint via motion and a 10 s Cartesian via motion
sampled at 1 kHz (10 001 samples):

- the local ``robolang.motion.compute`` time (plan + torques + check),
- the round trip ``Client.compute`` (request → server compute → reply → Trajectory),
- the overhead: round trip minus the server's own compute time (``server.compute_s``),
  i.e. encoding, the socket and decoding; and the reply size,
- encode + decode of the reply alone, in-process (no socket),
- a PING round trip;
- the reply's size against the bytes of q, qd, qdd and tau alone (tool poses do not travel);
- with ``--load``: a bounded load test — the latency (p50, p99, best, worst) of the valid
  10 s joint motion on an idle server and while the attacks of docs/security.md §3 run
  (8 connections that said HELLO and idle, 8 more from each of 127.0.0.2–5, and four
  702-byte Cartesian requests of ≈12 CPU-seconds each, re-sent as soon as answered), as a
  ratio to the idle server. Every attacker stops when the measurement ends.

Run: ``python benchmarks/bench_server.py [--repeat N] [--robot irb6] [--load [--samples K]]``;
prints Markdown tables (medians over N runs).
"""

from __future__ import annotations

import argparse
import os
import socket
import statistics
import sys
import threading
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
    ap.add_argument("--load", action="store_true", help="also run the load test")
    ap.add_argument("--samples", type=int, default=40, help="requests per load-test phase")
    args = ap.parse_args(argv)
    robot = load(args.robot)
    proc, host, port = start_local_server(timeout=30)
    try:
        with Client(host, port, timeout=60) as client:
            client.init(robot)
            ping = median_time(client.ping, 50 * args.repeat)
            job = median_time(lambda: client.init(robot), 5 * args.repeat)  # a job's floor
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
                n, m = robot.n, len(local_traj)
                rows.append((name, m, local, remote, over, len(frame), codec, err,
                             len(frame) / (8 * m * 4 * n)))
    finally:
        proc.stop()
    print(f"robot {robot.name}, {args.repeat} runs (median), server process on {host}, "
          f"PING round trip {ping * 1e3:.3f} ms, INIT round trip (one job: fork, build the "
          f"robot, answer) {job * 1e3:.1f} ms\n")
    print("| motion | samples | local compute | server round trip | transport overhead | reply size "
          "| reply / (q, qd, qdd, tau) | encode+decode | max diff |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, m, local, remote, over, size, codec, err, ratio in rows:
        print(f"| {name} | {m} | {local * 1e3:.1f} ms | {remote * 1e3:.1f} ms | "
              f"{over * 1e3:.1f} ms | {size / 1e6:.2f} MB | {ratio:.3f}× | "
              f"{codec * 1e3:.2f} ms | {err:.1e} |")
    if args.load:
        load_test(robot, args.samples)


# --------------------------------------------------------------------------- load test

def _heavy_request(robot):
    """docs/security.md §3: 0.5 s + 200 s Cartesian segments, tacc 0.05 (702 bytes)."""
    q0 = np.asarray(robot.home())
    T0 = robot.fkine(q0)
    T1 = T0.copy()
    T1[:3, 3] += [0.0, 0.3, -0.2]
    T2 = T1.copy()
    T2[:3, 3] += [0.0, -0.3, 0.0]
    return CartesianRequest(np.array([T0, T1, T2]), [0.5, 200.0], q0=q0, tacc=0.05)


class Attack:
    """The attacks of docs/security.md §3 against ``host:port``, until :meth:`stop`."""

    def __init__(self, robot, host, port):
        self.stop_event = threading.Event()
        self.idle, self.threads, self.heavy_answers = [], [], 0
        for source in ("127.0.0.1", "127.0.0.2", "127.0.0.3", "127.0.0.4", "127.0.0.5"):
            for _ in range(8):
                s = socket.create_connection((host, port), timeout=10,
                                             source_address=(source, 0))
                s.sendall(P.encode(P.Message("HELLO", 1)))
                self.idle.append(s)
        frame = P.encode(M.compute_message(_heavy_request(robot), 2))
        for i in range(4):
            t = threading.Thread(target=self._heavy, args=(robot, host, port, frame),
                                 daemon=True)
            t.start()
            self.threads.append(t)

    def _heavy(self, robot, host, port, frame):
        while not self.stop_event.is_set():
            try:
                with Client(host, port, timeout=120) as c:
                    c.init(robot)
                    sock = c._sock
                    while not self.stop_event.is_set():
                        sock.sendall(frame)
                        sock.settimeout(0.5)
                        data = b""
                        while not self.stop_event.is_set():
                            try:
                                chunk = sock.recv(65536)
                            except socket.timeout:
                                continue
                            if not chunk:
                                break
                            data += chunk
                            if len(data) >= 16:
                                hl, pl = P.PREFIX.unpack(data[:16])[3:]
                                if len(data) >= 16 + hl + pl:
                                    self.heavy_answers += 1
                                    break
                        else:
                            return
                        if not chunk:
                            break
            except Exception:
                time.sleep(0.1)

    def stop(self):
        self.stop_event.set()
        for s in self.idle:
            s.close()
        for t in self.threads:
            t.join(10)


def _latencies(robot, host, port, request, k):
    out = []
    with Client(host, port, timeout=120) as c:
        c.init(robot)
        c.compute(request)
        for _ in range(k):
            t = time.perf_counter()
            c.compute(request)
            out.append(time.perf_counter() - t)
    return out


def _wait_niced(k, timeout):
    """Wait until ``k`` compute jobs run at nice 19 (past ``--nice-after`` of CPU); return
    the seconds waited (the attack's start-up, when the heavy jobs still run at nice 0)."""
    start = time.monotonic()
    while time.monotonic() - start < timeout:
        found = 0
        for pid in os.listdir("/proc"):
            if not pid.isdigit():
                continue
            try:
                with open(f"/proc/{pid}/cmdline", "rb") as f:
                    if b"robolang.server.worker" not in f.read():
                        continue
                if os.getpriority(os.PRIO_PROCESS, int(pid)) == 19:
                    found += 1
            except OSError:
                continue
        if found >= k:
            break
        time.sleep(0.05)
    return time.monotonic() - start


def _pct(xs, p):
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(round(p / 100 * (len(xs) - 1))))]


def load_test(robot, samples):
    request = requests(robot)["joint via, 10 s"]
    # a server whose per-address cap lets the 8 idle connections of 127.0.0.1 stay
    # (the attack is then at its strongest: the valid client must evict one of them)
    proc, host, port = start_local_server(timeout=30)
    try:
        idle = _latencies(robot, host, port, request, samples)
        attack = Attack(robot, host, port)
        try:
            niced = _wait_niced(4, 60.0)  # the heavy jobs are past --nice-after
            busy = _latencies(robot, host, port, request, samples)
        finally:
            attack.stop()
    finally:
        proc.stop()
    load = os.getloadavg()
    print(f"\nLoad test: the valid 10 s joint motion, {samples} requests each, "
          f"load average {load[0]:.1f} / {load[1]:.1f} on {os.cpu_count()} cores; "
          f"heavy requests answered meanwhile: {attack.heavy_answers}; the four heavy jobs "
          f"reached nice 19 {niced:.1f} s after they were sent (measured from then)\n")
    print("| server | p50 | p99 | best | worst | p50 ratio | p99 ratio |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for name, xs in (("idle", idle), ("under the attacks", busy)):
        print(f"| {name} | {_pct(xs, 50) * 1e3:.1f} ms | {_pct(xs, 99) * 1e3:.1f} ms | "
              f"{min(xs) * 1e3:.1f} ms | {max(xs) * 1e3:.1f} ms | "
              f"{_pct(xs, 50) / _pct(idle, 50):.2f}× | {_pct(xs, 99) / _pct(idle, 99):.2f}× |")


if __name__ == "__main__":
    main()
