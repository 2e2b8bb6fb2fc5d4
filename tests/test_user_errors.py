"""Bad input a new user gives, answered with a clear message in the language's units and
no traceback (docs/language.md, *Scene and collisions*; docs/scene.md, *Planning*)."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from robolang.control.cell import Cell
from robolang.errors import InputError
from robolang.robot import load

ROOT = Path(__file__).resolve().parent.parent


def robolang(*args, cwd=ROOT, timeout=120):
    return subprocess.run([sys.executable, "-m", "robolang", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def cell():
    return Cell(load("irb6"))


# the message names the statement and gives the sizes in mm as the program wrote them
# (-10 mm, not the -0.01 m of the scene model, nor a numpy repr)
@pytest.mark.parametrize("call, message", [
    (("box", "B", 800, 0, 250, -10, 100, 100), "BOX needs sizes dx dy dz > 0 mm, got -10 100 100"),
    (("box", "B", 800, 0, 250, 100, 0, 100), "BOX needs sizes dx dy dz > 0 mm, got 100 0 100"),
    (("sphere", "S", 800, 0, 250, 0), "SPHERE needs a radius r > 0 mm, got 0"),
    (("cylinder", "C", 1, 1, 1, -1, 5),
     "CYLINDER needs a radius r and a height h > 0 mm, got -1 5"),
    (("cylinder", "C", 1, 1, 1, 20, -0.5),
     "CYLINDER needs a radius r and a height h > 0 mm, got 20 -0.5"),
])
def test_an_obstacle_without_a_size_is_refused_in_mm(cell, call, message):
    with pytest.raises(InputError) as info:
        getattr(cell, call[0])(*call[1:])
    assert str(info.value) == message
    assert len(cell.scene.obstacles) == 0


@pytest.mark.parametrize("seed", ["-1", "4294967295", "99999999999999999999999", "1e30"])
def test_a_seed_outside_the_planners_range_is_a_usage_error(tmp_path, seed):
    prog = tmp_path / "avoid.rob"
    prog.write_text("10 IPRETRAJ\n20 BOX B 850 0 900 100 100 100\n"
                    "30 JPOS 850 -200 900 0 0 3 AVOID\n40 QPRETRAJ\n50 END\n")
    p = robolang("check", str(prog), "--no-cache", "--seed", seed)
    assert p.returncode == 2, p.stdout + p.stderr
    assert (f"argument --seed: expected a whole number 0 to 4294967294, got '{seed}'"
            in p.stderr)
    assert "internal error" not in p.stderr and "Traceback" not in p.stderr


@pytest.mark.parametrize("text", ["JHERE J", "10 JHERE", "10 IF 1 THEN JHERE",
                                  "10 J = JHERE : JHERE"])
def test_jhere_as_a_statement_is_hinted_as_a_value(text):
    from robolang.lang import parse
    from robolang.lang.errors import ProgramSyntaxError
    with pytest.raises(ProgramSyntaxError) as info:
        parse(text + "\n")
    assert info.value.hint == ("JHERE is a value, not a statement: J = JHERE reads the "
                               "joint angles into J")


def test_help_jog_does_not_limit_the_key_mode_to_five_axes():
    # the key mode takes 1 to n on an n-axis robot (repl/jog.py's HINT, 1-{n}): the UR5's
    # axis 6 exists, so HELP JOG must not say "1-5 choose the axis"
    from robolang.repl.help import Help
    text = Help().topic("JOG")
    assert "1-5 choose" not in text and "moves one ABB axis" not in text
    assert "1 to the robot's number of axes choose the axis" in text


@pytest.mark.parametrize("name, word, line", [
    # the Panda has 7 joints, the UR5 6: counted by hand from their URDFs' revolute joints
    ("panda", "JANG", "on the PANDA: JANG q1 q2 q3 q4 q5 q6 q7 [t]"),
    ("ur5", "JANG", "on the UR5: JANG q1 q2 q3 q4 q5 q6 [t]"),
    ("ur5", "CCIRC", "on the UR5: CCIRC xv yv zv av bv cv x y z a b c [t]"),
])
def test_help_on_a_motion_gives_its_arguments_on_the_repls_robot(name, word, line):
    from robolang.lang.machine import RobotForm
    from robolang.repl.help import Help
    text = Help(form=RobotForm.of(load(name), name)).topic(word)
    assert text.split("\n")[0] == line
    assert not Help().topic(word).startswith("on the")     # no robot chosen: as before


def test_repl_help_jang_on_the_panda_names_seven_angles():
    p = subprocess.run([sys.executable, "-m", "robolang", "repl", "--robot", "panda"],
                       input="HELP JANG\n", cwd=ROOT, capture_output=True, text=True,
                       timeout=120)
    assert p.stdout.split("\n")[0] == "on the PANDA: JANG q1 q2 q3 q4 q5 q6 q7 [t]", p.stdout


_LINK = ('<inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" '
         'ixz="0" iyz="0"/></inertial>')


def test_a_continuous_joint_is_named_by_its_urdf_type():
    from robolang.errors import ModelError
    from robolang.robot.urdf_robot import URDFRobot
    urdf = (f'<robot name="spin"><link name="base"/><link name="l1">{_LINK}</link>'
            '<joint name="j1" type="continuous"><parent link="base"/><child link="l1"/>'
            '<axis xyz="0 0 1"/></joint></robot>')
    with pytest.raises(ModelError) as info:
        URDFRobot(urdf)
    assert str(info.value) == ("joint 'j1' is a continuous joint, not a revolute or "
                               "prismatic joint with limits (an arm's joints must be)")


def test_a_missing_collision_mesh_names_the_file_without_the_loaders_cpp_trail(tmp_path):
    from robolang.errors import ModelError
    from robolang.robot.urdf_robot import URDFRobot
    mesh = tmp_path / "nothere.stl"
    urdf = (f'<robot name="meshy"><link name="base"/><link name="l1">{_LINK}<collision>'
            f'<geometry><mesh filename="{mesh}"/></geometry></collision></link>'
            '<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>'
            '<axis xyz="0 0 1"/><limit lower="-1" upper="1" velocity="1" effort="10"/>'
            '</joint></robot>')
    with pytest.raises(ModelError) as info:
        URDFRobot(urdf).collision_geometry()
    text = str(info.value)
    assert text.startswith(f"cannot load the collision shapes of 'meshy': Could not load "
                           f"resource {mesh}")
    assert "\n" not in text and ".cpp" not in text and "in function" not in text


@pytest.mark.parametrize("d, shown", [(1e9, "1e+09"), (10000.5, "10000.5"),
                                      (float("inf"), "inf")])
def test_a_zone_beyond_its_bound_is_worded_as_a_negative_one(d, shown):
    # the interpreter refuses ZONE -5 as "ZONE needs a distance >= 0 mm, got -5"; the
    # controller's upper bound (docs/language.md: 0 <= d <= 10000 mm) reads the same way
    from robolang.control import Controller
    ctl = Controller(load("irb6"), server=None, check_only=True)
    with pytest.raises(InputError) as info:
        ctl.zone(d)
    assert str(info.value) == f"ZONE needs a distance 0 to 10000 mm, got {shown}"


def test_the_dh_robots_have_a_home_of_zero_in_their_limits():
    # models.py: the Puma's limits contain 0 on every axis; the Stanford arm's reach
    # (prismatic, 12 to 50 in) does not, so it starts at 12 in = 0.3048 m
    assert np.array_equal(load("puma560").home(), np.zeros(6))
    assert np.allclose(load("stanford").home(), [0, 0, 12 * 0.0254, 0, 0, 0], atol=0)


@pytest.mark.parametrize("name", ["puma560", "stanford"])
def test_check_and_run_on_a_dh_robot_is_not_an_internal_error(tmp_path, name):
    # --robot lists them (robolang run --help; docs/robots.md): a joint move from home
    prog = tmp_path / "dh.rob"
    dz = -50 if name == "puma560" else 50       # the Stanford arm's reach is at its minimum
    prog.write_text(f"10 IPRETRAJ\n20 P = OFFSET(HERE, 0, 0, {dz})\n30 JPOS P 3\n"
                    "40 QPRETRAJ\n50 END\n")
    for cmd in ("check", "run"):
        p = robolang(cmd, str(prog), "--no-cache", "--robot", name)
        assert "internal error" not in p.stderr and "Traceback" not in p.stderr, p.stderr
        assert p.returncode == 0, p.stdout + p.stderr


def test_a_prismatic_joint_speaks_mm_in_jang_and_jhere():
    # docs/robots.md: JANG and JHERE take a prismatic joint in mm. The Stanford arm's
    # reach (models.py) runs 12 to 50 in = 304.8 to 1270 mm and starts at 304.8 mm.
    from robolang.control import Controller
    from robolang.errors import MotionRefused
    ctl = Controller(load("stanford"), server=None, check_only=True)
    assert ctl.jhere()[2] == pytest.approx(304.8, abs=1e-9)
    with pytest.raises(MotionRefused) as info:
        ctl.jang((0, 0, 304.7, 0, 0, 0), 1.0)
    assert str(info.value).startswith("JANG target: joint 'reach' 304.7 mm is outside its "
                                      "limits 304.80 … 1270.00 mm")
    assert info.value.value == pytest.approx(0.3047) and info.value.limit == 12 * 0.0254


def test_repl_names_a_bad_robot_option_as_run_and_check_do(tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text('<robot name="x"><link name="a"></robot')
    for name in (str(bad), "foo"):
        p = subprocess.run([sys.executable, "-m", "robolang", "repl", "--robot", name],
                           input="STATUS\n", cwd=ROOT, capture_output=True, text=True,
                           timeout=120)
        c = robolang("check", "programs/thesis.rob", "--no-cache", "--robot", name)
        first = c.stderr.splitlines()[0]
        assert first.startswith(f"robolang: --robot {name}: "), c.stderr
        assert p.stderr.splitlines()[0] == first, p.stderr
        # a usage error everywhere: exit status 2 (docs/cli.md, Exit status)
        assert (p.returncode, c.returncode) == (2, 2)


def test_jog_of_a_prismatic_joint_moves_mm():
    # JOG 3, 10 on the Stanford arm: its reach (304.8 mm at home) by 10 mm, to 314.8 mm;
    # JOG 3, -10 from home would leave the 304.8 mm limit
    from robolang.control import Controller
    from robolang.errors import MotionRefused
    ctl = Controller(load("stanford"), server=None, check_only=True)
    with pytest.raises(MotionRefused) as info:
        ctl.jog(3, -10.0)
    assert str(info.value).startswith("JOG: joint 'reach' would reach 294.80 mm, outside "
                                      "its limits 304.80 … 1270.00 mm")
    ctl.jog(3, 10.0)
    assert ctl.jref()[2] == pytest.approx(314.8, abs=1e-9)
