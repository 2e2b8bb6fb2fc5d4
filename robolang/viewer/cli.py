"""``robolang view RUN_FILE``: replay a saved Recording in the browser.

robolang/cli.py registers the sub-command with :func:`add_view_arguments` and
calls :func:`run_view`; ``robolang run --view`` and the REPL's ``VIEW`` use
:class:`robolang.viewer.Viewer` as a Controller observer instead (``Viewer(port=…)``,
then ``viewer.finish(hold=…)`` after the run).
"""

from __future__ import annotations

import argparse

from ..errors import InputError


def add_view_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``robolang view``: the recording file and the viewer options."""
    parser.add_argument("run_file", metavar="RUN_FILE",
                        help="a run saved by `robolang run --save FILE`")
    parser.add_argument("--speed", type=float, default=1.0,
                        help="playback speed, 0.1 to 10 times real time (default 1)")
    parser.add_argument("--host", default="127.0.0.1",
                        help="interface the viewer binds (default 127.0.0.1, this machine only)")
    parser.add_argument("--port", type=int, default=8080,
                        help="viewer port (default 8080; the next free one if taken; 0 any)")
    parser.add_argument("--seconds", type=float, default=None,
                        help="serve this long and exit (default: until Ctrl-C)")
    parser.set_defaults(func=run_view)


def run_view(args: argparse.Namespace) -> int:
    """Load ``args.run_file`` and serve it until Ctrl-C (or ``args.seconds``); returns 0.

    Raises :class:`~robolang.errors.RobolangError` for a missing or bad file and
    :class:`~robolang.errors.InputError` for a speed outside 0.1–10 or a bad port.
    """
    from ..control.recording import Recording
    from .app import SPEEDS, Viewer

    if not SPEEDS[0] <= args.speed <= SPEEDS[1]:
        raise InputError(f"--speed must be between {SPEEDS[0]} and {SPEEDS[1]}, got {args.speed}")
    if not 0 <= args.port <= 65535:
        raise InputError(f"--port must be 0 to 65535, got {args.port}")
    recording = Recording.load(args.run_file)
    viewer = Viewer(host=args.host, port=args.port)
    try:
        viewer.load(recording)
        viewer.speed = float(args.speed)
        viewer.sl_speed.value = float(args.speed)
        print(f"replaying {args.run_file} ({recording.t[-1] if len(recording.t) else 0.0:.2f} s); "
              "Ctrl-C to quit", flush=True)
        viewer.hold(args.seconds)
    finally:
        viewer.close()
    return 0
