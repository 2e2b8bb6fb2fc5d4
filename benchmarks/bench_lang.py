"""Benchmark: parse a 1,000-line robolang program and run it on the recording machine.

    python benchmarks/bench_lang.py

Prints the times (best of 5); not a timed test. The program mixes every kind of
statement: motions with expression arguments, loops, GOSUBs, IFs, PRINT.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from robolang.lang import Interpreter, parse  # noqa: E402
from tests.lang.recording import RecordingMachine  # noqa: E402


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
    return min(times)


def main() -> None:
    text = program(1000)
    n = text.count("\n")
    parse(text)  # warm up the grammar (built once per process)
    t_parse = best(lambda: parse(text, "bench.rob"))
    prog = parse(text, "bench.rob")

    def run():
        interp = Interpreter(prog, RecordingMachine(reach=5000, max_speed=1e9),
                             output=lambda s: None, collect_errors=True)
        res = interp.run()
        assert res.ok and res.status == "end", res.problems[:3]
        return res

    res = run()
    t_run = best(run)
    print(f"{n} lines: parse {t_parse * 1e3:.1f} ms, run {t_run * 1e3:.1f} ms "
          f"({res.steps} statements, {t_run / res.steps * 1e6:.1f} us each) "
          f"on the recording machine")


if __name__ == "__main__":
    main()
