"""Block structure: block IF / ELSE / ENDIF and WHILE / WEND must pair up.

A program whose blocks do not balance is refused before anything runs (``parse`` of a
file, and the interpreter before RUN), with both lines named: the block word that does
not fit and the block it meets (docs/language.md, *Blocks*). Blocks nest; they pair in
line order, the way the program is written, whatever GOTOs do at run time.
"""

from __future__ import annotations

from typing import Iterable, Optional

from . import ast
from .errors import ProgramSyntaxError

#: the word that closes each block
CLOSER = {"IF": "ENDIF", "WHILE": "WEND"}


def opener(s) -> Optional[str]:
    """``"IF"`` for a block IF head, ``"WHILE"`` for WHILE, else None."""
    if isinstance(s, ast.While):
        return "WHILE"
    if isinstance(s, ast.If) and s.block:
        return "IF"
    return None


def closer(s) -> Optional[str]:
    """``"ELSE"``, ``"ENDIF"`` or ``"WEND"`` for those statements, else None."""
    if isinstance(s, ast.Simple) and s.op in ("ELSE", "ENDIF", "WEND"):
        return s.op
    return None


def _where(line: ast.Line) -> str:
    return f"line {line.number}" if line.number is not None else "this line"


def check_blocks(lines: Iterable[ast.Line], file: str = "<input>") -> None:
    """Raise :class:`ProgramSyntaxError` at the first block word that does not pair up.

    Parameters
    ----------
    lines : iterable of ast.Line
        The program's lines in line-number order (or one immediate line).
    file : str
        For the message.
    """
    stack: list = []   # [kind, line, stmt, else_line or None]
    last = None
    for line in lines:
        last = line
        for s in line.stmts:
            kind = opener(s)
            if kind is not None:
                stack.append([kind, line, s, None])
                continue
            word = closer(s)
            if word is None:
                continue
            here = _where(line)
            if not stack:
                what = "IF ... THEN block" if word in ("ELSE", "ENDIF") else "WHILE"
                _refuse(f"{word} in {here} has no open {what}" +
                        (" to close" if word != "ELSE" else ""), line, s, file)
            top = stack[-1]
            kind, at = top[0], _where(top[1])
            if word == "ELSE":
                if kind != "IF":
                    _refuse(f"ELSE in {here} is inside the WHILE of {at}; end the loop with "
                            f"WEND first", line, s, file)
                if top[3] is not None:
                    _refuse(f"a second ELSE in {here} for the IF of {at} (its ELSE is in "
                            f"{_where(top[3])})", line, s, file)
                top[3] = line
                continue
            if word != CLOSER[kind]:
                _refuse(f"{word} in {here} does not close the {kind} of {at}; end that "
                        f"block with {CLOSER[kind]} first", line, s, file)
            stack.pop()
    if stack:
        kind, line, s, _ = stack[-1]
        end = (f"the program ends at {_where(last)}" if last is not None and last is not line
               else "nothing follows it")
        _refuse(f"the {kind} of {_where(line)} has no {CLOSER[kind]} ({end})", line, s, file)


def _refuse(message: str, line: ast.Line, s, file: str) -> None:
    raise ProgramSyntaxError(message, file=file, line=line.file_line or None,
                             column=getattr(s, "col", None) or None,
                             source=line.source or ast.format_line(line), lineno=line.number,
                             hint="IF cond THEN ... [ELSE ...] ENDIF and WHILE cond ... WEND "
                                  "pair up in line order; blocks nest")
