"""Program errors: syntax errors (compiler style) and runtime errors (BASIC style).

Both are :class:`robolang.errors.ProgramError` subclasses and carry

``file``      the file name (``"<input>"`` for typed lines),
``line``      the 1-based line in that file (or None),
``column``    the 1-based column (or None),
``lineno``    the program line number (``30`` in ``30 JPOS ...``; None for immediate lines),
``text``      the formatted message, which is also ``str(error)``.

Syntax errors read ``file:line:column: syntax error: message``, then the source line, a
caret under the column and an optional ``hint:`` line. Runtime errors read
``?CODE IN 30: detail`` (``?CODE: detail`` for an immediate statement), followed by the
line's text. The codes are listed in :data:`RUNTIME_CODES` and in docs/language.md.
"""

from __future__ import annotations

from typing import Optional

from ..errors import ProgramError

#: every runtime error code the interpreter uses, with its meaning (docs/language.md)
RUNTIME_CODES = {
    "DIVISION BY ZERO": "a division (or 0 ^ negative) by zero",
    "OVERFLOW": "a result too large to represent",
    "ILLEGAL QUANTITY": "a value outside a function's or statement's domain "
                        "(SQR(-1), a negative time, STEP 0, ...)",
    "TYPE MISMATCH": "a string where a number belongs or the other way round",
    "UNDEFINED VARIABLE": "a variable read before anything was assigned to it",
    "UNDEFINED LINE": "GOTO, GOSUB, THEN or RUN to a line that does not exist",
    "RETURN WITHOUT GOSUB": "RETURN with no GOSUB to return to",
    "NEXT WITHOUT FOR": "NEXT with no matching FOR loop running",
    "FOR WITHOUT NEXT": "a FOR loop that runs zero times has no NEXT to skip to",
    "GOSUB TOO DEEP": "more than MAX_GOSUB nested GOSUBs (runaway recursion)",
    "VIA MISMATCH": "JVIA points followed by a motion other than JPOS/JANG/HOME, or CVIA "
                    "points by a motion other than CPOS",
    "PENDING VIA": "via points not consumed by a JPOS/CPOS when the generator is shut "
                   "down, the gripper or WAIT acts, or the program ends",
    "OUT OF REACH": "a target outside the robot's workspace",
    "LIMIT": "a motion that would pass a joint limit",
    "TOO FAST": "a motion whose speed, acceleration or torque exceeds the robot's "
                "limits (the message gives the shortest time that passes)",
    "TIME TOO SHORT": "a segment shorter than its blends need (2·TACC); the message gives "
                      "the least time for this TACC",
    "SINGULAR": "a Cartesian motion through a singular configuration",
    "MOTION REFUSED": "another refusal by the motion checks",
    "SERVER UNAVAILABLE": "the compute server could not be reached",
    "SERVER ERROR": "the compute server sent a malformed answer",
    "MACHINE ERROR": "any other error reported by the controller",
    "TOO MANY STEPS": "the step bound was reached (an endless loop?)",
    "CAN'T CONTINUE": "CONT with nothing to continue (never stopped, ended, or edited)",
    "SUBSCRIPT OUT OF RANGE": "an array subscript outside 0..N of DIM A(N), or not whole",
    "REDIM'D ARRAY": "DIM of an array that was dimensioned before",
    "RESUME WITHOUT ERROR": "RESUME outside an ON ERROR handler",
    "TIMEOUT": "WAITDI's time ran out before the input had its value",
    "COLLISION": "a motion during which a link touches an obstacle, the floor or another "
                 "link, or comes closer than the CLEARANCE; or JPOS ... AVOID found no "
                 "collision-free path (start or goal in collision, no path within the "
                 "planning budget)",
    "ZONE OVERLAP": "the ZONEs of two neighbouring via points (or a via's zone and the "
                    "motion's start or stop) do not fit in the segment between them",
    "NO PLANNER": "JPOS ... AVOID where no planner is installed (OMPL, the scene extra)",
}

#: ERR, the number of each runtime error code an ON ERROR handler sees (docs/language.md);
#: the language's own follow classic BASIC's numbers, the robot's start at 100
ERROR_NUMBERS = {
    "NEXT WITHOUT FOR": 1, "RETURN WITHOUT GOSUB": 3, "ILLEGAL QUANTITY": 5,
    "OVERFLOW": 6, "UNDEFINED LINE": 8, "SUBSCRIPT OUT OF RANGE": 9, "REDIM'D ARRAY": 10,
    "DIVISION BY ZERO": 11, "TYPE MISMATCH": 13, "CAN'T CONTINUE": 17,
    "RESUME WITHOUT ERROR": 20, "FOR WITHOUT NEXT": 26, "UNDEFINED VARIABLE": 27,
    "GOSUB TOO DEEP": 28, "TOO MANY STEPS": 29,
    "VIA MISMATCH": 100, "PENDING VIA": 101, "OUT OF REACH": 102, "LIMIT": 103,
    "TOO FAST": 104, "TIME TOO SHORT": 105, "SINGULAR": 106, "MOTION REFUSED": 107,
    "SERVER UNAVAILABLE": 108, "SERVER ERROR": 109, "MACHINE ERROR": 110, "TIMEOUT": 111,
    "COLLISION": 112, "ZONE OVERLAP": 113, "NO PLANNER": 114,
}

#: codes an ON ERROR handler never sees: they end the run
UNTRAPPABLE = frozenset({"TOO MANY STEPS", "CAN'T CONTINUE"})


#: longest source text a message shows (a longer line is cut around the column)
MAX_SHOWN_SOURCE = 120


def _window(text: str, column: Optional[int]) -> tuple:
    """``(shown text, caret column)``: ``text`` cut to about :data:`MAX_SHOWN_SOURCE`
    characters around ``column`` (1-based), with ``...`` where it was cut."""
    if len(text) <= MAX_SHOWN_SOURCE:
        return text, (max(column, 1) if column is not None else None)
    col = max(column, 1) if column is not None else 1
    start = max(0, min(col - 1 - MAX_SHOWN_SOURCE // 2, len(text) - MAX_SHOWN_SOURCE))
    end = start + MAX_SHOWN_SOURCE
    head = "..." if start > 0 else ""
    tail = "..." if end < len(text) else ""
    caret = col - start + len(head) if column is not None else None
    return head + text[start:end] + tail, caret


def shorten(text: str) -> str:
    """``text`` cut to :data:`MAX_SHOWN_SOURCE` characters (``...`` at the end)."""
    return text if len(text) <= MAX_SHOWN_SOURCE else text[:MAX_SHOWN_SOURCE] + "..."


class ProgramSyntaxError(ProgramError):
    """A syntax error in one line, formatted like a compiler message."""

    def __init__(self, message: str, *, file: str = "<input>", line: Optional[int] = None,
                 column: Optional[int] = None, source: str = "", hint: Optional[str] = None,
                 lineno: Optional[int] = None):
        self.message = message
        self.file = file
        self.line = line
        self.column = column
        self.source = source
        self.hint = hint
        self.lineno = lineno
        self.text = format_syntax_error(message, file=file, line=line, column=column,
                                        source=source, hint=hint)
        super().__init__(self.text)

    def __str__(self) -> str:
        return self.text


#: syntax errors shown in full in one message (all are kept in ``errors``)
MAX_SHOWN = 20


class ProgramSyntaxErrors(ProgramError):
    """Several syntax errors in one file (``errors``); the attributes are the first's."""

    def __init__(self, errors: list):
        self.errors = list(errors)
        first = self.errors[0]
        self.file, self.line, self.column = first.file, first.line, first.column
        self.lineno = first.lineno
        shown = self.errors[:MAX_SHOWN]
        self.text = "\n".join(e.text for e in shown)
        if len(self.errors) > MAX_SHOWN:
            self.text += f"\n... and {len(self.errors) - MAX_SHOWN} more"
        if len(self.errors) > 1:
            self.text += f"\n{len(self.errors)} syntax errors"
        super().__init__(self.text)

    def __str__(self) -> str:
        return self.text


class ProgramRuntimeError(ProgramError):
    """A runtime error at a program line: ``?OUT OF REACH IN 30: ...``.

    ``code`` is a key of :data:`RUNTIME_CODES`, ``detail`` the explanation and
    ``cause`` the machine's error when the machine raised one (its attributes, such as
    ``MotionRefused.joint``/``value``/``limit``/``min_time``, stay available).
    """

    def __init__(self, code: str, detail: str = "", *, lineno: Optional[int] = None,
                 file: str = "<input>", line: Optional[int] = None,
                 column: Optional[int] = None, source: str = "", cause=None):
        self.code = code
        self.detail = detail
        self.lineno = lineno
        self.file = file
        self.line = line
        self.column = column
        self.source = source
        self.cause = cause
        #: further occurrences of this problem (same code, line and statement) that a
        #: check run counted instead of listing (see :meth:`summary`)
        self.repeats = 0
        #: check mode, exploring: the conditions of the path it was found on
        #: (``("DIN(1) = 0 at line 40",)``; docs/language.md, *Check mode*)
        self.when = ()
        head = f"?{code}" + (f" IN {lineno}" if lineno is not None else "")
        self.headline = head + (f": {detail}" if detail else "")
        self.text = self.headline + (f"\n    {shorten(source)}" if source else "")
        super().__init__(self.text)

    def __str__(self) -> str:
        return self.text

    # the refusal's structured fields, when the machine refused a motion (else None)
    @property
    def kind(self):
        """The :class:`~robolang.errors.RefusalKind` of a refused motion, else None."""
        return getattr(self.cause, "kind", None)

    @property
    def joint(self):
        return getattr(self.cause, "joint", None)

    @property
    def amount(self):
        """The offending value of a refused motion (Python API units), else None."""
        return getattr(self.cause, "value", None)

    @property
    def limit(self):
        return getattr(self.cause, "limit", None)

    def path_headline(self) -> str:
        """The headline with the conditions of the path it was found on, if any:
        ``?OUT OF REACH IN 70 (when DIN(1) = 0 at line 40): ...``."""
        if not self.when:
            return self.headline
        from .explore import format_when
        head = f"?{self.code}" + (f" IN {self.lineno}" if self.lineno is not None else "")
        head += f" (when {format_when(self.when)})"
        return head + (f": {self.detail}" if self.detail else "")

    def summary(self) -> str:
        """The message with the path's conditions (:meth:`path_headline`) and the number
        of repeats: ``?OUT OF REACH IN 40: ... (and 65,984 more times)`` and the line
        (``str(error)`` when there were neither)."""
        if not self.repeats and not self.when:
            return self.text
        text = self.path_headline()
        if self.repeats:
            times = "time" if self.repeats == 1 else "times"
            text += f" (and {self.repeats:,} more {times})"
        return text + (f"\n    {shorten(self.source)}" if self.source else "")


def format_syntax_error(message: str, *, file: str, line: Optional[int],
                        column: Optional[int], source: str, hint: Optional[str]) -> str:
    """``file:line:column: syntax error: message`` + source line + caret (+ hint)."""
    where = file
    if line is not None:
        where += f":{line}"
        if column is not None:
            where += f":{column}"
    out = [f"{where}: syntax error: {message}"]
    if source:
        shown, caret = _window(source.expandtabs(1).rstrip("\n"), column)
        out.append("    " + shown)
        if caret is not None:
            out.append("    " + " " * (caret - 1) + "^")
    if hint:
        out.append(f"hint: {hint}")
    return "\n".join(out)
