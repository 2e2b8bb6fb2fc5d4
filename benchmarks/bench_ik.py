"""Numerical IK along paths: robolang against pink and the Robotics Toolbox's C++ ``ETS.ik_LM``.

Same robot on all sides — the UR5 and the Panda from the same URDF file of
``example-robot-data`` (pink on Pinocchio's model of it, fingers locked like ours; the
Toolbox on ``Robot.URDF`` of the file with its meshes stripped), and the Puma 560 with the
Toolbox's own DH parameters — and the same poses: a line and a circle from the home pose
(4,000 samples each: a 4 s motion at 1 kHz), with the orientation turning along the path
(as in tests/robot/test_ik_path.py).

* **robolang**: one ``robot.ikine(T, q0=home)`` call for the whole path.
* **Toolbox**: ``ets.ik_LM(T_k, q0=previous solution, slimit=1, joint_limits=True)`` per pose
  (its C++ Levenberg–Marquardt), ``tol = 1e-18`` on its ``E = ½·eᵀe`` (|e| < 1.4e-9; it
  often stops far below). Where it loses the path (its accuracy column shows it) the pose
  count is the same, so its time per pose still compares.
* **pink**: per pose, from the previous solution, ``solve_ik`` (QP with the configuration
  and velocity limits, ``dt = 1``: a full Gauss–Newton step) and ``integrate_inplace``
  until the pose error is under 1e-10 (at most 20 steps); on fewer poses, it is slow.

Times are microseconds of CPU time per pose, best of N with the spread (min–max) over the
repeats; the machine is shared, so compare the ratios, which are measured in the same run.
Accuracy is the worst position (m) and orientation (rad) error over the path, computed
here from ``fkine`` of each side's solution.

    python benchmarks/bench_ik.py [--poses 4000] [--repeats 5] [--pink-poses 100]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
import warnings
import xml.etree.ElementTree as ET

import numpy as np

from robolang.robot import load
from robolang.robot.descriptions import URDF_MODELS, urdf_path


def rotz(a):
    c, s = np.cos(a), np.sin(a)
    R = np.zeros(np.shape(a) + (3, 3))
    R[..., 0, 0], R[..., 0, 1], R[..., 1, 0], R[..., 1, 1], R[..., 2, 2] = c, -s, s, c, 1
    return R


def line(T0, N):
    u = np.linspace(0, 1, N)
    s = 3 * u ** 2 - 2 * u ** 3
    T = np.repeat(T0[None], N, axis=0)
    T[:, :3, 3] += s[:, None] * np.array([-0.2, 0.15, -0.1])
    T[:, :3, :3] = T0[:3, :3] @ rotz(0.8 * s)
    return T


def circle(T0, N, r=0.1):
    phi = np.linspace(0, 2 * np.pi, N)
    T = np.repeat(T0[None], N, axis=0)
    T[:, 0, 3] += r * (np.cos(phi) - 1)
    T[:, 1, 3] += r * np.sin(phi)
    T[:, :3, :3] = rotz(0.5 * np.sin(phi)) @ T0[:3, :3]
    return T


def accuracy(robot, q, T):
    F = robot.fkine(q)
    ep = np.linalg.norm(F[:, :3, 3] - T[:, :3, 3], axis=1).max()
    fro = np.linalg.norm(F[:, :3, :3] - T[:, :3, :3], axis=(1, 2))
    er = (2 * np.arcsin(np.clip(fro / (2 * np.sqrt(2)), 0, 1))).max()
    return ep, er


def timed(fn, repeats):
    """Best and worst CPU time of the process (s) over ``repeats`` runs, and the last result.

    CPU time, not wall time: on the shared machine the wall clock also counts the time the
    process waits for a core, which varies between the runs of the sides compared."""
    times, out = [], None
    for _ in range(repeats):
        t = time.process_time()
        out = fn()
        times.append(time.process_time() - t)
    return min(times), max(times), out


# ---------------------------------------------------------------------- peers
def toolbox_ets(name):
    import roboticstoolbox as rtb
    if name == "puma560":
        return rtb.models.DH.Puma560().ets()
    root = ET.parse(urdf_path(name)).getroot()
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for el in link.findall(tag):
                link.remove(el)
    path = os.path.join(tempfile.mkdtemp(prefix="bench_ik_"), f"{name}.urdf")
    ET.ElementTree(root).write(path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        robot = rtb.Robot.URDF(path)
    return robot.ets(end=URDF_MODELS[name][1])


def toolbox_path(ets, T, q0, tol):
    prev = q0.copy()
    out = np.empty((T.shape[0], q0.size))
    for k in range(T.shape[0]):
        prev = ets.ik_LM(T[k], q0=prev, ilimit=50, slimit=1, tol=tol, joint_limits=True).q
        out[k] = prev
    return out


def pink_setup(name):
    import pinocchio as pin
    model = pin.buildModelFromUrdf(str(urdf_path(name)))
    locked = [j for j in range(1, model.njoints) if model.names[j].startswith("panda_finger")]
    if locked:
        model = pin.buildReducedModel(model, locked, pin.neutral(model))
    return model


def pink_path(model, frame, T, q0):
    import pinocchio as pin
    import pink
    from pink.tasks import FrameTask
    data = model.createData()
    task = FrameTask(frame, position_cost=1.0, orientation_cost=1.0)
    conf = pink.Configuration(model, data, q0.copy())
    out = np.empty((T.shape[0], q0.size))
    for k in range(T.shape[0]):
        task.set_target(pin.SE3(T[k, :3, :3].copy(), T[k, :3, 3].copy()))
        for _ in range(20):
            if np.linalg.norm(task.compute_error(conf)) < 1e-10:
                break
            v = pink.solve_ik(conf, [task], 1.0, solver="daqp", damping=1e-12)
            conf.integrate_inplace(v, 1.0)
        out[k] = conf.q
    return out


# ---------------------------------------------------------------------- main
def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--poses", type=int, default=4000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--pink-poses", type=int, default=100)
    ap.add_argument("--toolbox-tol", type=float, default=1e-18)
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f} (2 cores, shared); {args.poses} poses per "
          f"path (pink: the first {args.pink_poses}); best of {args.repeats} (Toolbox, pink: "
          f"best of {max(1, args.repeats // 2)}); us per pose, [min-max] over the repeats")
    header = (f"{'robot':8} {'path':7} {'robolang':>18} {'Toolbox ik_LM':>20} {'x':>5} "
              f"{'pink':>20} {'x':>5}   accuracy (m, rad): robolang / Toolbox / pink")
    print(header)
    for name in ("ur5", "panda", "puma560"):
        robot = load(name)
        home = robot.home() if hasattr(robot, "home") else np.array([0.3, 0.9, -1.2, 0.4, 0.8, 0.2])
        T0 = robot.fkine(home)
        ets = toolbox_ets(name)
        pmodel = pink_setup(name) if name != "puma560" else None
        for shape in (line, circle):
            T = shape(T0, args.poses)
            N = T.shape[0]
            robot.ikine(T[:50], q0=home)                      # warm (imports, chain)
            lo, hi, q = timed(lambda: robot.ikine(T, q0=home), args.repeats)
            acc = accuracy(robot, q, T)
            r2 = max(1, args.repeats // 2)
            tlo, thi, qt = timed(lambda: toolbox_path(ets, T, home, args.toolbox_tol), r2)
            tacc = accuracy(robot, qt, T)
            if pmodel is not None:
                M = min(N, args.pink_poses)
                plo, phi_, qp = timed(lambda: pink_path(pmodel, URDF_MODELS[name][1], T[:M], home), r2)
                pacc = accuracy(robot, qp, T[:M])
                pink = f"{plo / M * 1e6:7.1f} [{plo / M * 1e6:.0f}-{phi_ / M * 1e6:.0f}]"
                pink_x = f"{(plo / M) / (lo / N):5.0f}"
                pink_acc = f"{pacc[0]:.0e}, {pacc[1]:.0e}"
            else:
                pink, pink_x, pink_acc = f"{'(DH: no URDF)':>20}", "", "-"
            print(f"{name:8} {shape.__name__:7} {lo / N * 1e6:7.2f} [{lo / N * 1e6:.1f}-{hi / N * 1e6:.1f}] "
                  f"{tlo / N * 1e6:8.1f} [{tlo / N * 1e6:.0f}-{thi / N * 1e6:.0f}] "
                  f"{(tlo / N) / (lo / N):5.1f} {pink:>20} {pink_x:>5}   "
                  f"{acc[0]:.0e}, {acc[1]:.0e} / {tacc[0]:.0e}, {tacc[1]:.0e} / {pink_acc}")


if __name__ == "__main__":
    main()
