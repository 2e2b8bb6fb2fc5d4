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
    p.add_argument("--inputs", metavar="FILE",
                   help="digital inputs: lines 'TIME N V' (simulated seconds, input 1-16, "
                        "0 or 1; # comments)")
    p.add_argument("--scene", metavar="FILE",
                   help="the cell around the robot: a TOML scene file (docs/scene.md)")
    p.add_argument("--seed", type=int, default=0,
                   help="seed of the JPOS ... AVOID planner (default 0)")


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


def _read(path: str) -> str | None:
    try:
        return Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        print(f"robolang: cannot read {path}: {getattr(exc, 'strerror', None) or exc}",
              file=sys.stderr)
        return None


def _cache_dir(args):
    if args.no_cache:
        return None
    if args.cache_dir:
        return args.cache_dir
    from .control.cache import default_cache_dir
    return default_cache_dir()


def _load(path: str, args=None):
    """``(text, name, program, server_start)`` of a program file, or the exit code after a
    message. ``server_start``: the embedded server, started before parsing when the
    program has an IPRETRAJ and no ``--server`` is given (:func:`_prestart`)."""
    text = _read(path)
    if text is None:
        return EXIT_USAGE
    start = _prestart(args, text)
    from .lang import parse
    try:
        return text, os.path.basename(path), parse(text, path), start
    except RobolangError as exc:
        if start is not None:
            start.cancel()
        print(exc, file=sys.stderr)
        return EXIT_PROGRAM


def _inputs(args):
    """The ``--inputs`` schedule, ``()`` without one, or the exit code after a message."""
    if not getattr(args, "inputs", None):
        return ()
    text = _read(args.inputs)
    if text is None:
        return EXIT_USAGE
    from .control.inputs import parse_inputs
    try:
        return parse_inputs(text, args.inputs)
    except RobolangError as exc:
        print(f"robolang: {exc}", file=sys.stderr)
        return EXIT_USAGE


def _scene(args):
    """The ``--scene`` cell, None without one, or the exit code after a message."""
    if not getattr(args, "scene", None):
        return None
    from .scene import load_scene
    try:
        return load_scene(args.scene)
    except RobolangError as exc:
        print(f"robolang: {exc}", file=sys.stderr)
        return EXIT_USAGE


def _prestart(args, text: str):
    """Begin starting the embedded compute server now, in the background, when the
    program will ask for it (the word IPRETRAJ in its text), no ``--server`` is given and
    the trajectory cache is empty (so every motion needs the server): its start then
    overlaps with the imports, the parsing and the controller's set-up (docs/performance.md,
    start-up). The first motion that is not a cache hit connects. With cached entries the
    server starts at the first miss (never, when every motion is a hit)."""
    if args is None or args.server is not None or "IPRETRAJ" not in text.upper():
        return None
    if not args.no_cache:
        from .dirs import trajectory_cache_dir
        if _holds_files(args.cache_dir or trajectory_cache_dir()):
            return None     # motions may all be cache hits: start the server at the first miss
    from .server.process import BackgroundStart
    return BackgroundStart(10.0)


def _holds_files(directory) -> bool:
    """Whether ``directory`` holds any file at any depth (stops at the first)."""
    try:
        for _, _, files in os.walk(directory):
            if files:
                return True
    except OSError:
        return True
    return False


def run_command(args) -> int:
    """``robolang run FILE``: run a program, print its output and the run report."""
    inputs = _inputs(args)  # before _load, which may start the server in the background
    if isinstance(inputs, int):
        return inputs
    cell = _scene(args)
    if isinstance(cell, int):
        return cell
    loaded = _load(args.file, args)
    if isinstance(loaded, int):
        return loaded
    text, name, program, start = loaded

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
                            name=name, program=text, server_start=start,
                            prefetch=args.realtime or args.view, inputs=inputs,
                            scene=cell, seed=getattr(args, "seed", 0))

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
        controller.halt()               # a motion moving in the background stops too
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
    inputs = _inputs(args)
    if isinstance(inputs, int):
        return inputs
    cell = _scene(args)
    if isinstance(cell, int):
        return cell
    loaded = _load(args.file, args)
    if isinstance(loaded, int):
        return loaded
    text, name, program, start = loaded

    from .control import Controller
    from .lang import Interpreter

    controller = Controller(server=args.server, cache_dir=_cache_dir(args), check_only=True,
                            output=lambda s: None, name=name, program=text,
                            server_start=start, inputs=inputs, scene=cell,
                            seed=getattr(args, "seed", 0))
    problems = []
    tried = [0]  # motion statements the check has computed (passed or refused)
    interp = None

    from .lang.machine import MOTION_OPS

    def count_motions(event):
        if event.kind == "machine" and event.text.split(" ", 1)[0] in MOTION_OPS:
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
    for p in (interp.trapped if interp is not None else ()):
        # an error the program handles itself (ON ERROR): shown, not a problem
        print(f"trapped by ON ERROR: {p.headline}")
    unreached = interp.unreached_motions() if interp is not None and result is not None else []
    if unreached and result.status != "break":
        # a branch the run did not take (an IF, or inputs: --inputs): not checked
        lines = ", ".join(str(n) for n in unreached)
        print(f"{name}: not reached, so not checked: the motion{'s' if len(unreached) > 1 else ''}"
              f" of line{'s' if len(unreached) > 1 else ''} {lines}")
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
    p.add_argument("action", nargs="?", default="info", choices=("info", "clear"),
                   help="show (info, the default) or empty (clear) the cache")
    p.add_argument("--cache-dir", metavar="DIR", help="cache directory (default: the user's)")
    p.set_defaults(func=cache_command)


def cache_command(args) -> int:
    """``robolang cache info|clear``."""
    from .control.cache import clear_cache_dir, default_cache_dir
    directory = Path(args.cache_dir) if args.cache_dir else default_cache_dir()
    if args.action == "clear":
        n = clear_cache_dir(directory)
        print(f"removed {n} cached trajector{'y' if n == 1 else 'ies'} from {directory}")
    else:
        files = list(directory.glob("*/*.npz")) if directory.is_dir() else []
        size = sum(f.stat().st_size for f in files)
        print(f"{directory}: {len(files)} trajectories, {size / 1e6:.1f} MB")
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
    if not p.get("clean", True):
        lines.append(f"NOT CLEAN: {p['limit_violations']} samples past a joint limit, "
                     f"{p['torque_saturated_s']:.3f} s at torque saturation")
    if timing and p.get("generator_wait_s") is not None:
        lines.append(f"robot waited {p['generator_wait_s']:.3f} s for the generator "
                     f"(motions computed while the previous one moved)")
    if timing:
        rt = p.get("realtime_factor")
        lines.append(f"compute {p['compute_time_s']:.3f} s, servo simulation "
                     f"{p['servo_wall_s']:.3f} s" + (f" ({rt:.0f}x real time)" if rt else ""))
    return "\n".join(lines)
