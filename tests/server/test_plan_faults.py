"""``JPOS … AVOID`` with the compute server planning, as a program sees it (`robolang run`
as a subprocess against a scripted server on loopback; docs/scene.md, *Planning on the
compute server*): the server's plan is used and checked again; a forged answer through the
wall is refused at the program line by the controller's own check; a bad answer makes the
controller plan itself, with a warning; ``--require-server`` refuses instead.
"""

import os
import subprocess
import sys

import pytest

from robolang.scene.plan import ompl_available

from .faults import FORGED, FaultServer

pytestmark = pytest.mark.skipif(not ompl_available(), reason="OMPL (the scene extra) is "
                                                             "not installed")

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PROGRAM = """10 BOX Table 800 0 250 600 1000 500
20 BOX Fixture 800 -250 550 120 120 100
30 BOX Wall 800 0 675 400 20 350
40 IPRETRAJ
50 JPOS 800 -250 800 -85 0 3.0
60 JPOS 800 250 800 -85 0 AVOID
70 QPRETRAJ
80 END
"""
AVOID = "JPOS AVOID 800.00 250.00 800.00 -85.00 0.00: 2 segments, 2.534 s, planned by"


def robolang(*args, cwd):
    env = dict(os.environ, PYTHONPATH=ROOT)
    return subprocess.run([sys.executable, "-m", "robolang", *args], capture_output=True,
                          text=True, timeout=120, cwd=cwd, env=env)


@pytest.fixture
def program(tmp_path):
    path = tmp_path / "cell.rob"
    path.write_text(PROGRAM)
    return path


def run(program, fault, *extra):
    return robolang("run", str(program), "--server", fault.address, "--trace", "--no-cache",
                    "--server-timeout", "2", *extra, cwd=program.parent)


def test_the_server_plans_and_the_controller_checks(program):
    with FaultServer() as fault:
        r = run(program, fault)
    assert r.returncode == 0, r.stderr
    assert f"{AVOID} the compute server (RRT-Connect, seed 0, 3 waypoints), checked" in r.stdout
    assert fault.computes == 2


def test_a_forged_plan_through_the_wall_is_refused_at_its_line(program):
    with FaultServer(["good", FORGED]) as fault:
        r = run(program, fault)
    assert r.returncode == 1
    assert "?COLLISION IN 60: link 'gripper' hits Wall at t = " in r.stdout + r.stderr
    assert "Traceback" not in r.stderr


@pytest.mark.parametrize("how", ["garbage", "truncated", "absurd"])
def test_a_bad_answer_makes_the_controller_plan_itself(program, how):
    with FaultServer(["good", how]) as fault:
        r = run(program, fault)
    assert r.returncode == 0, r.stderr
    assert "this motion is planned by the controller; reconnecting" in r.stderr
    # the same plan, from the same seed, in the controller's process
    assert f"{AVOID} the controller (RRT-Connect, seed 0, 3 waypoints), checked" in r.stdout
    assert "Traceback" not in r.stderr


def test_require_server_refuses_instead_of_planning_locally(program):
    with FaultServer(["good", "garbage", "garbage"]) as fault:
        r = run(program, fault, "--require-server")
    assert r.returncode == 1
    assert "?SERVER UNAVAILABLE IN 60: " in r.stdout + r.stderr
    assert "planned by the controller" not in r.stdout


def test_without_a_server_the_controller_plans_with_the_usual_warning(program):
    r = robolang("run", str(program), "--server", "127.0.0.1:9", "--trace", "--no-cache",
                 "--server-timeout", "1", cwd=program.parent)
    assert r.returncode == 0, r.stderr
    assert "cannot reach the compute server" in r.stderr
    assert f"{AVOID} the controller (RRT-Connect, seed 0, 3 waypoints), checked" in r.stdout
