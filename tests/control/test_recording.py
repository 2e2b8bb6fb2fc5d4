"""Recordings: what cannot be stored or read is a RobolangError, never a bare ValueError."""

import json

import numpy as np
import pytest

from robolang.control.recording import RECORDING_FORMAT, Recording, finite
from robolang.errors import RobolangError
from robolang.robot import load
from tests.viewer.synth import synth_recording


def test_finite_replaces_non_finite_floats_with_none():
    assert finite({"a": [1.0, float("inf"), {"b": float("nan")}], "c": "x", "d": 2}) == {
        "a": [1.0, None, {"b": None}], "c": "x", "d": 2}


def test_a_report_with_an_infinite_figure_saves_and_loads(tmp_path):
    rec = synth_recording(load("irb6"), duration=0.05)
    rec.report = {"program": {"realtime_factor": float("inf"), "motions": 1}}
    rec.save(tmp_path / "r.npz")                      # was: ValueError from json.dumps
    back = Recording.load(tmp_path / "r.npz")
    assert back.report == {"program": {"realtime_factor": None, "motions": 1}}


@pytest.mark.parametrize("field, value", [("robot_meta", [1, 2]), ("events", 5),
                                          ("report", "x"), ("robot_meta", {"kind": 3})])
def test_malformed_metadata_is_a_robolang_error(tmp_path, field, value):
    rec = synth_recording(load("irb6"), duration=0.05)
    rec.save(tmp_path / "good.npz")
    with np.load(tmp_path / "good.npz") as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(bytes(arrays["meta.json"]).decode())
    assert meta["format"] == RECORDING_FORMAT
    meta[field] = value
    arrays["meta.json"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    np.savez(tmp_path / "bad.npz", **arrays)
    with pytest.raises(RobolangError, match="cannot read recording"):
        Recording.load(tmp_path / "bad.npz")
