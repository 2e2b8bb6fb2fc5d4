"""The thesis program end to end through real server processes (docs/control.md)."""

import numpy as np

from robolang.control import Controller
from robolang.control.experiments import THESIS_END, end_error_mm, run_thesis


def test_thesis_embedded_server_reaches_last_target(robot, sink):
    """IPRETRAJ spawns a server process; the program ends within 0.5 mm of its target."""
    c = Controller(robot, output=sink)
    try:
        rep = run_thesis(c, settle=0.5)
        assert c.precompute.state == "off"           # QPRETRAJ ended the link
    finally:
        c.close()
    assert [m["source"] for m in rep["motions"]] == ["server", "server"]
    assert rep["program"]["cache_misses"] == 2 and rep["program"]["fallbacks"] == 0
    assert end_error_mm(c) < 0.5
    assert not any(line.startswith("warning") for line in sink.lines)
    # the tool really went through the program: the recording ends at rest at the target
    rec = c.recording()
    p = robot.fkine(rec.q[-1])[:3, 3] * 1000.0
    assert np.linalg.norm(p - THESIS_END) < 0.5
    assert np.max(np.abs(np.diff(rec.q[-50:], axis=0))) < 1e-6   # at rest


def test_torque_feedforward_cuts_peak_tool_error_5x(robot, server):
    peaks = {}
    for ff in (False, True):
        c = Controller(robot, server=server, torque_ff=ff)
        try:
            peaks[ff] = run_thesis(c, settle=0.0)["program"]["max_tool_error_mm"]
        finally:
            c.close()
    assert peaks[False] >= 5.0 * peaks[True], peaks


def test_runs_are_deterministic(robot, server):
    runs = []
    for _ in range(2):
        trace = []
        c = Controller(robot, server=server, trace=trace.append)
        try:
            run_thesis(c, settle=0.1)
        finally:
            c.close()
        runs.append((trace, c.recording()))
    (tr1, r1), (tr2, r2) = runs
    assert tr1 == tr2
    for name in ("t", "q_ref", "q", "tau", "tau_ff", "grip", "line"):
        assert np.array_equal(getattr(r1, name), getattr(r2, name)), name
    # no timings and no addresses in the trace
    text = "\n".join(tr1)
    assert server.split(":")[1] not in text and "127.0.0.1" not in text


def test_the_experiments_run_the_program_in_programs_thesis_rob():
    """robolang.control.experiments.THESIS is programs/thesis.rob's motions, call by call."""
    from robolang.control.experiments import THESIS
    from tests.thesis import CALLS
    motions = [c for c in THESIS if len(c) == 3]
    assert [(op.upper(), target, t) for op, target, t in motions] == list(CALLS)
    assert [c[0] for c in THESIS] == ["ipretraj", "jvia", "jpos", "cvia", "cpos", "qpretraj"]
    np.testing.assert_array_equal(THESIS_END, CALLS[-1][1][:3])
