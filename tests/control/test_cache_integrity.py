"""The cache against tampering and for the user's files: digests, sampled re-derivation,
stored verdicts, a clear that deletes only the cache's files, writes that leave no temporary
file after a kill and that write through a user's symbolic link (docs/control.md, "What the
cache guarantees")."""

import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, example, given, settings, strategies as st

from robolang.control import Controller
from robolang.control import precompute as pre_mod
from robolang.control.experiments import run_thesis
from robolang.motion import joint_via

ROOT = Path(__file__).resolve().parents[2]
FIELDS = ("t", "q", "qd", "qdd", "tau", "T")


def _entry_files(directory):
    return sorted(p for p in Path(directory).glob("??/*") if p.suffix in (".traj", ".npz"))


def _rewrite(path, change):
    """An attacker who can write the cache directory rewrites an entry: arrays changed and
    every digest the format has recomputed, so the file is self-consistent."""
    if path.suffix == ".npz":                                    # the format before digests
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: np.array(z[k]) for k in z.files}
        change(arrays)
        with open(path, "wb") as fh:
            np.savez(fh, **arrays)
        return
    from robolang.control import cache as cache_mod
    key, traj, verdict = cache_mod.decode_entry(path.read_bytes())
    arrays = {k: np.array(getattr(traj, k)) for k in FIELDS}
    change(arrays)
    holder = type("T", (), {})()
    for k in FIELDS:
        setattr(holder, k, arrays[k])
    path.write_bytes(cache_mod.encode_entry(key, holder, verdict))


def _thesis(robot, server, directory, sink=None):
    c = Controller(robot, server=server, cache_dir=directory, output=sink)
    try:
        rep = run_thesis(c, settle=0.0)
    finally:
        c.close()
    return c, rep


@pytest.mark.parametrize("factor", [1.3, 2.0, -1.0, 0.0])
def test_scaled_torques_in_a_self_consistent_entry_are_caught(robot, server, tmp_path, sink,
                                                              factor):
    first, _ = _thesis(robot, server, tmp_path)
    files = _entry_files(tmp_path)
    assert len(files) == 2
    for f in files:
        _rewrite(f, lambda a: a.__setitem__("tau", a["tau"] * factor))
    second, rep = _thesis(robot, server, tmp_path, sink)
    assert [m["source"] for m in rep["motions"]] == ["server", "server"]     # recomputed
    assert rep["program"]["cache_hits"] == 0
    assert sink.count("a cached trajectory is not valid for this motion") == 2
    np.testing.assert_array_equal(second.recording().tau_ff, first.recording().tau_ff)


def test_a_warm_hit_is_not_checked_again(robot, server, tmp_path, monkeypatch):
    """The check's verdict is stored in the entry: a disk hit re-derives a few samples but
    neither re-runs the check nor the full validation."""
    _thesis(robot, server, tmp_path)
    calls = []
    monkeypatch.setattr(pre_mod, "check_request", lambda *a, **k: calls.append("check"))
    monkeypatch.setattr(pre_mod, "_validate", lambda *a, **k: calls.append("validate"))
    _, rep = _thesis(robot, server, tmp_path)
    assert [m["source"] for m in rep["motions"]] == ["cache", "cache"]
    assert calls == []


def test_a_verdict_of_other_check_code_is_checked_again_and_restored(robot, server, tmp_path,
                                                                     monkeypatch):
    from robolang.control import cache as cache_mod
    _thesis(robot, server, tmp_path)
    monkeypatch.setattr(pre_mod, "check_hash", lambda: "another check")
    calls = []
    real = pre_mod.check_request
    monkeypatch.setattr(pre_mod, "check_request",
                        lambda *a, **k: (calls.append(1), real(*a, **k)))
    c, rep = _thesis(robot, server, tmp_path)
    assert [m["source"] for m in rep["motions"]] == ["cache", "cache"] and len(calls) == 2
    verdicts = {cache_mod.decode_entry(f.read_bytes())[2] for f in _entry_files(tmp_path)}
    assert verdicts == {c.precompute.verdict_key(pre_mod.JointRequest(
        np.zeros((2, 5)), [1.0])), c.precompute.verdict_key(pre_mod.CartesianRequest(
            np.stack([np.eye(4)] * 2), [1.0], np.zeros(5)))}


def test_cache_clear_deletes_only_the_caches_files(robot, server, tmp_path):
    _thesis(robot, server, tmp_path)
    entries = _entry_files(tmp_path)
    assert len(entries) == 2
    sub = entries[0].parent
    rec = Controller(robot, server=server)
    try:
        rec.wait(0.01)
        rec.recording().save(sub / "myrun.npz")              # --save d/ab/myrun.npz
    finally:
        rec.close()
    # a key's name that is not the entry's (the last digit changed; a key may end in 0)
    last = "0" if entries[0].stem[-1] != "0" else "1"
    lookalike = sub / (entries[0].stem[:-1] + last + entries[0].suffix)
    lookalike.write_bytes(b"my own notes")
    old_key = "ee" + "7" * 62                                # the format before digests
    (tmp_path / "ee").mkdir()
    with open(tmp_path / "ee" / f"{old_key}.npz", "wb") as fh:
        np.savez(fh, key=np.frombuffer(old_key.encode(), np.uint8), t=np.zeros(2),
                 format=np.frombuffer(b"robolang-trajectory-v2", np.uint8))
    (tmp_path / "zz").mkdir()
    (tmp_path / "zz" / "notes.txt").write_text("mine")
    info = subprocess.run([sys.executable, "-m", "robolang", "cache", "info", "--cache-dir",
                           str(tmp_path)], capture_output=True, text=True, timeout=120,
                          cwd=ROOT, env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert info.returncode == 0, info.stderr
    assert ": 2 trajector" in info.stdout and "3 other files" in info.stdout, info.stdout
    assert "1 entry (of an older format" in info.stdout, info.stdout
    done = subprocess.run([sys.executable, "-m", "robolang", "cache", "clear", "--cache-dir",
                           str(tmp_path)], capture_output=True, text=True, timeout=120,
                          cwd=ROOT, env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert "removed 3 cached trajectories" in done.stdout, done.stdout + done.stderr
    assert not (tmp_path / "ee").exists()
    assert (sub / "myrun.npz").is_file() and lookalike.read_bytes() == b"my own notes"
    assert (tmp_path / "zz" / "notes.txt").read_text() == "mine"
    assert not [e for e in entries if e.exists()]


def test_a_damaged_entry_is_counted_apart_and_cleared(robot, server, tmp_path):
    from robolang.control.cache import TrajectoryCache, clear_cache_dir, scan_cache_dir
    cache = TrajectoryCache(tmp_path)
    tr = joint_via(np.array([[0.0, 0.0], [1.0, 2.0]]), np.array([1.0]), dt=0.01)
    cache.put("ab" + "0" * 62, tr)
    cache.put("cd" + "1" * 62, tr)
    f = cache.path("cd" + "1" * 62)
    data = bytearray(f.read_bytes())
    data[-3] ^= 0x40                                         # one flipped bit
    f.write_bytes(bytes(data))
    s = scan_cache_dir(tmp_path)
    assert (s["entries"], s["damaged"], s["other"]) == (1, 1, 0)
    assert TrajectoryCache(tmp_path).get("cd" + "1" * 62) is None
    assert clear_cache_dir(tmp_path) == 1 and not list(tmp_path.rglob("*.traj"))


_KILLED_WRITER = """
import sys, time
from robolang.atomic import atomic_write
def write(fh):
    fh.write(b"x" * 100000)
    fh.flush()
    print("writing", flush=True)
    time.sleep(60)
atomic_write(sys.argv[1], write)
"""


def test_a_writer_killed_mid_write_leaves_no_temporary_file(tmp_path):
    target = tmp_path / "prog.rob"
    target.write_text("10 PRINT 1\n")
    p = subprocess.Popen([sys.executable, "-c", _KILLED_WRITER, str(target)],
                         stdout=subprocess.PIPE, text=True, cwd=ROOT,
                         env=dict(os.environ, PYTHONPATH=str(ROOT)))
    try:
        assert p.stdout.readline().strip() == "writing"
        os.kill(p.pid, signal.SIGKILL)
    finally:
        p.wait(timeout=30)
        p.stdout.close()
    assert sorted(x.name for x in tmp_path.iterdir()) == ["prog.rob"]
    assert target.read_text() == "10 PRINT 1\n"


def test_save_over_a_symlink_writes_through_to_its_target(tmp_path):
    from robolang.repl.files import write_atomic
    real = tmp_path / "real"
    real.mkdir()
    target = real / "prog.rob"
    target.write_text("10 PRINT 1\n")
    os.chmod(target, 0o640)
    link = tmp_path / "prog.rob"
    link.symlink_to(target)
    write_atomic(link, "10 PRINT 2\n")
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert target.read_text() == "10 PRINT 2\n" and (target.stat().st_mode & 0o777) == 0o640
    assert sorted(x.name for x in real.iterdir()) == ["prog.rob"]


def test_a_link_planted_in_the_cache_never_redirects_a_write(tmp_path):
    """Guard (not a regression): the cache replaces a link at an entry's name by its entry;
    the file the link pointed to is not touched."""
    from robolang.control.cache import TrajectoryCache
    victim = tmp_path / "victim.txt"
    victim.write_text("keep")
    cache = TrajectoryCache(tmp_path / "c")
    key = "ab" + "0" * 62
    cache.path(key).parent.mkdir(parents=True)
    cache.path(key).symlink_to(victim)
    assert TrajectoryCache(tmp_path / "c").get(key) is None     # a link is not read either
    cache.put(key, joint_via(np.array([[0.0], [1.0]]), np.array([1.0]), dt=0.01))
    assert victim.read_text() == "keep" and not cache.path(key).is_symlink()


class _EverySample:
    """An rng whose "random" interior samples are all of them."""

    def integers(self, lo, hi, size):
        return np.arange(lo, hi)


def _pose(robot, tg):
    return robot.target_to_pose(np.array(tg[:3]) / 1000.0, np.radians(tg[3]), np.radians(tg[4]))


A_ = (794.20, 4.76, 718.94, 5.97, -78.21)
B_ = (928.58, 0.00, 1122.93, 5.97, -78.21)
C_ = (879.46, -165.49, 1381.27, 5.11, -77.89)
D_ = (594.14, 554.94, 1160.23, 5.20, -77.73)


def _requests(robot):
    from robolang.motion import CartesianRequest, CircularRequest, JointRequest
    q0 = robot.home()
    qa = robot.ikine(_pose(robot, A_), q0=q0)
    qb = robot.ikine(_pose(robot, B_), q0=qa)
    out = [(JointRequest(np.stack([q0, qb, qa]), [2.0, 3.0], tacc=tacc), None)
           for tacc in (0.1, 0.2, 0.5)]
    out.append((CartesianRequest(np.stack([robot.fkine(qa), _pose(robot, C_),
                                           _pose(robot, D_)]), [1.0, 4.0], qa), qa))
    out.append((CircularRequest(np.stack([robot.fkine(qa), _pose(robot, B_),
                                          _pose(robot, C_)]), 3.0, qa), qa))
    return out


def test_valid_trajectories_re_derive_at_every_sample(robot):
    """No false alarm: what the engine computes passes the sampled re-derivation at every
    sample, for joint motions (short and long blends), lines and an arc."""
    from robolang.motion import compute
    for req, q0 in _requests(robot):
        traj = compute(robot, req)
        points = req.points if q0 is None else np.stack([q0, traj.q[-1]])
        pre_mod.verify_sampled(robot, traj, req, points, _EverySample())


@pytest.mark.parametrize("what,change", [
    ("torques", lambda a: a.__setitem__("tau", a["tau"] * 1.3)),
    ("speeds", lambda a: a.__setitem__("qd", a["qd"] * 1.3)),      # tau recomputed below
    ("accelerations", lambda a: a.__setitem__("qdd", a["qdd"] * 1.3)),
    ("tool poses", lambda a: a["T"].__setitem__((slice(None), 0, 3), a["T"][:, 0, 3] + 1e-3)),
    ("sampled every", lambda a: a["t"].__setitem__(slice(1, -1), a["t"][1:-1] + 3e-4)),
])
def test_a_consistent_rewrite_of_one_quantity_is_caught(robot, what, change):
    """Each quantity on its own, the torques recomputed by rne so that only the changed
    quantity disagrees (for speeds and accelerations)."""
    from dataclasses import replace
    from robolang.motion import compute
    req, _ = _requests(robot)[1]
    traj = compute(robot, req)
    a = {k: np.array(getattr(traj, k)) for k in FIELDS}
    change(a)
    if what in ("speeds", "accelerations"):
        a["tau"] = robot.rne(a["q"], a["qd"], a["qdd"], armature=True, friction=True)
    bad = replace(traj, **a)
    with pytest.raises(pre_mod.ProtocolError, match=what):
        pre_mod.verify_sampled(robot, bad, req, req.points, np.random.default_rng())


def test_atomic_write_without_linkat_uses_a_named_temporary_file(tmp_path, monkeypatch):
    """Guard: where an unnamed file cannot be named (a sandbox), the write still happens
    atomically through a named temporary file, removed on failure."""
    import errno
    from robolang import atomic

    def refuse(*a, **k):
        raise PermissionError(errno.EPERM, "linkat refused")

    monkeypatch.setattr(atomic.os, "link", refuse)
    target = tmp_path / "f.bin"
    atomic.atomic_write(target, lambda fh: fh.write(b"data"))
    assert target.read_bytes() == b"data" and sorted(os.listdir(tmp_path)) == ["f.bin"]
    with pytest.raises(ZeroDivisionError):
        atomic.atomic_write(target, lambda fh: 1 / 0)
    assert target.read_bytes() == b"data" and sorted(os.listdir(tmp_path)) == ["f.bin"]


@pytest.mark.parametrize("header", [
    b'{"format":"robolang-cache-entry-v4","key":"K","verdict":null,"arrays":[["t",[-1],0]]}',
    b'{"format":"robolang-cache-entry-v4","key":"K","verdict":null,"arrays":[["t",[9e18],0]]}',
    # beyond a C long: the size test must not overflow (it raised OverflowError)
    b'{"format":"robolang-cache-entry-v4","key":"K","verdict":null,"arrays":[["t",[18446744073709551616],0]]}',
    b'{"format":"robolang-cache-entry-v4","key":"K","verdict":null,"arrays":[["t",[4294967296,4294967296],0]]}',
    b'{"format":"robolang-cache-entry-v4","key":"K","verdict":7,"arrays":[]}',
    b'{"format":"robolang-cache-entry-v4","key":"K","verdict":null,"arrays":[["x",[1],0]]}',
    b'{"format":"robolang-cache-entry-v4","key":"K","verdict":null,"arrays":"t"}',
    b'{"format":"other","key":"K","verdict":null,"arrays":[]}',
    b'[1, 2, 3]',
    b'\xff\xfe not json',
])
def test_a_hostile_header_with_a_valid_digest_is_a_miss(tmp_path, header):
    """An attacker's header (digest recomputed) never raises past the cache: a miss with a
    reason, the file (it carries the header) deleted."""
    import xxhash
    from robolang.control import cache as cache_mod
    key = "ab" + "0" * 62
    header = header.replace(b"K", key.encode())
    header += b" " * (-(cache_mod.PREFIX + len(header)) % 8)
    # the layout of docs/control.md: magic, XXH3-64 of the rest, header length, header, arrays
    rest = len(header).to_bytes(8, "little") + header + np.arange(16.0).tobytes()
    data = cache_mod.MAGIC + xxhash.xxh3_64_intdigest(rest).to_bytes(8, "little") + rest
    c = cache_mod.TrajectoryCache(tmp_path)
    c.path(key).parent.mkdir(parents=True)
    c.path(key).write_bytes(data)
    found = c.lookup(key, 5)
    assert found is not None and found[0] is None and isinstance(found[2], str)
    assert c.bad_files == 1 and not c.path(key).exists()


def test_truncated_or_flipped_entries_are_misses(tmp_path):
    from robolang.control.cache import TrajectoryCache
    tr = joint_via(np.array([[0.0, 0.0], [1.0, 2.0]]), np.array([1.0]), dt=0.01)
    key = "cd" + "1" * 62
    TrajectoryCache(tmp_path).put(key, tr)
    good = TrajectoryCache(tmp_path).path(key).read_bytes()
    rng = np.random.default_rng(7)
    cuts = list(range(0, len(good), max(1, len(good) // 40)))
    hlen = int.from_bytes(good[24:32], "little")
    flips = list(range(32 + hlen)) + list(rng.integers(32 + hlen, len(good), 40))  # every
    # byte of prefix and header, and some of the arrays
    for bad in [good[:k] for k in cuts] + [
            good[:i] + bytes([good[i] ^ 1]) + good[i + 1:] for i in flips]:
        c = TrajectoryCache(tmp_path)
        c.path(key).write_bytes(bad)
        found = c.lookup(key, 2)
        assert found is None or found[0] is None, "a damaged entry was served"


@settings(max_examples=40, deadline=None)
@given(st.lists(st.lists(st.floats(-0.4, 0.4), min_size=5, max_size=5), min_size=1,
                max_size=3),
       st.lists(st.floats(0.3, 3.0), min_size=3, max_size=3),
       st.sampled_from([0.01, 0.05, 0.1, 0.2]), st.sampled_from([0.0005, 0.001, 0.002, 0.01]),
       st.booleans())
# a blend of two samples (tacc = dt), once a false alarm on the accelerations
@example(steps=[[0.0, 0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0, 0.125]],
         times=[1.0, 1.0, 1.0], tacc=0.01, dt=0.01, cartesian=False)
def test_no_false_alarm_on_any_valid_motion(robot, steps, times, tacc, dt, cartesian):
    """Whatever the engine computes and checks passes the re-derivation at every sample:
    joint motions and lines, short blends, coarse servo periods."""
    from robolang.errors import InputError, MotionRefused
    from robolang.motion import CartesianRequest, JointRequest, compute
    q0 = np.asarray(robot.home(), dtype=float)
    k = len(steps)
    try:
        if cartesian:
            poses = [robot.fkine(q0)]
            for d in steps:
                T = poses[-1].copy()
                T[:3, 3] += 0.3 * np.asarray(d[:3])
                poses.append(T)
            req = CartesianRequest(np.stack(poses), times[:k], q0, tacc=tacc, dt=dt)
        else:
            pts = q0 + np.cumsum([np.zeros(5)] + [np.asarray(d) for d in steps], axis=0)
            req = JointRequest(pts, times[:k], tacc=tacc, dt=dt)
        traj = compute(robot, req)
    except (MotionRefused, InputError):
        assume(False)
    points = np.stack([q0, traj.q[-1]]) if cartesian else req.points
    pre_mod.verify_sampled(robot, traj, req, points, _EverySample())


def test_a_cached_entry_the_setpoint_guard_refuses_is_discarded_and_recomputed(
        robot, server, tmp_path, sink):
    """One spike of 0.2 rad in the middle of a cached waist trajectory (digest recomputed)
    escapes the 16 random samples on most reads, but a step of 0.2 rad in 1 ms is 200 rad/s,
    far past the waist's 95 °/s: the setpoint guard refuses it. The entry is then discarded
    and the motion computed again, so the run goes on and the next run hits a good entry
    (before, the same motion was refused on every run until the cache was cleared)."""
    first, _ = _thesis(robot, server, tmp_path)
    for f in _entry_files(tmp_path):
        def spike(a):
            q = a["q"]
            q[len(q) // 2, 0] += 0.2
            a["q"] = q
        _rewrite(f, spike)
    second, rep = _thesis(robot, server, tmp_path, sink)
    assert sink.count("fails the setpoint guard") + sink.count("not valid for this motion") == 2
    assert [m["source"] for m in rep["motions"]] == ["server", "server"]
    np.testing.assert_array_equal(second.recording().q_ref, first.recording().q_ref)
    _, rep = _thesis(robot, server, tmp_path)
    assert [m["source"] for m in rep["motions"]] == ["cache", "cache"]


def test_the_samples_are_drawn_from_the_systems_random_source():
    """The interior samples of a disk hit come from ``os.urandom`` in the range asked
    (2 … m−3 for ``integers(2, m − 2)``), fresh on each call: 4,000 draws from 4 values
    give each (each misses with probability (3/4)⁴⁰⁰⁰), and two draws of 16 from 9,997
    differ (equal with probability 9,997⁻¹⁶)."""
    s = pre_mod.SystemSamples()
    got = np.concatenate([s.integers(2, 6, size=16) for _ in range(250)])
    assert got.dtype == np.intp and sorted(set(got.tolist())) == [2, 3, 4, 5]
    assert not np.array_equal(s.integers(2, 9999, size=16), s.integers(2, 9999, size=16))


def test_a_disk_hit_does_not_import_numpy_random(tmp_path):
    """A disk hit draws its samples without ``numpy.random`` (whose import costs ≈ 7 ms,
    docs/performance.md "Cache"), and the hit is a hit: the samples re-derive."""
    code = f"""
import sys
import numpy as np
from robolang.control.cache import TrajectoryCache, cache_key
from robolang.control.experiments import thesis_robot
from robolang.control.precompute import Precompute
from robolang.motion import JointRequest, compute
robot = thesis_robot()
q0 = np.asarray(robot.home(), dtype=float)
req = JointRequest(np.stack([q0, q0 + 0.3]), [2.0])
pc = Precompute(robot, cache=TrajectoryCache({str(tmp_path)!r}))
pc.cache.put(cache_key(robot, req), compute(robot, req), pc.verdict_key(req))
pc.cache.flush()
fresh = Precompute(robot, cache=TrajectoryCache({str(tmp_path)!r}))
fresh.state = "down"
ans = fresh.trajectory(req, req.points)
assert fresh.cache.hits == 1 and ans.source == "cache", ans.source
print("numpy.random" in sys.modules)
"""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                       timeout=120)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == "False"


@pytest.mark.parametrize("frac,caught", [(0.9, False), (1.1, True)])
def test_a_speed_off_by_the_limit_slack_at_a_cruise_sample(robot, frac, caught):
    """Guard of the rate bound (docs/control.md): where ``q`` is linear in time (the cruise
    of a joint motion) both difference quotients equal the speed, their spread and the
    third difference vanish, and what is left of the slack is 1e-3 of the largest speed
    limit: a speed off by 0.9 of that passes, by 1.1 of it is refused (the torque
    recomputed by rne so that only the speed disagrees)."""
    from dataclasses import replace
    from robolang.motion import compute
    req, _ = _requests(robot)[1]                 # 2 s + 3 s, tacc 0.2: cruise at t = 1 s
    traj = compute(robot, req)
    i = int(round(1.0 / req.dt))
    d = np.diff(traj.q[i - 1:i + 3], axis=0)
    assert np.allclose(d, d[0], rtol=0, atol=1e-12)      # linear there (the premise)
    a = {k: np.array(getattr(traj, k)) for k in FIELDS}
    a["qd"][i, 0] += frac * 1e-3 * float(np.max(robot.qd_max))
    a["tau"][i] = robot.rne(a["q"][i], a["qd"][i], a["qdd"][i], armature=True, friction=True)
    bad = replace(traj, **a)

    class _Only:
        def integers(self, lo, hi, size):
            return np.array([i])

    if caught:
        with pytest.raises(pre_mod.ProtocolError, match="speeds"):
            pre_mod.verify_sampled(robot, bad, req, req.points, _Only())
    else:
        pre_mod.verify_sampled(robot, bad, req, req.points, _Only())


@pytest.mark.parametrize("field", FIELDS)
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf, "both"])
def test_a_non_finite_value_in_a_self_consistent_entry_is_a_miss(tmp_path, field, bad):
    """Guard of the read's finite test (docs/control.md): one NaN or infinity — or +inf and
    −inf together, whose sum is NaN — anywhere in any array of an entry whose digest was
    recomputed is a miss naming it, and the file is deleted."""
    from robolang.control import cache as cache_mod
    traj = joint_via(np.array([[0.0, 0.0], [1.0, -0.5]]), np.array([1.0]), dt=0.001)
    from robolang.motion import Trajectory
    a = {k: np.array(getattr(traj, k)) for k in ("t", "q", "qd", "qdd")}
    a["tau"] = np.zeros_like(a["q"])
    a["T"] = np.broadcast_to(np.eye(4), (len(a["t"]), 4, 4)).copy()
    flat = a[field].reshape(-1)
    if bad == "both":
        flat[len(flat) // 3], flat[2 * len(flat) // 3] = np.inf, -np.inf
    else:
        flat[len(flat) // 2] = bad
    key = "cd" + "1" * 62
    cache = cache_mod.TrajectoryCache(tmp_path)
    path = cache.path(key)
    path.parent.mkdir(parents=True)
    path.write_bytes(cache_mod.encode_entry(key, Trajectory(**a), None))
    found = cache_mod.TrajectoryCache(tmp_path).lookup(key)
    assert found[0] is None and "non-finite" in found[2]
    assert not path.exists()
