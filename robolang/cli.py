"""The ``robolang`` command.

Exit codes: 0 success, 1 program (user) error, 2 usage error, 130 interrupted,
141 standard output closed by its reader (``robolang run … | head``, quietly).
"""

from __future__ import annotations

import argparse
import os
import sys

from .errors import RobolangError

EXIT_OK, EXIT_PROGRAM, EXIT_USAGE = 0, 1, 2
#: Exit status when standard output is a closed pipe: 128 + SIGPIPE, as a shell reports it.
EXIT_BROKEN_PIPE = 141


#: The sub-commands: name -> (module, function adding its arguments, help text).
#: The parser lists them all without importing any; only the chosen one's module is
#: imported, to add its options (docs/performance.md, start-up). Each adder sets ``func``.
COMMANDS = {
    "run": ("robolang.app", "add_run_arguments", "run a .rob program on a simulated robot"),
    "check": ("robolang.app", "add_check_arguments",
              "check a whole .rob program before any motion"),
    "repl": ("robolang.repl", "add_repl_arguments",
             "the interactive robot monitor (the default)"),
    "serve": ("robolang.server.cli", "add_serve_arguments", "run a compute server"),
    "view": ("robolang.viewer.cli", "add_view_arguments",
             "replay a saved run in the browser viewer"),
    "cache": ("robolang.app", "add_cache_arguments",
              "inspect (info, the default) or clear the trajectory cache"),
    "target": ("robolang.target", "add_target_arguments",
               "joint angles and pose of a target (--robot NAME)"),
}
#: The command ``robolang`` runs without arguments.
DEFAULT_COMMAND = "repl"


class CommandUnavailable(RobolangError):
    """A sub-command's module cannot be imported (a broken installation, not a user error)."""


def _version() -> str:
    from . import __version__
    return f"robolang {__version__}"


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The ``robolang`` parser; only ``command``'s options are added (its module imported).

    Raises
    ------
    CommandUnavailable
        ``command``'s module or its argument function cannot be imported.
    """
    parser = argparse.ArgumentParser(
        prog="robolang",
        description="A BASIC-like robot language on a compute server and a simulated ABB IRB-6.")
    parser.add_argument("--version", action="version", version=_version())
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module, adder, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if name == command:
            _adder(name, module, adder)(p)
    return parser


def _adder(name: str, module: str, adder: str):
    import importlib

    try:
        return getattr(importlib.import_module(module), adder)
    except (ImportError, AttributeError) as exc:
        raise CommandUnavailable(f"the '{name}' command cannot be loaded ({type(exc).__name__}: "
                                 f"{exc}); the installation is incomplete") from None


def _command_of(argv: list[str]) -> str | None:
    """The sub-command named in ``argv``: its first word that is not an option."""
    for word in argv:
        if word == "--":
            return None
        if not word.startswith("-"):
            return word if word in COMMANDS else None
    return None


def main(argv=None) -> int:
    """The ``robolang`` command; returns its exit status.

    Without ``argv`` — the process's own command line (the console script, ``python -m
    robolang``) — the process ends when the command is done (:func:`_exit_now`).
    """
    own = argv is None
    argv = sys.argv[1:] if own else list(argv)
    if not argv:
        argv = [DEFAULT_COMMAND]
    from .blas import single_threaded_blas
    single_threaded_blas()      # before numpy: no spinning BLAS threads (robolang/blas.py)
    from .memory import retain_freed_memory
    retain_freed_memory()       # batched calls reuse freed blocks (docs/performance.md)
    try:
        status = _main(argv)
    except BrokenPipeError:
        _quiet_stdout()
        status = EXIT_BROKEN_PIPE
    return _exit_now(status) if own else status


def _quiet_stdout() -> None:
    """The reader went away (`robolang run … | head`): stop quietly, and keep Python's own
    flush of stdout at exit from failing again."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


def _exit_now(status: int) -> int:
    """End the process with ``status`` without the interpreter's teardown — freeing every
    module's objects one by one and a last full garbage collection, 30–100 ms after a
    run (docs/performance.md, start-up). Standard output and error are flushed and the
    exit handlers (:mod:`atexit`) run first, as at a normal exit. While another
    non-daemon thread runs (a normal exit waits for it), or under a profiler, tracer or
    debugger (``python -m cProfile -m robolang …`` reports after ``main`` returns), returns
    ``status`` instead."""
    import threading
    main_thread = threading.main_thread()
    if sys.getprofile() is not None or sys.gettrace() is not None or any(
            t is not main_thread and not t.daemon and t.is_alive()
            for t in threading.enumerate()):
        return status
    try:
        sys.stdout.flush()
    except BrokenPipeError:
        _quiet_stdout()
        status = status or EXIT_BROKEN_PIPE
    except (OSError, ValueError, AttributeError):
        pass
    import atexit
    run_exit_handlers = getattr(atexit, "_run_exitfuncs", None)
    if run_exit_handlers is None:       # not CPython: the normal exit
        return status
    run_exit_handlers()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError, AttributeError):
            pass
    os._exit(status)


def _main(argv: list[str]) -> int:
    try:
        parser = build_parser(_command_of(argv))
    except CommandUnavailable as exc:
        print(f"robolang: {exc}", file=sys.stderr)
        return EXIT_PROGRAM
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help and --version are 0, a usage error 2
        return int(exc.code or 0)
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_USAGE
    try:
        return int(args.func(args) or 0)
    except BrokenPipeError:
        raise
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
