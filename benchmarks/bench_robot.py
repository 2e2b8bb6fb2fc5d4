"""Per-sample cost of the robot layer, side by side with the Robotics Toolbox.

    python benchmarks/bench_robot.py [--samples 10000]

Prints microseconds per sample for fkine, jacob0, rne (armature + friction),
ikine (IRB-6 closed form; numerical on the Puma 560) and the Toolbox's figures
for the same robot and samples measured in the same run, as ratios. Not a test.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from robolang.robot import load
from robolang.robot.irb6 import abb_to_dh


def best_of(fn, repeat=3) -> float:
    best = np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def _ik_path(ets, poses, q0):
    """The Toolbox's fastest documented IK (``ETS.ik_LM``, compiled C++) along a path,
    each pose warm-started from the previous solution (as ours)."""
    prev = q0
    for T in poses:
        prev = ets.ik_LM(T, q0=prev).q


def _ik_each(ets, poses, q0, mask):
    """``ETS.ik_LM`` for each pose from the same guess (the poses are unrelated)."""
    for T in poses:
        ets.ik_LM(T, q0=q0, mask=mask)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=10_000)
    N = ap.parse_args().samples
    rng = np.random.default_rng(0)
    try:
        import roboticstoolbox as rtb
    except ImportError:
        rtb = None
        print("roboticstoolbox-python not installed: robolang figures only")

    rows = []
    puma = load("puma560")
    q = rng.uniform(puma.qlim[0], puma.qlim[1], (N, 6)) * 0.5
    qd, qdd = rng.normal(size=q.shape), rng.normal(size=q.shape)
    peer = rtb.models.DH.Puma560() if rtb else None

    def row(name, ours, theirs, n_ours=N, n_theirs=N):
        t_o = best_of(ours) / n_ours * 1e6
        t_t = best_of(theirs, 1) / n_theirs * 1e6 if theirs else float("nan")
        rows.append((name, t_o, t_t))

    row("Puma 560 fkine (batch)", lambda: puma.fkine(q),
        (lambda: peer.fkine(q)) if peer else None)
    M = min(N, 2000)
    row("Puma 560 jacob0", lambda: puma.jacob0(q),
        (lambda: [peer.jacob0(x) for x in q[:M]]) if peer else None, n_theirs=M)
    row("Puma 560 rne (batch, Jm + friction)",
        lambda: puma.rne(q, qd, qdd, armature=True, friction=True),
        (lambda: peer.rne(q, qd, qdd)) if peer else None)
    # numerical IK along a smooth path (warm start), both sides
    s = np.linspace(0, 1, N)[:, None]
    path = q[0] + s * (q[1] - q[0]) * 0.3
    T = puma.fkine(path)
    K = min(N, 300)
    row("Puma 560 ikine DLS (path) vs Toolbox ETS.ik_LM (C++)", lambda: puma.ikine(T, q0=path[0]),
        (lambda: _ik_path(peer.ets(), T[:K], path[0])) if peer else None, n_theirs=K)

    irb6 = load("irb6")
    qi = abb_to_dh(rng.uniform(irb6.qlim[0], irb6.qlim[1], (N, 5)))
    Ti = irb6.fkine(qi)
    peer6 = None
    if rtb:
        from roboticstoolbox import DHRobot, RevoluteDH
        from spatialmath import SE3
        peer6 = DHRobot([RevoluteDH(alpha=r[0], a=r[1], d=r[3], m=r[5], r=r[6:9],
                                    I=[r[9], r[10], r[11], r[12], r[13], r[14]], Jm=r[15],
                                    G=r[16], B=r[17], Tc=[r[18], r[19]])
                         for r in irb6.dyn], tool=SE3(irb6.tool), name="irb6")
    row("IRB-6 fkine (batch)", lambda: irb6.fkine(qi), (lambda: peer6.fkine(qi)) if peer6 else None)
    row("IRB-6 ikine closed form vs Toolbox ETS.ik_LM (C++)", lambda: irb6.ikine(Ti),
        (lambda: _ik_each(peer6.ets(), Ti[:K], irb6.home(), [1, 1, 1, 1, 1, 0]))
        if peer6 else None, n_theirs=K)
    row("IRB-6 rne (batch, Jm + friction)",
        lambda: irb6.rne(qi, qi, qi, armature=True, friction=True),
        (lambda: peer6.rne(qi, qi, qi)) if peer6 else None)

    if peer:
        k = slice(0, 50)
        d_fk = max(np.abs(puma.fkine(x) - peer.fkine(x).A).max() for x in q[k])
        d_rne = np.abs(puma.rne(q[k], qd[k], qdd[k], armature=True, friction=True)
                       - peer.rne(q[k], qd[k], qdd[k])).max()
        d_6 = np.abs(irb6.rne(qi[k], qi[k], qi[k], armature=True, friction=True)
                     - peer6.rne(qi[k], qi[k], qi[k])).max()
        print(f"agreement with the Toolbox on 50 samples: Puma fkine {d_fk:.1e}, "
              f"Puma rne {d_rne:.1e} N·m, IRB-6 rne {d_6:.1e} N·m")
    print(f"\n{N} samples, best of 3 (Toolbox: one run), microseconds per sample\n")
    print(f"| {'operation':<46} | {'robolang':>9} | {'Toolbox':>9} | {'speed-up':>8} |")
    print(f"|{'-' * 48}|{'-' * 11}|{'-' * 11}|{'-' * 10}|")
    for name, t_o, t_t in rows:
        print(f"| {name:<46} | {t_o:9.3f} | {t_t:9.3f} | {t_t / t_o:7.1f}x |")


if __name__ == "__main__":
    main()
