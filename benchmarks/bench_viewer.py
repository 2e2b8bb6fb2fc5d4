"""The cost of the red links in a viewer frame (docs/viewer.md, *The cell*): a cell run
(tests/cell/test_cell_viewer.py's program: the fingers near and in boxes) is replayed and
every frame drawn at a new sample with :meth:`Viewer.show_time`, once with its scene
markers (each frame checks one configuration against the cell and recolours the links
that change) and once with them stripped (the plain frame), in the same run; medians of
``--frames`` frames, best of ``--repeat``, with the spread over the repeats.

A third run draws a UR5 with its visual meshes (docs/viewer.md, *URDF robots*; needs the
``robots`` extra): a joint via motion from robolang.motion, recorded through the Recorder,
the same number of frames.

    PYTHONPATH=$PWD python benchmarks/bench_viewer.py --repeat 5 --frames 300
"""

from __future__ import annotations

import argparse
import copy
import time

import numpy as np

from robolang.control import Controller
from robolang.lang import Interpreter, parse
from robolang.viewer import Viewer
from robolang.viewer.cellview import scene_at, scene_markers

PROGRAM = """10 JPOS 800 0 800 -90 0 2
20 BOX Plate 800 0 579 400 400 20
30 CLEARANCE 50
40 WAIT 0.5
50 CLEARANCE 10
60 WAIT 0.5
70 BOX Slab 800 0 650 400 400 20
80 WAIT 0.5
90 REMOVE Slab
100 WAIT 0.5
"""


def frames(viewer: Viewer, times) -> np.ndarray:
    """Wall time (s) of each ``show_time`` at ``times``."""
    out = np.empty(len(times))
    for k, t in enumerate(times):
        t0 = time.perf_counter()
        viewer.show_time(t)
        out[k] = time.perf_counter() - t0
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--frames", type=int, default=300)
    a = ap.parse_args()
    c = Controller(output=lambda s: None, trace=lambda s: None)
    Interpreter(parse(PROGRAM), c).run()
    rec = c.recording()
    c.close()
    plain = copy.copy(rec)
    plain.markers = [m for m in rec.markers if m["kind"] != "scene"]
    # frames over the part of the run with a cell, each at a new sample
    times = np.linspace(2.0, float(rec.t[-1]), a.frames)
    res = {"with the cell": [], "plain": [], "check alone": []}
    with Viewer(port=0, verbose=False) as v:
        for _ in range(a.repeat):
            for name, r in (("with the cell", rec), ("plain", plain)):
                v.load(r)
                v.show_time(times[0])          # builds the cell's worlds once
                res[name].append(np.median(frames(v, times)))
            v.load(rec)
            scenes = scene_markers(v.markers)
            idx = np.searchsorted(rec.t, times)
            jobs = [(scenes[scene_at(scenes, float(rec.t[i]))], rec.q[i], rec.grip[i])
                    for i in idx]
            for m, q, g in jobs[:1]:
                v._cell.red_parts(m, q, g)
            dt = np.empty(len(jobs))
            for k, (m, q, g) in enumerate(jobs):
                t0 = time.perf_counter()
                v._cell.red_parts(m, q, g)
                dt[k] = time.perf_counter() - t0
            res["check alone"].append(np.median(dt))
    ur5 = ur5_recording()
    if ur5 is not None:
        res["ur5 meshes"] = []
        ur5_times = np.linspace(0.0, float(ur5.t[-1]), a.frames)
        with Viewer(port=0, verbose=False) as v:
            v.load(ur5)
            for _ in range(a.repeat):
                res["ur5 meshes"].append(np.median(frames(v, ur5_times)))
    print(f"{a.frames} frames, best of {a.repeat} (median per frame; spread over repeats)")
    for name, xs in res.items():
        xs = np.array(xs) * 1000.0
        print(f"  {name:14s} {xs.min():7.3f} ms  ({xs.min():.3f} … {xs.max():.3f})")
    best = {k: min(v) for k, v in res.items()}
    print(f"  ratio with the cell / plain: {best['with the cell'] / best['plain']:.2f}")
    if "ur5 meshes" in best:
        print(f"  ratio ur5 meshes / plain (IRB-6): {best['ur5 meshes'] / best['plain']:.2f}")


def ur5_recording():
    """A 3 s UR5 joint via motion (Paul's, robolang.motion) recorded through the Recorder;
    None without the robots extra."""
    from robolang.control.recording import Recorder
    from robolang.errors import ModelError
    from robolang.motion import joint_via, with_dynamics
    from robolang.robot import load

    try:
        import yourdfpy  # noqa: F401
        robot = load("ur5")
    except (ImportError, ModelError):
        return None
    points = np.array([robot.home(), [0.9, -1.0, 1.2, -1.8, -1.57, 0.4],
                       [-0.8, -1.9, 1.9, -1.6, -1.57, -0.3]])
    traj = with_dynamics(robot, joint_via(points, (1.5, 1.5), tacc=0.2, dt=0.002))
    rec = Recorder(robot, robot.n, name="ur5")
    rec.samples(traj.t, traj.q, traj.q, traj.tau, traj.tau, np.ones(len(traj.t)),
                np.full(len(traj.t), 10))
    return rec.recording({})


if __name__ == "__main__":
    main()
