"""The cell in the language and the controller (docs/scene.md, *In the language*):
scene statements reach the machine, every motion is checked against the scene at its
line with ``?COLLISION IN n: ...``, CLEARANCE, REMOVE, FLOOR, --scene, JPOS ... AVOID and
its refusals, no tunnelling through a thin wall in a run.

Expected figures come from the geometry by hand: the IRB-6's fingers are boxes whose
far faces are 2.7 link radii (2.7 · 0.035 · scale = 180.97 mm, from
robolang.viewer.geometry's sizes) along the tool axis from the tool frame; with the
tool pointing straight down (t4 = -90°) their lowest face is that far below the
flange target's z.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from robolang.control import Controller
from robolang.lang import Interpreter, parse
from robolang.lang.errors import ProgramRuntimeError
from robolang.scene import Box, Scene
from tests.lang.recording import RecordingMachine

ROOT = Path(__file__).resolve().parents[2]

#: fingertip face below the flange target with the tool straight down, mm (by hand:
#: the finger box is 2.2 r long, centred 1.6 r along the tool axis; r = 0.035 · scale)
FINGER = 180.9675

ABOVE = "JPOS 800 0 800 -90 0 2"          # the tool straight down over the plate
PLATE_TOP = 500.0                             # mm
PLATE = f"BOX Plate 800 0 {PLATE_TOP - 50:g} 400 400 100"


def run(text, **kw):
    """Run ``text`` on a check-only Controller (the trapezoid profile, no server);
    returns (result, controller, trace lines)."""
    lines = []
    printed = kw.pop("printed", [])
    c = Controller(check_only=kw.pop("check_only", True), trace=lines.append,
                   output=lambda s: None, **kw)
    try:
        res = Interpreter(parse(text), c, output=printed.append).run()
    except ProgramRuntimeError as exc:   # the run's error (the interpreter raises it)
        res = exc
    finally:
        c.close()
    return res, c, lines


def error_of(res) -> ProgramRuntimeError:
    assert isinstance(res, ProgramRuntimeError), res
    return res


# --------------------------------------------------------------------- the statements
def test_scene_statements_parse_and_reach_the_machine_in_language_units():
    m = RecordingMachine()
    prog = parse("10 BOX Wall 800 0 500 20 2000 1000\n"
                 "20 BOX t 1 2 3 4 5 6 45: CYLINDER Post 0 900 500 50 1000\n"
                 "30 SPHERE ball -500 -500 300 100\n"
                 "40 remove WALL: clearance 10: FLOOR OFF: floor on\n"
                 "50 JPOS 800 0 800 -85 0 2 AVOID\n"
                 "60 P = HERE: JPOS P AVOID\n")
    assert Interpreter(prog, m).run().status == "end"
    assert m.calls[:8] == [
        ("box", "Wall", 800.0, 0.0, 500.0, 20.0, 2000.0, 1000.0, 0.0),
        ("box", "t", 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 45.0),
        ("cylinder", "Post", 0.0, 900.0, 500.0, 50.0, 1000.0),
        ("sphere", "ball", -500.0, -500.0, 300.0, 100.0),
        ("remove", "WALL"), ("clearance", 10.0), ("floor", False), ("floor", True)]
    assert m.calls[8] == ("jpos_avoid", (800.0, 0.0, 800.0, -85.0, 0.0), 2.0)
    assert m.calls[10][0] == "jpos_avoid"


def test_scene_statements_list_back_as_written():
    from robolang.lang import ast
    text = "10 BOX Wall 800 0 -5 20 2000 1000 30 : FLOOR OFF : JPOS P1 AVOID"
    assert ast.format_line(parse(text + "\n").lines[0]) == text


@pytest.mark.parametrize("text, message", [
    ("10 BOX W 1 2 3 4 5\n", "BOX takes name x y z dx dy dz [a] (6 or 7 values), got 5"),
    ("10 SPHERE S 1 2 3\n", "SPHERE takes name x y z r (4 values), got 3"),
    ("10 CPOS 800 0 800 -85 0 2 AVOID\n", "AVOID plans joint motions: it follows JPOS, not CPOS"),
])
def test_scene_statements_bad_forms_are_syntax_errors(text, message):
    from robolang.lang.errors import ProgramSyntaxError, ProgramSyntaxErrors
    with pytest.raises((ProgramSyntaxError, ProgramSyntaxErrors)) as exc:
        parse(text)
    assert message in str(exc.value)


def test_collision_has_its_error_number_and_is_trappable():
    printed = []
    res, c, _ = run(f"10 {PLATE}\n20 {ABOVE}\n30 ON ERROR GOTO 100\n"
                    f"40 JPOS 800 0 {PLATE_TOP + FINGER - 23:.2f} -90 0 2\n50 END\n"
                    "100 PRINT ERR, ERL\n", printed=printed)
    assert res.status == "end"
    assert "".join(printed).split() == ["112", "40"]


def test_remove_of_an_unknown_name_says_what_the_cell_has():
    err = error_of(run(f"10 {PLATE}\n20 REMOVE Wall\n")[0])
    assert err.code == "ILLEGAL QUANTITY" and err.lineno == 20
    assert err.detail == "no obstacle called 'Wall'; the scene has Plate"


# --------------------------------------------------------------------- checked motions
def _entry_time(text, z_end, line=40):
    """Second implementation of the contact time: the same program without the plate,
    run on the servos; the first time the recorded reference puts the fingertip face
    below the plate top (linear between samples), relative to the motion's start."""
    res, c, _ = run(text.replace(PLATE, "REM"), check_only=False)
    assert res.status == "end", res
    rec = c.recording()
    k = np.flatnonzero(rec.line == line)
    t = rec.t[k] - rec.t[k[0]]
    tip = np.array([c.robot.fkine(q)[2, 3] for q in rec.q_ref[k]]) * 1000.0 - FINGER
    i = int(np.flatnonzero(tip <= PLATE_TOP)[0])
    f = (tip[i - 1] - PLATE_TOP) / (tip[i - 1] - tip[i])
    return t[i - 1] + f * (t[i] - t[i - 1])


def test_a_motion_into_a_box_is_refused_at_its_line_with_time_and_depth():
    z_end = PLATE_TOP + FINGER - 23.0          # the fingers end 23 mm inside the plate
    text = f"10 {PLATE}\n20 {ABOVE}\n40 JPOS 800 0 {z_end:.4f} -90 0 2\n50 END\n"
    res, c, trace = run(text)
    err = error_of(res)
    assert err.code == "COLLISION" and err.lineno == 40
    m = re.fullmatch(r"link 'gripper' hits Plate at t = (\d+\.\d{3}) s \(penetration 23 mm\)",
                     err.detail)
    assert m, err.detail
    assert err.headline.startswith("?COLLISION IN 40: link 'gripper' hits Plate at t = ")
    assert abs(float(m.group(1)) - _entry_time(text, z_end)) < 0.002


def test_the_same_motion_passes_without_the_box_and_after_remove():
    z_end = PLATE_TOP + FINGER - 23.0
    res, _, _ = run(f"10 {ABOVE}\n40 JPOS 800 0 {z_end:.4f} -90 0 2\n")
    assert res.status == "end"
    res, c, _ = run(f"10 {PLATE}\n15 REMOVE PLATE\n20 {ABOVE}\n"
                    f"40 JPOS 800 0 {z_end:.4f} -90 0 2\n")
    assert res.status == "end"
    assert c.cell.scene.names == ()


def test_clearance_refuses_a_motion_that_only_comes_close():
    z_end = PLATE_TOP + FINGER + 15.0          # the fingers stop 15 mm above the plate
    body = f"20 {ABOVE}\n40 JPOS 800 0 {z_end:.4f} -90 0 2\n"
    assert run(f"10 {PLATE}: CLEARANCE 10\n" + body)[0].status == "end"
    err = error_of(run(f"10 {PLATE}: CLEARANCE 20\n" + body)[0])
    assert err.code == "COLLISION" and err.lineno == 40
    # refused where the fingers enter the 20 mm margin: 20 mm from the plate there
    assert re.fullmatch(r"link 'gripper' comes within 20 mm of Plate at t = \d+\.\d{3} s "
                        r"\(clearance 20 mm\)", err.detail), err.detail


def test_floor_off_and_on_reach_the_world():
    # the IRB-6 on its pedestal cannot reach the floor (docs/scene.md): the statement is
    # seen in the world the check uses, not in a refusal
    _, c, trace = run("10 FLOOR OFF\n")
    assert c.cell.scene.floor is False
    assert "FLOOR" not in c.cell.world(0.0).obstacle_names
    assert "FLOOR OFF" in trace
    _, c, _ = run("10 FLOOR OFF: FLOOR ON\n")
    assert "FLOOR" in c.cell.world(0.0).obstacle_names


def test_a_thin_wall_is_not_tunnelled_through_between_samples():
    # 100 ms samples: the fingers move about 100 mm per sample across a 2 mm wall; no
    # sample is inside the wall, the check still refuses the motion
    wall = "BOX Thin 800 0 565 400 2 130"      # its top 11 mm above the fingertips
    text = f"10 JPOS 800 -250 800 -85 0 2\n20 {wall}\n30 JPOS 800 250 800 -85 0 0.6\n"
    from robolang.control.servo import tune_gains
    from robolang.robot import load
    slow = dict(dt=0.1, gains=tune_gains(load("irb6"), bandwidth_hz=0.2, dt=0.1))
    res, c, _ = run(text, **slow)
    err = error_of(res)
    assert err.code == "COLLISION" and err.lineno == 30
    assert "link 'gripper' hits Thin" in err.detail
    # the samples themselves: none collides (a sample-only check would pass it)
    res2, c2, _ = run(text.replace(wall, "REM"), check_only=False, **slow)
    assert res2.status == "end"
    rec = c2.recording()
    q = rec.q_ref[rec.line == 30]
    world = c2.cell.world(0.0)
    from robolang.scene import World
    thin = World(world.collision, Scene((Box("Thin", (0.8, 0.0, 0.565), (0.4, 0.002, 0.13)),)))
    assert len(q) >= 5 and not thin.in_collision_batch(q).any()


# --------------------------------------------------------------------- planning
CELL = ("10 BOX Table 800 0 250 600 1000 500\n20 BOX Fixture 800 -250 550 120 120 100\n"
        "30 BOX Wall 800 0 675 400 20 350\n40 JPOS 800 -250 800 -85 0 3\n")


def test_direct_jpos_is_refused_and_avoid_finds_the_way():
    err = error_of(run(CELL + "50 JPOS 800 250 800 -85 0 3\n")[0])
    assert err.code == "COLLISION" and "hits Wall" in err.detail
    res, c, trace = run(CELL + "50 JPOS 800 250 800 -85 0 AVOID\n60 JPOS 800 -250 800 -85 0 6 AVOID\n")
    assert res.status == "end"
    planned = [l for l in trace if l.startswith("JPOS AVOID")]
    assert len(planned) == 2 and "6.000 s" in planned[1]
    # the robot ends where it was sent
    assert np.allclose(c.here(), (800, -250, 800, -85, 0), atol=1e-6)


def test_avoid_is_deterministic_under_the_seed():
    a = run(CELL + "50 JPOS 800 250 800 -85 0 AVOID\n", seed=3)[2]
    b = run(CELL + "50 JPOS 800 250 800 -85 0 AVOID\n", seed=3)[2]
    assert a == b


def test_avoid_with_a_time_too_short_says_the_shortest():
    err = error_of(run(CELL + "50 JPOS 800 250 800 -85 0 0.5 AVOID\n")[0])
    assert err.code == "TOO FAST"
    assert re.fullmatch(r"the shortest time of the planned path is \d+\.\d{3} s, more than "
                        r"the 0\.5 s given", err.detail), err.detail


def test_avoid_refuses_a_goal_in_collision():
    err = error_of(run(CELL + "45 SPHERE Ball 800 250 700 60\n50 JPOS 800 250 800 -85 0 AVOID\n")[0])
    assert err.code == "COLLISION" and err.lineno == 50
    assert err.detail.startswith("goal in collision: link 'gripper' hits Ball"), err.detail


def test_avoid_refuses_a_start_in_collision():
    # a box dropped round the standing robot's fingers
    err = error_of(run(CELL + "45 BOX Cage 800 -250 700 200 200 100\n"
                           "50 JPOS 800 250 800 -85 0 AVOID\n")[0])
    assert err.code == "COLLISION" and err.detail.startswith("start in collision: ")
    assert "Cage" in err.detail


def test_avoid_refuses_when_no_path_is_found_within_the_budget():
    # a wall across the whole reach between the two sides (from 400 mm off the waist
    # axis outwards, floor to 3 m): the waist cannot turn past it, no path exists
    shell = "45 BOX Screen 1200 0 1500 1600 20 3000\n"
    err = error_of(run(CELL + shell + "50 JPOS 800 250 800 -85 0 AVOID\n", plan_budget=0.2)[0])
    assert err.code == "COLLISION"
    assert "no path within the planning budget of 0.2 s" in err.detail, err.detail


def test_avoid_refuses_pending_via_points():
    err = error_of(run(CELL + "45 JVIA 800 -200 900 -85 0 1\n50 JPOS 800 250 800 -85 0 AVOID\n")[0])
    assert err.code == "VIA MISMATCH"


# --------------------------------------------------------------------- the command line
def _robolang(*args, timeout=300):
    proc = subprocess.run([sys.executable, "-m", "robolang", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout)
    return proc.returncode, proc.stdout + proc.stderr


def test_check_with_a_scene_file_names_the_collision(tmp_path):
    rc, out = _robolang("check", "programs/cell_scene.rob", "--scene",
                        "programs/cell_scene.toml", "--cache-dir", str(tmp_path))
    assert rc == 0, out
    assert re.search(r"trapped by ON ERROR: \?COLLISION IN 40: link '[a-z ]+' hits Wall at "
                     r"t = \d+\.\d{3} s \(penetration \d+ mm\)", out), out
    # without the scene the same motion passes: nothing is trapped
    rc, out = _robolang("check", "programs/cell_scene.rob", "--cache-dir", str(tmp_path))
    assert rc == 0 and "COLLISION" not in out, out


def test_a_bad_scene_file_is_a_clear_message(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[[box]]\nname = 'A'\ncentre = [0, 0, 0]\nsize = [1, 0, 1]\n")
    rc, out = _robolang("check", "programs/cell_scene.rob", "--scene", str(bad))
    assert rc != 0 and "box[1].size" in out and "Traceback" not in out


def test_a_cache_hit_is_checked_against_the_cell_of_the_moment(tmp_path):
    # line 60 repeats line 30's motion (from -250 to +250): it comes from the cache, and
    # the wall put up in between refuses it
    text = ("10 IPRETRAJ\n20 JPOS 800 -250 800 -85 0 3\n30 JPOS 800 250 800 -85 0 3\n"
            "40 JPOS 800 -250 800 -85 0 3\n50 BOX Wall 800 0 675 400 20 350\n"
            "60 JPOS 800 250 800 -85 0 3\n")
    res, c, trace = run(text, cache_dir=tmp_path)
    err = error_of(res)
    assert err.code == "COLLISION" and err.lineno == 60 and "hits Wall" in err.detail
    assert c.cache.hits == 1                      # line 60, a cache hit
