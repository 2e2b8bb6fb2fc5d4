"""The robolang interpreter: runs a :class:`~robolang.lang.program.Program` on a machine.

The machine (``robolang.control.Controller`` or a test double) is driven only through
``ipretraj() qpretraj() jvia(target, t) jpos(target, t) cvia(target, t) cpos(target, t)
ccirc(via, end, t) jang(q_abb, t) home(t=None) tacc(t) grip(closed) wait(t) here()`` and,
if it has one, ``notice(text)``; targets are ``(x, y, z, t4, t5)`` tuples of floats in mm
and ABB degrees, times in seconds.

The language rules that every machine must see the same way are enforced here (via
points only before the matching JPOS/CPOS, positive times, finite values); the
semantics of the motions themselves (blending, the trapezoid before IPRETRAJ, fallback)
belong to the machine. See docs/language.md.

The program is compiled to a flat list of instructions; the program counter is an index
into it, so a run can stop (STOP, a break request, the step bound) and continue (CONT).
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from typing import Callable, Optional

from ..errors import (InputError, Interrupted, MotionRefused, ProtocolError, RefusalKind,
                      RobolangError, ServerUnavailable, UnreachableError)
from . import ast
from .errors import ProgramRuntimeError
from .program import Program

#: most nested GOSUBs before ?GOSUB TOO DEEP
MAX_GOSUB = 1000
#: longest string a program may build
MAX_STRING = 65535
#: HERE rounds the position to this many decimals (mm, degrees)
HERE_DECIMALS = 2
#: width of a PRINT zone (the ``,`` separator moves to the next zone)
PRINT_ZONE = 14


@dataclass(frozen=True)
class TraceEvent:
    """One event of the interpreter's trace.

    ``kind`` is ``"stmt"`` (a statement is about to run; ``text`` is its canonical
    text; IF shows its condition's outcome), ``"machine"`` (a machine call with the
    evaluated arguments, 3 decimals), ``"notice"`` or ``"end"`` (``text`` is the
    status). ``str(event)`` is the deterministic trace line.
    """

    kind: str
    lineno: Optional[int]
    text: str

    def __str__(self) -> str:
        where = "-" if self.lineno is None else str(self.lineno)
        return f"{where} {self.kind} {self.text}"


@dataclass
class RunResult:
    """How a run ended.

    ``status``: ``"end"`` (END or past the last line), ``"stop"`` (STOP),
    ``"break"`` (a stop request; CONT resumes), ``"error"`` (collect mode only: the
    run could not go on). ``lineno`` is the line where it ended, ``steps`` the
    statements executed, ``problems`` the errors collected (collect mode).
    """

    status: str
    lineno: Optional[int]
    steps: int
    problems: list = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems


class _Halt(Exception):
    def __init__(self, status):
        self.status = status


@dataclass
class _Instr:
    op: str
    stmt: object
    line: ast.Line
    skip: int = 0  # IFNOT: where to go when the condition is false


@dataclass
class _ForFrame:
    name: str
    end: float
    step: float
    body: int  # instruction index after the FOR


class Interpreter:
    """Runs a program on a machine.

    Parameters
    ----------
    program : Program
    machine : object
        The controller (see module docstring).
    output : callable(str), optional
        Receives PRINT text (newlines included). Default: ``sys.stdout.write``.
    notice : callable(str), optional
        Receives language notices (e.g. a second IPRETRAJ). Default:
        ``machine.notice`` if the machine has one, else ``output`` with ``"note: "``.
    trace : callable(TraceEvent), optional
        Receives a :class:`TraceEvent` per executed statement and machine call.
    should_stop : callable() -> bool, optional
        Checked before every statement; True stops the run with status ``"break"``
        (CONT resumes at that statement).
    collect_errors : bool
        Check mode: an error raised by the machine (and VIA MISMATCH/PENDING VIA) is
        recorded in ``RunResult.problems`` and the run goes on with the next statement;
        any other runtime error is recorded and ends the run (status ``"error"``).
        Without it every runtime error is raised as :class:`ProgramRuntimeError`.
    max_steps : int, optional
        Statements one run/CONT may execute; beyond it ``?TOO MANY STEPS``.
    """

    def __init__(self, program: Program, machine, *, output: Optional[Callable] = None,
                 notice: Optional[Callable] = None, trace: Optional[Callable] = None,
                 should_stop: Optional[Callable] = None, collect_errors: bool = False,
                 max_steps: Optional[int] = None, max_gosub: int = MAX_GOSUB):
        self.program = program
        self.machine = machine
        self.output = output if output is not None else sys.stdout.write
        if notice is None:
            notice = getattr(machine, "notice", None)
        self.notice = notice if notice is not None else (lambda t: self.output(f"note: {t}\n"))
        self.trace = trace
        self.should_stop = should_stop
        self.collect_errors = collect_errors
        self.max_steps = max_steps
        self.max_gosub = max_gosub
        self.variables: dict = {}
        self.generator = False  # IPRETRAJ active
        self._code: list = []
        self._program_len = 0
        self._ran_program = False
        self._starts: dict = {}
        self._version = None
        self._pc: Optional[int] = None
        self._resumable = False
        self._gosubs: list = []
        self._fors: list = []
        self._pending: list = []  # [(kind 'J'/'C', lineno)]
        self._column = 0
        self.problems: list = []
        self.steps = 0
        self.status: Optional[str] = None
        self.lineno: Optional[int] = None

    # -- public --------------------------------------------------------------------------
    def run(self, start: Optional[int] = None) -> RunResult:
        """Run from the first line (or line ``start``) with fresh variables."""
        self._compile()
        self.variables = {}
        if self._pending:
            self._drop_pending()
        self._gosubs, self._fors = [], []
        static = static_problems(self.program) if self.collect_errors else []
        if start is None:
            pc = 0
        elif start in self._starts:
            pc = self._starts[start]
        else:
            raise ProgramRuntimeError("UNDEFINED LINE", f"RUN {start}: there is no line {start}",
                                      file=self.program.filename)
        return self._program_run(pc, static)

    def _program_run(self, pc, static=()) -> RunResult:
        """Run the program from ``pc``; a run that ends in an error forgets its pending
        via points (they belong to no later motion; the caller discards the machine's,
        e.g. the REPL with a note)."""
        try:
            result = self._execute(pc, static)
        except ProgramRuntimeError:
            self._pending = []
            raise
        if result.status == "error":  # collect mode
            self._pending = []
        return result

    def cont(self) -> RunResult:
        """Continue after STOP or a break (variables, loops and GOSUBs kept)."""
        if not self._resumable or self._pc is None or self._version != self.program.version:
            raise ProgramRuntimeError("CAN'T CONTINUE",
                                      "nothing to continue (the program ended, failed, "
                                      "was never run or was edited)",
                                      file=self.program.filename)
        return self._program_run(self._pc)

    def execute(self, line) -> RunResult:
        """Run an immediate (unnumbered) line, e.g. ``PRINT X`` or ``GOTO 100``, keeping
        the variables. A GOTO/GOSUB into the program continues there.

        After a STOP or a break, a line that does not go into the program (no GOTO,
        GOSUB, RETURN or NEXT that jumps there) keeps the program resumable: its position,
        FOR loops, GOSUBs and line are kept (an immediate ``FOR I`` loop does not end the
        program's), so CONT goes on where it stopped.
        """
        from .parser import parse_line

        if isinstance(line, str):
            line = parse_line(line)
        self._compile()
        resumable = self.can_continue
        saved = (self._pc, self._resumable, list(self._fors), list(self._gosubs),
                 self.lineno)
        del self._code[self._program_len:]
        base = self._program_len
        self._emit_line(line, lineno=None)
        try:
            return self._execute(base)
        finally:
            # PRINT X or X = 5 after a STOP keeps the program resumable (CONT); a line
            # that went into the program (GOTO, GOSUB, RETURN, NEXT) continues from there
            if resumable and not self._ran_program:
                (self._pc, self._resumable, self._fors, self._gosubs,
                 self.lineno) = saved

    @property
    def can_continue(self) -> bool:
        return self._resumable and self._version == self.program.version

    def _last_line(self) -> ast.Line:
        n = self.lineno
        line = self.program.get(n) if n is not None else None
        return line if line is not None else ast.Line(n, ())

    # -- compilation -----------------------------------------------------------------------
    def _compile(self) -> None:
        if self._version == self.program.version and self._code:
            return
        self._code, self._starts = [], {}
        for line in self.program.lines:
            self._starts[line.number] = len(self._code)
            self._emit_line(line, lineno=line.number)
        self._code.append(_Instr("HALT", None, ast.Line(None, ())))
        self._program_len = len(self._code)
        self._version = self.program.version
        self._resumable = False

    def _emit_line(self, line: ast.Line, lineno) -> None:
        start = len(self._code)
        patches = []
        self._emit_stmts(line.stmts, line, patches)
        if len(self._code) == start:
            self._code.append(_Instr("NOP", None, line))
        end = len(self._code)
        for ins in patches:
            ins.skip = end
        if lineno is None:
            self._code.append(_Instr("HALT", None, line))

    def _emit_stmts(self, stmts, line, patches) -> None:
        for s in stmts:
            if isinstance(s, ast.If) and s.target is None:
                ins = _Instr("IFNOT", s, line)
                patches.append(ins)
                self._code.append(ins)
                self._emit_stmts(s.body, line, patches)
            else:
                self._code.append(_Instr(_opname(s), s, line))

    # -- the loop --------------------------------------------------------------------------
    def _execute(self, pc: int, problems=()) -> RunResult:
        self._pc = pc
        self._resumable = False
        self.problems = _Problems(problems)
        self.steps = 0
        self._ran_program = False
        code = self._code
        handlers = self._handlers()
        status = "end"
        while True:
            ins = code[self._pc]
            if ins.op == "HALT":
                if self._pc == self._program_len - 1 and self._pending:
                    try:
                        self._check_pending(_Instr("HALT", None, self._last_line()),
                                            "the program ends")
                    except ProgramRuntimeError as err:
                        if not self.collect_errors:
                            self.status = "error"
                            raise
                        self.problems.append(err)
                break
            self.lineno = ins.line.number
            if self.should_stop is not None and self.should_stop():
                status = "break"
                self._resumable = True
                break
            if self.max_steps is not None and self.steps >= self.max_steps:
                err = self._error(ins, "TOO MANY STEPS",
                                  f"stopped after {self.steps} statements (an endless loop?)")
                if not self.collect_errors:
                    self.status = "error"
                    raise err
                self.problems.append(err)
                status = "error"
                break
            self.steps += 1
            if self._pc < self._program_len:
                self._ran_program = True
            if self.trace is not None and ins.op != "IFNOT":
                self.trace(TraceEvent("stmt", ins.line.number, ast.format_stmt(ins.stmt)
                                      if ins.stmt is not None else ""))
            here = self._pc
            self._pc += 1
            try:
                handlers[ins.op](ins)
            except _Halt as h:
                status = h.status
                self._resumable = status in ("stop", "break")
                if status == "break":  # a motion was interrupted: CONT runs it again
                    self._pc = here
                break
            except ProgramRuntimeError as err:
                if not self.collect_errors:
                    self.status = "error"
                    self._pc = here
                    raise
                self.problems.append(err)
                if not getattr(err, "_recoverable", False):
                    status = "error"
                    break
        self.status = status
        if self.trace is not None:
            self.trace(TraceEvent("end", self.lineno, status))
        return RunResult(status, self.lineno, self.steps, list(self.problems))

    def _handlers(self) -> dict:
        return {
            "NOP": _nop, "REM": _nop, "LET": self._let, "PRINT": self._print,
            "GOTO": self._goto, "GOSUB": self._gosub, "RETURN": self._return,
            "IFGOTO": self._ifgoto, "IFNOT": self._ifnot, "FOR": self._for,
            "NEXT": self._next, "END": self._end, "STOP": self._stop,
            "IPRETRAJ": self._ipretraj, "QPRETRAJ": self._qpretraj,
            "JPOS": self._motion, "JVIA": self._motion, "CPOS": self._motion,
            "CVIA": self._motion, "CCIRC": self._motion, "JANG": self._motion,
            "HOME": self._motion, "TACC": self._motion, "WAIT": self._motion,
            "GRIP": self._grip, "HERE": self._here,
        }

    # -- errors ----------------------------------------------------------------------------
    def _error(self, ins: _Instr, code: str, detail: str, *, cause=None,
               recoverable=False, col=None) -> ProgramRuntimeError:
        line = ins.line
        err = ProgramRuntimeError(code, detail, lineno=line.number, file=self.program.filename,
                                  line=line.file_line or None,
                                  column=col if col is not None else getattr(ins.stmt, "col", None),
                                  source=ast.format_line(line) if line.stmts or line.comment
                                  else "", cause=cause)
        err._recoverable = recoverable
        return err

    def _machine_error(self, ins: _Instr, exc: RobolangError) -> ProgramRuntimeError:
        code, detail = describe_machine_error(exc)
        return self._error(ins, code, detail, cause=exc, recoverable=True)

    def _call(self, ins: _Instr, name: str, *args):
        if self.trace is not None:
            self.trace(TraceEvent("machine", ins.line.number,
                                  name.upper() + "".join(" " + _trace_value(a) for a in args)))
        if hasattr(self.machine, "line"):
            self.machine.line = ins.line.number if ins.line.number is not None else -1
        try:
            return getattr(self.machine, name)(*args)
        except ProgramRuntimeError:
            raise
        except Interrupted:
            raise _Halt("break") from None
        except RobolangError as exc:
            raise self._machine_error(ins, exc) from None

    # -- statements -------------------------------------------------------------------------
    def _let(self, ins):
        s = ins.stmt
        self._assign(ins, s.name, self._eval(s.expr, ins))

    def _assign(self, ins, name, value):
        if name.endswith("$") != isinstance(value, str):
            want = "a string" if name.endswith("$") else "a number"
            raise self._error(ins, "TYPE MISMATCH", f"{name} holds {want}, got "
                              f"{'a string' if isinstance(value, str) else 'a number'}")
        self.variables[name] = value

    def _print(self, ins):
        parts = []
        newline = True
        for item in ins.stmt.items:
            if item == ";":
                newline = False
            elif item == ",":
                newline = False
                col = self._column + sum(len(p) for p in parts)
                parts.append(" " * (PRINT_ZONE - col % PRINT_ZONE))
            else:
                newline = True
                v = self._eval(item, ins)
                if not isinstance(v, str) and not math.isfinite(v):
                    raise self._error(ins, "OVERFLOW", f"PRINT of {format_number(v)}",
                                      col=getattr(item, "col", None))
                parts.append(v if isinstance(v, str) else format_number(v))
        text = "".join(parts) + ("\n" if newline else "")
        if "\n" in text:
            self._column = len(text) - text.rindex("\n") - 1
        else:
            self._column += len(text)
        self.output(text)

    def _jump(self, ins, target, what):
        pc = self._starts.get(target)
        if pc is None:
            raise self._error(ins, "UNDEFINED LINE", f"{what} {target}: there is no line {target}")
        self._pc = pc

    def _goto(self, ins):
        self._jump(ins, ins.stmt.target, "GOTO")

    def _gosub(self, ins):
        if len(self._gosubs) >= self.max_gosub:
            raise self._error(ins, "GOSUB TOO DEEP",
                              f"more than {self.max_gosub} GOSUBs without RETURN")
        ret = self._pc
        self._jump(ins, ins.stmt.target, "GOSUB")
        self._gosubs.append((ret, len(self._fors)))

    def _return(self, ins):
        if not self._gosubs:
            raise self._error(ins, "RETURN WITHOUT GOSUB", "")
        self._pc, nfor = self._gosubs.pop()
        del self._fors[nfor:]

    def _ifgoto(self, ins):
        c = self._truth(ins, ins.stmt.cond)
        if c:
            self._jump(ins, ins.stmt.target, "THEN")

    def _ifnot(self, ins):
        c = self._truth(ins, ins.stmt.cond)
        if self.trace is not None:
            self.trace(TraceEvent("stmt", ins.line.number,
                                  f"IF {ast.format_expr(ins.stmt.cond)} THEN "
                                  f"({'true' if c else 'false'})"))
        if not c:
            self._pc = ins.skip

    def _truth(self, ins, e) -> bool:
        v = self._eval(e, ins)
        if isinstance(v, str):
            raise self._error(ins, "TYPE MISMATCH", "IF needs a number or a comparison, "
                              "got a string")
        return v != 0

    def _for(self, ins):
        s = ins.stmt
        if s.name.endswith("$"):
            raise self._error(ins, "TYPE MISMATCH", f"FOR needs a numeric variable, got {s.name}")
        start = self._number(ins, s.start, "FOR start")
        end = self._number(ins, s.end, "FOR end")
        step = 1.0 if s.step is None else self._number(ins, s.step, "STEP")
        if step == 0:
            raise self._error(ins, "ILLEGAL QUANTITY", "STEP 0 never ends the loop")
        for k, fr in enumerate(self._fors):
            if fr.name == s.name:
                del self._fors[k:]
                break
        self.variables[s.name] = start
        if _loop_goes_on(start, end, step):
            self._fors.append(_ForFrame(s.name, end, step, self._pc))
        else:
            self._pc = self._matching_next(ins, s.name)

    def _matching_next(self, ins, name) -> int:
        depth = 0
        for i in range(self._pc, self._program_len):
            other = self._code[i]
            if other.op == "FOR":
                depth += 1
            elif other.op == "NEXT":
                names = other.stmt.names
                if not names:
                    if depth == 0:
                        return i + 1
                    depth -= 1
                elif name in names and depth <= names.index(name):
                    return i + 1
                else:
                    depth -= len(names)
        raise self._error(ins, "FOR WITHOUT NEXT", f"the loop over {name} runs zero times and "
                          f"no NEXT {name} follows")

    def _next(self, ins):
        names = ins.stmt.names or (None,)
        for name in names:
            if name is None:
                if not self._fors:
                    raise self._error(ins, "NEXT WITHOUT FOR", "")
                fr = self._fors[-1]
            else:
                k = next((k for k in range(len(self._fors) - 1, -1, -1)
                          if self._fors[k].name == name), None)
                if k is None:
                    raise self._error(ins, "NEXT WITHOUT FOR", f"no FOR {name} is running")
                del self._fors[k + 1:]
                fr = self._fors[k]
            value = self.variables.get(fr.name, 0.0)
            value = _finite(self, ins, value + fr.step)
            self.variables[fr.name] = value
            if _loop_goes_on(value, fr.end, fr.step):
                self._pc = fr.body
                return
            self._fors.pop()

    def _end(self, ins):
        self._check_pending(ins, "END")
        raise _Halt("end")

    def _stop(self, ins):
        self._check_pending(ins, "STOP")
        raise _Halt("stop")

    def _check_pending(self, ins, what):
        if self._pending:
            kind, first = self._pending[0]
            self._drop_pending()
            raise self._error(ins, "PENDING VIA",
                              f"{what} while {kind}VIA point(s) from line {first} wait for a "
                              f"{kind}POS", recoverable=True)

    def _ipretraj(self, ins):
        self._check_pending(ins, "IPRETRAJ")
        if self.generator:
            self.notice(f"line {ins.line.number}: IPRETRAJ again; the generator is already "
                        f"running")
            return
        self._call(ins, "ipretraj")
        self.generator = True

    def _qpretraj(self, ins):
        self._check_pending(ins, "QPRETRAJ")
        if not self.generator:
            self.notice(f"line {ins.line.number}: QPRETRAJ without IPRETRAJ does nothing")
            return
        self.generator = False
        self._call(ins, "qpretraj")

    def _motion(self, ins):
        s = ins.stmt
        op = s.op
        vals = [self._number(ins, a, f"{op} argument {k + 1}") for k, a in enumerate(s.args)]
        if op == "WAIT":
            self._check_pending(ins, "WAIT")
            if vals[0] < 0:
                raise self._error(ins, "ILLEGAL QUANTITY",
                                  f"WAIT needs a time >= 0 s, got {format_number(vals[0])}")
            self._call(ins, "wait", vals[0])
            return
        if vals and vals[-1] <= 0:
            what = "a segment time" if op not in ("TACC", "HOME") else "a time"
            raise self._error(ins, "ILLEGAL QUANTITY",
                              f"{op} needs {what} > 0 s, got {format_number(vals[-1])}")
        if op == "TACC":
            self._call(ins, "tacc", vals[0])
            return
        self._via_rule(ins, op)
        if op == "HOME":
            args = (vals[0],) if vals else ()
        elif op == "CCIRC":
            args = (tuple(vals[0:5]), tuple(vals[5:10]), vals[10])
        else:
            args = (tuple(vals[0:5]), vals[5])
        try:
            self._call(ins, op.lower(), *args)
        except ProgramRuntimeError:
            if op not in ("JVIA", "CVIA"):
                self._pending = []  # the motion took (and lost) its via points
            raise
        if op in ("JVIA", "CVIA"):
            self._pending.append((op[0], ins.line.number))
        else:
            self._pending = []

    #: the motions that consume pending via points of each kind
    _CONSUMERS = {"J": ("JVIA", "JPOS", "JANG", "HOME"), "C": ("CVIA", "CPOS")}

    def _via_rule(self, ins, op):
        if not self._pending:
            return
        kind, first = self._pending[0]
        if op in self._CONSUMERS[kind]:
            return
        self._drop_pending()
        if op in ("JVIA", "JPOS", "CVIA", "CPOS"):
            detail = (f"{kind}VIA point(s) from line {first} need a {kind}POS, got {op}; "
                      f"end the {'joint' if kind == 'J' else 'Cartesian'} move with "
                      f"{kind}POS first")
        else:
            detail = (f"{op} while {kind}VIA point(s) from line {first} wait for a {kind}POS")
        raise self._error(ins, "VIA MISMATCH", detail, recoverable=True)

    def _drop_pending(self):
        """Forget pending via points here and in the machine (after a via error)."""
        self._pending = []
        discard = getattr(self.machine, "discard_vias", None)
        if discard is not None:
            discard()

    def _grip(self, ins):
        self._check_pending(ins, "GRIP")
        self._call(ins, "grip", bool(ins.stmt.closed))

    def _here(self, ins):
        pos = self._call(ins, "here")
        try:
            vals = [float(v) for v in pos]
        except (TypeError, ValueError):
            raise self._error(ins, "MACHINE ERROR", f"here() returned {pos!r}") from None
        if not all(math.isfinite(v) for v in vals):
            raise self._error(ins, "MACHINE ERROR", f"here() returned {pos!r}")
        for name, v in zip(ins.stmt.names, vals):
            # the servo's actual position, to 0.01 mm / 0.01 degree (readable, and the
            # same on every computer)
            self.variables[name] = round(v, HERE_DECIMALS) + 0.0

    # -- expressions -----------------------------------------------------------------------
    def _number(self, ins, e, what) -> float:
        v = self._eval(e, ins)
        if isinstance(v, str):
            raise self._error(ins, "TYPE MISMATCH", f"{what} must be a number, got a string",
                              col=getattr(e, "col", None))
        return v

    def _eval(self, e, ins):
        t = type(e)
        if t is ast.Num:
            return e.value
        if t is ast.Var:
            try:
                return self.variables[e.name]
            except KeyError:
                raise self._error(ins, "UNDEFINED VARIABLE",
                                  f"{e.name} is used before it is given a value",
                                  col=e.col) from None
        if t is ast.BinOp:
            return self._binop(e, ins)
        if t is ast.Paren:
            return self._eval(e.expr, ins)
        if t is ast.UnOp:
            v = self._eval(e.operand, ins)
            if isinstance(v, str):
                raise self._error(ins, "TYPE MISMATCH", f"{e.op} needs a number, got a string",
                                  col=e.col)
            if e.op == "-":
                return -v
            if e.op == "+":
                return v
            return 0.0 if v else 1.0
        if t is ast.Str:
            return e.value
        if t is ast.Call:
            return self._callfn(e, ins)
        raise TypeError(f"not an expression: {e!r}")

    def _binop(self, e, ins):
        op = e.op
        a = self._eval(e.left, ins)
        if op == "AND" or op == "OR":
            b = self._eval(e.right, ins)
            if isinstance(a, str) or isinstance(b, str):
                raise self._error(ins, "TYPE MISMATCH", f"{op} needs numbers", col=e.col)
            return float(bool(a) and bool(b)) if op == "AND" else float(bool(a) or bool(b))
        b = self._eval(e.right, ins)
        sa, sb = isinstance(a, str), isinstance(b, str)
        if sa or sb:
            if not (sa and sb):
                raise self._error(ins, "TYPE MISMATCH",
                                  f"'{op}' between a string and a number", col=e.col)
            if op == "+":
                if len(a) + len(b) > MAX_STRING:
                    raise self._error(ins, "OVERFLOW", f"string longer than {MAX_STRING}")
                return a + b
            if op in _COMPARE:
                return 1.0 if _COMPARE[op](a, b) else 0.0
            raise self._error(ins, "TYPE MISMATCH", f"'{op}' needs numbers, got strings",
                              col=e.col)
        if op in _COMPARE:
            return 1.0 if _COMPARE[op](a, b) else 0.0
        if op == "+":
            r = a + b
        elif op == "-":
            r = a - b
        elif op == "*":
            r = a * b
        elif op == "/":
            if b == 0:
                raise self._error(ins, "DIVISION BY ZERO", f"{ast.format_expr(e)}", col=e.col)
            r = a / b
        else:  # "^"
            if a == 0 and b < 0:
                raise self._error(ins, "DIVISION BY ZERO", f"{ast.format_expr(e)}", col=e.col)
            try:
                r = math.pow(a, b)
            except OverflowError:
                raise self._error(ins, "OVERFLOW", ast.format_expr(e), col=e.col) from None
            except ValueError:
                raise self._error(ins, "ILLEGAL QUANTITY",
                                  f"{format_number(a)} ^ {format_number(b)}: a negative number "
                                  f"to a fractional power", col=e.col) from None
        return _finite(self, ins, r, e)

    def _callfn(self, e, ins):
        args = []
        for a in e.args:
            v = self._eval(a, ins)
            if isinstance(v, str):
                raise self._error(ins, "TYPE MISMATCH", f"{e.name} needs a number, got a string",
                                  col=e.col)
            if not math.isfinite(v):  # only a machine can hand over such a value
                raise self._error(ins, "OVERFLOW", f"{e.name} of {format_number(v)}",
                                  col=e.col)
            args.append(v)
        want = 2 if e.name == "ATN2" else 1
        if len(args) != want:
            raise self._error(ins, "ILLEGAL QUANTITY",
                              f"{e.name} takes {want} value{'s' if want > 1 else ''}, got "
                              f"{len(args)}", col=e.col)
        try:
            r = _FUNCTIONS[e.name](*args)
        except _Domain as d:
            raise self._error(ins, "ILLEGAL QUANTITY", f"{e.name}({', '.join(map(format_number, args))}): {d}",
                              col=e.col) from None
        except OverflowError:
            raise self._error(ins, "OVERFLOW", f"{e.name}({', '.join(map(format_number, args))})",
                              col=e.col) from None
        return _finite(self, ins, r, e)


# ---------------------------------------------------------------------------------------
# helpers


class _Problems(list):
    """The problems of a check run: one error per (code, line, statement), in the order
    found; a later error of the same statement and code only counts
    (``ProgramRuntimeError.repeats``). ``static`` errors (found before the run) are not
    counted again when the run reaches them."""

    def __init__(self, static=()):
        super().__init__()
        self._seen = {}
        self._static = set()
        for it in static:
            self.append(it)
            self._static.add(id(it))

    def append(self, err):
        key = (err.code, err.lineno, err.column)
        first = self._seen.get(key)
        if first is None:
            self._seen[key] = err
            super().append(err)
        elif id(first) in self._static and first.detail == err.detail:
            self._static.discard(id(first))  # the run got there: the same problem
        else:
            first.repeats += 1


def static_problems(program: Program) -> list:
    """Errors visible without running: GOTO/GOSUB/THEN to lines that do not exist.

    Returns a list of :class:`ProgramRuntimeError` (code ``UNDEFINED LINE``), in line
    order; the same message the run would give when it got there.
    """
    out = []
    numbers = set(program.numbers)
    for line in program.lines:
        for s in _walk(line.stmts):
            if isinstance(s, (ast.Goto, ast.Gosub)) or (isinstance(s, ast.If)
                                                       and s.target is not None):
                if s.target not in numbers:
                    what = {ast.Goto: "GOTO", ast.Gosub: "GOSUB", ast.If: "THEN"}[type(s)]
                    out.append(ProgramRuntimeError(
                        "UNDEFINED LINE", f"{what} {s.target}: there is no line {s.target}",
                        lineno=line.number, file=program.filename, line=line.file_line or None,
                        column=s.col, source=ast.format_line(line)))
    return out


def _walk(stmts):
    for s in stmts:
        yield s
        if isinstance(s, ast.If):
            yield from _walk(s.body)


_COMPARE = {"=": lambda a, b: a == b, "<>": lambda a, b: a != b, "<": lambda a, b: a < b,
            ">": lambda a, b: a > b, "<=": lambda a, b: a <= b, ">=": lambda a, b: a >= b}


def _nop(ins):
    return None


def _opname(s) -> str:
    if isinstance(s, ast.Let):
        return "LET"
    if isinstance(s, ast.Print):
        return "PRINT"
    if isinstance(s, ast.Goto):
        return "GOTO"
    if isinstance(s, ast.Gosub):
        return "GOSUB"
    if isinstance(s, ast.If):
        return "IFGOTO"
    if isinstance(s, ast.For):
        return "FOR"
    if isinstance(s, ast.Next):
        return "NEXT"
    if isinstance(s, ast.Rem):
        return "REM"
    if isinstance(s, (ast.Simple, ast.Motion)):
        return s.op
    if isinstance(s, ast.Grip):
        return "GRIP"
    if isinstance(s, ast.Here):
        return "HERE"
    raise TypeError(f"not a statement: {s!r}")


def _loop_goes_on(value: float, end: float, step: float) -> bool:
    tol = 1e-9 * abs(step)
    return (value - end) <= tol if step > 0 else (end - value) <= tol


def _finite(interp, ins, r, e=None):
    if not math.isfinite(r):
        raise interp._error(ins, "OVERFLOW", ast.format_expr(e) if e is not None else "",
                            col=getattr(e, "col", None))
    return r


class _Domain(Exception):
    pass


def _sind(x):
    r = math.fmod(x, 360.0)
    if r % 90 == 0:
        return (0.0, 1.0, 0.0, -1.0)[int(r // 90) % 4]
    return math.sin(math.radians(x))


def _cosd(x):
    r = math.fmod(x, 360.0)
    if r % 90 == 0:
        return (1.0, 0.0, -1.0, 0.0)[int(r // 90) % 4]
    return math.cos(math.radians(x))


def _tand(x):
    c = _cosd(x)
    if c == 0:
        raise _Domain("the tangent of an odd multiple of 90 degrees is infinite")
    return _sind(x) / c


def _sqr(x):
    if x < 0:
        raise _Domain("no square root of a negative number")
    return math.sqrt(x)


def _log(x):
    if x <= 0:
        raise _Domain("LOG needs a number > 0")
    return math.log(x)


def _sgn(x):
    return float((x > 0) - (x < 0))


_FUNCTIONS = {
    "SIN": _sind, "COS": _cosd, "TAN": _tand,
    "ATN": lambda x: math.degrees(math.atan(x)),
    "ATN2": lambda y, x: math.degrees(math.atan2(y, x)),
    "SQR": _sqr, "ABS": abs, "INT": lambda x: float(math.floor(x)), "SGN": _sgn,
    "EXP": math.exp, "LOG": _log,
}


def format_number(v: float) -> str:
    """How PRINT writes a number: integers without a point, else 6 significant digits
    (``928.58``, ``0.333333``, ``1e+20``)."""
    if not math.isfinite(v):  # for messages; PRINT refuses these with ?OVERFLOW
        return "NAN" if math.isnan(v) else ("-INF" if v < 0 else "INF")
    if v == 0:
        return "0"
    if v == int(v) and abs(v) < 1e15:
        return str(int(v))
    return f"{v:.6g}"


def _trace_value(a) -> str:
    if isinstance(a, tuple):
        return "(" + " ".join(_trace_value(x) for x in a) + ")"
    if isinstance(a, bool):
        return "CLOSE" if a else "OPEN"
    if isinstance(a, float):
        r = round(a, 3)
        return f"{0.0 if r == 0 else r:.3f}"
    return str(a)


def describe_machine_error(exc: RobolangError) -> tuple:
    """(code, detail) of a machine error: the BASIC-style code and the message.

    A refusal's code comes from its kind (:class:`robolang.errors.RefusalKind`). A
    refusal robolang raises states its figures itself (``detailed``); for a bare reason
    the joint, the value, the limit, the time and the shortest time are added from the
    error's fields. A ``tacc`` refusal's ``min_time`` is the least time the blends need,
    not a time known to pass the joints' limits: it says "at least", never "the shortest
    time that passes" (docs/language.md, "TACC").
    """
    msg = str(exc.args[0]) if exc.args else exc.__class__.__name__
    if isinstance(exc, MotionRefused):
        kind = RefusalKind.of(exc.kind)
        if not exc.detailed:
            extra = []
            if exc.joint is not None:
                extra.append(f"joint {exc.joint}")
            if exc.value is not None and exc.limit is not None and kind is not RefusalKind.TACC:
                extra.append(f"{_num(exc.value)} against the limit {_num(exc.limit)}")
            if exc.time is not None:
                extra.append(f"at t = {_num(exc.time)} s")
            if extra:
                msg += " (" + ", ".join(extra) + ")"
            if exc.min_time is not None and kind is RefusalKind.TACC:
                tacc = f"TACC {_num(exc.value)} s" if exc.value is not None else "this TACC"
                msg += f"; the segment needs at least {exc.min_time:.2f} s for {tacc}"
            elif exc.min_time is not None:
                msg += f"; the shortest time that passes is {exc.min_time:.2f} s"
        return kind.code, msg
    if isinstance(exc, UnreachableError):
        return "OUT OF REACH", msg
    if isinstance(exc, InputError):
        return "ILLEGAL QUANTITY", msg
    if isinstance(exc, ServerUnavailable):
        return "SERVER UNAVAILABLE", msg
    if isinstance(exc, ProtocolError):
        return "SERVER ERROR", msg
    return "MACHINE ERROR", msg


def _num(v) -> str:
    try:
        return format_number(float(v))
    except (TypeError, ValueError):
        return str(v)
