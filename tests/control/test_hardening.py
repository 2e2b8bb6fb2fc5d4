"""Hardening: cache hits are validated and checked, the key covers the code, times are
bounded before anything is allocated, an unusable cache directory only warns, the server's
error replies refuse one motion without dropping the link, the fallback validates like the
server."""

import os
import tracemalloc

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import robolang
from robolang.control import Controller, cache as cache_mod
from robolang.control.precompute import MAX_MOTION_S, Precompute
from robolang.errors import InputError, MotionRefused, ProtocolError
from robolang.motion import JointRequest
from robolang.server import start_local_server

A = (794.20, 4.76, 718.94, 5.97, -78.21)
B = (928.58, 0.00, 1122.93, 5.97, -78.21)


def _entries(directory):
    return sorted(directory.glob("??/*.traj"))


def _tamper(path, change, *, digest=True):
    """Rewrite an entry as an attacker who can write the cache directory: the arrays
    changed, the stored verdict kept, and (``digest``) a digest recomputed to match."""
    key, traj, verdict = cache_mod.decode_entry(path.read_bytes())
    arrays = {k: np.array(getattr(traj, k)) for k in ("t", "q", "qd", "qdd", "tau", "T")}
    change(arrays)
    data = cache_mod.encode_entry(key, _Arrays(arrays), verdict)
    if not digest:                         # the new content under the old digest
        old = path.read_bytes()
        data = data[:28] + old[28:32] + data[32:]
    path.write_bytes(data)


class _Arrays:
    def __init__(self, a):
        for k in ("t", "q", "qd", "qdd", "tau", "T"):
            setattr(self, k, a.get(k))


def _ramp_waist(a):                       # the review's repro: waist driven to 403°
    a["q"][:, 0] += np.linspace(0.0, 3.5, len(a["t"]))


def _bump_inside_limits(a):               # start and end kept, path changed, within limits
    m = len(a["t"])
    a["q"][:, 0] += 0.05 * np.sin(np.linspace(0.0, np.pi, m))


def _torque_over_limits(a):
    a["tau"] *= 100.0


def _no_tool_poses(a):                    # would hide a changed path from the pose check
    a["q"][:, 0] += 0.05 * np.sin(np.linspace(0.0, np.pi, len(a["t"])))
    del a["T"]


def _coarse_time_grid(a):                 # every other sample: the robot would move 2x fast
    for k in ("t", "q", "qd", "qdd", "tau", "T"):
        a[k] = a[k][::2]


@pytest.mark.parametrize("digest", [True, False], ids=["digest-recomputed", "digest-kept"])
@pytest.mark.parametrize("change", [_ramp_waist, _bump_inside_limits, _torque_over_limits,
                                    _no_tool_poses, _coarse_time_grid])
@pytest.mark.parametrize("op", ["jpos", "cpos"])
def test_tampered_cache_entry_is_recomputed_never_streamed(robot, server, tmp_path, sink, op,
                                                           change, digest):
    first = Controller(robot, server=server, cache_dir=tmp_path)
    try:
        first.ipretraj()
        getattr(first, op)(A, 3.0)
    finally:
        first.close()
    (entry,) = _entries(tmp_path)
    good = first.recording().q_ref
    _tamper(entry, change, digest=digest)
    second = Controller(robot, server=server, cache_dir=tmp_path, output=sink)
    try:
        second.ipretraj()
        getattr(second, op)(A, 3.0)
        motion = second.report()["motions"][0]
    finally:
        second.close()
    assert motion["source"] == "server" and motion["cache"] == "miss"
    assert sink.count("a cached trajectory is not valid for this motion") == 1
    assert second.cache.bad_files == 1 and second.cache.hits == 0
    np.testing.assert_array_equal(second.recording().q_ref, good)   # the real trajectory
    third = Controller(robot, server=server, cache_dir=tmp_path)     # the file was replaced
    try:
        third.ipretraj()
        getattr(third, op)(A, 3.0)
        assert third.report()["motions"][0]["source"] == "cache"
    finally:
        third.close()


def test_a_cached_trajectory_in_memory_cannot_be_changed(robot, server, sink):
    """Memory entries are views of one immutable bytes object: a later bug that writes
    into a cached array fails loudly instead of moving the robot on changed data."""
    c = Controller(robot, server=server, output=sink)
    try:
        c.ipretraj()
        c.jpos(A, 3.0)
        c.jpos(B, 3.0)
        (key, entry), = [(k, v) for k, v in c.cache._mem.items()][:1]
        traj = entry.traj
        for name in ("t", "q", "qd", "qdd", "tau", "T"):
            a = getattr(traj, name)
            with pytest.raises(ValueError):
                a[..., 0] += 0.01
            with pytest.raises(ValueError):
                a.setflags(write=True)
        c.home(3.0)
        c.jpos(A, 3.0)                          # home→A: a memory hit
        motions = c.report()["motions"]
    finally:
        c.close()
    assert motions[-1]["source"] == "cache"
    assert sink.count("a cached trajectory is not valid") == 0


def test_cache_key_covers_version_and_motion_source(robot, monkeypatch):
    req = JointRequest(np.zeros((2, 5)) + [[0.0] * 5, [0.1] * 5], [2.0])
    key = cache_mod.cache_key(robot, req)
    assert cache_mod.code_hash() == cache_mod.code_hash.__wrapped__()   # deterministic
    monkeypatch.setattr(robolang, "__version__", "9.9.9")
    assert cache_mod.cache_key(robot, req) != key
    monkeypatch.undo()
    monkeypatch.setattr(cache_mod, "code_hash", lambda: "0" * 64)
    assert cache_mod.cache_key(robot, req) != key


def test_code_hash_reads_the_motion_sources(tmp_path, monkeypatch):
    """The hash changes when any source byte of a listed package changes."""
    root = tmp_path / "robolang"
    for pkg in ("motion", "robot", "control"):
        (root / pkg).mkdir(parents=True)
        (root / pkg / "a.py").write_text("x = 1\n")
    monkeypatch.setattr(cache_mod, "__file__", str(root / "control" / "cache.py"))
    h0 = cache_mod.code_hash.__wrapped__()
    (root / "motion" / "a.py").write_text("x = 2\n")
    h1 = cache_mod.code_hash.__wrapped__()
    (root / "control" / "a.py").write_text("x = 3\n")          # not a trajectory package
    assert h0 != h1 == cache_mod.code_hash.__wrapped__()


# ---------------------------------------------------------------------------- time limits
def _peak_mib_and_error(fn):
    """``(peak MiB allocated, the exception raised or None)`` of calling ``fn()``."""
    error = None
    tracemalloc.start()
    try:
        fn()
    except Exception as exc:  # noqa: BLE001 - the caller asserts on it
        error = exc
    finally:
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    return peak / 2**20, error


@pytest.mark.parametrize("ipretraj", [False, True])
def test_huge_times_are_input_errors_naming_the_limit(robot, server, ipretraj):
    c = Controller(robot, server=server)
    try:
        if ipretraj:
            c.ipretraj()
        # the motion limit is the compute link's: 64 MiB / 168 bytes per sample (t, q, qd, qdd, tau
        # of 5 joints) = 399,457 samples, a motion of T s has floor(T/dt + 1/2) + 1 of them:
        # T <= 399.455 s
        for call, limit in ((lambda: c.wait(1e9), "3600"),
                            (lambda: c.wait(3600.5), "3600"),
                            (lambda: c.jpos((800, 0, 1000, 5, -78), 1e9), "399.455"),
                            (lambda: c.jang((0, 0, 0, 0, 0), 400), "399.455"),
                            (lambda: c.ccirc(A, B, 1e9), "399.455"),
                            (lambda: c.tacc(1e9), "399.455")):
            peak, error = _peak_mib_and_error(call)
            assert isinstance(error, InputError), error
            assert f"at most {limit} s" in str(error)
            assert any(s in str(error) for s in ("1e+09", "got 400 s", "3600.5"))
            assert peak < 5                                 # nothing big was allocated
        c.jvia(A, 250.0)
        with pytest.raises(InputError, match="at most 399.455 s.*got 500 s"):
            c.jpos(B, 250.0)
        assert c.report()["motions"] == [] and c.status()["time_s"] == 0.0
        c.wait(0.01)                                    # a sane WAIT still runs
    finally:
        c.close()


def test_huge_wait_through_the_interpreter(robot):
    from robolang.lang import Interpreter, parse
    from robolang.lang.errors import ProgramRuntimeError
    for text in ("10 WAIT 1e9\n", "10 JPOS 800 0 1000 5 -78 1e9\n"):
        c = Controller(robot)
        try:
            with pytest.raises(ProgramRuntimeError) as info:
                Interpreter(parse(text, "big.rob"), c, output=lambda s: None).run()
        finally:
            c.close()
        assert "ILLEGAL QUANTITY" in str(info.value)
        assert ("3600 s" if "WAIT" in text else "399.455 s") in str(info.value)
        assert "10" in str(info.value)


def test_precompute_bounds_motion_length_itself(robot):
    p = Precompute(robot)
    req = JointRequest(np.zeros((2, 5)), [MAX_MOTION_S * 10])
    with pytest.raises(InputError, match="at most 399.455 s"):
        p.trajectory(req, req.points)


# ---------------------------------------------------------------------------- cache dir
def _bad_dirs(tmp_path):
    plain = tmp_path / "plain-file"
    plain.write_text("not a directory")
    yield plain                                   # like --cache-dir /dev/null
    yield plain / "below"                          # a parent is a file
    if os.geteuid() != 0:                          # root writes anywhere
        ro = tmp_path / "read-only"
        ro.mkdir()
        ro.chmod(0o500)
        yield ro


def test_unusable_cache_dir_warns_once_and_runs_in_memory(robot, server, tmp_path, sink):
    for directory in _bad_dirs(tmp_path):
        sink.lines.clear()
        c = Controller(robot, server=server, cache_dir=directory, output=sink)
        try:
            c.ipretraj()
            for tg in (A, B, A, B):
                c.jpos(tg, 3.0)
            motions = c.report()["motions"]
            status = c.status()
        finally:
            c.close()
        assert sink.count("warning: cannot write the trajectory cache directory") == 1
        assert str(directory) in sink.lines[0]
        assert [m["cache"] for m in motions] == ["miss", "miss", "miss", "hit"]
        assert status["cache_disk_entries"] == 0 and status["cache_entries"] == 3


def test_cache_dir_dev_null_via_cli(tmp_path):
    import subprocess
    import sys
    prog = tmp_path / "p.rob"
    prog.write_text("10 JPOS 794.2 4.76 718.94 5.97 -78.21 3\n")
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    proc = subprocess.run([sys.executable, "-m", "robolang", "run", str(prog), "--cache-dir",
                           os.devnull], cwd=root, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr


# ---------------------------------------------------------------------------- server errors
@pytest.fixture(scope="module")
def small_server():
    """A server whose replies are at most 1 MiB (about 3.5 s of IRB-6 trajectory)."""
    proc, host, port = start_local_server(timeout=30, args=("--max-reply-mib", "1"))
    yield f"{host}:{port}"
    proc.stop()


def test_oversized_motion_is_refused_and_the_link_stays_up(robot, small_server, sink):
    c = Controller(robot, server=small_server, output=sink)
    try:
        c.ipretraj()
        with pytest.raises(InputError) as info:
            c.jpos(A, 30.0)                        # ~30 000 samples: > 1 MiB
        assert "compute server" in str(info.value)
        assert c.precompute.link != "down"
        c.jpos(A, 3.0)                             # the next motion: the server still
        c.jpos(B, 3.0)
        rep = c.report()
    finally:
        c.close()
    assert [m["source"] for m in rep["motions"]] == ["server", "server"]
    assert rep["program"]["fallbacks"] == 0
    assert not any("warning" in line for line in sink.lines)


def test_oversized_motion_refused_at_its_line(robot, small_server):
    from robolang.lang import Interpreter, parse
    from robolang.lang.errors import ProgramRuntimeError
    text = "10 IPRETRAJ\n20 JPOS 794.20 4.76 718.94 5.97 -78.21 30\n30 QPRETRAJ\n"
    c = Controller(robot, server=small_server)
    try:
        with pytest.raises(ProgramRuntimeError) as info:
            Interpreter(parse(text, "big.rob"), c, output=lambda s: None).run()
    finally:
        c.close()
    assert "20" in str(info.value) and "ILLEGAL QUANTITY" in str(info.value)


@pytest.mark.parametrize("code, error, text", [
    ("internal", MotionRefused, "compute server failed on this motion"),
    ("too-large", InputError, "too large for the compute-server link")])
def test_server_error_reply_refuses_the_motion_only(robot, server, sink, code, error, text):
    """The server's ERROR replies about one motion (as the client raises them)."""
    c = Controller(robot, server=server, output=sink)
    try:
        c.ipretraj()
        real = c.precompute.client.compute

        def broken(req):
            exc = ProtocolError(f"compute server: {code} reply")
            exc.code = code
            raise exc

        c.precompute.client.compute = broken
        with pytest.raises(error, match=text):
            c.jpos(A, 3.0)
        c.precompute.client.compute = real
        c.jpos(A, 3.0)
        rep = c.report()
    finally:
        c.close()
    assert [m["source"] for m in rep["motions"]] == ["server"]
    assert not any("warning" in line for line in sink.lines)


def test_lost_server_warns_once_with_trace_and_output(robot, sink):
    trace = []
    c = Controller(robot, output=sink, trace=trace.append)
    try:
        c.ipretraj()
        c.precompute.process.kill()
        c.jpos(A, 3.0)
        c.jpos(B, 3.0)
    finally:
        c.close()
    warnings = [s for s in sink.lines + trace if "compute server lost" in s]
    assert len(warnings) == 1


# ---------------------------------------------------------------------------- fallback checks
@pytest.mark.parametrize("link", ["off", "down"])
def test_fallback_refuses_a_circle_through_one_point(robot, link):
    c = Controller(robot)
    try:
        c.jpos(A, 3.0)
        if link == "down":
            c.ipretraj()
            c.precompute.process.kill()
        with pytest.raises(InputError, match="distinct"):
            c.ccirc(A, A, 2.0)
        assert len(c.report()["motions"]) == 1
    finally:
        c.close()



@settings(max_examples=30, deadline=None)
@given(st.floats(1e-3, 1e300))
def test_wait_limit_property(robot, t):
    """check_only WAIT: every time up to the limit advances the clock, every longer one is
    an InputError (nothing advances)."""
    c = Controller(robot, check_only=True)
    if t <= 3600.0:
        c.wait(t)
        assert c.status()["time_s"] == pytest.approx(round(t / c.dt) * c.dt, abs=1e-6)
    else:
        with pytest.raises(InputError, match="at most 3600 s"):
            c.wait(t)
        assert c.status()["time_s"] == 0.0
    c.close()
