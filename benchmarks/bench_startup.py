"""Start-up: whole `robolang` commands against `python -c "import numpy, pinocchio"`.

Like hyperfine: every command is run N times as a fresh process, interleaved (one round
runs each command once), and the best, median and worst wall times are printed with the
ratio of the bests to the baseline measured in the same run. The machine's load average
is printed before and after (the machine is shared; ratios vary less than times).

* ``run`` / ``check``: ``robolang run|check programs/thesis.rob`` with a **cold
  trajectory cache** (a fresh ``--cache-dir`` every time: both motions computed by the
  embedded compute server, which is started and stopped every time). The grammar cache
  is warm (it is built once per grammar; the very first run is shown separately).
* ``repl``: ``robolang repl --no-cache`` under a pseudo-terminal until its first prompt
  (the bottom toolbar drawn: ``controller starting`` while the controller is built in
  the background, or ``robot idle``), then Ctrl-D; and until the toolbar says ``robot
  idle`` (the controller built).

Python writes no byte-code on this machine (``PYTHONDONTWRITEBYTECODE=1`` in the
environment), so robolang's modules would be compiled from source on every start while
numpy's and Pinocchio's come precompiled from site-packages. As an installed package has
its byte-code too, the benchmark removes that variable and runs every command once
before measuring (``--as-is`` keeps the environment as it is).

``--before DIR`` also times ``run``, ``check`` and the REPL of another source tree (e.g. an
older commit unpacked with ``git archive``) in the same interleaved rounds, so that a
before/after comparison shares the machine's load.

    python benchmarks/bench_startup.py [--repeat 7] [--as-is] [--before DIR]
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
ANSI = re.compile(r"\x1b\[[0-9;?]*[A-Za-z]|\x1b[()][A-Z0-9]|\r")


def _env(home: Path, as_is: bool, root: Path = ROOT) -> dict:
    env = dict(os.environ, PYTHONPATH=str(root), XDG_CACHE_HOME=str(home / "cache"),
               XDG_DATA_HOME=str(home / "data"), TERM="xterm")
    if not as_is:
        env.pop("PYTHONDONTWRITEBYTECODE", None)
    return env


def timed(cmd: list[str], env: dict, root: Path = ROOT) -> float:
    t = time.perf_counter()
    p = subprocess.run(cmd, cwd=root, env=env, stdout=subprocess.DEVNULL,
                       stderr=subprocess.PIPE, timeout=120)
    dt = time.perf_counter() - t
    if p.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed: {p.stderr.decode()[-500:]}")
    return dt


#: The toolbar of the first prompt: the controller still being built, or built already.
FIRST_PROMPT = re.compile(r"controller starting|robot idle")
#: The toolbar once the controller is built.
ROBOT_READY = re.compile(r"robot idle")


def repl_first_prompt(env: dict, root: Path = ROOT, until: re.Pattern = FIRST_PROMPT) -> float:
    """Seconds from spawning ``robolang repl`` to its first prompt with the toolbar
    (``until``: the toolbar's text to wait for)."""
    import pexpect

    t = time.perf_counter()
    child = pexpect.spawn(sys.executable, ["-m", "robolang", "repl", "--no-cache"],
                          cwd=str(root), env=env, encoding="utf-8", timeout=30,
                          dimensions=(30, 120))
    raw = ""
    try:
        while not until.search(ANSI.sub("", raw)):
            try:
                chunk = child.read_nonblocking(4096, timeout=0.01)
            except pexpect.TIMEOUT:
                if time.perf_counter() - t > 30:
                    raise SystemExit("the REPL showed no prompt within 30 s")
                continue
            if "\x1b[6n" in chunk:                      # prompt-toolkit asks for the cursor
                child.send("\x1b[1;1R")
            raw += chunk
        dt = time.perf_counter() - t
        child.sendcontrol("d")
        child.expect(pexpect.EOF, timeout=30)
    finally:
        child.close(force=True)
    return dt


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7, help="runs of each command (best of N)")
    ap.add_argument("--as-is", action="store_true",
                    help="keep PYTHONDONTWRITEBYTECODE as the environment sets it")
    ap.add_argument("--before", metavar="DIR", type=Path,
                    help="also time run/check/repl of the source tree DIR in the same rounds")
    args = ap.parse_args(argv)
    py = sys.executable
    home = Path(tempfile.mkdtemp(prefix="robolang-bench-startup-"))
    env = _env(home, args.as_is)
    cold = lambda: str(Path(tempfile.mkdtemp(dir=home)) / "c")    # a fresh, empty cache
    commands = {
        "python -c 'import numpy, pinocchio'": lambda: timed([py, "-c", "import numpy, pinocchio"], env),
        "robolang run programs/thesis.rob (cold cache)":
            lambda: timed([py, "-m", "robolang", "run", "programs/thesis.rob",
                           "--cache-dir", cold()], env),
        "robolang check programs/thesis.rob (cold cache)":
            lambda: timed([py, "-m", "robolang", "check", "programs/thesis.rob",
                           "--cache-dir", cold()], env),
        "robolang repl: first prompt": lambda: repl_first_prompt(env),
        "  repl: robot ready (toolbar 'robot idle')":
            lambda: repl_first_prompt(env, until=ROBOT_READY),
    }
    if args.before is not None:
        old = args.before.resolve()
        old_env = _env(home, args.as_is, old)
        commands.update({
            "before: robolang run (cold cache)":
                lambda: timed([py, "-m", "robolang", "run", "programs/thesis.rob",
                               "--cache-dir", cold()], old_env, old),
            "before: robolang check (cold cache)":
                lambda: timed([py, "-m", "robolang", "check", "programs/thesis.rob",
                               "--cache-dir", cold()], old_env, old),
            "before: robolang repl: first prompt": lambda: repl_first_prompt(old_env, old),
        })
    goals = {"run": 2.5, "check": 2.5, "repl": 2.0}
    print(f"load average before: {' '.join(f'{v:.2f}' for v in os.getloadavg())} "
          f"({os.cpu_count()} CPUs)")
    first = timed([py, "-m", "robolang", "run", "programs/thesis.rob", "--cache-dir", cold()],
                  env)
    print(f"first run ever (byte-code and grammar cache written): {first * 1000:.0f} ms")
    for f in commands.values():                                     # warm-up round
        f()
    times = {name: [] for name in commands}
    for _ in range(args.repeat):
        for name, f in commands.items():
            times[name].append(f())
    base = min(times["python -c 'import numpy, pinocchio'"])
    print(f"\nbest of {args.repeat}, ms (median, worst); ratio of the bests to the baseline")
    for name, ts in times.items():
        best = min(ts)
        goal = None if name.startswith("before") else next(
            (g for k, g in goals.items() if f"robolang {k}" in name), None)
        tail = f"   goal <= {goal}x: {'met' if best / base <= goal else 'NOT met'}" if goal else ""
        print(f"  {name:52s} {best * 1000:7.0f} ({statistics.median(ts) * 1000:.0f}, "
              f"{max(ts) * 1000:.0f})  {best / base:5.2f}x{tail}")
    print(f"load average after: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
