"""Start-up behaviour of the `robolang` command: lazy sub-commands, --version, `cache`
alone, a closed pipe, a broken sub-command, the grammar cache, the embedded server's
background start (docs/performance.md, start-up). No timings: behaviour only."""

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

import robolang
from robolang.lang import parser as P

ROOT = Path(__file__).resolve().parent.parent
HEAVY = ("numpy", "pinocchio", "lark", "asyncio", "prompt_toolkit", "viser",
         "robolang.control", "robolang.lang", "robolang.server.server", "robolang.repl",
         "robolang.viewer", "robolang.motion", "robolang.robot")


def python(code, *, env=None, timeout=120):
    return subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                          text=True, timeout=timeout, env=env)


def robolang_cmd(*args, timeout=300, **kw):
    return subprocess.run([sys.executable, "-m", "robolang", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout, **kw)


@pytest.mark.parametrize("argv", [["run", "programs/thesis.rob"],
                                  ["check", "programs/thesis.rob", "--no-cache"],
                                  ["cache", "info"], []])
def test_parsing_the_arguments_imports_no_heavy_module(argv):
    """Building the parser and parsing a command line loads none of the engine."""
    code = ("import sys\nfrom robolang import cli\n"
            f"argv = {argv!r}\n"
            "cli.build_parser(cli._command_of(argv)).parse_args(argv)\n"
            f"heavy = {HEAVY!r}\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in heavy "
            "or any(m == h or m.startswith(h + '.') for h in heavy)))\n")
    p = python(code)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == "[]"


def test_spawning_the_embedded_server_imports_no_numpy():
    p = python("import sys\nimport robolang.server.process\n"
               "print('numpy' in sys.modules, 'asyncio' in sys.modules)")
    assert p.returncode == 0, p.stderr
    assert p.stdout.split() == ["False", "False"]


def test_the_controllers_modules_load_no_toml_parser():
    """The scene modules (loaded by every run and check) import tomllib only to read a
    ``--scene`` file."""
    p = python("import sys\nimport robolang.control.cell\nprint('tomllib' in sys.modules)")
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == "False"


def test_building_a_controller_imports_no_random_generator():
    """numpy.random (≈ 7 ms) is imported by the first disk hit's sampled re-derivation
    (docs/control.md, "What the cache guarantees"), not by every start."""
    p = python("import sys\nfrom robolang.control.controller import Controller\n"
               "import tempfile\nc = Controller(cache_dir=tempfile.mkdtemp())\nc.close()\n"
               "print('numpy.random' in sys.modules)")
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip().splitlines()[-1] == "False"


def test_the_allocator_setting_spawns_no_process():
    """retain_freed_memory finds mallopt among the interpreter's own symbols: no
    ``ldconfig -p`` subprocess (ctypes.util.find_library) at every start."""
    p = python("import sys\nfrom robolang.memory import retain_freed_memory\n"
               "print(retain_freed_memory() or not sys.platform.startswith('linux'), "
               "'subprocess' in sys.modules)")
    assert p.returncode == 0, p.stderr
    assert p.stdout.split() == ["True", "False"]


def test_version():
    p = robolang_cmd("--version")
    assert p.returncode == 0
    assert p.stdout.strip() == f"robolang {robolang.__version__}"


def test_help_lists_every_sub_command():
    p = robolang_cmd("--help")
    assert p.returncode == 0
    listed = [line.split()[0] for line in p.stdout.splitlines()
              if line.startswith("    ") and line.split()]
    assert sorted(listed) == sorted(["run", "check", "repl", "serve", "view", "cache",
                                     "target"])


def test_cache_alone_is_cache_info(tmp_path):
    alone = robolang_cmd("cache", "--cache-dir", str(tmp_path))
    info = robolang_cmd("cache", "info", "--cache-dir", str(tmp_path))
    assert alone.returncode == info.returncode == 0
    assert alone.stdout == info.stdout == f"{tmp_path}: 0 trajectories, 0.0 MB\n"


def test_output_into_a_closed_pipe_ends_quietly(tmp_path):
    """`robolang run … --trace | head -1`: no BrokenPipeError, no 'internal error'."""
    p = subprocess.run(f"'{sys.executable}' -m robolang run programs/circle.rob --trace "
                       f"--cache-dir '{tmp_path}' | head -1", shell=True, cwd=ROOT,
                       capture_output=True, text=True, timeout=300)
    assert p.stdout == "10 stmt IPRETRAJ\n"
    assert p.stderr == ""


def test_a_sub_command_that_cannot_be_imported_says_so():
    """A broken module is an error naming the command, not a command that vanished."""
    code = ("import sys\nsys.modules['robolang.viewer.cli'] = None\n"
            "from robolang.cli import main\nsys.exit(main(%r))")
    broken = python(code % (["view", "x.npz"],))
    assert broken.returncode == 1
    assert "the 'view' command cannot be loaded" in broken.stderr
    assert "Traceback" not in broken.stderr
    listing = python(code % (["--help"],))
    assert listing.returncode == 0 and "    view " in listing.stdout


# ------------------------------------------------------------------- the grammar cache
GRAMMAR = (Path(P.__file__).parent / "robolang.lark").read_text("utf-8")


def test_grammar_cache_is_written_once_and_gives_the_same_parser(tmp_path):
    fresh = P.build_lark(GRAMMAR, None)
    first = P.build_lark(GRAMMAR, tmp_path)
    files = list(tmp_path.iterdir())
    assert len(files) == 1 and files[0].suffix == ".lark"
    stamp = files[0].stat().st_mtime_ns
    loaded = P.build_lark(GRAMMAR, tmp_path)
    assert [f.stat().st_mtime_ns for f in tmp_path.iterdir()] == [stamp]  # read, not rewritten
    text = "JPOS 800 -5 1000 5.97 -78.21 2.0"
    assert repr(loaded.parse(text)) == repr(fresh.parse(text)) == repr(first.parse(text))


def test_grammar_change_picks_a_new_cache_file(tmp_path):
    P.build_lark(GRAMMAR, tmp_path)
    # the same grammar with another spelling of STOP: a different file, the new rule works
    assert 'STOP: "STOP"i' in GRAMMAR
    changed = GRAMMAR.replace('STOP: "STOP"i', 'STOP: "STOP"i | "@"', 1)
    parser = P.build_lark(changed, tmp_path)
    assert len(list(tmp_path.iterdir())) == 2
    assert "stop" in repr(parser.parse("@")).lower()
    with pytest.raises(Exception):
        P.build_lark(GRAMMAR, tmp_path).parse("@")


def test_a_torn_grammar_cache_file_is_rebuilt(tmp_path):
    P.build_lark(GRAMMAR, tmp_path)
    (path,) = tmp_path.iterdir()
    path.write_bytes(path.read_bytes()[:100])
    parser = P.build_lark(GRAMMAR, tmp_path)
    assert repr(parser.parse("STOP")) == repr(P.build_lark(GRAMMAR, None).parse("STOP"))
    assert path.stat().st_size > 100


# ------------------------------------------------------------- the embedded server start
def test_a_program_of_cache_hits_never_connects_to_the_server(tmp_path, robot):
    from robolang.control import Controller

    T = (794.20, 4.76, 718.94, 5.97, -78.21)
    with Controller(robot, cache_dir=tmp_path) as c:
        c.ipretraj()                                  # an empty cache: starts at once ...
        assert c.precompute._start is not None        # ... in the background
        c.jpos(T, 3.0)
        assert c.precompute.client is not None        # computed: connected
    with Controller(robot, cache_dir=tmp_path) as c:
        c.ipretraj()
        c.jpos(T, 3.0)
        assert c.report()["program"]["cache_hits"] == 1
        assert c.precompute.client is None            # every motion a hit: no link made,
        assert c.precompute._start is None            # and no server process started
        assert c.precompute._process is None
        c.jpos((928.58, 0.00, 1122.93, 5.97, -78.21), 3.0)   # a miss starts it now
        assert c.report()["motions"][-1]["source"] == "server"


@pytest.fixture(scope="module")
def robot():
    from robolang.robot import load
    return load("irb6")


# ------------------------------------------------------------------- page faults
def test_repeated_with_dynamics_calls_fault_no_pages_afresh():
    """After one call, 10,000-sample with_dynamics calls reuse freed memory: next to no
    minor page faults with the allocator setting the robolang command makes at start
    (about 1,350 per call without it; docs/performance.md, page faults)."""
    code = ("import resource, numpy as np\n"
            "from robolang.memory import retain_freed_memory\n"
            "retain_freed_memory()\n"
            "from robolang.robot import load\n"
            "from robolang.motion import joint_via, with_dynamics\n"
            "r = load('irb6')\n"
            "tr = joint_via(np.array([r.home(), r.home() + 0.5, r.home()]), [5.0, 5.0])\n"
            "with_dynamics(r, tr)\n"
            "f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt\n"
            "for _ in range(5):\n"
            "    with_dynamics(r, tr)\n"
            "print((resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0) / 5)\n")
    if not sys.platform.startswith("linux"):
        pytest.skip("the allocator setting is glibc's")
    p = python(code)
    assert p.returncode == 0, p.stderr
    assert float(p.stdout) < 50, p.stdout


# ------------------------------------------------ the order of the start (no timings)
def test_the_embedded_server_forks_its_zygote_before_importing_numpy():
    """`python -m robolang.server` starts the engine's process first — a fork, before the
    server imports numpy or asyncio — so that the zygote's imports overlap the server's
    own and it skips an interpreter start (docs/performance.md, start-up)."""
    code = ("import os, runpy, sys\n"
            "real, first = os.fork, [True]\n"
            "def spy():\n"
            "    if first[0]:\n"
            "        first[0] = False\n"
            "        print('fork', 'numpy' in sys.modules, 'asyncio' in sys.modules,\n"
            "              flush=True)\n"
            "    return real()\n"
            "os.fork = spy\n"
            "sys.argv = ['robolang.server', '--port', '0', '--watch-stdin']\n"
            "runpy.run_module('robolang.server', run_name='__main__')\n")
    p = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                       text=True, timeout=120, stdin=subprocess.DEVNULL)
    assert p.returncode == 0, p.stderr
    assert [line for line in p.stdout.splitlines() if line.startswith("fork")] == \
        ["fork False False"]


def test_the_server_start_begins_before_the_language_is_imported(tmp_path):
    """`robolang check` of an IPRETRAJ program with an empty cache begins the server's
    start before lark (the parser) is imported: the start overlaps the parent's imports."""
    code = ("import sys\n"
            "import robolang.server.process as sp\n"
            "class Start:\n"
            "    def __init__(self, timeout):\n"
            "        print('start', 'lark' in sys.modules, 'numpy' in sys.modules, flush=True)\n"
            "        raise SystemExit(0)\n"
            "sp.BackgroundStart = Start\n"
            "from robolang.cli import main\n"
            f"main(['check', 'programs/thesis.rob', '--cache-dir', {str(tmp_path / 'c')!r}])\n")
    p = python(code)
    assert p.returncode == 0, p.stderr
    assert p.stdout.splitlines() == ["start False False"]


def test_the_command_ends_without_the_interpreter_teardown(tmp_path):
    """Run as the process's command (no argv), `main` ends the process once the command is
    done: output flushed and exit handlers run, module teardown skipped (its objects are
    not freed one by one); called with argv it returns."""
    code = ("import atexit, sys\n"
            "class Torn:\n"
            "    def __del__(self):\n"
            "        print('torn down', flush=True)\n"
            "kept = Torn()\n"
            "atexit.register(lambda: print('exit handler', flush=True))\n"
            "from robolang.cli import main\n"
            "print('returned', main(['cache', '--cache-dir', sys.argv[1]]), flush=True)\n"
            "sys.argv = ['robolang', 'cache', '--cache-dir', sys.argv[1]]\n"
            "print('returned', main(), flush=True)\n")
    p = subprocess.run([sys.executable, "-c", code, str(tmp_path)], cwd=ROOT,
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    line = f"{tmp_path}: 0 trajectories, 0.0 MB"
    assert p.stdout.splitlines() == [line, "returned 0", line, "exit handler"]
    assert p.stderr == ""


def test_the_inertia_of_many_samples_is_pinocchios_crba_mirrored(robot):
    """The batched symmetrisation of CRBA (tune_gains takes ~700 samples at every start)
    gives, sample by sample, Pinocchio's crba with its upper triangle mirrored."""
    import numpy as np
    import pinocchio as pin

    from robolang.robot.dynamics import GRAVITY, Dynamics

    Q = np.random.default_rng(3).uniform(-2.0, 2.0, (40, robot.n))
    M = robot.inertia(Q, armature=True)
    (dyn,) = [v for v in vars(robot).values() if isinstance(v, Dynamics)]
    model, data = dyn._get(True, GRAVITY)[:2]
    for k in range(len(Q)):
        upper = np.triu(pin.crba(model, data, Q[k]).copy())
        assert np.array_equal(M[k], upper + np.triu(upper, 1).T)


def test_ipretraj_builds_the_collision_model_in_the_background(robot, tmp_path):
    """IPRETRAJ begins building the collision model in a thread (it overlaps the wait for
    the server's first answer); the first check takes that model over."""
    from robolang.control import Controller

    with Controller(robot, cache_dir=tmp_path, check_only=True) as c:
        c.ipretraj()
        thread, box = c.cell._building[0.0]
        thread.join(60)
        world = c.cell.world(0.0)
        assert world.collision is box["model"]
        assert c.cell._building == {}
        # the model is the one built in this thread: the same shapes, the same distances
        from robolang.scene import World, first_collision, robot_collision_model
        import numpy as np
        fresh = World(robot_collision_model(robot, grip=0.0), c.cell.scene)
        q = np.linspace(robot.home(), robot.home() + np.array([0, 1.2, 1.2, 0, 0]), 200)
        got, want = first_collision(world, q, dt=0.01), first_collision(fresh, q, dt=0.01)
        assert want is not None and got == want     # the arm folds into the floor


def test_the_spare_jobs_warm_up_motion_passes_the_check():
    """The zygote's spare warms up on a motion that is planned, given torques and passes
    the check (a refused one would stop at the kinematic check, warming neither)."""
    from robolang.server.worker import _warm_up

    _warm_up()          # raises MotionRefused when the warm-up motion is refused


# ------------------------------------------- the embedded server as a fork of the command
def _stat(pid):
    """``(state, ppid)`` of a process, None once it is gone (a zombie counts as gone)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
    except (FileNotFoundError, ProcessLookupError):
        return None
    return None if fields[0] in "ZX" else (fields[0], int(fields[1]))


def _descendants(pid):
    """Every live process below ``pid`` (from /proc)."""
    parents = {}
    for name in os.listdir("/proc"):
        if name.isdigit():
            st = _stat(int(name))
            if st is not None:
                parents[int(name)] = st[1]
    found, todo = [], [pid]
    while todo:
        p = todo.pop()
        kids = [c for c, pp in parents.items() if pp == p]
        found += kids
        todo += kids
    return found


# runs in a fresh interpreter: the start is begun with nothing heavy imported (or with
# what PREPARE imports), then the server is used as the controller uses it
FORKED_START = """
import os, sys, threading
{prepare}
from robolang.server.process import BackgroundStart
start = BackgroundStart(60)
proc, error = start.result()
assert error is None, error
from robolang.robot import load
from robolang.server import Client
with Client(proc.host, proc.port, timeout=60) as c:
    c.init(load("irb6"))            # the zygote and a job: every process of the server
    print(start.forked, proc.forked, proc.pid, os.getsid(proc.pid) == proc.pid, flush=True)
    {then}
"""


def _forked_start(prepare="", then="print(proc.stop(), flush=True)"):
    return python(FORKED_START.format(prepare=prepare, then=then), timeout=180)


def test_the_embedded_server_is_a_fork_of_the_command_in_its_own_session():
    """`robolang run`/`check` fork themselves for the server (one thread, no numpy): it
    listens, answers INIT through its zygote and a job, runs in a session of its own,
    and stops cleanly (docs/performance.md, start-up)."""
    p = _forked_start()
    assert p.returncode == 0, p.stderr
    forked, proc_forked, pid, own_session, stopped = p.stdout.split()
    assert (forked, proc_forked, own_session, stopped) == ("True", "True", "True", "0")


@pytest.mark.parametrize("prepare", ["import numpy",
                                     "threading.Thread(target=lambda: __import__('time')"
                                     ".sleep(30), daemon=True).start()"])
def test_the_embedded_server_is_spawned_when_a_fork_is_not_safe(prepare):
    """With numpy imported or a second thread running, the server is a new interpreter
    (a fork would copy numpy's state, or a lock held by the other thread)."""
    p = _forked_start(prepare)
    assert p.returncode == 0, p.stderr
    forked, proc_forked, pid, own_session, stopped = p.stdout.split()
    assert (forked, proc_forked, own_session, stopped) == ("False", "False", "True", "0")


def test_the_forked_server_ends_when_the_command_is_killed():
    """SIGKILL of the command (no exit handler runs): the forked server sees the end of
    its standard input and ends, and its zygote and jobs with it."""
    code = FORKED_START.format(prepare="", then="__import__('time').sleep(120)")
    parent = subprocess.Popen([sys.executable, "-c", code], cwd=ROOT, stdout=subprocess.PIPE,
                              text=True)
    try:
        forked, _, pid, _ = parent.stdout.readline().split()
        below = _descendants(int(pid))
        assert forked == "True" and below            # the zygote (and its spare job)
        server = [int(pid)] + below
        assert all(_stat(p) is not None for p in server)
        parent.kill()
        parent.wait(10)
        deadline = time.monotonic() + 30
        while any(_stat(p) is not None for p in server) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert [p for p in server if _stat(p) is not None] == []
    finally:
        parent.kill()
        parent.wait(10)
        parent.stdout.close()


def test_a_forked_server_that_cannot_start_is_reported_with_its_stderr():
    """The forked child's standard error reaches the parent, as a spawned one's does."""
    code = ("from robolang.server.process import start_local_server\n"
            "from robolang.errors import ServerUnavailable\n"
            "try:\n"
            "    start_local_server(30, args=('--max-request-mib', '0'), fork=True)\n"
            "except ServerUnavailable as exc:\n"
            "    print(exc)\n")
    p = python(code)
    assert p.returncode == 0, p.stderr
    assert "exited without reporting its port (exit code 2)" in p.stdout
    assert "max_request_bytes" in p.stdout


def test_the_forked_server_holds_none_of_the_commands_descriptors():
    """Only its own pipes and sockets: a descriptor the command holds (here an inheritable
    pipe) is closed in the child, as a new interpreter's are (``close_fds``)."""
    code = ("import os\n"
            "r, w = os.pipe()\n"
            "os.set_inheritable(r, True)\n"
            "from robolang.server.process import BackgroundStart\n"
            "start = BackgroundStart(60)\n"
            "proc, error = start.result()\n"
            "ours = os.readlink(f'/proc/self/fd/{r}')\n"
            "fds = os.listdir(f'/proc/{proc.pid}/fd')\n"
            "links = []\n"
            "for fd in fds:\n"
            "    try:\n"
            "        links.append(os.readlink(f'/proc/{proc.pid}/fd/{fd}'))\n"
            "    except OSError:\n"
            "        pass\n"
            "print(start.forked, ours in links)\n"
            "print(*(os.readlink(f'/proc/{proc.pid}/fd/{fd}') for fd in (0, 1, 2)))\n"
            "proc.stop()\n")
    p = python(code)
    assert p.returncode == 0, p.stderr
    first, streams = p.stdout.splitlines()
    assert first.split() == ["True", "False"]
    assert all(s.startswith("pipe:") for s in streams.split())


# ------------------------------------------ the REPL's first prompt before the controller
HELD_BUILD = """
import os, sys, time
import robolang.repl.session as S
real, gate = S.build_controller, sys.argv[1]
def held(**options):                  # the controller's build waits for the test
    end = time.monotonic() + 120
    while not os.path.exists(gate) and time.monotonic() < end:
        time.sleep(0.01)
    return real(**options)
S.build_controller = held
from robolang.cli import main
sys.argv = ["robolang", "repl", "--no-cache"]
main()
"""


def test_the_repl_prompts_before_its_controller_is_built_and_loses_no_input(tmp_path):
    """The first prompt is drawn while the controller is still being built (toolbar
    'controller starting'); a line typed then waits for it, the banner comes first, and
    the line runs as it always did (docs/repl.md)."""
    pexpect = pytest.importorskip("pexpect")
    from tests.repl.test_pty import Terminal, clean_env

    gate = tmp_path / "go"
    child = pexpect.spawn(sys.executable, ["-c", HELD_BUILD, str(gate)], cwd=str(ROOT),
                          env=clean_env(tmp_path, TERM="xterm"), encoding="utf-8",
                          timeout=60, dimensions=(30, 120))
    term = Terminal(child)
    try:
        term.wait(r"controller starting", timeout=60)     # prompt and toolbar, no robot
        child.sendline("PRINT 2*3")
        child.sendline("HERE P1")
        child.sendline("PRINT P1")
        gate.touch()                                       # now the controller is built
        term.wait(r"robolang REPL on the simulated IRB-6\. HELP lists the commands")
        term.wait(r"\n6\n")
        term.wait(r"\n765 0 1150 0 0\n")              # the home pose (docs/irb6.md)
        term.wait(r"server off .* robot idle")
        child.sendline("BYE")
        term.wait_exit()
    finally:
        child.close()
    assert child.exitstatus == 0


# ----------------------------------------------------- lark without the `regex` module
LEXER_PROBE = """
import sys
if sys.argv[1] == "with":
    import regex                      # lark then uses it, as it does whenever installed
from robolang.lang import parser as P
import lark.utils
p = P.build_lark(P.resources.files("robolang.lang").joinpath("robolang.lark")
                 .read_text("utf-8"), None)
print(lark.utils._has_regex, "regex" in sys.modules)
print([(t.name, t.pattern.min_width, t.pattern.max_width)
       for t in p.parser.lexer.lexer.terminals])
text = '10 JPOS 800 -5 1000 5.97 -78.21 2.0 : PRINT "a";X$ : REM x'
print([(t.type, t.value) for t in p.lex(text)], repr(p.parse(text)))
"""


def test_the_parser_loads_lark_without_regex_and_lexes_the_same():
    """Importing the parser leaves the optional ``regex`` module unimported (and
    importable); the lexer's terminals, their widths (lark's order of trying them) and
    the parse are those lark builds with ``regex`` loaded."""
    pytest.importorskip("regex")
    with_regex = subprocess.run([sys.executable, "-c", LEXER_PROBE, "with"], cwd=ROOT,
                                capture_output=True, text=True, timeout=120)
    without = subprocess.run([sys.executable, "-c", LEXER_PROBE, "without"], cwd=ROOT,
                             capture_output=True, text=True, timeout=120)
    assert with_regex.returncode == 0 and without.returncode == 0, without.stderr
    flags_with, *rest_with = with_regex.stdout.splitlines()
    flags_without, *rest_without = without.stdout.splitlines()
    assert flags_with == "True True" and flags_without == "False False"
    assert rest_without == rest_with
    after = python("import sys\nimport robolang.lang.parser\nimport regex\n"
                   "print(sys.modules['regex'] is regex)")
    assert after.returncode == 0 and after.stdout.strip() == "True", after.stderr


# ------------------------------------------- connect and INIT while the set-up goes on
def test_a_started_server_is_connected_and_initialised_before_the_first_motion(robot,
                                                                               tmp_path):
    """With a server start begun (robolang run/check), the Controller's link connects and
    sends INIT as soon as the server listens, in a thread; the first motion takes that
    client (docs/performance.md, start-up)."""
    from robolang.control import Controller
    from robolang.server.process import BackgroundStart

    start = BackgroundStart(60)
    with Controller(robot, cache_dir=tmp_path, server_start=start) as c:
        start._linker.join(60)
        client, error = start._link_value
        assert error is None and client.robot is robot        # INIT is done
        c.ipretraj()
        c.jpos((794.20, 4.76, 718.94, 5.97, -78.21), 3.0)
        assert c.precompute.client is client
        assert c.report()["motions"][-1]["source"] == "server"
        proc = c.precompute._process
    assert not proc.alive() or proc.popen.wait(10) is not None


def test_a_failed_early_link_falls_back_as_a_failed_connection(robot, tmp_path):
    """An error of the early connect/INIT is met by the first motion, as if it had
    connected then: the warning, the fallback, the link down."""
    from robolang.control import Controller
    from robolang.errors import ServerUnavailable

    class Proc:
        host, port = "127.0.0.1", 9

        def alive(self):
            return True

        def retire(self):
            pass

    class Start:
        def link(self, open_client):
            self.asked = open_client

        def result(self):
            return Proc(), None

        def take_link(self):
            return None, ServerUnavailable("connection refused (a test)")

        def cancel(self):
            pass

    warnings = []
    start = Start()
    with Controller(robot, cache_dir=tmp_path, server_start=start,
                    output=warnings.append) as c:
        assert callable(start.asked)
        c.ipretraj()
        c.jpos((794.20, 4.76, 718.94, 5.97, -78.21), 3.0)
        assert c.report()["motions"][-1]["source"] == "fallback"
        assert c.precompute.state == "down"
    assert any("compute server lost" in w for w in warnings), warnings



@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_the_command_asks_for_one_blas_thread_and_keeps_the_users(tmp_path):
    """robolang/blas.py: ``robolang`` sets OPENBLAS_NUM_THREADS=1 (before numpy is
    imported: the parse imports no numpy, test above) unless the user set a value."""
    code = ("import os, sys\nfrom robolang import cli\n"
            "cli.main(['check', 'programs/thesis.rob', '--cache-dir', sys.argv[1]])\n"
            "print(os.environ.get('OPENBLAS_NUM_THREADS'))\n")
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    for value, want in ((None, "1"), ("2", "2")):
        if value is not None:
            env["OPENBLAS_NUM_THREADS"] = value
        p = subprocess.run([sys.executable, "-c", code, str(tmp_path / f"c{want}")],
                           cwd=ROOT, capture_output=True, text=True, timeout=120, env=env)
        assert p.returncode == 0, p.stderr
        assert p.stdout.strip().splitlines()[-1] == want


def _server_threads(env) -> int:
    """Threads of a ``python -m robolang.server`` once its zygote forked its spare."""
    import time
    p = subprocess.Popen([sys.executable, "-m", "robolang.server", "--port", "0",
                          "--watch-stdin"], cwd=ROOT, stdin=subprocess.PIPE,
                         stdout=subprocess.DEVNULL, env=env)
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            with open(f"/proc/{p.pid}/task/{p.pid}/children") as f:
                kids = [int(x) for x in f.read().split()]
            if kids:
                with open(f"/proc/{kids[0]}/task/{kids[0]}/children") as f:
                    if f.read().split():    # the zygote forked its spare: imports done
                        time.sleep(0.3)     # the server's own imports too
                        return len(os.listdir(f"/proc/{p.pid}/task"))
            time.sleep(0.05)
        raise AssertionError("the server's zygote forked no spare within 30 s")
    finally:
        p.kill()
        p.wait(timeout=30)


@pytest.mark.skipif(not sys.platform.startswith("linux") or (os.cpu_count() or 1) < 2,
                    reason="reads /proc; OpenBLAS starts workers on more than one core")
def test_the_server_runs_no_blas_worker_threads():
    """``python -m robolang.server`` (and the embedded server, its fork) asks for one BLAS
    thread before it imports numpy: it runs as many threads as with
    OPENBLAS_NUM_THREADS=1 set by hand (OpenBLAS would add a worker per extra core)."""
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    unset = _server_threads(env)
    assert unset == _server_threads(dict(env, OPENBLAS_NUM_THREADS="1"))
    assert unset < _server_threads(dict(env, OPENBLAS_NUM_THREADS="2"))
