"""The real entry point: ``python -m robolang`` (no arguments → the REPL) under a
pseudo-terminal, driven with pexpect; and piped standard input."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

pexpect = pytest.importorskip("pexpect")

ROOT = Path(__file__).resolve().parents[2]
ANSI = re.compile(r"\x1b\[[0-9;?]*[A-Za-z]|\x1b[()][A-Z0-9]|\r")


class Terminal:
    """A tiny terminal: answers prompt-toolkit's cursor-position requests (so it draws
    its bottom toolbar) and matches patterns in the output with escapes removed."""

    def __init__(self, child):
        self.child = child
        self.raw = ""
        self.pos = 0

    def wait(self, pattern: str, timeout: float = 30.0):
        rx = re.compile(pattern)
        end = time.monotonic() + timeout
        while True:
            text = ANSI.sub("", self.raw)
            m = rx.search(text, self.pos)
            if m:
                self.pos = m.end()
                return m
            if time.monotonic() > end:
                raise AssertionError(f"no {pattern!r} in the output; got {text[self.pos:]!r}")
            try:
                chunk = self.child.read_nonblocking(4096, timeout=0.1)
            except pexpect.TIMEOUT:
                continue
            if "\x1b[6n" in chunk:
                self.child.send("\x1b[1;1R")
            self.raw += chunk

    def wait_exit(self, timeout: float = 30.0) -> str:
        """Read (answering cursor requests) until the program exits; the rest of the
        output without escapes."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            try:
                chunk = self.child.read_nonblocking(4096, timeout=0.1)
            except pexpect.TIMEOUT:
                continue
            except pexpect.EOF:
                self.child.wait()
                return ANSI.sub("", self.raw)[self.pos:]
            if "\x1b[6n" in chunk:
                self.child.send("\x1b[1;1R")
            self.raw += chunk
        raise AssertionError(f"still running; output {ANSI.sub('', self.raw)[self.pos:]!r}")


def clean_env(tmp_path, **extra) -> dict:
    """The user's data and cache directories under ``tmp_path`` (no pollution)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT), XDG_DATA_HOME=str(tmp_path / "data"),
               XDG_CACHE_HOME=str(tmp_path / "cache"), **extra)
    env.pop("NO_COLOR", None)
    env.pop("ROBOLANG_CACHE", None)
    return env


def spawn(tmp_path, *args):
    env = clean_env(tmp_path, TERM="xterm")
    child = pexpect.spawn(sys.executable, ["-m", "robolang", *args,], cwd=str(tmp_path),
                          env=env, encoding="utf-8", timeout=30, dimensions=(30, 120))
    return child, Terminal(child)


def test_python_m_robolang_opens_the_repl_on_a_terminal(tmp_path):
    child, term = spawn(tmp_path)
    try:
        term.wait(r"BYE or Ctrl-D leaves")
        term.wait(r"server off .* robot idle")           # the bottom toolbar
        child.sendline("PRINT 2*3")
        term.wait(r"\n6\n")
        child.sendline('10 PRINT "hello"')
        child.sendline("LIST")
        term.wait(r'\n10 PRINT "hello"\n')
        child.sendline("BYE")
        term.wait_exit()
    finally:
        child.close()
    assert child.exitstatus == 0
    # the history went to the user's data directory
    assert 'PRINT 2*3' in (tmp_path / "data" / "robolang" / "history").read_text()


def test_the_banner_names_the_robot_of_the_session(tmp_path):
    """``robolang repl --robot ur5`` on a terminal says which robot it drives, and JHERE
    gives its six joint angles (its home pose, docs/robots.md: 0 -90 90 -90 -90 0)."""
    child, term = spawn(tmp_path, "repl", "--robot", "ur5")
    try:
        term.wait(r"robolang REPL on the simulated UR5\. HELP lists the commands")
        child.sendline("PRINT JHERE")
        term.wait(r"\n0 -90 90 -90 -90 0\n")
        child.sendline("BYE")
        term.wait_exit()
    finally:
        child.close()
    assert child.exitstatus == 0


def test_ctrl_c_in_the_terminal_breaks_a_running_program(tmp_path):
    history = tmp_path / "hist"
    child, term = spawn(tmp_path, "repl", "--realtime", "--no-cache", "--history",
                         str(history))
    try:
        term.wait(r"BYE or Ctrl-D leaves")
        child.sendline("10 WAIT 30")
        child.sendline('20 PRINT "after"')
        child.sendline("RUN")
        term.wait(r"robot running|RUN\n")
        time.sleep(0.5)
        child.sendintr()                                 # Ctrl-C, a real SIGINT
        term.wait(r"BREAK IN 10\n", timeout=10)
        child.sendline("PRINT 1+1")
        term.wait(r"\n2\n")
        term.wait(r"robot stopped \(CONT\)")                # the prompt is back
        child.sendcontrol("d")                           # Ctrl-D on an empty line
        rest = term.wait_exit()
    finally:
        child.close()
    assert child.exitstatus == 0
    assert "10 WAIT 30" in history.read_text()


def test_piped_stdin_reads_lines_without_prompt(tmp_path):
    script = "PRINT 2*3\n10 PRINT \"x\"; 1\nLIST\nRUN\nPRINT 1/0\nBYE\nPRINT 99\n"
    env = clean_env(tmp_path)
    r = subprocess.run([sys.executable, "-m", "robolang"], input=script, text=True,
                       capture_output=True, cwd=str(tmp_path), env=env, timeout=60)
    assert r.stdout == ('6\n10 PRINT "x"; 1\nx1\n?DIVISION BY ZERO: 1 / 0\n'
                        '    PRINT 1 / 0\n')
    assert r.returncode == 1  # a line failed
    assert "Traceback" not in r.stderr


class Screen:
    """A terminal screen (pyte's emulator) over the child's output: what the user sees,
    after prompt-toolkit's redraws (which rewrite only the characters that changed)."""

    def __init__(self, child):
        import pyte
        self.child = child
        self.screen = pyte.Screen(120, 30)
        self.stream = pyte.Stream(self.screen)

    def text(self) -> str:
        return "\n".join(line.rstrip() for line in self.screen.display)

    def wait(self, pattern: str, timeout: float = 30.0):
        rx = re.compile(pattern)
        end = time.monotonic() + timeout
        while True:
            m = rx.search(self.text())
            if m:
                return m
            if time.monotonic() > end:
                raise AssertionError(f"no {pattern!r} on the screen:\n{self.text()}")
            try:
                chunk = self.child.read_nonblocking(4096, timeout=0.1)
            except pexpect.TIMEOUT:
                continue
            if "\x1b[6n" in chunk:
                row, col = self.screen.cursor.y + 1, self.screen.cursor.x + 1
                self.child.send(f"\x1b[{row};{col}R")
            self.stream.feed(chunk)


def test_jog_mode_moves_one_axis_per_key_and_here_teaches_the_pose(tmp_path):
    # JOG alone: 2 selects the shoulder, three presses of + (1° each) then ← (-1°) leave
    # it at +2°; ] makes the step 10°: the fourth + would pass the limit of 40°, so it
    # stops 0.01° inside it and the next + only says so (docs/repl.md, JOG mode)
    pytest.importorskip("pyte")
    env = clean_env(tmp_path, TERM="xterm")
    child = pexpect.spawn(sys.executable, ["-m", "robolang", "repl", "--no-cache", "--history",
                                           str(tmp_path / "h")], cwd=str(tmp_path), env=env,
                          encoding="utf-8", timeout=30, dimensions=(30, 120))
    screen = Screen(child)
    try:
        screen.wait(r"BYE or Ctrl-D leaves")
        child.sendline("JOG")
        screen.wait(r"JOG axis 1 \(waist\)  step 1°  SPEED 100 %")
        child.send("2")
        screen.wait(r"JOG axis 2 \(shoulder\)")
        for k in "+++":
            child.send(k)
        screen.wait(r"q2 +3\.00")
        child.send("\x1b[D")                             # ←
        screen.wait(r"q2 +2\.00")
        child.send("]")
        screen.wait(r"step 10°")
        for _ in range(4):
            child.send("+")
        screen.wait(r"axis 2 \(shoulder\) stopped at its limit 40\.00 deg")
        screen.wait(r"q2 +39\.99")
        child.send("+")
        screen.wait(r"axis 2 \(shoulder\) is at its limit 40\.00 deg")
        child.send("q")
        screen.wait(r"left JOG mode after 8 moves: joints 0\.00 39\.99 0\.00 0\.00 0\.00 "
                    r"deg; HERE P1 teaches this pose")
        child.sendline("HERE P1")
        # the shoulder alone tilted forward: the tool left home (765, 0, 1150) outwards in
        # the arm's plane (y = 0), and the settled shoulder reads 39.99
        child.sendline('J1 = JHERE : PRINT J1.Q2; " "; P1.Y; " "; P1.X > 765')
        screen.wait(r"\n39\.99 0 1\n")
        child.sendline("BYE")
        child.expect(pexpect.EOF, timeout=30)
    finally:
        child.close()
    assert child.exitstatus == 0


def test_jog_alone_without_a_terminal_says_it_needs_one(tmp_path):
    r = subprocess.run([sys.executable, "-m", "robolang"], input="JOG\nPRINT 1\n", text=True,
                       capture_output=True, cwd=str(tmp_path), env=clean_env(tmp_path),
                       timeout=60)
    assert r.stdout == ("?JOG alone is a key mode and needs a terminal; without one, JOG "
                        "axis, degrees moves an axis (JOG 2, -5)\n1\n")
    assert r.returncode == 1
