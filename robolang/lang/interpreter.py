"""The robolang interpreter: runs a :class:`~robolang.lang.program.Program` on a machine.

The machine (``robolang.control.Controller`` or a test double) is driven only through
the interface :class:`robolang.lang.machine.Machine` and, if it has one,
``notice(text)``; targets are tuples of floats of the robot's form (``program.form``:
``x y z t4 t5`` in mm and ABB degrees on the IRB-6, ``x y z a b c`` in mm and degrees on
6-axis robots), times in seconds (``None``: the shortest feasible time, docs/language.md).
A machine without a method a statement needs gives ``?MACHINE ERROR``.

The language rules that every machine must see the same way are enforced here (via
points only before the matching JPOS/CPOS, positive times, finite values); the
semantics of the motions themselves (blending, the trapezoid before IPRETRAJ, fallback)
belong to the machine. See docs/language.md.

The program is compiled to a flat list of instructions; the program counter is an index
into it, so a run can stop (STOP, a break request, the step bound) and continue (CONT).
Blocks (IF ... ELSE ... ENDIF, WHILE ... WEND) compile to conditional jumps paired once at
compile time (robolang.lang.blocks checks they balance), so no block state is kept at run
time and a GOTO may leave a block. Values are floats, strings and
:class:`~robolang.lang.values.Position`; arrays live in ``arrays``; ON ERROR sends a
runtime error to its handler (``trapped`` lists them).
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from typing import Callable, Optional

from ..errors import (InputError, Interrupted, MotionRefused, ProtocolError, RefusalKind,
                      RobolangError, ServerUnavailable, UnreachableError)
from . import ast
from .blocks import check_blocks
from .errors import ERROR_NUMBERS, UNTRAPPABLE, ProgramRuntimeError
from .machine import (IO_CHANNELS, MOTION_OPS, MOTIONS, MOVES_AS, SCENE_OPS, SETTINGS,
                      VIA_OPS)
from .parser import FUNCTION_ARITY
from .program import Program
from .values import Position, kind_of

#: most nested GOSUBs before ?GOSUB TOO DEEP
MAX_GOSUB = 1000
#: trapped errors kept for ``trapped`` (the first ones, by line and code): a handler in an
#: endless loop must not grow memory without bound; ``trapped_count`` counts them all
MAX_TRAPPED = 50
#: longest string a program may build
MAX_STRING = 65535
#: HERE rounds the position to this many decimals (mm, degrees)
HERE_DECIMALS = 2
#: width of a PRINT zone (the ``,`` separator moves to the next zone)
PRINT_ZONE = 14
#: RELTOOL, APPRO and DEPART round their targets to this many decimals (mm, degrees)
RELTOOL_DECIMALS = 6
#: largest N of DIM A(N) (an array has N + 1 elements, 0..N)
MAX_ARRAY = 100_000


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
    skip: int = 0  # IFNOT/IFBLK/WHILE: where to go when false; ELSE/JMP/WEND: the jump


@dataclass
class _ForFrame:
    name: str
    end: float
    step: float
    body: int  # instruction index after the FOR



def _origin(lineno: Optional[int]) -> str:
    """Where pending via points came from: their program line, or an immediate statement
    (typed in the REPL; it has no line number)."""
    return f"from line {lineno}" if lineno is not None else "from an immediate statement"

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
    explore : bool
        Check mode (with ``collect_errors``) on a machine that can copy its state
        (``fork_state``): a program that reads digital inputs is explored over both values
        of each unknown (:mod:`robolang.lang.explore`, docs/language.md *Check mode*);
        ``exploration`` is then the :class:`~robolang.lang.explore.Explorer` of the run.
    max_rounds : int
        With ``explore``: rounds of a loop on an unknown condition explored on one path.
    """

    def __init__(self, program: Program, machine, *, output: Optional[Callable] = None,
                 notice: Optional[Callable] = None, trace: Optional[Callable] = None,
                 should_stop: Optional[Callable] = None, collect_errors: bool = False,
                 max_steps: Optional[int] = None, max_gosub: int = MAX_GOSUB,
                 explore: bool = False, max_rounds: Optional[int] = None):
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
        self.explore = explore
        self.max_rounds = max_rounds
        self.exploration = None  # the Explorer of the last run (explore mode)
        self._explorer = None    # while a run explores
        self.variables: dict = {}
        self.arrays: dict = {}  # name -> list of values (DIM)
        self.trapped: list = []  # errors ON ERROR trapped (check mode lists them)
        self.trapped_count = 0   # every trap, also those not kept in ``trapped``
        self._handler: Optional[int] = None  # ON ERROR GOTO: the handler's line
        self._trap: Optional[tuple] = None  # (error, resume pc) while a handler runs
        self._err = (0, 0)  # ERR, ERL
        self._blocks: list = []
        self._step_budget: Optional[int] = None  # STEP: statements this run may execute
        self.speed = 100.0  # the last SPEED the machine took (the REPL's JOG uses it)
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
        self.executed: set = set()  # instruction indices that ran
        self.problems: list = []
        self.steps = 0
        #: machine calls of motion statements (JPOS, ..., HOME; passed or refused) since
        #: the interpreter was made: ``robolang check`` bounds them without a trace
        self.motion_calls = 0
        self.status: Optional[str] = None
        self.lineno: Optional[int] = None

    # -- public --------------------------------------------------------------------------
    def run(self, start: Optional[int] = None) -> RunResult:
        """Run from the first line (or line ``start``) with fresh variables."""
        self._compile()
        self.variables = {}
        self.arrays = {}
        self.trapped, self.trapped_count = [], 0
        self._handler, self._trap, self._err = None, None, (0, 0)
        if self._pending:
            self._drop_pending()
        self._gosubs, self._fors = [], []
        self.executed = set()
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

    def step(self) -> RunResult:
        """Run one statement: of the stopped program (as CONT would), else the first of
        the program with fresh variables (as RUN would). Ends with status ``"step"``;
        STEP again, or CONT, goes on (:meth:`next_line` is where)."""
        self._step_budget = 1
        try:
            if self.can_continue:
                return self.cont()
            self._compile()
            self.variables, self.arrays, self.trapped = {}, {}, []
            self.trapped_count = 0
            self._handler, self._trap, self._err = None, None, (0, 0)
            self._gosubs, self._fors = [], []
            self.executed = set()
            return self._program_run(0)
        finally:
            self._step_budget = None

    def next_line(self) -> Optional[ast.Line]:
        """The line of the statement a CONT or STEP would run next (None: none)."""
        if not self.can_continue or self._pc is None or self._pc >= self._program_len - 1:
            return None
        return self._code[self._pc].line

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
        check_blocks([line], self.program.filename)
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

    def unreached_motions(self) -> list:
        """Line numbers of motion statements that never ran (after a run)."""
        out = []
        for i, ins in enumerate(self._code[:self._program_len]):
            if ins.op in MOTION_OPS and i not in self.executed and ins.line.number not in out:
                out.append(ins.line.number)
        return out

    def _last_line(self) -> ast.Line:
        n = self.lineno
        line = self.program.get(n) if n is not None else None
        return line if line is not None else ast.Line(n, ())

    # -- compilation -----------------------------------------------------------------------
    def _compile(self) -> None:
        if self._version == self.program.version and self._code:
            return
        check_blocks(self.program.lines, self.program.filename)
        self._code, self._starts, self._blocks = [], {}, []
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
        code = self._code
        for s in stmts:
            if isinstance(s, ast.If) and s.block:
                ins = _Instr("IFBLK", s, line)
                self._blocks.append([ins, None])
                code.append(ins)
            elif isinstance(s, ast.If) and s.target is None:
                ins = _Instr("IFNOT", s, line)
                code.append(ins)
                self._emit_stmts(s.body, line, patches)
                if s.orelse:
                    jump = _Instr("JMP", None, line)
                    patches.append(jump)
                    code.append(jump)
                    ins.skip = len(code)
                    self._emit_stmts(s.orelse, line, patches)
                else:
                    patches.append(ins)
            elif isinstance(s, ast.If) and s.orelse:
                code.append(_Instr("IFGOTO", s, line))  # true jumps; false runs the ELSE
                self._emit_stmts(s.orelse, line, patches)
            elif isinstance(s, ast.While):
                ins = _Instr("WHILE", s, line)
                self._blocks.append([ins, len(code)])
                code.append(ins)
            elif isinstance(s, ast.Simple) and s.op in ("ELSE", "ENDIF", "WEND"):
                # check_blocks has paired the words, so the stack matches
                ins = _Instr(s.op, s, line)
                top = self._blocks[-1]
                code.append(ins)
                if s.op == "ELSE":
                    top[0].skip = len(code)       # the IF, when false: after the ELSE
                    top[1] = ins
                elif s.op == "ENDIF":
                    self._blocks.pop()
                    (top[1] or top[0]).skip = len(code) - 1   # to the ENDIF
                else:
                    self._blocks.pop()
                    ins.skip = top[1]             # back to the WHILE
                    top[0].skip = len(code)       # the WHILE, when false: after the WEND
            else:
                code.append(_Instr(_opname(s), s, line))

    # -- the loop --------------------------------------------------------------------------
    def _execute(self, pc: int, problems=()) -> RunResult:
        self._pc = pc
        self._resumable = False
        self.problems = _Problems(problems)
        self.steps = 0
        self._ran_program = False
        code = self._code
        self._dispatch_table = self._handlers()
        explorer = self._explorer = self._new_explorer()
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
                        self._record(err)
                if explorer is not None and explorer.next_path():
                    continue
                break
            self.lineno = ins.line.number
            if self.should_stop is not None and self.should_stop():
                status = "break"
                self._resumable = True
                break
            if self._step_budget is not None and self.steps >= self._step_budget:
                status = "step"
                self._resumable = True
                break
            if explorer is not None and self._pc in explorer.joins and explorer.merged():
                if explorer.next_path():    # this state was met before: checked already
                    continue
                break
            if self.max_steps is not None and self.steps >= self.max_steps:
                err = self._error(ins, "TOO MANY STEPS",
                                  f"stopped after {self.steps} statements (an endless loop?)")
                if not self.collect_errors:
                    self.status = "error"
                    raise err
                self._record(err)
                status = "error"
                break
            self.steps += 1
            if self._pc < self._program_len:
                self._ran_program = True
                self.executed.add(self._pc)
            if self.trace is not None and ins.op not in _SELF_TRACED:
                self.trace(TraceEvent("stmt", ins.line.number, ast.format_stmt(ins.stmt)
                                      if ins.stmt is not None else ""))
            here = self._pc
            self._pc += 1
            if explorer is not None and here in explorer.forks:
                ended = explorer.fork(ins, here, self._dispatch)
            else:
                ended = self._dispatch(ins, here)
            if ended is not None:
                if explorer is not None and ended != "break":
                    if explorer.next_path():     # this path ended: explore the next
                        continue
                    ended = "end"
                status = ended
                break
        self._explorer = None
        self.status = status
        if self.trace is not None:
            self.trace(TraceEvent("end", self.lineno, status))
        return RunResult(status, self.lineno, self.steps, list(self.problems))

    def _dispatch(self, ins, here) -> Optional[str]:
        """Run instruction ``ins`` (at ``here``; ``_pc`` already after it). None: the run
        goes on; else how it ends: ``"end"``, ``"stop"``, ``"break"``, ``"error"``."""
        try:
            self._dispatch_table[ins.op](ins)
        except _Halt as h:
            self._resumable = h.status in ("stop", "break")
            if h.status == "break":  # a motion was interrupted: CONT runs it again
                self._pc = here
            return h.status
        except ProgramRuntimeError as err:
            if self._trapped(err, here):
                return None
            if not self.collect_errors:
                self.status = "error"
                self._pc = here
                raise
            self._record(err)
            if not getattr(err, "_recoverable", False):
                return "error"
        return None

    def _record(self, err) -> None:
        """A problem of a check run (with the conditions of its path, exploring: only for
        a problem listed, not for a repeat that is only counted, as the conditions cost
        the path's length)."""
        if self.problems.append(err) and self._explorer is not None:
            err.when = self._explorer.when()

    # -- exploration (check mode; robolang.lang.explore) ------------------------------------
    def _new_explorer(self):
        """The run's Explorer: in explore mode, for a program that reads inputs, on a
        machine that can copy its state; else None (the run follows one path)."""
        self.exploration = None
        if not (self.explore and self.collect_errors
                and hasattr(self.machine, "fork_state")):
            return None
        from .explore import MAX_ROUNDS, Explorer
        ex = Explorer(self, max_rounds=self.max_rounds or MAX_ROUNDS)
        if not ex.forks:
            return None
        self.exploration = ex
        return ex

    def _fork_state(self) -> tuple:
        """A copy of the interpreter's state for :meth:`_restore_state` (exploration)."""
        return (self._pc, dict(self.variables), {k: list(v) for k, v in self.arrays.items()},
                list(self._fors), list(self._gosubs), list(self._pending), self._handler,
                self._trap, self._err, self.generator, self.speed, self._column)

    def _restore_state(self, st) -> None:
        (self._pc, variables, arrays, fors, gosubs, pending, self._handler, self._trap,
         self._err, self.generator, self.speed, self._column) = st
        self.variables = dict(variables)
        self.arrays = {k: list(v) for k, v in arrays.items()}
        self._fors, self._gosubs, self._pending = list(fors), list(gosubs), list(pending)

    def _state_key(self) -> tuple:
        """Everything of the interpreter the rest of a run depends on, hashable: two
        paths with equal keys (and equal machine keys) run the same from here."""
        trap = None
        if self._trap is not None:
            err, at = self._trap
            trap = (err.code, err.lineno, err.column, err.detail, at)
        return (self._pc, tuple(sorted(self.variables.items())),
                tuple((k, tuple(v)) for k, v in sorted(self.arrays.items())),
                tuple((f.name, f.end, f.step, f.body) for f in self._fors),
                tuple(self._gosubs), tuple(self._pending), self._handler, trap, self._err,
                self.generator, self.speed)

    def _handlers(self) -> dict:
        return {
            "NOP": _nop, "REM": _nop, "LET": self._let, "PRINT": self._print,
            "GOTO": self._goto, "GOSUB": self._gosub, "RETURN": self._return,
            "IFGOTO": self._ifgoto, "IFNOT": self._ifnot, "IFBLK": self._ifnot,
            "ELSE": self._jmp, "JMP": self._jmp, "ENDIF": _nop, "WHILE": self._while,
            "WEND": self._jmp, "DIM": self._dim, "ONERROR": self._on_error,
            "RESUME": self._resume,
            "FOR": self._for,
            "NEXT": self._next, "END": self._end, "STOP": self._stop,
            "IPRETRAJ": self._ipretraj, "QPRETRAJ": self._qpretraj,
            # the motions and the numeric settings, from their one table (lang/machine.py)
            **{op: self._motion for op in (*MOTIONS, *SETTINGS) if op not in SCENE_OPS},
            "GRIP": self._grip, "HERE": self._here, "ROBOT": self._robot,
            **{op: self._scene for op in SCENE_OPS},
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
        """The machine's refusal as a runtime error. In check mode a refused motion (and
        VIA MISMATCH, PENDING VIA) is recoverable — the check goes on from where the robot
        was before it; a refused setting or other statement (TACC, SPEED, ZONE, BASE,
        TOOL, WAIT, DOUT, the scene's) ends the path as it ends the run, since what
        follows would be checked under a setting the program never gets
        (docs/language.md, *Check mode*)."""
        code, detail = describe_machine_error(exc)
        return self._error(ins, code, detail, cause=exc,
                           recoverable=ins.op in MOTION_OPS
                           or code in ("PENDING VIA", "VIA MISMATCH"))

    def _call(self, ins: _Instr, name: str, *args):
        if name in _MOTION_CALLS:   # check's motion bound counts these, traced or not
            self.motion_calls += 1
        if self.trace is not None:
            self.trace(TraceEvent("machine", ins.line.number,
                                  name.upper() + "".join(" " + _trace_value(a) for a in args
                                                         if a is not None)))
        if hasattr(self.machine, "line"):
            self.machine.line = ins.line.number if ins.line.number is not None else -1
        method = getattr(self.machine, name, None)
        if method is None:
            raise self._error(ins, "MACHINE ERROR", f"this machine has no {name.upper()}",
                              recoverable=True)
        try:
            return method(*args)
        except ProgramRuntimeError:
            raise
        except Interrupted:
            raise _Halt("break") from None
        except RobolangError as exc:
            raise self._machine_error(ins, exc) from None

    # -- statements -------------------------------------------------------------------------
    def _let(self, ins):
        s = ins.stmt
        value = self._eval(s.expr, ins)
        if s.index is None and s.part is None:
            self._assign(ins, s.name, value)
            return
        if s.index is not None:
            arr, k = self._element(ins, s.name, s.index)
            where = f"{s.name}({k})"
        else:
            arr, k, where = None, None, s.name
        if s.part is not None:
            if isinstance(value, (str, Position)):
                raise self._error(ins, "TYPE MISMATCH", f"{where}.{s.part} is a number, got "
                                  f"{kind_of(value)}")
            old = arr[k] if arr is not None else self._var(ins, s.name, s.col)
            value = self._replace_part(ins, old, where, s.part, value)
        if arr is None:
            self.variables[s.name] = value
            return
        if s.name.endswith("$") != isinstance(value, str):
            want = "strings" if s.name.endswith("$") else "numbers or positions"
            raise self._error(ins, "TYPE MISMATCH", f"{s.name}() holds {want}, got "
                              f"{kind_of(value)}")
        arr[k] = value

    def _replace_part(self, ins, old, where, part, value):
        if not isinstance(old, Position):
            raise self._error(ins, "TYPE MISMATCH", f"{where}.{part}: {where} holds "
                              f"{kind_of(old)}, not a position")
        try:
            return old.replace(part, value)
        except KeyError:
            raise self._error(ins, "TYPE MISMATCH", _no_part(where, part, old)) from None

    def _assign(self, ins, name, value):
        if name.endswith("$") != isinstance(value, str):
            want = "a string" if name.endswith("$") else "a number"
            raise self._error(ins, "TYPE MISMATCH", f"{name} holds {want}, got "
                              f"{kind_of(value)}")
        self.variables[name] = value

    # -- arrays ------------------------------------------------------------------------------
    def _dim(self, ins):
        for name, size in ins.stmt.items:
            n = self._number(ins, size, f"DIM {name}()")
            if name in self.arrays:
                raise self._error(ins, "REDIM'D ARRAY", f"{name}() was dimensioned before "
                                  f"({len(self.arrays[name]) - 1})")
            if n != int(n) or not 0 <= n <= MAX_ARRAY:
                raise self._error(ins, "ILLEGAL QUANTITY",
                                  f"DIM {name}({format_number(n)}): the size must be a whole "
                                  f"number 0 to {MAX_ARRAY:,}")
            self.arrays[name] = ["" if name.endswith("$") else 0.0] * (int(n) + 1)

    def _element(self, ins, name, index) -> tuple:
        """``(array, k)`` of ``name(index)``; the subscript must be a whole number 0..N."""
        arr = self.arrays.get(name)
        if arr is None:
            raise self._error(ins, "UNDEFINED VARIABLE", f"{name}() is used before DIM "
                              f"{name}(n)", col=getattr(index, "col", None))
        k = self._number(ins, index, f"the subscript of {name}()")
        if k != int(k) or not 0 <= k < len(arr):
            raise self._error(ins, "SUBSCRIPT OUT OF RANGE",
                              f"{name}({format_number(k)}): {name}() has subscripts 0 to "
                              f"{len(arr) - 1}", col=getattr(index, "col", None))
        return arr, int(k)

    # -- errors (ON ERROR) ------------------------------------------------------------------
    def _on_error(self, ins):
        target = ins.stmt.target
        if target == 0:
            self._handler = None
            if self._trap is not None:  # in a handler: the error it was handling stops the run
                err, _ = self._trap
                self._trap = None
                # it is a problem now, not an error the program handled: listed once
                self.trapped = [e for e in self.trapped if e is not err]
                raise err
            return
        if target not in self._starts:
            raise self._error(ins, "UNDEFINED LINE", f"ON ERROR GOTO {target}: there is no "
                              f"line {target}")
        self._handler = target

    def _trapped(self, err, here) -> bool:
        """Send ``err`` to the ON ERROR handler if one is set and none is running."""
        if (self._handler is None or self._trap is not None or err.code in UNTRAPPABLE
                or self._handler not in self._starts):
            return False
        self._err = (ERROR_NUMBERS.get(err.code, 0), err.lineno or 0)
        self._trap = (err, here)
        self.trapped_count += 1
        if (len(self.trapped) < MAX_TRAPPED
                and not any((e.lineno, e.code) == (err.lineno, err.code) for e in self.trapped)):
            if self._explorer is not None:     # the conditions of a trap listed
                err.when = self._explorer.when()
            self.trapped.append(err)    # one per line and code, as check lists problems
        if self.trace is not None:
            self.trace(TraceEvent("trap", err.lineno, f"{err.headline}; ERR {self._err[0]}, "
                                  f"ON ERROR GOTO {self._handler}"))
        self._pc = self._starts[self._handler]
        return True

    def _resume(self, ins):
        if self._trap is None:
            raise self._error(ins, "RESUME WITHOUT ERROR", "no error is being handled")
        s = ins.stmt
        _, at = self._trap
        if s.target is not None:
            self._jump(ins, s.target, "RESUME")
        elif s.how == "NEXT":
            self._pc = at + 1
        else:
            self._pc = at
        self._trap = None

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
                if isinstance(v, Position):
                    parts.append(" ".join(format_number(x) for x in v.values))
                    continue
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

    def _jmp(self, ins):
        self._pc = ins.skip

    def _while(self, ins):
        c = self._truth(ins, ins.stmt.cond)
        if self.trace is not None:
            self.trace(TraceEvent("stmt", ins.line.number,
                                  f"WHILE {ast.format_expr(ins.stmt.cond)} "
                                  f"({'true' if c else 'false'})"))
        if not c:
            self._pc = ins.skip

    def _truth(self, ins, e) -> bool:
        v = self._eval(e, ins)
        if isinstance(v, (str, Position)):
            word = "WHILE" if ins.op == "WHILE" else "IF"
            raise self._error(ins, "TYPE MISMATCH", f"{word} needs a number or a comparison, "
                              f"got {kind_of(v)}")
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
            if isinstance(value, Position):  # the loop's body put a position in it
                raise self._error(ins, "TYPE MISMATCH", f"the loop variable {fr.name} holds "
                                  f"{value.kind}, not a number")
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
                              f"{what} while {kind}VIA point(s) {_origin(first)} wait for a "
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
        if op in ("DOUT", "WAITDI"):
            self._io(ins)
            return
        if op in ("BASE", "TOOL"):
            vals = [self._number(ins, a, f"{op} argument {k + 1}") for k, a in
                    enumerate(s.args)]
            self._check_pending(ins, op)  # via points keep the frame they were given in
            self._call(ins, op.lower(), *vals)
            return
        if op in ("WAIT", "TACC", "SPEED", "ZONE"):
            v = self._number(ins, s.args[0], f"{op} argument 1")
            if op == "WAIT":
                self._check_pending(ins, "WAIT")
                if v < 0:
                    raise self._error(ins, "ILLEGAL QUANTITY",
                                      f"WAIT needs a time >= 0 s, got {format_number(v)}")
                self._call(ins, "wait", v)
            elif op == "TACC":
                if v <= 0:
                    raise self._error(ins, "ILLEGAL QUANTITY",
                                      f"TACC needs a time > 0 s, got {format_number(v)}")
                self._call(ins, "tacc", v)
            elif op == "ZONE":
                if v < 0:
                    raise self._error(ins, "ILLEGAL QUANTITY",
                                      f"ZONE needs a distance >= 0 mm, got {format_number(v)}")
                self._call(ins, "zone", v)
            else:
                if not 1 <= v <= 100:
                    raise self._error(ins, "ILLEGAL QUANTITY",
                                      f"SPEED takes a percentage 1 to 100, got "
                                      f"{format_number(v)}")
                self._call(ins, "speed", v)
                self.speed = v
            return
        form = MOTIONS[op]
        targets, extra, t = self._operands(ins, form)
        if t is not None and t <= 0:
            what = "a segment time" if op != "HOME" else "a time"
            raise self._error(ins, "ILLEGAL QUANTITY",
                              f"{op} needs {what} > 0 s, got {format_number(t)}")
        move = MOVES_AS.get(op, op)
        avoid = isinstance(s, ast.Avoid)       # JPOS ... AVOID plans its own path
        self._via_rule(ins, "AVOID" if avoid else move, "JPOS AVOID" if avoid else op)
        method = "jpos_avoid" if avoid else move.lower()
        if op == "HOME":
            args = (t,) if t is not None else ()
        elif op == "APPRO":
            # to distance d from the target, back along its tool axis (a joint move)
            args = (self._reltool(ins, targets[0], (0.0, 0.0, -extra[0])), t)
        elif op == "DEPART":
            # straight back out along the tool axis from where the robot is
            start = self._position(ins, False).values
            args = (self._reltool(ins, start, (0.0, 0.0, -extra[0])), t)
        else:
            args = tuple(targets) + (t,)
        try:
            self._call(ins, method, *args)
        except ProgramRuntimeError:
            if op not in VIA_OPS:
                self._pending = []  # the motion took (and lost) its via points
            raise
        if op in VIA_OPS:
            self._pending.append((op[0], ins.line.number))
        else:
            self._pending = []

    def _scene(self, ins):
        """BOX, CYLINDER, SPHERE, REMOVE, CLEARANCE, FLOOR: the cell round the robot
        (docs/language.md, *Scene and collisions*); the name goes as written."""
        s = ins.stmt
        vals = [self._number(ins, a, f"{s.op} argument {k + 1}") for k, a in
                enumerate(s.args)]
        if s.op == "FLOOR":
            self._call(ins, "floor", s.on)
        elif s.op == "BOX":
            self._call(ins, "box", s.name, *vals, *([0.0] if len(vals) == 6 else []))
        elif s.op == "CLEARANCE":
            if vals[0] < 0:
                raise self._error(ins, "ILLEGAL QUANTITY", f"CLEARANCE needs a distance "
                                  f">= 0 mm, got {format_number(vals[0])}")
            self._call(ins, "clearance", vals[0])
        else:
            self._call(ins, s.op.lower(), *(([s.name] if s.name else []) + vals))

    def _io(self, ins):
        """DOUT n, v and WAITDI n, v [, timeout] (simulated digital I/O)."""
        s = ins.stmt
        vals = [self._number(ins, a, f"{s.op} argument {k + 1}") for k, a in enumerate(s.args)]
        n, v = vals[0], vals[1]
        if n != int(n) or not 1 <= n <= IO_CHANNELS:
            raise self._error(ins, "ILLEGAL QUANTITY", f"{s.op}: channel {format_number(n)}; "
                              f"the channels are 1 to {IO_CHANNELS}")
        if v not in (0, 1):
            raise self._error(ins, "ILLEGAL QUANTITY", f"{s.op}: value {format_number(v)}; "
                              f"a digital signal is 0 or 1")
        self._check_pending(ins, s.op)
        if s.op == "DOUT":
            self._call(ins, "dout", int(n), int(v))
            return
        timeout = vals[2] if len(vals) > 2 else None
        if timeout is not None and timeout < 0:
            raise self._error(ins, "ILLEGAL QUANTITY", f"WAITDI needs a timeout >= 0 s, got "
                              f"{format_number(timeout)}")
        came = bool(self._call(ins, "waitdi", int(n), int(v), timeout))
        if self._explorer is not None:      # check mode: the input may come or not
            line = ins.line.number
            came = self._explorer.choose(came, not came, lambda c: (
                f"input {int(n)} = {int(v)} at line {line}" if c
                else f"WAITDI timeout at line {line}"))
        if not came:
            if timeout is None:
                detail = (f"input {int(n)} never becomes {int(v)}: no later change of it is "
                          f"coming")
            else:
                detail = f"input {int(n)} did not become {int(v)} within {format_number(timeout)} s"
            raise self._error(ins, "TIMEOUT", detail, recoverable=True)

    def _reltool(self, ins, target, d) -> tuple:
        """``target`` moved by ``d`` (mm, its tool frame), by the machine's kinematics."""
        moved = self._call(ins, "reltool", tuple(target), tuple(float(v) for v in d))
        try:
            # to 1e-6 mm: the rotation's rounding noise (1e-14) would show in PRINT
            vals = tuple(round(float(v), RELTOOL_DECIMALS) + 0.0 for v in moved)
        except (TypeError, ValueError):
            vals = ()
        if len(vals) != self.program.form.width or not all(math.isfinite(v) for v in vals):
            raise self._error(ins, "MACHINE ERROR", f"reltool() returned {moved!r}")
        return vals

    def _operands(self, ins, form) -> tuple:
        """``([target, ...], t)`` of a motion: each target the robot's number of values
        (``program.form``) or one position of the statement's kind, then the optional time
        (None without it)."""
        s = ins.stmt
        vals = []
        for k, a in enumerate(s.args):
            v = self._eval(a, ins)
            if isinstance(v, str):
                raise self._error(ins, "TYPE MISMATCH", f"{s.op} argument {k + 1} must be a "
                                  f"number or a position, got a string", col=getattr(a, "col", None))
            vals.append(v)
        want = "a joint position" if form.kind == "J" else "a position"
        targets, i = [], 0
        for _ in range(form.targets):
            v = vals[i] if i < len(vals) else None
            if isinstance(v, Position):
                if v.joints != (form.kind == "J"):
                    raise self._error(ins, "TYPE MISMATCH", f"{s.op} argument {i + 1} is "
                                      f"{v.kind}; {s.op} takes {want}",
                                      col=getattr(s.args[i], "col", None))
                targets.append(tuple(v.values))
                i += 1
                continue
            k = form.width(self.program.form)
            chunk = vals[i:i + k]
            if len(chunk) < k or any(isinstance(c, Position) for c in chunk):
                raise self._arg_error(ins, form, vals)
            targets.append(tuple(chunk))
            i += k
        rest = vals[i:]
        if (not form.extra <= len(rest) <= form.extra + 1
                or any(isinstance(v, Position) for v in rest)):
            raise self._arg_error(ins, form, vals)
        return targets, rest[:form.extra], (rest[form.extra] if len(rest) > form.extra
                                            else None)

    def _arg_error(self, ins, form, vals) -> ProgramRuntimeError:
        n_pos = sum(isinstance(v, Position) for v in vals)
        got = f"{len(vals) - n_pos} number{'s' if len(vals) - n_pos != 1 else ''}"
        if n_pos:
            got += f" and {n_pos} position{'s' if n_pos > 1 else ''}"
        k = form.width(self.program.form)
        return self._error(ins, "TYPE MISMATCH", f"{form.op} takes "
                           f"{form.signature(self.program.form)[0]}, a position standing "
                           f"for each target's {'five' if k == 5 else k} values; got {got}")

    #: the motions that consume pending via points of each kind
    _CONSUMERS = {"J": ("JVIA", "JPOS", "JANG", "HOME"), "C": ("CVIA", "CPOS")}

    def _via_rule(self, ins, op, shown=None):
        if not self._pending:
            return
        kind, first = self._pending[0]
        if op in self._CONSUMERS[kind]:
            return
        op = shown or op
        self._drop_pending()
        if op in ("JVIA", "JPOS", "CVIA", "CPOS"):
            detail = (f"{kind}VIA point(s) {_origin(first)} need a {kind}POS, got {op}; "
                      f"end the {'joint' if kind == 'J' else 'Cartesian'} move with "
                      f"{kind}POS first")
        else:
            detail = (f"{op} while {kind}VIA point(s) {_origin(first)} wait for a {kind}POS")
        raise self._error(ins, "VIA MISMATCH", detail, recoverable=True)

    def _drop_pending(self):
        """Forget pending via points here and in the machine (after a via error)."""
        self._pending = []
        discard = getattr(self.machine, "discard_vias", None)
        if discard is not None:
            discard()

    def _robot(self, ins):
        """ROBOT "NAME": the program's robot was chosen when it was read (docs/language.md,
        *Robots*); here it must be the one this run drives."""
        name = ins.stmt.name
        form = self.program.form
        key = name.strip().lower().replace("-", "").replace("_", "").replace(" ", "")
        driven = getattr(getattr(self.machine, "robot", None), "label", None)
        if (key != form.key.replace("-", "").replace("_", "").replace(" ", "")
                and name.strip() != form.key) or (driven is not None and form.label is not None
                                                  and driven != form.label):
            raise self._error(ins, "ILLEGAL QUANTITY",
                              f'ROBOT "{name}": this run drives the '
                              f'{driven or form.label or "IRB-6"}; '
                              f"choose the robot before the program starts (ROBOT before the "
                              f"first motion of a program file, or --robot NAME)")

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
        if isinstance(v, (str, Position)):
            raise self._error(ins, "TYPE MISMATCH", f"{what} must be a number, got "
                              f"{kind_of(v)}", col=getattr(e, "col", None))
        return v

    def _var(self, ins, name, col):
        try:
            return self.variables[name]
        except KeyError:
            if name == "ERR":
                return float(self._err[0])
            if name == "ERL":
                return float(self._err[1])
            raise self._error(ins, "UNDEFINED VARIABLE",
                              f"{name} is used before it is given a value", col=col) from None

    def _position(self, ins, joints: bool):
        """HERE / JHERE as a value: the machine's reading to 0.01 mm / 0.01 degree."""
        pos = self._call(ins, "jhere" if joints else "here")
        try:
            vals = tuple(round(float(v), HERE_DECIMALS) + 0.0 for v in pos)
        except (TypeError, ValueError):
            vals = ()
        form = self.program.form
        if len(vals) != (form.joints if joints else form.width) or \
                not all(math.isfinite(v) for v in vals):
            raise self._error(ins, "MACHINE ERROR", f"{'jhere' if joints else 'here'}() "
                              f"returned {pos!r}")
        return Position(vals, joints)

    def _eval(self, e, ins):
        t = type(e)
        if t is ast.Num:
            return e.value
        if t is ast.Var:
            v = self.variables.get(e.name)
            return v if v is not None else self._var(ins, e.name, e.col)
        if t is ast.BinOp:
            return self._binop(e, ins)
        if t is ast.Paren:
            return self._eval(e.expr, ins)
        if t is ast.UnOp:
            v = self._eval(e.operand, ins)
            if isinstance(v, (str, Position)):
                raise self._error(ins, "TYPE MISMATCH", f"{e.op} needs a number, got "
                                  f"{kind_of(v)}", col=e.col)
            if e.op == "-":
                return -v
            if e.op == "+":
                return v
            return 0.0 if v else 1.0
        if t is ast.Str:
            return e.value
        if t is ast.Call:
            return self._callfn(e, ins)
        if t is ast.Index:
            arr, k = self._element(ins, e.name, e.index)
            return arr[k]
        if t is ast.Field:
            base = self._eval(e.base, ins)
            where = ast.format_expr(e.base)
            if not isinstance(base, Position):
                raise self._error(ins, "TYPE MISMATCH", f"{where}.{e.name}: {where} holds "
                                  f"{kind_of(base)}, not a position", col=e.col)
            try:
                return base.get(e.name)
            except KeyError:
                raise self._error(ins, "TYPE MISMATCH", _no_part(where, e.name, base),
                                  col=e.col) from None
        if t is ast.HereValue:
            return self._position(ins, e.joints)
        raise TypeError(f"not an expression: {e!r}")

    def _binop(self, e, ins):
        op = e.op
        a = self._eval(e.left, ins)
        if op == "AND" or op == "OR":
            b = self._eval(e.right, ins)
            if isinstance(a, (str, Position)) or isinstance(b, (str, Position)):
                raise self._error(ins, "TYPE MISMATCH", f"{op} needs numbers", col=e.col)
            return float(bool(a) and bool(b)) if op == "AND" else float(bool(a) or bool(b))
        b = self._eval(e.right, ins)
        if isinstance(a, Position) or isinstance(b, Position):
            if op in ("=", "<>") and isinstance(a, Position) and isinstance(b, Position):
                return 1.0 if (a == b) == (op == "=") else 0.0
            raise self._error(ins, "TYPE MISMATCH",
                              f"'{op}' between {kind_of(a)} and {kind_of(b)}"
                              + ("; OFFSET(P, dx, dy, dz) moves a position" if op in "+-"
                                 else ""), col=e.col)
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
        name = e.name
        if name in ("OFFSET", "RELTOOL"):
            return self._relative(e, ins)
        args = []
        for a in e.args:
            v = self._eval(a, ins)
            if isinstance(v, (str, Position)):
                raise self._error(ins, "TYPE MISMATCH", f"{name} needs numbers, got "
                                  f"{kind_of(v)}", col=e.col)
            if not math.isfinite(v):  # only a machine can hand over such a value
                raise self._error(ins, "OVERFLOW", f"{name} of {format_number(v)}",
                                  col=e.col)
            args.append(v)
        want = self.program.form.width if name == "POS" else FUNCTION_ARITY.get(name, 1)
        if len(args) != want:
            raise self._error(ins, "ILLEGAL QUANTITY",
                              f"{name} takes {want} value{'s' if want > 1 else ''}, got "
                              f"{len(args)}", col=e.col)
        if name == "POS":
            return Position(tuple(float(v) for v in args))
        if name == "DIN":
            return self._din(ins, args[0], e)
        try:
            r = _FUNCTIONS[name](*args)
        except _Domain as d:
            raise self._error(ins, "ILLEGAL QUANTITY", f"{name}({', '.join(map(format_number, args))}): {d}",
                              col=e.col) from None
        except OverflowError:
            raise self._error(ins, "OVERFLOW", f"{name}({', '.join(map(format_number, args))})",
                              col=e.col) from None
        return _finite(self, ins, r, e)

    def _relative(self, e, ins):
        """OFFSET(P, dx, dy, dz) (base frame) and RELTOOL(P, dx, dy, dz) (tool frame)."""
        if len(e.args) != 4:
            raise self._error(ins, "ILLEGAL QUANTITY", f"{e.name} takes 4 values, got "
                              f"{len(e.args)}", col=e.col)
        p = self._eval(e.args[0], ins)
        if not isinstance(p, Position) or p.joints:
            raise self._error(ins, "TYPE MISMATCH", f"{e.name} needs a position first, got "
                              f"{kind_of(p)}", col=e.col)
        d = [self._number(ins, a, f"{e.name} argument {k + 2}") for k, a in
             enumerate(e.args[1:])]
        if e.name == "OFFSET":
            vals = (p.values[0] + d[0], p.values[1] + d[1], p.values[2] + d[2])
            for v in vals:
                _finite(self, ins, v, e)
            return Position(vals + tuple(p.values[3:]))
        return Position(self._reltool(ins, p.values, d))

    def _din(self, ins, n, e):
        if n != int(n) or not 1 <= n <= IO_CHANNELS:
            raise self._error(ins, "ILLEGAL QUANTITY", f"DIN({format_number(n)}): the "
                              f"channels are 1 to {IO_CHANNELS}", col=e.col)
        v = 1.0 if self._call(ins, "din", int(n)) else 0.0
        if self._explorer is not None:      # check mode: an input is unknown, 0 or 1
            line = ins.line.number
            v = self._explorer.choose(v, 1.0 - v, lambda x: f"DIN({int(n)}) = {x:.0f} at "
                                                            f"line {line}")
        return v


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

    def append(self, err) -> bool:
        """Add ``err``; True when it is listed (the first of its code, line and statement),
        False when it is counted as a repeat or is the static problem found again."""
        key = (err.code, err.lineno, err.column)
        first = self._seen.get(key)
        if first is None:
            self._seen[key] = err
            super().append(err)
            return True
        if id(first) in self._static and first.detail == err.detail:
            self._static.discard(id(first))  # the run got there: the same problem
        else:
            first.repeats += 1
        return False


def static_problems(program: Program) -> list:
    """Errors visible without running: GOTO, GOSUB, THEN, ELSE, ON ERROR GOTO and RESUME
    to lines that do not exist.

    Returns a list of :class:`ProgramRuntimeError` (code ``UNDEFINED LINE``), in line
    order; the same message the run would give when it got there.
    """
    out = []
    numbers = set(program.numbers)
    for line in program.lines:
        for s in _walk(line.stmts):
            target = None
            if isinstance(s, (ast.Goto, ast.Gosub, ast.If)):
                target = s.target
            elif isinstance(s, ast.OnError):
                target = s.target or None
            elif isinstance(s, ast.Resume):
                target = s.target
            if target is not None and target not in numbers:
                what = {ast.Goto: "GOTO", ast.Gosub: "GOSUB", ast.If: "THEN",
                        ast.OnError: "ON ERROR GOTO", ast.Resume: "RESUME"}[type(s)]
                out.append(ProgramRuntimeError(
                    "UNDEFINED LINE", f"{what} {target}: there is no line {target}",
                    lineno=line.number, file=program.filename, line=line.file_line or None,
                    column=s.col, source=ast.format_line(line)))
    return out


def _walk(stmts):
    for s in stmts:
        yield s
        if isinstance(s, ast.If):
            yield from _walk(s.body + s.orelse)


#: instructions that trace themselves (with their condition's outcome) or not at all
_SELF_TRACED = frozenset({"IFNOT", "IFBLK", "WHILE", "JMP"})
#: the machine calls that are motion statements (``Interpreter.motion_calls`` counts them)
_MOTION_CALLS = frozenset(op.lower() for op in MOTION_OPS)


def _no_part(where, part, pos) -> str:
    return (f"{where}.{part}: {where} is {pos.kind}, whose components are "
            f"{' '.join(pos.fields)}")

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
    if isinstance(s, ast.Dim):
        return "DIM"
    if isinstance(s, ast.OnError):
        return "ONERROR"
    if isinstance(s, ast.Resume):
        return "RESUME"
    if isinstance(s, ast.For):
        return "FOR"
    if isinstance(s, ast.Next):
        return "NEXT"
    if isinstance(s, ast.Rem):
        return "REM"
    if isinstance(s, (ast.Simple, ast.Motion, ast.SceneStmt, ast.Avoid)):
        return s.op
    if isinstance(s, ast.RobotStmt):
        return "ROBOT"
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
    if isinstance(a, int) and not isinstance(a, bool):
        return str(a)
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
