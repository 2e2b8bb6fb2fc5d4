"""The shapes of a robot: the primitive parts it is drawn with and checked for collisions by.

Each robot class says what it looks like through its ``shapes()`` method, which returns a
:class:`Shapes`: the viewer (robolang.viewer) draws these parts and the collision model
(:func:`robolang.scene.robot_collision_model`) is built from the same parts, so what is
drawn is what is checked (docs/viewer.md, docs/scene.md).

Every rigid part is a box, cylinder or sphere attached to one of the frames of
:meth:`robolang.robot.Robot.fkine_all` (frame 0 the base, 1…n the DH link frames, n+1 the
tool), so its world pose is ``frames[k] @ part.pose``. The links follow the DH table
exactly:

* standard DH, link i (frame i): the ``d_i`` segment along ``z_{i-1}`` and the ``a_i``
  segment along ``x_i``. Expressed in frame i they are the constant points
  ``Rx(−α_i)·(−a_i, 0, −d_i) → Rx(−α_i)·(−a_i, 0, 0) → 0``, because
  ``F_i = F_{i-1}·Rz(θ_i)·Tz(d_i)·Tx(a_i)·Rx(α_i)`` (standard DH).
* modified DH, link k (frame k) carries the segments to joint k+1:
  ``0 → (a, 0, 0) → (a, −d·sin α, d·cos α)`` with ``α a d`` of row k+1, because
  ``F_{k+1} = F_k·Rx(α)·Tx(a)·Rz(θ)·Tz(d)``.

A prismatic joint's ``d`` segment is drawn as a rod of its full stroke attached to the
moving link, sliding through the joint housing. Link lengths are the robot's (real)
dimensions; cross-sections are cosmetic and scale with the robot's size. The tool frame
carries a parallel gripper whose two fingers open and close with the gripper state.

* :func:`dh_shapes` — any DH robot (the Puma 560, the Stanford arm): cylinders along the
  links, joint housings, a pedestal.
* :func:`irb6_shapes` — the ABB IRB-6 (:meth:`robolang.robot.irb6.IRB6.shapes`): a
  pedestal and the rotating column, boxes for the arms, the motor housings beside the
  column, and the parallelogram (lever, crank, rod, :meth:`IRB6Shapes.linkage_poses`),
  which the collision model carries on two joints that follow the arm
  (:attr:`Shapes.followers`).
* A URDF robot (:class:`robolang.robot.urdf_robot.URDFRobot`) is drawn with its own visual
  meshes by the viewer; its ``shapes()`` are cylinders along its joint chain
  (:func:`chain_shapes`) for what needs primitives.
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
        Index of the frame it is attached to in ``fkine_all`` (−1: a linkage part,
        posed by :meth:`Shapes.linkage_poses`).
    pose : ndarray, shape (4, 4)
        Pose of the shape's centre in that frame; a cylinder's axis is its z.
    size : tuple of float
        box ``(dx, dy, dz)``; cylinder ``(radius, height)``; sphere ``(radius,)`` (m).
    role : str
        Key of :data:`COLORS`.
    open_shift : ndarray, shape (3,)
        Displacement (in the frame) of the part when the gripper is open; the part sits
        at ``pose`` translated by ``(1 − grip)·open_shift``.
    """

    name: str
    kind: str
    frame: int
    pose: np.ndarray
    size: tuple
    role: str = "body"
    open_shift: np.ndarray = field(default_factory=lambda: np.zeros(3))


@dataclass(frozen=True)
class Follower:
    """A joint of the collision model that follows the robot's joints (a closed linkage).

    Attributes
    ----------
    name : str
    parent : int
        Pinocchio joint it hangs from: 0 the base, 1…n the robot's joints, n+1+i the
        i-th follower before it.
    placement : ndarray, shape (4, 4)
        Its origin in the parent joint's frame; it turns about its z.
    q_row : ndarray, shape (n,)
        Its angle as a linear combination of the robot's joint vector.
    """

    name: str
    parent: int
    placement: np.ndarray
    q_row: np.ndarray


class Shapes:
    """What a robot looks like: its parts, the links they belong to, its linkage.

    Attributes
    ----------
    parts : list of Part
        Rigid parts on the frames of ``fkine_all``.
    linkage : list of Part
        Parts posed from several frames (``frame = −1``), by :meth:`linkage_poses`.
    link_names : list of str, length n+2
        Link name (docs/scene.md) of each frame of ``fkine_all``.
    linkage_links : dict of str to str
        Link name of each linkage part.
    followers : list of Follower
        Extra joints of the collision model that carry linkage parts.
    linkage_joint : dict of str to int
        Pinocchio joint of the collision model each linkage part rides on (a linkage
        part without one is drawn but not checked).
    """

    def __init__(self, parts, linkage=(), link_names=None, linkage_links=None,
                 followers=(), linkage_joint=None):
        self.parts = list(parts)
        self.linkage = list(linkage)
        self.link_names = list(link_names or [])
        self.linkage_links = dict(linkage_links or {})
        self.followers = list(followers)
        self.linkage_joint = dict(linkage_joint or {})

    def linkage_poses(self, frames: np.ndarray) -> dict[str, np.ndarray]:
        """World poses of the linkage parts for a batch of frames.

        Parameters
        ----------
        frames : ndarray, shape (N, n+2, 4, 4)

        Returns
        -------
        dict of name -> ndarray, shape (N, 4, 4)
        """
        return {}


# ------------------------------------------------------------------ helpers
def rotx(a: float) -> np.ndarray:
    """Rotation matrix about x, shape (3, 3)."""
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def segment_pose(p0, p1) -> tuple[np.ndarray, np.ndarray]:
    """Pose of a cylinder/box whose axis (z) runs from ``p0`` to ``p1``.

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
    other = np.where((np.abs(z[..., 1]) < 0.9)[..., None], np.array([0.0, 1.0, 0.0]),
                     np.array([1.0, 0.0, 0.0]))
    x = np.cross(other, z)
    x /= np.linalg.norm(x, axis=-1, keepdims=True)
    y = np.cross(z, x)
    T = np.zeros(v.shape[:-1] + (4, 4))
    T[..., :3, 0], T[..., :3, 1], T[..., :3, 2] = x, y, z
    T[..., :3, 3] = (p0 + p1) / 2
    T[..., 3, 3] = 1.0
    return T, length


def robot_scale(robot) -> float:
    """Characteristic size of a robot (m), an upper bound of its reach.

    DH robots: ``Σ|a_i| + Σ|d_i| + Σ_prismatic max(q_i) + |p_tool|``; other robots
    (URDF): the sum of the distances between consecutive frames of ``fkine_all`` at
    :meth:`home` plus the prismatic strokes.
    """
    hi = robot.dh_bounds()[1]
    stroke = np.where((robot.sigma == 1) & np.isfinite(hi), np.abs(hi), 0.0)
    if hasattr(robot, "dh"):
        s = float(np.sum(np.abs(robot.dh[:, 1])) + np.sum(np.abs(robot.dh[:, 3])) + stroke.sum()
                  + np.linalg.norm(robot.tool[:3, 3]))
    else:
        p = robot.fkine_all(robot.home())[:, :3, 3]
        s = float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum() + stroke.sum())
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


def place(x=0.0, y=0.0, z=0.0, R=None) -> np.ndarray:
    """A pose ``(4, 4)``: rotation ``R`` (default identity), translation ``(x, y, z)``."""
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    T[:3, 3] = (x, y, z)
    return T


def dh_link_names(robot) -> list[str]:
    """Names of the frames of ``fkine_all``: base, link 1…n, gripper (tool)."""
    return ["base"] + [f"link {i}" for i in range(1, robot.n + 1)] + ["gripper"]


def joint_housings(robot, r: float) -> list[Part]:
    """A housing on each joint axis: a box for a prismatic joint, a cylinder otherwise."""
    parts = []
    for j in range(robot.n):
        k = joint_frame_index(robot, j)
        if robot.sigma[j]:
            parts.append(Part(f"joint{j + 1}", "box", k, np.eye(4), (2.6 * r, 2.6 * r, 2.6 * r), "dark"))
        else:
            parts.append(Part(f"joint{j + 1}", "cylinder", k, np.eye(4), (1.35 * r, 2.8 * r), "metal"))
    return parts


def gripper(robot, r: float) -> list[Part]:
    """A parallel gripper on the tool frame: palm and two fingers along the tool z."""
    n1 = robot.n + 1
    w = 2.0 * r
    finger = (0.35 * r, 0.7 * r, 2.2 * r)
    shift = np.array([0.0, 0.6 * r, 0.0])
    return [Part("palm", "box", n1, place(z=0.25 * r), (0.8 * r, 2.0 * w, 0.5 * r), "dark"),
            Part("finger_left", "box", n1, place(y=0.45 * r, z=1.6 * r), finger, "metal", shift),
            Part("finger_right", "box", n1, place(y=-0.45 * r, z=1.6 * r), finger, "metal", -shift)]


# ------------------------------------------------------------------ DH robots
def dh_shapes(robot) -> Shapes:
    """A DH robot's shapes: pedestal, joint housings, a cylinder per DH segment, gripper."""
    r = link_radius(robot)
    parts = [Part("pedestal", "cylinder", 0, place(z=-0.5 * r), (2.2 * r, r), "dark")]
    parts += joint_housings(robot, r)
    for s, (k, p0, p1) in enumerate(link_segments(robot)):
        T, length = segment_pose(p0, p1)
        parts.append(Part(f"seg{s}", "cylinder", k, T, (r, float(length)), "body"))
    parts += gripper(robot, r)
    return Shapes(parts, link_names=dh_link_names(robot))


def chain_shapes(robot) -> Shapes:
    """Shapes of any serial chain from ``fkine_all`` alone (a URDF robot): a cylinder from
    each frame's origin to the next one's (constant in that frame), joint housings on the
    joint frames (whose z is the joint axis), the gripper on the tool frame."""
    r = link_radius(robot)
    F = robot.fkine_all(robot.home())
    parts = []
    for k in range(1, robot.n + 1):
        parts.append(Part(f"joint{k}", "box" if robot.sigma[k - 1] else "cylinder", k, np.eye(4),
                          (2.6 * r,) * 3 if robot.sigma[k - 1] else (1.35 * r, 2.8 * r),
                          "dark" if robot.sigma[k - 1] else "metal"))
    for k in range(robot.n + 1):
        p1 = (np.linalg.inv(F[k]) @ F[k + 1])[:3, 3]
        if np.linalg.norm(p1) > 1e-9:
            T, length = segment_pose(np.zeros(3), p1)
            parts.append(Part(f"seg{k}", "cylinder", k, T, (r, float(length)), "body"))
    parts += gripper(robot, r)
    return Shapes(parts, link_names=["base"] + list(robot.names) + ["gripper"])


# ------------------------------------------------------------------ the IRB-6
#: Link names of the IRB-6 frames (docs/scene.md), and of its parallelogram parts.
IRB6_LINKS = ["base", "column", "lower arm", "upper arm", "wrist", "flange", "gripper"]
IRB6_LINKAGE = {"lever": "upper arm", "crank": "crank", "rod": "parallel rod"}


def irb6_linkage_dims(robot) -> tuple[float, float]:
    """Lever length behind the elbow and the sideways offset of the rod (m)."""
    return 0.18, 2.3 * link_radius(robot)


class IRB6Shapes(Shapes):
    """The IRB-6's shapes (:func:`irb6_shapes`), with the parallelogram's poses."""

    def __init__(self, robot, **kwargs):
        super().__init__(**kwargs)
        self._robot = robot

    def linkage_poses(self, frames: np.ndarray) -> dict[str, np.ndarray]:
        """World poses of the IRB-6 parallelogram parts for a batch of frames.

        With S, E, W the shoulder, elbow and wrist centres, ``u = (W − E)/|W − E|`` the
        upper-arm direction and ``s`` the shoulder axis (offset ``w`` sideways): the
        lever runs from ``E`` to ``E − c·u``, the crank from ``S`` to ``S − c·u`` and the
        rod from ``S − c·u`` to ``E − c·u`` — a parallelogram, so the rod stays parallel
        to the lower arm and the crank to the upper arm.

        Parameters
        ----------
        frames : ndarray, shape (N, n+2, 4, 4)

        Returns
        -------
        dict of name -> ndarray, shape (N, 4, 4)
        """
        robot = self._robot
        c, w = irb6_linkage_dims(robot)
        S = frames[:, joint_frame_index(robot, 1), :3, 3]
        E = frames[:, joint_frame_index(robot, 2), :3, 3]
        W = frames[:, joint_frame_index(robot, 3), :3, 3]
        side = frames[:, joint_frame_index(robot, 1), :3, 2] * w
        u = (W - E) / np.linalg.norm(W - E, axis=-1, keepdims=True)
        Es, Ss = E + side, S + side
        return {"lever": segment_pose(Es, Es - c * u)[0],
                "crank": segment_pose(Ss, Ss - c * u)[0],
                "rod": segment_pose(Ss - c * u, Es - c * u)[0]}


def irb6_shapes(robot) -> IRB6Shapes:
    """The IRB-6's shapes: pedestal and column foot, joint housings, the column (a fat
    cylinder from the floor to the shoulder), the arms as boxes, the axis-2/3 motors beside
    the column, the gripper, and the parallelogram (lever behind the elbow, crank at the
    shoulder, rod between them).

    In the standard DH convention the collision model carries the parallelogram on two
    follower joints: a crank on the shoulder axis (offset sideways) turning with the upper
    arm (``q2 + q3``) and the rod at its end, turned back by ``−q3`` so that it stays
    parallel to the lower arm; the lever rides on the upper arm (joint 3).
    """
    from .dynamics import link_fixed_transforms

    r = link_radius(robot)
    n = robot.n
    standard = robot.convention == "standard"
    parts = [Part("pedestal", "box", 0, place(z=0.05), (0.62, 0.62, 0.10), "dark"),
             Part("column_foot", "cylinder", 0, place(z=0.14), (0.24, 0.08), "dark")]
    parts += joint_housings(robot, r)
    for s, (k, p0, p1) in enumerate(link_segments(robot)):
        T, length = segment_pose(p0, p1)
        if s == 0:  # the column: a fat cylinder from the floor to the shoulder
            parts.append(Part(f"seg{s}", "cylinder", k, T, (2.2 * r, float(length)), "body"))
        elif k >= 2:  # the arms: boxes of rectangular section
            parts.append(Part(f"seg{s}", "box", k, T, (1.8 * r, 1.5 * r, float(length)), "body"))
        else:
            parts.append(Part(f"seg{s}", "cylinder", k, T, (r, float(length)), "body"))
    if standard:
        # motor housings on frame 1 (standard DH: on the shoulder axis, turning with the
        # waist only; its y axis points up)
        parts += [Part("motor2", "cylinder", 1, place(y=-0.30, z=-1.6 * r), (0.07, 0.22), "dark"),
                  Part("motor3", "cylinder", 1, place(y=-0.30, z=1.6 * r), (0.07, 0.22), "dark")]
    parts += gripper(robot, r)
    c, w = irb6_linkage_dims(robot)
    l2 = float(robot.lengths[1])
    linkage = [Part("lever", "box", -1, np.eye(4), (1.2 * r, 1.2 * r, c), "body"),
               Part("crank", "box", -1, np.eye(4), (1.2 * r, 1.2 * r, c), "body"),
               Part("rod", "cylinder", -1, np.eye(4), (0.45 * r, l2), "body")]
    followers, joint_of = [], {}
    if standard:
        body = link_fixed_transforms(robot.dh, robot.convention)[1]
        side = body[0].copy()           # the shoulder axis, offset sideways by w
        side[:3, 3] += side[:3, 2] * w
        tip = np.eye(4)
        tip[0, 3] = -c
        eye = np.eye(n)
        followers = [Follower("crank", 1, side, eye[1] + eye[2]),
                     Follower("rod", n + 1, tip, -eye[2])]
        joint_of = {"lever": 3, "crank": n + 1, "rod": n + 2}
    return IRB6Shapes(robot, parts=parts, linkage=linkage,
                      link_names=IRB6_LINKS if standard else dh_link_names(robot),
                      linkage_links=IRB6_LINKAGE, followers=followers, linkage_joint=joint_of)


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
