"""Benchmark: parse a 1,000-line robolang program and run it on the recording machine.

    python benchmarks/bench_lang.py                  # this tree
    python benchmarks/bench_lang.py --baseline main  # and the parser of git ref main

Prints the times (best of N, with the spread); not a timed test. The program mixes every
kind of statement of the 1995 language: motions with expression arguments, loops, GOSUBs,
IFs, PRINT, so both versions parse the same text. With ``--baseline REF`` the parser of
``REF`` (``git archive``) and this tree's parse the text in alternating child processes
of the same run, and the ratio of their best times is printed (docs/performance.md).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def program(n_lines: int = 1000) -> str:
    body = ["IPRETRAJ", "TACC 0.2", "X0 = 800 : Y0 = 0 : Z0 = 1000 : N = 0"]
    k = 0
    while len(body) + 8 <= n_lines - 8:
        k += 1
        body += [
            f"REM block {k}",
            f"FOR I = 1 TO 2 : N = N + 1 : NEXT I",
            f"JVIA X0 + 10 * SIN({k}) Y0 - {k % 50} Z0 0 -78.21 1.0",
            f"JPOS X0, Y0 + {k % 40}, Z0 - 50, 5.97, -78.21, 1.5",
            f"CVIA X0 Y0 Z0 + {k % 30} 0 0 1 ' a comment",
            f"CPOS X0 - {k % 20} Y0 Z0 0 0 1.0",
            f"IF N > 1E9 THEN PRINT \"never\" : GOTO 10",
            f"GOSUB {{sub}}",
        ]
    body += ["REM padding"] * (n_lines - 8 - len(body))
    sub = 10 * (len(body) + 5)
    body += ["HERE A B C", "QPRETRAJ", "PRINT N", "END"]
    body += ["REM subroutine", "S = S + 1", "GRIP CLOSE : GRIP OPEN", "RETURN"]
    lines = [f"{10 * (i + 1)} {s.replace('{sub}', str(sub))}" for i, s in enumerate(body)]
    text = "\n".join(lines) + "\n"
    return text.replace("S = S + 1", "S = 1")


def best(f, repeat=5):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return min(times), max(times)


def _child(repeat: int) -> None:
    """Run inside a child process: print the best and worst parse time (JSON)."""
    from robolang.lang import parse
    text = program(1000)
    parse(text)  # warm up the grammar (built once per process)
    lo, hi = best(lambda: parse(text, "bench.rob"), repeat)
    print(json.dumps({"best": lo, "worst": hi}))


def _parse_times(tree: Path, rounds: int, repeat: int) -> list:
    env = dict(os.environ, PYTHONPATH=str(tree))
    out = subprocess.run([sys.executable, __file__, "--child", str(repeat)], cwd=tree,
                         env=env, capture_output=True, text=True, timeout=600, check=True)
    return json.loads(out.stdout)


def compare(ref: str, rounds: int = 5, repeat: int = 5) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        old = Path(tmp)
        archive = subprocess.run(["git", "archive", ref, "robolang", "tests/__init__.py",
                                  "tests/lang/__init__.py", "tests/lang/recording.py"],
                                 cwd=ROOT, capture_output=True, check=True).stdout
        subprocess.run(["tar", "-x", "-C", str(old)], input=archive, check=True)
        new_t, old_t = [], []
        for _ in range(rounds):  # alternate, so both see the same machine load
            new_t.append(_parse_times(ROOT, rounds, repeat)["best"])
            old_t.append(_parse_times(old, rounds, repeat)["best"])
    bn, bo = min(new_t), min(old_t)
    print(f"parse 1,000 lines, best of {rounds} processes x {repeat}: this tree "
          f"{bn * 1e3:.1f} ms (spread {min(new_t) * 1e3:.1f}-{max(new_t) * 1e3:.1f}), "
          f"{ref} {bo * 1e3:.1f} ms (spread {min(old_t) * 1e3:.1f}-{max(old_t) * 1e3:.1f}); "
          f"ratio {bn / bo:.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--baseline", metavar="REF", help="also time the parser of git ref REF")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--child", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        _child(args.child)
        return
    sys.path.insert(0, str(ROOT))
    from robolang.lang import Interpreter, parse
    from tests.lang.recording import RecordingMachine

    text = program(1000)
    n = text.count("\n")
    parse(text)
    t_parse, _ = best(lambda: parse(text, "bench.rob"))
    prog = parse(text, "bench.rob")

    def run():
        interp = Interpreter(prog, RecordingMachine(reach=5000, max_speed=1e9),
                             output=lambda s: None, collect_errors=True)
        res = interp.run()
        assert res.ok and res.status == "end", res.problems[:3]
        return res

    res = run()
    t_run, _ = best(run)
    print(f"{n} lines: parse {t_parse * 1e3:.1f} ms, run {t_run * 1e3:.1f} ms "
          f"({res.steps} statements, {t_run / res.steps * 1e6:.1f} us each) "
          f"on the recording machine")
    if args.baseline:
        compare(args.baseline, rounds=args.rounds)


if __name__ == "__main__":
    main()
