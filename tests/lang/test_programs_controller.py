"""Every program in programs/ passes the real controller's check (check_only=True), except
fails_check.rob, which must report exactly its five problems. Integration, not unit: the
controller itself is tested in tests/control."""

from pathlib import Path

import pytest

from robolang.control.controller import Controller
from robolang.control.inputs import parse_inputs
from robolang.lang import Interpreter, parse
from robolang.robot import load

DIR = Path(__file__).parents[2] / "programs"
PROGRAMS = sorted(DIR.glob("*.rob"))



def check(path):
    inputs = path.with_suffix(".inputs")
    program = parse(path.read_text(), path.name)
    c = Controller(load(program.form.key), check_only=True, output=lambda s: None,
                   inputs=parse_inputs(inputs.read_text()) if inputs.exists() else ())
    try:
        interp = Interpreter(program, c, output=lambda s: None,
                             collect_errors=True, max_steps=100_000)
        return interp.run()
    finally:
        c.close()


@pytest.mark.parametrize("path", PROGRAMS, ids=lambda p: p.name)
def test_program_passes_controller_check(path):
    result = check(path)
    if path.name == "fails_check.rob":
        assert [(p.code, p.lineno) for p in result.problems] == [
            ("OUT OF REACH", 20), ("TIME TOO SHORT", 30), ("TOO FAST", 35), ("LIMIT", 40),
            ("VIA MISMATCH", 60)]
        assert all(p.cause is not None for p in result.problems[:4])
    else:
        assert result.problems == [], [p.headline for p in result.problems]
        assert result.status in ("end", "stop")
