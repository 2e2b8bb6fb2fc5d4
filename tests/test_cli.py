"""The `robolang` command as users run it: exit codes, messages, no tracebacks."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def robolang(*args, cwd=ROOT, timeout=300):
    return subprocess.run([sys.executable, "-m", "robolang", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=timeout)


def test_check_passes_the_thesis_program():
    p = robolang("check", "programs/thesis.rob", "--no-cache")
    assert p.returncode == 0, p.stdout + p.stderr
    assert "thesis.rob: OK, 2 motions checked, nothing moved" in p.stdout


def test_check_lists_every_problem_with_its_line():
    p = robolang("check", "programs/fails_check.rob", "--no-cache")
    assert p.returncode == 1
    for code in ("?OUT OF REACH IN 20", "?TIME TOO SHORT IN 30", "?TOO FAST IN 35",
                 "?LIMIT IN 40", "?VIA MISMATCH IN 60"):
        assert code in p.stdout
    assert "Traceback" not in p.stdout + p.stderr


def test_syntax_error_is_file_line_column_with_caret_and_hint(tmp_path):
    bad = tmp_path / "bad.rob"
    bad.write_text("10 IPRETRAJ\n20 JPOS 800 0 1000 5\n30 STOP\n")
    for cmd in ("run", "check"):
        p = robolang(cmd, str(bad), "--no-cache")
        assert p.returncode == 1
        assert f"{bad}:2:" in p.stderr
        assert "JPOS takes x y z t4 t5 [t] (5 or 6 values), got 4" in p.stderr
        assert "^" in p.stderr and "Traceback" not in p.stderr


def test_usage_errors_exit_2_with_a_message(tmp_path):
    missing = tmp_path / "missing.rob"
    for args, message in ((["run"], "the following arguments are required: file"),
                          (["run", str(missing)],
                           f"robolang: cannot read {missing}: No such file or directory"),
                          (["run", "programs/thesis.rob", "--server", "nonsense"], "HOST:PORT"),
                          (["frobnicate"], "invalid choice: 'frobnicate'")):
        p = robolang(*args)
        assert p.returncode == 2, args
        assert message in p.stderr, (args, p.stderr)
        assert p.stdout == "" and "Traceback" not in p.stderr


def test_run_thesis_reaches_its_last_target(tmp_path):
    p = robolang("run", "programs/thesis.rob", "--cache-dir", str(tmp_path / "c"))
    assert p.returncode == 0, p.stderr
    assert "motions 2 (0 on fallback" in p.stdout and "cache 0 hits, 2 misses" in p.stdout
    # the second run computes nothing: both motions come from the disk cache
    p2 = robolang("run", "programs/thesis.rob", "--cache-dir", str(tmp_path / "c"))
    assert p2.returncode == 0 and "cache 2 hits, 0 misses" in p2.stdout
    cleared = robolang("cache", "clear", "--cache-dir", str(tmp_path / "c"))
    assert cleared.returncode == 0 and "removed 2 cached trajectories" in cleared.stdout


def test_cache_refuses_a_file_for_its_directory(tmp_path):
    # a file is not an empty cache: info and clear say so, a usage error (docs/cli.md)
    f = tmp_path / "notes.txt"
    f.write_text("mine\n")
    for action in ("info", "clear"):
        p = robolang("cache", action, "--cache-dir", str(f))
        assert (p.returncode, p.stdout) == (2, "")
        assert p.stderr == f"robolang: cache: --cache-dir {f}: not a directory\n"
    assert f.read_text() == "mine\n"


def test_target_command_prints_the_pose():
    p = robolang("target", "928.58", "0", "1122.93", "5.97", "-78.21")
    assert p.returncode == 0
    assert "within joint limits: yes" in p.stdout
    assert "21.390" in p.stdout  # a2 of the thesis' first target, ABB degrees


def test_target_command_takes_the_robots_form():
    """--robot ur5: six values x y z a b c; the printed joint angles, put through Pinocchio's
    own model of the UR5's URDF file, reach the pose built by hand: 0 0 180 is the tool's
    z axis straight down, R = diag(1, -1, -1) (docs/robots.md, "Pose convention")."""
    from importlib import metadata
    try:
        metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        pytest.skip("pip install -e '.[robots]'")
    import numpy as np
    import pinocchio as pin
    from robolang.robot import descriptions
    p = robolang("target", "--robot", "ur5", "400", "200", "400", "0", "0", "180")
    assert p.returncode == 0, p.stderr
    lines = p.stdout.splitlines()
    assert lines[0] == "target   x y z = 400.00 200.00 400.00 mm, a b c = 0.00 0.00 180.00 deg"
    assert lines[1].startswith("q   (deg) ") and "within joint limits: yes" in p.stdout
    q = np.radians([float(v) for v in lines[1].split()[2:]])
    assert q.shape == (6,)
    model = pin.buildModelFromUrdf(str(descriptions.robots_dir()
                                       / "ur_description/urdf/ur5_robot.urdf"))
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    T = data.oMf[model.getFrameId("tool0")]
    assert np.abs(T.translation - [0.4, 0.2, 0.4]).max() < 5e-5      # 0.001° printed
    assert np.abs(T.rotation - np.diag([1.0, -1.0, -1.0])).max() < 5e-5
    bad = robolang("target", "--robot", "ur5", "400", "200", "400", "0", "180")
    assert bad.returncode == 2 and bad.stdout == ""
    assert bad.stderr == ("robolang: target: the UR5 takes a target x y z a b c (6 values), "
                          "got 5\n")
    irb = robolang("target", "928.58", "0", "1122.93", "5.97")
    assert irb.returncode == 2
    assert "the IRB-6 takes a target x y z t4 t5 (5 values), got 4" in irb.stderr
    far = robolang("target", "--robot", "ur5", "4000", "0", "400", "0", "0", "180")
    assert far.returncode == 1 and "out of reach of ur5" in far.stderr
    assert "Traceback" not in bad.stderr + irb.stderr + far.stderr


@pytest.mark.parametrize("cmd", [["--help"], ["run", "--help"], ["serve", "--help"],
                                 ["view", "--help"], ["repl", "--help"]])
def test_help_works(cmd):
    p = robolang(*cmd)
    assert p.returncode == 0 and "usage:" in p.stdout


def test_odd_inputs_get_their_own_message_and_exit_code(tmp_path):
    """A file as the cache directory, a directory as the program, a program as a recording."""
    prog = tmp_path / "x.rob"
    prog.write_text("10 IPRETRAJ\n20 JPOS 800 0 1000 5 -78 2\n")
    p = robolang("run", str(prog), "--cache-dir", str(prog), "--trace")
    assert p.returncode == 0, p.stderr          # the run goes on, caching in memory only
    assert "cannot write the trajectory cache directory" in p.stderr
    assert "motions 1 (0 on fallback" in p.stdout
    p = robolang("check", str(tmp_path))
    assert p.returncode == 2
    assert p.stderr == f"robolang: cannot read {tmp_path}: Is a directory\n"
    p = robolang("view", str(prog))
    assert p.returncode == 1
    assert p.stderr.startswith(f"robolang: cannot read recording {prog}: not a robolang recording")
    assert "Traceback" not in p.stdout + p.stderr


BUG = ("import sys, robolang.app, robolang.cli\n"
       "def broken(args):\n    return 1 / 0\n"
       "robolang.app.check_command = broken\n"
       "sys.exit(robolang.cli.main(['check', 'programs/thesis.rob']))\n")


@pytest.mark.parametrize("debug", ["", "1"])
def test_an_internal_error_says_it_is_a_bug(debug):
    """A bug reaches the user as one line that says so, exit 1; ROBOLANG_DEBUG=1 shows it."""
    import os
    env = dict(os.environ, ROBOLANG_DEBUG=debug)
    p = subprocess.run([sys.executable, "-c", BUG], cwd=ROOT, env=env, capture_output=True,
                       text=True, timeout=120)
    assert p.returncode == 1
    if debug:
        assert "Traceback" in p.stderr and "ZeroDivisionError" in p.stderr
    else:
        assert p.stderr.startswith("robolang: internal error: ZeroDivisionError: division by zero\n"
                                   "This is a bug in robolang, not in your program")
        assert "Traceback" not in p.stderr


def test_run_against_a_separately_started_server(tmp_path):
    """`robolang serve` in one process, `robolang run --server HOST:PORT` in another."""
    import re
    server = subprocess.Popen([sys.executable, "-m", "robolang", "serve", "--port", "0"],
                              cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = server.stdout.readline()
        found = re.search(r"listening on (127\.0\.0\.1:\d+)", line)
        assert found, line
        p = robolang("run", "programs/thesis.rob", "--trace", "--server", found.group(1),
                     "--cache-dir", str(tmp_path / "c"))
        assert p.returncode == 0, p.stderr
        assert p.stdout.count("server (cache miss)") == 2
        assert "0 on fallback" in p.stdout
    finally:
        server.terminate()
        assert server.wait(timeout=10) == 0


def test_ctrl_c_in_a_realtime_run_is_a_break_at_the_motion_and_its_line(tmp_path):
    """SIGINT while line 30's motion streams: BREAK IN 30 naming the motion, the report of
    what ran (that motion, interrupted), ended: BREAK IN 30, exit 130."""
    import signal
    proc = subprocess.Popen([sys.executable, "-u", "-m", "robolang", "run", "programs/thesis.rob",
                             "--realtime", "--trace", "--cache-dir", str(tmp_path / "c")],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        seen = []
        for line in proc.stdout:           # the motion of line 30 starts streaming after this
            seen.append(line)
            if line.startswith("JPOS 794.20 4.76 718.94 5.97 -78.21: 2 segments, 5.000 s"):
                break
        else:
            raise AssertionError("".join(seen) + proc.stderr.read())
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    out = "".join(seen) + out
    assert proc.returncode == 130, err
    assert err.startswith("BREAK IN 30: JPOS 794.20 4.76 718.94 5.97 -78.21 stopped "), err
    assert "into its 5.000 s; the robot holds its position\n" \
           "    30 JPOS 794.20 4.76 718.94 5.97 -78.21 3.0\n" in err
    assert "JPOS stopped; holding at" in out
    assert "ended: BREAK IN 30\nmotions 1 (0 on fallback" in out
    assert "Traceback" not in err


def test_a_runtime_error_is_printed_once_and_ends_the_report(tmp_path):
    p = robolang("run", "programs/fails_check.rob", "--trace", "--no-cache")
    assert p.returncode == 1
    both = p.stdout + p.stderr
    assert both.count("?OUT OF REACH IN 20") == 2     # the message once, and the ended: line
    assert p.stderr.startswith("?OUT OF REACH IN 20: the pose is out of reach")
    assert "--- run report: fails_check.rob ---\nended: ?OUT OF REACH IN 20\n" in p.stdout


def test_run_json_is_one_document_with_report_and_events(tmp_path):
    import json
    p = robolang("run", "programs/thesis.rob", "--json", "--cache-dir", str(tmp_path / "c"))
    assert p.returncode == 0, p.stderr
    doc = json.loads(p.stdout)
    assert doc["ended"] == {"status": "stop", "line": 70, "code": None, "text": "STOP IN 70",
                            "message": None}
    assert doc["exit"] == 0 and doc["output"] == ""
    assert [m["line"] for m in doc["report"]["motions"]] == [30, 50]
    assert doc["report"]["program"]["simulated_time_s"] == pytest.approx(10.0)
    assert {"server", "motion"} <= {e["kind"] for e in doc["events"]}
    assert doc["robot_at"] == {"x": 594.1, "y": 555.0, "z": 1160.3, "t4": 5.2, "t5": -77.7}
    assert "trace" not in doc


def test_run_json_of_a_failing_program_says_how_it_ended(tmp_path):
    import json
    prog = tmp_path / "p.rob"
    prog.write_text('10 PRINT "a"\n20 JANG 0 60 0 0 0 3\n')
    p = robolang("run", str(prog), "--json", "--trace", "--no-cache")
    assert p.returncode == 1
    doc = json.loads(p.stdout)
    assert doc["ended"]["status"] == "error" and doc["ended"]["code"] == "LIMIT"
    assert doc["ended"]["line"] == 20 and doc["ended"]["text"] == "?LIMIT IN 20"
    assert doc["ended"]["message"].startswith("?LIMIT IN 20: ")
    assert doc["output"] == "a\n" and doc["exit"] == 1
    assert doc["trace"][0] == '10 stmt PRINT "a"'


def test_check_json_lists_problems_with_line_kind_joint_amount():
    import json
    p = robolang("check", "programs/fails_check.rob", "--no-cache", "--json")
    assert p.returncode == 1
    doc = json.loads(p.stdout)
    assert doc["ok"] is False and doc["complete"] is True and doc["motions_checked"] == 0
    got = [(q["line"], q["code"], q["kind"], q["joint"]) for q in doc["problems"]]
    assert got == [(20, "OUT OF REACH", "reach", None), (30, "TIME TOO SHORT", "tacc", None),
                   (35, "TOO FAST", "acceleration", "wrist bend"),
                   (40, "LIMIT", "position", "shoulder"), (60, "VIA MISMATCH", "via_mismatch", None)]
    tacc, fast, limit = doc["problems"][1], doc["problems"][2], doc["problems"][3]
    # line 30: a lone 0.05 s segment with TACC 0.2 s, which needs 4·TACC = 0.8 s
    # (docs/motion.md): the amount is the segment's time, the limit the least time that fits
    assert (tacc["amount"], tacc["limit"], tacc["unit"], tacc["min_time_s"]) == (
        0.05, 4 * 0.2, "s", 0.8)
    # line 40: JANG to a shoulder angle of 60°; the shoulder's limit is 40° (docs/irb6.md)
    assert (limit["amount"], limit["limit"], limit["unit"]) == (pytest.approx(60.0),
                                                                pytest.approx(40.0), "deg")
    assert fast["unit"] == "deg/s²" and abs(fast["amount"]) > fast["limit"] == pytest.approx(600.0)


def test_check_json_of_a_syntax_error(tmp_path):
    import json
    bad = tmp_path / "bad.rob"
    bad.write_text("10 IPRETRAJ\n20 JPOS 800 0 1000 5\n")
    p = robolang("check", str(bad), "--json")
    assert p.returncode == 1
    doc = json.loads(p.stdout)
    assert doc["ended"]["status"] == "syntax error"
    assert [(q["kind"], q["line"], q["column"]) for q in doc["problems"]] == [("syntax", 2, 4)]
    assert doc["problems"][0]["message"] == "JPOS takes x y z t4 t5 [t] (5 or 6 values), got 4"


def test_check_names_the_time_chosen_for_a_motion_without_one():
    """programs/speed.rob: P1 → P2 turns the waist by 2·atan(200/800) = 28.07°; with the
    default TACC 0.2 s a lone segment needs 4·TACC = 0.8 s (docs/language.md, TACC), and
    in 0.8 s the line part (0.4 s) needs 70 °/s < 95 °/s: the timing rule decides, 0.800 s.
    SPEED 50 doubles it; line 80 gives its time and gets no note."""
    p = robolang("check", "programs/speed.rob", "--no-cache")
    assert p.returncode == 0, p.stdout + p.stderr
    notes = [ln for ln in p.stdout.splitlines() if ln.startswith("note: ")]
    assert "note: JPOS at line 40 runs (time 0.800 s, shortest at SPEED 100)" in notes
    assert "note: JPOS at line 60 runs (time 1.600 s, shortest at SPEED 50)" in notes
    assert not any("line 80" in ln for ln in notes)


@pytest.mark.parametrize("what", ["/nonexistent/inputs", "programs"])
def test_an_unreadable_inputs_file_is_a_usage_error(what):
    """--inputs naming a missing file or a directory: one line, exit 2 (it was an internal
    error: the reader's exit code taken for the file's text)."""
    for cmd in ("run", "check"):
        p = robolang(cmd, "programs/thesis.rob", "--inputs", what, "--no-cache")
        assert p.returncode == 2, (cmd, p.stdout, p.stderr)
        assert f"cannot read {what}" in p.stderr and "internal error" not in p.stderr


def test_a_refused_value_never_prints_as_its_limit(tmp_path):
    """Just past a limit, the message shows the digits that make it past (it printed
    'at most 3600 s, got 3600 s' and '172.5 deg is outside … 172.50')."""
    prog = tmp_path / "edge.rob"
    # (each its own program: a refused WAIT ends the check where it ends the run)
    prog.write_text("10 WAIT 3600.001\n")
    p = robolang("check", str(prog), "--no-cache")
    assert p.returncode == 1
    assert "WAIT may last at most 3600 s, got 3600.001 s" in p.stdout
    prog.write_text("20 JANG 172.5000001 0 0 0 0 3\n")
    p = robolang("check", str(prog), "--no-cache")
    assert p.returncode == 1
    assert "joint 'waist' 172.5000001 deg is outside its limits -172.50 … 172.50 deg" in p.stdout


@pytest.mark.parametrize("argv", [["check", "--robot", "ur5", "programs/panda.rob"],
                                  ["target", "--robot", "ur5", "400", "200", "400", "0", "0", "180"]])
def test_missing_robots_extra_is_one_sentence_on_the_command_line(monkeypatch, capsys, argv):
    """Without example-robot-data, --robot ur5 ends with one sentence naming the install
    command (docs/robots.md, "Loading a robot"), exit 2, no traceback."""
    from importlib import metadata

    from robolang import cli
    from robolang.robot import descriptions

    def missing(name):
        raise metadata.PackageNotFoundError(name)
    monkeypatch.setattr(descriptions.metadata, "distribution", missing)
    assert cli.main(argv) == 2
    out = capsys.readouterr()
    assert out.out == ""
    assert out.err == ("robolang: --robot ur5: the UR and Panda robots need the robot "
                       "descriptions of example-robot-data; install them with: "
                       "pip install -e '.[robots]'\n")


def test_check_says_once_that_a_damaged_cache_entry_was_discarded(tmp_path):
    """docs/cli.md, robolang check: a cache entry that fails its digest is a miss — the
    verdict is the one of the motion computed afresh — and the warning goes to standard
    error once (the check used to drop it)."""
    cache = tmp_path / "cache"
    p = robolang("run", "programs/thesis.rob", "--cache-dir", str(cache))
    assert p.returncode == 0, p.stderr
    entries = sorted(cache.glob("*/*.traj"))
    assert len(entries) == 2
    data = bytearray(entries[0].read_bytes())
    data[len(data) // 2] ^= 0x01
    entries[0].write_bytes(bytes(data))
    p = robolang("check", "programs/thesis.rob", "--cache-dir", str(cache))
    assert p.returncode == 0, p.stdout + p.stderr
    assert p.stdout == "thesis.rob: OK, 2 motions checked, nothing moved\n"
    warned = [ln for ln in p.stderr.splitlines() if ln.startswith("warning:")]
    assert len(warned) == 1
    assert "a cached trajectory is not valid for this motion" in warned[0]
    assert "digest does not match" in warned[0]
    p = robolang("check", "programs/thesis.rob", "--cache-dir", str(cache))
    assert p.returncode == 0 and p.stderr == ""        # rewritten: a valid hit again
