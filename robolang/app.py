"""``robolang run`` and ``robolang check``: a program file on the simulated IRB-6.

This module wires the stages together (lang → control → viewer); each stage
knows nothing of the command line.

Output streams: what the program PRINTs, the ``--trace`` event log and the run
report go to standard output; notices, warnings and errors to standard error.
With ``--trace`` the report leaves out its wall-clock figures, so the whole of
standard output is deterministic (the golden tests compare it exactly). With
``--json`` standard output is one JSON document instead (docs/cli.md).

Ctrl-C during ``robolang run`` is a break request: the controller stops the motion
between two setpoints, the robot holds, and the run ends with ``BREAK IN n``, the
report of what ran and exit status 130 (a second Ctrl-C interrupts at once).
"""

from __future__ import annotations

import argparse
import io
import json
import math
import os
import signal
import sys
from pathlib import Path

from .errors import Interrupted, RobolangError

#: Exit statuses: success, a program (user) error, a usage error, a break (Ctrl-C; 128 + SIGINT).
EXIT_OK, EXIT_PROGRAM, EXIT_USAGE, EXIT_BREAK = 0, 1, 2, 130
#: Statements `robolang check` follows before it gives up on a program (an endless loop).
CHECK_MAX_STEPS = 200_000
#: Motions `robolang check` computes before it gives up (each costs a trajectory).
CHECK_MAX_MOTIONS = 2_000
#: Distinct problems `robolang check` lists before it stops looking for more.
CHECK_MAX_PROBLEMS = 50
#: Wall-clock seconds `robolang check` explores before it gives up (docs/language.md).
CHECK_MAX_SECONDS = 120.0


def _server_arg(text: str) -> str:
    from .server.client import parse_address
    try:
        host, port = parse_address(text)
    except RobolangError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return f"[{host}]:{port}" if ":" in host else f"{host}:{port}"


def _seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not 0 < value <= 3600:
        raise argparse.ArgumentTypeError(f"expected seconds in (0, 3600], got {text!r}")
    return value


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", help="program file (.rob)")
    p.add_argument("--server", type=_server_arg, metavar="HOST:PORT",
                   help="use a running compute server (default: start an embedded one)")
    p.add_argument("--server-timeout", type=_seconds, default=10.0, metavar="S",
                   help="seconds the compute server has for each answer (default %(default)g); "
                        "a late answer counts as a bad one")
    p.add_argument("--require-server", action="store_true",
                   help="exit non-zero when the compute server cannot be used, instead of "
                        "falling back to the controller's own profiles")
    cache = p.add_mutually_exclusive_group()
    cache.add_argument("--cache-dir", metavar="DIR",
                       help="trajectory cache directory (default: the user cache directory)")
    cache.add_argument("--no-cache", action="store_true",
                       help="keep computed trajectories in memory only")
    p.add_argument("--json", action="store_true",
                   help="print one JSON document on standard output instead of text "
                        "(docs/cli.md)")
    p.add_argument("--inputs", metavar="FILE",
                   help="digital inputs: lines 'TIME N V' (simulated seconds, input 1-16, "
                        "0 or 1; # comments)")
    p.add_argument("--scene", metavar="FILE",
                   help="the cell around the robot: a TOML scene file (docs/scene.md)")
    p.add_argument("--seed", type=_seed, default=0,
                   help="seed of the JPOS ... AVOID planner, 0 to 4294967294 (default 0)")
    p.add_argument("--robot", metavar="NAME",
                   help="the robot: irb6 (default), ur3, ur5, ur10, panda, puma560, stanford "
                        "or the path of a .urdf file (docs/robots.md)")


def add_run_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``robolang run``."""
    _common(p)
    p.add_argument("--trace", action="store_true",
                   help="print a deterministic event log (motions, cache, checks, fallbacks)")
    p.add_argument("--realtime", action="store_true", help="pace the robot to wall-clock time")
    p.add_argument("--no-torque-ff", action="store_true",
                   help="servo with velocity feedforward only (no precomputed torque)")
    from .plants import DEFAULT_PLANT, PLANTS
    p.add_argument("--plant", choices=PLANTS, default=DEFAULT_PLANT,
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
    p.add_argument("--max-rounds", type=_rounds, default=None, metavar="N",
                   help="without --inputs: rounds of a loop on an unknown input the check "
                        "explores on one path (default 10; docs/language.md, Check mode)")
    p.set_defaults(func=check_command)


def _seed(text: str) -> int:
    """``--seed``: a whole number the planner and the plan request take (0 to
    ``MAX_SEED``, docs/scene.md *Planning*)."""
    from .server.messages import MAX_SEED
    try:
        value = int(text)
    except ValueError:
        value = -1
    if not 0 <= value <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"expected a whole number 0 to {MAX_SEED}, "
                                         f"got {text!r}")
    return value


def _rounds(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if not 1 <= value <= 1000:
        raise argparse.ArgumentTypeError(f"expected a whole number of rounds 1 to 1000, "
                                         f"got {text!r}")
    return value


def _read(path: str) -> str | int:
    """The program text, or the exit code after a message (unreadable: usage; not
    UTF-8: a program error, ``FILE:LINE:COL: not UTF-8 text (byte 0xff)``)."""
    data = _read_bytes(path)
    return data if isinstance(data, int) else _decode(data, path)


def _read_bytes(path: str) -> bytes | int:
    """The file's bytes, or the exit code after a message (unreadable: usage)."""
    try:
        return Path(path).read_bytes()
    except OSError as exc:
        print(f"robolang: cannot read {path}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_USAGE


def _decode(data: bytes, path: str) -> str | int:
    """The program text of ``data``, or the exit code after a message (not UTF-8)."""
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


def _load(path: str, args=None, *, json_mode: bool = False):
    """``(text, name, program, server_start)`` of a program file, or the exit code after a
    message. ``server_start``: the embedded server, started before parsing when the
    program has an IPRETRAJ and no ``--server`` is given (:func:`_prestart`).

    With ``json_mode`` a syntax error is also printed as the JSON document of
    :func:`_syntax_json` on standard output (the message still goes to standard error).
    """
    data = _read_bytes(path)
    if isinstance(data, int):
        return data
    start = _prestart(args, data)       # before the language's imports (docs/performance.md)
    text = _decode(data, path)
    if isinstance(text, int):
        if start is not None:
            start.cancel()
        return text
    from .lang import parse
    try:
        return (text, os.path.basename(path), parse(text, path, _robot_resolver(args)),
                start)
    except RobolangError as exc:
        if start is not None:
            start.cancel()
        print(exc, file=sys.stderr)
        if json_mode:
            _print_json(_syntax_json(path, exc))
        return EXIT_PROGRAM


def _robot_option(args) -> int | None:
    """Load ``--robot NAME`` (kept as ``args.robot_model``); the exit code after a message
    when it names no robot, else None."""
    name = getattr(args, "robot", None)
    if name is None:
        return None
    from .robot import load
    try:
        args.robot_model = load(name)
    except RobolangError as exc:
        print(f"robolang: --robot {name}: {exc}", file=sys.stderr)
        return EXIT_USAGE
    return None


def _robot_resolver(args):
    """The function :func:`robolang.lang.parse` chooses the program's robot with: the
    program's ``ROBOT "NAME"`` or ``--robot NAME`` (both: the same robot), loaded once
    and kept as ``args.robot_model`` for the controller (docs/robots.md)."""
    chosen = getattr(args, "robot", None) if args is not None else None

    def key(name: str) -> str:
        return name.strip().lower().replace("-", "").replace("_", "").replace(" ", "")

    def resolve(name):
        from .errors import InputError
        from .lang.machine import RobotForm
        from .robot import load
        if name is not None and chosen is not None and key(name) != key(chosen):
            raise InputError(f'the program selects ROBOT "{name}", but --robot {chosen} '
                             f"was given; give one robot")
        pick = name if name is not None else chosen
        if pick is None:
            return None
        robot = getattr(args, "robot_model", None) if chosen is not None else None
        if robot is None:
            robot = load(pick)
        if args is not None:
            args.robot_model = robot
        return RobotForm.of(robot, pick)
    return resolve


def _inputs(args):
    """The ``--inputs`` schedule, ``()`` without one, or the exit code after a message."""
    if not getattr(args, "inputs", None):
        return ()
    text = _read(args.inputs)
    if isinstance(text, int):           # unreadable or not UTF-8: said already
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


def _prestart(args, data: bytes):
    """Begin starting the embedded compute server now, in the background, when the
    program will ask for it (the word IPRETRAJ, in any case, in the file's bytes ``data``:
    this runs before the text is decoded, so before the language is imported), no
    ``--server`` is given and the trajectory cache is empty (so every motion needs the
    server): its start then overlaps with the imports, the parsing and the controller's
    set-up (docs/performance.md, start-up). The first motion that is not a cache hit
    connects. With cached entries the server starts at the first miss (never, when every
    motion is a hit)."""
    if args is None or args.server is not None or b"IPRETRAJ" not in data.upper():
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
def _print_json(doc: dict) -> None:
    print(json.dumps(doc, indent=2, ensure_ascii=False, allow_nan=False))


def _syntax_json(path: str, exc: RobolangError) -> dict:
    """The JSON document of a program that does not parse (docs/cli.md)."""
    errors = getattr(exc, "errors", None) or [exc]
    problems = [{"kind": "syntax", "line": getattr(e, "line", None),
                 "column": getattr(e, "column", None),
                 "message": getattr(e, "message", str(e)), "hint": getattr(e, "hint", None)}
                for e in errors]
    return {"file": path, "ended": {"status": "syntax error", "line": None, "code": None,
                                    "text": "syntax error", "message": str(exc)},
            "exit": EXIT_PROGRAM, "problems": problems}


class BreakRequest:
    """Ctrl-C as a break request, for the controller's and the interpreter's ``should_stop``.

    Inside ``with``, the first SIGINT only sets the request (the controller stops the motion
    between two setpoints and the robot holds); a second one raises KeyboardInterrupt.
    Outside the main thread (no signal handler possible) Ctrl-C stays KeyboardInterrupt.
    """

    def __init__(self):
        self.requested = False
        self._previous = None

    def __call__(self) -> bool:
        return self.requested

    def _on_sigint(self, signum, frame):
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True

    def __enter__(self):
        try:
            self._previous = signal.signal(signal.SIGINT, self._on_sigint)
        except ValueError:
            self._previous = None
        return self

    def __exit__(self, *exc_info):
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)
        return False


def ended(status: str, line=None, code=None, message=None) -> dict:
    """How a run ended, for the report's ``ended:`` line and ``--json`` (docs/cli.md).

    ``status`` is ``"end"`` (END or the last line), ``"stop"`` (STOP), ``"break"``
    (Ctrl-C) or ``"error"`` (``code`` is the runtime error's code, e.g. ``"LIMIT"``).
    """
    at = f" IN {line}" if line is not None else ""
    text = {"end": "END", "stop": f"STOP{at}", "break": f"BREAK{at}"}.get(
        status, f"?{code or 'ERROR'}{at}")
    return {"status": status, "line": line, "code": code, "text": text, "message": message}


def _on_break(controller, program, line):
    """After a break request: stop a motion still moving (prefetch), print the BREAK message
    and return ``(ended, exit status)``. The break is at the line of the motion it
    interrupted, if one was moving (with prefetch the interpreter may be further on)."""
    controller.halt()
    motions = controller.report()["motions"]
    if motions and motions[-1].get("interrupted"):
        line = motions[-1]["line"]
    print(_break_message(controller, program, line), file=sys.stderr)
    return ended("break", line), EXIT_BREAK


def _break_message(controller, program, line) -> str:
    """``BREAK IN 30: JPOS … stopped 2.250 s into its 5.000 s; …`` and the program line."""
    motions = controller.report()["motions"]
    last = motions[-1] if motions else None
    text = "BREAK" + (f" IN {line}" if line is not None else "")
    if last is not None and last.get("interrupted") and last["line"] == line:
        dt = controller.dt
        text += (f": {last['op']} {' '.join(f'{v:.2f}' for v in last['target'])} stopped "
                 f"{last['samples'] * dt:.3f} s into its {last['duration_s']:.3f} s; "
                 f"the robot holds its position")
    src = program.get(line) if line is not None else None
    if src is not None and src.source:
        text += "\n    " + src.source.strip()
    return text


def _prepare(args, json_mode: bool):
    """The inputs schedule, the cell and the loaded program of ``run``/``check``, or the
    exit status of the first option or file that is refused. The inputs are read before
    the program, whose loading may start the compute server in the background."""
    inputs = _inputs(args)
    if isinstance(inputs, int):
        return inputs
    cell = _scene(args)
    if isinstance(cell, int):
        return cell
    bad = _robot_option(args)
    if bad is not None:
        return bad
    loaded = _load(args.file, args, json_mode=json_mode)
    if isinstance(loaded, int):
        return loaded
    return inputs, cell, loaded


def run_command(args) -> int:
    """``robolang run FILE``: run a program, print its output and the run report."""
    json_mode = getattr(args, "json", False)
    prepared = _prepare(args, json_mode)
    if isinstance(prepared, int):
        return prepared
    inputs, cell, loaded = prepared
    text, name, program, start = loaded

    from .control import Controller
    from .control.recording import finite
    from .lang import Interpreter
    from .lang.errors import ProgramRuntimeError

    out = io.StringIO() if json_mode else sys.stdout
    trace_lines: list[str] = []
    if not args.trace:
        trace_line = None
    elif json_mode:
        trace_line = trace_lines.append
    else:
        trace_line = (lambda s: print(s, file=out, flush=True))
    observers = []
    viewer = None
    if args.view:
        from .viewer import Viewer
        viewer = Viewer(port=args.port)
        observers.append(viewer)
    stop = BreakRequest()
    controller = Controller(getattr(args, "robot_model", None), server=args.server,
                            cache_dir=_cache_dir(args),
                            compute_timeout=getattr(args, "server_timeout", 10.0),
                            torque_ff=not args.no_torque_ff, realtime=args.realtime or args.view,
                            plant=args.plant, observers=observers, trace=trace_line,
                            output=lambda s: print(s, file=sys.stderr, flush=True),
                            should_stop=stop, name=name, program=text, server_start=start,
                            prefetch=args.realtime or args.view, inputs=inputs,
                            scene=cell, seed=getattr(args, "seed", 0))
    controller.precompute.require = getattr(args, "require_server", False)

    def on_trace(event):
        if event.lineno is not None:
            controller.line = event.lineno
        if trace_line is not None:
            trace_line(str(event))

    status = EXIT_OK
    how = ended("end")
    try:
        interp = Interpreter(program, controller, output=out.write, trace=on_trace,
                             should_stop=stop)
        with stop:
            result = interp.run()
        if result.status == "stop":
            how = ended("stop", result.lineno)
        if result.status == "break":
            how, status = _on_break(controller, program, result.lineno)
    except ProgramRuntimeError as exc:
        out.flush()
        print(exc, file=sys.stderr)
        how = ended("error", exc.lineno, exc.code, str(exc))
        status = EXIT_PROGRAM
    except Interrupted:              # a break that ended a motion moving in the background
        how, status = _on_break(controller, program, None)
    except RobolangError as exc:
        out.flush()
        print(exc, file=sys.stderr)
        how = ended("error", None, None, str(exc))
        status = EXIT_PROGRAM
    except KeyboardInterrupt:        # a second Ctrl-C: stop at once
        controller.halt()            # a motion moving in the background stops too
        line = controller.line if controller.line >= 0 else None
        how = ended("break", line)
        print("\n" + how["text"], file=sys.stderr)
        status = EXIT_BREAK
    finally:
        controller.close()
    recording = controller.recording()
    report = recording.report
    here = [round(v, 1) + 0.0 for v in controller.here()]
    if json_mode:
        names = controller.robot.target_form.names
        doc = {"file": args.file, "ended": how, "exit": status, "output": out.getvalue(),
               "report": finite(report), "events": recording.events,
               "robot_at": dict(zip(names, here))}
        if args.trace:
            doc["trace"] = trace_lines
    else:
        print(format_report(report, name=name, timing=not args.trace, ended=how["text"]),
              file=out)
        names = controller.robot.target_form.names
        x, y, z = here[:3]
        angles = " ".join(f"{n} {v:.1f}" for n, v in zip(names[3:], here[3:]))
        print(f"robot at x {x:.1f} y {y:.1f} z {z:.1f} mm, {angles} deg", file=out)
    if args.save:
        try:
            recording.save(args.save)
            print(f"run saved to {args.save}", file=sys.stderr)
        except (OSError, RobolangError) as exc:
            print(f"robolang: cannot save the run to {args.save}: {exc}", file=sys.stderr)
            status = status or EXIT_PROGRAM
    if json_mode:
        doc["exit"] = status
        _print_json(doc)
    if viewer is not None:
        viewer.finish(hold=args.hold)
    return status


#: Units of a refusal's value and limit in the language, by kind (revolute joints).
_KIND_UNITS = {"position": "deg", "limit": "deg", "velocity": "deg/s",
               "acceleration": "deg/s²", "torque": "N·m", "tacc": "s"}


def problem_json(problem, robot) -> dict:
    """A check problem as JSON: ``line``, ``code``, ``kind``, ``joint``, ``amount``, ``limit``
    and ``unit`` in language units (degrees for a revolute joint's angle and its rates, mm
    for a prismatic one's), ``min_time_s``, ``repeats``, ``message`` (docs/cli.md)."""
    cause = getattr(problem, "cause", None)
    code = getattr(problem, "code", None)
    kind = getattr(problem, "kind", None) or (
        "reach" if code == "OUT OF REACH" else code.lower().replace(" ", "_") if code else None)
    joint = getattr(problem, "joint", None)
    amount, limit = getattr(problem, "amount", None), getattr(problem, "limit", None)
    unit = _KIND_UNITS.get(kind) if amount is not None else None
    if unit is not None and unit.startswith("deg") and joint in robot.names:
        if robot.sigma[robot.names.index(joint)] == 0:
            amount, limit = math.degrees(amount), math.degrees(limit)
        else:
            amount, limit, unit = amount * 1000.0, limit * 1000.0, "mm" + unit[3:]
    return {"line": getattr(problem, "lineno", None), "code": code, "kind": kind, "joint": joint,
            "amount": None if amount is None else round(float(amount), 6),
            "limit": None if limit is None else round(float(limit), 6), "unit": unit,
            "time_s": getattr(cause, "time", None),
            "min_time_s": getattr(cause, "min_time", None),
            "repeats": getattr(problem, "repeats", 0),
            "message": getattr(problem, "headline", str(problem)),
            **({"when": list(problem.when)} if getattr(problem, "when", ()) else {})}


def check_command(args) -> int:
    """``robolang check FILE``: parse and check every reachable motion before any runs."""
    json_mode = getattr(args, "json", False)
    prepared = _prepare(args, json_mode)
    if isinstance(prepared, int):
        return prepared
    inputs, cell, loaded = prepared
    text, name, program, start = loaded

    from .control import Controller
    from .lang import Interpreter

    # the controller's warnings (a damaged cache entry, a server that cannot be used), once
    # each on standard error at the end as `run` gives them: explored paths repeat them
    warnings: dict[str, None] = {}

    def warn(line: str) -> None:
        if line.startswith("warning:"):
            warnings.setdefault(line, None)

    controller = Controller(getattr(args, "robot_model", None), server=args.server,
                            cache_dir=_cache_dir(args), check_only=True,
                            compute_timeout=getattr(args, "server_timeout", 10.0),
                            output=warn, name=name, program=text,
                            server_start=start, inputs=inputs, scene=cell,
                            seed=getattr(args, "seed", 0))
    controller.precompute.require = getattr(args, "require_server", False)
    problems = []
    interp = None

    import time
    deadline = time.monotonic() + CHECK_MAX_SECONDS

    def enough() -> bool:
        # motion statements computed (passed or refused), counted by the interpreter: a
        # trace would format every statement just for this count
        return (interp.motion_calls >= CHECK_MAX_MOTIONS
                or len(interp.problems) >= CHECK_MAX_PROBLEMS
                or time.monotonic() > deadline)

    result = None
    try:
        # without --inputs the inputs are unknown: the check explores both values of each
        # (docs/language.md, Check mode); with them it follows that schedule, as the run
        interp = Interpreter(program, controller, output=lambda s: None, collect_errors=True,
                             max_steps=CHECK_MAX_STEPS,
                             should_stop=enough, explore=not inputs,
                             max_rounds=getattr(args, "max_rounds", None))
        result = interp.run()
        problems = list(result.problems)
    except RobolangError as exc:
        problems = [exc]
    finally:
        controller.close()
    report = controller.report()["program"]
    n = report.get("motions", 0)
    stopped = result is not None and result.status == "break"
    note = _fallback_note(name, report, args.server)
    lines = [note] if note else []
    # the time chosen for each motion given without one (SPEED; docs/language.md)
    lines += [f"note: {m['op']} at line {m['line']} runs {m['time_chosen']}"
              for m in controller.report()["motions"] if m.get("time_chosen")]
    lines += [p.summary() if hasattr(p, "summary") else str(p) for p in problems]
    trapped = list(interp.trapped) if interp is not None else []
    # an error the program handles itself (ON ERROR): shown, not a problem
    lines += [f"trapped by ON ERROR: {p.path_headline()}" for p in trapped]
    ex = interp.exploration if interp is not None else None
    cuts = list(ex.cuts.values()) if ex is not None else []
    # a bound of the exploration: those paths were not followed to their end
    lines += [f"{name}: {c.text()}" for c in cuts]
    unreached = interp.unreached_motions() if interp is not None and result is not None else []
    if unreached and not stopped:
        # a branch the run did not take (an IF, or inputs: --inputs): not checked
        which = ", ".join(str(k) for k in unreached)
        how = ("not reached" if ex is None else "not reached on any path" if not cuts
               else "not reached within the check's bounds")
        lines.append(f"{name}: {how}, so not checked: the motion"
                     f"{'s' if len(unreached) > 1 else ''} of line"
                     f"{'s' if len(unreached) > 1 else ''} {which}")
    why = None
    incomplete = stopped or bool(cuts)
    on = f" on {ex.paths} paths" if ex is not None and ex.paths > 1 else ""
    if stopped:
        if len(problems) >= CHECK_MAX_PROBLEMS:
            why = f"{len(problems)} problems"
        else:
            why = f"{interp.motion_calls:,} motions (an endless loop?)"
        lines.append(f"{name}: the check stopped at line {result.lineno} after {why}; "
                     f"the rest of the program was not checked")
    if incomplete and not problems:
        lines.append(f"{name}: no problem in the part checked, but the check is incomplete; "
                     f"{n} motion{'s' if n != 1 else ''} passed the check{on}; nothing moved")
    elif problems:
        lines.append(f"{name}: {len(problems)} problem{'s' if len(problems) != 1 else ''}; "
                     f"{n} motion{'s' if n != 1 else ''} passed the check{on}; nothing moved")
    else:
        lines.append(f"{name}: OK, {n} motion{'s' if n != 1 else ''} checked{on}, "
                     f"nothing moved")
    status = EXIT_PROGRAM if problems or incomplete else EXIT_OK
    for line in warnings:
        print(line, file=sys.stderr)
    if json_mode:
        doc = {"file": args.file, "ok": status == EXIT_OK, "complete": not incomplete,
               "motions_checked": n, "exit": status,
               "stopped": ({"line": result.lineno, "after": why} if stopped else None),
               "problems": [problem_json(p, controller.robot) for p in problems],
               "trapped": [problem_json(p, controller.robot) for p in trapped],
               "unreached_lines": unreached if not stopped else [],
               "fallback_note": note}
        if ex is not None:          # the program reads inputs: how they were explored
            doc["explored"] = {"paths": ex.paths, "forks": ex.forked, "merged": ex.merges,
                               "cuts": [{"kind": c.kind, "line": c.line, "bound": c.bound,
                                         "count": c.count, "text": c.text()} for c in cuts]}
        _print_json(doc)
    else:
        print("\n".join(lines))
    return status


def _fallback_note(name: str, report: dict, server) -> str | None:
    """The line `robolang check` prints when motions were checked on the controller's
    fallback profile because the compute server could not be used (None: none were)."""
    k = report.get("fallbacks", 0)
    if not k:
        return None
    where = f"at {server}" if server else "(embedded)"
    return (f"{name}: note: the compute server {where} could not be used; {k} "
            f"motion{'s were' if k != 1 else ' was'} checked on the controller's fallback "
            f"profile, not on the trajectory the server would plan")


def add_cache_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``robolang cache``."""
    p.add_argument("action", nargs="?", default="info", choices=("info", "clear"),
                   help="show (info, the default) or empty (clear) the cache")
    p.add_argument("--cache-dir", metavar="DIR", help="cache directory (default: the user's)")
    p.set_defaults(func=cache_command)


def cache_command(args) -> int:
    """``robolang cache info|clear``."""
    from .control.cache import clear_cache_dir, default_cache_dir, scan_cache_dir
    directory = Path(args.cache_dir) if args.cache_dir else default_cache_dir()
    if directory.exists() and not directory.is_dir():
        # a file is no cache, not an empty one (docs/cli.md, robolang cache)
        what = f"--cache-dir {args.cache_dir}" if args.cache_dir else \
            f"the cache directory {directory}"
        print(f"robolang: cache: {what}: not a directory", file=sys.stderr)
        return EXIT_USAGE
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


def format_report(report: dict, *, name: str = "", timing: bool = True,
                  ended: str | None = None) -> str:
    """The run report as text.

    ``ended`` (e.g. ``"END"``, ``"STOP IN 70"``, ``"?LIMIT IN 30"``, ``"BREAK IN 30"``) is
    shown as the line ``ended: …`` after the title (docs/cli.md).

    ``timing=False`` (the ``--trace`` mode) leaves out wall-clock figures and rounds the
    simulation figures coarser — errors to 0.01 mm / 0.01°, torques to 1 N·m — than the
    servo's friction dead band moves them, so the text is the same on every machine.
    """
    p = report["program"]
    e_nd, t_nd = (3, 1) if timing else (2, 0)
    lines = [f"--- run report{': ' + name if name else ''} ---"]
    if ended is not None:
        lines.append(f"ended: {ended}")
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
