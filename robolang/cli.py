"""The ``robolang`` command.

Exit codes: 0 success, 1 program (user) error, 2 usage error.
"""

from __future__ import annotations

import argparse
import os
import sys

from .errors import RobolangError

EXIT_OK, EXIT_PROGRAM, EXIT_USAGE = 0, 1, 2


def _cmd_target(args) -> int:
    """Joint angles and pose of a robolang target on the IRB-6."""
    import numpy as np

    from .robot import load
    from .robot.irb6 import dh_to_abb

    robot = load("irb6", tcp=args.tcp / 1000.0)
    x, y, z, t4, t5 = args.values
    T = robot.target_to_pose(np.array([x, y, z]) / 1000.0, np.radians(t4), np.radians(t5))
    q = robot.ikine(T)
    abb = np.degrees(dh_to_abb(q))
    inside = bool(np.all(dh_to_abb(q) >= robot.qlim[0]) and np.all(dh_to_abb(q) <= robot.qlim[1]))
    print(f"target   x y z = {x:.2f} {y:.2f} {z:.2f} mm, t4 t5 = {t4:.2f} {t5:.2f} deg")
    print("ABB (deg) " + " ".join(f"{v:9.3f}" for v in abb))
    print("DH  (deg) " + " ".join(f"{v:9.3f}" for v in np.degrees(q)))
    print("within joint limits: " + ("yes" if inside else "NO"))
    print("tool pose (m):")
    for row in robot.fkine(q):
        print("  " + " ".join(f"{v:9.5f}" for v in row))
    return EXIT_OK if inside else EXIT_PROGRAM


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="robolang",
        description="A BASIC-like robot language on a compute server and a simulated ABB IRB-6.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser("target", help="joint angles and pose of an IRB-6 target x y z t4 t5")
    p.add_argument("values", nargs=5, type=float, metavar="V",
                   help="x y z (mm) t4 t5 (ABB degrees)")
    p.add_argument("--tcp", type=float, default=0.0,
                   help="tool centre point beyond the flange, mm (default 0: the flange centre)")
    p.set_defaults(func=_cmd_target)

    from . import app
    app.add_run_arguments(sub.add_parser("run", help="run a .rob program on the simulated IRB-6"))
    app.add_check_arguments(sub.add_parser("check",
                                           help="check a whole .rob program before any motion"))
    _add_optional(sub, "robolang.server", "add_serve_arguments", "serve",
                  "run a compute server")
    _add_optional(sub, "robolang.viewer", "add_view_arguments", "view",
                  "replay a saved run in the browser viewer")
    app.add_cache_arguments(sub.add_parser("cache", help="inspect or clear the trajectory cache"))
    _add_optional(sub, "robolang.repl", "add_repl_arguments", "repl",
                  "the interactive robot monitor (the default)")
    return parser


def _add_optional(sub, module: str, adder: str, name: str, help_text: str) -> None:
    """Register a sub-command whose implementation lives in another package."""
    import importlib

    try:
        mod = importlib.import_module(module)
        add = getattr(mod, adder)
    except (ImportError, AttributeError):
        return
    p = sub.add_parser(name, help=help_text)
    add(p)


def main(argv=None) -> int:
    parser = build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    if not argv:
        argv = ["repl"] if "repl" in parser._subparsers._group_actions[0].choices else ["--help"]
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help is 0, a usage error 2
        return int(exc.code or 0)
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_USAGE
    try:
        return int(args.func(args) or 0)
    except RobolangError as exc:
        print(f"robolang: {exc}", file=sys.stderr)
        return EXIT_PROGRAM
    except KeyboardInterrupt:
        print("robolang: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # a bug, not the user's mistake: say so, without a traceback
        if os.environ.get("ROBOLANG_DEBUG"):
            raise
        print(f"robolang: internal error: {type(exc).__name__}: {exc}\n"
              "This is a bug in robolang, not in your program; please report it with the "
              "command you ran (ROBOLANG_DEBUG=1 shows the traceback).", file=sys.stderr)
        return EXIT_PROGRAM


if __name__ == "__main__":
    sys.exit(main())
