"""Every command-and-output example in README.md and docs/*.md, run and compared exactly.

The format is a contract (docs/architecture.md, "Examples in the docs"):

- an example is a fenced block whose info string is ``console``;
- each line that starts with ``$ `` is a command, run from the repository root:
  ``robolang ARGS`` or ``python3 -m robolang ARGS`` (run as ``python -m robolang ARGS`` with
  the interpreter running the tests), standard input empty — or, for the REPL's piped mode,
  ``printf 'TEXT' | robolang ARGS``, where ``TEXT`` (with ``\\n``, ``\\t``, ``\\\\``, ``\\'``
  escapes) is standard input;
- the lines after a command, up to the next ``$ `` line or the end of the block, are its
  expected standard output and standard error together, in the order written (the command
  runs unbuffered), compared exactly after trailing white space is stripped from every line
  and from the end;
- a block is skipped only with ``<!-- docs-test: skip (reason) -->`` on the line before its
  opening fence (for what cannot run here: an interactive session, ``serve``, ``--view``).

The commands of one block share a fresh, empty user cache and data directory (so a block
can show a cache miss and then a hit), and the exit status is not compared. A block with
``$ `` lines under any other info string is an error, so an example cannot escape the test by
its fence.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
FENCE = re.compile(r"^(`{3,}|~{3,})\s*(\S*)")
SKIP = re.compile(r"^<!--\s*docs-test:\s*skip\s*\((.+)\)\s*-->\s*$")
TIMEOUT_S = 300


@dataclass
class Command:
    line: int            #: 1-based line of the ``$ `` line in its file
    text: str            #: the command after ``$ ``
    expected: list[str] = field(default_factory=list)


@dataclass
class Block:
    path: Path
    line: int            #: 1-based line of the opening fence
    info: str
    skip: str | None     #: the reason given in the skip comment, or None
    commands: list[Command]

    @property
    def id(self) -> str:
        return f"{self.path.relative_to(ROOT)}:{self.line}"


def blocks(path: Path) -> list[Block]:
    """The fenced blocks of a Markdown file that hold ``$ `` lines."""
    lines = path.read_text(encoding="utf-8").splitlines()
    found, i = [], 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        fence, info, start = m.group(1), m.group(2), i
        body = []
        i += 1
        while i < len(lines) and not lines[i].startswith(fence):
            body.append((i + 1, lines[i]))
            i += 1
        i += 1  # the closing fence
        commands: list[Command] = []
        for lineno, text in body:
            if text.startswith("$ "):
                commands.append(Command(lineno, text[2:].strip()))
            elif commands:
                commands[-1].expected.append(text)
        if not commands:
            continue
        skip = SKIP.match(lines[start - 1]) if start else None
        found.append(Block(path, start + 1, info, skip.group(1) if skip else None, commands))
    return found


ALL = [b for p in DOCS for b in blocks(p)]


def _printf(fmt: str) -> str:
    """The text ``printf FMT`` writes, for the escapes the docs use (no ``%`` conversions)."""
    if "%" in fmt.replace("%%", ""):
        raise ValueError(f"printf conversions are not supported in docs examples: {fmt!r}")
    out, i = [], 0
    escapes = {"n": "\n", "t": "\t", "\\": "\\", "'": "'", '"': '"'}
    while i < len(fmt):
        c = fmt[i]
        if c == "\\" and i + 1 < len(fmt) and fmt[i + 1] in escapes:
            out.append(escapes[fmt[i + 1]])
            i += 2
        else:
            out.append(c)
            i += 1
    return "".join(out).replace("%%", "%")


def argv_and_stdin(command: str) -> tuple[list[str], str]:
    """The argument vector (with this interpreter) and standard input of a docs command."""
    stdin = ""
    if "|" in command:
        left, _, right = command.partition("|")
        words = shlex.split(left)
        if len(words) != 2 or words[0] != "printf":
            raise ValueError(f"only `printf 'TEXT' | robolang ...` may pipe: {command!r}")
        stdin, command = _printf(words[1]), right
    words = shlex.split(command)
    if words[:1] == ["robolang"]:
        args = words[1:]
    elif words[:3] in (["python3", "-m", "robolang"], ["python", "-m", "robolang"]):
        args = words[3:]
    else:
        raise ValueError(f"a docs command runs `robolang ...` or `python3 -m robolang ...`, "
                         f"got {command!r}")
    return [sys.executable, "-m", "robolang", *args], stdin


def normalise(text: str) -> str:
    return "\n".join(line.rstrip() for line in text.splitlines()).rstrip()


def test_docs_have_examples():
    """The test finds the examples (a parser that finds none would pass everything)."""
    assert [b for b in ALL if b.info == "console" and b.skip is None]


def test_every_command_block_is_console():
    wrong = [f"{b.id} (info string {b.info!r})" for b in ALL if b.info != "console"]
    assert not wrong, ("blocks with `$ ` command lines must be fenced ```console so "
                       "tests/test_docs.py runs them: " + ", ".join(wrong))


@pytest.mark.parametrize("block", [b for b in ALL if b.info == "console"],
                         ids=lambda b: b.id)
def test_console_example(block: Block, tmp_path):
    if block.skip is not None:
        pytest.skip(block.skip)
    env = dict(os.environ, PYTHONHASHSEED="0", PYTHONUNBUFFERED="1", NO_COLOR="1",
               XDG_CACHE_HOME=str(tmp_path / "cache"), XDG_DATA_HOME=str(tmp_path / "data"),
               XDG_CONFIG_HOME=str(tmp_path / "config"))
    env.pop("ROBOLANG_DEBUG", None)
    for cmd in block.commands:
        argv, stdin = argv_and_stdin(cmd.text)
        proc = subprocess.run(argv, cwd=ROOT, env=env, input=stdin, text=True,
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                              timeout=TIMEOUT_S)
        where = f"{block.path.relative_to(ROOT)}:{cmd.line}: $ {cmd.text}"
        assert normalise(proc.stdout) == normalise("\n".join(cmd.expected)), where


# --- the parser of the contract itself -------------------------------------------------


def test_parser_reads_the_contract(tmp_path):
    md = tmp_path / "x.md"
    md.write_text("text\n"
                  "```console\n$ robolang check a.rob\nout 1\n  out 2  \n$ robolang x\n```\n"
                  "<!-- docs-test: skip (interactive) -->\n"
                  "```console\n$ robolang repl\n> PRINT 1\n```\n"
                  "```\n$ robolang y\n```\n"
                  "```python\nprint(1)\n```\n", encoding="utf-8")
    got = blocks(md)
    assert [(b.line, b.info, b.skip) for b in got] == [
        (2, "console", None), (9, "console", "interactive"), (13, "", None)]
    first = got[0].commands
    assert [(c.line, c.text, c.expected) for c in first] == [
        (3, "robolang check a.rob", ["out 1", "  out 2  "]), (6, "robolang x", [])]


def test_commands_map_to_this_interpreter():
    exe = [sys.executable, "-m", "robolang"]
    assert argv_and_stdin("robolang run 'a b.rob' --trace") == ([*exe, "run", "a b.rob",
                                                                 "--trace"], "")
    assert argv_and_stdin("python3 -m robolang check x.rob") == ([*exe, "check", "x.rob"], "")
    assert argv_and_stdin(r"printf 'PRINT 1\n10 PRINT \"x\"\n' | robolang") == (
        exe, 'PRINT 1\n10 PRINT "x"\n')
    with pytest.raises(ValueError):
        argv_and_stdin("rm -rf /tmp/x")
    with pytest.raises(ValueError):
        argv_and_stdin("cat f | robolang")


def test_normalise_strips_trailing_space_only():
    assert normalise("a  \n  b\t\n\n") == "a\n  b"
    assert normalise("a\n b") != normalise("a\nb")


# --- the sub-commands are all documented ------------------------------------------------

#: The sub-commands, as docs/cli.md's table names them.
CLI_DOC = (ROOT / "docs" / "cli.md").read_text(encoding="utf-8")
DOCUMENTED = re.findall(r"^\| `robolang (\w+)", CLI_DOC, re.M)


def test_cli_md_documents_every_sub_command_robolang_has():
    help_text = subprocess.run([sys.executable, "-m", "robolang", "--help"], cwd=ROOT,
                               capture_output=True, text=True, timeout=60).stdout
    listed = set(re.findall(r"^ {4}(\w+) {2,}", help_text, re.M))
    assert listed, help_text
    assert listed <= set(DOCUMENTED), f"not in docs/cli.md: {sorted(listed - set(DOCUMENTED))}"


@pytest.mark.parametrize("name", DOCUMENTED)
def test_every_documented_sub_command_exists_and_is_in_the_readme(name):
    p = subprocess.run([sys.executable, "-m", "robolang", name, "--help"], cwd=ROOT,
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 0 and "usage:" in p.stdout, p.stderr
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert f"robolang {name}" in readme or (name == "repl" and "`repl`" in readme)


# --- HELP: complete, from docs/language.md ------------------------------------------------

LANGUAGE = (ROOT / "docs" / "language.md").read_text(encoding="utf-8")


def _help_words():
    from robolang.lang.parser import FUNCTIONS, STATEMENT_WORDS
    return sorted(set(STATEMENT_WORDS) | set(FUNCTIONS) | {"TACC", "LIMITS"})


@pytest.mark.parametrize("word", _help_words())
def test_help_on_every_statement_and_function_is_complete_and_from_the_docs(word):
    """HELP word is docs/language.md's own text (not the fallback signature), and no
    paragraph of it stops at a colon without the example or table it announces."""
    from robolang.repl.help import Help, _plain
    text = Help(LANGUAGE).topic(word)
    assert "no help on" not in text and "built-in function" not in text
    assert "is not installed" not in text
    plain = _plain(LANGUAGE)
    paras = text.split("\n\n")
    for i, para in enumerate(paras):
        if para.rstrip().endswith(":"):
            assert i + 1 < len(paras) and paras[i + 1].startswith("    "), (word, para)
        for line in para.splitlines():
            if line.strip() and not line.startswith("    "):
                assert line.strip() in plain, (word, line)


def test_every_meaning_in_the_language_tables_is_a_sentence():
    """The "meaning" cells HELP shows (docs/language.md's statement tables) end with a period."""
    from robolang.repl.help import _cells
    bad, column = [], None
    for line in LANGUAGE.splitlines():
        if not line.startswith("|"):
            column = None
            continue
        cells = _cells(line)
        if column is None:
            column = cells.index("meaning") if "meaning" in cells else -1
        elif column >= 0 and not set(line) <= set("|-: "):
            if not cells[column].rstrip().endswith("."):
                bad.append(line)
    assert not bad, "\n".join(bad)


def test_every_repl_command_of_help_is_in_repl_md():
    from robolang.repl.help import COMMANDS
    repl_md = (ROOT / "docs" / "repl.md").read_text(encoding="utf-8")
    missing = [c for c in COMMANDS if not re.search(r"^\| `" + c + r"\b", repl_md, re.M)
               and f"`{c}`" not in repl_md]
    assert not missing


def _limits_table():
    """docs/language.md's LIMITS table: rows (lo, hi, speed, acceleration, torque)."""
    import numpy as np
    assert LANGUAGE.count("### Joint limits") == 1       # one table, not two
    i = LANGUAGE.index("### Joint limits in language units (LIMITS)")
    rows = [r for r in LANGUAGE[i:].splitlines() if re.match(r"^\| \d ", r)][:5]
    assert len(rows) == 5
    table = []
    for r in rows:
        cells = [c.strip() for c in r.strip("|").split("|")]
        lo, hi = (float(v.replace("−", "-")) for v in cells[1].split("…"))
        table.append([lo, hi, *map(float, cells[2:5])])
    return np.array(table)


def test_language_md_joint_limits_are_what_the_check_enforces():
    """The positions of the LIMITS table, tried on the controller's check (not read from
    the constants): a JANG 0.5° inside each limit passes, 0.5° outside is ?LIMIT naming the
    joint, the angle and the table's limits."""
    from robolang.control import Controller
    from robolang.errors import MotionRefused
    table = _limits_table()
    names = ["waist", "shoulder", "elbow", "wrist bend", "wrist roll"]
    c = Controller(check_only=True, output=lambda s: None)
    try:
        for k in range(5):
            for limit, inward in ((table[k, 0], 0.5), (table[k, 1], -0.5)):
                q = [0.0] * 5
                q[k] = limit + inward
                c.jang(q, None)                          # inside: passes
                q[k] = limit - inward
                with pytest.raises(MotionRefused) as e:
                    c.jang(q, None)
                assert e.value.kind.code == "LIMIT"
                assert (f"joint '{names[k]}' {q[k]:g} deg is outside its limits "
                        f"{table[k, 0]:.2f} … {table[k, 1]:.2f} deg") in str(e.value)
                c.jang([0.0] * 5, None)
        # and the speeds, accelerations and torques the controller's model checks
        import numpy as np
        r = c.robot
        np.testing.assert_allclose(np.degrees(r.qd_max), table[:, 2])
        np.testing.assert_allclose(np.degrees(r.qdd_max), table[:, 3])
        np.testing.assert_allclose(r.tau_max, table[:, 4])
    finally:
        c.close()


def test_language_md_joint_limits_are_the_robots():
    """docs/language.md's LIMITS table states the numbers the IRB-6 model checks."""
    import numpy as np
    from robolang.robot import irb6
    table = _limits_table()
    np.testing.assert_array_equal(table[:, 0], irb6.QLIM_ABB_DEG[0])
    np.testing.assert_array_equal(table[:, 1], irb6.QLIM_ABB_DEG[1])
    np.testing.assert_array_equal(table[:, 2], irb6.QD_MAX_DEG)
    np.testing.assert_array_equal(table[:, 3], irb6.QDD_MAX_DEG)
    np.testing.assert_array_equal(table[:, 4], irb6.TAU_MAX)


def test_repl_md_default_plant_is_the_repls():
    """repl.md's --plant default is what `robolang repl` and `Repl()` use, as `robolang run`."""
    import argparse
    import inspect

    from robolang import app
    from robolang.repl import add_repl_arguments
    from robolang.repl.session import Repl
    repl_md = (ROOT / "docs" / "repl.md").read_text(encoding="utf-8")
    documented = re.search(r"^\| `--plant` \|.*\(default `([\w+]+)`", repl_md, re.M).group(1)
    defaults = []
    for add in (add_repl_arguments, app.add_run_arguments):
        p = argparse.ArgumentParser()
        add(p)
        defaults.append(p.get_default("plant"))
    defaults.append(inspect.signature(Repl).parameters["plant"].default)
    assert defaults == [documented] * 3


# --- code and docs speak of what the code does, not of how it was made -------------------

#: Words of the development process (built from parts so this file does not match itself).
PROCESS = re.compile(r"(?i:\bissu" + r"e( [0-9]|'s)|\brevie" + r"w(er|s? fix))|\bSP" + r"EC\b")


def test_no_comment_or_doc_speaks_of_the_development_process():
    files = [p for d in ("robolang", "tests", "benchmarks", "tools", "docs")
             for p in (ROOT / d).rglob("*") if p.suffix in (".py", ".md", ".lark")]
    files.append(ROOT / "README.md")
    hits = []
    for path in files:
        if path.is_symlink():
            continue
        for i, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if PROCESS.search(line):
                hits.append(f"{path.relative_to(ROOT)}:{i}: {line.strip()[:100]}")
    assert not hits, "cite docs/ for rules instead:\n" + "\n".join(hits)


def test_readme_python_example_runs():
    """README.md's Python API example runs as written."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    code = re.findall(r"^```python\n(.*?)^```", readme, re.M | re.S)
    assert code
    for block in code:
        namespace: dict = {}
        exec(compile(block, "README.md", "exec"), namespace)  # noqa: S102 - our own example
        if "tau" in namespace:
            assert namespace["tau"].shape == (5,)


# --- every word of the language has a checked example in docs/language.md ----------------

def _checked_programs(path: Path) -> list[str]:
    """The program text the ``console`` examples of ``path`` run: the ``.rob`` files of
    their commands, the REPL input they pipe in and the files that input LOADs."""
    texts = []
    for block in blocks(path):
        if block.info != "console" or block.skip is not None:
            continue
        for cmd in block.commands:
            argv, stdin = argv_and_stdin(cmd.text)
            texts.append(stdin)
            files = [a for a in argv if a.endswith(".rob")]
            files += re.findall(r'LOAD\s+"([^"]+)"', stdin, re.I)
            texts += [(ROOT / f).read_text(encoding="utf-8") for f in files]
    return texts


def _words_of_examples(path: Path) -> set[str]:
    from robolang.lang import tokenize
    words = set()
    for text in _checked_programs(path):
        for line in text.splitlines():
            for span in tokenize(line):
                if span.kind in ("keyword", "function", "name"):
                    words.add(span.text.upper())
                elif span.kind == "comment" and span.text.upper().startswith("REM"):
                    words.add("REM")              # REM's text is a comment span
    return words


def test_every_statement_and_function_has_a_checked_example_in_language_md():
    """Each statement word of the grammar, each function, and ERR, ERL, JHERE is run by at
    least one ``console`` example of docs/language.md (whose output test_console_example
    compares)."""
    from robolang.lang.parser import FUNCTIONS, STATEMENT_WORDS
    words = set(STATEMENT_WORDS) | set(FUNCTIONS) | {"ERR", "ERL", "JHERE"}
    missing = sorted(words - _words_of_examples(ROOT / "docs" / "language.md"))
    assert not missing, f"no checked example in docs/language.md runs {missing}"
