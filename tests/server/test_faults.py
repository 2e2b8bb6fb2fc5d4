"""Fault injection: `robolang run` and `check` against a scripted misbehaving server.

Every bad answer (absurd descriptor, truncated, none, one byte per second, wrong shape,
garbage) must become the documented fallback (docs/security.md §2): a warning, the program
goes on, the report is printed; the controller then reconnects (the trace says so) and the
rest of the program gets the server's trajectories again. Each run is a subprocess bounded
by a timeout and ``--server-timeout 1``.
"""

import os
import subprocess
import sys

import pytest

from .faults import BEHAVIOURS, FaultServer

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PROGRAM = """10 IPRETRAJ
20 JPOS 900 0 1000 5 -78 1.0
30 JPOS 800 100 900 5 -78 1.0
40 JPOS 850 0 1000 5 -78 1.0
50 QPRETRAJ
60 STOP
"""


def robolang(*args, cwd):
    env = dict(os.environ, PYTHONPATH=ROOT)
    return subprocess.run([sys.executable, "-m", "robolang", *args], capture_output=True,
                          text=True, timeout=120, cwd=cwd, env=env)


@pytest.fixture
def program(tmp_path):
    path = tmp_path / "p.rob"
    path.write_text(PROGRAM)
    return path


def _sources(stdout):
    """The source of each motion in the trace (``server``, ``fallback``, ...)."""
    return [line.split("from ", 1)[1].split()[0] for line in stdout.splitlines()
            if " JPOS" in line and "from " in line]


@pytest.mark.parametrize("how", BEHAVIOURS)
def test_one_bad_answer_falls_back_then_reconnects(program, tmp_path, how):
    with FaultServer([how]) as fault:
        r = robolang("run", str(program), "--server", fault.address, "--trace", "--no-cache",
                     "--server-timeout", "1", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr and "internal error" not in r.stderr
    assert "this motion uses the controller's trapezoid profile; reconnecting" in r.stderr
    assert "note: reconnected to the compute server after a bad answer" in r.stdout
    assert "--- run report: p.rob ---" in r.stdout
    assert "motions 3 (1 on fallback" in r.stdout
    assert fault.computes == 3 and fault.connections == 2


def test_two_bad_answers_in_a_row_leave_the_link_down(program, tmp_path):
    with FaultServer(["absurd", "truncated"]) as fault:
        r = robolang("run", str(program), "--server", fault.address, "--trace", "--no-cache",
                     "--server-timeout", "1", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "no usable answer 2 times in a row" in r.stderr
    assert "motions 3 (3 on fallback" in r.stdout
    assert fault.computes == 2  # the third motion does not ask again


def test_require_server_exits_non_zero_on_bad_answers(program, tmp_path):
    with FaultServer(["absurd", "slow"]) as fault:
        r = robolang("run", str(program), "--server", fault.address, "--no-cache",
                     "--server-timeout", "1", "--require-server", cwd=tmp_path)
    assert r.returncode == 1
    assert "?SERVER UNAVAILABLE IN 20" in r.stderr and "--require-server" in r.stderr
    assert "Traceback" not in r.stderr
    assert "motions 0" in r.stdout  # nothing moved on a fallback


def test_require_server_passes_a_good_server(program, tmp_path):
    with FaultServer([]) as fault:
        r = robolang("check", str(program), "--server", fault.address, "--no-cache",
                     "--require-server", cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.splitlines() == ["p.rob: OK, 3 motions checked, nothing moved"]


def test_check_with_an_unreachable_server_says_it_used_the_fallback(program, tmp_path):
    with FaultServer([]) as fault:
        address = fault.address
    r = robolang("check", str(program), "--server", address, "--no-cache", cwd=tmp_path)
    assert r.returncode == 0
    assert r.stdout.splitlines() == [
        f"p.rob: note: the compute server at {address} could not be used; 3 motions were "
        f"checked on the controller's fallback profile, not on the trajectory the server "
        f"would plan",
        "p.rob: OK, 3 motions checked, nothing moved"]
    r = robolang("check", str(program), "--server", address, "--no-cache",
                 "--require-server", cwd=tmp_path)
    assert r.returncode == 1
    assert f"the compute server {address} cannot be used (--require-server)" in r.stdout
