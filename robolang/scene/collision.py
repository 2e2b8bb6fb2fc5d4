"""Collision models of robots and of a robot in a scene, on coal through Pinocchio.

A :class:`CollisionModel` is a kinematic :class:`pinocchio.Model` with a
:class:`pinocchio.GeometryModel` of the robot's collision shapes (the gripper
included), the name of the link each shape belongs to, the self-collision pairs
that are checked, and a linear map from the robot's joint vector to the model's
configuration (``q_model = q_map @ q + q_offset``), which carries joints that
follow others — the IRB-6's parallelogram. It is built from any Pinocchio model
with collision geometry (:func:`from_pinocchio`, e.g. a URDF's) or from a
robolang DH robot with the primitive shapes it is drawn with (``robot.shapes()``,
:func:`robot_collision_model`).

A :class:`World` is a collision model placed in a :class:`~robolang.scene.Scene`:
the scene's obstacles are geometry objects fixed to the base (Pinocchio's
universe joint), with one geometry model for robot–obstacle pairs (whose coal
requests carry the scene's clearance as their security margin) and one for the
robot's own pairs, so that one call of ``pin.computeDistances`` returns the
nearest pair of each kind. Rules (docs/scene.md):

* two shapes on the same joint, or on a joint and its parent, are never a
  self-collision pair (adjacent links), nor are shapes that touch in the
  reference configuration (the robot's home): those contacts are part of its
  design — the parallelogram's closed loop, a housing round a joint;
* the floor (``z ≤ 0``) is not checked against shapes that touch it in the
  reference configuration (what the robot stands on);
* the clearance applies between the robot and obstacles; links only must not touch.
"""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from ..errors import InputError, ModelError
from .model import FLOOR_NAME, Box, Cylinder, Scene, Sphere

__all__ = ["CollisionModel", "World", "from_pinocchio", "robot_collision_model",
           "bounding_radius"]

#: Distance (m) under which two shapes count as touching in the reference configuration.
REST_TOUCH = 1e-4


def bounding_radius(shape) -> float:
    """Radius (m) of a sphere about the shape's origin that holds the whole coal shape.

    Primitives exactly; anything else from its local axis-aligned bounding box.
    """
    if isinstance(shape, coal.Sphere):
        return float(shape.radius)
    if isinstance(shape, coal.Box):
        return float(np.linalg.norm(shape.halfSide))
    if isinstance(shape, (coal.Cylinder, coal.Capsule)):
        extra = shape.radius if isinstance(shape, coal.Capsule) else 0.0
        return float(np.hypot(shape.radius, shape.halfLength) + extra)
    shape.computeLocalAABB()
    box = shape.aabb_local
    return float(max(np.linalg.norm(box.min_), np.linalg.norm(box.max_)))


def _se3(T) -> pin.SE3:
    T = np.asarray(T, dtype=float)
    return pin.SE3(T[:3, :3].copy(), T[:3, 3].copy())


def _joint_kinds(model: pin.Model) -> np.ndarray:
    """1 for prismatic, 0 for revolute joints of the model (joint 1…), shape (nq,)."""
    kinds = []
    for j in range(1, model.njoints):
        jm = model.joints[j]
        if jm.nq != 1 or jm.nv != 1:
            raise ModelError(f"joint {model.names[j]!r} has {jm.nq} coordinates; the collision "
                             f"check handles one-coordinate (revolute or prismatic) joints")
        short = jm.shortname()
        if "Prismatic" in short or short.startswith("JointModelP"):
            kinds.append(1)
        elif "Revolute" in short or short.startswith("JointModelR"):
            kinds.append(0)
        else:
            raise ModelError(f"joint {model.names[j]!r} ({short}) is neither revolute nor "
                             f"prismatic")
    return np.array(kinds, dtype=int)


@dataclass(frozen=True, eq=False)
class CollisionModel:
    """A robot's collision shapes on a kinematic Pinocchio model.

    Attributes
    ----------
    model : pinocchio.Model
        Kinematics in the robot's base frame, ``nq`` one-coordinate joints.
    geometry : pinocchio.GeometryModel
        The robot's shapes (G of them), no collision pairs of its own.
    links : tuple of str, length G
        Name of the link each shape belongs to (what messages print).
    self_pairs : tuple of (int, int)
        Shape pairs checked for self-collision.
    floor_rest : frozenset of int
        Shapes resting on the floor (never checked against it).
    q_map : ndarray, shape (nq, n)
    q_offset : ndarray, shape (nq,)
        Model configuration ``q_map @ q + q_offset`` of the robot's joint vector ``q (n,)``.
    rate_weight : ndarray, shape (nq,)
        For a revolute joint, an upper bound (m) of the distance from its axis of any
        point of any shape it moves; 1 for a prismatic joint. A change ``Δ`` of the model
        configuration moves no point of the robot by more than ``rate_weight @ |Δ|``
        (docs/scene.md, the no-tunnelling bound).
    """

    model: pin.Model
    geometry: pin.GeometryModel
    links: tuple
    self_pairs: tuple
    floor_rest: frozenset
    q_map: np.ndarray
    q_offset: np.ndarray
    rate_weight: np.ndarray

    @property
    def n(self) -> int:
        """Length of the robot's joint vector."""
        return self.q_map.shape[1]

    def model_q(self, q) -> np.ndarray:
        """Model configurations ``(nq,)`` / ``(N, nq)`` of joint vectors ``(n,)`` / ``(N, n)``."""
        q = np.asarray(q, dtype=float)
        if q.shape[-1] != self.n:
            raise InputError(f"joint vectors have {self.n} values, got shape {q.shape}")
        return q @ self.q_map.T + self.q_offset

    def displacement_bound(self, q) -> np.ndarray:
        """Upper bound (m) of any robot point's travel between consecutive rows of ``q``.

        Parameters
        ----------
        q : ndarray, shape (m, n)

        Returns
        -------
        ndarray, shape (m − 1,)
            ``rate_weight @ |q_map @ (q[k+1] − q[k])|`` — for the straight joint-space
            segment between the two rows.
        """
        dq = np.diff(np.asarray(q, dtype=float), axis=0) @ self.q_map.T
        return np.abs(dq) @ self.rate_weight


def _rate_weights(model: pin.Model, geometry: pin.GeometryModel) -> np.ndarray:
    """``rate_weight`` of :class:`CollisionModel` by the triangle inequality along the tree.

    For joint j and a shape on joint k in j's subtree, the distance of any point of the
    shape from j's origin is at most the sum of the joint-placement offsets on the path
    j → k (plus the strokes of prismatic joints on it), the offset of the shape's
    placement and its :func:`bounding_radius`.
    """
    kinds = _joint_kinds(model)
    nq = model.njoints - 1
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    offset = np.array([np.linalg.norm(model.jointPlacements[j].translation)
                       for j in range(model.njoints)])
    stroke = np.zeros(model.njoints)
    for j in range(1, model.njoints):
        if kinds[j - 1]:
            s = max(abs(lo[j - 1]), abs(hi[j - 1]))
            if not np.isfinite(s) or s > 1e3:
                raise ModelError(f"prismatic joint {model.names[j]!r} needs finite limits "
                                 f"for the collision check's bound")
            stroke[j] = s
    w = np.zeros(nq)
    for g in geometry.geometryObjects:
        reach = np.linalg.norm(g.placement.translation) + bounding_radius(g.geometry)
        k = g.parentJoint
        # walk from the shape's joint to the root, accumulating the offsets
        acc = reach
        j = k
        while j > 0:
            if kinds[j - 1] == 0:
                w[j - 1] = max(w[j - 1], acc)
            acc += stroke[j] + offset[j]
            j = model.parents[j]
    w[kinds == 1] = 1.0
    return w


def _touching(model, geometry, pairs, q_ref) -> set:
    """The pairs (i, j) of ``geometry`` whose shapes touch at configuration ``q_ref``."""
    if not pairs:
        return set()
    gm = geometry.copy()
    gm.removeAllCollisionPairs()
    for i, j in pairs:
        gm.addCollisionPair(pin.CollisionPair(i, j))
    gd = gm.createData()
    data = model.createData()
    pin.updateGeometryPlacements(model, data, gm, gd, q_ref)
    out = set()
    for p, (i, j) in enumerate(pairs):
        pin.computeDistance(gm, gd, p)
        if gd.distanceResults[p].min_distance < REST_TOUCH:
            out.add((i, j))
    return out


def from_pinocchio(model: pin.Model, geometry: pin.GeometryModel, *, links=None,
                   q_map=None, q_offset=None, q_ref=None) -> CollisionModel:
    """A collision model from any Pinocchio model and its collision geometry.

    Parameters
    ----------
    model : pinocchio.Model
        One-coordinate (revolute or prismatic) joints, in the robot's base frame.
    geometry : pinocchio.GeometryModel
        Collision shapes (e.g. from ``pin.buildModelsFromUrdf(..., COLLISION)``);
        its own collision pairs are ignored — the pairs follow the rules of the
        module docstring.
    links : sequence of str, optional
        Link name of each shape (default: the name of its parent joint's body,
        i.e. the Pinocchio joint name).
    q_map : ndarray, shape (nq, n), optional
    q_offset : ndarray, shape (nq,), optional
        Model configuration of a robot joint vector (default identity, zero).
    q_ref : ndarray, shape (n,), optional
        Reference configuration for the rest contacts (default: zeros, or
        Pinocchio's neutral configuration mapped back when the map is the identity).

    Returns
    -------
    CollisionModel

    Raises
    ------
    ModelError
        A joint with more than one coordinate or a prismatic joint without limits.
    """
    nq = model.nq
    if model.njoints - 1 != nq:
        raise ModelError("the collision check handles one-coordinate joints only")
    q_map = np.eye(nq) if q_map is None else np.asarray(q_map, dtype=float)
    q_offset = np.zeros(nq) if q_offset is None else np.asarray(q_offset, dtype=float)
    if q_map.shape[0] != nq or q_offset.shape != (nq,):
        raise ModelError(f"q_map must be ({nq}, n) and q_offset ({nq},)")
    n = q_map.shape[1]
    q_ref = np.zeros(n) if q_ref is None else np.asarray(q_ref, dtype=float)
    geometry = geometry.copy()
    geometry.removeAllCollisionPairs()
    G = geometry.ngeoms
    if links is None:
        links = tuple(model.names[g.parentJoint] for g in geometry.geometryObjects)
    links = tuple(str(x) for x in links)
    if len(links) != G:
        raise ModelError(f"{len(links)} link names for {G} shapes")
    parent = [g.parentJoint for g in geometry.geometryObjects]

    def adjacent(i, j):
        a, b = parent[i], parent[j]
        return a == b or model.parents[a] == b or model.parents[b] == a

    candidates = [(i, j) for i in range(G) for j in range(i + 1, G) if not adjacent(i, j)]
    qm = q_map @ q_ref + q_offset
    rest = _touching(model, geometry, candidates, qm)
    self_pairs = tuple(p for p in candidates if p not in rest)
    # shapes resting on the floor at the reference configuration
    floor = pin.GeometryObject(FLOOR_NAME, 0, pin.SE3.Identity(), _floor_shape())
    gm = geometry.copy()
    f = gm.addGeometryObject(floor)
    rest_floor = _touching(model, gm, [(i, f) for i in range(G)], qm)
    floor_rest = frozenset(i for i, _ in rest_floor)
    return CollisionModel(model, geometry, links, self_pairs, floor_rest, q_map, q_offset,
                          _rate_weights(model, geometry))


def _floor_shape():
    return coal.Halfspace(np.array([0.0, 0.0, 1.0]), 0.0)


# ---------------------------------------------------------------------- DH robots
def _coal_shape(part):
    if part.kind == "box":
        return coal.Box(*part.size)
    if part.kind == "cylinder":
        return coal.Cylinder(part.size[0], part.size[1])
    if part.kind == "sphere":
        return coal.Sphere(part.size[0])
    raise ModelError(f"unknown part kind {part.kind!r}")


def robot_collision_model(robot, *, grip: float = 1.0) -> CollisionModel:
    """The collision model of a robolang DH robot: the shapes it is drawn with.

    The shapes, their sizes and poses are the robot's own (``robot.shapes()``,
    :mod:`robolang.robot.shapes`; the gripper included, at state ``grip``: 1 closed,
    0 open), each fixed to the Pinocchio joint of its DH frame. Linkage parts ride on
    the joints the robot names for them: its follower joints (the IRB-6's
    parallelogram: a crank on the shoulder axis turning with the upper arm, ``q2 + q3``,
    and the rod at its end, turned back by ``−q3`` so that it stays parallel to the lower
    arm), whose angles are rows of the model's ``q_map``.

    Parameters
    ----------
    robot : robolang.robot.Robot
    grip : float
        Gripper state of the fingers' pose.

    Returns
    -------
    CollisionModel
        In the robot's base frame; reference configuration ``robot.home()`` when the
        robot has one, else zeros clipped into the joint bounds.
    """
    from ..robot.dynamics import link_fixed_transforms

    n = robot.n
    shapes = robot.shapes()
    placements, body = link_fixed_transforms(robot.dh, robot.convention)
    model = pin.Model()
    model.name = robot.name
    parent = 0
    lo, hi = robot.dh_bounds()
    for i in range(n):
        jm = pin.JointModelPZ() if robot.sigma[i] else pin.JointModelRZ()
        parent = model.addJoint(parent, jm, _se3(placements[i]), robot.names[i])
    model.lowerPositionLimit[:n] = np.where(np.isfinite(lo), lo, -1e9)
    model.upperPositionLimit[:n] = np.where(np.isfinite(hi), hi, 1e9)
    rows = [np.eye(n)]
    for f in shapes.followers:
        model.addJoint(f.parent, pin.JointModelRZ(), _se3(f.placement), f.name)
        rows.append(np.asarray(f.q_row, dtype=float)[None])
    q_map = np.vstack(rows)
    q_offset = np.zeros(model.nq)
    names = shapes.link_names
    geometry = pin.GeometryModel()
    links = []
    for part in shapes.parts:
        pose = np.array(part.pose)
        pose[:3, 3] += (1.0 - grip) * part.open_shift
        k = part.frame
        if k == 0:
            joint, local = 0, pose
        elif k <= n:
            joint, local = k, body[k - 1] @ pose
        else:
            joint, local = n, body[n - 1] @ robot.tool @ pose
        geometry.addGeometryObject(pin.GeometryObject(part.name, joint, _se3(local),
                                                      _coal_shape(part)))
        links.append(names[k])
    linkage = [p for p in shapes.linkage if p.name in shapes.linkage_joint]
    if linkage:
        # place the linkage parts from their drawn poses at the home configuration
        q0 = robot.home()
        world = shapes.linkage_poses(robot.fkine_all(q0[None]))
        data = model.createData()
        pin.forwardKinematics(model, data, q_map @ q0 + q_offset)
        base_inv = np.linalg.inv(robot.base)
        for part in linkage:
            joint = shapes.linkage_joint[part.name]
            local = np.linalg.inv(data.oMi[joint].homogeneous) @ base_inv @ world[part.name][0]
            geometry.addGeometryObject(pin.GeometryObject(part.name, joint, _se3(local),
                                                          _coal_shape(part)))
            links.append(shapes.linkage_links[part.name])
    if hasattr(robot, "home"):
        q_ref = robot.home()
    else:
        q_ref = np.clip(np.zeros(n), np.where(np.isfinite(lo), lo, 0.0),
                        np.where(np.isfinite(hi), hi, 0.0))
    return from_pinocchio(model, geometry, links=links, q_map=q_map, q_offset=q_offset,
                          q_ref=q_ref)


# ---------------------------------------------------------------------- broad phase
#: Slack (m) by which a bound must exceed a pair's margin before the exact check is skipped
#: (far above coal's own tolerance, so coal would never call such a pair a collision).
BOUND_SLACK = 1e-4

#: Most cells per axis of a shape's covering spheres.
_CELLS = 1

#: States of a segment per point of its broad phase.
_PER_SAMPLE = 16


def _covering_spheres(shape, R, t):
    """Spheres (centres ``(k, 3)`` in the joint frame, radii ``(k,)``) whose union holds the
    coal shape placed at ``R, t`` in its joint frame, or None for a shape without a bound
    (a halfspace or plane on the robot).

    A sphere is itself; a box (a cylinder's box, or any other shape's local axis-aligned
    bounding box) is cut into at most ``_CELLS`` equal cells along each axis, each held by
    the sphere round its corners (one cell, the sphere round the whole box, was the fastest
    in the planner: more spheres clear a few more pairs but cost more than they save).
    """
    if isinstance(shape, coal.Sphere):
        return t[None].copy(), np.array([float(shape.radius)])
    if isinstance(shape, (coal.Halfspace, coal.Plane)):
        return None
    if isinstance(shape, coal.Box):
        centre, half = np.zeros(3), np.asarray(shape.halfSide, dtype=float)
    elif isinstance(shape, coal.Cylinder):
        centre = np.zeros(3)
        half = np.array([shape.radius, shape.radius, shape.halfLength], dtype=float)
    else:
        shape.computeLocalAABB()
        lo, hi = np.asarray(shape.aabb_local.min_), np.asarray(shape.aabb_local.max_)
        centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    cell = max(float(half.min()), 0.25 * float(half.max()), 1e-3)
    k = np.clip(np.ceil(half / cell - 1e-9), 1, _CELLS).astype(int)
    sub = half / k
    axes = [centre[a] - half[a] + sub[a] * (2 * np.arange(k[a]) + 1) for a in range(3)]
    local = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    return local @ R.T + t, np.full(local.shape[0], float(np.linalg.norm(sub)))


class _BroadPhase:
    """Lower bounds on every pair's signed distance of a batch of configurations (numpy).

    The robot's shapes are held by covering spheres on their joints (forward kinematics in
    numpy from the joints' placements and axes); obstacles are exact boxes, spheres and
    halfspaces, a cylinder its bounding box. A robot–obstacle pair's bound is the least
    distance of its spheres' centres from the obstacle minus their radii, a self pair's the
    least centre distance of their spheres minus both radii: each is at most the pair's
    true distance, so a pair whose bound exceeds its margin by :data:`BOUND_SLACK` is free
    without the exact check (docs/scene.md, *The fast state check*).
    """

    def __init__(self, model, env, env_pairs, env_margins, self_pairs, rate_weight):
        nq = model.nq

        def chain(j):
            out = set()
            while j > 0:
                out.add(j - 1)
                j = model.parents[j]
            return out

        def moving(joints):
            w = np.zeros(nq)
            idx = sorted(joints)
            w[idx] = np.asarray(rate_weight)[idx]
            return w

        parent = [g.parentJoint for g in env.geometryObjects]
        # the travel bound of each pair: rate_weight on the joints that move its shapes
        # relative to each other (as the pair groups of the no-tunnelling check)
        weight = {(False, i): moving(chain(parent[i])) for i, _ in env_pairs}
        weight.update({(True, i, j): moving(chain(parent[i]) ^ chain(parent[j]))
                       for i, j in self_pairs})
        self.parents = np.array([model.parents[j] for j in range(1, model.njoints)])
        self.kinds = _joint_kinds(model)
        data = model.createData()
        self.RP = np.empty((nq, 3, 3))
        self.tP = np.empty((nq, 3))
        self.A = np.zeros((nq, 3, 3))
        self.B = np.zeros((nq, 3, 3))
        self.ax = np.zeros((nq, 3))
        for j in range(1, model.njoints):
            P = model.jointPlacements[j]
            q = pin.neutral(model)
            q[j - 1] = 0.5
            pin.forwardKinematics(model, data, q)
            M = P.inverse() * data.liMi[j]
            self.RP[j - 1], self.tP[j - 1] = P.rotation, P.translation
            if self.kinds[j - 1]:
                self.ax[j - 1] = P.rotation @ (M.translation / 0.5)
            else:
                a = pin.log3(M.rotation) / 0.5
                a = a / np.linalg.norm(a)
                K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
                self.A[j - 1], self.B[j - 1] = P.rotation @ K, P.rotation @ K @ K
        objs = env.geometryObjects
        robot_shapes = {i for i, _ in env_pairs} | {x for pr in self_pairs for x in pr}
        spheres = {i: _covering_spheres(objs[i].geometry, objs[i].placement.rotation,
                                        objs[i].placement.translation)
                   for i in sorted(robot_shapes)}
        centres, radii, joint, first = [], [], [], {}
        for i, s in spheres.items():
            if s is None:
                continue
            first[i] = (len(radii), len(radii) + len(s[1]))
            centres.append(s[0])
            radii += list(s[1])
            joint += [objs[i].parentJoint] * len(s[1])
        if not centres:                 # no shape with a bound: every pair exact
            centres, radii, joint = [np.zeros((1, 3))], [0.0], [0]
        self.centres = np.vstack(centres)
        self.radii = np.array(radii)
        self.joint = np.array(joint)
        # robot–obstacle entries (sphere, obstacle), grouped by pair
        self.env_ok = np.ones(len(env_pairs), dtype=bool)
        e_s, e_o, starts = [], [], []
        obst = {}
        for p, (i, k) in enumerate(env_pairs):
            if k not in obst:
                obst[k] = self._obstacle(objs[k])
            if i not in first or obst[k] is None:
                self.env_ok[p] = False      # no bound: always the exact check
                a, b = 0, 1
            else:
                a, b = first[i]
            starts.append(len(e_s))
            e_s += list(range(a, b))
            e_o += [k] * (b - a)
        keys = sorted(obst)
        row = {k: r for r, k in enumerate(keys)}
        self.o_R = np.array([obst[k][0] if obst[k] else np.eye(3) for k in keys])
        self.o_t = np.array([obst[k][1] if obst[k] else np.zeros(3) for k in keys])
        self.o_h = np.array([obst[k][2] if obst[k] else np.zeros(3) for k in keys])
        self.o_r = np.array([obst[k][3] if obst[k] else 0.0 for k in keys])
        self.o_half = np.array([bool(obst[k] and obst[k][4]) for k in keys])
        self.e_s = np.array(e_s, dtype=int)
        self.e_o = np.array([row[k] for k in e_o], dtype=int)
        self.e_half = self.o_half[self.e_o] if len(e_o) else np.zeros(0, bool)
        self.e_starts = np.array(starts, dtype=int)
        self.env_margin = np.asarray(env_margins, dtype=float) + BOUND_SLACK
        # self entries (sphere, sphere), grouped by pair
        self.self_ok = np.ones(len(self_pairs), dtype=bool)
        s_a, s_b, starts = [], [], []
        for p, (i, j) in enumerate(self_pairs):
            starts.append(len(s_a))
            if i not in first or j not in first:
                self.self_ok[p] = False
                s_a.append(0)
                s_b.append(0)
                continue
            ia, ja = np.arange(*first[i]), np.arange(*first[j])
            s_a += list(np.repeat(ia, ja.size))
            s_b += list(np.tile(ja, ia.size))
        self.s_a, self.s_b = np.array(s_a, dtype=int), np.array(s_b, dtype=int)
        self.s_starts = np.array(starts, dtype=int)
        self.s_r = self.radii[self.s_a] + self.radii[self.s_b] if len(s_a) else np.zeros(0)
        self.self_margin = np.full(len(self_pairs), BOUND_SLACK)
        self.env_weight = np.array([weight[(False, i)] for i, _ in env_pairs]).reshape(-1, nq)
        self.self_weight = np.array([weight[(True, i, j)] for i, j in self_pairs]
                                    ).reshape(-1, nq)

    @staticmethod
    def _obstacle(g):
        """``(R, t, half sizes, rounding radius, halfspace)`` of an obstacle in the base
        frame (a halfspace as normal in ``R[:, 2]`` and offset in ``t``), or None."""
        if g.parentJoint != 0:
            return None
        R, t, shape = g.placement.rotation, g.placement.translation, g.geometry
        if isinstance(shape, coal.Box):
            return R, t, np.asarray(shape.halfSide, dtype=float), 0.0, False
        if isinstance(shape, coal.Sphere):
            return R, t, np.zeros(3), float(shape.radius), False
        if isinstance(shape, coal.Cylinder):
            return R, t, np.array([shape.radius, shape.radius, shape.halfLength]), 0.0, False
        if isinstance(shape, coal.Halfspace):
            n = R @ np.asarray(shape.n, dtype=float)
            size = float(np.linalg.norm(n))
            n = n / size
            off = float(shape.d) / size + float(n @ t)
            Rn = np.zeros((3, 3))
            Rn[:, 2] = n
            return Rn, off * n, np.zeros(3), 0.0, True
        return None

    def bounds(self, qm):
        """Lower bounds (m) on every pair's signed distance at each configuration.

        Parameters
        ----------
        qm : ndarray, shape (N, nq)
            Model configurations.

        Returns
        -------
        env : ndarray, shape (N, P_env)
        self_ : ndarray, shape (N, P_self)
            At most the pair's signed distance (meaningless where ``env_ok`` /
            ``self_ok`` is false: those pairs always get the exact check).
        """
        N = qm.shape[0]
        nj = len(self.parents) + 1
        R = np.empty((N, nj, 3, 3))
        t = np.empty((N, nj, 3))
        R[:, 0], t[:, 0] = np.eye(3), 0.0
        s, c = np.sin(qm), 1.0 - np.cos(qm)
        for j in range(1, nj):
            p = self.parents[j - 1]
            k = j - 1
            if self.kinds[k]:
                local = self.RP[k][None]
                lt = self.tP[k] + qm[:, k, None] * self.ax[k]
                R[:, j] = R[:, p] @ local if p else np.broadcast_to(local, (N, 3, 3))
            else:
                local = self.RP[k] + s[:, k, None, None] * self.A[k] + \
                    c[:, k, None, None] * self.B[k]
                lt = np.broadcast_to(self.tP[k], (N, 3))
                R[:, j] = R[:, p] @ local if p else local
            t[:, j] = np.einsum("nij,nj->ni", R[:, p], lt) + t[:, p] if p else lt
        C = np.einsum("nsij,sj->nsi", R[:, self.joint], self.centres) + t[:, self.joint]
        env = np.zeros((N, len(self.env_ok)))
        if self.e_s.size:
            x = C[:, self.e_s] - self.o_t[self.e_o]
            local = np.einsum("eij,nei->nej", self.o_R[self.e_o], x)     # R^T x
            out = np.maximum(np.abs(local) - self.o_h[self.e_o], 0.0)
            box = np.sqrt(np.einsum("nei,nei->ne", out, out))
            d = np.where(self.e_half, local[..., 2], box - self.o_r[self.e_o]) \
                - self.radii[self.e_s]
            env = np.minimum.reduceat(d, self.e_starts, axis=1)
        self_ = np.zeros((N, len(self.self_ok)))
        if self.s_a.size:
            x = C[:, self.s_a] - C[:, self.s_b]
            d = np.sqrt(np.einsum("nei,nei->ne", x, x)) - self.s_r
            self_ = np.minimum.reduceat(d, self.s_starts, axis=1)
        return env, self_

# ---------------------------------------------------------------------- a robot in a scene
def _obstacle_shape(o):
    if isinstance(o, Box):
        return coal.Box(*o.size)
    if isinstance(o, Cylinder):
        return coal.Cylinder(o.radius, o.height)
    if isinstance(o, Sphere):
        return coal.Sphere(o.radius)
    raise InputError(f"unknown obstacle {o!r}")


@dataclass(frozen=True, eq=False)
class PairGroup:
    """Collision pairs whose relative motion comes from the same set of joints.

    Attributes
    ----------
    self_collision : bool
        Robot–robot pairs (else robot–obstacle).
    pairs : tuple of (int, int)
        Shape indices (robot shape, obstacle or robot shape).
    geometry : pinocchio.GeometryModel
    data : pinocchio.GeometryData
        A geometry model holding exactly these pairs, and its data.
    weight : ndarray, shape (nq,)
        ``rate_weight`` on the joints that move the pairs' shapes relative to each other
        (0 elsewhere): ``weight @ |Δq_model|`` bounds their relative travel.
    margin : float
        Distance the pairs must keep (the clearance for obstacles, 0 between links).
    """

    self_collision: bool
    pairs: tuple
    geometry: pin.GeometryModel
    data: pin.GeometryData
    weight: np.ndarray
    margin: float


@dataclass(frozen=True)
class Contact:
    """The nearest violating pair of one configuration.

    Attributes
    ----------
    link : str
        The robot link.
    other : str
        The obstacle's name as written (``FLOOR`` for the floor), or the other link.
    self_collision : bool
        ``other`` is a link of the robot.
    distance : float
        Signed distance (m); negative is a penetration of ``−distance``.
    """

    link: str
    other: str
    self_collision: bool
    distance: float


class World:
    """A robot's collision model placed in a scene.

    Parameters
    ----------
    collision : CollisionModel
    scene : Scene
    threads : int, optional
        Threads for batched collision checks (default: up to 2).

    Notes
    -----
    Pinocchio data, geometry data and the batch pool belong to this object: use
    one ``World`` per thread.
    """

    def __init__(self, collision: CollisionModel, scene: Scene, *, threads: int | None = None):
        self.collision = collision
        self.scene = scene
        self.clearance = scene.clearance
        self.threads = max(1, min(2, os.cpu_count() or 1)) if threads is None else int(threads)
        model = collision.model
        G = collision.geometry.ngeoms
        env = collision.geometry.copy()
        self.obstacle_names: list[str] = []
        pairs = []
        if scene.floor:
            f = env.addGeometryObject(pin.GeometryObject(FLOOR_NAME, 0, pin.SE3.Identity(),
                                                         _floor_shape()))
            self.obstacle_names.append(FLOOR_NAME)
            pairs += [(i, f) for i in range(G) if i not in collision.floor_rest]
        for o in scene.obstacles:
            k = env.addGeometryObject(pin.GeometryObject(o.name, 0, _se3(o.pose()),
                                                         _obstacle_shape(o)))
            self.obstacle_names.append(o.name)
            pairs += [(i, k) for i in range(G)]
        for i, k in pairs:
            env.addCollisionPair(pin.CollisionPair(i, k))
        self.env_pairs = tuple(pairs)
        slf = collision.geometry.copy()
        for i, j in collision.self_pairs:
            slf.addCollisionPair(pin.CollisionPair(i, j))
        self._env, self._self = env, slf
        parent = [g.parentJoint for g in env.geometryObjects]
        # static pairs (a shape on the base against an obstacle) must not touch; the
        # clearance is a rule for what moves
        self._env_margins = [0.0 if parent[i] == 0 else self.clearance for i, _ in pairs]
        self._env_data = self._data(env, self._env_margins)
        self._self_data = self._data(slf, [0.0] * len(collision.self_pairs))
        self._data_kin = model.createData()
        self._pools = None
        self._has_env = bool(pairs)
        self._has_self = bool(collision.self_pairs)
        self._pair_cache: dict = {}

    @functools.cached_property
    def groups(self) -> list["PairGroup"]:
        """The pair groups of the no-tunnelling check (built at first use: a World used
        only for :meth:`in_collision`, as the planner's padded one, never needs them)."""
        return self._groups()

    def _groups(self) -> list["PairGroup"]:
        """The pairs split by the set of joints that move one shape relative to the other."""
        model = self.collision.model
        coll = self.collision

        def chain(j):
            out = set()
            while j > 0:
                out.add(j)
                j = model.parents[j]
            return out

        parent = [g.parentJoint for g in self._env.geometryObjects]
        sets: dict = {}
        for i, k in self.env_pairs:
            sets.setdefault((False, frozenset(chain(parent[i]))), []).append((i, k))
        for i, j in coll.self_pairs:
            sets.setdefault((True, frozenset(chain(parent[i]) ^ chain(parent[j]))),
                            []).append((i, j))
        groups = []
        for (is_self, joints), pairs in sets.items():
            gm = (self._self if is_self else self._env).copy()
            gm.removeAllCollisionPairs()
            for i, j in pairs:
                gm.addCollisionPair(pin.CollisionPair(i, j))
            weight = np.zeros(model.nq)
            idx = [j - 1 for j in joints]
            weight[idx] = coll.rate_weight[idx]
            # shapes that never move relative to each other (the base and the obstacles)
            # must not touch, but the clearance is a rule for motions
            margin = 0.0 if is_self or not weight.any() else self.clearance
            groups.append(PairGroup(is_self, tuple(pairs), gm, gm.createData(), weight,
                                    margin))
        return groups

    def group_distance(self, group: "PairGroup", qm) -> tuple[float, int]:
        """Signed distance (m) and index of the nearest pair of ``group`` at model
        configuration ``qm (nq,)``."""
        p = int(pin.computeDistances(self.collision.model, self._data_kin, group.geometry,
                                     group.data, qm))
        return float(group.data.distanceResults[p].min_distance), p

    def describe(self, group: "PairGroup", p: int, distance: float) -> "Contact":
        """The :class:`Contact` of pair ``p`` of ``group``."""
        i, k = group.pairs[p]
        links = self.collision.links
        if group.self_collision:
            return Contact(links[i], links[k], True, distance)
        return Contact(links[i], self._env.geometryObjects[k].name, False, distance)

    @staticmethod
    def _data(gm, margins):
        gd = gm.createData()
        World._margins(gd, margins)
        return gd

    @staticmethod
    def _margins(gd, margins):
        for r, m in zip(gd.collisionRequests, margins):
            r.security_margin = m

    def _pool(self):
        if self._pools is None:
            pools = []
            for gm, margins in ((self._env, self._env_margins),
                                (self._self, [0.0] * len(self.collision.self_pairs))):
                pool = pin.GeometryPool(self.collision.model, gm, self.threads)
                for gd in pool.getGeometryDatas():
                    self._margins(gd, margins)
                pools.append(pool)
            self._pools = pools
        return self._pools

    @functools.cached_property
    def _broad(self) -> "_BroadPhase":
        """The broad phase of :meth:`segment_in_collision` (built at first use)."""
        return _BroadPhase(self.collision.model, self._env, self.env_pairs,
                           self._env_margins, self.collision.self_pairs,
                           self.collision.rate_weight)

    # ------------------------------------------------------------------ queries
    def segment_in_collision(self, qa, qb, t, *, samples: int | None = None) -> int:
        """The first state of a straight segment that :meth:`in_collision_model` calls in
        collision: the same verdicts, cheaper.

        The states are ``qa + (qb − qa)·t[k]``, checked in the order of ``t``. The broad
        phase (:class:`_BroadPhase`) bounds every pair's distance from below at
        ``samples + 1`` evenly spaced points of the segment; between two of them a
        pair's distance falls by at most its travel bound ``w @ |Δ|`` (the no-tunnelling
        bound), so it stays above the mean of the two bounds minus half that travel. A
        pair for which this exceeds its margin everywhere on the segment is free at every
        state of it; the others get coal's exact check, state by state (docs/scene.md,
        *The fast state check*).

        Parameters
        ----------
        qa, qb : ndarray, shape (nq,)
            Model configurations of the segment's ends.
        t : ndarray, shape (m,)
            Fractions in [0, 1] of the states to check, in the order to check them.
        samples : int, optional
            Intervals of the broad phase (default: one per 16 states, at least 1).

        Returns
        -------
        int
            Index into ``t`` of the first state in collision, or −1.
        """
        qa, qb = np.asarray(qa, dtype=float), np.asarray(qb, dtype=float)
        t = np.atleast_1d(np.asarray(t, dtype=float))
        K = max(1, -(-t.size // _PER_SAMPLE)) if samples is None else max(1, int(samples))
        broad = self._broad
        X = qa + (qb - qa) * (np.arange(K + 1) / K)[:, None]
        env_lb, self_lb = broad.bounds(X)
        step = np.abs(qb - qa) / K
        need = []      # per group, (P,) bool: the pairs that get the exact check
        for lb, weight, margin, ok in (
                (env_lb, broad.env_weight, broad.env_margin, broad.env_ok),
                (self_lb, broad.self_weight, broad.self_margin, broad.self_ok)):
            low = 0.5 * (lb[:-1] + lb[1:] - weight @ step)           # (K, P)
            need.append(~(ok & np.all(low > margin, axis=0)))
        pools, datas, active = self._fast
        for k, gd in enumerate(datas):
            for p in np.flatnonzero(need[k] != active[k]).tolist():
                if need[k][p]:
                    gd.activateCollisionPair(p)
                else:
                    gd.deactivateCollisionPair(p)
            active[k] = need[k]
        Q = np.asfortranarray((qa + (qb - qa) * t[:, None]).T)
        first = t.size
        for k in (0, 1):
            if need[k].any() and first:
                hit = np.flatnonzero(pin.computeCollisionsInParallel(
                    1, pools[k], Q[:, :first], True, True))
                if hit.size:
                    first = int(hit[0])
        return -1 if first == t.size else first

    @functools.cached_property
    def _fast(self):
        """One-thread geometry pools of :meth:`segment_in_collision` (robot–obstacle, self),
        their geometry data, whose active pairs are the ones the broad phase left, and
        those masks."""
        pools, datas = [], []
        for gm, margins in ((self._env, self._env_margins),
                            (self._self, [0.0] * len(self.collision.self_pairs))):
            pool = pin.GeometryPool(self.collision.model, gm, 1)
            gd = pool.getGeometryDatas()[0]
            self._margins(gd, margins)
            pools.append(pool)
            datas.append(gd)
        return pools, datas, [np.ones(len(self.env_pairs), bool),
                              np.ones(len(self.collision.self_pairs), bool)]

    def in_collision(self, q) -> bool:
        """Whether one joint vector ``q (n,)`` touches an obstacle, comes within the
        clearance of one, or touches itself."""
        return self.in_collision_model(self.collision.model_q(q))

    def in_collision_model(self, qm) -> bool:
        """:meth:`in_collision` at a model configuration ``qm (nq,)``."""
        model, data = self.collision.model, self._data_kin
        if self._has_env:
            if pin.computeCollisions(model, data, self._env, self._env_data, qm, True):
                return True
            if self._has_self:
                pin.updateGeometryPlacements(model, data, self._self, self._self_data)
        elif self._has_self:
            pin.updateGeometryPlacements(model, data, self._self, self._self_data, qm)
        return self._has_self and bool(pin.computeCollisions(self._self, self._self_data, True))

    def in_collision_batch(self, q) -> np.ndarray:
        """:meth:`in_collision` for a batch ``q (N, n)`` → ``(N,)`` bool (threaded)."""
        qm = np.asfortranarray(self.collision.model_q(np.atleast_2d(q)).T)
        out = np.zeros(qm.shape[1], dtype=bool)
        env_pool, self_pool = self._pool()
        if len(self.env_pairs):
            out |= np.asarray(pin.computeCollisionsInParallel(self.threads, env_pool, qm, True),
                              dtype=bool)
        if len(self.collision.self_pairs):
            out |= np.asarray(pin.computeCollisionsInParallel(self.threads, self_pool, qm, True),
                              dtype=bool)
        return out

    def violating_shapes(self, q) -> np.ndarray:
        """Which robot shapes are in a pair that touches or comes closer than its margin.

        Every pair is computed (no stop at the first hit): the viewer draws each
        such shape's link red (docs/viewer.md).

        Parameters
        ----------
        q : ndarray, shape (n,)

        Returns
        -------
        ndarray, shape (G,), bool
            Per shape of ``collision.geometry``: in a robot–obstacle pair below its margin
            (the clearance for moving shapes) or in a self pair that touches.
        """
        qm = self.collision.model_q(q)
        model, data = self.collision.model, self._data_kin
        out = np.zeros(self.collision.geometry.ngeoms, dtype=bool)
        pin.forwardKinematics(model, data, qm)
        for gm, gd, pairs in ((self._env, self._env_data, self.env_pairs),
                              (self._self, self._self_data, self.collision.self_pairs)):
            if not len(pairs):
                continue
            pin.updateGeometryPlacements(model, data, gm, gd)
            pin.computeCollisions(gm, gd, False)
            hit = np.fromiter((r.isCollision() for r in gd.collisionResults), bool, len(pairs))
            P = np.asarray(pairs, dtype=int)[hit]
            out[P[:, 0]] = True
            if gm is self._self:
                out[P[:, 1]] = True
        return out

    def distances(self, q) -> tuple[float, int, float, int]:
        """Nearest robot–obstacle and robot–robot pairs of one joint vector.

        Returns
        -------
        d_env : float
            Signed distance (m) of the nearest robot–obstacle pair (inf if none).
        p_env : int
            Its index in ``env_pairs`` (−1 if none).
        d_self : float
            Signed distance (m) of the nearest self pair (inf if none).
        p_self : int
            Its index in ``collision.self_pairs`` (−1 if none).
        """
        qm = self.collision.model_q(q)
        model, data = self.collision.model, self._data_kin
        d_env, p_env, d_self, p_self = np.inf, -1, np.inf, -1
        if len(self.env_pairs):
            p_env = int(pin.computeDistances(model, data, self._env, self._env_data, qm))
            d_env = float(self._env_data.distanceResults[p_env].min_distance)
        else:
            pin.forwardKinematics(model, data, qm)
        if len(self.collision.self_pairs):
            pin.updateGeometryPlacements(model, data, self._self, self._self_data)
            p_self = int(pin.computeDistances(self._self, self._self_data))
            d_self = float(self._self_data.distanceResults[p_self].min_distance)
        return d_env, p_env, d_self, p_self

    def contact(self, q) -> Contact | None:
        """The worst violation of one joint vector, or None when it is free.

        Over every pair group, the pair deepest below its margin (the clearance for a
        moving shape against an obstacle, 0 otherwise), as ``Contact``.
        """
        qm = self.collision.model_q(q)
        worst, found = 0.0, None
        for g in self.groups:
            d, p = self.group_distance(g, qm)
            if d - g.margin < worst or (found is None and d - g.margin < 0):
                worst, found = d - g.margin, (g, p, d)
        return None if found is None else self.describe(*found)

    def pair_distance(self, q, contact: Contact) -> float:
        """Signed distance (m) at ``q (n,)`` of the nearest pair between the two named parts."""
        return self.pair_distance_model(self.collision.model_q(q), contact)

    def pair_distance_model(self, qm, contact: Contact) -> float:
        """:meth:`pair_distance` at a model configuration ``qm (nq,)``."""
        model, data = self.collision.model, self._data_kin
        gm, gd, idx = self._pairs_of(contact)
        pin.forwardKinematics(model, data, qm)
        pin.updateGeometryPlacements(model, data, gm, gd)
        return min(float(pin.computeDistance(gm, gd, p).min_distance) for p in idx)

    def _pairs_of(self, contact: Contact):
        """Geometry model, data and pair indices between the two parts of a contact."""
        key = (contact.link, contact.other, contact.self_collision)
        if key not in self._pair_cache:
            links = self.collision.links
            if contact.self_collision:
                gm, gd = self._self, self._self_data
                idx = [p for p, (i, j) in enumerate(self.collision.self_pairs)
                       if {links[i], links[j]} == {contact.link, contact.other}]
            else:
                gm, gd = self._env, self._env_data
                idx = [p for p, (i, k) in enumerate(self.env_pairs)
                       if links[i] == contact.link
                       and gm.geometryObjects[k].name == contact.other]
            self._pair_cache[key] = (gm, gd, idx)
        return self._pair_cache[key]
