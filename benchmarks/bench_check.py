"""`robolang check` per sample, side by side with the engine in-process.

    python benchmarks/bench_check.py [--seconds 200] [--repeat 3]
    python benchmarks/bench_check.py --explore [--rounds 1000,4000,16000,64000] [--repeat 3]

Checks a program with a long Cartesian motion (a JPOS, a 0.8 s CVIA, then a CPOS of
``--seconds``) with a cold cache, and a motion-free program (IPRETRAJ, STOP) as the floor
(start-up, server start); the difference per trajectory sample is compared with
``cartesian_via`` + ``with_dynamics`` of the same motion in this process. Best of
``--repeat``, spread printed. Not a test.

``--explore``: the cost of exploring unknown inputs (docs/language.md, *Check mode*) per
round of a FOR loop that reads ``DIN(1)`` (each round forks: the check follows one value
and keeps the other as a path, up to its 1,000 paths), in process on a check-only
Controller, against the same check following the one path a run takes (no exploration,
as with ``--inputs``) — the interpreter's own floor — for each count of rounds: the cost
per round must stay flat as the rounds grow. Run it with ``PYTHONPATH=<another tree>`` to
measure that tree (it uses only the Interpreter, the Controller and the parser).
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def run_check(text: str, tmp: Path, tag: str) -> float:
    prog = tmp / f"{tag}.rob"
    prog.write_text(text)
    cache = tmp / f"cache-{tag}-{time.monotonic_ns()}"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    t = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "robolang", "check", str(prog), "--cache-dir",
                           str(cache)], cwd=ROOT, env=env, capture_output=True, text=True,
                          timeout=600)
    dt = time.perf_counter() - t
    if proc.returncode != 0:
        raise SystemExit(f"check failed: {proc.stdout}{proc.stderr}")
    return dt


def check_in_process(text: str, explore: bool) -> float:
    """Seconds to check ``text`` in this process (check-only Controller, no cache), as
    ``robolang check`` runs its interpreter; ``explore=False`` follows the run's path."""
    from robolang.control import Controller
    from robolang.lang import Interpreter, parse
    program = parse(text, "loop.rob")
    with Controller(None, cache_dir=None, check_only=True, output=lambda s: None) as c:
        interp = Interpreter(program, c, output=lambda s: None, collect_errors=True,
                             explore=explore)
        t = time.perf_counter()
        interp.run()
        return time.perf_counter() - t


def bench_explore(rounds: list, repeat: int) -> None:
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs; "
          f"FOR I = 1 TO N : A = DIN(1) : NEXT I; best of {repeat} (spread)")
    for n in rounds:
        text = f"10 FOR I = 1 TO {n}\n20 A = DIN(1)\n30 NEXT I\n"
        one, many = [], []
        for _ in range(repeat):          # interleaved: the load moves both alike
            one.append(check_in_process(text, False))
            many.append(check_in_process(text, True))
        o, m = min(one), min(many)
        print(f"  N = {n:>6,}: one path {o:.3f} s ({o / n * 1e6:.1f} µs/round; "
              f"{min(one):.3f}–{max(one):.3f}), explored {m:.3f} s "
              f"({m / n * 1e6:.1f} µs/round; {min(many):.3f}–{max(many):.3f}): "
              f"{m / o:.2f}x the one path")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=200.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--explore", action="store_true",
                    help="the cost of exploring a loop on an input, per round")
    ap.add_argument("--rounds", default="1000,4000,16000,64000",
                    help="with --explore: the loop's rounds, comma-separated")
    a = ap.parse_args()
    if a.explore:
        bench_explore([int(v) for v in a.rounds.split(",")], a.repeat)
        return
    from robolang.motion import cartesian_via, with_dynamics
    from robolang.robot import load
    r = load("irb6")
    pose = lambda tg: r.target_to_pose(np.array(tg[:3]) / 1000.0, math.radians(tg[3]),
                                       math.radians(tg[4]))
    A, B, C = (900, 0, 1000, 5, -78), (900, 100, 1000, 5, -78), (800, 300, 1000, 5, -78)
    q0 = r.ikine(pose(A), q0=np.asarray(r.home(), float))
    poses = np.stack([pose(A), pose(B), pose(C)])
    times = np.array([0.8, a.seconds])
    engine = []
    for _ in range(a.repeat):
        t = time.perf_counter()
        traj = with_dynamics(r, cartesian_via(r, poses, times, q0=q0))
        engine.append(time.perf_counter() - t)
    m = len(traj)
    text = ("10 IPRETRAJ\n20 JPOS 900 0 1000 5 -78 2\n30 CVIA 900 100 1000 5 -78 0.8\n"
            f"40 CPOS 800 300 1000 5 -78 {a.seconds:g}\n50 STOP\n")
    floor_text = "10 IPRETRAJ\n20 STOP\n"
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        floor = [run_check(floor_text, tmp, "floor") for _ in range(a.repeat)]
        full = [run_check(text, tmp, "long") for _ in range(a.repeat)]
    e, f, c = min(engine), min(floor), min(full)
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs; "
          f"CPOS of {a.seconds:g} s after a 0.8 s CVIA: {m:,} samples; best of {a.repeat}")
    print(f"  engine in-process (cartesian_via + with_dynamics): {e:.3f} s "
          f"({e / m * 1e6:.2f} µs/sample; spread {min(engine):.3f}–{max(engine):.3f})")
    print(f"  robolang check, motion-free floor: {f:.3f} s (spread {min(floor):.3f}–{max(floor):.3f})")
    print(f"  robolang check, cold cache: {c:.3f} s (spread {min(full):.3f}–{max(full):.3f}); "
          f"above the floor {c - f:.3f} s = {(c - f) / m * 1e6:.2f} µs/sample, "
          f"{(c - f) / e:.2f}x the engine per sample")


if __name__ == "__main__":
    main()
