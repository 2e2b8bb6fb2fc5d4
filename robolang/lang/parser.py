"""Parsing robolang text: the lark grammar, the argument-sign post-lexer, the AST builder.

Public functions:

* :func:`parse_line` — one physical line → :class:`~robolang.lang.ast.Line`;
* :func:`parse` — a whole file → :class:`~robolang.lang.program.Program` (numbering,
  sorting, duplicate numbers; all syntax errors of the file are reported together);
* :func:`tokenize` — (kind, text, start, end) spans for syntax highlighting; never raises.

The grammar is ``robolang.lark`` beside this module (LALR(1), basic lexer).
"""

from __future__ import annotations

import difflib
import functools
import math
import re
import sys
from dataclasses import dataclass
from importlib import resources
from typing import Iterator, Optional

# lark imports the optional ``regex`` module whenever it is installed (≈ 9 ms of every
# start). The grammar uses neither its Unicode categories nor ``Lark(regex=True)``, and
# lark measures the terminals' widths with the standard library's parser either way, so
# the tables and the lexer are the same without it: the import is made to fail while
# lark loads, and allowed again afterwards (docs/performance.md, start-up).
_NO_REGEX = "regex" not in sys.modules and "lark" not in sys.modules
if _NO_REGEX:
    sys.modules["regex"] = None     # ``import regex`` raises ImportError
try:
    from lark import Lark, Token, Transformer, v_args
    from lark.exceptions import (UnexpectedCharacters, UnexpectedInput, UnexpectedToken,
                                 VisitError)
finally:
    if _NO_REGEX and "regex" in sys.modules and sys.modules["regex"] is None:
        del sys.modules["regex"]

from . import ast
from ..errors import ProgramError, RobolangError
from .errors import ProgramSyntaxError, ProgramSyntaxErrors
from .machine import DEFAULT_FORM, MOTION_OPS, MOTIONS, SETTINGS, RobotForm

#: statements whose arguments may be separated by white space (the argument-sign rule)
ARG_STATEMENTS = frozenset({"MOTION", "HOME", "TACC", "ZONE", "WAIT", "SPEED", "APPRO", "DEPART",
                            "DOUT", "WAITDI", "BASE", "TOOL", "BOX", "CYLINDER", "SPHERE",
                            "CLEARANCE"})

#: argument signatures: op -> (names shown in messages, allowed counts when every
#: argument is a number); from the one table of motion statements
SIGNATURES = {**{op: (f.names, f.counts) for op, f in MOTIONS.items()}, **SETTINGS}

KEYWORDS = ("IF THEN GOTO GOSUB RETURN FOR TO STEP NEXT END STOP LET PRINT REM IPRETRAJ "
            "QPRETRAJ HOME TACC WAIT GRIP OPEN CLOSE HERE AND OR NOT JPOS JVIA CPOS CVIA "
            "CCIRC JANG ELSE ENDIF WHILE WEND DIM ON ERROR RESUME SPEED APPRO DEPART DOUT WAITDI BASE TOOL JHERE "
            "BOX CYLINDER SPHERE REMOVE CLEARANCE FLOOR OFF AVOID ROBOT ZONE").split()
FUNCTIONS = "SIN COS TAN ATN ATN2 SQR ABS INT SGN EXP LOG POS OFFSET RELTOOL DIN".split()
STATEMENT_WORDS = [k for k in KEYWORDS if k not in ("THEN", "TO", "STEP", "OPEN", "CLOSE",
                                                    "AND", "OR", "NOT", "ERROR", "JHERE",
                                                    "OFF", "AVOID")]
#: the statements of the cell (suggested for an unknown word only when it is close)
_SCENE_WORDS = frozenset({"BOX", "CYLINDER", "SPHERE", "REMOVE", "CLEARANCE", "FLOOR"})
#: functions that give a position (the others give numbers)
POSITION_FUNCTIONS = frozenset({"POS", "OFFSET", "RELTOOL"})
#: number of arguments of each function
FUNCTION_ARITY = {**{f: 1 for f in FUNCTIONS}, "ATN2": 2, "POS": 5, "OFFSET": 4,
                  "RELTOOL": 4}
#: variables the interpreter sets (ON ERROR): they are read, never assigned
READ_ONLY = frozenset({"ERR", "ERL"})
#: the block statements: opener -> its closers (docs/language.md, *Blocks*)
BLOCK_WORDS = frozenset({"ELSE", "ENDIF", "WEND"})

MAX_LINE_NUMBER = 65535
#: longest line the parser reads (characters); longer lines are refused before parsing
MAX_LINE_LENGTH = 10_000
#: deepest nesting of an expression or of IF ... THEN IF ...: every parenthesis, sign,
#: NOT, function call, operator of a chain (1+1+1 is two levels) and nested IF is a level
MAX_DEPTH = 200


class ArgSigns:
    """Post-lexer for the argument-sign rule.

    Inside the argument list of a motion statement (JPOS JVIA CPOS CVIA CCIRC JANG HOME
    TACC WAIT), outside parentheses, a ``-`` or ``+`` with white space before it and
    none after it becomes ``ARGMINUS``/``ARGPLUS``: a sign that starts a new argument.
    So ``JPOS 800 -5 ...`` is two values, ``800 - 5`` and ``800-5`` are one.
    """

    always_accept = ()

    def process(self, stream: Iterator[Token]) -> Iterator[Token]:
        mode = False
        depth = 0
        prev = None
        it = iter(stream)
        tok = next(it, None)
        while tok is not None:
            nxt = next(it, None)
            t = tok.type
            if t in ARG_STATEMENTS:
                mode, depth = True, 0
            elif t in ("COLON", "THEN"):
                mode = False
            elif t == "LPAR":
                depth += 1
                if (prev is not None and prev.type == "NAME"
                        and prev.end_pos == tok.start_pos):
                    tok = Token.new_borrow_pos("SUBLPAR", tok.value, tok)
            elif t == "RPAR":
                depth -= 1
            elif (t in ("MINUS", "PLUS") and mode and depth == 0 and prev is not None
                  and prev.end_pos < tok.start_pos and nxt is not None
                  and nxt.start_pos == tok.end_pos):
                tok = Token.new_borrow_pos("ARG" + t, tok.value, tok)
            yield tok
            prev = tok
            tok = nxt


#: Lark options of the robolang grammar (LALR(1), basic lexer).
_LARK_OPTIONS = dict(parser="lalr", lexer="basic", maybe_placeholders=True,
                     propagate_positions=False)


@functools.lru_cache(maxsize=1)
def _lark() -> Lark:
    grammar = resources.files(__package__).joinpath("robolang.lark").read_text("utf-8")
    return build_lark(grammar, grammar_cache_dir())


def grammar_cache_dir():
    """Where the analysed grammar is kept between runs (:mod:`robolang.dirs`)."""
    from ..dirs import grammar_cache_dir as directory
    return directory()


def build_lark(grammar: str, cache_dir=None) -> Lark:
    """The LALR parser of ``grammar``, analysed once and then loaded from ``cache_dir``.

    Building the LALR tables takes tens of milliseconds on every start; the analysed
    parser is saved (``Lark.save``) to ``cache_dir/robolang-<sha256>.lark``, the digest
    taken over the grammar text, the options and the lark and Python versions, so any
    change of the grammar picks a new file (docs/performance.md, start-up). The file is
    written atomically (:func:`robolang.atomic.atomic_write`); an unreadable one is
    rebuilt; a cache directory that cannot be written is left alone. The transformer
    (:class:`_Build`, run inside the LALR parser: no parse tree is built) and the
    post-lexer are stored by reference to their classes, so code changes to them need
    no new file.
    """
    if cache_dir is not None:
        import hashlib
        import sys
        from pathlib import Path

        import lark
        key = "\0".join([grammar, repr(sorted(_LARK_OPTIONS.items())), lark.__version__,
                         sys.version.split()[0]])
        path = Path(cache_dir) / f"robolang-{hashlib.sha256(key.encode()).hexdigest()[:32]}.lark"
        try:
            with open(path, "rb") as fh:
                parser = Lark.load(fh)
            if isinstance(parser.options.transformer, _Build):
                return parser
        except FileNotFoundError:
            pass
        except Exception:  # a torn or foreign file: build again and replace it
            pass
    parser = Lark(grammar, postlex=ArgSigns(), transformer=_Build(), **_LARK_OPTIONS)
    if cache_dir is not None:
        from ..atomic import atomic_write
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            atomic_write(path, parser.save)
        except OSError:
            pass
    return parser


def _num(tok: Token) -> ast.Num:
    value = float(tok.value)
    if value == math.inf:  # beyond the largest double, sys.float_info.max
        raise _TokenError(tok, "number too large: the largest is 1.8e308")
    return ast.Num(value, tok.value, col=tok.column)


@v_args(inline=True)
class _Build(Transformer):
    """lark tree → AST (positions: the column of the first token)."""

    def number(self, tok):
        return _num(tok)

    def string(self, tok):
        return ast.Str(tok.value[1:-1].replace('""', '"'), col=tok.column)

    def var(self, tok):
        return ast.Var(tok.value.upper(), col=tok.column)

    def index(self, name, lpar, e, rpar):
        return ast.Index(name.value.upper(), e, col=name.column)

    def field(self, *items):
        name, tail = items[0], items[-1]
        base = (ast.Var(name.value.upper(), col=name.column) if len(items) == 2 else
                ast.Index(name.value.upper(), items[2], col=name.column))
        before = items[-2]
        if before.end_pos != tail.start_pos:
            raise _TokenError(tail, f"write the component right after the name, "
                                    f"with no space: {ast.format_expr(base)}{tail.value.upper()}")
        return ast.Field(base, tail.value[1:].upper(), col=name.column)

    def here_value(self, kw):
        return ast.HereValue(kw.type == "JHERE", col=kw.column)

    def paren(self, lpar, e, rpar):
        return ast.Paren(e, col=lpar.column)

    def call(self, name, lpar, *rest):
        args = tuple(a for a in rest if not isinstance(a, Token))
        return ast.Call(name.value.upper(), args, col=name.column)

    def unop(self, op, operand):
        sign = op.value.upper()
        return ast.UnOp(sign, operand, col=op.column)

    def binop(self, left, op, right):
        return ast.BinOp(op.value.upper(), left, right, col=_col(left))

    # statements -------------------------------------------------------------------
    def let_stmt(self, let, target, eq, e):
        col = let.column if let is not None else _col(target) if not isinstance(
            target, Token) else target.column
        if isinstance(target, Token):
            return ast.Let(target.value.upper(), e, let=let is not None, col=col)
        if isinstance(target, ast.Index):
            return ast.Let(target.name, e, let=let is not None, col=col, index=target.index)
        base = target.base
        return ast.Let(base.name, e, let=let is not None, col=col, part=target.name,
                       index=base.index if isinstance(base, ast.Index) else None)

    def print_stmt(self, kw, items):
        return ast.Print(items, col=kw.column)

    def print_items(self, *items):
        out = []
        for it in items:
            if it is None:
                continue
            out.append(it.value if isinstance(it, Token) else it)
        return tuple(out)

    def goto_stmt(self, kw, n):
        return ast.Goto(_line_ref(n), col=kw.column)

    def gosub_stmt(self, kw, n):
        return ast.Gosub(_line_ref(n), col=kw.column)

    def return_stmt(self, kw):
        return ast.Simple("RETURN", col=kw.column)

    def end_stmt(self, kw):
        return ast.Simple("END", col=kw.column)

    def stop_stmt(self, kw):
        return ast.Simple("STOP", col=kw.column)

    def ipretraj_stmt(self, kw):
        return ast.Simple("IPRETRAJ", col=kw.column)

    def qpretraj_stmt(self, kw):
        return ast.Simple("QPRETRAJ", col=kw.column)

    def rem_stmt(self, tok):
        return ast.Rem(tok.value[3:], col=tok.column)

    def for_stmt(self, kw, name, eq, start, to, end, step_kw, step):
        return ast.For(name.value.upper(), start, end, step, col=kw.column)

    def next_stmt(self, kw, *names):
        return ast.Next(tuple(n.value.upper() for n in names
                              if n is not None and n.type == "NAME"), col=kw.column)

    def if_goto(self, kw, cond, then, n, else_kw, orelse):
        return ast.If(cond, target=_line_ref(n), col=kw.column, orelse=orelse or ())

    def if_then(self, kw, cond, then, body, else_kw, orelse):
        return ast.If(cond, body=body, col=kw.column, orelse=orelse or ())

    def if_block(self, kw, cond, then):
        return ast.If(cond, col=kw.column)

    def branch(self, stmts):
        return stmts

    def else_goto(self, n):
        return (ast.Goto(_line_ref(n), col=n.column),)

    def else_stmt(self, kw):
        return ast.Simple("ELSE", col=kw.column)

    def endif_stmt(self, kw):
        return ast.Simple("ENDIF", col=kw.column)

    def wend_stmt(self, kw):
        return ast.Simple("WEND", col=kw.column)

    def while_stmt(self, kw, cond):
        return ast.While(cond, col=kw.column)

    def dim_item(self, name, lpar, e, rpar):
        return (name.value.upper(), e)

    def dim_stmt(self, kw, *items):
        return ast.Dim(tuple(i for i in items if not isinstance(i, Token)), col=kw.column)

    def on_error_stmt(self, kw, err, goto, n):
        return ast.OnError(_line_ref(n), col=kw.column)

    def resume_stmt(self, kw, arg):
        if arg is None:
            return ast.Resume(col=kw.column)
        if arg.type == "NEXT":
            return ast.Resume("NEXT", col=kw.column)
        return ast.Resume(target=_line_ref(arg), col=kw.column)

    def speed_stmt(self, kw, args):
        return ast.Motion("SPEED", args, col=kw.column)

    def zone_stmt(self, kw, args):
        return ast.Motion("ZONE", args, col=kw.column)

    def tool_stmt(self, kw, args):
        return ast.Motion("TOOL", args, col=kw.column)

    def base_stmt(self, kw, args):
        return ast.Motion("BASE", args, col=kw.column)

    def dout_stmt(self, kw, args):
        return ast.Motion("DOUT", args, col=kw.column)

    def waitdi_stmt(self, kw, args):
        return ast.Motion("WAITDI", args, col=kw.column)

    def appro_stmt(self, kw, args):
        return ast.Motion("APPRO", args, col=kw.column)

    def depart_stmt(self, kw, args):
        return ast.Motion("DEPART", args, col=kw.column)

    def robot_stmt(self, kw, name):
        return ast.RobotStmt(name.value[1:-1].replace('""', '"'), col=kw.column)

    # the cell (docs/language.md, *Scene and collisions*)
    def box_stmt(self, kw, name, args):
        return ast.SceneStmt("BOX", name.value, args, col=kw.column)

    def cylinder_stmt(self, kw, name, args):
        return ast.SceneStmt("CYLINDER", name.value, args, col=kw.column)

    def sphere_stmt(self, kw, name, args):
        return ast.SceneStmt("SPHERE", name.value, args, col=kw.column)

    def remove_stmt(self, kw, name):
        return ast.SceneStmt("REMOVE", name.value, col=kw.column)

    def clearance_stmt(self, kw, args):
        return ast.SceneStmt("CLEARANCE", "", args, col=kw.column)

    def floor_stmt(self, kw, word):
        return ast.SceneStmt("FLOOR", on=word.type == "ON", col=kw.column)

    def avoid_stmt(self, kw, args, avoid):
        if kw.value.upper() != "JPOS":
            raise _TokenError(avoid, f"AVOID plans joint motions: it follows JPOS, not "
                                     f"{kw.value.upper()}")
        return ast.Avoid(ast.Motion("JPOS", args, col=kw.column), col=kw.column)

    def stmts(self, *items):
        return tuple(s for s in items if s is not None and not isinstance(s, Token))

    def motion_stmt(self, kw, args):
        return ast.Motion(kw.value.upper(), args, col=kw.column)

    def home_stmt(self, kw, args):
        return ast.Motion("HOME", args or (), col=kw.column)

    def tacc_stmt(self, kw, args):
        return ast.Motion("TACC", args, col=kw.column)

    def wait_stmt(self, kw, args):
        return ast.Motion("WAIT", args, col=kw.column)

    def args(self, *items):
        return tuple(a for a in items if not isinstance(a, Token))

    def grip_stmt(self, kw, word):
        return ast.Grip(word.type == "CLOSE", col=kw.column)

    def here_stmt(self, kw, *names):
        return ast.Here(tuple(n.value.upper() for n in names
                              if n is not None and n.type == "NAME"), col=kw.column)

    def line(self, number, stmts, comment):
        return (number, stmts or (), comment.value if comment is not None else None)


def _col(e) -> int:
    return getattr(e, "col", 0)


class _TokenError(Exception):
    def __init__(self, tok, message):
        self.tok, self.message = tok, message


def _line_ref(tok: Token) -> int:
    text = tok.value
    if not text.isdigit():
        raise _TokenError(tok, f"a line number must be a whole number, got {text}")
    n = int(text)
    if n > MAX_LINE_NUMBER:
        raise _TokenError(tok, f"line number {n} is too large (at most {MAX_LINE_NUMBER})")
    return n


#: Unicode bidirectional controls (embeddings, overrides, isolates, marks): refused in
#: program text because they make a line display in another order than it runs
#: ("Trojan source"); docs/language.md.
_BIDI = re.compile("[\u061c\u200e\u200f\u202a-\u202e\u2066-\u2069]")


class ProgramTextError(ProgramError):
    """A program file that is not text robolang reads: ``FILE:LINE:COL: message``.

    ``file``, ``line``, ``column`` (1-based, in characters of the line) and ``byte`` (the
    offending byte value, or None).
    """

    def __init__(self, message: str, *, file: str, line: int, column: int,
                 byte: Optional[int] = None):
        self.message, self.file, self.line, self.column, self.byte = (message, file, line,
                                                                      column, byte)
        super().__init__(f"{file}:{line}:{column}: {message}")


def decode_program(data: bytes, filename: str = "<input>") -> str:
    """The text of a program file's bytes: UTF-8 (a leading byte-order mark dropped).

    Raises
    ------
    ProgramTextError
        At the first byte that is not UTF-8: ``FILE:LINE:COL: not UTF-8 text (byte 0xff)``,
        the column counted in characters of the (valid) text before it on its line.
    """
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        start = exc.start
        line_start = data.rfind(b"\n", 0, start) + 1
        column = len(data[line_start:start].decode("utf-8", errors="replace")) + 1
        line = data.count(b"\n", 0, start) + 1
        raise ProgramTextError(f"not UTF-8 text (byte 0x{data[start]:02x})", file=filename,
                               line=line, column=column, byte=data[start]) from None
    return text[1:] if text.startswith("\ufeff") else text


def parse_line(text: str, *, file: str = "<input>", file_line: int = 1,
               form: Optional[RobotForm] = DEFAULT_FORM) -> ast.Line:
    """Parse one physical line (numbered or not) into an :class:`ast.Line`.

    ``form`` is the robot's (:class:`~robolang.lang.machine.RobotForm`; default the
    IRB-6's): the number of values of targets, joint positions, ``POS`` and ``HERE``
    depends on it. None leaves those counts unchecked (:func:`check_targets` does them).

    Raises :class:`ProgramSyntaxError` with file, line, column, caret and hint.
    A line holding only a number (``"30"``) gives a Line with no statements — the REPL
    reads that as "delete line 30".
    """
    if "\n" in text.rstrip("\n"):
        raise ProgramSyntaxError("one line expected, got several", file=file,
                                 line=file_line, source=text.split("\n")[0])
    text = text.rstrip("\n")
    if len(text) > MAX_LINE_LENGTH:
        raise ProgramSyntaxError(
            f"line too long: {len(text):,} characters (at most {MAX_LINE_LENGTH:,})",
            file=file, line=file_line, column=MAX_LINE_LENGTH + 1, source=text,
            hint="split it into several lines")
    bidi = _BIDI.search(text)
    if bidi:
        raise ProgramSyntaxError(
            f"bidirectional control character U+{ord(bidi.group()):04X} is not allowed "
            f"(it makes the line display in another order than it runs)", file=file,
            line=file_line, column=bidi.start() + 1, source=_BIDI.sub("?", text),
            hint="remove it (it is shown as ? above)")
    try:
        number, stmts, comment = _lark().parse(text)
        lineno = _line_ref(number) if number is not None else None
    except UnexpectedInput as exc:
        raise _syntax_error(exc, text, file, file_line) from None
    except (_TokenError, VisitError) as exc:
        exc = getattr(exc, "orig_exc", exc)
        if not isinstance(exc, _TokenError):
            raise
        raise ProgramSyntaxError(exc.message, file=file, line=file_line,
                                 column=exc.tok.column, source=text) from None
    line = ast.Line(lineno, stmts, comment, source=text, file_line=file_line)
    _validate(line, text, file, file_line)
    if form is not None:
        check_targets(line, form, file)
    return line


def check_targets(line: ast.Line, form: RobotForm, file: str = "<input>") -> None:
    """The counts that depend on the robot (docs/language.md, *Robots*): the values of each
    motion's targets (``form.width`` numbers, or one position), JANG's angles
    (``form.joints``), ``POS``'s arguments and HERE's variables.

    Raises :class:`ProgramSyntaxError` naming the form the robot expects.
    """
    text, file_line = line.source, line.file_line
    for s in _walk_stmts(line.stmts):
        if isinstance(s, ast.Motion) and s.op in MOTIONS:
            _check_count(s, text, file, file_line, form)
        elif isinstance(s, ast.Avoid):
            _check_count(s.motion, text, file, file_line, form)
        elif isinstance(s, ast.Here):
            k = form.width
            if not 1 <= len(s.names) <= k:
                names = " ".join(c.lower() for c in form.target)
                raise ProgramSyntaxError(
                    f"HERE takes 1 to {k} variables ({names}), got {len(s.names)}",
                    file=file, line=file_line, column=s.col, source=text,
                    hint="HERE X Y Z A B reads the position (mm) and t4 t5 (degrees)"
                    if form == DEFAULT_FORM else
                    f"HERE {' '.join(c for c in form.target)} reads the position "
                    f"(mm, then degrees)")
        for e in _exprs_of(s):
            _check_calls(e, text, file, file_line, form)


def _validate(line: ast.Line, text: str, file: str, file_line: int) -> None:
    """Checks the grammar cannot express: nesting depth, argument counts (those that do not
    depend on the robot; :func:`check_targets` does the others) and HERE's variables."""
    _check_depth(line, text, file, file_line)
    for s in _walk_stmts(line.stmts):
        if isinstance(s, ast.Motion) and s.op not in MOTIONS:
            _check_count(s, text, file, file_line)
        elif isinstance(s, ast.SceneStmt) and s.op in SIGNATURES:
            _check_count(s, text, file, file_line)
        elif isinstance(s, ast.Here):
            for nm in s.names:
                if nm.endswith("$"):
                    raise ProgramSyntaxError(
                        f"HERE reads numbers, {nm} is a string variable", file=file,
                        line=file_line, column=s.col, source=text)
        elif isinstance(s, ast.Let) and s.name in READ_ONLY:
            raise ProgramSyntaxError(
                f"{s.name} is set by the interpreter when an error is trapped; it cannot be "
                f"assigned", file=file, line=file_line, column=s.col, source=text,
                hint="ERR is the error's number, ERL its line (docs/language.md)")
        elif isinstance(s, ast.If):
            for b in s.body + s.orelse:
                if _is_block_word(b):
                    raise ProgramSyntaxError(
                        f"{_block_name(b)} cannot be part of a one-line IF", file=file,
                        line=file_line, column=b.col, source=text,
                        hint="a block IF is 'IF cond THEN' alone at the end of its line, "
                             "then lines, ELSE, lines, ENDIF")
        elif isinstance(s, ast.Dim):
            for name, _ in s.items:
                if name in READ_ONLY:
                    raise ProgramSyntaxError(f"{name} is a variable of the interpreter, not "
                                             f"an array", file=file, line=file_line,
                                             column=s.col, source=text)
        for e in _exprs_of(s):
            _check_calls(e, text, file, file_line, None)


def _is_block_word(s) -> bool:
    return (isinstance(s, ast.Simple) and s.op in BLOCK_WORDS) or isinstance(s, ast.While) \
        or (isinstance(s, ast.If) and s.block)


def _block_name(s) -> str:
    if isinstance(s, ast.While):
        return "WHILE"
    if isinstance(s, ast.If):
        return "a block IF ... THEN"
    return s.op


def _may_be_position(e) -> bool:
    """Whether an argument can hold a position (then argument counts wait for the run)."""
    while isinstance(e, ast.Paren):
        e = e.expr
    if isinstance(e, ast.Var):
        return not e.name.endswith("$")
    if isinstance(e, (ast.Index, ast.HereValue)):
        return True
    return isinstance(e, ast.Call) and e.name in POSITION_FUNCTIONS


def _check_count(s: ast.Motion, text, file, file_line, robot: RobotForm = DEFAULT_FORM) -> None:
    form = MOTIONS.get(s.op)
    names, counts = form.signature(robot) if form is not None else SIGNATURES[s.op]
    n = len(s.args)
    if form is not None and form.targets and any(_may_be_position(a) for a in s.args):
        # each target is one position or five numbers: only the bounds are known now
        if form.targets + form.extra <= n <= max(counts):
            _check_value_args(s, text, file, file_line)
            return
    elif n in counts:
        _check_value_args(s, text, file, file_line)
        return
    want = " or ".join(str(c) for c in counts)
    plural = "value" if counts == (1,) else "values"
    k = form.width(robot) if form is not None else 0
    if counts == (0, 1):
        msg = f"HOME takes an optional time t (0 or 1 values), got {n}"
    elif robot.label is not None and form.targets == 1 and not form.extra and n < k:
        # too few for the target: name the robot's form (docs/language.md, *Robots*)
        what = ("one angle per joint " + " ".join(names.split()[:-1]) if form.kind == "J"
                else "a target " + " ".join(c.lower() for c in robot.target))
        msg = f"the {robot.label} takes {what} ({k} values), got {n}"
    else:
        msg = f"{s.op} takes {names} ({want} {plural}), got {n}"
    col = s.col if n < max(counts) else _col(s.args[max(counts)])
    hint = _count_hint(s, n, counts)
    if hint is None and form is not None and form.targets:
        word = "five" if k == 5 else str(k)
        hint = (f"a position may stand for a target's {word} values: {s.op} "
                f"{' '.join(['P1'] * form.targets)} 2")
    raise ProgramSyntaxError(msg, file=file, line=file_line, column=col,
                             source=text, hint=hint)


def _exprs_of(s) -> Iterator:
    """The expressions of one statement (not of the statements inside an IF)."""
    if isinstance(s, ast.If):
        return iter((s.cond,))
    if isinstance(s, ast.Dim):
        return iter(e for _, e in s.items)
    if isinstance(s, ast.Let):
        return iter((s.expr,) + ((s.index,) if s.index is not None else ()))
    return iter(c for c in _children(s) if not isinstance(c, tuple))


def _check_calls(e, text, file, file_line, form: Optional[RobotForm] = DEFAULT_FORM) -> None:
    """Every function call has its number of arguments (explicit stack, no recursion);
    ``POS`` takes one Cartesian target of the robot's form (``form`` None: ``POS`` only,
    unchecked; :func:`check_targets` checks it)."""
    stack = [e]
    while stack:
        n = stack.pop()
        if isinstance(n, ast.Call) and (form is not None or n.name != "POS"):
            want = form.width if n.name == "POS" else FUNCTION_ARITY.get(n.name, 1)
            if len(n.args) != want:
                raise ProgramSyntaxError(
                    f"{n.name} takes {want} value{'s' if want > 1 else ''}, got {len(n.args)}",
                    file=file, line=file_line, column=n.col, source=text,
                    hint=_FUNCTION_HINTS.get(n.name) if n.name != "POS" or form == DEFAULT_FORM
                    else f"POS({', '.join(c.lower() for c in form.target)}): mm and degrees")
        stack.extend(_children(n))


_FUNCTION_HINTS = {"POS": "POS(x, y, z, t4, t5): mm and degrees",
                   "OFFSET": "OFFSET(P, dx, dy, dz): P moved in the base frame, mm",
                   "RELTOOL": "RELTOOL(P, dx, dy, dz): P moved in the tool frame, mm"}


def _children(node) -> tuple:
    """The sub-trees of an AST node (expressions and IF bodies), without recursion."""
    if isinstance(node, ast.UnOp):
        return (node.operand,)
    if isinstance(node, ast.BinOp):
        return (node.left, node.right)
    if isinstance(node, ast.Paren):
        return (node.expr,)
    if isinstance(node, ast.Call):
        return node.args
    if isinstance(node, ast.Let):
        return (node.expr,) + ((node.index,) if node.index is not None else ())
    if isinstance(node, ast.Index):
        return (node.index,)
    if isinstance(node, ast.Field):
        return (node.base,)
    if isinstance(node, ast.While):
        return (node.cond,)
    if isinstance(node, ast.Dim):
        return tuple(e for _, e in node.items)
    if isinstance(node, ast.Print):
        return tuple(i for i in node.items if not isinstance(i, str))
    if isinstance(node, ast.If):
        return (node.cond,) + tuple(node.body) + tuple(node.orelse)
    if isinstance(node, ast.For):
        return tuple(e for e in (node.start, node.end, node.step) if e is not None)
    if isinstance(node, (ast.Motion, ast.SceneStmt, ast.Avoid)):
        return node.args
    return ()


def tree_depth(node) -> int:
    """Depth of an AST node (a leaf is 1; the count stops a little past MAX_DEPTH),
    computed with an explicit stack.

    Long chains such as ``1+1+...`` or ``((((1))))`` must be measured without the
    recursion that formatting, comparing and evaluating them would need.
    """
    deepest = 0
    stack = [(node, 1)]
    while stack:
        n, d = stack.pop()
        deepest = max(deepest, d)
        if d > MAX_DEPTH + 2:  # deep enough to refuse; no need to go on
            return d
        stack.extend((c, d + 1) for c in _children(n))
    return deepest


def _check_depth(line: ast.Line, text: str, file: str, file_line: int) -> None:
    for s in line.stmts:
        # levels below the statement, the innermost operand not counted: PRINT (1) is 1
        if tree_depth(s) - 2 > MAX_DEPTH:
            raise ProgramSyntaxError(
                f"this statement is nested too deeply (more than {MAX_DEPTH} levels of "
                f"parentheses, signs, functions, chained operators or IFs)",
                file=file, line=file_line, column=getattr(s, "col", None) or None,
                source=text, hint="split the expression with variables, e.g. "
                                  "A = ... : B = A + ...")


def _check_value_args(s: ast.Motion, text, file, file_line) -> None:
    for a in s.args:
        if isinstance(a, ast.Str):
            raise ProgramSyntaxError(f"{s.op} takes numbers, not a string", file=file,
                                     line=file_line, column=a.col, source=text)


def _count_hint(s: ast.Motion, n: int, counts: tuple) -> Optional[str]:
    """The sign rule's hint when a spaced sign may explain a wrong count of ``n`` values:
    only when splitting (too few) or joining (too many) at the spaced signs can give one of
    this robot's ``counts`` — a count right for another robot's form (an IRB-6 target
    ``JPOS 800 - 5 900 5 -78`` on a 6-axis robot) is no fault of the sign."""
    want = max(counts)
    subtractions = [a for a in s.args if isinstance(a, ast.BinOp) and a.op in "+-"]
    if n < want and any(n + k in counts for k in range(1, len(subtractions) + 1)):
        a = subtractions[0]
        return (f"'{ast.format_expr(a)}' is one value (a {'sum' if a.op == '+' else 'difference'}); "
                f"write {a.op}{ast.format_expr(a.right)} with no space after the sign to start a "
                f"new value")
    signed = [a for a in s.args[1:] if isinstance(a, ast.UnOp) and a.op in "+-"]
    if n > want and any(n - k in counts for k in range(1, len(signed) + 1)):
        return ("a '-' with a space before it and none after it starts a new value; "
                "write 800 - 5 or 800-5 to subtract")
    return None


def _walk_stmts(stmts) -> Iterator:
    for s in stmts:
        yield s
        if isinstance(s, ast.If):
            yield from _walk_stmts(s.body + s.orelse)


# ---------------------------------------------------------------------------------------
# syntax error messages in words

_WORDS = {
    "NUMBER": "a number", "NAME": "a variable", "STRING": "a string", "FUNC": "a function",
    "LPAR": "'('", "RPAR": "')'", "COMMA": "','", "SEMI": "';'", "COLON": "':'",
    "EQ": "'='", "COMP": "a comparison", "PLUS": "'+'", "MINUS": "'-'", "ARGPLUS": "'+'",
    "ARGMINUS": "'-'", "MULOP": "'*' or '/'", "CARET": "'^'", "COMMENT": "a comment",
    "$END": "the end of the line", "MOTION": "a motion statement", "REM": "REM",
    "QMARK": "'?'", "SUBLPAR": "'('", "FIELD": "a component (.X ... .T5, .Q1 ... .Q5)",
}
_EXPR_START = {"NUMBER", "NAME", "STRING", "FUNC", "LPAR", "MINUS", "PLUS", "ARGMINUS",
               "ARGPLUS", "NOT", "HERE", "JHERE"}
_OPERATORS = {"PLUS", "MINUS", "MULOP", "CARET", "COMP", "EQ", "AND", "OR"}


def _word(t: str) -> str:
    return _WORDS.get(t, t)


def _describe_expected(expected: set) -> str:
    exp = set(expected)
    parts = []
    if exp & {"NUMBER", "LPAR", "FUNC"} and exp & {"NAME"}:
        parts.append("an expression")
        exp -= _EXPR_START
    elif exp == {"NUMBER"}:
        return "a line number"
    if exp & _OPERATORS:
        parts.append("an operator")
        exp -= _OPERATORS
    if len(exp & set(KEYWORDS) - {"THEN", "TO", "STEP", "GOTO", "OPEN", "CLOSE"}) > 4:
        parts.append("a statement")
        exp = {e for e in exp if e not in KEYWORDS or e in ("THEN", "TO", "STEP")} - {
            "MOTION", "REM", "QMARK", "NAME"}
    exp.discard("ARGPLUS")
    exp.discard("ARGMINUS")
    end = "$END" in exp
    if end:
        exp -= {"$END", "COMMENT", "COLON"}
    keywords = sorted(e for e in exp if e in KEYWORDS)
    others = sorted(_word(e) for e in exp if e not in KEYWORDS)
    parts = keywords + parts + others + (["the end of the statement"] if end else [])
    if not parts:
        return "something else"
    if len(parts) == 1:
        return parts[0]
    return ", ".join(parts[:-1]) + " or " + parts[-1]


def _got(tok: Token) -> str:
    if tok.type == "$END":
        return "the end of the line"
    return f"'{tok.value}'"


def _syntax_error(exc: UnexpectedInput, text: str, file: str, file_line: int):
    if isinstance(exc, UnexpectedCharacters):
        ch = text[exc.pos_in_stream] if exc.pos_in_stream < len(text) else ""
        col = exc.column
        if ch == '"':
            return ProgramSyntaxError("this string is not closed", file=file, line=file_line,
                                      column=col, source=text,
                                      hint='end the string with " on the same line')
        return ProgramSyntaxError(f"unexpected character {ch!r}", file=file, line=file_line,
                                  column=col, source=text, hint=_char_hint(ch))
    assert isinstance(exc, UnexpectedToken)
    tok = exc.token
    col = tok.column if tok.type != "$END" else len(text.rstrip()) + 1
    expected = set(exc.expected)
    try:  # the exact set (LALR state merging makes exc.expected too wide)
        if exc.interactive_parser is not None:
            expected = set(exc.interactive_parser.accepts()) or expected
    except Exception:  # pragma: no cover - lark internals; keep the wide set
        pass
    toks = _safe_tokens(text)
    before = [t for t in toks if t.start_pos < (tok.start_pos if tok.type != "$END"
                                                else len(text))]
    message = f"expected {_describe_expected(expected)}, got {_got(tok)}"
    hint = _hint(before, tok, expected)
    # an unknown word where a statement belongs
    if before and before[-1].type == "NAME" and "EQ" in expected and \
            (len(before) == 1 or before[-2].type in ("NUMBER", "COLON", "THEN")):
        word = before[-1].value.upper()
        close = difflib.get_close_matches(word, STATEMENT_WORDS, n=1, cutoff=0.6)
        if close and close[0] in _SCENE_WORDS:   # the cell's words only for near misses
            close = difflib.get_close_matches(word, close, n=1, cutoff=0.85)
        message = f"unknown statement {before[-1].value!r}"
        col = before[-1].column
        hint = (f"did you mean {close[0]}?" if close else
                f"a statement starts with a keyword ({', '.join(STATEMENT_WORDS[:6])}, ...) "
                f"or is an assignment 'name = value'")
    return ProgramSyntaxError(message, file=file, line=file_line, column=col, source=text,
                              hint=hint)


def _char_hint(ch: str) -> Optional[str]:
    if ch == "#":
        return "comments start with ' or REM"
    if ch in "[]{}":
        return "use ( ) for grouping"
    return None


def _hint(before: list, tok: Token, expected: set) -> Optional[str]:
    kinds = [t.type for t in before]
    if tok.type == "JHERE" and (not before or before[-1].type in ("NUMBER", "COLON", "THEN",
                                                                   "ELSE")):
        # JHERE where a statement belongs: it is a value (docs/language.md, *Positions*)
        return "JHERE is a value, not a statement: J = JHERE reads the joint angles into J"
    if "NAME" in expected and (tok.type in KEYWORDS or tok.type in ("FUNC", "MOTION", "REM")):
        return f"{tok.value.upper()} is a keyword; it cannot name a variable"
    if tok.type == "LPAR" and before and before[-1].type == "NAME":
        name = before[-1].value.upper()
        return f"an array element is written with no space before '(': {name}(...)"
    last_stmt = next((t for t in reversed(before) if t.type in
                      ("GOTO", "GOSUB", "IF", "FOR", "NEXT", "GRIP", "HERE", "PRINT",
                       "MOTION", "LET", "THEN", "DIM", "ON", "RESUME", "WHILE")), None)
    if last_stmt is None:
        if tok.type == "NUMBER" and kinds == ["NUMBER"]:
            return "a line starts with one line number"
        return None
    kw = last_stmt.type
    if kw in ("GOTO", "GOSUB") and expected == {"NUMBER"}:
        return f"{kw} takes a line number, e.g. {kw} 100"
    if kw == "THEN" and "NUMBER" in expected:
        return "THEN is followed by a line number or a statement"
    if kw == "IF" and "THEN" in expected:
        return "write IF condition THEN statement (or THEN line-number)"
    if kw == "FOR":
        if "TO" in expected:
            return "write FOR I = 1 TO 10 (STEP 2 is optional)"
        if "EQ" in expected:
            return "write FOR I = 1 TO 10"
    if kw == "GRIP":
        return "write GRIP OPEN or GRIP CLOSE"
    if kw == "DIM":
        return "write DIM A(10): the elements A(0) to A(10)"
    if kw == "ON":
        return "write ON ERROR GOTO line (ON ERROR GOTO 0 turns trapping off)"
    if kw == "RESUME":
        return "write RESUME, RESUME NEXT or RESUME line"
    if kw == "WHILE" and tok.type == "$END":
        return "write WHILE condition, and WEND at the end of the loop"
    if kw == "HERE":
        return "HERE X Y Z ... reads the position into variables, one per component of the target"
    if kw == "NEXT":
        return "write NEXT or NEXT I"
    if kw == "MOTION" and tok.type in ("EQ", "COMP"):
        return "motion arguments are numbers or arithmetic, not comparisons"
    if kw == "PRINT" and tok.type in _EXPR_START:
        return "separate PRINT items with ';' or ','"
    return None


def _safe_tokens(text: str) -> list:
    out = []
    try:
        for t in _lark().lex(text):
            out.append(t)
    except UnexpectedInput:
        pass
    return out


# ---------------------------------------------------------------------------------------
# files


def parse_lines(text: str, filename: str = "<input>", robot=None) -> list:
    """Parse a whole program file into its numbered :class:`~robolang.lang.ast.Line` s.

    ``robot`` gives the robot's form (docs/language.md, *Robots*): a
    :class:`~robolang.lang.machine.RobotForm`, or a function of the program's ``ROBOT``
    name (None when it has none) returning one (None: the IRB-6's); default the IRB-6's.
    The counts that depend on the robot (:func:`check_targets`) are checked once the form
    is known; the form is ``parse_lines.form`` of the returned list.

    :func:`robolang.lang.parse` makes the :class:`~robolang.lang.program.Program` of them.

    Numbered lines may come in any order (they are sorted); a file in which no line
    has a number is numbered 10, 20, 30, ... (blank lines skipped). In a numbered file a
    line without a number may hold only a comment (it is a file comment, not part of
    the program). Every syntax error of the file is reported, in a
    :class:`ProgramSyntaxErrors` (one error: a :class:`ProgramSyntaxError`).
    """
    physical = text.split("\n")
    parsed = []
    errors = []
    for i, raw in enumerate(physical, start=1):
        raw = raw.rstrip("\r")
        if not raw.strip():
            continue
        try:
            parsed.append(parse_line(raw, file=filename, file_line=i, form=None))
        except ProgramSyntaxError as exc:
            errors.append(exc)
    numbered = [ln for ln in parsed if ln.number is not None]
    if numbered:
        seen = {}
        for ln in parsed:
            if ln.number is None:
                if ln.stmts:
                    errors.append(ProgramSyntaxError(
                        "this line has no line number, but other lines have",
                        file=filename, line=ln.file_line, column=1, source=ln.source,
                        hint="number every line (10, 20, ...) or none"))
                continue
            if not ln.stmts and ln.comment is None:
                errors.append(ProgramSyntaxError(
                    f"line {ln.number} is empty", file=filename, line=ln.file_line,
                    column=1, source=ln.source, hint="write a statement after the number"))
                continue
            if ln.number in seen:
                errors.append(ProgramSyntaxError(
                    f"line number {ln.number} is used twice (first on line "
                    f"{seen[ln.number].file_line})", file=filename, line=ln.file_line,
                    column=1, source=ln.source, lineno=ln.number,
                    hint="every line number must be unique; renumber one of them"))
                continue
            seen[ln.number] = ln
        lines = list(seen.values())
    else:
        lines = []
        for k, ln in enumerate(parsed, start=1):
            lines.append(ast.Line(10 * k, ln.stmts, ln.comment, source=ln.source,
                                  file_line=ln.file_line))
        if lines and lines[-1].number > MAX_LINE_NUMBER:
            errors.append(ProgramSyntaxError(
                f"too many lines to number automatically ({len(lines)})", file=filename,
                line=lines[-1].file_line, column=1, source=lines[-1].source))
    form = _robot_form(lines, filename, robot, errors)
    for ln in lines if form is not None else ():   # None: the ROBOT named no robot
        try:
            check_targets(ln, form, filename)
        except ProgramSyntaxError as exc:
            errors.append(exc)
    if errors:
        errors.sort(key=lambda e: (e.line or 0, e.column or 0))
        raise errors[0] if len(errors) == 1 else ProgramSyntaxErrors(errors)
    return ProgramLines(lines, form or DEFAULT_FORM)


def _robot_key(name: str) -> str:
    """A robot name compared without case, spaces, ``-`` and ``_`` (``"IRB-6"`` is irb6)."""
    return name.strip().lower().replace("-", "").replace("_", "").replace(" ", "")


def robot_form(name: Optional[str]) -> Optional[RobotForm]:
    """The form of the robot ``name`` (any name of :func:`robolang.robot.load`, or a
    ``.urdf`` path); None for None (the IRB-6 of old)."""
    if name is None:
        return None
    from ..robot import load
    return RobotForm.of(load(name), name)


class ProgramLines(list):
    """The lines of :func:`parse_lines`, with the robot's form (``form``)."""

    def __init__(self, lines, form: RobotForm):
        super().__init__(lines)
        self.form = form


def _robot_form(lines: list, filename: str, robot, errors: list) -> Optional[RobotForm]:
    """The program's robot form: the ``ROBOT "NAME"`` statement (one, on its own, before
    the first motion in line order) resolved by ``robot``; its errors go to ``errors``
    (None: the statement names no robot, so the counts cannot be checked)."""
    if isinstance(robot, RobotForm):
        fixed, robot = robot, None
    else:
        fixed = None
    found, first_motion = None, None
    for ln in sorted(lines, key=lambda x: x.number):
        for s in _walk_stmts(ln.stmts):
            if isinstance(s, ast.RobotStmt):
                err = None
                if s not in ln.stmts:
                    err = "ROBOT cannot be part of an IF: it selects the robot of the whole program"
                elif found is not None:
                    err = (f"a program selects its robot once; ROBOT at line "
                           f"{found[0].number} did already")
                elif first_motion is not None:
                    err = (f"ROBOT at line {ln.number} comes after the motion at line "
                           f"{first_motion.number}; ROBOT must come before the first motion")
                if err is not None:
                    errors.append(ProgramSyntaxError(err, file=filename, line=ln.file_line,
                                                     column=s.col, source=ln.source,
                                                     lineno=ln.number))
                else:
                    found = (ln, s)
            elif first_motion is None and (isinstance(s, ast.Avoid) or (
                    isinstance(s, ast.Motion) and s.op in MOTION_OPS)):
                first_motion = ln
    if fixed is not None:
        if found is not None and _robot_key(found[1].name) != _robot_key(fixed.key):
            ln, s = found
            errors.append(ProgramSyntaxError(
                f'ROBOT "{s.name}": this program is read for the '
                f'{fixed.label or "IRB-6"}; choose its robot with --robot NAME or its ROBOT '
                f'statement alone', file=filename, line=ln.file_line, column=s.col,
                source=ln.source, lineno=ln.number))
        return fixed
    if robot is None:
        robot = robot_form
    try:
        form = robot(found[1].name if found is not None else None)
    except RobolangError as exc:
        if found is None:
            raise
        ln, s = found
        errors.append(ProgramSyntaxError(str(exc), file=filename, line=ln.file_line,
                                         column=s.col, source=ln.source, lineno=ln.number))
        return None
    return DEFAULT_FORM if form is None else form


# ---------------------------------------------------------------------------------------
# tokens for syntax highlighting


@dataclass(frozen=True)
class Span:
    """A highlighted span: ``kind`` is keyword, function, number, string, comment, name,
    operator, punctuation, lineno or error; ``start``/``end`` are 0-based offsets."""

    kind: str
    text: str
    start: int
    end: int


_KIND = {"NUMBER": "number", "STRING": "string", "COMMENT": "comment", "REM": "comment",
         "NAME": "name", "FUNC": "function", "MOTION": "keyword", "QMARK": "keyword",
         "PLUS": "operator", "MINUS": "operator", "ARGPLUS": "operator",
         "ARGMINUS": "operator", "MULOP": "operator", "CARET": "operator",
         "COMP": "operator", "EQ": "operator", "LPAR": "punctuation",
         "RPAR": "punctuation", "COMMA": "punctuation", "SEMI": "punctuation",
         "COLON": "punctuation", "SUBLPAR": "punctuation", "FIELD": "name"}


def tokenize(text: str) -> list:
    """Spans of one line (or several) for syntax highlighting; never raises.

    A leading number is ``lineno``; text the lexer cannot read becomes one ``error``
    span up to the end of its line, and lexing goes on with the next line.
    """
    spans = []
    offset = 0
    for raw in text.split("\n"):
        spans.extend(_tokenize_line(raw, offset))
        offset += len(raw) + 1
    return spans


def _tokenize_line(raw: str, offset: int) -> list:
    spans = []
    if len(raw) > MAX_LINE_LENGTH:  # the parser refuses it; lexing it would be slow
        return [Span("error", raw, offset, offset + len(raw))]
    try:
        for i, t in enumerate(_lark().lex(raw)):
            kind = _KIND.get(t.type, "keyword")
            if i == 0 and t.type == "NUMBER":
                kind = "lineno"
            spans.append(Span(kind, t.value, offset + t.start_pos, offset + t.end_pos))
    except UnexpectedInput as exc:
        pos = getattr(exc, "pos_in_stream", None)
        if pos is None:
            pos = spans[-1].end - offset if spans else 0
        spans.append(Span("error", raw[pos:], offset + pos, offset + len(raw)))
    return spans
