"""Check mode's exploration costs linear work in the statements it runs (robolang.lang.explore,
docs/language.md *Check mode*): a path waiting to be explored holds its state and a
bounded record of where it branched off, not copies of the whole history of conditions
and rounds that led to it; and taking it back restores exactly the conditions and rounds
of its fork. Expected values are worked out by hand from each program."""

from robolang.lang import Interpreter, parse
from robolang.lang.explore import Explorer
from tests.lang.timeless import ForkingMachine


def explore(text, **kw):
    out = []
    interp = Interpreter(parse(text, "p.rob"), ForkingMachine(), output=out.append,
                         collect_errors=True, explore=True, **kw)
    result = interp.run()
    return interp, result, "".join(out)


def _size(x) -> int:
    """Elements in ``x``, counted through nested tuples, lists and dicts."""
    if isinstance(x, dict):
        return len(x) + sum(_size(k) + _size(v) for k, v in x.items())
    if isinstance(x, (tuple, list)):
        return len(x) + sum(_size(v) for v in x)
    return 0


def test_a_waiting_path_holds_a_bounded_record_of_its_fork(monkeypatch):
    # each of the 300 rounds reads DIN(1) into A: two states (A = 0 and A = 1), the first
    # followed, the other pushed (300 < MAX_PATHS) — so when the first path ends, 300 paths
    # wait, forked at depths 1 … 300. What each holds besides its state (the interpreter's
    # and machine's, whose size does not depend on the depth) must not grow with the depth
    # of its fork: copies of the conditions (i at round i) and the rounds (one entry per
    # FOR counter value met: i) made the 300 rounds cost ~300²/2 = 45,000 elements.
    seen = {}
    original = Explorer.next_path

    def next_path(self):
        if not seen:
            seen["waiting"] = len(self.stack)
            seen["largest"] = max(_size(entry[1:]) for entry in self.stack)
            seen["total"] = sum(_size(entry[1:]) for entry in self.stack)
        return original(self)

    monkeypatch.setattr(Explorer, "next_path", next_path)
    interp, result, _ = explore("10 FOR I = 1 TO 300\n20 A = DIN(1)\n30 NEXT I\n")
    assert seen["waiting"] == 300
    # (conditions length, journal length) and the one condition of its own branch:
    # a 2-tuple (2 + 0), a 1-tuple (1 + 0) and the pair around them (2)
    assert seen["largest"] <= 8, seen
    assert seen["total"] <= 8 * 300, seen
    # the path pushed at round i ends at round i + 1's fork (its A = 1 state after round
    # i + 1 merged with the one pushed there): every one checked, none cut
    assert interp.exploration.complete and interp.exploration.paths == 301


def test_each_path_gets_back_the_rounds_and_conditions_of_its_fork():
    # two loops on inputs one after the other, each explored for 0 and 1 rounds
    # (--max-rounds 2: the third meeting of a loop's IF on a path is cut): the end states
    # are (N, M) in {0, 1}², each printed once; the second loop is cut once on each of the
    # two paths that reach it with N = 0 and N = 1, the first loop once. A round counted
    # on one branch and not undone would cut the other's rounds early (a missing print),
    # one undone too far would let a third round through (a print of 2).
    interp, result, out = explore("""\
5 N = 0 : M = 0
10 IF DIN(1) = 1 THEN N = N + 1 : GOTO 10
20 IF DIN(2) = 1 THEN M = M + 1 : GOTO 20
30 PRINT N; " "; M
40 X = 1 / (N + M - 2)
""", max_rounds=2)
    assert sorted(out.splitlines()) == ["0 0", "0 1", "1 0", "1 1"]
    cuts = {(c.line, c.count) for c in interp.exploration.cuts.values()}
    assert cuts == {(10, 1), (20, 2)}
    # line 40 divides by zero on the path N = M = 1 only: its conditions, in order
    (p,) = result.problems
    assert p.code == "DIVISION BY ZERO"
    assert p.when == ("DIN(1) = 1 at line 10", "DIN(1) = 0 at line 10",
                      "DIN(2) = 1 at line 20", "DIN(2) = 0 at line 20")


def test_a_repeated_problem_does_not_copy_its_paths_conditions(monkeypatch):
    # GRIP with a JVIA pending is PENDING VIA, recorded and gone on from, once per round:
    # 200 on the first path, and once on each of the 200 paths pushed at line 20 (A = 1
    # at round i: JVIA, GRIP, then at round i + 1's fork both states were met before) —
    # one problem listed with its conditions, 399 counted. The conditions (as long as the
    # path) are copied for the one listed only, not for each repeat (N rounds: N² work).
    calls = []
    original = Explorer.when
    monkeypatch.setattr(Explorer, "when", lambda self: calls.append(1) or original(self))
    interp, result, _ = explore("10 FOR I = 1 TO 200\n20 A = DIN(1)\n"
                                "30 JVIA 800 0 1000 5 -78 1\n40 GRIP CLOSE\n50 NEXT I\n")
    (p,) = result.problems
    assert (p.code, p.lineno, p.repeats) == ("PENDING VIA", 40, 399)
    assert p.when == ("DIN(1) = 0 at line 20",)
    assert interp.exploration.paths == 201
    assert len(calls) == 1
