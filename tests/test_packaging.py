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
