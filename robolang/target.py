"""``robolang target``: the joint angles and tool pose of one target of a robot's form.

The robot (``--robot NAME``, default the IRB-6) says what a target is
(``robot.target_form``: ``x y z t4 t5`` on the IRB-6, ``x y z a b c`` on 6-axis and URDF
robots; docs/robots.md, "Pose convention"), how its joint angles are shown (the language's
joint angles, ``robot.limit_coords``, and, where those are not the model's joint values, the
model's as well) and how its IK solves (closed form or numerical). docs/cli.md,
``robolang target``.
"""

from __future__ import annotations

import argparse

EXIT_OK, EXIT_PROGRAM, EXIT_USAGE = 0, 1, 2


def add_target_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``robolang target``."""
    p.add_argument("values", nargs="+", type=float, metavar="V",
                   help="the robot's target: x y z (mm) t4 t5 (ABB degrees) on the IRB-6, "
                        "x y z (mm) a b c (degrees) on 6-axis robots")
    p.add_argument("--robot", default=None, metavar="NAME",
                   help="the robot: irb6 (default), ur3, ur5, ur10, panda, puma560, stanford "
                        "or the path of a .urdf file (docs/robots.md)")
    p.add_argument("--tcp", type=float, default=0.0,
                   help="tool centre point beyond the flange, mm (default 0: the flange centre)")
    p.set_defaults(func=cmd_target)


def _joint_line(label: str, values, units) -> str:
    """One line of joint values: radians shown in degrees, metres in millimetres."""
    import numpy as np

    v = np.where(np.asarray(units) == "m", np.asarray(values) * 1000.0, np.degrees(values))
    unit = "deg" if all(u != "m" for u in units) else "deg/mm"
    return f"{label:<3} ({unit}) " + " ".join(f"{x:9.3f}" for x in v)


def cmd_target(args) -> int:
    """Print the target, the joint angles that reach it, whether they are within the joint
    limits, and the tool pose ``(4, 4)`` (m); exit 1 outside the limits, 2 for a target of
    the wrong count or an unknown robot."""
    import sys

    import numpy as np

    from .errors import RobolangError
    from .robot import load

    name = args.robot or "irb6"
    try:
        robot = load(name)
        if args.tcp:
            robot = robot.with_tool((0.0, 0.0, args.tcp / 1000.0))
    except RobolangError as exc:
        print(f"robolang: --robot {name}: {exc}", file=sys.stderr)
        return EXIT_USAGE
    form = robot.target_form
    k = len(form.names)
    if len(args.values) != k:
        print(f"robolang: target: the {robot.label} takes a target {' '.join(form.names)} "
              f"({k} values), got {len(args.values)}", file=sys.stderr)
        return EXIT_USAGE
    v = np.array(args.values, dtype=float)
    si = np.where(np.array(form.units) == "m", v / 1000.0, np.radians(v))
    q = robot.ikine(robot.target_pose(si))
    L = robot.limit_coords(q)
    inside = bool(np.all(L >= robot.qlim[0]) and np.all(L <= robot.qlim[1]))
    pos, ang = v[:3], v[3:]
    print(f"target   x y z = {pos[0]:.2f} {pos[1]:.2f} {pos[2]:.2f} mm, "
          f"{' '.join(form.names[3:])} = {' '.join(f'{a:.2f}' for a in ang)} deg")
    units = robot.limit_coordinates.units
    joint_units = tuple("m" if s else "rad" for s in getattr(robot, "sigma", np.zeros(robot.n)))
    if robot.qlim_on_joints:
        print(_joint_line("q", q, units))
    else:   # the language's joint angles, then the model's (the IRB-6: ABB, then DH)
        print(_joint_line(getattr(robot, "limit_coords_label", "L"), L, units))
        print(_joint_line(getattr(robot, "joint_values_label", "q"), q, joint_units))
    print("within joint limits: " + ("yes" if inside else "NO"))
    print("tool pose (m):")
    for row in robot.fkine(q):
        print("  " + " ".join(f"{x:9.5f}" for x in row))
    return EXIT_OK if inside else EXIT_PROGRAM
