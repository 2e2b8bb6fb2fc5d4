"""The share of the cell's collision check in a program run (docs/scene.md, *In the
language*): each program is run on the Controller (servos on, the default cell: floor and
self-collision) and the wall time spent in ``Cell.check`` is measured against the whole
run's, in the same run, best of ``--repeat``.

    PYTHONPATH=$PWD python benchmarks/bench_cell.py --repeat 3
"""

from __future__ import annotations

import argparse
import time

from robolang.control import Controller
from robolang.errors import RobolangError
from robolang.lang import Interpreter, parse

PROGRAMS = ("programs/thesis.rob", "programs/pick_place.rob", "programs/palletise.rob",
            "programs/circle.rob", "programs/cell.rob")


def once(path: str) -> tuple[float, float]:
    c = Controller(output=lambda s: None)
    check, spent = c.cell.check, [0.0]

    def timed(*a):
        t0 = time.perf_counter()
        try:
            return check(*a)
        finally:
            spent[0] += time.perf_counter() - t0

    c.cell.check = timed
    t0 = time.perf_counter()
    try:
        Interpreter(parse(open(path).read()), c, collect_errors=True,
                    output=lambda s: None).run()
    except RobolangError:
        pass
    finally:
        c.close()
    return time.perf_counter() - t0, spent[0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    print(f"{'program':28s} {'run s':>7s} {'check s':>8s} {'share':>6s}  (best of {args.repeat})")
    for p in PROGRAMS:
        runs = [once(p) for _ in range(args.repeat)]
        run, chk = min(runs)
        print(f"{p:28s} {run:7.3f} {chk:8.4f} {100 * chk / run:5.1f} %")


if __name__ == "__main__":
    main()
