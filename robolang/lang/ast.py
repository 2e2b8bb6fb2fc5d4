"""The abstract syntax tree of robolang programs, and its canonical formatting.

Every node is a frozen dataclass. Source positions (``col``, the 1-based column in the
physical line) do not take part in equality, so ``parse(format(x)) == x`` is a meaningful
property. :func:`format_line` gives the canonical text of a line (upper-case keywords and
names, one space between arguments, numbers as the user wrote them), which the REPL's
LIST prints and which reparses to the same tree.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional, Union

# ---------------------------------------------------------------------------------------
# expressions


@dataclass(frozen=True)
class Num:
    """A number literal; ``text`` is the literal as written (``0.00`` stays ``0.00``)."""

    value: float
    text: str
    col: int = field(default=0, compare=False)


@dataclass(frozen=True)
class Str:
    """A string literal (value without the quotes, ``""`` already undoubled)."""

    value: str
    col: int = field(default=0, compare=False)


@dataclass(frozen=True)
class Var:
    """A variable; names are upper case; a trailing ``$`` marks a string variable."""

    name: str
    col: int = field(default=0, compare=False)


@dataclass(frozen=True)
class UnOp:
    """``-x``, ``+x`` or ``NOT x``."""

    op: str
    operand: "Expr"
    col: int = field(default=0, compare=False)


@dataclass(frozen=True)
class BinOp:
    """A binary operation; ``op`` is one of ``+ - * / ^ = <> < > <= >= AND OR``."""

    op: str
    left: "Expr"
    right: "Expr"
    col: int = field(default=0, compare=False)


@dataclass(frozen=True)
class Call:
    """A built-in function call such as ``SIN(30)``."""

    name: str
    args: tuple
    col: int = field(default=0, compare=False)


@dataclass(frozen=True)
class Paren:
    """Parentheses as written (kept so that LIST shows the user's expression)."""

    expr: "Expr"
    col: int = field(default=0, compare=False)


@dataclass(frozen=True)
class Index:
    """An array element ``A(i)`` (one subscript, 0..N after ``DIM A(N)``)."""

    name: str
    index: "Expr"
    col: int = field(default=0, compare=False)


@dataclass(frozen=True)
class Field:
    """A component of a position: ``P1.X`` ... ``P1.T5``, ``J1.Q1`` ... ``J1.Q5``;
    ``base`` is a :class:`Var` or an :class:`Index`."""

    base: "Expr"
    name: str
    col: int = field(default=0, compare=False)


@dataclass(frozen=True)
class HereValue:
    """``HERE`` (the Cartesian position) or ``JHERE`` (the joint angles) as a value."""

    joints: bool = False
    col: int = field(default=0, compare=False)


Expr = Union[Num, Str, Var, UnOp, BinOp, Call, Paren, Index, Field, HereValue]

# ---------------------------------------------------------------------------------------
# statements


@dataclass(frozen=True)
class Let:
    """``[LET] name = expr``; ``index`` for ``A(i) = expr``, ``part`` for a component
    (``P1.Y = 150``, ``P(2).Z = 0``)."""

    name: str
    expr: Expr
    let: bool = field(default=False, compare=False)
    col: int = field(default=0, compare=False)
    index: Optional[Expr] = None
    part: Optional[str] = None


@dataclass(frozen=True)
class Print:
    """``PRINT item {sep item}``; ``items`` alternate expressions and ``';'``/``','``."""

    items: tuple
    col: int = field(default=0, compare=False)


@dataclass(frozen=True)
class Goto:
    target: int
    col: int = field(default=0, compare=False)


@dataclass(frozen=True)
class Gosub:
    target: int
    col: int = field(default=0, compare=False)


@dataclass(frozen=True)
class If:
    """``IF cond THEN n`` / ``IF cond GOTO n`` (``target``) or ``IF cond THEN stmts``,
    each with an optional ``ELSE stmts`` (``orelse``; ``ELSE n`` is ``(Goto(n),)``).

    With neither a target nor a body it is the head of a block IF (``IF cond THEN`` at the
    end of its line; ``ELSE`` and ``ENDIF`` follow on later lines).
    """

    cond: Expr
    target: Optional[int] = None
    body: tuple = ()
    col: int = field(default=0, compare=False)
    orelse: tuple = ()

    @property
    def block(self) -> bool:
        return self.target is None and not self.body


@dataclass(frozen=True)
class For:
    name: str
    start: Expr
    end: Expr
    step: Optional[Expr] = None
    col: int = field(default=0, compare=False)


@dataclass(frozen=True)
class Next:
    names: tuple = ()
    col: int = field(default=0, compare=False)


@dataclass(frozen=True)
class Rem:
    """``REM text`` (``text`` is everything after REM, as written)."""

    text: str
    col: int = field(default=0, compare=False)


@dataclass(frozen=True)
class While:
    """``WHILE cond`` (the loop runs to the matching ``WEND``)."""

    cond: Expr
    col: int = field(default=0, compare=False)


@dataclass(frozen=True)
class Dim:
    """``DIM A(10) {, B(5)}``: ``items`` are ``(name, size expression)`` pairs."""

    items: tuple
    col: int = field(default=0, compare=False)


@dataclass(frozen=True)
class OnError:
    """``ON ERROR GOTO n``; ``ON ERROR GOTO 0`` (``target == 0``) turns trapping off."""

    target: int
    col: int = field(default=0, compare=False)


@dataclass(frozen=True)
class Resume:
    """``RESUME`` (``how == ""``: the failed statement again), ``RESUME NEXT`` (the one
    after it) or ``RESUME n`` (``target``)."""

    how: str = ""
    target: Optional[int] = None
    col: int = field(default=0, compare=False)


@dataclass(frozen=True)
class Simple:
    """A statement without arguments: RETURN END STOP IPRETRAJ QPRETRAJ, and the block
    words ELSE ENDIF WEND."""

    op: str
    col: int = field(default=0, compare=False)


@dataclass(frozen=True)
class RobotStmt:
    """``ROBOT "NAME"``: the robot the program drives (before its first motion;
    docs/language.md, *Robots*)."""

    name: str
    col: int = field(default=0, compare=False)


@dataclass(frozen=True)
class Motion:
    """A statement with arguments: JPOS JVIA CPOS CVIA CCIRC JANG HOME TACC WAIT SPEED
    (the target arguments may be positions: ``JPOS P1 2``)."""

    op: str
    args: tuple
    col: int = field(default=0, compare=False)


@dataclass(frozen=True)
class SceneStmt:
    """A statement of the cell: BOX CYLINDER SPHERE (a name, then numbers), REMOVE (a
    name), CLEARANCE (a number), FLOOR (``on``); ``name`` is kept as written."""

    op: str
    name: str = ""
    args: tuple = ()
    on: bool = True
    col: int = field(default=0, compare=False)


@dataclass(frozen=True)
class Avoid:
    """``JPOS target [t] AVOID``: the motion, planned round the obstacles."""

    motion: "Motion"
    col: int = field(default=0, compare=False)

    @property
    def op(self) -> str:
        return self.motion.op

    @property
    def args(self) -> tuple:
        return self.motion.args


@dataclass(frozen=True)
class Grip:
    closed: bool
    col: int = field(default=0, compare=False)


@dataclass(frozen=True)
class Here:
    names: tuple
    col: int = field(default=0, compare=False)


Stmt = Union[Let, Print, Goto, Gosub, If, For, Next, Rem, Simple, Motion, Grip, Here, While,
             Dim, OnError, Resume, SceneStmt, Avoid]


@dataclass(frozen=True)
class Line:
    """One program line. ``number`` is None for an immediate (unnumbered) line.

    ``file_line`` is the 1-based line in the source file and ``source`` its text; both
    are for messages only and take no part in equality.
    """

    number: Optional[int]
    stmts: tuple
    comment: Optional[str] = None
    source: str = field(default="", compare=False)
    file_line: int = field(default=0, compare=False)


# ---------------------------------------------------------------------------------------
# canonical formatting

#: binding strength of binary operators (higher binds tighter)
PRECEDENCE = {"OR": 1, "AND": 2, "=": 4, "<>": 4, "<": 4, ">": 4, "<=": 4, ">=": 4,
              "+": 5, "-": 5, "*": 6, "/": 6, "^": 8}


def format_expr(e: Expr) -> str:
    """Canonical text of an expression.

    Parentheses appear where the user wrote them (``Paren``); trees built in Python
    without them get parentheses where precedence needs them, so the text always
    reparses to an equivalent tree.
    """
    if isinstance(e, Num):
        return e.text
    if isinstance(e, Str):
        return '"' + e.value.replace('"', '""') + '"'
    if isinstance(e, Var):
        return e.name
    if isinstance(e, Paren):
        return "(" + format_expr(e.expr) + ")"
    if isinstance(e, Call):
        return e.name + "(" + ", ".join(format_expr(a) for a in e.args) + ")"
    if isinstance(e, Index):
        return f"{e.name}({format_expr(e.index)})"
    if isinstance(e, Field):
        return f"{format_expr(e.base)}.{e.name}"
    if isinstance(e, HereValue):
        return "JHERE" if e.joints else "HERE"
    if isinstance(e, UnOp):
        inner = format_expr(e.operand)
        if e.op == "NOT":
            if isinstance(e.operand, BinOp) and PRECEDENCE[e.operand.op] < 3:
                inner = "(" + inner + ")"
            return "NOT " + inner
        if isinstance(e.operand, BinOp) and PRECEDENCE[e.operand.op] < 8:
            inner = "(" + inner + ")"
        return e.op + inner
    if isinstance(e, BinOp):
        p = PRECEDENCE[e.op]
        left, right = format_expr(e.left), format_expr(e.right)
        lp = _prec(e.left)
        rp = _prec(e.right)
        if e.op == "^":  # right associative; the left operand must be an atom
            if lp is not None or isinstance(e.left, UnOp):
                left = "(" + left + ")"
            if rp is not None and rp < p:
                right = "(" + right + ")"
        else:
            if lp is not None and lp < p:
                left = "(" + left + ")"
            if (rp is not None and rp <= p) or (isinstance(e.right, UnOp)
                                                and e.right.op == "NOT" and p > 3):
                right = "(" + right + ")"
            if p == 4 and lp == 4:
                left = "(" + format_expr(e.left) + ")"
        return f"{left} {e.op} {right}"
    raise TypeError(f"not an expression: {e!r}")


def _prec(e) -> Optional[int]:
    if isinstance(e, BinOp):
        return PRECEDENCE[e.op]
    if isinstance(e, UnOp) and e.op == "NOT":
        return 3
    return None


def format_stmt(s: Stmt) -> str:
    """Canonical text of one statement."""
    if isinstance(s, Let):
        target = s.name if s.index is None else f"{s.name}({format_expr(s.index)})"
        if s.part is not None:
            target += "." + s.part
        return ("LET " if s.let else "") + f"{target} = {format_expr(s.expr)}"
    if isinstance(s, Print):
        out = "PRINT"
        for item in s.items:
            out += item if item in (";", ",") else " " + format_expr(item)
        return out
    if isinstance(s, Goto):
        return f"GOTO {s.target}"
    if isinstance(s, Gosub):
        return f"GOSUB {s.target}"
    if isinstance(s, If):
        head = f"IF {format_expr(s.cond)} THEN"
        if s.target is not None:
            head += f" {s.target}"
        elif s.body:
            head += " " + " : ".join(format_stmt(b) for b in s.body)
        if s.orelse:
            head += " ELSE " + " : ".join(format_stmt(b) for b in s.orelse)
        return head
    if isinstance(s, While):
        return f"WHILE {format_expr(s.cond)}"
    if isinstance(s, Dim):
        return "DIM " + ", ".join(f"{n}({format_expr(e)})" for n, e in s.items)
    if isinstance(s, OnError):
        return f"ON ERROR GOTO {s.target}"
    if isinstance(s, Resume):
        if s.target is not None:
            return f"RESUME {s.target}"
        return "RESUME NEXT" if s.how == "NEXT" else "RESUME"
    if isinstance(s, For):
        text = f"FOR {s.name} = {format_expr(s.start)} TO {format_expr(s.end)}"
        if s.step is not None:
            text += f" STEP {format_expr(s.step)}"
        return text
    if isinstance(s, Next):
        return "NEXT" + (" " + ", ".join(s.names) if s.names else "")
    if isinstance(s, Rem):
        return "REM" + s.text
    if isinstance(s, Simple):
        return s.op
    if isinstance(s, RobotStmt):
        return 'ROBOT "' + s.name.replace('"', '""') + '"'
    if isinstance(s, Motion):
        return " ".join([s.op] + [_format_arg(a) for a in s.args])
    if isinstance(s, Grip):
        return "GRIP CLOSE" if s.closed else "GRIP OPEN"
    if isinstance(s, SceneStmt):
        if s.op == "FLOOR":
            return "FLOOR ON" if s.on else "FLOOR OFF"
        return " ".join([s.op] + ([s.name] if s.name else []) + [_format_arg(x) for x in s.args])
    if isinstance(s, Avoid):
        return format_stmt(s.motion) + " AVOID"
    if isinstance(s, Here):
        return "HERE " + " ".join(s.names)
    raise TypeError(f"not a statement: {s!r}")


def _format_arg(e: Expr) -> str:
    # A space-separated argument must not begin with a binary-looking "- " or "+ ";
    # format_expr never writes a space after a sign, so "-5" stays a new argument.
    # A comparison or logical operator is not an argument expression: parenthesise it.
    text = format_expr(e)
    if isinstance(e, BinOp) and PRECEDENCE[e.op] < 5 or isinstance(e, UnOp) and e.op == "NOT":
        text = "(" + text + ")"
    return text


def format_line(line: Line) -> str:
    """Canonical text of a line: ``30 JPOS 794.20 4.76 718.94 5.97 -78.21 3.0``."""
    parts = []
    if line.number is not None:
        parts.append(str(line.number))
    if line.stmts:
        parts.append(" : ".join(format_stmt(s) for s in line.stmts))
    if line.comment is not None:
        parts.append(line.comment)
    return " ".join(parts)
