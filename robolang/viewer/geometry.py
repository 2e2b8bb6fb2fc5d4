"""Primitive-shape model of a serial robot, built from its DH description.

Every part is a box, cylinder or sphere rigidly attached to one of the frames of
:meth:`robolang.robot.Robot.fkine_all` (frame 0 the base, 1…n the DH link
frames, n+1 the tool), so its world pose is ``frames[k] @ part.pose`` — nothing
here is specific to one robot, the same code draws the IRB-6, the Puma 560 and
the Stanford arm. The links follow the DH table exactly:

* standard DH, link i (frame i): the ``d_i`` segment along ``z_{i-1}`` and the
  ``a_i`` segment along ``x_i``. Expressed in frame i they are the constant
  points ``Rx(−α_i)·(−a_i, 0, −d_i) → Rx(−α_i)·(−a_i, 0, 0) → 0``, because
  ``F_i = F_{i-1}·Rz(θ_i)·Tz(d_i)·Tx(a_i)·Rx(α_i)`` (standard DH).
* modified DH, link k (frame k) carries the segments to joint k+1:
  ``0 → (a, 0, 0) → (a, −d·sin α, d·cos α)`` with ``α a d`` of row k+1, because
  ``F_{k+1} = F_k·Rx(α)·Tx(a)·Rz(θ)·Tz(d)``.

A prismatic joint's ``d`` segment is drawn as a rod of its full stroke attached
to the moving link, sliding through the joint housing.

The IRB-6 gets, in addition, the parts that make it recognisable: a pedestal,
the rotating column, the upper arm's rear lever and the parallelogram rod that
drives it (:func:`linkage_poses`), and motor housings. Link lengths are the
robot's (real) dimensions; cross-sections are cosmetic and scale with the
robot's size. The tool frame carries a parallel gripper whose two fingers open
and close with the gripper state.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: Colours (RGB 0–255) of the part roles; ABB orange is the robot's body colour.
COLORS = {
    "body": (255, 102, 0),
    "dark": (60, 60, 66),
    "metal": (165, 168, 172),
}


@dataclass(frozen=True)
class Part:
    """One primitive shape of the robot model.

    Attributes
    ----------
    name : str
        Scene-node name (unique within the robot).
    kind : {"box", "cylinder", "sphere"}
    frame : int
        Index of the frame it is attached to in ``fkine_all`` (−1: a world
        linkage, posed by :func:`linkage_poses`).
    pose : ndarray, shape (4, 4)
        Pose of the shape's centre in that frame; a cylinder's axis is its z.
    size : tuple of float
        box ``(dx, dy, dz)``; cylinder ``(radius, height)``; sphere ``(radius,)`` (m).
    role : str
        Key of :data:`COLORS`.
    open_shift : ndarray, shape (3,)
        Displacement (in the frame) of the part when the gripper is open; the
        part sits at ``pose`` translated by ``(1 − grip)·open_shift``.
    """

    name: str
    kind: str
    frame: int
    pose: np.ndarray
    size: tuple
    role: str = "body"
    open_shift: np.ndarray = field(default_factory=lambda: np.zeros(3))


def rotx(a: float) -> np.ndarray:
    """Rotation matrix about x, shape (3, 3)."""
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def segment_pose(p0, p1) -> tuple[np.ndarray, np.ndarray]:
    """Pose whose z axis runs from ``p0`` to ``p1``, centred between them.

    Parameters
    ----------
    p0, p1 : array_like, shape (..., 3)

    Returns
    -------
    T : ndarray, shape (..., 4, 4)
        Rotation with z along ``p1 − p0`` (x, y completed by a cross product with
        whichever world axis is furthest from z), translation the midpoint.
    length : ndarray, shape (...)
    """
    p0 = np.asarray(p0, dtype=float)
    p1 = np.asarray(p1, dtype=float)
    v = p1 - p0
    length = np.linalg.norm(v, axis=-1)
    z = v / np.where(length > 1e-12, length, 1.0)[..., None]
    z = np.where((length > 1e-12)[..., None], z, np.array([0.0, 0.0, 1.0]))
    helper = np.where((np.abs(z[..., 1]) < 0.9)[..., None], np.array([0.0, 1.0, 0.0]),
                      np.array([1.0, 0.0, 0.0]))
    x = np.cross(helper, z)
    x /= np.linalg.norm(x, axis=-1, keepdims=True)
    y = np.cross(z, x)
    T = np.zeros(v.shape[:-1] + (4, 4))
    T[..., :3, 0], T[..., :3, 1], T[..., :3, 2] = x, y, z
    T[..., :3, 3] = (p0 + p1) / 2
    T[..., 3, 3] = 1.0
    return T, length


def robot_scale(robot) -> float:
    """Characteristic size of a robot (m): its DH lengths, prismatic strokes and tool offset.

    ``Σ|a_i| + Σ|d_i| + Σ_prismatic max(q_i) + |p_tool|`` — an upper bound of its reach.
    """
    hi = robot.dh_bounds()[1]
    stroke = np.where((robot.sigma == 1) & np.isfinite(hi), np.abs(hi), 0.0)
    s = float(np.sum(np.abs(robot.dh[:, 1])) + np.sum(np.abs(robot.dh[:, 3])) + stroke.sum()
              + np.linalg.norm(robot.tool[:3, 3]))
    return max(s, 0.2)


def link_radius(robot) -> float:
    """Radius of the link segments (m): 3.5 % of :func:`robot_scale`."""
    return 0.035 * robot_scale(robot)


def joint_frame_index(robot, j: int) -> int:
    """Index in ``fkine_all`` of the frame whose z axis is joint ``j``'s axis (0-based j)."""
    return j if robot.convention == "standard" else j + 1


def _stroke(robot, j: int) -> float:
    """Longest extension of prismatic joint j's ``d`` (m), for drawing its rod."""
    hi = robot.dh_bounds()[1, j]
    d = robot.dh[j, 3] + (hi if np.isfinite(hi) else 0.5 * robot_scale(robot))
    return max(abs(d), 0.1 * robot_scale(robot))


def link_segments(robot) -> list[tuple[int, np.ndarray, np.ndarray]]:
    """The DH segments of every link as ``(frame, p0 (3,), p1 (3,))`` in that frame.

    Segments of zero length are left out; the last one runs to the tool origin.
    See the module docstring for the formulas.
    """
    segs: list[tuple[int, np.ndarray, np.ndarray]] = []
    n = robot.n
    if robot.convention == "standard":
        for i in range(1, n + 1):
            alpha, a, _, d = robot.dh[i - 1]
            R = rotx(-alpha)
            mid = R @ np.array([-a, 0.0, 0.0])
            if robot.sigma[i - 1]:
                start = R @ np.array([-a, 0.0, -_stroke(robot, i - 1)])
            else:
                start = R @ np.array([-a, 0.0, -d])
            segs += [(i, start, mid), (i, mid, np.zeros(3))]
    else:
        for k in range(n):  # frame k carries the segments to joint k+1
            alpha, a, _, d = robot.dh[k]
            mid = np.array([a, 0.0, 0.0])
            segs.append((k, np.zeros(3), mid))
            if robot.sigma[k]:
                segs.append((k + 1, np.array([0.0, 0.0, -_stroke(robot, k)]), np.zeros(3)))
            else:
                segs.append((k, mid, np.array([a, -d * np.sin(alpha), d * np.cos(alpha)])))
    segs.append((n, np.zeros(3), robot.tool[:3, 3].copy()))
    return [(k, p0, p1) for k, p0, p1 in segs if np.linalg.norm(p1 - p0) > 1e-9]


def _place(x=0.0, y=0.0, z=0.0, R=None) -> np.ndarray:
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    T[:3, 3] = (x, y, z)
    return T


def robot_parts(robot) -> list[Part]:
    """All rigidly attached parts of the robot model (see module docstring)."""
    r = link_radius(robot)
    parts: list[Part] = []
    irb6 = getattr(robot, "kind", "dh") == "irb6"
    # pedestal on the base frame
    if irb6:
        parts.append(Part("pedestal", "box", 0, _place(z=0.05), (0.62, 0.62, 0.10), "dark"))
        parts.append(Part("column_foot", "cylinder", 0, _place(z=0.14), (0.24, 0.08), "dark"))
    else:
        parts.append(Part("pedestal", "cylinder", 0, _place(z=-0.5 * r), (2.2 * r, r), "dark"))
    # joint housings, along each joint axis
    for j in range(robot.n):
        k = joint_frame_index(robot, j)
        if robot.sigma[j]:
            parts.append(Part(f"joint{j + 1}", "box", k, np.eye(4), (2.6 * r, 2.6 * r, 2.6 * r), "dark"))
        else:
            parts.append(Part(f"joint{j + 1}", "cylinder", k, np.eye(4), (1.35 * r, 2.8 * r), "metal"))
    # the links themselves
    for s, (k, p0, p1) in enumerate(link_segments(robot)):
        T, length = segment_pose(p0, p1)
        if irb6 and s == 0:  # the column: a fat cylinder from the floor to the shoulder
            parts.append(Part(f"seg{s}", "cylinder", k, T, (2.2 * r, float(length)), "body"))
        elif irb6 and k >= 2:  # the arms: boxes of rectangular section
            parts.append(Part(f"seg{s}", "box", k, T, (1.8 * r, 1.5 * r, float(length)), "body"))
        else:
            parts.append(Part(f"seg{s}", "cylinder", k, T, (r, float(length)), "body"))
    if irb6 and robot.convention == "standard":  # frame 1 turns with the waist only
        parts += _irb6_motors(robot, r)
    parts += _gripper(robot, r)
    return parts


def _irb6_motors(robot, r: float) -> list[Part]:
    """Motor housings of the IRB-6: the axis-2/3 motors beside the column, on frame 1.

    Frame 1 (standard DH) sits on the shoulder axis and turns with the waist only;
    its y axis points up.
    """
    k = 1
    return [Part("motor2", "cylinder", k, _place(y=-0.30, z=-1.6 * r), (0.07, 0.22), "dark"),
            Part("motor3", "cylinder", k, _place(y=-0.30, z=1.6 * r), (0.07, 0.22), "dark")]


def _gripper(robot, r: float) -> list[Part]:
    """A parallel gripper on the tool frame: palm and two fingers along the tool z."""
    n1 = robot.n + 1
    w = 2.0 * r
    finger = (0.35 * r, 0.7 * r, 2.2 * r)
    shift = np.array([0.0, 0.6 * r, 0.0])
    return [Part("palm", "box", n1, _place(z=0.25 * r), (0.8 * r, 2.0 * w, 0.5 * r), "dark"),
            Part("finger_left", "box", n1, _place(y=0.45 * r, z=1.6 * r), finger, "metal", shift),
            Part("finger_right", "box", n1, _place(y=-0.45 * r, z=1.6 * r), finger, "metal", -shift)]


# ------------------------------------------------------------------ IRB-6 parallelogram
def _irb6_linkage_dims(robot) -> tuple[float, float]:
    """Lever length behind the elbow and the sideways offset of the rod (m)."""
    r = link_radius(robot)
    return 0.18, 2.3 * r


def linkage_parts(robot) -> list[Part]:
    """Parts posed from several frames (the IRB-6's parallelogram); ``frame = −1``."""
    if getattr(robot, "kind", "dh") != "irb6":
        return []
    r = link_radius(robot)
    c, _ = _irb6_linkage_dims(robot)
    l2 = float(robot.lengths[1])
    return [Part("lever", "box", -1, np.eye(4), (1.2 * r, 1.2 * r, c), "body"),
            Part("crank", "box", -1, np.eye(4), (1.2 * r, 1.2 * r, c), "body"),
            Part("rod", "cylinder", -1, np.eye(4), (0.45 * r, l2), "body")]


def linkage_poses(robot, frames: np.ndarray) -> dict[str, np.ndarray]:
    """World poses of the IRB-6 parallelogram parts for a batch of frames.

    With S, E, W the shoulder, elbow and wrist centres, ``u = (W − E)/|W − E|``
    the upper-arm direction and ``s`` the shoulder axis (offset ``w`` sideways):
    the lever runs from ``E`` to ``E − c·u``, the crank from ``S`` to
    ``S − c·u`` and the rod from ``S − c·u`` to ``E − c·u`` — a parallelogram,
    so the rod stays parallel to the lower arm and the crank to the upper arm.

    Parameters
    ----------
    frames : ndarray, shape (N, n+2, 4, 4)

    Returns
    -------
    dict of name -> ndarray, shape (N, 4, 4)
    """
    if getattr(robot, "kind", "dh") != "irb6":
        return {}
    c, w = _irb6_linkage_dims(robot)
    S = frames[:, joint_frame_index(robot, 1), :3, 3]
    E = frames[:, joint_frame_index(robot, 2), :3, 3]
    W = frames[:, joint_frame_index(robot, 3), :3, 3]
    side = frames[:, joint_frame_index(robot, 1), :3, 2] * w
    u = (W - E) / np.linalg.norm(W - E, axis=-1, keepdims=True)
    Es, Ss = E + side, S + side
    return {"lever": segment_pose(Es, Es - c * u)[0],
            "crank": segment_pose(Ss, Ss - c * u)[0],
            "rod": segment_pose(Ss - c * u, Es - c * u)[0]}


# ------------------------------------------------------------------ poses
def part_world_poses(parts: list[Part], frames: np.ndarray, grip=None) -> np.ndarray:
    """World poses of rigidly attached parts.

    Parameters
    ----------
    parts : list of Part, length P (none with ``frame = −1``)
    frames : ndarray, shape (N, n+2, 4, 4)
        From ``robot.fkine_all(q)`` for a batch ``q (N, n)``.
    grip : ndarray, shape (N,), optional
        Gripper state (0 open … 1 closed); default closed.

    Returns
    -------
    ndarray, shape (N, P, 4, 4)
        ``frames[:, k_p] @ local_p(grip)``.
    """
    N = frames.shape[0]
    g = np.ones(N) if grip is None else np.asarray(grip, dtype=float).reshape(N)
    idx = np.array([p.frame for p in parts])
    local = np.broadcast_to(np.stack([p.pose for p in parts]), (N, len(parts), 4, 4)).copy()
    shift = np.stack([p.open_shift for p in parts])
    local[..., :3, 3] += (1.0 - g)[:, None, None] * shift[None]
    return frames[:, idx] @ local


def quat_wxyz(R) -> np.ndarray:
    """Unit quaternions ``(w, x, y, z)`` of rotation matrices (Shepperd's method).

    Parameters
    ----------
    R : array_like, shape (..., 3, 3)

    Returns
    -------
    ndarray, shape (..., 4), with ``w ≥ 0``.
    """
    R = np.asarray(R, dtype=float)
    m00, m11, m22 = R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]
    tr = m00 + m11 + m22
    cand = np.stack([
        np.stack([1 + tr, R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0],
                  R[..., 1, 0] - R[..., 0, 1]], -1),
        np.stack([R[..., 2, 1] - R[..., 1, 2], 1 + m00 - m11 - m22,
                  R[..., 0, 1] + R[..., 1, 0], R[..., 0, 2] + R[..., 2, 0]], -1),
        np.stack([R[..., 0, 2] - R[..., 2, 0], R[..., 0, 1] + R[..., 1, 0],
                  1 - m00 + m11 - m22, R[..., 1, 2] + R[..., 2, 1]], -1),
        np.stack([R[..., 1, 0] - R[..., 0, 1], R[..., 0, 2] + R[..., 2, 0],
                  R[..., 1, 2] + R[..., 2, 1], 1 - m00 - m11 + m22], -1),
    ], -2)  # (..., 4, 4): row j is 4·q_j·q
    j = np.argmax(np.stack([tr, m00, m11, m22], -1), axis=-1)
    q = np.take_along_axis(cand, j[..., None, None], axis=-2)[..., 0, :]
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    return q * np.where(q[..., :1] < 0, -1.0, 1.0)


def quat_to_matrix(wxyz) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` of unit quaternions ``(..., 4)`` (w, x, y, z)."""
    w, x, y, z = np.moveaxis(np.asarray(wxyz, dtype=float), -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def workspace_points(robot, count: int = 20000, seed: int = 0) -> np.ndarray:
    """Tool positions ``(M, 3)`` at random joint values inside the joint limits.

    Joint values are drawn uniformly in :meth:`dh_bounds` (±π where unbounded)
    and kept where :meth:`limit_coords` lies inside ``qlim`` — the reachable
    workspace as a point cloud (reproducible: fixed seed).
    """
    lo, hi = robot.dh_bounds()
    span = np.where(robot.sigma == 1, 0.5 * robot_scale(robot), np.pi)
    lo = np.where(np.isfinite(lo), lo, -span)
    hi = np.where(np.isfinite(hi), hi, span)
    rng = np.random.default_rng(seed)
    q = rng.uniform(lo, hi, size=(count, robot.n))
    # half of the samples on a face of the joint box: the workspace boundary is
    # the image of the faces (and of singular sets), so the outline gets sharp
    face = np.arange(count) % 2 == 1
    j = rng.integers(0, robot.n, face.sum())
    q[np.flatnonzero(face), j] = np.where(rng.random(face.sum()) < 0.5, lo[j], hi[j])
    c = robot.limit_coords(q)
    ok = np.all((c >= robot.qlim[0] - 1e-12) & (c <= robot.qlim[1] + 1e-12), axis=1)
    return robot.fkine(q[ok])[:, :3, 3]


def workspace_profile(robot, count: int = 40000, bins: int = 72, seed: int = 0) -> np.ndarray:
    """Outer boundary of the reachable workspace in the arm plane, ``(K, 2)`` as ``(ρ, z)``.

    The tool positions of :func:`workspace_points`, in the base frame, are mapped
    to the half plane ``ρ = √(x² + y²)``, ``z`` (the workspace of an arm whose
    first joint turns about the base z axis is this region swept about z). Around
    the centroid of that region, the farthest point in each of ``bins`` angular
    sectors is kept; in angle order they outline the region (exact for a region
    that is star-shaped about its centroid, a close outline otherwise).
    """
    p = workspace_points(robot, count, seed)
    p = (p - robot.base[:3, 3]) @ robot.base[:3, :3]       # into the base frame
    rz = np.column_stack([np.hypot(p[:, 0], p[:, 1]), p[:, 2]])
    c = rz.mean(axis=0)
    d = rz - c
    ang = np.arctan2(d[:, 1], d[:, 0])
    k = np.minimum(((ang + np.pi) / (2 * np.pi) * bins).astype(int), bins - 1)
    r = np.hypot(d[:, 0], d[:, 1])
    order = np.lexsort((-r, k))                             # by sector, farthest first
    first = order[np.r_[True, k[order][1:] != k[order][:-1]]]
    return rz[first]


def workspace_outline(robot, *, meridians: int = 13, count: int = 40000) -> np.ndarray:
    """Line segments ``(S, 2, 3)`` (world) drawing the workspace limits.

    The :func:`workspace_profile` revolved to ``meridians`` azimuths across the
    first joint's range (±π when unlimited), plus the circles swept by the
    profile's farthest and highest points over that range.
    """
    prof = workspace_profile(robot, count)
    lo, hi = robot.dh_bounds()[:, 0]
    if robot.sigma[0] or not (np.isfinite(lo) and np.isfinite(hi)) or hi - lo >= 2 * np.pi:
        lo, hi = -np.pi, np.pi
    az = np.linspace(lo, hi, meridians)
    loop = np.vstack([prof, prof[:1]])                     # closed (ρ, z) polygon
    pts = np.stack([np.cos(az)[:, None] * loop[None, :, 0], np.sin(az)[:, None] * loop[None, :, 0],
                    np.broadcast_to(loop[:, 1], (meridians, len(loop)))], -1)  # (A, K+1, 3)
    segs = [np.stack([pts[:, :-1], pts[:, 1:]], 2).reshape(-1, 2, 3)]
    arc = np.linspace(lo, hi, 90)
    for j in (np.argmax(prof[:, 0]), np.argmax(prof[:, 1])):
        rho, z = prof[j]
        ring = np.column_stack([rho * np.cos(arc), rho * np.sin(arc), np.full_like(arc, z)])
        segs.append(np.stack([ring[:-1], ring[1:]], 1))
    local = np.concatenate(segs)
    return local @ robot.base[:3, :3].T + robot.base[:3, 3]
