"""Cache writes off the motion's critical path: a background writer whose entries are never
seen torn, that the process waits for at exit (or abandons without litter), and whose
pending entries this process already sees (docs/control.md, "Precompute and the cache")."""

import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

from robolang.control import Controller
from robolang.control import cache as cache_mod
from robolang.control.cache import TrajectoryCache, decode_entry
from robolang.motion import joint_via

ROOT = Path(__file__).resolve().parents[2]
A = (794.20, 4.76, 718.94, 5.97, -78.21)
KEY = "ab" + "0" * 62
OTHER = "cd" + "1" * 62


def _traj():
    return joint_via(np.array([[0.0, 0.0], [1.0, 2.0]]), np.array([1.0]), dt=0.01)


def _held_writes(monkeypatch):
    """Make every cache write wait until the returned event is set (at most 30 s)."""
    release = threading.Event()
    real = cache_mod.atomic_write

    def held(path, write, **kw):
        release.wait(30)
        real(path, write, **kw)

    monkeypatch.setattr(cache_mod, "atomic_write", held)
    return release


def _files(directory):
    return sorted(p.relative_to(directory).as_posix() for p in Path(directory).rglob("*")
                  if p.is_file())


def test_put_returns_before_the_write_and_the_entry_is_seen_meanwhile(tmp_path, monkeypatch):
    release = _held_writes(monkeypatch)
    cache = TrajectoryCache(tmp_path, background=True, max_memory=1)
    stored = cache.put(KEY, _traj())
    assert not cache.path(KEY).exists()                  # the write is still held
    assert cache.get(KEY) is stored                      # from memory
    cache.put(OTHER, _traj())                            # evicts KEY from memory (max 1)
    assert len(cache) == 1
    found = cache.lookup(KEY)                            # from the pending write
    assert found is not None and found[2] == "memory"
    np.testing.assert_array_equal(found[0].q, stored.q)
    release.set()
    assert cache.flush()
    for key in (KEY, OTHER):
        _, traj, _ = decode_entry(cache.path(key).read_bytes(), key)
        np.testing.assert_array_equal(traj.q, stored.q)
    assert _files(tmp_path) == [f"ab/{KEY}.traj", f"cd/{OTHER}.traj"]


def test_a_rejected_entry_is_never_written_after_it(tmp_path, monkeypatch):
    """Guard: a pending write of an entry that is then rejected must not put it back."""
    release = _held_writes(monkeypatch)
    cache = TrajectoryCache(tmp_path, background=True)
    cache.put(KEY, _traj())
    cache.put(OTHER, _traj())
    cache.lookup(OTHER)
    cache.reject(OTHER)
    release.set()
    assert cache.flush()
    assert _files(tmp_path) == [f"ab/{KEY}.traj"]


def test_a_motion_does_not_wait_for_its_entrys_write(robot, server, tmp_path, monkeypatch):
    release = _held_writes(monkeypatch)
    c = Controller(robot, server=server, cache_dir=tmp_path)
    try:
        c.ipretraj()
        c.jpos(A, 2.0)
        assert c.report()["motions"][-1]["cache"] == "miss"
        assert not list(tmp_path.rglob("*.traj"))        # the motion ran, the write waits
        release.set()
    finally:
        release.set()
        c.close()                                        # waits for the write
    entries = list(tmp_path.rglob("*.traj"))
    assert len(entries) == 1
    decode_entry(entries[0].read_bytes(), entries[0].stem)
    second = Controller(robot, server=server, cache_dir=tmp_path)
    try:
        second.ipretraj()
        second.jpos(A, 2.0)
        assert second.report()["motions"][-1]["cache"] == "hit"
    finally:
        second.close()


def test_a_failed_background_write_warns_once_and_the_run_goes_on(tmp_path, monkeypatch):
    def full(path, write, **kw):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(cache_mod, "atomic_write", full)
    said = []
    cache = TrajectoryCache(tmp_path, background=True,
                            warn=lambda text, detail: said.append((text, detail)))
    cache.put(KEY, _traj())
    cache.flush()
    cache.put(OTHER, _traj())
    cache.flush()
    assert said == [("cannot write the trajectory cache directory; this run caches "
                     "trajectories in memory only", f"{tmp_path}: No space left on device")]
    assert cache.get(KEY) is not None and cache.get(OTHER) is not None      # in memory
    assert not list(tmp_path.rglob("*.traj"))


# A process that stores two entries through a background cache whose writes are slow; the
# first argument says how the process ends.
_WRITER = r"""
import sys, time
import numpy as np
from robolang.control import cache as cache_mod
from robolang.motion import joint_via

how, directory = sys.argv[1], sys.argv[2]
delays = [float(d) for d in sys.argv[3].split(",")]     # one per write, in order
real = cache_mod.atomic_write
def slow(path, write, **kw):
    def half_then_rest(fh):
        buf = bytearray()
        class Into:
            def write(self, b):
                buf.extend(b)
        write(Into())
        fh.write(bytes(buf[:len(buf) // 2]))
        fh.flush()
        print("writing", flush=True)
        time.sleep(delays.pop(0))
        fh.write(bytes(buf[len(buf) // 2:]))
    real(path, half_then_rest, **kw)
cache_mod.atomic_write = slow
cache_mod.EXIT_FLUSH_S = float(sys.argv[4])
c = cache_mod.TrajectoryCache(directory, background=True)
tr = joint_via(np.array([[0.0, 0.0], [1.0, 2.0]]), np.array([1.0]), dt=0.01)
c.put("ab" + "0" * 62, tr)
c.put("cd" + "1" * 62, tr)
if how == "exit":
    from robolang.cli import _exit_now
    _exit_now(0)
time.sleep(60)
"""


def _writer(how, directory, delays, exit_flush=10.0):
    return subprocess.Popen([sys.executable, "-c", _WRITER, how, str(directory), delays,
                             str(exit_flush)], stdout=subprocess.PIPE, text=True, cwd=ROOT,
                            env=dict(os.environ, PYTHONPATH=str(ROOT)))


def test_the_process_waits_for_pending_writes_at_exit(tmp_path):
    """``robolang``'s exit (exit handlers, then ``os._exit``) lets the writer finish."""
    p = _writer("exit", tmp_path, "0.3,0.3")
    out, _ = p.communicate(timeout=60)
    assert p.returncode == 0 and out.count("writing") == 2
    assert _files(tmp_path) == [f"ab/{KEY}.traj", f"cd/{OTHER}.traj"]
    fresh = TrajectoryCache(tmp_path)
    assert fresh.get(KEY) is not None and fresh.get(OTHER) is not None


def test_a_write_still_pending_after_the_exit_wait_is_abandoned_without_litter(tmp_path):
    p = _writer("exit", tmp_path, "60,60", exit_flush=0.5)
    out, _ = p.communicate(timeout=60)
    assert p.returncode == 0 and out.count("writing") == 1
    assert _files(tmp_path) == []                       # no entry, no temporary file
    fresh = TrajectoryCache(tmp_path)
    assert fresh.get(KEY) is None and fresh.bad_files == 0        # a plain miss


@pytest.mark.parametrize("writes_done", [0, 1])
def test_a_kill_during_a_background_write_leaves_no_torn_entry(tmp_path, writes_done):
    """SIGKILL while the writer is in the middle of an entry: what the next process sees is
    a valid hit (an entry written before) or a miss, never a torn entry or a temporary
    file."""
    p = _writer("kill", tmp_path, "60,60" if writes_done == 0 else "0,60")
    try:
        for _ in range(writes_done + 1):
            assert p.stdout.readline().strip() == "writing"
        if writes_done:                      # the first entry is complete before the kill
            deadline = 200
            while not (tmp_path / "ab" / f"{KEY}.traj").exists() and deadline:
                threading.Event().wait(0.05)
                deadline -= 1
        os.kill(p.pid, signal.SIGKILL)
    finally:
        p.wait(timeout=30)
        p.stdout.close()
    expected = [f"ab/{KEY}.traj"] if writes_done else []
    assert _files(tmp_path) == expected
    fresh = TrajectoryCache(tmp_path)
    assert (fresh.get(KEY) is not None) == bool(writes_done)
    assert fresh.get(OTHER) is None and fresh.bad_files == 0


# ------------------------------------------------------------------ stored scene verdicts
def _counting_checks(monkeypatch):
    from robolang.control import cell as cell_mod
    calls = []
    real = cell_mod.first_collision

    def counted(*a, **k):
        calls.append(1)
        return real(*a, **k)

    monkeypatch.setattr(cell_mod, "first_collision", counted)
    return calls


def _one_motion(robot, server, directory, *, before=None, grip=None):
    c = Controller(robot, server=server, cache_dir=directory)
    try:
        c.ipretraj()
        if before is not None:
            before(c)
        if grip is not None:
            c.grip(grip)
        c.jpos(A, 2.0)
        return c.report()["motions"][-1], c
    finally:
        c.close()


def test_a_hit_in_the_same_cell_is_not_collision_checked_again(robot, server, tmp_path,
                                                               monkeypatch):
    calls = _counting_checks(monkeypatch)
    first, _ = _one_motion(robot, server, tmp_path)
    assert first["cache"] == "miss" and len(calls) == 1
    again, _ = _one_motion(robot, server, tmp_path)      # a new process would read the same
    assert again["cache"] == "hit" and len(calls) == 1   # the stored verdict is this cell's
    # another cell (an obstacle far away, the gripper closed): checked again, and the entry
    # then keeps both verdicts
    far = lambda c: c.sphere("far", -1500, -1500, 300, 50)
    other, _ = _one_motion(robot, server, tmp_path, before=far)
    assert other["cache"] == "hit" and len(calls) == 2
    _one_motion(robot, server, tmp_path, before=far)
    _one_motion(robot, server, tmp_path)
    assert len(calls) == 2
    _one_motion(robot, server, tmp_path, grip=True)
    assert len(calls) == 3


def test_a_cached_trajectory_through_a_new_obstacle_is_refused(robot, server, tmp_path):
    """Guard (not a regression): a hit in a cell with an obstacle on its path is checked and
    refused; the cell without it then hits again."""
    from robolang.scene import CollisionRefused
    first, c = _one_motion(robot, server, tmp_path)
    traj = c.recording()
    mid = robot.fkine(traj.q_ref[len(traj.q_ref) // 2])[:3, 3] * 1000.0     # mm
    with pytest.raises(CollisionRefused):
        _one_motion(robot, server, tmp_path,
                    before=lambda c: c.sphere("in_the_way", *mid, 80))
    again, _ = _one_motion(robot, server, tmp_path)      # the cell without it: a hit
    assert again["cache"] == "hit"


def test_scene_verdicts_are_covered_by_the_digest(tmp_path):
    """A scene verdict added to an entry is written with a new digest: the file decodes
    with it; a changed verdict in the file is a damaged entry (a miss)."""
    cache = TrajectoryCache(tmp_path)
    cache.put(KEY, _traj(), "v")
    cache.add_scene(KEY, "s" * 64)
    data = cache.path(KEY).read_bytes()
    fresh = TrajectoryCache(tmp_path)
    assert fresh.lookup(KEY) is not None and fresh.scenes(KEY) == ("s" * 64,)
    cache.path(KEY).write_bytes(data.replace(b"s" * 64, b"t" * 64))
    found = TrajectoryCache(tmp_path).lookup(KEY)
    assert found[0] is None and "digest" in found[2]


def test_entries_of_the_previous_format_are_counted_old_and_cleared(tmp_path):
    """An entry of the CRC-32 format (magic ``robolang-cache\\0\\3``) is never read (its key is
    of the previous key format); ``cache info`` counts it apart and ``cache clear`` removes
    it."""
    from robolang.control.cache import clear_cache_dir, scan_cache_dir
    old = tmp_path / "ab" / f"{KEY}.traj"
    old.parent.mkdir()
    old.write_bytes(b"robolang-cache\x00\x03" + bytes(64))
    TrajectoryCache(tmp_path).put(OTHER, _traj())
    s = scan_cache_dir(tmp_path)
    assert (s["entries"], s["old"], s["damaged"], s["other"]) == (1, 1, 0, 0)
    assert clear_cache_dir(tmp_path) == 2 and _files(tmp_path) == []


def test_a_trajectory_read_from_disk_cannot_be_changed(tmp_path):
    """Guard (not a regression): the arrays of an entry read from disk are views of a
    read-only buffer (docs/control.md): writing into them or making them writable fails."""
    TrajectoryCache(tmp_path).put(KEY, _traj())
    traj, _, origin = TrajectoryCache(tmp_path).lookup(KEY)
    assert origin == "disk"
    for name in ("t", "q", "qd", "qdd"):
        a = getattr(traj, name)
        with pytest.raises(ValueError):
            a[..., 0] += 0.01
        with pytest.raises(ValueError):
            a.setflags(write=True)
