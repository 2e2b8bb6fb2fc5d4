"""Cache benchmark (not a test): a hit against computing the same motion; `robolang check`
warm against cold, above the motion-free floor.

    python benchmarks/bench_cache.py [--repeat N]

In-process, through :meth:`robolang.control.precompute.Precompute.trajectory` (what a
motion of a program costs the controller), for a 10 s joint motion and a 10 s Cartesian
motion at 1 kHz (10 001 samples, q/qd/qdd/τ and tool poses: 2.96 MB):

* **compute**: ``robolang.motion.compute`` in this process (plan, torques, tool poses,
  check) — the cheapest way to have the trajectory without a cache;
* **miss**: ``Precompute.trajectory`` with an empty cache and a real server process
  (round trip, validation, check, storing the entry);
* **hit, memory**: ``Precompute.trajectory`` again (key, lookup; nothing re-derived);
* **hit, disk**: a fresh cache object on the same directory each time (read, XXH3-64 digest
  of header and arrays, the sampled re-derivation; file in the page cache);
* **pieces** of one disk hit, each measured alone: the key, the read, the digest, the rest
  of the decoding, the finite test, the sampled re-derivation (as a disk hit runs it: its
  samples from ``os.urandom``, without the finite test, which the read does);
* **store**: ``TrajectoryCache.put`` of the entry — what the motion waits for — with the
  file written in the call (fsync, rename) and with the background writer the controller
  uses (the write then follows off the motion's path).

Whole command (`python -m robolang check`, a subprocess each, wall time):

* **floor**: a motion-free program (``IPRETRAJ`` / ``QPRETRAJ``): start-up, parsing, the
  embedded server's start and stop;
* **cold**: six 10 s motions (three JPOS, three CPOS) with an empty cache directory;
* **warm**: the same with the directory the cold run filled.

The same three in this process through ``robolang.cli.main`` with ``--server`` pointing at
the running server (no process start, so far less noise above the floor).

Best of ``--repeat`` (20× that for the in-process figures), with the spread (best /
median) printed; the machine's load is printed with the table. The process keeps freed
memory for reuse (:func:`robolang.memory.retain_freed_memory`), as ``robolang``'s own
processes do.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from robolang.control import cache as cache_mod  # noqa: E402
from robolang.control.cache import TrajectoryCache, cache_key  # noqa: E402
from robolang.control.experiments import thesis_robot  # noqa: E402
from robolang.control.precompute import (Precompute, SystemSamples,  # noqa: E402
                                         verify_sampled)
from robolang.memory import retain_freed_memory  # noqa: E402
from robolang.motion import CartesianRequest, JointRequest, compute  # noqa: E402
from robolang.server import start_local_server  # noqa: E402

A = (794.20, 4.76, 718.94, 5.97, -78.21)
B = (928.58, 0.00, 1122.93, 5.97, -78.21)
C = (879.46, -165.49, 1381.27, 5.11, -77.89)

SIX = """10 IPRETRAJ
20 JPOS 794.20 4.76 718.94 5.97 -78.21 10
30 JPOS 928.58 0.00 1122.93 5.97 -78.21 10
40 JPOS 794.20 4.76 718.94 5.97 -78.21 10
50 CPOS 879.46 -165.49 1381.27 5.11 -77.89 10
60 CPOS 794.20 4.76 718.94 5.97 -78.21 10
70 CPOS 879.46 -165.49 1381.27 5.11 -77.89 10
80 QPRETRAJ
90 END
"""
FLOOR = "10 IPRETRAJ\n20 QPRETRAJ\n30 END\n"


def _pose(robot, tg):
    return robot.target_to_pose(np.array(tg[:3]) / 1000.0, np.radians(tg[3]), np.radians(tg[4]))


def motions(robot):
    """``{name: (request, points)}``: a 10 s JPOS home → A and a 10 s CPOS A → C."""
    q0 = np.asarray(robot.home(), dtype=float)
    qa = robot.ikine(_pose(robot, A), q0=q0)
    qc = robot.ikine(_pose(robot, C), q0=qa)
    joint = JointRequest(np.stack([q0, qa]), np.array([10.0]))
    cart = CartesianRequest(np.stack([robot.fkine(qa), _pose(robot, C)]), np.array([10.0]), qa)
    return {"10 s JPOS": (joint, joint.points), "10 s CPOS": (cart, np.stack([qa, qc]))}


def in_process(robot, server, repeat):
    """Per motion: (compute, miss, memory hit, disk hit), each ``(best, median)`` s. The
    compute and the two hits are measured interleaved (one of each per round), so that the
    machine's load weighs on all three alike."""
    rows = []
    for name, (req, points) in motions(robot).items():
        with tempfile.TemporaryDirectory() as d:
            misses = []
            for i in range(max(3, repeat // 4)):
                for sub in Path(d).iterdir():
                    for f in sub.iterdir():
                        f.unlink()
                pc = Precompute(robot, server=server, cache=TrajectoryCache(d))
                pc.connect()
                t = time.perf_counter()
                ans = pc.trajectory(req, points)
                misses.append(time.perf_counter() - t)
                assert ans.source == "server"
                pc.close()
            pc = Precompute(robot, cache=TrajectoryCache(d))
            pc.state = "down"                            # never asks a server
            assert pc.trajectory(req, points).source == "cache"
            comp, mem, disk = [], [], []
            clocks = (time.perf_counter, time.process_time)
            for _ in range(repeat):
                t = [c() for c in clocks]
                compute(robot, req)
                comp.append([c() - t0 for c, t0 in zip(clocks, t)])
                t = [c() for c in clocks]
                ans = pc.trajectory(req, points)
                mem.append([c() - t0 for c, t0 in zip(clocks, t)])
                assert ans.source == "cache"
                fresh = Precompute(robot, cache=TrajectoryCache(d))
                fresh.state = "down"
                t = [c() for c in clocks]
                ans = fresh.trajectory(req, points)
                disk.append([c() - t0 for c, t0 in zip(clocks, t)])
                assert ans.source == "cache"
            alone = []                   # the disk hit again and again, nothing between
            for _ in range(repeat):
                fresh = Precompute(robot, cache=TrajectoryCache(d))
                fresh.state = "down"
                t = time.perf_counter()
                fresh.trajectory(req, points)
                alone.append(time.perf_counter() - t)
        best = lambda x, j=0: (min(v[j] for v in x), statistics.median(v[j] for v in x))
        rows.append((name, best(comp), (min(misses), statistics.median(misses)), best(mem),
                     best(disk), best(comp, 1), best(mem, 1), best(disk, 1),
                     (min(alone), statistics.median(alone))))
    return rows


def _best(f, n):
    """``(best, median)`` wall seconds of ``n`` calls of ``f``."""
    ts = []
    for _ in range(n):
        t = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t)
    return min(ts), statistics.median(ts)


def pieces(robot, repeat):
    """The pieces of one disk hit of the JPOS entry, each alone (best of ``repeat``), and
    the store: ``{name: (best, median)}`` s."""
    req, points = motions(robot)["10 s JPOS"]
    traj = compute(robot, req)
    out = {}
    with tempfile.TemporaryDirectory() as d:
        pc = Precompute(robot, cache=TrajectoryCache(d))
        key = cache_key(robot, req)
        verdict = pc.verdict_key(req)
        pc.cache.put(key, traj, verdict)
        path = pc.cache.path(key)
        data = cache_mod.read_entry_file(path)
        _, stored, _ = cache_mod.decode_entry(data, key)
        samples = SystemSamples()
        view = memoryview(data)[24:]
        fields = [getattr(stored, f) for f in ("t", "q", "qd", "qdd", "tau", "T")]
        out["key"] = _best(lambda: cache_key(robot, req, fingerprint=pc.fingerprint), repeat)
        out["read"] = _best(lambda: cache_mod.read_entry_file(path), repeat)
        out["digest"] = _best(lambda: cache_mod._digest(view), repeat)
        out["read, digest and finite test in one pass (as a hit reads)"] = _best(
            lambda: cache_mod.read_entry(path), repeat)
        out["decode"] = _best(lambda: cache_mod.decode_entry(data, key, check_digest=False),
                              repeat)
        flat = [np.ravel(a) for a in fields]
        out["finite test"] = _best(lambda: [np.einsum("i->", a) for a in flat], repeat)
        out["re-derivation"] = _best(lambda: verify_sampled(robot, stored, req, points, samples,
                                                            finite=False), repeat)
        for name, background in (("store, write in the call", False),
                                 ("store, background write", True)):
            c = TrajectoryCache(Path(d) / name[:5] / str(background), background=background)
            ts = []
            for i in range(max(5, repeat // 5)):
                t = time.perf_counter()
                c.put(f"{i % 100:02d}" + key[2:], traj, verdict)
                ts.append(time.perf_counter() - t)
                c.flush()
            out[name] = (min(ts), statistics.median(ts))
    return out


def _check(path, cache_dir):
    """Wall time and CPU time (user + system of the command and of the server process it
    starts and waits for) of one ``robolang check``."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "robolang", "check", str(path), "--cache-dir",
                        str(cache_dir)], capture_output=True, text=True, env=env, timeout=300)
    dt = time.perf_counter() - t
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if p.returncode != 0:
        raise SystemExit(f"robolang check failed: {p.stdout}{p.stderr}")
    return dt, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)


def whole_command(repeat):
    """``{"floor"|"cold"|"warm": {"wall"|"cpu": (best, median)}}``."""
    runs = {k: [] for k in ("floor", "cold", "warm")}
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        six, floor = d / "six.rob", d / "floor.rob"
        six.write_text(SIX)
        floor.write_text(FLOOR)
        for i in range(repeat):
            cache = d / f"cache{i}"
            runs["floor"].append(_check(floor, cache))
            runs["cold"].append(_check(six, cache))
            runs["warm"].append(_check(six, cache))
    return {k: {m: (min(x[j] for x in v), statistics.median(x[j] for x in v))
                for j, m in enumerate(("wall", "cpu"))} for k, v in runs.items()}


def check_in_process(server, repeat):
    """``robolang check`` through ``robolang.cli.main`` in this process against the running
    server (no process start): ``{"floor"|"cold"|"warm": (best, median)}`` wall seconds,
    the three measured in turn in each round."""
    import contextlib
    import io
    from robolang.cli import main as cli
    runs = {k: [] for k in ("floor", "cold", "warm")}
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        six, floor = d / "six.rob", d / "floor.rob"
        six.write_text(SIX)
        floor.write_text(FLOOR)
        for i in range(repeat):
            cache = d / f"cache{i}"
            for k, prog in (("floor", floor), ("cold", six), ("warm", six)):
                out = io.StringIO()
                t = time.perf_counter()
                with contextlib.redirect_stdout(out):
                    code = cli(["check", str(prog), "--cache-dir", str(cache), "--server",
                                server])
                runs[k].append(time.perf_counter() - t)
                if code != 0 or "OK" not in out.getvalue():
                    raise SystemExit(f"robolang check failed: {out.getvalue()}")
    return {k: (min(v), statistics.median(v)) for k, v in runs.items()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    retain_freed_memory()
    load0 = os.getloadavg()
    robot = thesis_robot()
    proc, host, port = start_local_server(timeout=30)
    try:
        rows = in_process(robot, f"{host}:{port}", 20 * args.repeat)
        parts = pieces(robot, 10 * args.repeat)
        inproc = check_in_process(f"{host}:{port}", 4 * args.repeat)
    finally:
        proc.stop()
    runs = whole_command(args.repeat)
    ms = lambda p: f"{p[0] * 1e3:.3f} ms ({p[1] * 1e3:.3f})"
    print(f"machine: {os.cpu_count()} cores, load average before/after "
          f"{load0[0]:.1f}/{os.getloadavg()[0]:.1f}\n")
    print("| motion | compute in-process | miss (server) | hit, memory | hit, disk | "
          "compute / memory hit | compute / disk hit |")
    print("|---|---|---|---|---|---|---|")
    for name, comp, miss, mem, disk, *_ in rows:
        print(f"| {name} | {ms(comp)} | {ms(miss)} | {ms(mem)} | {ms(disk)} | "
              f"{comp[0] / mem[0]:.0f}× | {comp[0] / disk[0]:.1f}× |")
    print(f"\n(wall time, best of {20 * args.repeat}, median in parentheses)\n")
    print("| motion | hit, disk, one after another (no compute between) | compute / that |")
    print("|---|---|---|")
    for name, comp, *_, alone in rows:
        print(f"| {name} | {ms(alone)} | {comp[0] / alone[0]:.1f}× |")
    print("\n(the same disk hit without a compute before it that evicts the CPU caches)\n")
    print("| motion, CPU time of this process | compute | hit, memory | hit, disk | "
          "compute / memory hit | compute / disk hit |")
    print("|---|---|---|---|---|---|")
    for name, *_, comp, mem, disk, _alone in rows:
        print(f"| {name} | {ms(comp)} | {ms(mem)} | {ms(disk)} | "
              f"{comp[0] / max(mem[0], 1e-9):.0f}× | {comp[0] / max(disk[0], 1e-9):.1f}× |")
    print("\n(CPU time: what other processes take of the machine is left out; "
          "`time.process_time`, coarse for the memory hit)\n")
    print(f"| one disk hit of the 10 s JPOS, piece by piece, each alone (best of "
          f"{10 * args.repeat}, median) | wall |")
    print("|---|---|")
    for k, v in parts.items():
        print(f"| {k} | {ms(v)} |")
    print("\n(the read, digest and finite test are one pass in a hit, `cache.read_entry`; a "
          "store is the motion's wait for its entry: the in-memory copy, and the file's write "
          "and fsync when not in the background)\n")
    print(f"| `robolang check`, six 10 s motions (best of {args.repeat}, median) | wall | CPU |")
    print("|---|---|---|")
    s = lambda p: f"{p[0]:.3f} s ({p[1]:.3f} s)"
    names = {"floor": "floor (IPRETRAJ, QPRETRAJ only)", "cold": "cold cache",
             "warm": "warm cache"}
    for k in ("floor", "cold", "warm"):
        print(f"| {names[k]} | {s(runs[k]['wall'])} | {s(runs[k]['cpu'])} |")
    cells = []
    for m in ("wall", "cpu"):
        c = runs["cold"][m][0] - runs["floor"][m][0]
        w = runs["warm"][m][0] - runs["floor"][m][0]
        cells.append(f"{c * 1e3:.0f} ms / {w * 1e3:.0f} ms = "
                     + (f"{c / w:.0f}×" if w > 0 else "warm at the floor"))
    print(f"| above the floor: cold / warm | {cells[0]} | {cells[1]} |")
    print(f"\n| `robolang check` in-process, `--server` running (best of {4 * args.repeat}, "
          f"median) | wall |")
    print("|---|---|")
    for k in ("floor", "cold", "warm"):
        print(f"| {names[k]} | {inproc[k][0] * 1e3:.1f} ms ({inproc[k][1] * 1e3:.1f} ms) |")
    c = inproc["cold"][0] - inproc["floor"][0]
    w = inproc["warm"][0] - inproc["floor"][0]
    print(f"| above the floor: cold / warm | {c * 1e3:.1f} ms / {w * 1e3:.1f} ms = "
          + (f"{c / w:.0f}× |" if w > 0 else "warm at the floor |"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
