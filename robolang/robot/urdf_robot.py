"""A robot built from a URDF with Pinocchio: the UR arms, the Panda, or your own file.

The robot has the API of the DH robots (docs/architecture.md, "robolang.robot"):
``n, names, qlim, qd_max, qdd_max, tau_max, tool, base, fkine, jacob0, rne, gravload,
inertia, accel, ikine, limit_coords, limit_rates``, batched over samples, SI and radians.

* **Arm.** The arm's joints are those that carry the tool frame (its support in the
  kinematic tree); every other joint (the Panda's fingers) is locked at a fixed value —
  0 clipped into its limits unless the caller names another — and its link moves with the
  link it hangs from, as payload (docs/robots.md, "What is modelled").
* **Kinematics** is numpy, vectorised over samples (:class:`~robolang.robot.chain.SerialChain`
  built from the Pinocchio model's joint placements); **dynamics** is Pinocchio
  (RNEA/CRBA/ABA on the reduced model, batched over a ``ModelPool``).
* **Drive terms.** A URDF has no motor inertia, so the armature is zero; viscous friction
  is the URDF's ``<dynamics damping>`` and Coulomb friction its ``<dynamics friction>``
  (joint side, gear ratio 1), zero where the file has none. :attr:`URDFRobot.drive_terms`
  says which terms the file gave.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import ModelError
from ._arrays import batch_vectors, unbatch
from .chain import SerialChain
from .dynamics import Dynamics
from .pose import XYZABC, TargetForm
from .robot import LimitCoordinates, Robot, _limit, _transform

#: Time (s) in which a joint reaches its URDF speed limit when the URDF gives no acceleration
#: limit (URDF has none): the language's default acceleration time (docs/robots.md, "Limits").
DEFAULT_RAMP_TIME = 0.2

#: Acceleration limits (rad/s²) published by the maker, where there is one: Franka's
#: ``kMaxJointAcceleration`` (libfranka, "Robot and interface specifications").
MAKER_QDD_MAX = {"panda": (15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0)}

#: Home poses (rad) of the built-in arms: the UR's upright pose with the tool pointing down,
#: Franka's "ready" pose.
HOMES = {
    "ur3": (0.0, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0),
    "ur5": (0.0, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0),
    "ur10": (0.0, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0),
    "panda": (0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4),
}

#: Largest URDF text accepted (bytes).
MAX_URDF_BYTES = 4_000_000


@dataclass(frozen=True)
class DriveTerms:
    """Joint-side drive terms of a URDF robot, each ``(n,)``, and which the URDF gave.

    ``armature`` (kg·m² or kg) is added as ``armature·q̈`` by ``rne(armature=True)``;
    ``viscous`` (N·m·s/rad) and ``coulomb`` (N·m) make :meth:`URDFRobot.friction`.
    ``missing`` names the terms that are zero because the URDF does not describe them.
    """

    armature: np.ndarray
    viscous: np.ndarray
    coulomb: np.ndarray
    missing: tuple[str, ...]


class _URDFDynamics(Dynamics):
    """Pinocchio models of a URDF robot (the reduced model), one per armature/gravity."""

    def __init__(self, robot, model: pin.Model):
        super().__init__(robot)
        self._model0 = model

    def _get(self, armature: bool, gravity):
        key = (bool(armature), tuple(float(g) for g in gravity))
        if key not in self._cache:
            model = self._model0.copy()
            model.armature = (self._robot.drive_terms.armature if armature
                              else np.zeros(model.nv))
            g_base = self._robot.base[:3, :3].T @ np.asarray(gravity, dtype=float)
            model.gravity = pin.Motion(g_base, np.zeros(3))
            threads = max(1, min(2, os.cpu_count() or 1))
            self._cache[key] = (model, model.createData(), pin.ModelPool(model, threads), threads)
        return self._cache[key]


class URDFRobot:
    """A serial arm from a URDF (see the module docstring).

    Parameters
    ----------
    urdf : str
        The URDF document (text). Mesh references are not read.
    name : str, optional
        Default: the ``<robot name>`` of the file.
    tool_frame : str, optional
        Frame (link) of the tool: default ``tool0`` where the URDF has one, else the last
        link of the file.
    locked : dict of str to float, optional
        Values (rad or m) of joints that are not the arm's (default 0, clipped into limits).
    qlim : array_like, shape (2, n), optional
        Joint limits; default the URDF's ``<limit lower upper>``.
    qd_max, tau_max : array_like, shape (n,), optional
        Default the URDF's ``velocity`` and ``effort`` (inf where the file gives 0).
    qdd_max : array_like, shape (n,), optional
        Default: the maker's where known (:data:`MAKER_QDD_MAX`), else
        ``qd_max / DEFAULT_RAMP_TIME``.
    tool, base : array_like, shape (4, 4), optional
        Extra tool transform after ``tool_frame``; placement of the URDF's root in the world.
    home : array_like, shape (n,), optional
        Default: the built-in model's home, else 0 clipped into the limits.
    model_key : str, optional
        Built-in model name (selects the maker's limits and home).
    """

    kind = "urdf"
    convention = "urdf"
    #: Servo tuning (robolang.control.servo.tune_gains): the smallest effective inertia
    #: ``1/(M⁻¹)_jj`` over the workspace, not the largest diagonal one — an arm's coupled
    #: joints (the Panda's axes 1 and 3) are unstable under gains from the diagonal.
    servo_inertia = "effective"
    #: :attr:`qlim` is a box on the joint values (numerical IK clamps to it).
    qlim_on_joints = True

    def __init__(self, urdf: str, *, name=None, tool_frame=None, locked=None, qlim=None,
                 qd_max=None, qdd_max=None, tau_max=None, tool=None, base=None, home=None,
                 model_key=None, package_dirs=()):
        if not isinstance(urdf, str):
            raise ModelError(f"a URDF must be text, got {type(urdf).__name__}")
        if len(urdf.encode()) > MAX_URDF_BYTES:
            raise ModelError(f"the URDF is larger than {MAX_URDF_BYTES} bytes")
        self.urdf = urdf
        #: Directories ``package://`` mesh references are looked up in (collision shapes)
        self.package_dirs = tuple(str(d) for d in package_dirs)
        try:
            root = ET.fromstring(urdf)
        except ET.ParseError as exc:
            raise ModelError(f"the URDF is not well-formed XML: {exc}") from exc
        if root.tag != "robot":
            raise ModelError(f"a URDF's root element must be <robot>, not <{root.tag}>")
        try:
            full = pin.buildModelFromXML(urdf)
        except (RuntimeError, ValueError) as exc:
            raise ModelError(f"Pinocchio cannot build the URDF: {exc}") from exc
        self.name = str(name or root.get("name") or "robot")
        self.model_key = model_key
        self.tool_frame = _tool_frame(full, tool_frame)
        fid = full.getFrameId(self.tool_frame)
        tool_joint = full.frames[fid].parentJoint
        arm = [j for j in full.supports[tool_joint] if j != 0]
        if not arm:
            raise ModelError(f"no joint moves the tool frame {self.tool_frame!r}")
        locked = dict(locked or {})
        unknown = set(locked) - set(full.names)
        if unknown:
            raise ModelError(f"locked joints {sorted(unknown)} are not in the URDF")
        q_ref = pin.neutral(full)
        lock_ids = []
        for j in range(1, full.njoints):
            if j in arm:
                continue
            jm = full.joints[j]
            lock_ids.append(j)
            if jm.nq == 1:
                lo, hi = full.lowerPositionLimit[jm.idx_q], full.upperPositionLimit[jm.idx_q]
                q_ref[jm.idx_q] = np.clip(float(locked.get(full.names[j], 0.0)), lo, hi)
        self.locked = {full.names[j]: float(q_ref[full.joints[j].idx_q])
                       for j in lock_ids if full.joints[j].nq == 1}
        for j in arm:
            jm = full.joints[j]
            if jm.nq != 1 or jm.nv != 1:
                # the URDF's own word for the joint (a continuous joint is Pinocchio's
                # JointModelRUBZ, which a URDF's author never wrote)
                xml = next((e for e in root.iter("joint") if e.get("name") == full.names[j]),
                           None)
                kind = xml.get("type") if xml is not None and xml.get("type") else \
                    jm.shortname()
                raise ModelError(f"joint {full.names[j]!r} is a {kind} joint, not a revolute "
                                 f"or prismatic joint with limits (an arm's joints must be)")
        model = pin.buildReducedModel(full, lock_ids, q_ref) if lock_ids else full.copy()
        self._model = model
        n = model.nv
        self.n = n
        self.names = tuple(model.names[1:])
        fid_r = model.getFrameId(self.tool_frame)
        placements, axes, prismatic = [], [], []
        for j in range(1, model.njoints):
            jm = model.joints[j]
            data = jm.createData()
            jm.calc(data, np.zeros(1))
            S = np.array(data.S).reshape(6)
            is_p = bool(np.linalg.norm(S[3:]) < 1e-12)
            placements.append(model.jointPlacements[j].homogeneous)
            axes.append(S[:3] if is_p else S[3:])
            prismatic.append(is_p)
        self.sigma = np.array(prismatic, dtype=int)
        self._placements = np.array(placements)
        self._axes = np.array(axes)
        self._flange = model.frames[fid_r].placement.homogeneous

        lo, hi = model.lowerPositionLimit.copy(), model.upperPositionLimit.copy()
        self.qlim = np.array([lo, hi]) if qlim is None else np.array(qlim, dtype=float)
        if self.qlim.shape != (2, n) or np.any(self.qlim[0] > self.qlim[1]):
            raise ModelError(f"qlim must have shape (2, {n}) with lower <= upper")
        vel = np.where(model.velocityLimit > 0, model.velocityLimit, np.inf)
        eff = np.where(model.effortLimit > 0, model.effortLimit, np.inf)
        self.qd_max = _limit(vel if qd_max is None else qd_max, n, "qd_max")
        self.tau_max = _limit(eff if tau_max is None else tau_max, n, "tau_max")
        if qdd_max is None:
            qdd_max = MAKER_QDD_MAX.get(model_key, self.qd_max / DEFAULT_RAMP_TIME)
        self.qdd_max = _limit(qdd_max, n, "qdd_max")
        self.tool = _transform(tool, "tool")
        self.base = _transform(base, "base")
        self.drive_terms = _drive_terms(root, self.names, model)
        if home is None:
            home = HOMES.get(model_key, np.zeros(n))
        self._home = np.clip(batch_vectors(home, n, "home")[0][0], self.qlim[0], self.qlim[1])
        self._dynamics = _URDFDynamics(self, model)
        self._chain_cache = None
        #: Directory of the URDF file, where its meshes are looked up (robot/meshes.py);
        #: "" when built from text. Not part of the description (to_arrays, the wire).
        self.urdf_dir = ""

    # ------------------------------------------------------------------ description
    @classmethod
    def from_file(cls, path, **kwargs) -> "URDFRobot":
        """Build from a URDF file (read as UTF-8)."""
        p = Path(path)
        try:
            text = p.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise ModelError(f"cannot read the URDF {str(p)!r}: {exc}") from exc
        kwargs.setdefault("package_dirs", _package_dirs(p))
        robot = cls(text, **kwargs)
        robot.urdf_dir = str(p.resolve().parent)   # where its meshes are (robot/meshes.py)
        return robot

    target_form: TargetForm = XYZABC

    @property
    def limit_coordinates(self) -> LimitCoordinates:
        """Names and units of the coordinates of :attr:`qlim` (the joint values)."""
        return LimitCoordinates(self.names, tuple("m" if s else "rad" for s in self.sigma))

    def limit_coords(self, q) -> np.ndarray:
        """The identity: a URDF's limits are on the joint values."""
        return np.asarray(q, dtype=float)

    def limit_rates(self, qd) -> np.ndarray:
        """The identity (see :meth:`limit_coords`)."""
        return np.asarray(qd, dtype=float)

    def dh_bounds(self) -> np.ndarray:
        """Bounds ``(2, n)`` on the joint values (:attr:`qlim`)."""
        return self.qlim.copy()

    def home(self) -> np.ndarray:
        """The home pose ``(n,)`` (rad / m)."""
        return self._home.copy()

    @property
    def Jm(self) -> np.ndarray:
        """Armature ``(n,)`` (the motor inertia, joint side; zero from a URDF)."""
        return self.drive_terms.armature

    @property
    def G(self) -> np.ndarray:
        """Gear ratios ``(n,)``: 1, the drive terms are joint side."""
        return np.ones(self.n)

    @property
    def B(self) -> np.ndarray:
        """Viscous friction ``(n,)`` (URDF ``damping``)."""
        return self.drive_terms.viscous

    @property
    def Tc(self) -> np.ndarray:
        """Coulomb friction ``(n, 2)``: columns Tc+ and Tc− (URDF ``friction``, ∓)."""
        c = self.drive_terms.coulomb
        return np.column_stack([c, -c])

    def to_arrays(self) -> tuple[dict, dict[str, np.ndarray]]:
        """The robot as JSON-able metadata (with the URDF text and the locked joints) and
        float64 arrays. The compute server's INIT sends the text in chunks and the locked
        joints as two lists (robolang.server.messages, docs/protocol.md)."""
        meta = {"kind": self.kind, "name": self.name, "urdf": self.urdf,
                "tool_frame": self.tool_frame, "locked": dict(self.locked),
                "model_key": self.model_key, "names": list(self.names)}
        arrays = {"qlim": self.qlim, "qd_max": self.qd_max, "qdd_max": self.qdd_max,
                  "tau_max": self.tau_max, "tool": self.tool, "base": self.base,
                  "home": self._home}
        return meta, {k: np.ascontiguousarray(v, dtype="<f8") for k, v in arrays.items()}

    @classmethod
    def from_arrays(cls, meta: dict, arrays: dict) -> "URDFRobot":
        """Inverse of :meth:`to_arrays`."""
        return cls(meta["urdf"], name=meta.get("name"), tool_frame=meta.get("tool_frame"),
                   locked=meta.get("locked"), model_key=meta.get("model_key"),
                   qlim=arrays.get("qlim"), qd_max=arrays.get("qd_max"),
                   qdd_max=arrays.get("qdd_max"), tau_max=arrays.get("tau_max"),
                   tool=arrays.get("tool"), base=arrays.get("base"), home=arrays.get("home"))

    fingerprint = Robot.fingerprint
    # the language's forms: x y z a b c targets, the joint values as JANG angles
    label = Robot.label
    target_joint_limits = Robot.target_joint_limits
    singular_margin = Robot.singular_margin
    from_limit_coords = Robot.from_limit_coords
    target_pose = Robot.target_pose
    target_of = Robot.target_of
    servo_bandwidth_hz = Robot.servo_bandwidth_hz

    def with_tool(self, d) -> "URDFRobot":
        """:meth:`Robot.with_tool`; the copy keeps :attr:`package_dirs` (not part of the
        description: no file paths on the wire or in the cache key)."""
        robot = Robot.with_tool(self, d)
        robot.package_dirs = self.package_dirs
        return robot

    def plant_copy(self, mass_scale: float = 1.0, payload: float = 0.0) -> "URDFRobot":
        """A copy whose Pinocchio model (:meth:`pinocchio_model`, the simulated plant's)
        has every link's mass and inertia × ``mass_scale`` and a point mass ``payload``
        (kg) at the tool centre point (docs/control.md, "The plant")."""
        import copy
        robot = copy.copy(self)
        robot._plant = (float(mass_scale), float(payload))
        robot.name = f"{self.name} plant"
        return robot

    def pinocchio_model(self, *, armature: bool, gravity) -> pin.Model:
        """A copy of the robot's (reduced) Pinocchio model with the armature (zero from a
        URDF) and gravity (world frame, rotated into the base frame); with a plant copy's
        scaled masses and payload."""
        model = self._model.copy()
        scale, payload = getattr(self, "_plant", (1.0, 0.0))
        for j in range(1, model.njoints):
            I = model.inertias[j]
            model.inertias[j] = pin.Inertia(I.mass * scale, I.lever.copy(), I.inertia * scale)
        if payload > 0:
            fid = model.getFrameId(self.tool_frame)
            frame = model.frames[fid]
            tcp = frame.placement.homogeneous @ self.tool
            model.inertias[frame.parentJoint] = model.inertias[frame.parentJoint] + pin.Inertia(
                payload, tcp[:3, 3].copy(), np.zeros((3, 3)))
        model.armature = self.drive_terms.armature if armature else np.zeros(model.nv)
        g_base = self.base[:3, :3].T @ np.asarray(gravity, dtype=float)
        model.gravity = pin.Motion(g_base, np.zeros(3))
        return model

    def collision_geometry(self) -> tuple[pin.Model, pin.GeometryModel]:
        """The arm's Pinocchio model and the URDF's ``<collision>`` shapes (meshes from
        :attr:`package_dirs`, or for a robot rebuilt from its description — a recording's,
        where they are not kept — the mesh directories of robot/meshes.py), reduced as the
        arm (locked joints' links ride along)."""
        full = pin.buildModelFromXML(self.urdf)
        dirs = self.package_dirs
        if not dirs:
            from .meshes import mesh_roots
            dirs = tuple(str(d) for d in mesh_roots(self))
        try:
            geom = pin.buildGeomFromUrdfString(full, self.urdf, pin.GeometryType.COLLISION,
                                               package_dirs=[str(d) for d in dirs])
        except (RuntimeError, ValueError) as exc:
            raise ModelError(f"cannot load the collision shapes of {self.name!r}: "
                             f"{_loader_message(exc)}") from exc
        lock = [j for j in range(1, full.njoints) if full.names[j] not in self.names]
        q_ref = pin.neutral(full)
        for name, v in self.locked.items():
            q_ref[full.joints[full.getJointId(name)].idx_q] = v
        if lock:
            model, geom = pin.buildReducedModel(full, geom, lock, q_ref)
        else:
            model = full
        return model, geom

    def __repr__(self) -> str:
        joints = "".join("P" if s else "R" for s in self.sigma)
        return f"URDFRobot({self.name!r}, {self.n} joints {joints}, tool {self.tool_frame!r})"

    # ------------------------------------------------------------------ kinematics
    def kinematic_chain(self) -> SerialChain:
        """The robot's :class:`SerialChain`, rebuilt only when :attr:`tool`/:attr:`base` changed."""
        key = (self.tool.tobytes(), self.base.tobytes())
        if self._chain_cache is None or self._chain_cache[0] != key:
            chain = SerialChain(self._placements, self._axes, self.sigma == 1, self._flange,
                                self.base, self.tool)
            self._chain_cache = (key, chain)
        return self._chain_cache[1]

    def fkine(self, q) -> np.ndarray:
        """Tool pose ``base · oMf(tool_frame) · tool``: ``(4, 4)`` or ``(N, 4, 4)``."""
        qb, single = batch_vectors(q, self.n)
        return unbatch(self.kinematic_chain().fkine(qb), single)

    def jacob0(self, q) -> np.ndarray:
        """Geometric Jacobian of the tool point in the world frame, rows
        ``[vx vy vz ωx ωy ωz]`` (Pinocchio's ``LOCAL_WORLD_ALIGNED``): ``(6, n)`` or ``(N, 6, n)``."""
        qb, single = batch_vectors(q, self.n)
        return unbatch(self.kinematic_chain().fk_jac(qb)[2], single)

    def fkine_all(self, q) -> np.ndarray:
        """Base, the n joint frames (moved) and the tool in the world: ``(n+2, 4, 4)`` per sample."""
        qb, single = batch_vectors(q, self.n)
        return unbatch(self.kinematic_chain().frames(qb), single)

    manipulability = Robot.manipulability

    def ikine(self, T, q0=None, **kwargs) -> np.ndarray:
        """Numerical IK along a path (:func:`robolang.robot.ikine.ikine_path`); ``q0``
        defaults to :meth:`home`. Returns ``(n,)`` or ``(N, n)``."""
        from .ikine import ikine_path
        return ikine_path(self, T, q0=q0, **kwargs)

    # ------------------------------------------------------------------ dynamics
    friction = Robot.friction

    # The dynamics are the DH robots' own (robot.Robot), on this robot's Pinocchio model
    # (``_dynamics``: the reduced model, locked joints' links as payload) and drive terms
    # (``G`` = 1 and ``Jm`` the URDF's armature, so ``G²·Jm`` is that armature).
    rne = Robot.rne
    torque_bound = Robot.torque_bound
    gravload = Robot.gravload
    inertia = Robot.inertia
    accel = Robot.accel

    def shapes(self):
        """Cylinders along the joint chain (:func:`robolang.robot.shapes.chain_shapes`); the
        viewer draws the URDF's own visual meshes instead."""
        from .shapes import chain_shapes
        return chain_shapes(self)

    def to_urdf(self) -> str:
        """The URDF this robot was built from."""
        return self.urdf


def _package_dirs(path: Path) -> tuple[str, ...]:
    """Where ``package://NAME/...`` references of the URDF at ``path`` resolve: the
    directories above the file (a ROS package's parent holds ``NAME/``)."""
    p = path.resolve().parent
    return tuple(str(d) for d in (p, *list(p.parents)[:5]))


def _tool_frame(model: pin.Model, name) -> str:
    if name is not None:
        if not model.existFrame(str(name)):
            bodies = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
            raise ModelError(f"the URDF has no frame {name!r}; its links are {', '.join(bodies)}")
        return str(name)
    if model.existFrame("tool0"):
        return "tool0"
    bodies = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
    return bodies[-1]


def _drive_terms(root: ET.Element, names, model: pin.Model) -> DriveTerms:
    """Drive terms of the arm's joints and the names of those the URDF leaves out."""
    given = {"damping": False, "friction": False}
    for joint in root.iter("joint"):
        if joint.get("name") in names:
            dyn = joint.find("dynamics")
            if dyn is not None:
                for key in given:
                    given[key] |= dyn.get(key) is not None
    missing = ["armature"] + [label for key, label in (("damping", "viscous"),
                                                        ("friction", "coulomb"))
                              if not given[key]]
    return DriveTerms(armature=np.zeros(model.nv), viscous=np.array(model.damping, dtype=float),
                      coulomb=np.array(model.friction, dtype=float), missing=tuple(missing))


def _loader_message(exc: Exception) -> str:
    """The user's part of a mesh loader's error: coal's assimp loader reports the C++ file,
    function and line before a ``message:`` line and a ``Hint:``; only the message (and the
    hint) name what is wrong — the mesh file that cannot be read."""
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    msg = next((ln.split(":", 1)[1].strip() for ln in lines
                if ln.lower().startswith("message:")), None)
    if msg is None:
        return lines[0] if lines else type(exc).__name__
    hint = next((ln.split(":", 1)[1].strip() for ln in lines
                 if ln.lower().startswith("hint:")), None)
    return msg + (f" ({hint[0].lower() + hint[1:].rstrip('.')})" if hint else "")
