"""``robolang run`` and ``robolang check``: a program file on the simulated IRB-6.

This module wires the stages together (lang → control → viewer); each stage
knows nothing of the command line.

Output streams: what the program PRINTs, the ``--trace`` event log and the run
report go to standard output; notices, warnings and errors to standard error.
With ``--trace`` the report leaves out its wall-clock figures, so the whole of
standard output is deterministic (the golden tests compare it exactly).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from .errors import RobolangError

EXIT_OK, EXIT_PROGRAM, EXIT_USAGE = 0, 1, 2
PLANTS = ("payload", "masses", "payload+masses", "exact")
#: Statements `robolang check` follows before it gives up on a program (an endless loop).
CHECK_MAX_STEPS = 200_000
#: Motions `robolang check` computes before it gives up (each costs a trajectory).
CHECK_MAX_MOTIONS = 2_000
#: Distinct problems `robolang check` lists before it stops looking for more.
CHECK_MAX_PROBLEMS = 50
_CHECK_MOTIONS = frozenset({"JPOS", "JVIA", "CPOS", "CVIA", "CCIRC", "JANG", "HOME"})


def _server_arg(text: str) -> str:
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise argparse.ArgumentTypeError(f"expected HOST:PORT, got {text!r}")
    return text


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", help="program file (.rob)")
    p.add_argument("--server", type=_server_arg, metavar="HOST:PORT",
                   help="use a running compute server (default: start an embedded one)")
    cache = p.add_mutually_exclusive_group()
    cache.add_argument("--cache-dir", metavar="DIR",
                       help="trajectory cache directory (default: the user cache directory)")
    cache.add_argument("--no-cache", action="store_true",
                       help="keep computed trajectories in memory only")


def add_run_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``robolang run``."""
    _common(p)
    p.add_argument("--trace", action="store_true",
                   help="print a deterministic event log (motions, cache, checks, fallbacks)")
    p.add_argument("--realtime", action="store_true", help="pace the robot to wall-clock time")
    p.add_argument("--no-torque-ff", action="store_true",
                   help="servo with velocity feedforward only (no precomputed torque)")
    p.add_argument("--plant", choices=PLANTS, default="masses",
                   help="the simulated robot against the controller's model: link masses "
                        "+10 %% (default), a 3 kg payload, both, or exactly the model")
    p.add_argument("--save", metavar="RUN_FILE",
                   help="save the run (trajectories, events, report) for `robolang view`")
    p.add_argument("--view", action="store_true",
                   help="show the run live in the browser viewer (implies --realtime)")
    p.add_argument("--port", type=int, default=8080, help="viewer port (default 8080)")
    p.add_argument("--hold", action="store_true",
                   help="with --view: keep the viewer open after the program ends")
    p.set_defaults(func=run_command)


def add_check_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``robolang check``."""
    _common(p)
    p.set_defaults(func=check_command)


def _read(path: str) -> str | int:
    """The program text, or the exit code after a message (unreadable: usage; not
    UTF-8: a program error, ``FILE:LINE:COL: not UTF-8 text (byte 0xff)``)."""
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        print(f"robolang: cannot read {path}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_USAGE
    from .lang.parser import decode_program
    try:
        return decode_program(data, path)
    except RobolangError as exc:
        print(exc, file=sys.stderr)
        return EXIT_PROGRAM


def _cache_dir(args):
    if args.no_cache:
        return None
    if args.cache_dir:
        return args.cache_dir
    from .control.cache import default_cache_dir
    return default_cache_dir()


def _load(path: str):
    """``(text, name, program)`` of a program file, or the exit code after a message."""
    text = _read(path)
    if isinstance(text, int):
        return text
    from .lang import parse
    try:
        return text, os.path.basename(path), parse(text, path)
    except RobolangError as exc:
        print(exc, file=sys.stderr)
        return EXIT_PROGRAM


def run_command(args) -> int:
    """``robolang run FILE``: run a program, print its output and the run report."""
    loaded = _load(args.file)
    if isinstance(loaded, int):
        return loaded
    text, name, program = loaded

    from .control import Controller
    from .lang import Interpreter

    out = sys.stdout
    observers = []
    viewer = None
    if args.view:
        from .viewer import Viewer
        viewer = Viewer(port=args.port)
        observers.append(viewer)
    trace_line = (lambda s: print(s, file=out, flush=True)) if args.trace else None
    controller = Controller(server=args.server, cache_dir=_cache_dir(args),
                            torque_ff=not args.no_torque_ff, realtime=args.realtime or args.view,
                            plant=args.plant, observers=observers, trace=trace_line,
                            output=lambda s: print(s, file=sys.stderr, flush=True),
                            name=name, program=text)

    def on_trace(event):
        if event.lineno is not None:
            controller.line = event.lineno
        if args.trace:
            print(str(event), file=out, flush=True)

    status = EXIT_OK
    try:
        interp = Interpreter(program, controller, output=out.write, trace=on_trace)
        interp.run()
    except RobolangError as exc:
        out.flush()
        print(exc, file=sys.stderr)
        if args.trace:
            print(f"error: {exc}", file=out)
        status = EXIT_PROGRAM
    except KeyboardInterrupt:
        print("\nBREAK", file=sys.stderr)
        status = EXIT_PROGRAM
    finally:
        controller.close()
    report = controller.report()
    print(format_report(report, name=name, timing=not args.trace), file=out)
    x, y, z, t4, t5 = (round(v, 1) + 0.0 for v in controller.here())
    print(f"robot at x {x:.1f} y {y:.1f} z {z:.1f} mm, t4 {t4:.1f} t5 {t5:.1f} deg", file=out)
    if args.save:
        try:
            controller.recording().save(args.save)
            print(f"run saved to {args.save}", file=sys.stderr)
        except (OSError, RobolangError) as exc:
            print(f"robolang: cannot save the run to {args.save}: {exc}", file=sys.stderr)
            status = status or EXIT_PROGRAM
    if viewer is not None:
        viewer.finish(hold=args.hold)
    return status


def check_command(args) -> int:
    """``robolang check FILE``: parse and check every reachable motion before any runs."""
    loaded = _load(args.file)
    if isinstance(loaded, int):
        return loaded
    text, name, program = loaded

    from .control import Controller
    from .lang import Interpreter

    controller = Controller(server=args.server, cache_dir=_cache_dir(args), check_only=True,
                            output=lambda s: None, name=name, program=text)
    problems = []
    tried = [0]  # motion statements the check has computed (passed or refused)
    interp = None

    def count_motions(event):
        if event.kind == "machine" and event.text.split(" ", 1)[0] in _CHECK_MOTIONS:
            tried[0] += 1

    def enough() -> bool:
        return tried[0] >= CHECK_MAX_MOTIONS or len(interp.problems) >= CHECK_MAX_PROBLEMS

    result = None
    try:
        interp = Interpreter(program, controller, output=lambda s: None, collect_errors=True,
                             max_steps=CHECK_MAX_STEPS, trace=count_motions,
                             should_stop=enough)
        result = interp.run()
        problems = list(result.problems)
    except RobolangError as exc:
        problems = [exc]
    finally:
        controller.close()
    report = controller.report()["program"]
    for p in problems:
        print(p.summary() if hasattr(p, "summary") else p)
    n = report.get("motions", 0)
    stopped = result is not None and result.status == "break"
    if stopped:
        if len(problems) >= CHECK_MAX_PROBLEMS:
            why = f"{len(problems)} problems"
        else:
            why = f"{tried[0]:,} motions (an endless loop?)"
        print(f"{name}: the check stopped at line {result.lineno} after {why}; "
              f"the rest of the program was not checked")
    if stopped and not problems:
        print(f"{name}: no problem in the part checked, but the check is incomplete; "
              f"{n} motion{'s' if n != 1 else ''} passed the check; nothing moved")
        return EXIT_PROGRAM
    if problems:
        print(f"{name}: {len(problems)} problem{'s' if len(problems) != 1 else ''}; "
              f"{n} motion{'s' if n != 1 else ''} passed the check; nothing moved")
        return EXIT_PROGRAM
    print(f"{name}: OK, {n} motion{'s' if n != 1 else ''} checked, nothing moved")
    return EXIT_OK


def add_cache_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``robolang cache``."""
    p.add_argument("action", choices=("info", "clear"), help="show or empty the cache")
    p.add_argument("--cache-dir", metavar="DIR", help="cache directory (default: the user's)")
    p.set_defaults(func=cache_command)


def cache_command(args) -> int:
    """``robolang cache info|clear``."""
    from .control.cache import clear_cache_dir, default_cache_dir, scan_cache_dir
    directory = Path(args.cache_dir) if args.cache_dir else default_cache_dir()
    if args.action == "clear":
        n = clear_cache_dir(directory)
        print(f"removed {n} cached trajector{'y' if n == 1 else 'ies'} from {directory}")
    else:
        s = scan_cache_dir(directory)
        n = s["entries"]
        line = f"{directory}: {n} trajector{'y' if n == 1 else 'ies'}, " \
               f"{s['entry_bytes'] / 1e6:.1f} MB"
        for count, one, many, note in (
                (s["damaged"], "damaged entry", "damaged entries", "removed by clear"),
                (s["old"], "entry", "entries", "of an older format, removed by clear"),
                (s["temp"], "stray temporary file", "stray temporary files", "removed by clear"),
                (s["other"], "other file", "other files", "not the cache's, left alone")):
            if count:
                line += f"; {count} {one if count == 1 else many} ({note})"
        print(line)
    return EXIT_OK


def _joint_list(values, nd=3) -> str:
    return " ".join(f"{round(float(v), nd) + 0.0:.{nd}f}" for v in values)


def format_report(report: dict, *, name: str = "", timing: bool = True) -> str:
    """The run report as text.

    ``timing=False`` (the ``--trace`` mode) leaves out wall-clock figures and rounds the
    simulation figures coarser — errors to 0.01 mm / 0.01°, torques to 1 N·m — than the
    servo's friction dead band moves them, so the text is the same on every machine.
    """
    p = report["program"]
    e_nd, t_nd = (3, 1) if timing else (2, 0)
    lines = [f"--- run report{': ' + name if name else ''} ---"]
    lines.append(f"motions {p['motions']} ({p['fallbacks']} on fallback, "
                 f"{p['trapezoid_motions']} on the controller's trapezoid), "
                 f"{p['samples']} samples, simulated {p['simulated_time_s']:.3f} s")
    lines.append(f"cache {p['cache_hits']} hits, {p['cache_misses']} misses; torque feedforward "
                 f"{'on' if p['torque_ff'] else 'off'}; plant {p['plant']}")
    lines.append(f"tracking error max (deg)  {_joint_list(p['max_error_deg'], e_nd)}")
    lines.append(f"tracking error RMS (deg)  {_joint_list(p['rms_error_deg'], e_nd)}")
    lines.append(f"tool error max {_joint_list([p['max_tool_error_mm']], e_nd)} mm, "
                 f"RMS {_joint_list([p['rms_tool_error_mm']], e_nd)} mm")
    lines.append(f"peak torque (N·m)         {_joint_list(p['peak_torque_Nm'], t_nd)}")
    if any(p.get("saturated_samples", [])):
        lines.append(f"saturated samples         {_joint_list(p['saturated_samples'], 0)}")
    if timing:
        rt = p.get("realtime_factor")
        lines.append(f"compute {p['compute_time_s']:.3f} s, servo simulation "
                     f"{p['servo_wall_s']:.3f} s" + (f" ({rt:.0f}x real time)" if rt else ""))
    return "\n".join(lines)
