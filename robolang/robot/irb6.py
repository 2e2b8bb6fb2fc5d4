"""The ABB IRB-6: geometry, ABB ↔ DH angles, limits, closed-form inverse kinematics.

Five revolute joints (waist, shoulder/lower arm, elbow/upper arm, wrist bend,
wrist roll). Standard DH table (docs/irb6.md)::

    i   α_i    a_i   d_i   θ_i
    1   90°    0     l1    q1
    2   0      l2    0     q2
    3   0      l3    0     q3
    4   −90°   0     0     q4
    5   0      0     0     q5

with l1 = 0.700 m (base to shoulder), l2 = 0.450 m (lower arm), l3 = 0.670 m
(upper arm) and the flange 0.095 m past the wrist centre along z5 (Kosicki
2018; docs/irb6.md). The flange offset and any gripper are the tool transform
``Tr(dx, dy, 0.095 + tcp)·Rz(tool_roll)``; ``dx, dy`` (``tcp_xy``) put the tool centre point
off the tool axis (docs/irb6.md, "A tool centre point off the tool axis").

**ABB angles** are absolute (the parallelogram linkage drives the upper arm and
the wrist relative to the world, not to the previous link)::

    q1 = a1                       a1: waist
    q2 = 90° − a2                 a2: lower-arm tilt from vertical, forward +
    q3 = a2 − 90° − a3            a3: upper arm below horizontal, down +
    q4 = a3 + a4 − 90°            a4: tool (approach axis) elevation, up +
    q5 = a5                       a5: wrist roll

so that ``q2 + q3 = −a3`` and ``q2 + q3 + q4 = a4 − 90°``. The thesis writes
``q3 = 270° − (a3 − a2)`` (the same up to 360°) and ``q4 = a4 − a3``, which
would make its own t4 ≈ 6° point the tool nearly straight up or down; with the
thesis' targets (tool nearly horizontal, reach otherwise exceeded) the map
above is the one that fits — see docs/irb6.md.

A robolang target ``x y z t4 t5`` is the **tool centre point** (by default the
flange centre) in the base frame, with the tool's elevation ``t4 = a4`` and the
roll ``t5 = a5``.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError, ModelError, UnreachableError
from ._arrays import batch_pose_rows, batch_vectors, unbatch
from .dh import rotx, rotz, transl
from .pose import TargetForm
from .robot import LimitCoordinates, Robot

L1, L2, L3 = 0.700, 0.450, 0.670
FLANGE = 0.095

NAMES = ("waist", "shoulder", "elbow", "wrist bend", "wrist roll")

#: Joint limits in ABB angles (degrees), see docs/irb6.md for sources.
QLIM_ABB_DEG = np.array([[-172.5, -40.0, -40.0, -90.0, -180.0],
                         [172.5, 40.0, 40.0, 90.0, 180.0]])
#: Joint speed (°/s), acceleration (°/s²) and torque (N·m) limits — assumptions.
QD_MAX_DEG = np.array([95.0, 100.0, 100.0, 115.0, 195.0])
QDD_MAX_DEG = np.array([400.0, 600.0, 600.0, 600.0, 800.0])
TAU_MAX = np.array([250.0, 500.0, 300.0, 60.0, 30.0])

_H = np.pi / 2


def abb_to_dh(q_abb) -> np.ndarray:
    """ABB joint angles → DH joint angles (rad), shape ``(..., 5)``."""
    a = np.asarray(q_abb, dtype=float)
    _check_last(a)
    q = np.empty_like(a)
    q[..., 0] = a[..., 0]
    q[..., 1] = _H - a[..., 1]
    q[..., 2] = a[..., 1] - _H - a[..., 2]
    q[..., 3] = a[..., 2] + a[..., 3] - _H
    q[..., 4] = a[..., 4]
    return q


def dh_to_abb(q) -> np.ndarray:
    """DH joint angles → ABB joint angles (rad), shape ``(..., 5)``; inverse of :func:`abb_to_dh`."""
    q = np.asarray(q, dtype=float)
    _check_last(q)
    a = np.empty_like(q)
    a[..., 0] = q[..., 0]
    a[..., 1] = _H - q[..., 1]
    a[..., 2] = -(q[..., 1] + q[..., 2])
    a[..., 3] = q[..., 1] + q[..., 2] + q[..., 3] + _H
    a[..., 4] = q[..., 4]
    return a


def _check_last(a: np.ndarray) -> None:
    if a.ndim == 0 or a.shape[-1] != 5:
        raise InputError(f"IRB-6 joint angles must have 5 values in the last axis, got shape {a.shape}")


def dh_table(l1=L1, l2=L2, l3=L3, convention="standard") -> np.ndarray:
    """The IRB-6's DH table ``(5, 4)`` with columns ``α a θ d``.

    The modified (Craig) table places frame i on joint i::

        i  α_{i-1}  a_{i-1}  d_i  θ_i
        1  0        0        l1   q1
        2  90°      0        0    q2
        3  0        l2       0    q3
        4  0        l3       0    q4
        5  −90°     0        0    q5
    """
    if convention == "standard":
        return np.array([[_H, 0.0, 0.0, l1], [0.0, l2, 0.0, 0.0], [0.0, l3, 0.0, 0.0],
                         [-_H, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]])
    return np.array([[0.0, 0.0, 0.0, l1], [_H, 0.0, 0.0, 0.0], [0.0, l2, 0.0, 0.0],
                     [0.0, l3, 0.0, 0.0], [-_H, 0.0, 0.0, 0.0]])


def _default_dynamics() -> np.ndarray:
    from .irb6_dynamics import irb6_dynamics
    return irb6_dynamics()


class IRB6(Robot):
    """The ABB IRB-6 with closed-form inverse kinematics.

    Parameters
    ----------
    tcp : float
        Distance of the tool centre point beyond the flange along the approach
        axis (m); 0 (the default) makes the TCP the flange centre.
    tcp_xy : (dx, dy)
        Offset of the tool centre point from the tool axis, along x5 and y5 of the wrist
        (m); (0, 0) by default. The TCP then lies ``p⊥ = dx·sin q5 + dy·cos q5`` from the
        arm's vertical plane (docs/irb6.md).
    tool_roll : float
        Rotation of the tool about the approach axis (rad).
    lengths : (l1, l2, l3)
        Base-to-shoulder height, lower and upper arm lengths (m).
    convention : "standard" or "modified"
        Which DH table to build from; both give the same tool poses.
    dynamics : array_like, shape (5, 15), optional
        Link dynamics in the DH link frames (default, standard convention:
        :func:`robolang.robot.irb6_dynamics.irb6_dynamics`; modified: massless,
        a kinematic model).
    """

    kind = "irb6"
    ik_closed_form = True
    #: The limits are on the ABB angles (see :meth:`limit_coords`), not the DH joint values.
    qlim_on_joints = False
    #: The IRB-6's target: TCP position and the ABB wrist angles (docs/irb6.md).
    target_form = TargetForm(("x", "y", "z", "t4", "t5"), ("m", "m", "m", "rad", "rad"))
    #: t4 and t5 are the ABB angles of the wrist bend and roll: within those joints' limits
    #: (a pose would wrap t5 modulo 360°; docs/control.md).
    target_joint_limits = ((3, 3), (4, 4))
    #: Singularity margins of the check (docs/motion.md): the wrist centre 50 mm from the
    #: shoulder (base) axis, the elbow 5° from stretched.
    singular_margin = {"shoulder axis": 0.05, "elbow": math.radians(5.0)}
    #: Servo bandwidths (Hz): arm joints, wrist joints (docs/control.md).
    servo_bandwidth_hz = np.array([15.0, 15.0, 15.0, 20.0, 20.0])
    label = "IRB-6"
    #: Short names of the language's joint angles and of the model's joint values in
    #: listings (``robolang target``): ABB angles, DH angles.
    limit_coords_label, joint_values_label = "ABB", "DH"

    def __init__(self, *, tcp=0.0, tool_roll=0.0, lengths=(L1, L2, L3), convention="standard",
                 dynamics=None, qlim=None, qd_max=None, qdd_max=None, tau_max=None, name="irb6",
                 tcp_xy=(0.0, 0.0)):
        self.lengths = tuple(float(v) for v in lengths)
        if any(v <= 0 for v in self.lengths):
            raise ModelError("IRB-6 link lengths must be positive")
        self.tcp = float(tcp)
        self.tool_roll = float(tool_roll)
        self.tool_length = FLANGE + self.tcp
        self.tcp_xy = (float(tcp_xy[0]), float(tcp_xy[1]))
        if not all(np.isfinite(self.tcp_xy)):
            raise ModelError("IRB-6 tcp_xy must be finite")
        if self.tcp_xy == (0.0, 0.0):
            tool = transl(z=self.tool_length) @ rotz(self.tool_roll)
        else:
            tool = transl(*self.tcp_xy, self.tool_length) @ rotz(self.tool_roll)
        if dynamics is None:  # the fitted link data are given in the standard DH frames
            dynamics = _default_dynamics() if convention == "standard" else np.zeros((5, 15))
        if qlim is None:
            qlim = np.deg2rad(QLIM_ABB_DEG)
        dh = dh_table(*self.lengths, convention=convention)
        super().__init__(dh, name=name, convention=convention, dynamics=dynamics, qlim=qlim,
                         qd_max=np.deg2rad(QD_MAX_DEG) if qd_max is None else qd_max,
                         qdd_max=np.deg2rad(QDD_MAX_DEG) if qdd_max is None else qdd_max,
                         tau_max=TAU_MAX if tau_max is None else tau_max,
                         tool=tool, names=NAMES)

    # ---------------------------------------------------------------- description
    @property
    def limit_coordinates(self) -> LimitCoordinates:
        return LimitCoordinates(tuple(f"{n} (ABB)" for n in NAMES), ("rad",) * 5)

    def limit_coords(self, q) -> np.ndarray:
        """DH angles → ABB angles, the coordinates of :attr:`qlim`."""
        return dh_to_abb(q)

    def from_limit_coords(self, L) -> np.ndarray:
        """ABB angles → DH angles: the language's joint angles (JANG, JHERE) are ABB's."""
        return abb_to_dh(L)

    def target_pose(self, v) -> np.ndarray:
        """Pose ``(4, 4)`` of a target ``x y z t4 t5`` (m, ABB rad): :meth:`target_to_pose`."""
        v = np.asarray(v, dtype=float)
        return self.target_to_pose(v[:3], v[3], v[4])

    def target_of(self, q) -> np.ndarray:
        """The target ``x y z t4 t5`` ``(5,)`` (m, ABB rad) of DH angles ``q (5,)``."""
        a = dh_to_abb(q)
        return np.concatenate([self.fkine(q)[:3, 3], a[3:5]])

    def with_tool(self, d) -> "IRB6":
        """The IRB-6 with its tool centre point moved by ``d = (dx, dy, dz)`` m in the flange
        frame (TOOL dx dy dz): dx, dy along the wrist's x and y axes, dz along the tool axis.

        A TCP off the tool axis lies off the arm's vertical plane; the closed-form IK turns
        the waist to make up for it (docs/irb6.md, "A tool centre point off the tool axis").
        dz is more than −95 mm (the flange) and at most 1000 mm, the TCP at most 1000 mm
        from the tool axis.
        """
        from .dh import rotz, transl
        d = np.asarray(d, dtype=float).reshape(3)
        mm = d * 1000.0
        off = math.hypot(mm[0], mm[1])
        if off > 1000.0:
            shown = next(f"{off:.{k}g}" for k in range(6, 18) if f"{off:.{k}g}" != "1000")
            raise InputError(f"TOOL: the tool centre point may lie at most 1000 mm from the "
                             f"tool axis, got dx {mm[0]:g}, dy {mm[1]:g} ({shown} mm)")
        if not -FLANGE < d[2] <= 1.0:
            raise InputError(f"TOOL: dz must be more than {-FLANGE * 1000:g} mm and at most "
                             f"1000 mm, got {mm[2]:g}")
        meta, arrays = self.to_arrays()
        meta = dict(meta, tcp=float(self.tcp + d[2]))
        arrays = dict(arrays)
        xy = [float(a + b) for a, b in zip(self.tcp_xy, d[:2])]
        if xy == [0.0, 0.0]:
            arrays["tool"] = transl(z=FLANGE + meta["tcp"]) @ rotz(self.tool_roll)
        else:           # the TCP off the tool axis: the tool's x, y translation
            arrays["tool"] = transl(*xy, FLANGE + meta["tcp"]) @ rotz(self.tool_roll)
        return type(self).from_arrays(meta, arrays)

    def dh_bounds(self) -> np.ndarray:
        """Interval bounds ``(2, 5)`` on the DH angles over the ABB limit box.

        The ABB → DH map is affine, so the extremes are at corners of the box.
        """
        corners = np.array(np.meshgrid(*self.qlim.T, indexing="ij")).reshape(5, -1).T
        q = abb_to_dh(corners)
        return np.array([q.min(axis=0), q.max(axis=0)])

    def limit_rates(self, qd) -> np.ndarray:
        """DH joint rates → ABB angle rates (the linear part of :func:`dh_to_abb`).

        The speed and acceleration limits are the ABB axes' (motor) limits.
        """
        qd = np.asarray(qd, dtype=float)
        return dh_to_abb(qd) - dh_to_abb(np.zeros(5))

    def to_arrays(self):
        meta, arrays = super().to_arrays()
        meta.update(tcp=self.tcp, tool_roll=self.tool_roll)
        return meta, arrays

    @classmethod
    def from_arrays(cls, meta: dict, arrays: dict) -> "IRB6":
        """Rebuild from :meth:`to_arrays`; the DH table must have the IRB-6's structure."""
        dyn = np.asarray(arrays["dyn"], dtype=float)
        conv = meta.get("convention", "standard")
        if dyn.shape != (5, 20):
            raise ModelError(f"an IRB-6 has a (5, 20) robot matrix, got {dyn.shape}")
        if conv == "standard":
            lengths = (dyn[0, 3], dyn[1, 1], dyn[2, 1])
        else:
            lengths = (dyn[0, 3], dyn[2, 1], dyn[3, 1])
        if not np.allclose(dyn[:, :5], np.column_stack(
                [dh_table(*lengths, convention=conv), np.zeros(5)]), atol=1e-12):
            raise ModelError("robot matrix does not have the IRB-6's kinematic structure")
        tool = np.asarray(arrays["tool"], dtype=float)
        if tool.shape != (4, 4) or not np.all(np.isfinite(tool)):
            raise ModelError("IRB-6 tool must be a finite 4x4 transform")
        # the TCP's offset from the tool axis travels as the tool's x, y translation
        robot = cls(tcp=float(meta.get("tcp", 0.0)), tool_roll=float(meta.get("tool_roll", 0.0)),
                    lengths=lengths, convention=conv, dynamics=dyn[:, 5:],
                    qlim=arrays["qlim"], qd_max=arrays["qd_max"], qdd_max=arrays["qdd_max"],
                    tau_max=arrays["tau_max"], name=meta.get("name", "irb6"),
                    tcp_xy=(float(tool[0, 3]), float(tool[1, 3])))
        if not np.allclose(robot.tool, tool, atol=1e-12):
            raise ModelError("IRB-6 tool must be Tr(dx, dy, d)·Rz(φ) as given by tcp and "
                             "tool_roll")
        return robot

    def shapes(self):
        """Column, arms, motors, parallelogram and gripper
        (:func:`robolang.robot.shapes.irb6_shapes`)."""
        from .shapes import irb6_shapes
        return irb6_shapes(self)

    def home(self) -> np.ndarray:
        """Home (synchronisation) position: all ABB angles zero, as DH angles ``(5,)``.

        Lower arm vertical, upper arm and tool horizontal.
        """
        return abb_to_dh(np.zeros(5))

    # ---------------------------------------------------------------- targets
    def target_to_pose(self, p, t4, t5) -> np.ndarray:
        """Pose of a robolang target: TCP position ``p (..., 3)`` (m), ABB ``t4 t5`` (rad).

        The tool lies in the arm's vertical plane, elevated by ``t4`` above the
        horizontal, rolled by ``t5``. With the TCP on the tool axis that plane passes
        through the base axis and ``p``; a TCP off the axis (``tcp_xy``) lies
        ``p⊥ = dx·sin t5 + dy·cos t5`` from the plane, whose angle is then
        ``atan2(y, x) − asin(p⊥/√(x² + y²))`` (docs/irb6.md).
        Returns ``(..., 4, 4)``.

        Raises
        ------
        UnreachableError
            The target is closer to the base axis than ``|p⊥|``: no arm plane puts it there.
        """
        p = np.asarray(p, dtype=float)
        t4, t5 = np.asarray(t4, dtype=float), np.asarray(t5, dtype=float)
        if p.shape[-1:] != (3,):
            raise InputError(f"target position must have 3 values, got shape {p.shape}")
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(t4)) and np.all(np.isfinite(t5))):
            raise InputError("target contains a non-finite value")
        q1 = np.arctan2(p[..., 1], p[..., 0])
        if self.tcp_xy != (0.0, 0.0):
            q1 = q1 - self._plane_offset_angle(p, t5)
        T = rotz(q1) @ rotx(_H) @ rotz(t4 - _H) @ rotx(-_H) @ rotz(t5) @ rotz(self.tool_roll)
        T[..., :3, 3] = p
        return T

    def _plane_offset_angle(self, p, t5) -> np.ndarray:
        """``asin(p⊥/r)``: how far the arm plane turns back from the target's azimuth for
        a TCP ``p⊥ = dx·sin t5 + dy·cos t5`` off the plane, ``r = √(x² + y²)``."""
        dx, dy = self.tcp_xy
        perp = dx * np.sin(t5) + dy * np.cos(t5)
        r = np.hypot(p[..., 0], p[..., 1])
        bad = np.abs(perp) > r
        if np.any(bad):
            i = np.unravel_index(int(np.argmax(bad)), np.shape(bad)) if np.ndim(bad) else ()
            ri = float(np.asarray(r)[i]) if np.ndim(r) else float(r)
            pi_ = float(np.broadcast_to(perp, np.shape(bad))[i]) if np.ndim(bad) else float(perp)
            raise UnreachableError(
                f"the target is {ri * 1000:.1f} mm from the base axis, closer than its tool "
                f"centre point's offset from the arm plane ({abs(pi_) * 1000:.1f} mm, "
                f"dx·sin t5 + dy·cos t5): no waist angle puts the TCP there")
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.arcsin(np.where(r > 0, perp / np.where(r > 0, r, 1.0), 0.0))

    def pose_to_target(self, T, q0=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Inverse of :meth:`target_to_pose`: ``(p (..., 3), t4, t5)``; poses are projected into the arm plane."""
        q = self.ikine(T, q0)
        a = dh_to_abb(q)
        Tb = np.asarray(T, dtype=float)
        return Tb[..., :3, 3].copy(), a[..., 3], a[..., 4]

    # ---------------------------------------------------------------- kinematics
    def singularity_margins(self, q) -> dict[str, np.ndarray]:
        """Distances from the IRB-6's singular configurations, each ``()`` or ``(N,)``.

        ``"shoulder axis"``: distance of the wrist centre from axis 1 (m) — at 0
        the waist angle is undefined. ``"elbow"``: angle of the elbow from the
        stretched or folded arm (rad) — at 0 the wrist centre cannot move radially.
        """
        qb, single = batch_vectors(q, 5)
        l1, l2, l3 = self.lengths
        q2, q3 = qb[:, 1], qb[:, 2]
        r = l2 * np.cos(q2) + l3 * np.cos(q2 + q3)
        elbow = np.abs(np.arcsin(np.clip(np.abs(np.sin(q3)), 0.0, 1.0)))
        out = {"shoulder axis": np.abs(r), "elbow": elbow}
        return {k: (v[0] if single else v) for k, v in out.items()}

    @property
    def ik_per_pose(self) -> bool:
        """Every pose is solved on its own (then made continuous along the batch by
        :meth:`ik_unwrap`) when the TCP is on the tool axis; off it the arm plane is
        iterated over the whole batch at once (:meth:`_off_axis_plane`)."""
        return self.tcp_xy == (0.0, 0.0)

    @staticmethod
    def ik_unwrap(q0, q) -> np.ndarray:
        """The continuity step of :meth:`ikine`: ``[q0; q]`` unwrapped along the batch
        (``np.unwrap``, axis 0) when a step between neighbouring rows reaches π; unchanged
        otherwise (so a caller that found no such step may skip it).

        Parameters
        ----------
        q0 : (5,) array
        q : (N, 5) array
            Solutions of ``ikine(T, q0, continuous=False)``.

        Returns
        -------
        (N, 5) array
        """
        return _unwrap_path(np.concatenate([np.asarray(q0, dtype=np.float64)
                                            .reshape(1, -1), q]))[1:]

    def ikine(self, T, q0=None, *, continuous=True, **_ignored) -> np.ndarray:
        """Closed-form inverse kinematics (after Craig), elbow up, vectorised.

        The requested orientation is first rotated into the arm's vertical
        plane (a 5-axis arm cannot leave it): with the plane normal
        ``M = (−p_y, p_x, 0)/r`` the approach ``Z`` becomes its projection
        ``Z'`` and ``Y`` is turned by the same rotation (Rodrigues),
        ``X' = Y' × Z'``. Then ``W = p − d·Z'``, ``q1 = atan2(W_y, W_x)``, the planar
        two-link solution from the shoulder: ``D = (r² + (W_z − l1)² − l2² − l3²)/(2·l2·l3)``,
        ``q3 = −acos D``, ``q2 = atan2(W_z − l1, r) − atan2(l3·sin q3, l2 + l3·cos q3)``,
        ``q2+q3+q4 = β − 90°`` (β the approach elevation) and q5 from the
        remaining rotation about z5. Solutions are continuous with ``q0`` and
        along a batch (no 2π jumps).

        Parameters
        ----------
        T : array_like, shape (4, 4) or (N, 4, 4)
            TCP poses in the base frame.
        q0 : array_like, shape (5,), optional
            Previous solution (default: home); picks the representative of the
            angles and q1 when the wrist is on the base axis.
        continuous : bool
            False: each pose's solution alone (angles in (−π, π], q1 from ``q0`` on the
            base axis), without the continuity step :meth:`ik_unwrap` (for a TCP on the
            tool axis, :attr:`ik_per_pose`, ``ikine(T, q0)`` is
            ``ik_unwrap(q0, ikine(T, q0, continuous=False))``).

        Returns
        -------
        q : ndarray, shape (5,) or (N, 5)

        Raises
        ------
        UnreachableError
            When the wrist centre is beyond the arm's reach or the tool axis is
            perpendicular to the arm plane.
        """
        Tb, E, single = batch_pose_rows(T)
        q0 = self.home() if q0 is None else batch_vectors(q0, 5, "q0")[0][0]
        N = Tb.shape[0]
        # every quantity below is a contiguous (N,) row per vector component
        # (docs/performance.md, "Trajectory engine": per-entry formulas, no batched 3×3
        # products, no trig of angles whose sine and cosine are already known)
        if self.tcp_xy != (0.0, 0.0):
            q1, er, Zp, Rp, W = self._off_axis_plane(Tb[:, :3, 3], Tb[:, :3, :3],
                                                    Tb[:, :3, 2], q0, N, single)
            c1, s1 = er[:, 0], er[:, 1]
            zpx, zpy, zpz = Zp[:, 0], Zp[:, 1], Zp[:, 2]
            wx, wy, wz = W[:, 0], W[:, 1], W[:, 2]
            # first column of the wrist frame R5 = Rp·Rz(−tool_roll)
            cr, sr = math.cos(-self.tool_roll), math.sin(-self.tool_roll)
            X5 = Rp[:, :, 0] * cr + Rp[:, :, 1] * sr
            x5x, x5y, x5z = X5[:, 0], X5[:, 1], X5[:, 2]
        else:
            q1, c1, s1, zpx, zpy, zpz, (x5x, x5y, x5z) = self._arm_plane(E, q0, N, single)
            d = self.tool_length                     # W = p − d·Z'
            wx, wy, wz = E[0, 3] - d * zpx, E[1, 3] - d * zpy, E[2, 3] - d * zpz
        return self._planar(q0, q1, c1, s1, zpx, zpy, zpz, wx, wy, wz, x5x, x5y, x5z,
                            N, single, continuous)

    def _arm_plane(self, E, q0, N, single):
        """The arm plane of a TCP on the tool axis and the orientation projected into it.

        ``q1 = atan2(p_y, p_x)`` (``q0``'s waist angle on the base axis), the plane's radial
        unit vector ``er = (cos q1, sin q1, 0) = (p_x, p_y, 0)/r``, its normal
        ``M = (−sin q1, cos q1, 0)``; the approach ``Z`` projected into the plane,
        ``Z' = (Z − (Z·M)·M)/|…|``, and the first column of the wrist frame ``R5``: the first
        column v of ``R·Rz(−tool_roll)`` turned with the approach by the smallest rotation
        taking ``Z`` to ``Z'`` (Rodrigues: ``v + k × v + f·k × (k × v)``, ``k = Z × Z'``,
        ``f = (1 − Z·Z')/|k|²``).

        Parameters
        ----------
        E : (3, 4, N) array
            The poses' top rows entry by entry (:func:`batch_pose_rows`).

        Returns
        -------
        q1, cos q1, sin q1, Z'x, Z'y, Z'z : (N,) arrays
        x5 : three (N,) arrays
        """
        px, py = E[0, 3], E[1, 3]
        Zx, Zy, Zz = E[0, 2], E[1, 2], E[2, 2]
        r_p = np.sqrt(px * px + py * py)
        on_axis = r_p < 1e-9
        q1 = np.arctan2(py, px)
        with np.errstate(invalid="ignore", divide="ignore"):
            c1 = px / r_p
            s1 = py / r_p
        if on_axis.any():
            q1[on_axis] = q0[0]
            c1[on_axis] = math.cos(q0[0])
            s1[on_axis] = math.sin(q0[0])
        zm = Zy * c1 - Zx * s1                      # Z·M
        zpx = Zx + zm * s1
        zpy = Zy - zm * c1
        nz = np.sqrt(zpx * zpx + zpy * zpy + Zz * Zz)
        if not nz.min(initial=np.inf) >= 1e-9:
            i = int(np.argmax(~(nz >= 1e-9)))
            raise UnreachableError(_where(i, N, single) + " has its tool axis perpendicular "
                                   "to the arm plane; a 5-axis IRB-6 cannot point it there",
                                   index=None if single else i)
        zpx /= nz
        zpy /= nz
        zpz = Zz / nz
        # k = Z × Z', c = Z·Z'
        kx = Zy * zpz - Zz * zpy
        ky = Zz * zpx - Zx * zpz
        kz = Zx * zpy - Zy * zpx
        c = Zx * zpx + Zy * zpy + Zz * zpz
        s2 = kx * kx + ky * ky + kz * kz
        with np.errstate(invalid="ignore", divide="ignore"):
            f = np.where(s2 > 1e-30, (1.0 - c) / s2, 0.5)
        if self.tool_roll == 0.0:
            vx, vy, vz = E[0, 0], E[1, 0], E[2, 0]
        else:
            cr, sr = math.cos(-self.tool_roll), math.sin(-self.tool_roll)
            vx, vy, vz = (E[0, 0] * cr + E[0, 1] * sr, E[1, 0] * cr + E[1, 1] * sr,
                          E[2, 0] * cr + E[2, 1] * sr)
        ux = ky * vz - kz * vy                      # k × v
        uy = kz * vx - kx * vz
        uz = kx * vy - ky * vx
        wx = ky * uz - kz * uy                      # k × (k × v)
        wy = kz * ux - kx * uz
        wz = kx * uy - ky * ux
        x5 = (vx + ux + wx * f, vy + uy + wy * f, vz + uz + wz * f)
        return q1, c1, s1, zpx, zpy, zpz, x5

    def _planar(self, q0, q1, c1, s1, zpx, zpy, zpz, wx, wy, wz, x5x, x5y, x5z, N, single,
                continuous=True):
        """Joints 2–5 from the arm plane (``er = (c1, s1, 0)``), the projected approach Z',
        the wrist centre W and the wrist frame's first column x5 (all ``(N,)`` rows), and
        the solutions made continuous with ``q0`` and along the batch.

        ``q2 + q3 + q4 = β − 90°`` makes the frame of joint 4 ``R04 = Rz(q1)·Ry(90° − β)``,
        whose first two columns are ``(sin β·er + cos β·(−ez))`` — with ``(cos β, sin β) =
        (Z'·er, Z'z)``, Z' a unit vector in the plane — and ``M``; q5 is the angle of x5
        in those two.
        """
        l1, l2, l3 = self.lengths
        r = wx * c1 + wy * s1
        h = wz - l1
        with np.errstate(over="ignore", invalid="ignore"):  # huge targets: D is inf, refused
            D = (r ** 2 + h ** 2 - l2 ** 2 - l3 ** 2) / (2 * l2 * l3)
        bad = ~(np.abs(D) <= 1 + 1e-12)
        if np.any(bad):
            i = int(np.argmax(bad))
            dist = np.hypot(r[i], h[i])
            lim = l2 + l3 if not D[i] < 0 else abs(l3 - l2)
            side = "beyond the arm's reach" if not D[i] < 0 else "too close to the shoulder"
            shown = f"{dist * 1000:.1f} mm" if dist < 1e6 else f"{dist * 1000:.3g} mm"
            raise UnreachableError(
                f"{_where(i, N, single)} is out of reach: the wrist centre is {shown} "
                f"from the shoulder axis, {side} ({lim * 1000:.1f} mm)",
                index=None if single else i)
        np.clip(D, -1.0, 1.0, out=D)
        path = np.empty((N + 1, 5))       # q0, then the solutions (made continuous below)
        path[0] = q0
        q = path[1:]
        q[:, 0] = q1
        q3 = q[:, 2]
        np.arccos(D, out=q3)
        np.negative(q3, out=q3)
        # sin q3 = −√((1 − D)(1 + D)) (no cancellation at D = ±1), cos q3 = D
        s3 = np.sqrt((1.0 - D) * (1.0 + D))
        q2 = np.arctan2(h, r) - np.arctan2(-l3 * s3, l2 + l3 * D)
        q[:, 1] = q2
        zr = zpx * c1 + zpy * s1                    # Z'·er = cos β, Z'z = sin β
        q[:, 3] = np.arctan2(zpz, zr) - _H - q2 - q[:, 2]
        # x5 in R04's first column (zpz·er − zr·ez) and second (M)
        xa = (x5x * c1 + x5y * s1) * zpz - x5z * zr
        ya = x5y * c1 - x5x * s1
        q[:, 4] = np.arctan2(ya, xa)
        if continuous:
            path = _unwrap_path(path)
        return unbatch(path[1:], single)

    def _project(self, q1, R, Z, N, single):
        """The arm plane at waist angle ``q1 (N,)``: its radial unit vector ``er (N, 3)``, the
        approach projected into it ``Zp (N, 3)`` and the frames rotated with it
        ``Rp (N, 3, 3)`` (Rodrigues, the smallest rotation taking Z to Zp)."""
        er = np.stack([np.cos(q1), np.sin(q1), np.zeros(N)], axis=1)
        M = np.stack([-np.sin(q1), np.cos(q1), np.zeros(N)], axis=1)
        # project the approach into the arm plane, rotate the frame with it
        Zp = Z - np.einsum("ij,ij->i", Z, M)[:, None] * M
        nz = np.linalg.norm(Zp, axis=1)
        if np.any(nz < 1e-9):
            i = int(np.argmax(nz < 1e-9))
            raise UnreachableError(_where(i, N, single) + " has its tool axis perpendicular "
                                   "to the arm plane; a 5-axis IRB-6 cannot point it there",
                                   index=None if single else i)
        Zp /= nz[:, None]
        return er, Zp, _rotate_onto(R, Z, Zp)

    def _off_axis_plane(self, p, R, Z, q0, N, single):
        """Waist angle, arm plane and wrist centre for a TCP off the tool axis.

        The wrist centre is ``W = p − R5·o`` with ``o = (dx, dy, 0.095 + tcp)`` the TCP in
        the wrist frame and ``R5 = R·Rz(−tool_roll)``; it lies in the arm plane, so
        ``q1 = atan2(W_y, W_x)``, turned by π when the TCP would then lie behind the base
        axis (the plane of :meth:`target_to_pose` has the TCP in front, as on the axis) —
        in closed form and exactly for every pose the arm can take (the approach is then
        in that plane). Another orientation is projected into
        the plane of ``q1`` (as for a TCP on the axis), which moves the wrist frame and
        with it W; the plane is then taken through the new W, until it moves less than
        :data:`_PLANE_TOL` rad, at most :data:`_PLANE_ITERATIONS` times (each step
        changes it by about ``|(dx, dy)|/r_W`` times the last, so this converges where the
        wrist centre is further from the base axis than the offset), keeping per pose the
        plane that moved least, so that the TCP stays on ``p`` (to that tolerance).
        """
        o = np.array([self.tcp_xy[0], self.tcp_xy[1], self.tool_length])
        unroll = rotz(-self.tool_roll)[:3, :3]
        def plane(W, fallback):
            a = np.arctan2(W[:, 1], W[:, 0])
            behind = p[:, 0] * np.cos(a) + p[:, 1] * np.sin(a) < 0.0
            a = np.where(behind, a + np.pi, a)
            return np.where(np.hypot(W[:, 0], W[:, 1]) < 1e-9, fallback, a)

        W = p - (R @ unroll) @ o
        on_axis = np.hypot(p[:, 0], p[:, 1]) < 1e-9
        q1 = plane(W, np.where(on_axis, q0[0], np.arctan2(p[:, 1], p[:, 0])))
        best = None                 # per pose, the plane whose re-projection moved it least
        for _ in range(_PLANE_ITERATIONS):
            er, Zp, Rp = self._project(q1, R, Z, N, single)
            W = p - (Rp @ unroll) @ o
            q1n = plane(W, q1)
            step = np.abs((q1n - q1 + np.pi) % (2.0 * np.pi) - np.pi)
            if best is None:
                best = [step, q1, er, Zp, Rp, W]
            else:
                take = step < best[0]
                best = [np.where(take, step, best[0]), np.where(take, q1, best[1])] + [
                    np.where(take.reshape((-1,) + (1,) * (v.ndim - 1)), v, b)
                    for v, b in zip((er, Zp, Rp, W), best[2:])]
            if float(np.max(best[0], initial=0.0)) <= _PLANE_TOL:
                break
            q1 = q1n
        return tuple(best[1:])


#: Most re-projections of an orientation outside the arm plane for a TCP off the tool axis.
_PLANE_ITERATIONS = 50
#: The arm plane of a TCP off the tool axis is taken as found when it moves less (rad).
_PLANE_TOL = 1e-12


def _unwrap_path(path: np.ndarray) -> np.ndarray:
    """Continuity along a batch ``(N+1, 5)`` that starts with q0: ``np.unwrap`` along
    axis 0, only where a step reaches π (the array itself otherwise)."""
    if not np.abs(np.diff(path, axis=0)).max(initial=0.0) < np.pi:
        path = np.unwrap(path, axis=0)
    return path


def _where(i: int, N: int, single: bool) -> str:
    return "the pose" if single else f"pose {i} of {N}"


def _rotate_onto(R: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotate frames ``R (N,3,3)`` by the smallest rotation taking unit ``a`` to unit ``b``.

    Rodrigues: ``R_ab = I + [k]× + [k]×²·(1 − c)/s²`` with ``k = a × b``, ``c = a·b``.
    """
    k = np.cross(a, b)
    c = np.einsum("ij,ij->i", a, b)
    K = np.zeros(R.shape)
    K[:, 0, 1], K[:, 0, 2] = -k[:, 2], k[:, 1]
    K[:, 1, 0], K[:, 1, 2] = k[:, 2], -k[:, 0]
    K[:, 2, 0], K[:, 2, 1] = -k[:, 1], k[:, 0]
    s2 = np.einsum("ij,ij->i", k, k)
    with np.errstate(invalid="ignore", divide="ignore"):
        f = np.where(s2 > 1e-30, (1.0 - c) / np.where(s2 > 1e-30, s2, 1.0), 0.5)
    Rab = np.eye(3) + K + (K @ K) * f[:, None, None]
    return Rab @ R


def irb6(**kwargs) -> IRB6:
    """The IRB-6 with the default (flange) tool; keyword arguments go to :class:`IRB6`."""
    return IRB6(**kwargs)


def target_to_pose(p, t4, t5, robot: IRB6 | None = None) -> np.ndarray:
    """Pose ``(..., 4, 4)`` of a robolang target (SI units, ABB radians); see :meth:`IRB6.target_to_pose`."""
    return (robot or _flange_robot()).target_to_pose(p, t4, t5)


def pose_to_target(T, robot: IRB6 | None = None, q0=None):
    """``(p, t4, t5)`` of a pose (SI units, ABB radians); see :meth:`IRB6.pose_to_target`."""
    return (robot or _flange_robot()).pose_to_target(T, q0)


def _flange_robot() -> IRB6:
    return IRB6(dynamics=np.zeros((5, 15)))
