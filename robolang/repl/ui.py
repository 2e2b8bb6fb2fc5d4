"""The terminal front end on prompt-toolkit: highlighting, completion, history, toolbar.

:func:`make_prompt_session` builds the :class:`~prompt_toolkit.PromptSession` (tests pass
a pipe input and a dummy output); :func:`interactive` runs the prompt loop over a
:class:`~robolang.repl.session.Repl`; :func:`piped` reads statements line by line from a
file without prompt decoration (standard input that is not a terminal).
"""

from __future__ import annotations

import functools
import re
from pathlib import Path
from typing import Iterable, Optional

from prompt_toolkit import PromptSession
from prompt_toolkit.auto_suggest import AutoSuggestFromHistory
from prompt_toolkit.completion import CompleteEvent, Completer, Completion
from prompt_toolkit.document import Document
from prompt_toolkit.formatted_text import FormattedText
from prompt_toolkit.history import FileHistory, History, InMemoryHistory
from prompt_toolkit.lexers import Lexer
from prompt_toolkit.output import ColorDepth
from prompt_toolkit.styles import Style

from ..errors import InputError, ProgramError
from ..lang import format_line, parse_line, tokenize
from ..lang.parser import FUNCTIONS, STATEMENT_WORDS
from .help import COMMANDS
from .machine import MachineInBackground
from .session import Repl

PROMPT = "> "

STYLE = Style.from_dict({
    "rl.keyword": "bold ansiblue",
    "rl.function": "ansimagenta",
    "rl.number": "ansicyan",
    "rl.lineno": "bold ansiyellow",
    "rl.string": "ansigreen",
    "rl.comment": "italic ansibrightblack",
    "rl.command": "bold ansigreen",
    "rl.name": "",
    "rl.operator": "",
    "rl.punctuation": "",
    "rl.error": "bg:ansired ansiwhite",
    "out.error": "ansired",
    "out.info": "ansibrightblack",
    "out.break": "bold ansiyellow",
    "bottom-toolbar": "noreverse bg:ansibrightblack ansiblack",
})

_LINE_TARGET_WORDS = {"GOTO", "GOSUB", "THEN", "RUN", "LIST", "DELETE"}


# ---------------------------------------------------------------------------------------
# highlighting


def _command_word(text: str) -> Optional[tuple]:
    """(start, end) of a REPL command at the start of the line, else None."""
    m = re.match(r"\s*([A-Za-z]+)\b", text)
    if m and m.group(1).upper() in COMMANDS and not text[m.end():].lstrip().startswith("="):
        return m.start(1), m.end(1)
    return None


@functools.lru_cache(maxsize=256)
def highlight(text: str) -> tuple:
    """Style fragments of one typed line: ``((style, text), ...)`` covering all of it.

    Tokens get ``class:rl.<kind>`` from :func:`robolang.lang.tokenize`; a REPL command
    word is ``class:rl.command``; a line that does not parse gets ``class:rl.error`` on
    the token where the parser stopped (see :func:`_error_span`).
    """
    if not text:
        return ()
    styles = [""] * len(text)
    spans = tokenize(text)
    if spans and spans[-1].kind == "error" and spans[-1].start > 0:
        # the lexer's look-ahead drops the token before an unreadable character (an
        # unclosed string): the text before the error lexes on its own
        spans = tokenize(text[: spans[-1].start]) + spans[-1:]
    for span in spans:
        kind = span.kind
        if kind == "error" and span.text.startswith('"'):
            kind = "string"  # a string still being typed
        for i in range(span.start, min(span.end, len(text))):
            styles[i] = f"class:rl.{kind}"
    cmd = _command_word(text)
    if cmd is not None:
        for i in range(*cmd):
            styles[i] = "class:rl.command"
    elif text.strip():
        err = _error_span(text)
        if err is not None:
            for i in range(*err):
                styles[i] = "class:rl.error"
    out = []
    for i, ch in enumerate(text):
        if out and out[-1][0] == styles[i]:
            out[-1] = (styles[i], out[-1][1] + ch)
        else:
            out.append((styles[i], ch))
    return tuple(out)


def _error_span(text: str) -> Optional[tuple]:
    """(start, end) of the error to mark in a typed line, or None.

    Only definite errors are marked: a line that merely is not finished yet (the parser
    wants more at its end, a motion with too few values so far, a statement word still
    being typed) is left alone; Enter prints the full message in any case.
    """
    try:
        parse_line(text)
    except ProgramError as exc:
        col = getattr(exc, "column", None)
        message = getattr(exc, "message", str(exc))
        stripped = text.rstrip()
        if col is None:
            return 0, len(text)
        start = min(max(col - 1, 0), len(text))
        if start >= len(stripped) or _unfinished(message, stripped, start):
            return None
        m = re.match(r"\S+", text[start:])
        return start, start + (m.end() if m else 1)
    except Exception:  # highlighting must never fail
        return None
    return None


def _unfinished(message: str, stripped: str, start: int) -> bool:
    if message.startswith("this string is not closed"):
        return True
    counts = re.search(r"\((\d+)(?: or (\d+))? values?\), got (\d+)", message)
    if counts:
        want = max(int(g) for g in counts.groups()[:2] if g)
        return int(counts.group(3)) < want
    if message.startswith("unknown statement"):
        word = re.match(r"[A-Za-z_][A-Za-z0-9_]*", stripped[start:])
        if word and word.end() + start == len(stripped):
            up = word.group(0).upper()
            return any(w.startswith(up) for w in (*STATEMENT_WORDS, *COMMANDS))
    return False


class RobolangLexer(Lexer):
    """prompt-toolkit lexer over :func:`highlight`."""

    def lex_document(self, document: Document):
        lines = document.lines

        def get_line(i: int):
            return list(highlight(lines[i])) if i < len(lines) else []

        return get_line


# ---------------------------------------------------------------------------------------
# completion


class RobolangCompleter(Completer):
    """Statements, commands, functions, keywords, variable names and line numbers.

    At the start of a statement (after an optional line number, ``:`` or ``THEN``):
    statements and, on an unnumbered line, REPL commands; after GOTO, GOSUB, THEN, RUN,
    LIST and DELETE: the program's line numbers (with their text); elsewhere: variables,
    functions and the keywords that continue a statement. Words complete
    case-insensitively and are inserted in upper case.
    """

    def __init__(self, repl: Repl):
        self.repl = repl
        self._names_cache = (None, ())

    def variable_names(self) -> list:
        prog = self.repl.program
        if self._names_cache[0] != prog.version:
            spans = tokenize(prog.text())
            names = {s.text.upper() for s in spans if s.kind == "name"}
            self._names_cache = (prog.version, tuple(sorted(names)))
        return sorted(set(self._names_cache[1]) | set(self.repl.interp.variables))

    def get_completions(self, document: Document, complete_event: CompleteEvent) -> Iterable:
        before = document.text_before_cursor
        m = re.search(r"[A-Za-z_][A-Za-z0-9_]*\$?$|\d+$", before)
        word = m.group(0) if m else ""
        head = before[: len(before) - len(word)]
        if not word and not complete_event.completion_requested:
            return
        if _in_text(before):
            return
        prev = re.findall(r"[A-Za-z_][A-Za-z0-9_]*|\d+|[:=(),;]", head)
        prev_word = prev[-1].upper() if prev else ""
        if prev_word in _LINE_TARGET_WORDS and (not word or word.isdigit()):
            yield from self._line_numbers(word)
            return
        if word.isdigit():
            return
        statement_start = (not prev or prev_word in (":", "THEN") or
                           (len(prev) == 1 and prev[0].isdigit()))
        candidates = []
        if statement_start:
            numbered = bool(prev) and prev[0].isdigit()
            candidates += [(w, "statement") for w in STATEMENT_WORDS]
            if not numbered and not prev:
                candidates += [(w, "command") for w in COMMANDS]
            candidates += [(v, self._value_meta(v)) for v in self.variable_names()]
        else:
            candidates += [(v, self._value_meta(v)) for v in self.variable_names()]
            candidates += [(f, "function") for f in FUNCTIONS]
            candidates += [(k, "keyword") for k in ("THEN", "TO", "STEP", "AND", "OR", "NOT",
                                                    "OPEN", "CLOSE", "GOTO")]
        up = word.upper()
        seen = set()
        for text, meta in candidates:
            if text.startswith(up) and text not in seen and text != up:
                seen.add(text)
                yield Completion(text, start_position=-len(word), display_meta=meta)

    def _value_meta(self, name: str) -> str:
        v = self.repl.interp.variables.get(name)
        if v is None:
            return "variable"
        return f"= {v!r}" if isinstance(v, str) else f"= {v:g}"

    def _line_numbers(self, word: str):
        for line in self.repl.program.lines:
            n = str(line.number)
            if n.startswith(word):
                yield Completion(n, start_position=-len(word),
                                 display_meta=format_line(line)[len(n) + 1:][:40])


def _in_text(before: str) -> bool:
    """The cursor is inside a string or a comment (nothing to complete there)."""
    spans = tokenize(before)
    if any(sp.kind == "comment" for sp in spans):
        return True
    return bool(spans) and spans[-1].kind == "error" and spans[-1].text.startswith('"')


# ---------------------------------------------------------------------------------------
# the session


def default_history_path() -> Path:
    """``history`` in the user's data directory for robolang (created when needed)."""
    import platformdirs

    return Path(platformdirs.user_data_dir("robolang", appauthor=False)) / "history"


def open_history(path: Optional[str]) -> History:
    """A :class:`FileHistory` at ``path`` (default :func:`default_history_path`); an
    in-memory history when the file cannot be created (a read-only home, say)."""
    p = Path(path).expanduser() if path else default_history_path()
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        p.touch(exist_ok=True)
        return FileHistory(str(p))
    except OSError:
        return InMemoryHistory()


def make_prompt_session(repl: Repl, *, history: Optional[History] = None, color: bool = True,
                        input=None, output=None) -> PromptSession:
    """The PromptSession of the REPL (lexer, completer, history, suggestions, toolbar)."""
    return PromptSession(
        message=PROMPT,
        lexer=RobolangLexer(),
        completer=RobolangCompleter(repl),
        complete_while_typing=True,
        history=history if history is not None else InMemoryHistory(),
        auto_suggest=AutoSuggestFromHistory(),
        bottom_toolbar=repl.toolbar,
        style=STYLE,
        include_default_pygments_style=False,
        color_depth=None if color else ColorDepth.MONOCHROME,
        enable_history_search=False,
        input=input,
        output=output,
    )


def styled_writer(color: bool, output=None, stream=None):
    """A ``write(text, style)`` for the Repl: errors, notices and breaks in colour
    (through prompt-toolkit), plain text straight to ``stream`` (default stdout; a
    program's PRINT loop must not pay for styling)."""
    import sys

    from prompt_toolkit import print_formatted_text

    def write(text: str, style: str = "") -> None:
        if color and style:
            print_formatted_text(FormattedText([(f"class:out.{style}", text)]), end="",
                                 style=STYLE, output=output)
        else:
            out = stream if stream is not None else sys.stdout
            out.write(text)
            out.flush()

    return write


def interactive(repl: Repl, session: PromptSession) -> int:
    """The prompt loop: until BYE/EXIT or Ctrl-D on an empty line. Ctrl-C at the prompt
    abandons the line. Returns 0.

    A controller built in the background (:class:`~robolang.repl.machine.MachineInBackground`)
    is started once the first prompt is drawn; when it is there, the banner is printed
    above the prompt (or before the first typed line runs) and the toolbar refreshed."""
    pre_run = _start_in_background(repl, session)
    while not repl.done:
        try:
            # EDIT n leaves the line in repl.edit_buffer: the next prompt starts with it
            buffer, repl.edit_buffer = repl.edit_buffer, ""
            text = session.prompt(default=buffer, pre_run=pre_run)
        except KeyboardInterrupt:
            continue
        except EOFError:
            break
        repl.handle(text)
        if repl.jog_mode is not None:
            jog_keys(repl, session)
    return 0


def _start_in_background(repl: Repl, session: PromptSession):
    """The ``pre_run`` of every prompt: begin the controller's build after the prompt's
    first drawing (a callback of the event loop, which runs once the drawing is done),
    and, once it is built, print the banner and refresh the toolbar. None when the
    controller is built already (the banner is then printed at once)."""
    machine = repl.machine
    if not isinstance(machine, MachineInBackground):
        repl.announce()
        return None
    import asyncio

    from prompt_toolkit.application import run_in_terminal

    app = session.app

    def built():                    # on the event loop, once the controller is there
        if app.is_running and app.loop is asyncio.get_running_loop():
            repl.refresh_status()
            app.invalidate()
            run_in_terminal(repl.announce)

    def ready():                    # in the build thread
        loop = app.loop
        try:
            if loop is not None:
                loop.call_soon_threadsafe(built)
        except RuntimeError:        # that prompt is over: handle() prints the banner
            pass

    def pre_run():
        loop = asyncio.get_running_loop()
        if machine.ready():
            loop.call_soon(built)               # built while no prompt was shown
        else:
            loop.call_soon(machine.start, ready)

    return pre_run


def jog_keys(repl: Repl, session: PromptSession) -> None:
    """JOG mode in the terminal (robolang.repl.jog) until a key leaves it; then where the
    robot is, and how to teach it (HERE P1)."""
    from .jog import run_jog_keys

    mode, repl.jog_mode = repl.jog_mode, None
    repl.running = True
    try:
        with repl.sigint_breaks():
            run_jog_keys(mode, input=session.input, output=session.output)
    except Exception as exc:      # the terminal went away: the session goes on
        repl.error(exc)
    finally:
        repl.running = False
    repl.message(mode.leave(), "info")
    repl.refresh_status()


def piped(repl: Repl, stream) -> int:
    """Statements from ``stream`` line by line, no prompt; 1 if any line failed."""
    for raw in stream:
        repl.handle(raw)
        if repl.jog_mode is not None:     # keys need a terminal
            repl.jog_mode = None
            repl.error(InputError("JOG alone is a key mode and needs a terminal; without "
                                  "one, JOG axis, degrees moves an axis (JOG 2, -5)"))
        if repl.done:
            break
    return 1 if repl.errors else 0
