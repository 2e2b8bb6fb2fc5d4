"""Fallback to the controller's trapezoid when the server dies or times out."""

import numpy as np

from robolang.control import Controller
from robolang.control.experiments import THESIS_END, end_error_mm

T1 = (928.58, 0.00, 1122.93, 5.97, -78.21)
T2 = (794.20, 4.76, 718.94, 5.97, -78.21)
T3 = (879.46, -165.49, 1381.27, 5.11, -77.89)
T4 = (594.14, 554.94, 1160.23, 5.20, -77.73)


def test_killed_server_program_completes_on_fallback(robot, sink):
    c = Controller(robot, output=sink)
    try:
        c.ipretraj()
        c.jvia(T1, 2.0)
        c.jpos(T2, 3.0)
        c.precompute.process.kill()                  # the server crashes mid-program
        c.cvia(T3, 1.0)
        c.cpos(T4, 4.0)
        c.qpretraj()
        c.wait(0.5)
        rep = c.report()
    finally:
        c.close()
    assert [m["source"] for m in rep["motions"]] == ["server", "fallback"]
    assert rep["program"]["fallbacks"] == 1
    assert sink.count("warning: compute server lost") == 1
    assert end_error_mm(c) < 0.5


def test_later_ipretraj_starts_a_new_server(robot, sink):
    c = Controller(robot, output=sink)
    try:
        c.ipretraj()
        first = c.precompute.process.pid
        c.precompute.process.kill()
        c.jpos(T2, 3.0)                              # falls back
        c.ipretraj()                                 # a new embedded server
        assert c.precompute.state == "up" and c.precompute.process.pid != first
        c.jpos(T1, 3.0)
        sources = [m["source"] for m in c.report()["motions"]]
    finally:
        c.close()
    assert sources == ["fallback", "server"]


def test_server_timeout_falls_back(robot, server, sink):
    """A compute reply later than compute_timeout is a lost link: fallback, warning."""
    c = Controller(robot, server=server, output=sink, compute_timeout=1e-5)
    try:
        c.ipretraj()
        c.jpos(T2, 3.0)
        rep = c.report()
    finally:
        c.close()
    assert rep["motions"][0]["source"] == "fallback"
    assert sink.count("did not answer in time") == 1


def test_motions_before_ipretraj_use_trapezoid_with_one_notice(robot, sink):
    c = Controller(robot, output=sink)
    try:
        c.jvia(T1, 2.0)
        c.jpos(T2, 3.0)
        c.jpos(T1, 3.0)
        rep = c.report()
    finally:
        c.close()
    assert [m["source"] for m in rep["motions"]] == ["trapezoid", "trapezoid"]
    assert sink.count("own trapezoid") == 1
    # point to point: the trapezoid stops exactly at the via point
    rec = c.recording()
    q_via = robot.ikine(robot.target_to_pose(np.array(T1[:3]) / 1000, np.radians(T1[3]),
                                             np.radians(T1[4])))
    assert np.min(np.max(np.abs(rec.q_ref - q_via), axis=1)) < 1e-9
    assert rep["program"]["cache_hits"] == rep["program"]["cache_misses"] == 0
    assert THESIS_END.shape == (3,)


def test_a_wrong_answer_from_the_server_is_not_trusted(robot, server, sink):
    """A trajectory that does not start where the robot is never reaches the cache."""
    from dataclasses import replace
    c = Controller(robot, server=server, output=sink)
    try:
        c.ipretraj()
        real = c.precompute.client.compute
        c.precompute.client.compute = lambda req: replace(real(req), q=real(req).q + 0.01)
        c.jpos(T2, 3.0)
        rep = c.report()
    finally:
        c.close()
    assert rep["motions"][0]["source"] == "fallback" and len(c.cache) == 0
    assert sink.count("does not start at the requested start") == 1
