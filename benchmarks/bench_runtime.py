"""Runtime benchmark (docs/control.md; not a test): simulation speed, cache-hit latency, server trips.

    python benchmarks/bench_runtime.py [--repeat N] [--against REV] [--scaled-time]

Measures, on the thesis program (programs/thesis.rob) at a 1 kHz servo rate:

* simulation speed: simulated seconds per wall-clock second of the servo + plant loop
  (and of the whole program, server round trips and recording included);
* integration accuracy of the plant against its substep count (tool-path difference to 8
  substeps, mm) with the speed of each;
* cache-hit latency: a hit in memory and a hit from the disk directory (fresh cache object);
* server round trip: the two thesis motions computed by a real server process.

Prints a Markdown table (best of ``--repeat`` runs) and the cost of one servo step statement
by statement. ``--against REV`` also times the servo loop of ``robolang/control/servo.py`` at
the git revision ``REV`` side by side with this one (and checks that both give the same
numbers); ``--scaled-time`` times a study of the loop with time in substep units
(fewer calls, different roundings; not used). The servo step is timed for the compiled loop
(``robolang.control._servoloop``, when built), the Python loop and the floor in one run, and
the thesis program with each of the two loops.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from robolang.control import Controller, TrajectoryCache, cache_key  # noqa: E402
from robolang.control.experiments import run_thesis, thesis_robot  # noqa: E402
from robolang.server import start_local_server  # noqa: E402

from robolang.memory import retain_freed_memory

retain_freed_memory()   # as the robolang command does (docs/performance.md, page faults)


def bench_thesis(robot, server, repeat, substeps=2, impls=(None,)):
    """Best of ``repeat`` runs, each measure on its own: (sim, servo wall, run wall, rec, cpu)
    per servo loop in ``impls`` (``ServoLoop``'s ``impl``, through ROBOLANG_SERVO_LOOP;
    None: the default), the loops taking turns round by round. Returns ``{impl: tuple}``."""
    import os

    from robolang.control.servo import SERVO_LOOP_ENV
    best = {i: [None, float("inf"), float("inf"), None, float("inf")] for i in impls}
    saved = os.environ.get(SERVO_LOOP_ENV)
    try:
        for _ in range(repeat):
            for impl in impls:
                if impl is None:
                    os.environ.pop(SERVO_LOOP_ENV, None)
                else:
                    os.environ[SERVO_LOOP_ENV] = impl
                c = Controller(robot, server=server, substeps=substeps)
                t0 = time.perf_counter()
                rep = run_thesis(c, settle=0.0)["program"]
                wall = time.perf_counter() - t0
                b = best[impl]
                b[0], b[3] = rep["simulated_time_s"], c.recording()
                c.close()
                b[1] = min(b[1], rep["servo_wall_s"])
                b[2] = min(b[2], wall)
                b[4] = min(b[4], rep["servo_cpu_s"])
    finally:
        if saved is None:
            os.environ.pop(SERVO_LOOP_ENV, None)
        else:
            os.environ[SERVO_LOOP_ENV] = saved
    return {i: tuple(b) for i, b in best.items()}


def bench_cache(robot, server, repeat):
    c = Controller(robot, server=server)
    run_thesis(c, settle=0.0)
    c.close()
    cache = c.cache
    keys = list(cache._mem)
    with tempfile.TemporaryDirectory() as d:
        disk = TrajectoryCache(d)
        for k in keys:
            disk.put(k, cache._mem[k])
        mem_t, disk_t, key_t = [], [], []
        for _ in range(repeat * 20):
            t0 = time.perf_counter()
            cache.get(keys[0])
            mem_t.append(time.perf_counter() - t0)
            fresh = TrajectoryCache(d)
            t0 = time.perf_counter()
            fresh.get(keys[1])
            disk_t.append(time.perf_counter() - t0)
        from robolang.motion import JointRequest
        req = JointRequest(np.zeros((3, 5)), np.array([2.0, 3.0]))
        fp = robot.fingerprint()
        for _ in range(repeat * 20):
            t0 = time.perf_counter()
            cache_key(robot, req, fingerprint=fp)
            key_t.append(time.perf_counter() - t0)
    return min(mem_t), min(disk_t), min(key_t)


def servo_module_at(rev):
    """``robolang/control/servo.py`` as it is at git revision ``rev``, loaded as a module."""
    import importlib.util
    import subprocess
    root = Path(__file__).resolve().parents[1]
    text = subprocess.run(["git", "show", f"{rev}:robolang/control/servo.py"], cwd=root,
                          check=True, capture_output=True, text=True, timeout=30).stdout
    path = Path(tempfile.mkdtemp()) / "servo_at_rev.py"
    path.write_text(text)
    spec = importlib.util.spec_from_file_location("robolang.control._servo_at_rev", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


def bench_servo_step(robot, repeat, m=5000, against=None):
    """Servo + plant per step — the compiled loop and the Python loop — against two
    ``pin.aba`` calls (the floor with 2 substeps), interleaved, best of ``repeat``, in wall
    time and in the thread's CPU time (which does not count waiting for a core on a shared
    machine). Checks that the two loops (and the loop at ``against``) give the same bits.

    Returns ``{(clock, name): [µs per step, one per round]}`` with clock ``"wall"`` or
    ``"cpu"`` and name ``"compiled"`` (when built), ``"python"``, ``"against"``, ``"floor"``.
    """
    import pinocchio as pin

    from robolang.control.plant import Plant, plant_robot
    from robolang.control.servo import ServoLoop, compiled_loop_available, tune_gains
    plant = Plant(plant_robot(robot, "masses"), substeps=2)
    gains = tune_gains(robot)
    q0 = np.asarray(robot.home(), dtype=float)
    t = np.arange(m) * 1e-3
    q_ref = q0 + 0.3 * np.sin(t)[:, None]
    qd_ref = 0.3 * np.cos(t)[:, None] * np.ones(robot.n)
    tau = robot.rne(q_ref, qd_ref, 0 * q_ref, armature=True, friction=True)
    loops = {"python": ServoLoop(plant, gains, robot.tau_max, impl="python")}
    if compiled_loop_available():
        loops["compiled"] = ServoLoop(plant, gains, robot.tau_max, impl="compiled")
    else:
        print("robolang.control._servoloop is not built: the compiled loop is not timed")
    if against is not None:
        loops["against"] = servo_module_at(against).ServoLoop(plant, gains, robot.tau_max)

    def x0():
        return np.concatenate([q0, np.zeros(robot.n)])

    ref = loops["python"].run(x0(), q_ref, qd_ref, tau)
    for name, loop in loops.items():
        if name != "python":
            got = loop.run(x0(), q_ref, qd_ref, tau)
            same = (np.array_equal(got.q.view(np.uint64), ref.q.view(np.uint64))
                    and np.array_equal(got.tau.view(np.uint64), ref.tau.view(np.uint64)))
            label = f"loop at {against}" if name == "against" else "compiled loop"
            print(f"{label}: q and tau {'bit-identical' if same else 'DIFFER'} to the Python "
                  f"loop's")

    def floor():
        x = x0()
        q, qd, f = x[:robot.n], x[robot.n:], np.zeros(robot.n)
        model, data, aba = plant.model, plant.data, pin.aba
        for _ in range(m):
            aba(model, data, q, qd, f)
            aba(model, data, q, qd, f)

    fns = [(name, (lambda lp=loop: lp.run(x0(), q_ref, qd_ref, tau)))
           for name, loop in loops.items()] + [("floor", floor)]
    times = {(clock, name): [] for clock in ("wall", "cpu") for name, _ in fns}
    for _ in range(repeat):
        for name, fn in fns:
            t0, c0 = time.perf_counter(), time.thread_time()
            fn()
            t1, c1 = time.perf_counter(), time.thread_time()
            times["wall", name].append((t1 - t0) / m * 1e6)
            times["cpu", name].append((c1 - c0) / m * 1e6)
    return times


def scaled_time_run(loop, x, q_ref, qd_ref, tau_ff):
    """The servo loop with time in units of the substep ``h`` (a study, not used): state
    ``[q; w]`` with ``w = h·q̇``, so that ABA on a model whose gravity is ``h²·g``, given
    ``h²·τ``, returns ``h²·q̈`` and each Euler substep is two additions (no products by
    ``h``). The same dynamics; the roundings differ. 2 substeps only.

    Returns ``(q (m, n), tau (m, n))``; ``x`` changed in place.
    """
    import pinocchio as pin

    from robolang.control.servo import _clip
    plant, g = loop.plant, loop.gains
    assert plant.substeps == 2
    n, h = loop.n, plant.h
    h2 = h * h
    model = pin.Model(plant.model)
    model.gravity.linear = plant.model.gravity.linear * h2
    data = model.createData()
    c = (q_ref * g.Kp + qd_ref * (g.Kd + g.Kff) + tau_ff) * h2
    m = len(c)
    zero = np.zeros((n, n))
    D = np.vstack([np.hstack([np.diag(g.Kp * h2), np.diag(g.Kd * h)]),
                   np.hstack([zero, np.diag(plant.viscous * h)]),
                   np.hstack([zero, np.diag(np.full(n, plant.inv_eps / h))])])
    lo, hi, cmean = loop.lo * h2, loop.hi * h2, plant.coulomb_mean * h2
    X = np.empty((m + 1, 2 * n))
    X[0, :n], X[0, n:] = x[:n], x[n:] * h
    T = np.empty((m, n))
    y = np.empty(3 * n)
    kx, vq, th = y[:n], y[n:2 * n], y[2 * n:]
    f, cth, s = np.empty(n), np.empty(n), np.empty(2 * n)
    sq, sw = s[:n], s[n:]
    XQ, XW = X[:, :n], X[:, n:]
    dot, subtract, clip, tanh, mul, add, aba = (np.dot, np.subtract, _clip, np.tanh,
                                                np.multiply, np.add, pin.aba)
    for xk, q, w, qn, wn, ck, u in zip(X, XQ, XW, XQ[1:], XW[1:], c, T):
        dot(D, xk, y)
        subtract(ck, kx, u)
        clip(u, lo, hi, u)
        tanh(th, th)
        mul(cmean, th, cth)
        add(vq, cth, f)
        subtract(u, f, f)
        add(w, aba(model, data, q, w, f), sw)
        add(q, sw, sq)
        add(sw, aba(model, data, sq, sw, f), wn)
        add(sq, wn, qn)
    x[:n], x[n:] = X[m, :n], X[m, n:] / h
    return X[:m, :n].copy(), T / h2


def bench_scaled_time(robot, repeat, m=5000):
    """:func:`scaled_time_run` against ``ServoLoop.run`` (its Python loop, which the study
    would change) and the floor (thread CPU time, interleaved, best of ``repeat``): (loop µs,
    scaled µs, floor µs, max |Δq| rad, max |Δτ| N·m)."""
    import pinocchio as pin

    from robolang.control.plant import Plant, plant_robot
    from robolang.control.servo import ServoLoop, tune_gains
    plant = Plant(plant_robot(robot, "masses"), substeps=2)
    loop = ServoLoop(plant, tune_gains(robot), robot.tau_max, impl="python")
    q0 = np.asarray(robot.home(), dtype=float)
    t = np.arange(m) * 1e-3
    q_ref = q0 + 0.3 * np.sin(t)[:, None]
    qd_ref = 0.3 * np.cos(t)[:, None] * np.ones(robot.n)
    tau = robot.rne(q_ref, qd_ref, 0 * q_ref, armature=True, friction=True)
    x0 = np.concatenate([q0, np.zeros(robot.n)])
    ref = loop.run(x0.copy(), q_ref, qd_ref, tau)
    q, tq = scaled_time_run(loop, x0.copy(), q_ref, qd_ref, tau)
    dq, dt = float(np.abs(q - ref.q).max()), float(np.abs(tq - ref.tau).max())

    def floor():
        x = x0.copy()
        qq, qd, f = x[:robot.n], x[robot.n:], np.zeros(robot.n)
        for _ in range(m):
            pin.aba(plant.model, plant.data, qq, qd, f)
            pin.aba(plant.model, plant.data, qq, qd, f)

    fns = (lambda: loop.run(x0.copy(), q_ref, qd_ref, tau),
           lambda: scaled_time_run(loop, x0.copy(), q_ref, qd_ref, tau), floor)
    best = [float("inf")] * 3
    for _ in range(repeat):
        for i, fn in enumerate(fns):
            c0 = time.thread_time()
            fn()
            best[i] = min(best[i], (time.thread_time() - c0) / m * 1e6)
    return (*best, dq, dt)


def bench_step_lines(robot, number=20000, repeat=7):
    """Per-statement cost of one servo step (2 substeps), µs: each statement of the loop of
    :meth:`ServoLoop.run` timed on its own (``timeit``, best of ``repeat``, thread CPU time)
    on the loop's own buffers. Returns ``[(statement, calls per step, µs per call)]``."""
    import timeit

    import pinocchio as pin

    from robolang.control.plant import Plant, plant_robot
    from robolang.control.servo import ServoLoop, _clip, tune_gains
    plant = Plant(plant_robot(robot, "masses"), substeps=2)
    loop = ServoLoop(plant, tune_gains(robot), robot.tau_max, impl="python")
    n, m = robot.n, 2000
    x = np.concatenate([robot.home(), np.zeros(n)])
    c, T, Q = np.zeros((m, n)), np.zeros((m, n)), np.zeros((m, n))
    y = np.zeros(3 * n)                 # zeros, not np.empty: no subnormal garbage
    g = dict(x=x, Q=Q, c=c, T=T, m=m, D=loop._D, y=y, kx=y[:n], vq=y[n:2 * n],
             th=y[2 * n:], f=np.zeros(n), tmp=np.zeros(n), cth=np.zeros(n),
             dot=np.dot, subtract=np.subtract, clip=_clip, tanh=np.tanh, mul=np.multiply,
             add=np.add, copyto=np.copyto, lo=loop.lo, hi=loop.hi, cmean=plant.coulomb_mean,
             h=np.full(n, plant.h), aba=pin.aba, model=plant.model, data=plant.data,
             q=x[:n], qd=x[n:], ck=c[0], u=T[0], qk=Q[0], should_stop=None, sub=range(2))
    skeleton = ("for k, ck, u, qk in zip(range(m), c, T, Q):\n"
                "    if should_stop is not None and should_stop(): break\n"
                "    for _ in sub: pass")
    rows = [("loop: iteration, 3 row views, stop check, substep loop", 1, skeleton, m)]
    for stmt, calls in (("dot(D, x, y)", 1), ("subtract(ck, kx, u)", 1),
                        ("clip(u, lo, hi, u)", 1), ("copyto(qk, q)", 1), ("tanh(th, th)", 1),
                        ("mul(cmean, th, cth)", 1), ("add(vq, cth, f)", 1),
                        ("subtract(u, f, f)", 1), ("aba(model, data, q, qd, f)", 2),
                        ("mul(qd, h, tmp)", 4), ("add(qd, tmp, qd)", 4)):
        rows.append((stmt, calls, stmt, 1))
    out = []
    for label, calls, stmt, per in rows:
        t = min(timeit.repeat(stmt, globals=g, number=max(1, number // per), repeat=repeat,
                              timer=time.thread_time))
        out.append((label, calls, t / (max(1, number // per) * per) * 1e6))
    return out


def bench_cli(repeat):
    """``robolang run programs/thesis.rob --no-cache`` in fresh processes, the compiled and
    the Python loop taking turns (ROBOLANG_SERVO_LOOP): ``{impl: ([wall s], [CPU s])}``, the
    CPU time of the process and the children it waited for (the embedded server)."""
    import os
    import resource
    import subprocess

    from robolang.control.servo import SERVO_LOOP_ENV, compiled_loop_available
    root = Path(__file__).resolve().parents[1]
    impls = ("compiled", "python") if compiled_loop_available() else ("python",)
    out = {i: ([], []) for i in impls}
    cmd = [sys.executable, "-m", "robolang", "run", "programs/thesis.rob", "--no-cache"]
    for _ in range(repeat):
        for impl in impls:
            env = dict(os.environ, PYTHONPATH=str(root), **{SERVO_LOOP_ENV: impl})
            r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
            t0 = time.perf_counter()
            subprocess.run(cmd, cwd=root, env=env, check=True, capture_output=True,
                           timeout=120)
            wall = time.perf_counter() - t0
            r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
            out[impl][0].append(wall)
            out[impl][1].append(r1.ru_utime + r1.ru_stime - r0.ru_utime - r0.ru_stime)
    return out


def bench_prefetch(robot, server):
    """The thesis program paced to wall-clock time with prefetch, cache cold: the time the
    robot waited for the generator, in total and at each motion."""
    c = Controller(robot, server=server, realtime=True, prefetch=True)
    try:
        rep = run_thesis(c, settle=0.0)
    finally:
        c.close()
    return (rep["program"]["generator_wait_s"],
            [m["generator_wait_s"] for m in rep["motions"]],
            [m["compute_s"] for m in rep["motions"]],
            [m["duration_s"] for m in rep["motions"]])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--scaled-time", action="store_true", help="also time the servo loop "
                    "with time in substep units (a study; it rounds differently)")
    ap.add_argument("--against", metavar="REV", help="also time the servo loop at this git "
                    "revision (e.g. 3cfc51e), side by side")
    args = ap.parse_args(argv)
    import os
    load0 = os.getloadavg()
    robot = thesis_robot()
    proc, host, port = start_local_server(timeout=30)
    server = f"{host}:{port}"
    try:
        rows = []
        from robolang.control.servo import compiled_loop_available
        impls = ("compiled", "python") if compiled_loop_available() else ("python",)
        thesis = bench_thesis(robot, server, args.repeat, impls=impls)
        recs = []
        for impl in impls:
            sim, servo, wall, rec, cpu = thesis[impl]
            recs.append(rec)
            rows.append((f"thesis program, servo + plant loop (2 substeps), {impl} loop",
                         f"{sim / cpu:.0f}× real time in CPU time",
                         f"{sim:.1f} s simulated in {servo:.3f} s wall ({sim / servo:.0f}×), "
                         f"{cpu:.3f} s CPU; {servo / (sim / 0.001) * 1e6:.1f} µs wall per "
                         f"servo step"))
            rows.append((f"thesis program, whole run (server, check, recording), {impl} loop",
                         f"{sim / wall:.0f}× real time", f"{wall:.3f} s wall"))
        if len(recs) == 2:
            same = all(np.array_equal(getattr(recs[0], k), getattr(recs[1], k))
                       for k in ("q", "tau"))
            print(f"thesis program: recorded q and tau of the two loops "
                  f"{'identical' if same else 'DIFFER'}")
        ref = None
        paths = {}
        for sub in (8, 4, 2, 1):
            s, sv, _, r, _ = bench_thesis(robot, server, 1 if sub == 8 else args.repeat,
                                          sub)[None]
            paths[sub] = (robot.fkine(r.q)[:, :3, 3], s / sv)
        ref = paths[8][0]
        for sub in (1, 2, 4):
            diff = np.max(np.linalg.norm(paths[sub][0] - ref, axis=1)) * 1000.0
            rows.append((f"plant with {sub} substep{'s' if sub > 1 else ''} vs 8",
                         f"{paths[sub][1]:.0f}× real time",
                         f"tool path differs by at most {diff:.4f} mm"))
        steps = bench_servo_step(robot, max(args.repeat, 5), against=args.against)
        names = [("compiled", "compiled loop (shipped)"), ("python", "Python loop"),
                 ("against", f"loop at {args.against}")]
        for clock, what in (("cpu", "thread CPU time"), ("wall", "wall time")):
            tf = steps[clock, "floor"]
            for name, label in names:
                if (clock, name) not in steps:
                    continue
                ts = steps[clock, name]
                rows.append((f"servo + plant per step, {label}, vs two pin.aba (the floor), "
                             f"{what}", f"{min(ts) / min(tf):.2f}× the floor",
                             f"{min(ts):.2f} µs (median {statistics.median(ts):.2f}, worst "
                             f"{max(ts):.2f}) vs {min(tf):.2f} µs (median "
                             f"{statistics.median(tf):.2f}, worst {max(tf):.2f}); best of "
                             f"{len(ts)}"))
        if args.scaled_time:
            lp, sc, fl, dq, dtau = bench_scaled_time(robot, max(args.repeat, 5))
            rows.append(("study: time in substep units (not used), thread CPU time",
                         f"{sc / fl:.2f}× the floor",
                         f"{sc:.2f} µs vs the Python loop {lp:.2f} µs ({lp / fl:.2f}×), floor "
                         f"{fl:.2f} µs; differs by {dq:.1e} rad in q, {dtau:.1e} N·m in τ"))
        for impl, (walls, cpus) in bench_cli(args.repeat).items():
            rows.append((f"`robolang run programs/thesis.rob --no-cache`, {impl} loop",
                         f"{min(walls):.3f} s wall",
                         f"median {statistics.median(walls):.3f}, worst {max(walls):.3f} s; "
                         f"CPU {min(cpus):.3f} s (median {statistics.median(cpus):.3f}); "
                         f"fresh processes, best of {len(walls)}"))
        total, waits, computes, durations = bench_prefetch(robot, server)
        rows.append(("--realtime with prefetch, thesis program, cold cache",
                     f"robot waited {total:.3f} s",
                     "per motion waited " + ", ".join(f"{w:.3f}" for w in waits)
                     + " s; computed in " + ", ".join(f"{x:.3f}" for x in computes)
                     + " s; moving " + ", ".join(f"{d:.1f}" for d in durations) + " s"))
        mem, disk, key = bench_cache(robot, server, args.repeat)
        rows.append(("cache hit, memory (key + lookup)", f"{(mem + key) * 1e6:.1f} µs",
                     f"key {key * 1e6:.1f} µs (SHA-256 of fingerprint + request), "
                     f"lookup {mem * 1e6:.1f} µs"))
        rows.append(("cache hit, disk (fresh cache, 5 s trajectory .npz)",
                     f"{disk * 1e3:.2f} ms", ""))
        c = Controller(robot, server=server)
        c.ipretraj()
        trips = []
        from robolang.motion import JointRequest
        q0 = robot.home()
        q1 = c._ik((794.20, 4.76, 718.94, 5.97, -78.21), q0)
        for _ in range(args.repeat * 3):
            req = JointRequest(np.stack([q0, q1]), np.array([10.0]))
            t0 = time.perf_counter()
            c.precompute.client.compute(req)
            trips.append(time.perf_counter() - t0)
        c.close()
        rows.append(("server round trip, 10 s joint trajectory (10 001 samples)",
                     f"{min(trips) * 1e3:.1f} ms", f"median {statistics.median(trips) * 1e3:.1f} ms"))
    finally:
        proc.stop()
    import os
    print(f"machine: {os.cpu_count()} cores, load average before/after "
          f"{load0[0]:.1f}/{os.getloadavg()[0]:.1f}\n")
    print("| measurement | result | detail |")
    print("|---|---|---|")
    for r in rows:
        print(f"| {r[0]} | {r[1]} | {r[2]} |")
    lines = bench_step_lines(robot)
    print("\nOne step of the Python loop, statement by statement (thread CPU time, best of "
          "7):\n")
    print("| statement | per step | µs per call | µs per step |")
    print("|---|---:|---:|---:|")
    for label, calls, us in lines:
        print(f"| `{label}` | {calls} | {us:.3f} | {calls * us:.2f} |")
    print(f"| total | | | {sum(calls * us for _, calls, us in lines):.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
