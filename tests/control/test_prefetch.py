"""Prefetch with realtime (docs/control.md): the next motion is computed while the current
one moves; what is recorded is the same as without prefetch."""

import threading

import numpy as np

from robolang.control import Controller

A = (794.20, 4.76, 718.94, 5.97, -78.21)
B = (928.58, 0.00, 1122.93, 5.97, -78.21)
C = (879.46, -165.49, 1381.27, 5.11, -77.89)


def program(c):
    """Three short motions and a gripper change between them; returns the recording."""
    c.ipretraj()
    c.jpos(A, 1.5)
    c.jpos(B, 1.5)
    c.grip(True)
    c.cvia(C, 1.0)
    c.cpos(A, 1.5)
    c.qpretraj()
    rec = c.recording()
    c.close()
    return rec


def test_prefetch_records_what_the_plain_run_records(robot, server):
    plain = program(Controller(robot, server=server))
    fetched = program(Controller(robot, server=server, realtime=True, prefetch=True))
    for name in ("t", "q_ref", "q", "tau", "tau_ff", "grip", "line"):
        assert np.array_equal(getattr(plain, name), getattr(fetched, name)), name
    assert fetched.events == plain.events
    assert fetched.markers == plain.markers
    drop = ("compute_s", "generator_wait_s")
    strip = lambda ms: [{k: v for k, v in m.items() if k not in drop} for m in ms]
    assert strip(fetched.report["motions"]) == strip(plain.report["motions"])


def test_the_next_motion_is_computed_while_the_robot_moves(robot, server):
    """When JPOS B is computed, JPOS A (1.5 s of wall time) is still moving."""
    c = Controller(robot, server=server, realtime=True, prefetch=True, trace=(lines := []).append)
    moving_at_compute = []
    real = c.precompute.trajectory

    def spy(request, points):
        mover = c._mover
        moving_at_compute.append(mover is not None and mover.thread.is_alive())
        return real(request, points)

    c.precompute.trajectory = spy
    try:
        c.ipretraj()
        c.jpos(A, 1.5)
        c.jpos(B, 1.5)
        c.qpretraj()
        rep = c.report()
    finally:
        c.close()
    assert moving_at_compute == [False, True]
    assert [m["source"] for m in rep["motions"]] == ["server", "server"]
    waits = [s for s in lines if s.startswith("  prefetched")]
    assert len(waits) == 2 and waits[1] == "  prefetched: the robot did not wait"
    assert rep["program"]["generator_wait_s"] >= rep["motions"][1]["generator_wait_s"] == 0.0


def test_halt_stops_the_motion_moving_in_the_background(robot, server):
    c = Controller(robot, server=server, realtime=True, prefetch=True)
    try:
        c.ipretraj()
        c.jpos(A, 3.0)                          # returns at once; the robot moves
        assert c._mover is not None and c._mover.thread.is_alive()
        c.halt()
        rep = c.report()
        assert c._mover is None
    finally:
        c.close()
    (motion,) = rep["motions"]
    assert motion.get("interrupted") is True
    assert rep["program"]["simulated_time_s"] < 2.9
    assert threading.active_count() >= 1       # no motion thread left behind
    assert not any(t.name.startswith("robolang-motion") for t in threading.enumerate())


def test_without_realtime_prefetch_is_off(robot, server):
    c = Controller(robot, server=server, prefetch=True)
    try:
        assert c.prefetch is False
        c.ipretraj()
        c.jpos(A, 1.5)
        assert c._mover is None                 # moved in the caller's thread
        assert c.report()["program"]["generator_wait_s"] is None
    finally:
        c.close()


def test_the_report_gives_the_total_time_the_robot_waited(robot, server):
    """The program's generator_wait_s is the sum of the motions' waits, and the text report
    of ``robolang run`` prints it (docs/control.md, prefetch)."""
    from robolang.app import format_report
    c = Controller(robot, server=server, realtime=True, prefetch=True)
    try:
        c.ipretraj()
        c.jpos(A, 1.5)
        c.jpos(B, 1.5)
        c.qpretraj()
        rep = c.report()
    finally:
        c.close()
    waits = [m["generator_wait_s"] for m in rep["motions"]]
    total = rep["program"]["generator_wait_s"]
    assert len(waits) == 2 and waits[0] > 0.0        # the first motion waits for its own
    assert abs(total - sum(waits)) <= 1e-3             # each rounded to 0.1 ms
    assert (f"robot waited {total:.3f} s for the generator (motions computed while the "
            f"previous one moved)") in format_report(rep).splitlines()
    assert "robot waited" not in format_report(rep, timing=False)
