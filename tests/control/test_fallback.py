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


def _segment_distance(p, a, b):
    """Distance (mm) of points ``p (m, 3)`` from the segment a–b (projection, clipped)."""
    ab = b - a
    s = np.clip(((p - a) @ ab) / (ab @ ab), 0.0, 1.0)
    return np.linalg.norm(p - (a + s[:, None] * ab), axis=1)


def _lost_server_thesis(robot, sink):
    c = Controller(robot, output=sink)
    try:
        c.ipretraj()
        c.line = 30
        c.jvia(T1, 2.0)
        c.jpos(T2, 3.0)
        c.precompute.process.kill()                  # the server is gone
        c.line = 50
        c.cvia(T3, 1.0)
        c.cpos(T4, 4.0)
        rep = c.report()
    finally:
        c.close()
    return c, rep


def test_cartesian_fallback_stays_on_its_lines(robot, sink):
    """The thesis program's CVIA/CPOS with the server gone: on its two straight lines (the
    joint-space trapezoid left them by 108 mm), at rest on the via point."""
    c, rep = _lost_server_thesis(robot, sink)
    assert [m["source"] for m in rep["motions"]] == ["server", "fallback"]
    rec = c.recording()
    sel = rec.line == 50
    a, b, e = (np.array(x[:3]) for x in (T2, T3, T4))
    ref = robot.fkine(rec.q_ref[sel])[:, :3, 3] * 1000.0
    got = robot.fkine(rec.q[sel])[:, :3, 3] * 1000.0
    off_ref = np.minimum(_segment_distance(ref, a, b), _segment_distance(ref, b, e))
    off_got = np.minimum(_segment_distance(got, a, b), _segment_distance(got, b, e))
    assert off_ref.max() < 1e-6                      # the reference: on the lines (IK exact)
    assert off_got.max() < 0.5                       # the robot: within its servo error
    k = int(np.argmin(np.linalg.norm(ref - b, axis=1)))
    assert np.linalg.norm(ref[k] - b) < 1e-6         # passes the via point ...
    q = rec.q_ref[sel]
    speed = np.max(np.abs(q[2:] - q[:-2]), axis=1) / (2 * c.dt)       # rad/s, central
    assert speed[k - 1] < 1e-3 * speed.max()          # ... at rest (0.5·A·dt² either side)
    assert end_error_mm(c) < 0.5


def test_circular_fallback_stays_on_its_circle(robot, sink):
    via, end = (850.0, 150.0, 900.0, 5.97, -78.21), (794.20, 250.0, 1000.0, 5.97, -78.21)
    c = Controller(robot, output=sink)
    try:
        c.ipretraj()
        c.jpos(T2, 3.0)
        c.precompute.process.kill()
        c.line = 70
        c.ccirc(via, end, 3.0)
        rep = c.report()
    finally:
        c.close()
    assert rep["motions"][-1]["source"] == "fallback"
    rec = c.recording()
    ref = robot.fkine(rec.q_ref[rec.line == 70])[:, :3, 3] * 1000.0
    p1, p2, p3 = (np.array(x[:3]) for x in (T2, via, end))
    # circumcentre from the two perpendicular bisector planes and the circle's plane
    n = np.cross(p2 - p1, p3 - p1)
    M = np.array([p2 - p1, p3 - p1, n])
    rhs = np.array([(p2 @ p2 - p1 @ p1) / 2, (p3 @ p3 - p1 @ p1) / 2, n @ p1])
    centre = np.linalg.solve(M, rhs)
    radius = np.linalg.norm(p1 - centre)
    assert np.max(np.abs(np.linalg.norm(ref - centre, axis=1) - radius)) < 1e-6
    assert np.max(np.abs((ref - p1) @ (n / np.linalg.norm(n)))) < 1e-6
    assert np.linalg.norm(ref[-1] - p3) < 0.01       # the sample before the end, at rest


def test_joint_fallback_stays_a_joint_motion(robot, sink):
    c = Controller(robot, output=sink)
    try:
        c.ipretraj()
        c.precompute.process.kill()
        c.line = 10
        c.jpos(T2, 3.0)
    finally:
        c.close()
    q = c.recording().q_ref
    d = q[-1] - q[0]
    s = (q - q[0]) @ d / (d @ d)
    assert np.max(np.abs(q - (q[0] + s[:, None] * d))) < 1e-9      # a line in joint space


def test_fallback_and_trapezoid_feed_their_torques_forward_as_the_docs_say(robot, sink):
    """Code and docs agree: the controller's own profiles carry the torques of its model
    (docs/control.md, "Fallback"); docs/language.md no longer says they have none."""
    from pathlib import Path
    c = Controller(robot, output=sink)
    try:
        c.jpos(T2, 3.0)                               # before IPRETRAJ: the trapezoid
    finally:
        c.close()
    rec = c.recording()
    tau = robot.rne(rec.q_ref, *np.gradient(rec.q_ref, rec.t, axis=0)[None], np.gradient(
        np.gradient(rec.q_ref, rec.t, axis=0), rec.t, axis=0), armature=True, friction=True)
    assert np.max(np.abs(rec.tau_ff)) > 10.0
    assert np.median(np.abs(rec.tau_ff - tau)) < 1.0                # the model's torques
    docs = Path(__file__).resolve().parents[2] / "docs"
    language = " ".join((docs / "language.md").read_text().lower().split())
    control = " ".join((docs / "control.md").read_text().lower().split())
    assert "no feed-forward torques" not in language
    assert "the controller's own profiles carry torque feedforward" in language
    assert "the controller's own profiles carry torque feedforward" in control
