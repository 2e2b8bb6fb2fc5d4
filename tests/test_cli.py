"""The `robolang` command as users run it: exit codes, messages, no tracebacks."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def robolang(*args, cwd=ROOT, timeout=300):
    return subprocess.run([sys.executable, "-m", "robolang", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=timeout)


def test_check_passes_the_thesis_program():
    p = robolang("check", "programs/thesis.rob", "--no-cache")
    assert p.returncode == 0, p.stdout + p.stderr
    assert "thesis.rob: OK, 2 motions checked, nothing moved" in p.stdout


def test_check_lists_every_problem_with_its_line():
    p = robolang("check", "programs/fails_check.rob", "--no-cache")
    assert p.returncode == 1
    for code in ("?OUT OF REACH IN 20", "?TIME TOO SHORT IN 30", "?TOO FAST IN 35",
                 "?LIMIT IN 40", "?VIA MISMATCH IN 60"):
        assert code in p.stdout
    assert "Traceback" not in p.stdout + p.stderr


def test_syntax_error_is_file_line_column_with_caret_and_hint(tmp_path):
    bad = tmp_path / "bad.rob"
    bad.write_text("10 IPRETRAJ\n20 JPOS 800 0 1000 5\n30 STOP\n")
    for cmd in ("run", "check"):
        p = robolang(cmd, str(bad), "--no-cache")
        assert p.returncode == 1
        assert f"{bad}:2:" in p.stderr
        assert "JPOS takes x y z t4 t5 [t] (5 or 6 values), got 4" in p.stderr
        assert "^" in p.stderr and "Traceback" not in p.stderr


def test_usage_errors_exit_2(tmp_path):
    assert robolang("run").returncode == 2
    assert robolang("run", str(tmp_path / "missing.rob")).returncode == 2
    assert robolang("run", "programs/thesis.rob", "--server", "nonsense").returncode == 2
    assert robolang("frobnicate").returncode == 2


def test_run_thesis_reaches_its_last_target(tmp_path):
    p = robolang("run", "programs/thesis.rob", "--cache-dir", str(tmp_path / "c"))
    assert p.returncode == 0, p.stderr
    assert "motions 2 (0 on fallback" in p.stdout and "cache 0 hits, 2 misses" in p.stdout
    # the second run computes nothing: both motions come from the disk cache
    p2 = robolang("run", "programs/thesis.rob", "--cache-dir", str(tmp_path / "c"))
    assert p2.returncode == 0 and "cache 2 hits, 0 misses" in p2.stdout
    cleared = robolang("cache", "clear", "--cache-dir", str(tmp_path / "c"))
    assert cleared.returncode == 0 and "removed 2 cached trajectories" in cleared.stdout


def test_target_command_prints_the_pose():
    p = robolang("target", "928.58", "0", "1122.93", "5.97", "-78.21")
    assert p.returncode == 0
    assert "within joint limits: yes" in p.stdout
    assert "21.390" in p.stdout  # a2 of the thesis' first target, ABB degrees


@pytest.mark.parametrize("cmd", [["--help"], ["run", "--help"], ["serve", "--help"],
                                 ["view", "--help"], ["repl", "--help"]])
def test_help_works(cmd):
    p = robolang(*cmd)
    assert p.returncode == 0 and "usage:" in p.stdout


def test_an_internal_error_is_reported_without_a_traceback(tmp_path):
    """Even a bug reaches the user as one line that says it is a bug (ROBOLANG_DEBUG shows it)."""
    import os
    env = dict(os.environ, ROBOLANG_DEBUG="")
    bad = tmp_path / "x.rob"
    bad.write_text("10 PRINT 1\n")
    # a directory where the cache directory's parent should be is a user mistake, handled;
    # here we only assert the command never prints a traceback for a list of odd inputs
    for args in (["run", str(bad), "--cache-dir", str(bad)], ["check", str(tmp_path)],
                 ["view", str(bad)]):
        p = subprocess.run([sys.executable, "-m", "robolang", *args], cwd=ROOT, env=env,
                           capture_output=True, text=True, timeout=120)
        assert "Traceback" not in p.stdout + p.stderr, (args, p.stderr)


def test_run_against_a_separately_started_server(tmp_path):
    """`robolang serve` in one process, `robolang run --server HOST:PORT` in another."""
    import re
    server = subprocess.Popen([sys.executable, "-m", "robolang", "serve", "--port", "0"],
                              cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = server.stdout.readline()
        found = re.search(r"listening on (127\.0\.0\.1:\d+)", line)
        assert found, line
        p = robolang("run", "programs/thesis.rob", "--trace", "--server", found.group(1),
                     "--cache-dir", str(tmp_path / "c"))
        assert p.returncode == 0, p.stderr
        assert p.stdout.count("server (cache miss)") == 2
        assert "0 on fallback" in p.stdout
    finally:
        server.terminate()
        assert server.wait(timeout=10) == 0
