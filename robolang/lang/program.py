"""A program: numbered lines that can be edited, listed and renumbered (for the REPL)."""

from __future__ import annotations

import bisect
import dataclasses
from typing import Iterator, Optional

from ..errors import InputError
from . import ast
from .errors import ProgramSyntaxError
from .blocks import check_blocks
from .parser import MAX_LINE_NUMBER, parse_line, parse_lines


def parse(text: str, filename: str = "<input>", robot=None) -> "Program":
    """Parse a whole program file into a :class:`Program` (docs/language.md, "Lines").

    Numbered lines may come in any order (they are sorted); a file in which no line
    has a number is numbered 10, 20, 30, ... (blank lines skipped). In a numbered file a
    line without a number may hold only a comment (it is a file comment, not part of
    the program). Every syntax error of the file is reported, in a
    :class:`~robolang.lang.errors.ProgramSyntaxErrors` (one error: a
    :class:`~robolang.lang.errors.ProgramSyntaxError`).

    ``robot`` chooses the robot's form (:func:`~robolang.lang.parser.parse_lines`): the
    counts of targets and joint angles depend on it (docs/language.md, *Robots*).
    """
    lines = parse_lines(text, filename, robot)
    program = Program(lines, filename=filename, form=lines.form)
    check_blocks(program.lines, filename)      # IF/ELSE/ENDIF and WHILE/WEND pair up
    return program


class Program:
    """Numbered program lines kept in order.

    Parameters
    ----------
    lines : iterable of ast.Line
        Lines with numbers (unique).
    filename : str
        Used in messages.

    ``version`` increases with every edit, so an interpreter can tell that a stopped
    program was changed (CONT is then refused, as in classic BASIC).
    """

    def __init__(self, lines=(), filename: str = "<input>", form=None):
        from .machine import DEFAULT_FORM
        self.filename = filename
        #: the robot's form (:class:`~robolang.lang.machine.RobotForm`) lines are read with
        self.form = DEFAULT_FORM if form is None else form
        self._lines: dict = {}
        self._numbers: list = []
        self.version = 0
        for ln in lines:
            self.set_line(ln)
        self.version = 0

    # -- access --------------------------------------------------------------------------
    @property
    def lines(self) -> tuple:
        """The lines in line-number order."""
        return tuple(self._lines[n] for n in self._numbers)

    @property
    def numbers(self) -> tuple:
        return tuple(self._numbers)

    def __len__(self) -> int:
        return len(self._numbers)

    def __iter__(self) -> Iterator[ast.Line]:
        return iter(self.lines)

    def __contains__(self, number: int) -> bool:
        return number in self._lines

    def get(self, number: int) -> Optional[ast.Line]:
        return self._lines.get(number)

    def __eq__(self, other) -> bool:
        return isinstance(other, Program) and self.lines == other.lines

    def __repr__(self) -> str:
        return f"Program({self.filename!r}, {len(self)} lines)"

    # -- editing -------------------------------------------------------------------------
    def set_line(self, line: ast.Line) -> None:
        """Store or replace a numbered line; a number alone (no statements, no comment)
        deletes that line."""
        if line.number is None:
            raise InputError("only numbered lines are stored in a program")
        if not line.stmts and line.comment is None:
            self.delete(line.number)
            return
        if line.number not in self._lines:
            bisect.insort(self._numbers, line.number)
        self._lines[line.number] = line
        self.version += 1

    def delete(self, number: int, last: Optional[int] = None) -> int:
        """Delete line ``number`` (or every line from ``number`` to ``last``);
        returns how many lines went."""
        last = number if last is None else last
        gone = [n for n in self._numbers if number <= n <= last]
        for n in gone:
            del self._lines[n]
        self._numbers = [n for n in self._numbers if not number <= n <= last]
        if gone:
            self.version += 1
        return len(gone)

    def enter(self, text: str) -> ast.Line:
        """Parse a typed numbered line and store it (or delete it: ``"30"``)."""
        line = parse_line(text, file=self.filename, form=self.form)
        if line.number is None:
            raise ProgramSyntaxError("a program line needs a line number", file=self.filename,
                                     line=1, column=1, source=text)
        self.set_line(line)
        return line

    def clear(self) -> None:
        self._lines.clear()
        self._numbers.clear()
        self.version += 1

    # -- listing -------------------------------------------------------------------------
    def list(self, start: Optional[int] = None, end: Optional[int] = None) -> str:
        """Canonical text of the lines from ``start`` to ``end`` (inclusive), one per line."""
        lo = -1 if start is None else start
        hi = float("inf") if end is None else end
        return "\n".join(ast.format_line(self._lines[n]) for n in self._numbers
                         if lo <= n <= hi)

    def text(self) -> str:
        """The whole program as file text (canonical lines, trailing newline)."""
        body = self.list()
        return body + "\n" if body else ""

    # -- renumbering ---------------------------------------------------------------------
    def references(self) -> list:
        """``(line_number, target)`` for every GOTO/GOSUB/THEN/ON ERROR GOTO/RESUME target
        in the program."""
        out = []
        for ln in self.lines:
            for s in _walk(ln.stmts):
                t = _target(s)
                if t is not None:
                    out.append((ln.number, t))
        return out

    def renum(self, start: int = 10, step: int = 10) -> dict:
        """Renumber every line ``start, start+step, ...`` and rewrite GOTO, GOSUB, THEN,
        ELSE, ON ERROR GOTO and RESUME targets. A target that names no line is left as it is.

        Returns the map old number → new number.
        """
        if start < 0 or step <= 0:
            raise InputError("RENUM needs a start >= 0 and a step > 0")
        if self._numbers and start + step * (len(self._numbers) - 1) > MAX_LINE_NUMBER:
            raise InputError(f"RENUM {start}, {step} would pass line {MAX_LINE_NUMBER}")
        mapping = {old: start + k * step for k, old in enumerate(self._numbers)}
        new_lines = [dataclasses.replace(ln, number=mapping[ln.number],
                                         stmts=_retarget(ln.stmts, mapping))
                     for ln in self.lines]
        self._lines = {ln.number: ln for ln in new_lines}
        self._numbers = sorted(self._lines)
        self.version += 1
        return mapping


def _walk(stmts):
    for s in stmts:
        yield s
        if isinstance(s, ast.If):
            yield from _walk(s.body + s.orelse)


def _target(s) -> Optional[int]:
    """The line a statement names: GOTO, GOSUB, THEN, ON ERROR GOTO (not 0), RESUME n."""
    if isinstance(s, (ast.Goto, ast.Gosub, ast.If)):
        return s.target
    if isinstance(s, ast.OnError):
        return s.target or None
    if isinstance(s, ast.Resume):
        return s.target
    return None


def _retarget(stmts: tuple, mapping: dict) -> tuple:
    out = []
    for s in stmts:
        if isinstance(s, (ast.Goto, ast.Gosub)) or (isinstance(s, ast.OnError) and s.target):
            s = dataclasses.replace(s, target=mapping.get(s.target, s.target))
        elif isinstance(s, ast.Resume) and s.target is not None:
            s = dataclasses.replace(s, target=mapping.get(s.target, s.target))
        elif isinstance(s, ast.If):
            if s.target is not None:
                s = dataclasses.replace(s, target=mapping.get(s.target, s.target))
            s = dataclasses.replace(s, body=_retarget(s.body, mapping),
                                    orelse=_retarget(s.orelse, mapping))
        out.append(s)
    return tuple(out)
