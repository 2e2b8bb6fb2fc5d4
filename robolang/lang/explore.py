"""Check mode's exploration of a program's control flow over its unknown inputs.

``robolang check`` without ``--inputs`` cannot know the digital inputs a run will meet
(a sensor, the REPL's SETDI, the viewer). Every value the check can compute — constants,
arithmetic, loop counters, positions, ``ERR``/``ERL`` of the error that entered a handler
on a path — is evaluated as in a run; a value it cannot know is explored both ways
(docs/language.md, *Check mode*):

* ``DIN(n)``: 0 and 1;
* ``WAITDI n, v [, t]``: the input comes (the statement goes on) and it does not (a
  ``?TIMEOUT``, which ON ERROR may trap: the handler is checked as entered from there).

A statement that reads an unknown is run once for every combination of its unknowns
(each from a copy of the interpreter's and the machine's state taken before it), and the
results that end in different states become separate *paths*, each with the conditions
that lead to it (``DIN(1) = 0 at line 40``); results in the same state are one path (the
unknown did not matter: ``PRINT DIN(1)``). Paths are explored depth first. A path whose
state — the instruction, the variables, arrays, loops, GOSUBs, handler, and the machine's
pose, vias, TACC, SPEED, gripper, outputs, frames, tool and cell — was met before is not
followed further: everything after it has been checked (*memoisation*; simulated time is
not part of the state, as without a schedule nothing depends on it).

Bounds: a path meets the same unknown condition (the same statement with the same FOR
counters and GOSUB call sites) at most ``max_rounds`` times — a loop on an input is explored
for 0, 1, ..., ``max_rounds`` rounds; at most ``max_paths`` paths; at most
:data:`MAX_COMBINATIONS` combinations of one statement's unknowns. A bound that was hit is
a *cut*, listed with its line; the check is then incomplete.

Cost: exploring is linear in the statements run. Paths are explored depth first, so the
paths waiting on the stack always branch off the current path's own history, at its
forks, oldest at the bottom. The current path's conditions and its rounds are therefore
kept once, as a list and a dict changed in place with an undo journal: a path waiting on
the stack records how long both were at its fork, and taking it undoes the later entries
(each entry is made and undone at most once) instead of every fork copying both — the
copies made a loop of N rounds on an input cost N² (a rounds entry per FOR counter
value; docs/performance.md, "`robolang check` per sample").
"""

from __future__ import annotations

import dataclasses
from typing import Callable, Optional

from . import ast

#: rounds of a loop on an unknown condition explored on one path (``--max-rounds``)
MAX_ROUNDS = 10
#: paths one check explores
MAX_PATHS = 1000
#: combinations of the unknowns of one statement (six inputs read in one statement)
MAX_COMBINATIONS = 64
#: conditions a problem's path shows (the rest are counted)
MAX_SHOWN_CONDITIONS = 8

_IF_OPS = frozenset({"IFNOT", "IFBLK", "IFGOTO", "WHILE"})
_JUMP_OPS = frozenset({"IFNOT", "IFBLK", "WHILE", "JMP", "ELSE", "WEND"})


def reads_input(ins) -> bool:
    """Whether an instruction may read an unknown: WAITDI, or a DIN in what it evaluates
    (an IF's or WHILE's condition; a statement's expressions)."""
    if ins.op == "WAITDI":
        return True
    s = ins.stmt
    if s is None:
        return False
    if ins.op in _IF_OPS:
        return _has_din(s.cond)
    return _has_din(s)


def _has_din(node) -> bool:
    if isinstance(node, ast.Call) and node.name == "DIN":
        return True
    if isinstance(node, (tuple, list)):
        return any(_has_din(x) for x in node)
    if dataclasses.is_dataclass(node) and not isinstance(node, type):
        return any(_has_din(getattr(node, f.name)) for f in dataclasses.fields(node))
    return False


def format_when(conditions) -> str:
    """The conditions of a path as text: ``DIN(1) = 0 at line 40, WAITDI timeout at line
    70 (2 times)`` — consecutive equal conditions counted, at most
    :data:`MAX_SHOWN_CONDITIONS` shown."""
    runs: list = []
    for c in conditions:
        if runs and runs[-1][0] == c:
            runs[-1][1] += 1
        else:
            runs.append([c, 1])
    parts = [c if k == 1 else f"{c} ({k} times)" for c, k in runs[:MAX_SHOWN_CONDITIONS]]
    if len(runs) > MAX_SHOWN_CONDITIONS:
        parts.append(f"and {len(runs) - MAX_SHOWN_CONDITIONS} more")
    return ", ".join(parts)


@dataclasses.dataclass
class Cut:
    """A bound the exploration hit: ``kind`` ``"rounds"``, ``"paths"`` or
    ``"combinations"``, at program line ``line``; ``count`` times."""

    kind: str
    line: Optional[int]
    bound: int
    count: int = 1

    def text(self) -> str:
        at = f"line {self.line}" if self.line is not None else "the program"
        if self.kind == "rounds":
            return (f"the loop through {at} on an unknown input was explored up to its "
                    f"{_nth(self.bound)} round; later rounds were not checked")
        if self.kind == "paths":
            return (f"the check explored {self.bound:,} paths, its bound; other branches "
                    f"of {at} were not checked")
        return (f"{at} reads more unknown inputs than the check combines "
                f"({self.bound} combinations); the others were not checked")


def _nth(k: int) -> str:
    suffix = "th" if 10 <= k % 100 <= 20 else {1: "st", 2: "nd", 3: "rd"}.get(k % 10, "th")
    return f"{k}{suffix}"


class Explorer:
    """Drives an :class:`~robolang.lang.interpreter.Interpreter` over every path of its
    program (see the module notes). The interpreter calls :meth:`choose` for each unknown
    it reads, :meth:`fork` to run an instruction that may read one, :meth:`merged` at a
    join point and :meth:`next_path` when a path ends.

    The machine provides ``fork_state()`` (a copy of its state), ``restore_state(state)``
    and ``state_key()`` (a hashable summary of what a later check depends on).
    """

    def __init__(self, interp, *, max_rounds: int = MAX_ROUNDS, max_paths: int = MAX_PATHS):
        self.interp = interp
        self.machine = interp.machine
        self.max_rounds = int(max_rounds)
        self.max_paths = int(max_paths)
        code = interp._code[:interp._program_len]
        self.forks = frozenset(i for i, ins in enumerate(code) if reads_input(ins))
        joins = set(interp._starts.values())
        for i, ins in enumerate(code):
            if ins.op in _JUMP_OPS:
                joins.add(ins.skip)
            if ins.op in ("GOSUB", "FOR") or i in self.forks:
                joins.add(i + 1)
        self.joins = frozenset(joins)
        self.seen: set = set()
        # paths to explore: (state, (conditions, journal) lengths at its fork, its conditions)
        self.stack: list = []
        self.paths = 1              # paths begun (the first, and every pushed one)
        self.forked = 0             # statements whose unknowns led to different states
        self.merges = 0             # paths not followed further: their state was met before
        self.cuts: dict = {}        # (kind, line) -> Cut
        self._conds: list = []          # the current path's conditions, in order
        self.rounds: dict = {}          # of the current path: context -> forks met
        self._journal: list = []        # (context, its count before) for every change
        self._fresh = False             # the current path's first state is registered
        self._prefix: Optional[tuple] = None   # choices of the statement being run
        self._made: list = []

    # -- unknowns -------------------------------------------------------------------------
    def choose(self, default, other, describe: Callable):
        """The value of an unknown: ``default`` (what the machine says) or ``other``, as
        the statement's current combination says; ``describe(value)`` is its condition
        text. Outside :meth:`fork` (a read the static scan did not foresee) the machine's
        value."""
        if self._prefix is None:
            return default
        i = len(self._made)
        c = self._prefix[i] if i < len(self._prefix) else 0
        value = default if c == 0 else other
        self._made.append((c, describe(value)))
        return value

    @property
    def conditions(self) -> tuple:
        """The conditions of the current path (a copy: O(its length))."""
        return tuple(self._conds)

    def when(self) -> tuple:
        """The conditions of the current path, with the choices of the statement now
        running (for a problem found there; a copy, O(the path's length))."""
        return tuple(self._conds) + tuple(d for _, d in self._made)

    # -- state ----------------------------------------------------------------------------
    def _snapshot(self):
        return (self.interp._fork_state(), self.machine.fork_state())

    def _restore(self, state) -> None:
        self.interp._restore_state(state[0])
        self.machine.restore_state(state[1])

    def _key(self):
        return (self.interp._state_key(), self.machine.state_key())

    def merged(self) -> bool:
        """At a join point: True when this state was met before (the path ends here)."""
        if self._fresh:
            self._fresh = False
            return False
        key = self._key()
        if key in self.seen:
            self.merges += 1
            return True
        self.seen.add(key)
        return False

    # -- forks ----------------------------------------------------------------------------
    def fork(self, ins, here: int, dispatch: Callable) -> Optional[str]:
        """Run instruction ``ins`` (at ``here``) for every combination of its unknowns;
        continue with the first resulting state and push the others as paths. Returns
        what ``dispatch`` returns for the state continued with (None: go on), or
        ``"cut"`` when a bound ends the path."""
        base = self._snapshot()
        todo = [()]
        results: list = []        # [key, state, status, conditions]
        first = True
        while todo:
            prefix = todo.pop(0)
            if not first:
                self._restore(base)
            first = False
            self._prefix, self._made = prefix, []
            try:
                status = dispatch(ins, here)
            finally:
                made, self._prefix, self._made = self._made, None, []
            for i in range(len(prefix), len(made)):
                todo.append(tuple(c for c, _ in made[:i]) + (1,))
            if len(results) + len(todo) >= MAX_COMBINATIONS and todo:
                self._cut("combinations", ins.line.number, MAX_COMBINATIONS)
                todo = []
            key = self._key() if status is None else ("ended", status)
            conds = tuple(d for _, d in made)
            for r in results:
                if r[0] == key:
                    r[4] += 1
                    break
            else:
                results.append([key, self._snapshot(), status, conds, 1])
        if len(results) == 1:           # the unknowns did not matter here
            key, state, status, _, _ = results[0]
            self._restore(state)
            return self._go(key, status)
        self.forked += 1
        ctx = (here, tuple((f.name, self.interp.variables.get(f.name))
                           for f in self.interp._fors),
               tuple(ret for ret, _ in self.interp._gosubs))
        met = self.rounds.get(ctx, 0)
        if met >= self.max_rounds:
            self._cut("rounds", ins.line.number, self.max_rounds)
            return "cut"
        # every path out of here has met ctx once more: counted once, in place, for all
        self._journal.append((ctx, met))
        self.rounds[ctx] = met + 1
        mark = (len(self._conds), len(self._journal))
        paths = []
        for key, state, status, conds, k in results:
            if k > 1:
                conds = conds + (f"or {k - 1} other case{'s' if k > 2 else ''}",)
            paths.append((key, state, status, conds))
        key0, state0, status0, conds0 = paths[0]
        for key, state, status, conds in reversed(paths[1:]):
            if status is not None:       # a path that ended in the statement itself
                self.paths += 1
                continue
            if key in self.seen:
                self.merges += 1
                continue
            if self.paths >= self.max_paths:
                self._cut("paths", ins.line.number, self.max_paths)
                continue
            self.seen.add(key)
            self.paths += 1
            self.stack.append((state, mark, conds))
        self._restore(state0)
        self._conds.extend(conds0)
        return self._go(key0, status0)

    def _go(self, key, status) -> Optional[str]:
        if status is not None:
            return status
        if key in self.seen:
            self.merges += 1
            return "merged"
        self.seen.add(key)
        self._fresh = True
        return None

    def _cut(self, kind, line, bound) -> None:
        cut = self.cuts.get((kind, line))
        if cut is None:
            self.cuts[(kind, line)] = Cut(kind, line, bound)
        else:
            cut.count += 1

    def next_path(self) -> bool:
        """Continue with the next path to explore (False: none is left)."""
        if not self.stack:
            return False
        state, (n_conds, n_journal), conds = self.stack.pop()
        # back to the path's fork on the current path's history (depth first: it is one)
        del self._conds[n_conds:]
        self._conds.extend(conds)
        journal, rounds = self._journal, self.rounds
        while len(journal) > n_journal:
            ctx, met = journal.pop()
            if met:
                rounds[ctx] = met
            else:
                del rounds[ctx]
        self._restore(state)
        self._fresh = True
        return True

    @property
    def complete(self) -> bool:
        return not self.cuts
