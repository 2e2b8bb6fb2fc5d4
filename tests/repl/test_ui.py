"""Highlighting, completion and help text of the REPL (no robot needed)."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st
from prompt_toolkit.completion import CompleteEvent
from prompt_toolkit.document import Document

from robolang.repl.help import Help, split_sections
from robolang.repl.machine import NoMachine
from robolang.repl.session import Repl
from robolang.repl.ui import RobolangCompleter, highlight


def styles(text):
    """{substring: style} of the highlighted fragments."""
    return {t: s for s, t in highlight(text)}


def test_highlight_kinds():
    h = styles('10 JPOS 800 -5 X 0 0 1 : PRINT "a b" \' note')
    assert h["10"] == "class:rl.lineno"
    assert h["JPOS"] == "class:rl.keyword" and h["PRINT"] == "class:rl.keyword"
    assert h["800"] == "class:rl.number" and h["X"] == "class:rl.name"
    assert h['"a b"'] == "class:rl.string" and h["' note"] == "class:rl.comment"
    assert styles("REM all of this")["REM all of this"] == "class:rl.comment"
    assert styles("PRINT SIN(30)")["SIN"] == "class:rl.function"
    assert styles("LIST 10-20")["LIST"] == "class:rl.command"
    h = styles('10 PRINT "not closed yet')            # typing a string: PRINT stays a keyword
    assert h["PRINT"] == "class:rl.keyword" and h['"not closed yet'] == "class:rl.string"


def test_highlight_marks_the_syntax_error():
    frags = highlight("10 JPOS 800 0 1000 5 -78 2 7")
    bad = [t for s, t in frags if s == "class:rl.error"]
    assert bad == ["7"]                           # the extra seventh value
    frags = highlight("20 PRNT 1")
    assert [t for s, t in frags if s == "class:rl.error"] == ["PRNT"]
    assert [t for s, t in highlight("10 FOR I = 1 TI 3") if s == "class:rl.error"] == ["TI"]
    # a line still being typed is not an error yet
    for unfinished in ("FOR I = 1", "10 JPOS 800 0 1000", "PRI", "10 GOS", "PRINT (1 +"):
        assert not any(s == "class:rl.error" for s, _ in highlight(unfinished)), unfinished
    assert not any(s == "class:rl.error" for s, _ in highlight("10 FOR I = 1 TO 3"))
    assert not any(s == "class:rl.error" for s, _ in highlight("RENUM 100,10"))


@settings(max_examples=200, deadline=None)
@given(st.text(alphabet=st.characters(codec="utf-8", exclude_categories=("Cs",)), max_size=60))
def test_highlight_covers_the_line_and_never_raises(text):
    text = text.replace("\n", " ")
    assert "".join(t for _, t in highlight(text)) == text


def _repl():
    return Repl(machine=NoMachine("not needed here"), write=lambda t, s="": None)


def complete(repl, text, requested=False):
    c = RobolangCompleter(repl)
    return [(x.text, x.start_position) for x in
            c.get_completions(Document(text), CompleteEvent(completion_requested=requested))]


def test_completion_of_statements_commands_variables_and_lines():
    repl = _repl()
    for t in ("10 JPOS 800 0 1000 5 -78 2", "20 COUNT = 1", "30 GOSUB 10"):
        repl.handle(t)
    repl.handle("FEED = 3")
    assert complete(repl, "jp") == [("JPOS", -2)]
    assert ("RENUM", -2) in complete(repl, "re") and ("RETURN", -2) in complete(repl, "re")
    assert ("RENUM", -2) not in complete(repl, "40 re")      # no commands in program lines
    assert ("COUNT", -2) in complete(repl, "PRINT co") and ("COS", -2) in complete(repl, "PRINT co")
    assert complete(repl, "PRINT FE") == [("FEED", -2)]       # a variable set in immediate mode
    assert complete(repl, "40 GOTO ", requested=True) == [("10", 0), ("20", 0), ("30", 0)]
    assert complete(repl, "40 GOSUB 2") == [("20", -1)]
    assert complete(repl, "LIST 3") == [("30", -1)]
    assert complete(repl, "40 IF COUNT > 1 TH") == [("THEN", -2)]
    assert complete(repl, "40 IF COUNT > 1 THEN pr") == [("PRINT", -2)]
    assert complete(repl, "40 FOR I = 1 ", requested=True)[0][0] in ("COUNT", "I", "FEED")
    assert complete(repl, 'PRINT "co') == []                  # not inside a string
    assert complete(repl, "10 REM co") == [] and complete(repl, "PRINT 1 ' co") == []
    assert complete(repl, "") == []                           # nothing unless asked
    assert complete(repl, "10 ") == []


def test_help_sections_from_markdown():
    md = "# T\nintro\n## Statements\n| s | m |\n|---|---|\n| `FOO x` | does foo |\n" \
         "```\n# not a heading\n```\n### BAR\nbar text\n"
    secs = split_sections(md)
    assert [s.title for s in secs] == ["T", "Statements", "BAR"]
    h = Help(md)
    assert h.topic("foo") == "FOO x\n    does foo"
    assert h.topic("BAR") == "BAR\nbar text"
    assert "LIST [from[-to]]" in h.topic("LIST")


def test_help_reads_the_language_reference():
    h = Help()
    assert h.markdown, "docs/language.md (or the packaged copy) was not found"
    jpos = h.topic("JPOS")
    assert jpos.startswith("JPOS x y z t4 t5 t") and "joint space" in jpos
    assert "GOSUB n / RETURN" in h.topic("RETURN")
    assert "SIN(a)" in h.topic("SIN")
