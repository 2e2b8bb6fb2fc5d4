"""The content-addressed trajectory cache: hits, persistence, crash-safe writes, clearing."""

import os

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from robolang.control import Controller, TrajectoryCache, cache_key, clear_cache_dir
from robolang.control import cache as cache_mod
from robolang.control.experiments import run_thesis
from robolang.motion import JointRequest, joint_via

A = (794.20, 4.76, 718.94, 5.97, -78.21)
B = (928.58, 0.00, 1122.93, 5.97, -78.21)


def test_repeated_motion_is_a_cache_hit(robot, server):
    c = Controller(robot, server=server)
    try:
        c.ipretraj()
        for tg in (A, B, A, B):
            c.jpos(tg, 3.0)
        motions = c.report()["motions"]
    finally:
        c.close()
    # home→A, A→B, B→A are new; the second A→B is the same request as the first
    assert [m["cache"] for m in motions] == ["miss", "miss", "miss", "hit"]
    assert motions[3]["source"] == "cache"
    assert motions[3]["max_tool_error_mm"] < 1.0


def test_disk_cache_survives_a_new_controller(robot, server, tmp_path):
    first = Controller(robot, server=server, cache_dir=tmp_path)
    try:
        run_thesis(first, settle=0.0)
    finally:
        first.close()
    assert first.cache.disk_entries() == 2
    second = Controller(robot, server=server, cache_dir=tmp_path)
    try:
        rep = run_thesis(second, settle=0.0)
    finally:
        second.close()
    assert [m["source"] for m in rep["motions"]] == ["cache", "cache"]
    assert rep["program"]["cache_hits"] == 2 and rep["program"]["cache_misses"] == 0
    assert np.array_equal(first.recording().q, second.recording().q)


def _traj():
    return joint_via(np.array([[0.0, 0.0], [1.0, 2.0]]), np.array([1.0]), dt=0.01)


def test_crash_mid_write_leaves_no_torn_entry(tmp_path, monkeypatch):
    cache = TrajectoryCache(tmp_path)
    cache.put("ab" + "0" * 62, _traj())
    good = cache.path("ab" + "0" * 62).read_bytes()

    real = cache_mod.atomic_write

    def crash(path, write, **kw):
        def half(fh):
            fh.write(b"robolang-cache half a file")
            raise KeyboardInterrupt("power cut")
        real(path, half, **kw)

    monkeypatch.setattr(cache_mod, "atomic_write", crash)
    with pytest.raises(KeyboardInterrupt):
        cache.put("ab" + "0" * 62, _traj())
    with pytest.raises(KeyboardInterrupt):
        cache.put("cd" + "1" * 62, _traj())
    monkeypatch.undo()
    assert cache.path("ab" + "0" * 62).read_bytes() == good        # old entry intact
    assert not cache.path("cd" + "1" * 62).exists()                 # no torn new one
    assert not [p for p in tmp_path.rglob("*.tmp")]                 # no stray temp file
    fresh = TrajectoryCache(tmp_path)
    assert fresh.get("ab" + "0" * 62) is not None and fresh.get("cd" + "1" * 62) is None


def test_corrupt_file_is_a_miss_and_is_replaced(tmp_path):
    cache = TrajectoryCache(tmp_path)
    key = "ef" + "2" * 62
    cache.path(key).parent.mkdir(parents=True)
    cache.path(key).write_bytes(b"not a cache entry")
    assert cache.get(key) is None and cache.bad_files == 1
    cache.put(key, _traj())
    assert TrajectoryCache(tmp_path).get(key) is not None


def test_clearing(robot, server, tmp_path):
    c = Controller(robot, server=server, cache_dir=tmp_path)
    try:
        c.ipretraj()
        c.jpos(A, 3.0)
        c.jpos(B, 3.0)
        (tmp_path / "unrelated.txt").write_text("keep me")
        assert c.clear_cache() == 2
        assert len(c.cache) == 0 and c.cache.disk_entries() == 0
        c.jpos(A, 3.0)                                   # B→A: computed again
        assert c.report()["motions"][-1]["cache"] == "miss"
    finally:
        c.close()
    assert (tmp_path / "unrelated.txt").read_text() == "keep me"
    assert clear_cache_dir(tmp_path) == 1 and clear_cache_dir(tmp_path / "none") == 0


@settings(max_examples=25, deadline=None)
@given(st.lists(st.floats(-1, 1), min_size=10, max_size=10), st.floats(1.0, 5.0),
       st.sampled_from(["tacc", "dt", "point", "time"]))
def test_key_depends_on_everything_that_determines_the_trajectory(robot, v, t, what):
    pts = np.array(v).reshape(2, 5)
    req = JointRequest(pts, np.array([t]), tacc=0.2, dt=0.001)
    same = JointRequest(pts.copy(), np.array([t]), tacc=0.2, dt=0.001)
    assert cache_key(robot, req) == cache_key(robot, same)
    other = {"tacc": dict(tacc=0.25), "dt": dict(dt=0.002)}.get(what, {})
    p2, t2 = pts.copy(), np.array([t])
    if what == "point":
        p2[1, 2] += 1e-9
    if what == "time":
        t2 = t2 + 1e-6
    changed = JointRequest(p2, t2, **{**dict(tacc=0.2, dt=0.001), **other})
    assert cache_key(robot, req) != cache_key(robot, changed)
    assert cache_key(robot.__class__(tcp=0.05), req) != cache_key(robot, req)
    assert os.sep not in cache_key(robot, req)


def test_memory_is_bounded_least_recently_used_first():
    tr = _traj()
    size = sum(getattr(tr, f).nbytes for f in ("t", "q", "qd", "qdd"))
    cache = TrajectoryCache(max_memory=3, max_bytes=10 * size)
    for k in "abcd":
        cache.put(k * 64, tr)
    assert len(cache) == 3 and cache.get("a" * 64) is None     # the oldest went first
    cache.get("b" * 64)                                         # b is now the most recent
    cache.put("e" * 64, tr)
    assert cache.get("b" * 64) is not None and cache.get("c" * 64) is None
    small = TrajectoryCache(max_bytes=int(1.5 * size))
    small.put("x" * 64, tr)
    small.put("y" * 64, tr)
    assert len(small) == 1 and small.get("y" * 64) is not None
