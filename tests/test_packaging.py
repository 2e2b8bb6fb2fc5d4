"""The package metadata: the licence file matches it, type information is shipped."""

import fnmatch
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))


def test_license_file_matches_the_metadata():
    meta = PROJECT["project"]
    assert meta["license"] == {"text": "MIT"}
    text = (ROOT / "LICENSE").read_text(encoding="utf-8")
    assert text.startswith("MIT License\n")
    assert "Permission is hereby granted, free of charge" in text
    assert "License :: OSI Approved :: MIT License" in meta["classifiers"]


def test_metadata_has_urls_and_classifiers():
    meta = PROJECT["project"]
    assert {"Homepage", "Documentation", "Source", "Issues"} <= set(meta["urls"])
    assert all(u.startswith("https://") for u in meta["urls"].values())
    versions = {c.rsplit(" :: ", 1)[1] for c in meta["classifiers"]
                if c.startswith("Programming Language :: Python :: 3.")}
    assert min(versions, key=lambda v: tuple(map(int, v.split(".")))) == \
        meta["requires-python"].removeprefix(">=")
    assert "Typing :: Typed" in meta["classifiers"]


def test_py_typed_is_shipped():
    assert (ROOT / "robolang" / "py.typed").is_file()
    patterns = PROJECT["tool"]["setuptools"]["package-data"]["*"]
    assert any(fnmatch.fnmatch("py.typed", p) for p in patterns)


def test_ci_runs_the_readme_test_command_exactly():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    command = readme.split("**Pass the tests:**", 1)[1].split("```sh\n", 1)[1].split("\n", 1)[0]
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    last = ci.split("# --- README test command (keep identical) ---\n", 1)[1].strip()
    assert last == command
    assert "CI=true" in ci and "ROBOLANG_REGEN_GOLDEN" in ci


def test_compiled_servo_loop_is_an_optional_extension():
    """setup.py declares robolang.control._servoloop optional (an install without a C
    compiler succeeds and runs the Python loop: README.md, "Set-up")."""
    import ast
    tree = ast.parse((ROOT / "setup.py").read_text(encoding="utf-8"))
    exts = [n for n in ast.walk(tree) if isinstance(n, ast.Call)
            and getattr(n.func, "id", None) == "Extension"]
    assert len(exts) == 1
    ext = exts[0]
    assert ast.literal_eval(ext.args[0]) == "robolang.control._servoloop"
    kw = {k.arg: ast.literal_eval(k.value) for k in ext.keywords}
    assert kw["optional"] is True
    assert all((ROOT / src).is_file() for src in kw["sources"])


def test_built_extension_is_ignored_by_git():
    import subprocess
    for name in ("robolang/control/_servoloop.cpython-311-x86_64-linux-gnu.so",
                 "robolang/control/_servoloop.cp311-win_amd64.pyd"):
        p = subprocess.run(["git", "check-ignore", "-q", name], cwd=ROOT, timeout=30)
        assert p.returncode == 0, f"{name} is not git-ignored"


def test_ci_makes_sure_of_a_compiler_before_the_tests():
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    head = ci.split("# --- README test command (keep identical) ---\n", 1)[0]
    assert "bash .ci/install-compiler.sh" in head
    assert (ROOT / ".ci" / "install-compiler.sh").is_file()
