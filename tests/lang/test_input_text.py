"""Program text: bytes that are not UTF-8, digits that are not ASCII, bidirectional controls
(docs/language.md, "Program text")."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from robolang.errors import InputError
from robolang.lang import ProgramSyntaxError, parse, parse_line
from robolang.repl.files import read_program

ROOT = Path(__file__).resolve().parents[2]


def _cli(*args, cwd):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "robolang", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("command", ["run", "check"])
def test_a_file_that_is_not_utf8_is_named_at_its_byte_with_exit_1(tmp_path, command):
    # line 2 is `20 PRINT "é` (10 ASCII characters and é, two bytes) and then 0xff:
    # the byte sits in column 12, counted in characters
    (tmp_path / "p.rob").write_bytes(b'10 PRINT "x"\n20 PRINT "\xc3\xa9\xff"\n30 END\n')
    p = _cli(command, "p.rob", "--no-cache", cwd=tmp_path)
    assert p.returncode == 1, p.stderr
    assert p.stderr.splitlines()[0] == "p.rob:2:12: not UTF-8 text (byte 0xff)"
    assert "codec" not in p.stderr and "Traceback" not in p.stderr


def test_decode_program_positions():
    from robolang.lang.parser import ProgramTextError, decode_program
    with pytest.raises(ProgramTextError) as e:
        decode_program(b"\xfe", "a.rob")
    assert str(e.value) == "a.rob:1:1: not UTF-8 text (byte 0xfe)"
    assert (e.value.line, e.value.column, e.value.byte) == (1, 1, 0xFE)
    assert decode_program("10 PRINT \"é\"\n".encode(), "a.rob") == "10 PRINT \"é\"\n"


def test_repl_load_of_a_file_that_is_not_utf8(tmp_path):
    f = tmp_path / "q.rob"
    f.write_bytes(b"10 REM \x80\n")
    with pytest.raises(InputError, match=r"q.rob:1:8: not UTF-8 text \(byte 0x80\)"):
        read_program(f)


@pytest.mark.parametrize("digits", ["\u0661\u0662",          # Arabic-Indic 12
                                    "\uff11\uff12",          # fullwidth 12
                                    "1\u0662",               # mixed
                                    "\u0967.5"])             # Devanagari 1 .5
def test_only_ascii_digits_make_numbers(digits):
    with pytest.raises(ProgramSyntaxError):
        parse_line(f"10 X = {digits}")
    with pytest.raises(ProgramSyntaxError):
        parse_line(f"10 GOTO {digits}")


def test_ascii_numbers_still_parse():
    line = parse_line("10 X = 12.5E1")
    assert line.number == 10 and len(line.stmts) == 1


@pytest.mark.parametrize("ch", ["\u202e", "\u202a", "\u2066", "\u2069", "\u200f", "\u061c"])
def test_bidirectional_controls_are_refused_at_their_column(ch):
    text = f'10 PRINT "abc{ch}def"'
    with pytest.raises(ProgramSyntaxError) as e:
        parse(text, "b.rob")
    err = e.value
    assert (err.line, err.column) == (1, 14)
    assert f"U+{ord(ch):04X}" in str(err) and ch not in str(err)     # shown escaped, never raw


def test_bidirectional_control_in_a_comment_is_refused_too():
    with pytest.raises(ProgramSyntaxError, match="U\\+202E"):
        parse_line("10 PRINT 1 ' \u202e")
