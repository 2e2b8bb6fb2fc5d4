"""Golden-output tests: every program's ``robolang run --trace`` output, compared exactly.

The expected outputs live in ``tests/golden/<program>.out`` (standard output, then a line
``--- stderr ---`` and standard error, then ``--- exit N ---``). To regenerate them after a
deliberate change::

    ROBOLANG_REGEN_GOLDEN=1 python -m pytest tests/test_golden.py

and review ``git diff tests/golden`` line by line before committing: a golden file records
what is right, not merely what the code did.
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PROGRAMS = sorted((ROOT / "programs").glob("*.rob"))
GOLDEN = ROOT / "tests" / "golden"
REGEN = os.environ.get("ROBOLANG_REGEN_GOLDEN") == "1"
IN_CI = os.environ.get("CI", "").strip().lower() in ("true", "1", "yes")


def test_ci_never_regenerates_golden_files():
    """In CI (``CI=true``) the golden files are compared, never rewritten."""
    assert not (IN_CI and os.environ.get("ROBOLANG_REGEN_GOLDEN")), (
        "ROBOLANG_REGEN_GOLDEN is set in CI: unset it; golden files are regenerated only "
        "by hand, and the diff reviewed line by line")


def run_trace(program: Path, tmp_path: Path) -> str:
    """Run a program with --trace in a fresh cache; return the normalised transcript."""
    env = dict(os.environ, PYTHONHASHSEED="0")
    inputs = program.with_suffix(".inputs")  # a program's digital inputs, if it has any
    extra = ["--inputs", str(inputs.relative_to(ROOT))] if inputs.exists() else []
    scene = program.with_suffix(".toml")  # a program's cell (--scene), if it has one
    extra += ["--scene", str(scene.relative_to(ROOT))] if scene.exists() else []
    proc = subprocess.run(
        [sys.executable, "-m", "robolang", "run", str(program.relative_to(ROOT)), "--trace",
         "--cache-dir", str(tmp_path / "cache")] + extra,
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    return (proc.stdout + "--- stderr ---\n" + proc.stderr
            + f"--- exit {proc.returncode} ---\n")


@pytest.mark.parametrize("program", PROGRAMS, ids=[p.stem for p in PROGRAMS])
def test_program_trace_matches_golden(program, tmp_path):
    got = run_trace(program, tmp_path)
    golden = GOLDEN / f"{program.stem}.out"
    if REGEN and not IN_CI:
        golden.write_text(got, encoding="utf-8")
        pytest.skip(f"regenerated {golden.relative_to(ROOT)}")
    assert golden.exists(), (f"no golden output for {program.name}; run "
                             f"ROBOLANG_REGEN_GOLDEN=1 python -m pytest tests/test_golden.py")
    assert got == golden.read_text(encoding="utf-8")


def test_every_golden_file_has_its_program():
    stems = {p.stem for p in PROGRAMS}
    orphans = [g.name for g in GOLDEN.glob("*.out") if g.stem not in stems]
    assert not orphans, f"golden files without a program: {orphans}"
