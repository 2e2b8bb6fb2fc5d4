"""The REPL's engine, independent of the terminal: one program, one interpreter, one robot.

:class:`Repl` takes one typed line at a time (:meth:`Repl.handle`):

* ``30 JPOS ...`` stores or replaces line 30; ``30`` alone deletes it;
* a command (LIST RUN CONT NEW LOAD SAVE RENUM DELETE TRON TROFF STATUS HELP VIEW
  SETDI BYE EXIT) acts on the program or the session;
* anything else runs at once (immediate mode) on the same interpreter, so variables
  persist and ``JPOS 800 0 1000 5 -78 2`` moves the robot now.

A break request (:meth:`Repl.request_break`, which the terminal front end calls on
Ctrl-C) stops a running program between two setpoints; the robot holds its position and
``BREAK IN 40`` is printed; CONT resumes. No error loses the program or the robot state:
every error is printed and the session goes on.
"""

from __future__ import annotations

import re
import signal
import threading
from contextlib import contextmanager, nullcontext
from typing import Callable, Optional

from ..errors import InputError, Interrupted, ProgramError, RobolangError
from ..lang import Interpreter, Program, ProgramRuntimeError, parse, parse_line
from ..lang import ast as A
from .files import program_path, read_program, write_atomic
from .help import COMMANDS, Help
from .machine import MachineInBackground, build_controller

_COMMAND = re.compile(r"^\s*([A-Za-z]+)\b(.*)$", re.DOTALL)


class Repl:
    """The interactive robot monitor's state and commands.

    Parameters
    ----------
    machine : object, optional
        The controller to drive; default: the simulated IRB-6's
        :class:`~robolang.control.Controller` built with this REPL's break request
        as ``should_stop``.
    write : callable(text, style), optional
        Where all output goes; ``style`` is ``""``, ``"error"``, ``"info"`` or ``"break"``.
        Default: ``sys.stdout``.
    server : str, optional
        ``HOST:PORT`` of a compute server (default: the embedded one, at IPRETRAJ).
    realtime : bool
        Stream setpoints at wall-clock pace.
    cache : bool
        Use the persistent trajectory cache (as ``robolang run``); False: memory only.
    plant : str
        The simulated robot (see ``robolang run --plant``).
    viewer_factory : callable() -> viewer, optional
        Builds the viewer for VIEW (default ``robolang.viewer.Viewer``).
    background : bool
        Build the controller in a background thread (:class:`MachineInBackground`),
        which the terminal front end starts once the first prompt is drawn; the banner
        (:meth:`announce`) follows when it is built. Default: build it now.
    """

    def __init__(self, machine=None, *, write: Optional[Callable] = None,
                 server: Optional[str] = None, realtime: bool = False,
                 cache: bool = True, plant: str = "masses",
                 viewer_factory: Optional[Callable] = None, robot: Optional[str] = None,
                 background: bool = False):
        self._write = write if write is not None else _stdout_write
        # the robot (``--robot NAME``): its target form is the language's (docs/robots.md)
        model, form = None, None
        if robot is not None:
            from ..errors import ModelError
            from ..lang.machine import RobotForm
            from ..robot import load
            try:
                model = load(robot)
            except ModelError as exc:   # named as run and check name it (app._robot_option)
                err = ModelError(f"--robot {robot}: {exc}")
                err.option = "--robot"  # a usage error: run_repl exits 2, as run and check
                raise err from exc
            form = RobotForm.of(model, robot)
        self._break = False  # a plain flag: set from a signal handler, so no lock
        self._column = 0
        if machine is None:
            def build():
                return build_controller(server=server, realtime=realtime, cache=cache,
                                        plant=plant, should_stop=self.break_requested,
                                        output=self._note, robot=model)
            # background: the terminal front end starts it after the first prompt
            machine = MachineInBackground(build) if background else build()
        self.machine = machine
        #: the banner (:meth:`announce`) is still to be printed (background start only)
        self._banner_due = background
        self._banner_lock = threading.Lock()
        self.program = Program(filename="<input>", form=form)
        self.interp = self._interpreter()
        # immediate lines while a program is stopped run here, so that CONT survives them
        self._side = self._interpreter()
        self.tron = False
        self.done = False
        self.errors = 0
        self.filename: Optional[str] = None
        self.help = Help(form=form)
        self.viewer = None
        self._viewer_factory = viewer_factory
        self._live_inputs = None   # inputs set from the viewer (robolang.viewer.io.LiveInputs)
        self._status: dict = {}
        self._traced: Optional[int] = None
        self.running = False
        #: the text EDIT n puts in the next input line (the terminal front end reads it)
        self.edit_buffer = ""
        #: the JOG mode that ``JOG`` alone asked for (the terminal front end runs its keys)
        self.jog_mode = None
        self.refresh_status()

    def _interpreter(self) -> Interpreter:
        return Interpreter(self.program, self.machine, output=self.write,
                           notice=self._notice, trace=self._trace,
                           should_stop=self.break_requested)

    # ------------------------------------------------------------------ output
    def write(self, text: str, style: str = "") -> None:
        """Write ``text`` (keeps track of the column, so messages start on a new line)."""
        if not text:
            return
        self._write(text, style)
        self._column = 0 if text.endswith("\n") else self._column + len(text)

    def message(self, text: str, style: str = "") -> None:
        """Write a whole line (after a newline if the cursor is not at the line start)."""
        if self._column:
            self.write("\n")
        self.write(text.rstrip("\n") + "\n", style)

    def _note(self, text: str) -> None:
        self.message(text, "info")

    def _notice(self, text: str) -> None:
        text = text.replace("line None: ", "")
        notice = getattr(self.machine, "notice", None)
        if notice is not None:
            notice(text)
        else:
            self.message(f"note: {text}", "info")

    def _trace(self, event) -> None:
        if self._live_inputs is not None:   # inputs set in the viewer meanwhile
            self._live_inputs.drain()
        if not self.tron or event.kind != "stmt" or event.lineno is None:
            return
        line = self.program.get(event.lineno)
        first = line is not None and line.stmts and event.text == A.format_stmt(line.stmts[0])
        if first or event.lineno != self._traced:
            self.write(f"[{event.lineno}]")
        self._traced = event.lineno

    def error(self, exc: BaseException) -> None:
        self.errors += 1
        text = str(exc)
        if isinstance(exc, ProgramError) or text.startswith("?"):
            self.message(text, "error")
        else:
            self.message(f"?{text}", "error")

    # ------------------------------------------------------------------ break requests
    def request_break(self) -> None:
        """Ask the running program to stop (Ctrl-C); safe from a signal handler or thread."""
        self._break = True

    def break_requested(self) -> bool:
        return self._break

    @contextmanager
    def sigint_breaks(self):
        """While running: SIGINT (Ctrl-C in a terminal) requests a break instead of
        raising KeyboardInterrupt (only in the main thread; elsewhere a no-op)."""
        if threading.current_thread() is not threading.main_thread():
            yield
            return
        previous = signal.getsignal(signal.SIGINT)
        signal.signal(signal.SIGINT, lambda signum, frame: self.request_break())
        try:
            yield
        finally:
            signal.signal(signal.SIGINT, previous)

    # ------------------------------------------------------------------ the loop body
    def banner(self) -> str:
        """The first line of an interactive session (names the robot: waits for the
        controller)."""
        robot = getattr(self.machine, "robot", None)
        return (f"robolang REPL on the simulated {getattr(robot, 'label', 'IRB-6')}. "
                "HELP lists the commands; BYE or Ctrl-D leaves.")

    def announce(self) -> None:
        """Print :meth:`banner` if it is still due (a background start: once, by the
        first caller; later calls, and sessions that printed it themselves, do nothing)."""
        with self._banner_lock:
            due, self._banner_due = self._banner_due, False
        if due:
            self.message(self.banner(), "info")

    def handle(self, text: str) -> None:
        """Take one typed line. Never raises for a user's mistake (it is printed)."""
        text = text.rstrip("\r\n")
        if not text.strip():
            return
        self.announce()     # a line typed before the controller was built: banner first
        try:
            with (self._live_inputs.busy() if self._live_inputs is not None
                  else nullcontext()):
                self._dispatch(text)
        except RobolangError as exc:
            self.error(exc)
        except Exception as exc:  # a bug below us must not end the session
            self.error(InputError(f"INTERNAL ERROR: {type(exc).__name__}: {exc} "
                                  f"(please report it; the program and robot are kept)"))
        finally:
            if self._column:
                self.write("\n")
            self.refresh_status()

    def _dispatch(self, text: str) -> None:
        m = _COMMAND.match(text)
        if m:
            word, rest = m.group(1).upper(), m.group(2)
            if word in COMMANDS and not rest.lstrip().startswith("="):
                getattr(self, "cmd_" + word.lower())(rest.strip())
                return
        if text.lstrip()[:1].isdigit():
            self._store(text)
            return
        self._immediate(text)

    def _store(self, text: str) -> None:
        line = parse_line(text, form=self.program.form)
        if line.number is None:  # e.g. ".5 ..." — a number that is no line number
            self._immediate(text)
            return
        self.program.set_line(line)

    def _immediate(self, text: str) -> None:
        line = parse_line(text, form=self.program.form)
        stmts = line.stmts
        if len(stmts) == 1 and isinstance(stmts[0], A.Here) and len(stmts[0].names) == 1:
            # teaching: HERE P1 typed at the prompt stores the whole pose (a program's
            # HERE X still reads x alone, docs/repl.md)
            name = stmts[0].names[0]
            line = parse_line(f"{name} = HERE", form=self.program.form)
        if self.interp.can_continue and not _jumps(line.stmts):
            side = self._side
            side.variables = self.interp.variables
            side.arrays = self.interp.arrays
            side.generator = self.interp.generator
            try:
                self._run(lambda: side.execute(line), immediate=True)
            finally:
                self.interp.generator = side.generator
        else:
            self._run(lambda: self.interp.execute(line), immediate=True)

    # ------------------------------------------------------------------ running
    def _run(self, go: Callable, immediate: bool = False):
        self._break = False
        self._traced = None
        self.running = True
        try:
            with self.sigint_breaks():
                result = go()
        except ProgramRuntimeError as exc:
            self.error(exc)
            if not immediate:  # a failed program's via points must not bend the next move
                self._discard_vias()
            return
        finally:
            self.running = False
            self._break = False
        if result.status == "break":
            where = f" IN {result.lineno}" if result.lineno is not None else ""
            self.message(f"BREAK{where}", "break")
        elif result.status == "step":
            nxt = self.interp.next_line()
            self.message(f"STEP: next {A.format_line(nxt)}" if nxt is not None
                         else "STEP: the program ends", "break")
        elif result.status == "stop" and not immediate:
            self.message(f"STOP IN {result.lineno}", "break")
        return result

    def _discard_vias(self) -> None:
        discard = getattr(self.machine, "discard_vias", None)
        n = discard() if discard is not None else 0
        if n:
            self.message(f"note: {n} pending via point{'s' if n > 1 else ''} of the "
                         f"stopped program dropped", "info")

    # ------------------------------------------------------------------ commands
    def cmd_list(self, arg: str) -> None:
        lo, hi = _range(arg, "LIST")
        text = self.program.list(lo, hi)
        if text:
            self.write(text + "\n")

    def cmd_run(self, arg: str) -> None:
        if arg.startswith('"'):
            self.cmd_load(arg)
            arg = ""
        start = _number(arg, "RUN") if arg else None
        self._discard_vias()  # via points typed or left over do not belong to this run
        self._run(lambda: self.interp.run(start))

    def cmd_cont(self, arg: str) -> None:
        _no_args(arg, "CONT")
        self._run(self.interp.cont)

    def cmd_new(self, arg: str) -> None:
        _no_args(arg, "NEW")
        self.program.clear()
        self.interp.variables = {}
        self.filename = None

    def cmd_load(self, arg: str) -> None:
        path = program_path(_filename(arg, "LOAD"))
        loaded = parse(read_program(path), filename=str(path), robot=self.program.form)
        self.program.clear()
        for line in loaded.lines:
            self.program.set_line(line)
        self.program.filename = str(path)
        self.filename = str(path)
        self.message(f"loaded {len(loaded)} lines from {path}", "info")

    def cmd_save(self, arg: str) -> None:
        name = _filename(arg, "SAVE") if arg else self.filename
        if name is None:
            raise InputError('SAVE needs a file name, e.g. SAVE "pick.rob"')
        path = program_path(name)
        write_atomic(path, self.program.text())
        self.filename = str(path)
        self.message(f"saved {len(self.program)} lines to {path}", "info")

    def cmd_renum(self, arg: str) -> None:
        nums = [p for p in re.split(r"[\s,]+", arg) if p] if arg else []
        if len(nums) > 2:
            raise InputError(f"RENUM takes [start[,step]], got {arg!r}")
        start = _number(nums[0], "RENUM") if nums else 10
        step = _number(nums[1], "RENUM") if len(nums) > 1 else 10
        try:
            self.program.renum(start, step)
        except ValueError as exc:
            raise InputError(str(exc)) from None

    def cmd_delete(self, arg: str) -> None:
        if not arg:
            raise InputError("DELETE needs a line or a range, e.g. DELETE 30 or DELETE 30-50 "
                             "(NEW deletes everything)")
        lo, hi = _range(arg, "DELETE")
        lo = 0 if lo is None else lo
        hi = 1 << 30 if hi is None else hi
        self.program.delete(lo, hi)

    def cmd_tron(self, arg: str) -> None:
        _no_args(arg, "TRON")
        self.tron = True

    def cmd_troff(self, arg: str) -> None:
        _no_args(arg, "TROFF")
        self.tron = False

    def cmd_status(self, arg: str) -> None:
        _no_args(arg, "STATUS")
        self.refresh_status()
        self.write(format_status(self._status, self) + "\n")

    def cmd_help(self, arg: str) -> None:
        self.write((self.help.topic(arg) if arg else self.help.overview()) + "\n")

    def cmd_view(self, arg: str) -> None:
        _no_args(arg, "VIEW")
        if self.viewer is not None:
            self.message(f"viewer: {self.viewer.url}", "info")
            return
        machine = self.machine
        recorder = getattr(machine, "recorder", None)
        robot = getattr(machine, "robot", None)
        if recorder is None or robot is None:
            raise InputError("viewer not available: the controller has no live feed")
        factory = self._viewer_factory
        if factory is None:
            try:
                from ..viewer import Viewer
            except ImportError as exc:
                raise InputError(f"viewer not available ({exc})") from None

            def factory():
                return Viewer(port=8080, verbose=False)

        viewer = factory()
        viewer.on_start(robot, self.program.text())
        recorder.observers.append(viewer)
        self.viewer = viewer
        setdi = getattr(machine, "setdi", None)
        if setdi is not None and hasattr(viewer, "attach_inputs"):  # DIN from the browser
            from ..viewer.io import LiveInputs
            self._live_inputs = LiveInputs(setdi, on_error=self.error)
            viewer.attach_inputs(self._live_inputs.request)
            if hasattr(machine, "input_poll"):   # a waiting WAITDI sees them too
                machine.input_poll = self._live_inputs.drain
        self.message(f"viewer: {viewer.url}  (open it in a browser; motions show live)",
                     "info")

    def cmd_edit(self, arg: str) -> None:
        n = _number(arg, "EDIT") if arg else None
        if n is None:
            raise InputError("EDIT needs the number of a program line, e.g. EDIT 10")
        line = self.program.get(n)
        if line is None:   # as RUN n does for a line the program lacks
            raise ProgramRuntimeError("UNDEFINED LINE", f"EDIT {n}: there is no line {n}")
        self.edit_buffer = A.format_line(line)

    def cmd_step(self, arg: str) -> None:
        _no_args(arg, "STEP")
        if not self.interp.can_continue:
            self._discard_vias()
        result = self._run(self.interp.step)
        if result is not None and result.status == "end":
            self.message(f"STEP: the program ended in {result.lineno}", "break")

    def cmd_jog(self, arg: str) -> None:
        if not arg:     # JOG alone: the key mode (the terminal front end runs it)
            if not all(hasattr(self.machine, a) for a in ("jog", "jref", "jhere", "robot")):
                raise InputError("JOG: this machine cannot jog")
            if not self.interp.can_continue:
                self._discard_vias()
            from .jog import JogMode
            self.jog_mode = JogMode(self)
            return
        parts = [p for p in re.split(r"[\s,]+", arg) if p]
        try:
            axis, degrees = int(parts[0]), float(parts[1])
        except (IndexError, ValueError):
            raise InputError(f"JOG takes an axis and degrees, e.g. JOG 2, -5; got {arg!r}") \
                from None
        if len(parts) != 2:
            raise InputError(f"JOG takes an axis and degrees, e.g. JOG 2, -5; got {arg!r}")
        jog = getattr(self.machine, "jog", None)
        if jog is None:
            raise InputError("JOG: this machine cannot jog")
        if not self.interp.can_continue:
            self._discard_vias()
        self._run(lambda: self._jog(jog, axis, degrees), immediate=True)

    def _jog(self, jog, axis, degrees):
        from ..lang import RunResult
        try:
            jog(axis, degrees, self.interp.speed)
        except Interrupted:
            return RunResult("break", None, 1)
        return RunResult("end", None, 1)

    def cmd_setdi(self, arg: str) -> None:
        parts = [p for p in re.split(r"[\s,]+", arg) if p]
        if len(parts) != 2 or not all(p.isdigit() for p in parts):
            raise InputError(f"SETDI takes an input and a value, e.g. SETDI 1 1; got {arg!r}")
        n, v = int(parts[0]), int(parts[1])
        if not 1 <= n <= 16 or v not in (0, 1):
            raise InputError(f"SETDI n v: n is 1 to 16 and v 0 or 1, got {n} {v}")
        setdi = getattr(self.machine, "setdi", None)
        if setdi is None:
            raise InputError("SETDI: this machine has no digital inputs")
        setdi(n, v)

    def cmd_bye(self, arg: str) -> None:
        self.done = True

    cmd_exit = cmd_bye

    # ------------------------------------------------------------------ status
    def refresh_status(self) -> None:
        try:
            self._status = dict(self.machine.status())
        except Exception as exc:  # the toolbar must never break the session
            self._status = {"controller": f"status unavailable ({exc})"}

    def toolbar(self) -> str:
        """One line: server link, robot state and simulated time."""
        s = self._status
        if "controller" in s:
            return f" controller {s['controller']}"
        state = "running" if self.running else (
            "stopped (CONT)" if self.interp.can_continue else "idle")
        parts = [f"server {s.get('server', '?')}", f"robot {state}",
                 f"gripper {s.get('gripper', '?')}"]
        if "target" in s:
            parts.append("at " + " ".join(f"{v:.1f}" for v in s["target"]))
        if "time_s" in s:
            parts.append(f"t = {s['time_s']:.3f} s")
        if self.tron:
            parts.append("TRON")
        return " " + " │ ".join(parts)

    def close(self) -> None:
        """Shut the controller (and the embedded server) and the viewer down."""
        for obj in (self.machine, self.viewer):
            close = getattr(obj, "close", None)
            if close is not None:
                try:
                    close()
                except Exception:
                    pass


def _stdout_write(text: str, style: str = "") -> None:
    import sys

    sys.stdout.write(text)
    sys.stdout.flush()


def _jumps(stmts) -> bool:
    for s in stmts:
        if isinstance(s, (A.Goto, A.Gosub, A.Resume)) or (isinstance(s, A.If)
                                                          and s.target is not None):
            return True
        if isinstance(s, A.Simple) and s.op == "RETURN":
            return True
        if isinstance(s, A.If) and _jumps(s.body + s.orelse):
            return True
    return False


def _number(text: str, what: str) -> int:
    text = text.strip()
    if not text.isdigit():
        raise InputError(f"{what} takes line numbers (whole numbers), got {text!r}")
    return int(text)


def _range(arg: str, what: str) -> tuple:
    """``""`` → (None, None); ``"30"`` → (30, 30); ``"20-40"``, ``"-40"``, ``"20-"``."""
    arg = arg.replace(" ", "")
    if not arg:
        return None, None
    if "-" not in arg:
        n = _number(arg, what)
        return n, n
    lo, _, hi = arg.partition("-")
    return (_number(lo, what) if lo else None), (_number(hi, what) if hi else None)


def _no_args(arg: str, what: str) -> None:
    if arg:
        raise InputError(f"{what} takes no arguments, got {arg!r}")


def _filename(arg: str, what: str) -> str:
    arg = arg.strip()
    if arg.startswith('"'):
        if len(arg) < 2 or not arg.endswith('"'):
            raise InputError(f'{what} "file": the file name\'s quote is not closed')
        arg = arg[1:-1]
    if not arg:
        raise InputError(f'{what} needs a file name, e.g. {what} "pick.rob"')
    return arg


def format_status(s: dict, repl: Optional[Repl] = None) -> str:
    """STATUS text from ``Controller.status()`` (unknown keys are listed as they are)."""
    if "controller" in s:
        return f"controller  {s['controller']}"
    out = []
    form = tuple(s.get("target_names") or ("x", "y", "z", "t4", "t5"))
    # the language's joint angles are the joint values themselves (URDF robots), or not
    # (the IRB-6's ABB angles beside its DH angles)
    separate = not s.get("joint_values", False)

    units = s.get("joint_units")

    def joints(v):
        # all angles: one "deg" at the end; a prismatic joint among them: each its unit
        if not units or all(u == "deg" for u in units) or len(units) != len(v):
            return "  ".join(f"q{k + 1} {x:9.3f}" for k, x in enumerate(v)) + "  deg"
        return "  ".join(f"q{k + 1} {x:9.3f} {u}" for k, (x, u) in enumerate(zip(v, units)))

    shown = {"target_names", "joint_values", "q_abb_deg", "q_dh_deg", "q_deg", "q_joint_deg",
             "joint_units"}
    lang = s.get("q_deg", s.get("q_abb_deg"))        # q_abb_deg, q_dh_deg: the older names
    joint = s.get("q_joint_deg", s.get("q_dh_deg"))
    if lang is not None:
        out.append(("joints ABB  " if separate else "joints      ") + joints(lang))
    if joint is not None and separate:
        out.append("joints DH   " + joints(joint))
    if "tool_mm" in s:
        out.append("tool        x {:.2f}  y {:.2f}  z {:.2f}  mm".format(*s["tool_mm"]))
        shown.add("tool_mm")
    if "target" in s:
        t = s["target"]
        out.append("target      " + " ".join(f"{v:.2f}" for v in t)
                   + f"  (x y z mm, {' '.join(form[3:])} deg; HERE reads it)")
        shown.add("target")
    labels = [("gripper", "gripper", ""), ("server", "server", ""),
              ("cache_entries", "cache", " entries"), ("cache_disk_entries", "cache disk", " entries"),
              ("pending_vias", "pending via", ""), ("tacc_s", "TACC", " s"),
              ("speed_pct", "SPEED", " %"), ("zone_mm", "ZONE", " mm"),
              ("time_s", "sim time", " s")]
    for key, label, unit in labels:
        if key in s:
            value = f"{s[key]:g}" if key in ("speed_pct", "zone_mm") else s[key]
            out.append(f"{label:<11} {value}{unit}")
            shown.add(key)
    for key, value in s.items():
        if key not in shown:
            if isinstance(value, bool):     # a switch, as the run report words it
                value = "on" if value else "off"
            out.append(f"{key:<11} {value}")
    if repl is not None:
        state = "stopped, CONT resumes" if repl.interp.can_continue else "no program stopped"
        out.append(f"{'program':<11} {len(repl.program)} lines, {state}"
                   + (", TRON" if repl.tron else ""))
    return "\n".join(out)
