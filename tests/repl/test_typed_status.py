"""Typed statements have no program line: the controller's notes and refusals do not
speak of "line -1"; STATUS shows TACC, SPEED and ZONE (docs/repl.md, STATUS)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _piped(text: str) -> str:
    env = dict(os.environ, PYTHONPATH=str(ROOT), NO_COLOR="1")
    run = subprocess.run([sys.executable, "-m", "robolang", "repl", "--no-cache"],
                         input=text, capture_output=True, text=True, cwd=ROOT, env=env,
                         timeout=240)
    return run.stdout + run.stderr


@pytest.fixture(scope="module")
def piped():
    return _piped("SPEED 50\nJPOS 800 0 1000 5 -78\nZONE 20\nSTATUS\n"
                  "10 SPEED 40\n20 JPOS 850 0 1000 5 -78\nRUN\n"
                  "JVIA 800 0 1000 5 -78 1\nGRIP CLOSE\n")


def test_a_typed_motion_without_a_time_has_no_line_number(piped):
    assert "line -1" not in piped
    # the time chosen: 0.800 s at SPEED 100 (programs/speed.rob) doubled by SPEED 50
    assert "note: JPOS runs (time 1.600 s, shortest at SPEED 50)\n" in piped


def test_a_program_motion_still_names_its_line(piped):
    assert "note: JPOS at line 20 runs (time " in piped
    assert "shortest at SPEED 40)" in piped


def test_status_shows_tacc_speed_and_zone(piped):
    lines = piped.splitlines()
    i = lines.index("TACC        0.2 s")
    assert lines[i + 1:i + 3] == ["SPEED       50 %", "ZONE        20 mm"]


def test_a_typed_zone_overlap_names_the_vias_by_their_place():
    """docs/examples/zone_overlap.rob's first motion, typed: the same figures, the vias
    named as the motion's first and second instead of by their (missing) lines."""
    from tests.repl.conftest import Session, lines
    sess = Session()
    try:
        sess.type(lines("IPRETRAJ", "JPOS 850 -100 900 0 0 3", "ZONE 150",
                        "CVIA 850 100 900 0 0 2", "CVIA 850 100 1100 0 0 2",
                        "CPOS 850 -100 1100 0 0 2"), timeout=120)
    finally:
        sess.controller.close()
    assert "line -1" not in sess.out
    assert ("?ZONE OVERLAP: the zones of the vias 1 and 2 of the motion (150.0 and 150.0 "
            "mm) overlap on a 200.0 mm segment by 100.0 mm (largest zone that fits: 100 mm)"
            in sess.out), sess.out


def test_typed_via_points_are_from_an_immediate_statement(piped):
    assert "line None" not in piped
    assert ("?PENDING VIA: GRIP while JVIA point(s) from an immediate statement wait for a "
            "JPOS\n") in piped
