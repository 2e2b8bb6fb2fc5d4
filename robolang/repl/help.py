"""HELP: the REPL commands, and the statements from docs/language.md's own text.

The language reference is read from ``docs/language.md`` of a source checkout or, in an
installed package, from the copy shipped as ``robolang/repl/language.md``. It is cut
into sections at its Markdown headings (code fences respected); ``HELP JPOS`` shows the
sections whose heading names ``JPOS`` (the most specific level first). When no heading
names the word, table rows and paragraphs that start with it are shown. Without the
document, HELP falls back to the parser's argument signatures.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Optional

#: the REPL's own commands: name -> (usage, one-line description)
COMMANDS = {
    "LIST": ("LIST [from[-to]]", "list the program (LIST 20-40, LIST 30, LIST -50, LIST 100-)"),
    "RUN": ("RUN [line]", 'run the program from the start (or from a line); RUN "file" '
            "loads and runs a file"),
    "CONT": ("CONT", "continue after STOP or a break (Ctrl-C): first finishes the "
             "interrupted motion from where the robot holds"),
    "NEW": ("NEW", "forget the program and the variables (the robot stays where it is)"),
    "LOAD": ('LOAD "file"', "replace the program with a file's (.rob is added to a name "
             "without an extension); a file with errors changes nothing"),
    "SAVE": ('SAVE ["file"]', "write the program atomically (temporary file + rename); "
             "without a name, to the file last loaded or saved"),
    "RENUM": ("RENUM [start[,step]]", "renumber the lines (default 10,10) and rewrite "
              "GOTO, GOSUB and THEN targets"),
    "DELETE": ("DELETE from[-to]", "delete a line or a range of lines"),
    "TRON": ("TRON", "trace on: print each line number as it runs, [10][20]..."),
    "TROFF": ("TROFF", "trace off"),
    "STATUS": ("STATUS", "pose (ABB and DH degrees), tool position, gripper, server link, "
               "cache entries, simulated time"),
    "HELP": ("HELP [word]", "this list, or the language reference on a statement or "
             "function (HELP JPOS, HELP FOR)"),
    "VIEW": ("VIEW", "start the browser 3D viewer on the live robot and print its URL"),
    "EDIT": ("EDIT n", "put line n in the input line to change it (Enter stores it again)"),
    "STEP": ("STEP", "run one statement (of the stopped program, or the first of the "
             "program), then stop; STEP again or CONT goes on"),
    "JOG": ("JOG / JOG axis, degrees", "JOG alone: the key mode, one axis per key (1 to "
            "the robot's number of axes choose the axis, + - or the arrow keys move it a "
            "step, [ ] change the step, q or Esc leaves; HERE P1 then teaches the pose); "
            "JOG axis, degrees moves one axis (the IRB-6's ABB axes 1-5) alone; both with the rectangular jog profile at a quarter of the "
            "axis' speed limit times SPEED"),
    "SETDI": ("SETDI n v", "set the simulated digital input n (1-16) to v (0 or 1), as a "
              "sensor would; DIN(n) and WAITDI see it"),
    "BYE": ("BYE", "leave the REPL (also EXIT, or Ctrl-D on an empty line)"),
    "EXIT": ("EXIT", "leave the REPL (same as BYE)"),
}


@dataclass(frozen=True)
class Section:
    """A Markdown section: heading ``level`` (1-6), ``title`` and ``body`` text."""

    level: int
    title: str
    body: str

    def text(self) -> str:
        return (self.title + "\n" + self.body.strip("\n")).rstrip()


_HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$")
_WORD = re.compile(r"[A-Z][A-Z0-9]*\$?")


def split_sections(markdown: str) -> list:
    """Sections of a Markdown text at its ``#`` headings (not inside ``` fences)."""
    sections, title, level, body = [], None, 0, []
    fence = False
    for line in markdown.splitlines():
        if line.lstrip().startswith("```"):
            fence = not fence
        m = None if fence else _HEADING.match(line)
        if m:
            if title is not None:
                sections.append(Section(level, title, "\n".join(body)))
            level, title, body = len(m.group(1)), m.group(2), []
        elif title is not None:
            body.append(line)
    if title is not None:
        sections.append(Section(level, title, "\n".join(body)))
    return sections


def _words(text: str) -> set:
    return set(_WORD.findall(text.replace("`", " ")))


def find_language_doc() -> Optional[str]:
    """docs/language.md of the source tree, else the packaged copy; None if neither."""
    here = Path(__file__).resolve()
    candidates = [here.parents[2] / "docs" / "language.md"]
    for path in candidates:
        try:
            return path.read_text(encoding="utf-8")
        except OSError:
            pass
    try:
        return resources.files(__package__).joinpath("language.md").read_text("utf-8")
    except (OSError, FileNotFoundError, ModuleNotFoundError):
        return None


class Help:
    """Answers ``HELP`` and ``HELP word``.

    Parameters
    ----------
    markdown : str, optional
        The language reference; default :func:`find_language_doc`.
    form : robolang.lang.machine.RobotForm, optional
        The REPL's robot (``--robot``); a motion's help then starts with its argument list
        on that robot, as the parser's messages give it (the reference's tables show the
        IRB-6's five values; docs/language.md, *Robots*).
    """

    def __init__(self, markdown: Optional[str] = None, form=None):
        self.form = form
        self.markdown = find_language_doc() if markdown is None else markdown
        self.sections = split_sections(self.markdown) if self.markdown else []

    def overview(self) -> str:
        from ..lang.parser import FUNCTIONS, STATEMENT_WORDS

        import textwrap

        lines = ["Commands:"]
        for usage, what in COMMANDS.values():
            wrapped = textwrap.wrap(what, 54) or [""]
            lines.append(f"  {usage:<22} {wrapped[0]}")
            lines.extend(" " * 25 + w for w in wrapped[1:])
        lines.append("")
        lines.append("A line starting with a number is stored in the program (a bare number "
                     "deletes that line);")
        lines.append("anything else runs at once. Ctrl-C stops a running program (CONT "
                     "resumes); Ctrl-D leaves.")
        lines.append("")
        lines.append("Statements: " + " ".join(STATEMENT_WORDS))
        lines.append("Functions:  " + " ".join(FUNCTIONS))
        lines.append("HELP word shows the language reference on one of them.")
        return "\n".join(lines)

    def topic(self, word: str) -> str:
        """The help text for ``word`` (a command, statement, function or heading word)."""
        key = word.strip().strip('"').upper()
        if not key:
            return self.overview()
        parts = []
        robot = self._robot_signature(key)
        if robot:
            parts.append(robot)
        if key in COMMANDS:
            usage, what = COMMANDS[key]
            parts.append(f"{usage}\n  {what}")
        doc = self._from_doc(key)
        if doc:
            parts.append(doc)
        elif key not in COMMANDS:
            sig = _signature(key)
            if sig:
                parts.append(sig)
        if not parts:
            return (f"no help on {word.strip()!r}; HELP alone lists the commands and "
                    f"statements")
        return "\n\n".join(parts)

    def _robot_signature(self, key: str) -> str:
        """``on the UR5: JANG q1 q2 q3 q4 q5 q6 [t]`` for a motion on a chosen robot other
        than the IRB-6; else ""."""
        from ..lang.machine import DEFAULT_FORM, MOTIONS

        if self.form is None or self.form == DEFAULT_FORM or key not in MOTIONS:
            return ""
        names, _ = MOTIONS[key].signature(self.form)
        return f"on the {self.form.label}: {key} {names}"

    def _from_doc(self, key: str) -> str:
        hits = [s for s in self.sections if key in _words(s.title)]
        if hits:
            deepest = max(s.level for s in hits)
            return "\n\n".join(_plain(s.text()) for s in hits if s.level == deepest)
        rows, notes = [], []
        for s in self._statement_sections():
            paras = _paragraphs(s.body)
            for i, para in enumerate(paras):
                if para.startswith("|"):
                    rows.extend(_row(r) for r in para.splitlines() if _row_names(r, key))
                elif para.startswith("```"):
                    continue
                elif _mentions(para, key):
                    notes.append(_with_example(paras, i))
        for s in self.sections:
            paras = _paragraphs(s.body)
            for i, para in enumerate(paras):
                m = re.match(r"\*\*(.+?)\*\*", para)
                if m and key in _words(m.group(1)):
                    notes.append(_with_example(paras, i))
        return "\n\n".join(rows + notes)

    def _statement_sections(self) -> list:
        """The sections under the level-2 heading 'Statements' and the one on values
        (functions), or every section when there is no such heading."""
        out, inside = [], False
        for s in self.sections:
            if s.level <= 2:
                inside = bool(_words(s.title) & {"STATEMENTS", "VALUES", "EXPRESSIONS"}) or \
                    bool(re.search(r"statements|expressions", s.title, re.IGNORECASE))
            if inside:
                out.append(s)
        return out or list(self.sections)


def _paragraphs(body: str) -> list:
    """Paragraphs, tables and bullets of a section body (a bullet is its own paragraph)."""
    out, cur = [], []
    for line in body.splitlines():
        starts_bullet = bool(re.match(r"^[-*] ", line))
        if not line.strip() or starts_bullet:
            if cur:
                out.append("\n".join(cur))
            cur = [] if not line.strip() else [line]
            continue
        cur.append(line)
    if cur:
        out.append("\n".join(cur))
    return [p.strip() for p in out if p.strip()]


def _with_example(paras: list, i: int) -> str:
    """Paragraph ``i`` as plain text; one that ends with ``:`` brings the table or example
    that follows it, so a HELP text never stops in the middle of a sentence."""
    text = _plain(paras[i])
    if not text.endswith(":") or i + 1 >= len(paras):
        return text
    nxt = paras[i + 1]
    if nxt.startswith("```"):
        body = [ln for ln in nxt.splitlines()[1:] if not ln.startswith("```")]
        return text + "\n\n" + "\n".join("    " + ln for ln in body)
    if nxt.startswith("|"):
        rows = [r for r in nxt.splitlines() if not set(r.replace("|", "").strip()) <= set("-: ")]
        return text + "\n\n" + "\n".join(
            "    " + " | ".join(_plain(c) for c in _cells(r)) for r in rows)
    return text


def _cells(row: str) -> list:
    """Cells of a Markdown table row (a ``|`` inside a code span does not split)."""
    cells, cur, code = [], "", False
    for ch in row.strip().strip("|"):
        if ch == "`":
            code = not code
        if ch == "|" and not code:
            cells.append(cur.strip())
            cur = ""
        else:
            cur += ch
    cells.append(cur.strip())
    return cells


def _row_names(row: str, key: str) -> bool:
    """A table row whose first cell's code spans start with ``key`` (``JPOS x y ...``,
    ``GOSUB n` / `RETURN``, ``[LET] name = expr``)."""
    if set(row.replace("|", "").strip()) <= set("-: "):
        return False
    first = _cells(row)[0]
    for code in re.findall(r"`([^`]*)`", first):
        words = code.replace("[", " ").replace("]", " ").split()
        if words and words[0].upper().rstrip("(") == key:
            return True
    return False


def _mentions(para: str, key: str) -> bool:
    """A bullet or paragraph that is about ``key``: it starts with it, or names it as a
    function ``KEY(``."""
    head = re.sub(r"^[-*]\s+", "", para).lstrip("`*")
    return head.upper().startswith(key + ":") or head.upper().startswith(key + " ") \
        or re.search(r"`" + re.escape(key) + r"\(", para, re.IGNORECASE) is not None


def _row(row: str) -> str:
    cells = [_plain(c) for c in _cells(row)]
    out = cells[0]
    for c in cells[1:]:
        if c:
            out += "\n    " + c
    return out


def _plain(text: str) -> str:
    """Markdown emphasis and code marks removed (the terminal shows plain text); a fenced
    block (```console …```) becomes its lines indented by four spaces, without the fences."""
    out, fence, prose = [], None, []

    def flush():
        if prose:
            t = re.sub(r"\*\*(.+?)\*\*", r"\1", "\n".join(prose))
            t = re.sub(r"(?<![\w*])\*(?!\s)(.+?)(?<!\s)\*(?![\w*])", r"\1", t)
            out.append(t.replace("`", ""))
            prose.clear()

    for line in text.split("\n"):
        m = _FENCE.match(line)
        if fence is None and m:
            flush()
            fence = m.group(1)
        elif fence is not None and line.strip().startswith(fence):
            fence = None
        elif fence is not None:
            out.append("    " + line if line.strip() else "")
        else:
            prose.append(line)
    flush()
    return "\n".join(out)


_FENCE = re.compile(r"^\s*(`{3,}|~{3,})")


def _signature(key: str) -> str:
    from ..lang.parser import FUNCTIONS, SIGNATURES, STATEMENT_WORDS

    if key in SIGNATURES:
        return f"{key} {SIGNATURES[key][0]}".replace(" [", " [")
    if key in FUNCTIONS:
        return f"{key}(x) — a built-in function"
    if key in STATEMENT_WORDS:
        return f"{key} — a statement (docs/language.md is not installed)"
    return ""
