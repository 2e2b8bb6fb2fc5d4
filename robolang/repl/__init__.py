"""The interactive robot monitor: ``robolang`` (no arguments) or ``robolang repl``.

A line-numbered BASIC session on the simulated IRB-6 with prompt-toolkit's highlighting,
completion, history and toolbar (docs/repl.md). :class:`Repl` is the engine (no
terminal needed); :mod:`robolang.repl.ui` the terminal front end.
"""

from __future__ import annotations

import os
import sys

from .session import Repl, format_status

__all__ = ["Repl", "add_repl_arguments", "run_repl", "format_status"]


def add_repl_arguments(parser) -> None:
    """Options of ``robolang repl``; sets ``func`` to :func:`run_repl`."""
    parser.add_argument("--server", metavar="HOST:PORT", type=_address, default=None,
                        help="compute server to use at IPRETRAJ (default: start an embedded "
                             "one on the loopback interface)")
    parser.add_argument("--realtime", action="store_true",
                        help="stream setpoints at wall-clock pace (default: simulated time)")
    parser.add_argument("--no-cache", action="store_true",
                        help="keep computed trajectories in memory only (default: the "
                             "persistent cache that robolang run uses)")
    parser.add_argument("--plant", choices=_plants(), default=_default_plant(),
                        help="the simulated robot vs the controller's model (default: "
                             "masses, as robolang run)")
    parser.add_argument("--robot", metavar="NAME", default=None,
                        help="the robot: irb6 (default), ur3, ur5, ur10, panda, puma560, "
                             "stanford or the path of a .urdf file (docs/robots.md)")
    parser.add_argument("--history", metavar="FILE", default=None,
                        help="history file (default: 'history' in the user's data directory)")
    parser.add_argument("--no-color", action="store_true",
                        help="no colours (also when the NO_COLOR variable is set)")
    parser.set_defaults(func=run_repl)


def _plants() -> tuple:
    from ..plants import PLANTS
    return tuple(PLANTS)


def _default_plant() -> str:
    from ..plants import DEFAULT_PLANT
    return DEFAULT_PLANT


def _address(text: str) -> str:
    import argparse

    from ..errors import InputError
    from ..server.client import parse_address

    try:
        host, port = parse_address(text)
    except InputError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return f"{host}:{port}"


def _machine_options(args) -> dict:
    return dict(server=args.server, realtime=args.realtime, cache=not args.no_cache,
                plant=args.plant, robot=getattr(args, "robot", None))


def _new_repl(args, **kw):
    """The session's :class:`Repl`, or the exit status 2 after the message when
    ``--robot`` names no robot (a usage error, as in run and check; docs/cli.md)."""
    from ..errors import ModelError
    try:
        return Repl(**kw, **_machine_options(args))
    except ModelError as exc:
        if getattr(exc, "option", None) != "--robot":
            raise
        print(f"robolang: {exc}", file=sys.stderr)
        return 2


def run_repl(args) -> int:
    """Run the REPL: interactive on a terminal, line by line when stdin is piped.

    Returns 0, or 1 in piped mode when a line failed (so scripts can tell); 2 when
    ``--robot`` names no robot.
    """
    interactive = sys.stdin.isatty() and sys.stdout.isatty()
    color = interactive and not args.no_color and not os.environ.get("NO_COLOR")
    if interactive:
        from . import ui

        # the controller is built once the first prompt is drawn; the banner follows
        # (docs/repl.md)
        repl = _new_repl(args, write=ui.styled_writer(color), background=True)
        if isinstance(repl, int):
            return repl
        try:
            session = ui.make_prompt_session(repl, history=ui.open_history(args.history),
                                             color=color)
            return ui.interactive(repl, session)
        finally:
            repl.close()
    repl = _new_repl(args)
    if isinstance(repl, int):
        return repl
    try:
        from .ui import piped

        return piped(repl, sys.stdin)
    finally:
        repl.close()
