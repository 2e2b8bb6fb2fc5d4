"""Trajectory engine vs roboticstoolbox-python, same motions, same robot, same run.

    python benchmarks/bench_motion.py            # the headline cases and the 1k/10k/100k table
    python benchmarks/bench_motion.py --quick    # 1k and 10k only
    python benchmarks/bench_motion.py --million  # and 1M samples (ours only: linearity)
    python benchmarks/bench_motion.py --million --ours-only   # the linearity check alone

Robot: robolang's IRB-6 (load("irb6")) and a roboticstoolbox ``DHRobot`` built from the
same 20-column table (DH, masses, centres, inertias, Jm, G, B, Tc) and the same tool.

* JPOS-like: 4 via segments (5 points), 10 s. Ours: ``joint_via`` + ``with_dynamics``
  (rne with armature and friction, and fkine). Toolbox: ``mstraj`` + ``rne``.
* CPOS-like: one straight line in the arm's vertical plane, 4 s. Ours: ``cartesian_via`` (Paul's drive transform, the
  IRB-6's batched closed-form IK at every sample, differences) + ``with_dynamics``.
  Toolbox: ``ctraj`` + ``ETS.ik_LM`` (its fastest documented IK: the compiled C++
  Levenberg–Marquardt of the robot's ETS, one call per pose, warm-started from the
  previous solution) + ``np.gradient`` + ``rne``. (``ikine_LM`` is the Python solver,
  about 50 times slower: not the peer's fastest path, not used.)

Minor page faults per call (``resource.getrusage``) are printed for ours.

Sample counts are set by dt on the same motion (N = duration/dt). Timing: best of a few
repeats with ``time.perf_counter``; the headline cases in interleaved rounds, each round the
time per call over a loop of at least 50 ms, wall and process CPU time (a single call of a
few ms can miss a second thread's CPU time: see ``per_call``); printed, never asserted.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from robolang.motion import cartesian_via, joint_via, with_dynamics
from robolang.robot import load
from robolang.robot.irb6 import abb_to_dh

from robolang.memory import retain_freed_memory

retain_freed_memory()   # as the robolang command does (docs/performance.md, page faults)


def toolbox_robot(robot):
    import roboticstoolbox as rtb
    from spatialmath import SE3

    links = []
    for row, lo, hi in zip(robot.dyn, robot.qlim[0], robot.qlim[1]):
        alpha, a, theta, d = row[:4]
        m, rx, ry, rz = row[5:9]
        links.append(rtb.RevoluteDH(
            d=d, a=a, alpha=alpha, offset=theta, m=m, r=[rx, ry, rz], I=row[9:15],
            Jm=row[15], G=row[16], B=row[17], Tc=[row[18], row[19]]))
    return rtb.DHRobot(links, name="irb6 (robolang table)", tool=SE3(robot.tool, check=False),
                       base=SE3(robot.base, check=False))


#: The clock of the breakdowns: CPU time of the process (steadier than wall under load).
CPU = time.process_time


def best_of(fn, repeats, clock=time.perf_counter):
    """Best time of ``repeats`` calls (wall by default; ``time.process_time`` for CPU)."""
    best, out = np.inf, None
    for _ in range(repeats):
        t0 = clock()
        out = fn()
        best = min(best, clock() - t0)
    return best, out


def best_cpu_wall(fn, repeats):
    """Best CPU time (``time.process_time``) and best wall time of ``repeats`` calls."""
    cpu = wall = np.inf
    out = None
    for _ in range(repeats):
        c0, w0 = time.process_time(), time.perf_counter()
        out = fn()
        cpu, wall = min(cpu, time.process_time() - c0), min(wall, time.perf_counter() - w0)
    return cpu, wall, out


def jpos_case(robot):
    deg = np.radians
    pts = abb_to_dh(deg(np.array([[0, 0, 0, 0, 0], [40, 10, 10, 20, 30], [-30, 20, -10, 40, -60],
                                  [20, -10, 15, -20, 90], [-10, 5, 5, 10, 0]], float)))
    return pts, np.full(4, 2.5)


def cpos_case(robot):
    T0 = robot.target_to_pose(np.array([0.90, 0.0, 1.10]), np.radians(5.0), np.radians(-78.0))
    # same orientation, in the plane y = 0: every pose on ctraj's path is exactly reachable by
    # the 5-axis arm, so the Toolbox's 6-D ik_LM converges
    T1 = robot.target_to_pose(np.array([0.70, 0.0, 0.80]), np.radians(5.0), np.radians(-78.0))
    return T0, T1, 4.0


def ours_jpos(robot, pts, times, dt, poses=True):
    return with_dynamics(robot, joint_via(pts, times, tacc=0.2, dt=dt), poses=poses)


def tb_jpos(tb, pts, times, dt):
    import roboticstoolbox as rtb
    tr = rtb.mstraj(pts[1:], dt=dt, tacc=0.4, tsegment=list(times), q0=pts[0])
    return tr, tb.rne(tr.q, tr.qd, tr.qdd)


def ours_cpos(robot, T0, T1, T, dt, poses=True):
    q0 = robot.ikine(T0)
    return with_dynamics(robot, cartesian_via(robot, np.array([T0, T1]), [T], q0=q0, tacc=0.2,
                                              dt=dt), poses=poses)


def per_call(fn, min_time=0.05):
    """Wall and CPU time per call of ``fn``, over as many calls as fill ``min_time`` s.

    The CPU time is that of the whole process (``time.process_time``: what the other
    sessions take of the machine left out, every thread counted). Linux adds a thread's
    CPU time running on the other core to the process' only at a scheduler tick or a
    switch, so a single call of a few ms can miss a second thread's share (or be charged
    a previous call's idle spinning): a loop of ≥ 50 ms averages that out."""
    calls, t0, c0 = 0, time.perf_counter(), time.process_time()
    while True:
        fn()
        calls += 1
        wall = time.perf_counter() - t0
        if wall >= min_time:
            return wall / calls, (time.process_time() - c0) / calls


def headline(label, cases, repeats):
    """Interleaved rounds of every case (name, fn): per round, the time per call over a
    ≥ 50 ms loop (:func:`per_call`); best/median/worst wall and best/median CPU over the
    rounds, and the ratios of the peer (the last case) to each of ours."""
    res = {name: ([], []) for name, _ in cases}
    for _ in range(repeats):
        for name, fn in cases:
            w, c = per_call(fn)
            res[name][0].append(w)
            res[name][1].append(c)
    peer = cases[-1][0]
    pw, pc = min(res[peer][0]), min(res[peer][1])
    print(f"{label} (best of {repeats} interleaved rounds of >= 50 ms loops; ms per call, "
          f"wall best [median, worst], CPU best [median]):")
    for name, _ in cases:
        w, c = np.array(res[name][0]), np.array(res[name][1])
        ratio = "" if name == peer else (f"  -> {pw / w.min():5.1f}x wall, "
                                         f"{pc / c.min():5.1f}x CPU")
        print(f"  {name:<34} {w.min() * 1e3:8.2f} [{np.median(w) * 1e3:8.2f}, "
              f"{w.max() * 1e3:8.2f}]  CPU {c.min() * 1e3:8.2f} [{np.median(c) * 1e3:8.2f}]"
              f"{ratio}")


def tb_cpos(tb, T0, T1, T, dt, q0, ets=None):
    import roboticstoolbox as rtb
    from spatialmath import SE3
    ets = tb.ets() if ets is None else ets
    n = int(round(T / dt)) + 1
    path = rtb.ctraj(SE3(T0, check=False), SE3(T1, check=False), n)
    q = np.empty((n, tb.n))
    prev = q0
    ik = ets.ik_LM
    for i, Ti in enumerate(path.A):
        sol = ik(Ti, q0=prev)
        if not sol.success:
            raise RuntimeError(f"ETS.ik_LM failed at pose {i}")
        q[i] = prev = sol.q
    qd = np.gradient(q, dt, axis=0)
    qdd = np.gradient(qd, dt, axis=0)
    return q, tb.rne(q, qd, qdd)


def breakdown(robot, tb, pts, times, repeats):
    """Where the JPOS time goes, ours and the Toolbox's, at 1 kHz (10 000 samples); CPU."""
    import roboticstoolbox as rtb
    t_plan, tr = best_of(lambda: joint_via(pts, times, tacc=0.2, dt=0.001), repeats, CPU)
    t_rne, _ = best_of(lambda: robot.rne(tr.q, tr.qd, tr.qdd, armature=True, friction=True),
                       repeats, CPU)
    t_fk, _ = best_of(lambda: robot.fkine(tr.q), repeats, CPU)
    t_ms, m = best_of(lambda: rtb.mstraj(pts[1:], dt=0.001, tacc=0.4, tsegment=list(times),
                                         q0=pts[0]), repeats, CPU)
    t_trne, _ = best_of(lambda: tb.rne(m.q, m.qd, m.qdd), repeats, CPU)
    t_pin = rnea_pinocchio(robot, tr, repeats)
    print(f"  breakdown (CPU): joint_via {t_plan * 1e3:.2f} ms vs mstraj {t_ms * 1e3:.1f} ms "
          f"({t_ms / t_plan:.0f}x); our rne (generated RNEA + drive terms) "
          f"{t_rne * 1e3:.2f} ms vs Toolbox rne "
          f"{t_trne * 1e3:.2f} ms ({t_trne / t_rne:.1f}x); our fkine (T, no Toolbox "
          f"counterpart) {t_fk * 1e3:.2f} ms")
    t_prog, _ = best_of(lambda: robot._dynamics.rnea(tr.q, tr.qd, tr.qdd,
                                                     gravity=(0.0, 0.0, -9.81)), repeats, CPU)
    print(f"  rigid-body part alone: generated RNEA {t_prog * 1e3:.2f} ms vs Pinocchio's "
          f"rneaInParallel on one thread {t_pin * 1e3:.2f} ms ({t_pin / t_prog:.1f}x)")
    print(f"  without the poses: ours {(t_plan + t_rne) * 1e3:.1f} ms vs "
          f"{(t_ms + t_trne) * 1e3:.1f} ms -> {(t_ms + t_trne) / (t_plan + t_rne):.1f}x")


def cpos_breakdown(robot, T0, T1, T, repeats):
    """Where the CPOS time goes at 1 kHz: the Cartesian poses (drive transform), the IK at
    every sample (with its pose validation), differences, torques; CPU."""
    from robolang.motion.cartesian import via_poses
    from robolang.motion.trajectory import differentiate, sample_times
    from robolang.robot._arrays import batch_poses
    q0 = robot.ikine(T0)
    t = sample_times(T, 0.001)
    P, times = np.array([T0, T1]), np.array([T])
    t_pose, poses = best_of(lambda: via_poses(P, times, 0.2, t), repeats, CPU)
    t_val, _ = best_of(lambda: batch_poses(poses), repeats, CPU)
    t_ik, q = best_of(lambda: robot.ikine(poses, q0=q0), repeats, CPU)
    t_diff, (qd, qdd) = best_of(lambda: differentiate(t, q), repeats, CPU)
    t_rne, _ = best_of(lambda: robot.rne(q, qd, qdd, armature=True, friction=True), repeats,
                       CPU)
    t_all, _ = best_of(lambda: ours_cpos(robot, T0, T1, T, 0.001, poses=False), repeats,
                       CPU)
    print(f"  CPOS breakdown (CPU, {t.size} samples): drive transform (poses) "
          f"{t_pose * 1e3:.2f} ms, "
          f"IK {t_ik * 1e3:.2f} ms (of which pose validation {t_val * 1e3:.2f}), "
          f"differentiate {t_diff * 1e3:.2f} ms, rne {t_rne * 1e3:.2f} ms; whole "
          f"{t_all * 1e3:.2f} ms")


def rnea_pinocchio(robot, tr, repeats):
    """Pinocchio's batched RNEA of the same samples on one thread (no drive terms)."""
    import pinocchio as pin
    model, _, pool, _ = robot._dynamics._get(False, (0.0, 0.0, -9.81))
    tau = np.empty((model.nv, len(tr)), order="F")
    t, _ = best_of(lambda: pin.rneaInParallel(1, pool, tr.q.T, tr.qd.T, tr.qdd.T, tau),
                   repeats, CPU)
    return t


def overshoot(robot):
    """Peak speed / straight-line speed of one rest-to-rest segment, ours vs mstraj."""
    import roboticstoolbox as rtb
    q0, q1, T, tacc = np.zeros(1), np.ones(1), 2.0, 0.4
    ours = joint_via([q0, q1], [T], tacc=tacc / 2)       # same blend duration (2·tacc here)
    mst = rtb.mstraj(q1[None], dt=0.001, tacc=tacc, tsegment=[T], q0=q0)
    line_ours = 1.0 / (T - tacc)
    # mstraj's line part runs at dq/tseg
    line_mst = 1.0 / T
    return (ours.qd.max() / line_ours, ours.t[-1],
            mst.qd.max() / line_mst, mst.t[-1], np.abs(mst.q[-1] - q1).max())


def faults_per_call(fn, calls=3):
    """Minor page faults per call of ``fn`` after one warm-up call (``resource.getrusage``)."""
    import resource
    fn()
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(calls):
        fn()
    return (resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before) / calls


def main():
    import os
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="1k and 10k samples only")
    ap.add_argument("--million", action="store_true",
                    help="also 1,000,000 samples (ours only: linearity)")
    ap.add_argument("--ours-only", action="store_true",
                    help="only ours in the size table (no Toolbox, no headline cases): the "
                         "linearity check, quick enough to interleave with another tree's")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    print(f"load average before: {' '.join(f'{v:.2f}' for v in os.getloadavg())} "
          f"({os.cpu_count()} CPUs)")
    robot = load("irb6")
    tb = toolbox_robot(robot)
    ets = tb.ets()
    pts, times = jpos_case(robot)
    T0, T1, Tc = cpos_case(robot)
    q0 = robot.ikine(T0)

    # agreement first: the same model gives the same torques
    q = np.random.default_rng(1).uniform(-1, 1, (50, 5))
    d_rne = np.abs(robot.rne(q, q, q, armature=True, friction=True) - tb.rne(q, q, q)).max()
    print(f"rne agreement ours vs Toolbox on 50 random states: max |dtau| = {d_rne:.2e} N·m")

    print("\nJPOS-like: 4 segments, 10 s; CPOS-like: 1 line, 4 s. CPU times of the process in "
          f"ms (best of {args.repeats}, so the other sessions on the machine count less); ours "
          "with the tool poses too; Toolbox CPOS with one ETS.ik_LM (C++) call per pose.")
    print(f"{'samples':>8} | {'ours JPOS':>10} {'mstraj+rne':>11} {'ratio':>6} | "
          f"{'ours CPOS':>10} {'ctraj+ik_LM+rne':>15} {'ratio':>6} | faults/call J C")
    sizes = [1_000, 10_000] if args.quick else [1_000, 10_000, 100_000]
    if args.million:
        sizes.append(1_000_000)
    rows = []
    for N in sizes:
        dtj = 10.0 / N
        dtc = Tc / N
        big = N > 100_000
        # best of 3 at 1M too: a call there now and then pays for fresh memory (≈ 0.3 µs per
        # sample more), whatever the code it runs
        rep = args.repeats
        tj, wj, _ = best_cpu_wall(lambda: ours_jpos(robot, pts, times, dtj), rep)
        tc, wc, tr = best_cpu_wall(lambda: ours_cpos(robot, T0, T1, Tc, dtc), rep)
        fj = faults_per_call(lambda: ours_jpos(robot, pts, times, dtj), 1 if big else 3)
        fc = faults_per_call(lambda: ours_cpos(robot, T0, T1, Tc, dtc), 1 if big else 3)
        if big or args.ours_only:
            tbj = tbc = None
            peer = f"{'(not run)':>11} {'':>6} | {tc * 1e3:10.2f} {'(not run)':>15} {'':>6}"
        else:
            tbj, _ = best_of(lambda: tb_jpos(tb, pts, times, dtj), 1 if N > 10_000 else rep,
                             time.process_time)
            tbc, _ = best_of(lambda: tb_cpos(tb, T0, T1, Tc, dtc, q0, ets), 1, time.process_time)
            peer = (f"{tbj * 1e3:11.1f} {tbj / tj:6.1f} | {tc * 1e3:10.2f} {tbc * 1e3:15.1f} "
                    f"{tbc / tc:6.1f}")
        rows.append((N, tj, tbj, tc, tbc, wj, wc))
        print(f"{N:8d} | {tj * 1e3:10.2f} {peer} | {fj:8.0f} {fc:.0f}")
    for N, tj, tbj, tc, tbc, wj, wc in rows:
        print(f"per sample at {N:>7}: ours JPOS {tj / N * 1e6:.2f} us CPU "
              f"({wj / N * 1e6:.2f} wall)"
              + (f", mstraj+rne {tbj / N * 1e6:.2f} us" if tbj else "")
              + f"; ours CPOS {tc / N * 1e6:.2f} us CPU ({wc / N * 1e6:.2f} wall)"
              + (f", Toolbox CPOS {tbc / N * 1e6:.1f} us" if tbc else ""))
    ref = [r for r in rows if r[0] == 100_000]
    if ref:                      # linearity: per-sample cost against that at 100k
        _, tj0, _, tc0, _, wj0, wc0 = ref[0]
        for N, tj, _, tc, _, wj, wc in rows:
            print(f"per sample at {N:>7} / at 100k: JPOS {tj / tj0 * 1e5 / N:.2f}x CPU "
                  f"({wj / wj0 * 1e5 / N:.2f}x wall); CPOS {tc / tc0 * 1e5 / N:.2f}x CPU "
                  f"({wc / wc0 * 1e5 / N:.2f}x wall)")
    if args.ours_only:
        print(f"load average after: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
        return

    # the two headline cases at 1 kHz, the peer's output (q, qd, qdd, tau) and ours with poses
    print()
    headline("JPOS-like 10 s at 1 kHz", [
        ("ours joint_via + rne", lambda: ours_jpos(robot, pts, times, 0.001, poses=False)),
        ("ours joint_via + rne + fkine", lambda: ours_jpos(robot, pts, times, 0.001)),
        ("Toolbox mstraj + rne", lambda: tb_jpos(tb, pts, times, 0.001))], max(args.repeats, 5))
    headline("CPOS-like 4 s at 1 kHz", [
        ("ours cartesian_via + rne", lambda: ours_cpos(robot, T0, T1, Tc, 0.001, poses=False)),
        ("ours cartesian_via + rne + fkine", lambda: ours_cpos(robot, T0, T1, Tc, 0.001)),
        ("Toolbox ctraj + ETS.ik_LM + rne", lambda: tb_cpos(tb, T0, T1, Tc, 0.001, q0, ets))],
        max(args.repeats, 5))
    # single-call wall times (best of repeats), the peer's output: q, qd, qdd, tau
    tj, _ = best_of(lambda: ours_jpos(robot, pts, times, 0.001, poses=False), args.repeats)
    tbj, _ = best_of(lambda: tb_jpos(tb, pts, times, 0.001), args.repeats)
    tc, tr = best_of(lambda: ours_cpos(robot, T0, T1, Tc, 0.001, poses=False), args.repeats)
    tbc, (qtb, _) = best_of(lambda: tb_cpos(tb, T0, T1, Tc, 0.001, q0, ets), args.repeats)
    print(f"\nJPOS-like 10 s at 1 kHz with torques (single calls, wall): ours {tj * 1e3:.1f} ms, "
          f"mstraj+rne {tbj * 1e3:.1f} ms -> {tbj / tj:.1f}x (goal >= 10x)")
    breakdown(robot, tb, pts, times, args.repeats)
    print(f"CPOS-like 4 s at 1 kHz with IK and torques (single calls, wall): ours "
          f"{tc * 1e3:.1f} ms, ctraj+ETS.ik_LM+rne {tbc * 1e3:.0f} ms -> {tbc / tc:.0f}x "
          f"(goal >= 40x)")
    cpos_breakdown(robot, T0, T1, Tc, args.repeats)
    dev = np.abs(tb.fkine(qtb[-1]).A[:3, 3] - T1[:3, 3]).max()
    end = robot.fkine(tr.q[-1])[:3, 3]
    print(f"  (Toolbox IK end-point error {dev * 1e3:.2e} mm; ours "
          f"{np.abs(end - T1[:3, 3]).max() * 1e3:.2e} mm)")

    r_ours, T_ours, r_mst, T_mst, end_err = overshoot(robot)
    print(f"\nOne rest-to-rest segment of 2 s, blends 0.4 s long: peak speed / line speed: "
          f"ours {r_ours:.4f} (duration {T_ours:.3f} s), mstraj {r_mst:.4f} "
          f"(duration {T_mst:.3f} s, end error {end_err:.1e})")
    print(f"load average after: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()
