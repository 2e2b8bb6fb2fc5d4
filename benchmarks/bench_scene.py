"""Collision checks and planning of robolang.scene, side by side with pyroboplan.

    python benchmarks/bench_scene.py [--repeat 200] [--seeds 15]

Prints, each as the median of N runs with the spread (min … max, or quartiles):

1. one configuration checked (IRB-6 in a cell of a table, a pillar and a wall):
   ``World.in_collision`` (boolean, clearance as coal's security margin) and
   ``World.distances`` (signed distances of the nearest pairs); the planner's segment
   check (``World.segment_in_collision``) against the exact check state by state;
2. a 10 s five-segment joint motion of the IRB-6: computing it with robolang.motion
   (``joint_via`` + ``with_dynamics``) and checking it against the cell without
   tunnelling (``first_collision``), and their ratio;
3. planning: OMPL RRT-Connect (robolang.scene.plan) and pyroboplan's RRT-Connect on the
   Puma 560 and on the UR5 (URDF meshes), each past a pillar, the same collision model
   (pyroboplan gets the World's Pinocchio model and geometry with every pair), the same
   padding and the same joint-space check resolution; planning time and joint-path length
   over many seeds; and robolang's planner on the IRB-6 cell and on programs/cell.rob's
   cell (its AVOID; pyroboplan cannot plan the IRB-6: its parallelogram's follower joints
   are sums of two joints, which a Pinocchio model for pyroboplan cannot express);
4. timing the IRB-6 paths with Paul's vias and with toppra: cost and motion duration;
5. the programs' cell's AVOID planned and timed in process and on a compute server process.

pyroboplan pins pin==4.0.0 and drake; it is installed by hand (``pip install --no-deps
pyroboplan meshcat``); without it the peer rows say so. Not a test.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import time

import numpy as np

from robolang.motion import joint_via, with_dynamics
from robolang.robot import load
from robolang.robot.irb6 import abb_to_dh
from robolang.scene import Box, Scene, Sphere, World, robot_collision_model
from robolang.scene.check import first_collision
from robolang.scene.plan import PAD, PlanRefused, plan, timed_path

from robolang.memory import retain_freed_memory

retain_freed_memory()   # as the robolang command does (docs/performance.md, page faults)


def stats(xs) -> str:
    xs = np.asarray(xs, dtype=float)
    q1, med, q3 = np.percentile(xs, [25, 50, 75])
    return f"median {med:9.4g}  (quartiles {q1:.4g} … {q3:.4g}; min {xs.min():.4g}, " \
           f"max {xs.max():.4g}; N = {xs.size})"


def time_each(fn, args, repeat):
    out = []
    for a in args[:repeat]:
        t = time.perf_counter()
        fn(a)
        out.append(time.perf_counter() - t)
    return out


IRB6_CELL = Scene((Box("TABLE", (0.9, -0.6, 0.35), (0.6, 0.5, 0.7)),
                   Box("PILLAR", (0.95, 0.0, 0.9), (0.1, 0.3, 1.8)),
                   Box("WALL", (-0.9, 0.0, 0.9), (0.002, 2.0, 1.8)),
                   Sphere("LAMP", (0.0, 0.0, 2.2), 0.15)))


def config_check(repeat: int) -> None:
    robot = load("irb6")
    world = World(robot_collision_model(robot), IRB6_CELL)
    lo, hi = robot.qlim
    rng = np.random.default_rng(0)
    q = abb_to_dh(rng.uniform(lo, hi, size=(repeat, 5)))
    busy = world.in_collision_batch(q).mean()
    print(f"\n1. one IRB-6 configuration in the cell ({len(world.env_pairs)} robot–obstacle "
          f"pairs, {len(world.collision.self_pairs)} self pairs; {busy:.0%} of the random "
          f"configurations collide)")
    for name, fn in (("in_collision", world.in_collision), ("distances", world.distances)):
        for x in q[:20]:
            fn(x)
        t = np.array(time_each(fn, list(q), repeat)) * 1e6
        print(f"   {name:13s} µs: {stats(t)}")
    # the planner's segment check against the exact check of every state of the segment
    # (skipped on a tree without it, so that this script measures the old code too)
    if hasattr(world, "segment_in_collision"):
        segment_check(world, q, repeat)
    t = time.perf_counter()
    world.in_collision_batch(q)
    print(f"   in_collision_batch ({world.threads} threads): "
          f"{(time.perf_counter() - t) / len(q) * 1e6:.1f} µs per configuration")


def segment_check(world, q, repeat: int) -> None:
    """The planner's check of a 64-state segment (``segment_in_collision``) against the
    exact check of its states one by one (``in_collision_model``), the same first state."""
    qm = world.collision.model_q(q)
    rng = np.random.default_rng(1)
    segs = [(a, a + rng.normal(scale=0.05, size=a.shape)) for a in qm[:repeat]]
    frac = np.arange(64) / 63.0
    exact, fast, same = [], [], 0
    for a, b in segs:
        t = time.perf_counter()
        want = next((k for k, x in enumerate(frac)
                     if world.in_collision_model(a + (b - a) * x)), -1)
        exact.append(time.perf_counter() - t)
        t = time.perf_counter()
        got = world.segment_in_collision(a, b, frac)
        fast.append(time.perf_counter() - t)
        same += got == want
    exact, fast = np.array(exact) * 1e6, np.array(fast) * 1e6
    print(f"   64-state segments (±0.05 rad), the first state in collision: exact check "
          f"state by state µs: {stats(exact)}")
    print(f"   segment_in_collision (broad phase + exact check of the pairs it leaves) µs: "
          f"{stats(fast)}")
    print(f"      the same first state: {same} of {len(segs)}; ratio of medians exact / "
          f"segment check {np.median(exact) / np.median(fast):.2f}")


def motion_check(repeat: int) -> None:
    robot = load("irb6")
    P = abb_to_dh(np.deg2rad([[0, 0, 0, 0, 0], [60, 20, -10, 30, 90], [120, -20, 20, -30, -90],
                              [30, 10, 30, 60, 0], [-60, -30, -20, 0, 45], [0, 0, 0, 0, 0]]))
    free = tuple(o for o in IRB6_CELL.obstacles if o.name not in ("PILLAR", "TABLE"))
    world = World(robot_collision_model(robot), Scene(free))

    def compute():
        return with_dynamics(robot, joint_via(P, [2.0] * 5, tacc=0.3, dt=0.001))

    traj = compute()
    assert first_collision(world, traj.q, t=traj.t) is None
    tc, tk = [], []
    for _ in range(repeat):
        t = time.perf_counter()
        compute()
        tc.append(time.perf_counter() - t)
        t = time.perf_counter()
        first_collision(world, traj.q, t=traj.t)
        tk.append(time.perf_counter() - t)
    tc, tk = np.array(tc) * 1e3, np.array(tk) * 1e3
    print(f"\n2. a 10 s joint motion of the IRB-6 ({len(traj)} samples at 1 kHz), free in "
          f"the cell without the table and the pillar")
    print(f"   compute (joint_via + with_dynamics) ms: {stats(tc)}")
    print(f"   check (first_collision)             ms: {stats(tk)}")
    print(f"   ratio check / compute (medians): {np.median(tk) / np.median(tc):.2f}")


def _pyroboplan():
    try:
        from pyroboplan.planning.path_shortcutting import shortcut_path
        from pyroboplan.planning.rrt import RRTPlanner, RRTPlannerOptions
    except ImportError as exc:
        return None, f"pyroboplan cannot be imported ({exc}); install it with " \
                     f"`pip install --no-deps pyroboplan meshcat`"
    return (RRTPlanner, RRTPlannerOptions, shortcut_path), None


def _versus_pyroboplan(robot, world, grown, qa, qb, seeds, label):
    """robolang's plan and pyroboplan's RRT-Connect (+ shortcut_path) between the same ends,
    with the same collision model and check resolution; pyroboplan gets the obstacles grown
    by the pad (``grown``) instead of the pad as a margin."""
    import pinocchio as pin

    from robolang.scene.plan import _limit_map

    cell = world.scene
    assert first_collision(world, np.stack([qa, qb]), 1.0) is not None
    ours, lo, ko = [], [], []
    for s in range(seeds):
        p = plan(robot, cell, qa, qb, seed=s, budget_s=20.0, world=world)
        ours.append(p.planning_time)
        lo.append(p.length)
        ko.append(len(p.waypoints))
    _, _, Linv = _limit_map(robot)
    w_c = np.abs(world.collision.q_map @ Linv).T @ world.collision.rate_weight
    step = 2.0 * PAD / float(np.linalg.norm(w_c))
    print(f"   {label} (check resolution {step:.4f} rad, pad {PAD * 1000:.0f} mm; "
          f"pyroboplan: the obstacles grown by the pad)")
    print(f"   robolang/OMPL  time ms : {stats(np.array(ours) * 1e3)}")
    print(f"   robolang/OMPL  length  : {stats(lo)}   (waypoints median {np.median(ko):.0f})")
    peer, why = _pyroboplan()
    if peer is None:
        print(f"   pyroboplan: not run — {why}")
        return
    RRTPlanner, Options, shortcut_path = peer
    # pyroboplan's padding is a security margin on every pair, the robot's own too;
    # so it gets the obstacles grown by the pad on every side instead, and no padding
    gm = World(world.collision, grown)._env.copy()
    for i, j in world.collision.self_pairs:
        gm.addCollisionPair(pin.CollisionPair(i, j))
    model = world.collision.model
    rows = {"RRT-Connect": ([], [], [0]), "+ shortcut_path": ([], [], [0])}
    failed = 0
    for s in range(seeds):
        opts = Options(max_step_size=step, rrt_connect=True, bidirectional_rrt=True,
                       max_planning_time=20.0, rng_seed=s,
                       collision_distance_padding=0.0)
        planner = RRTPlanner(model, gm, options=opts)
        with contextlib.redirect_stdout(io.StringIO()):
            t = time.perf_counter()
            path = planner.plan(qa, qb)
            t_plan = time.perf_counter() - t
            if not path:
                failed += 1
                continue
            raw = np.array(path)
            short = np.array(shortcut_path(model, gm, [x.copy() for x in path],
                                           max_step_size=step))
            t_short = time.perf_counter() - t
        for key, P, tt in (("RRT-Connect", raw, t_plan), ("+ shortcut_path", short, t_short)):
            ts, ls, bad = rows[key]
            ts.append(tt)
            ls.append(float(np.sum(np.linalg.norm(np.diff(P, axis=0), axis=1))))
            bad[0] += first_collision(world, P, 1.0) is not None
    for key, (ts, ls, bad) in rows.items():
        if not ts:
            continue
        print(f"   pyroboplan {key:16s} time ms : {stats(np.array(ts) * 1e3)}"
              + (f"  ({failed} failed)" if failed else ""))
        print(f"   pyroboplan {key:16s} length  : {stats(ls)}")
        print(f"      paths that robolang's exact check refuses (original obstacles): "
              f"{bad[0]} of {len(ls)}; time ratio of medians pyroboplan / robolang "
              f"{np.median(ts) / np.median(ours):.2f}, length "
              f"{np.median(ls) / np.median(lo):.2f}")


def _grown(box):
    return Box(box.name, box.centre, tuple(x + 2 * PAD for x in box.size), box.yaw)


def planning(seeds: int) -> None:
    from robolang.control.cell import Cell

    print("\n3. planning (RRT-Connect, then path simplification)")
    # --- Puma 560 and UR5 (its URDF meshes) around a pillar: both planners
    puma = load("puma560")
    cell = Scene((Box("PILLAR", (0.6, 0.0, 0.4), (0.1, 0.1, 0.8)),))
    world = World(robot_collision_model(puma), cell)
    q0 = np.array([0.0, np.pi / 4, -np.pi, 0.0, np.pi / 4, 0.0])
    qa, qb = q0.copy(), q0.copy()
    qa[0], qb[0] = -1.0, 1.0
    _versus_pyroboplan(puma, world, Scene(tuple(_grown(o) for o in cell.obstacles)), qa, qb,
                       seeds, "Puma 560, waist −1 → 1 rad past a pillar")
    ur5 = load("ur5")
    cell = Scene((Box("PILLAR", (0.5, 0.0, 0.4), (0.1, 0.1, 0.8)),))
    world = World(Cell(ur5).world(0.0).collision, cell)
    q0 = np.array([0.0, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0])
    qa, qb = q0.copy(), q0.copy()
    qa[0], qb[0] = -1.0, 1.0
    _versus_pyroboplan(ur5, world, Scene(tuple(_grown(o) for o in cell.obstacles)), qa, qb,
                       seeds, "UR5 (URDF meshes), shoulder pan −1 → 1 rad past a pillar")
    # --- the IRB-6 cell: robolang only
    irb6 = load("irb6")
    world = World(robot_collision_model(irb6), IRB6_CELL)
    qa = abb_to_dh(np.deg2rad([-60, 10, 0, 0, 0]))
    qb = abb_to_dh(np.deg2rad([60, 10, 0, 0, 0]))
    for simp in ("shortcut", "max"):
        ts, ls = [], []
        for s in range(seeds):
            try:
                p = plan(irb6, IRB6_CELL, qa, qb, seed=s, budget_s=10.0, world=world,
                         simplification=simp)
            except PlanRefused as exc:
                print(f"   IRB-6 seed {s}: {exc}")
                continue
            ts.append(p.planning_time)
            ls.append(p.length)
        print(f"   IRB-6 cell, waist −60° → 60° past the pillar, simplification={simp!r}")
        print(f"   robolang/OMPL  time ms : {stats(np.array(ts) * 1e3)}")
        print(f"   robolang/OMPL  length  : {stats(ls)}")
    # --- the programs' cell (programs/cell.rob, cell_scene.toml): the AVOID of line 220
    prog = Cell(irb6)
    prog.box("Table", 800, 0, 250, 600, 1000, 500)
    prog.box("Fixture", 800, -250, 550, 120, 120, 100)
    prog.box("Wall", 800, 0, 675, 400, 20, 350)
    pworld = prog.world(0.0)

    def ik(x, y, z, t4):
        return np.asarray(irb6.ikine(irb6.target_to_pose(np.array([x, y, z]) / 1000.0,
                                                         np.radians(t4), 0.0),
                                     q0=irb6.home()), dtype=float)
    pa, pb = ik(800, -250, 800, -85), ik(800, 250, 800, -85)
    ts, ls = [], []
    for s in range(seeds):
        p = plan(irb6, prog.scene, pa, pb, seed=s, budget_s=10.0, world=pworld)
        ts.append(p.planning_time)
        ls.append(p.length)
    print("   programs/cell.rob's cell (table, fixture, wall), line 220's AVOID, "
          "simplification='shortcut'")
    print(f"   robolang/OMPL  time ms : {stats(np.array(ts) * 1e3)}")
    print(f"   robolang/OMPL  length  : {stats(ls)}")
    print("\n4. timing the IRB-6 paths (timed_path, re-checked against the cell and the limits)")
    paths = [plan(irb6, IRB6_CELL, qa, qb, seed=s, budget_s=10.0, world=world).waypoints
             for s in range(seeds)]
    timed_path(irb6, world, paths[0], method="toppra")          # imports toppra
    for method in ("vias", "toppra"):
        cost, duration = [], []
        for P in paths:
            t = time.perf_counter()
            traj = timed_path(irb6, world, P, method=method)
            cost.append(time.perf_counter() - t)
            duration.append(traj.duration)
        print(f"   {method:6s} cost ms : {stats(np.array(cost) * 1e3)}")
        print(f"   {method:6s} motion s: {stats(duration)}")


def server_planning(seeds: int) -> None:
    """The programs' cell's AVOID planned and timed in this process (``plan_motion``, what the
    controller does without a server) and on a compute server process (``Client.plan``: the
    scene in the request, a job per plan), the same seeds."""
    from robolang.control.cell import Cell
    from robolang.scene.plan import plan_motion
    from robolang.server import Client, start_local_server

    print("\n5. the programs' cell's AVOID, planned and timed: in process vs on the compute server")
    irb6 = load("irb6")
    cell = Cell(irb6)
    cell.box("Table", 800, 0, 250, 600, 1000, 500)
    cell.box("Fixture", 800, -250, 550, 120, 120, 100)
    cell.box("Wall", 800, 0, 675, 400, 20, 350)
    world = cell.world(0.0)

    def ik(x, y, z, t4):
        return np.asarray(irb6.ikine(irb6.target_to_pose(np.array([x, y, z]) / 1000.0,
                                                         np.radians(t4), 0.0),
                                     q0=irb6.home()), dtype=float)
    qa, qb = ik(800, -250, 800, -85), ik(800, 250, 800, -85)
    local, remote, job, same = [], [], [], 0
    proc, host, port = start_local_server(timeout=30)
    try:
        with Client(host, port, timeout=30) as c:
            c.init(irb6)
            c.plan(qa, qb, cell.scene, seed=0, budget=10.0)            # warm the zygote
            for s in range(seeds):
                t = time.perf_counter()
                want, _ = plan_motion(irb6, world, qa, qb, seed=s, budget_s=10.0)
                local.append(time.perf_counter() - t)
                t = time.perf_counter()
                got, _ = c.plan(qa, qb, cell.scene, seed=s, budget=10.0)
                remote.append(time.perf_counter() - t)
                job.append(c.last_compute_seconds)
                same += bool(np.array_equal(got.q, want.q))
    finally:
        proc.stop()
    print(f"   in process (plan_motion)   ms : {stats(np.array(local) * 1e3)}")
    print(f"   compute server round trip  ms : {stats(np.array(remote) * 1e3)}")
    print(f"   of which the job's own     ms : {stats(np.array(job) * 1e3)}")
    print(f"   the same trajectory on both sides: {same} of {seeds}; ratio of medians "
          f"server / in process {np.median(remote) / np.median(local):.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=200)
    ap.add_argument("--seeds", type=int, default=15)
    args = ap.parse_args()
    config_check(max(args.repeat, 20))
    motion_check(max(3, args.repeat // 20))
    planning(args.seeds)
    server_planning(args.seeds)


if __name__ == "__main__":
    main()
