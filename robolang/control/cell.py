"""The robot's cell in the controller: the scene, the collision check of every motion,
and collision-free planning (JPOS ... AVOID); docs/scene.md, *In the language*.

The :class:`Cell` takes the scene statements in language units (mm, degrees) and keeps
a :class:`robolang.scene.Scene` in SI units; the Controller calls it at its units
boundary. Every trajectory the controller accepts — from the cache, the compute server,
the fallback or the trapezoid — passes :meth:`Cell.check` before it may move the robot
(a trajectory from the cache that passed the check of the same cell before — the same
scene, gripper state, robot and check code, :meth:`Cell.verdict_key` — carries that
verdict and is not checked again; in a cell that differs in anything it is checked
afresh). :meth:`Cell.plan` plans in the controller's process: before IPRETRAJ, or when the compute server (which plans after IPRETRAJ, the scene
in the request) cannot be used; docs/scene.md, *Planning on the compute server*.
"""

from __future__ import annotations

import hashlib
import json
import math
import threading

import numpy as np

from ..errors import InputError
from ..scene import (Box, CollisionRefused, Cylinder, Scene, Sphere, World, first_collision,
                     robot_collision_model)
from ..scene.plan import plan_motion

#: Planning budget (s of wall time) of one JPOS ... AVOID: OMPL stops the search then.
PLAN_BUDGET = 5.0


class Cell:
    """The scene around the controller's robot and the worlds built from it.

    Parameters
    ----------
    robot : robolang.robot.Robot
        The robot without a tool (the gripper is part of its collision model).
    scene : Scene, optional
        The starting cell (``--scene FILE``); default: the floor alone, clearance 0.
    seed : int
        Seed of the planner (the same program and seed plan the same paths).
    budget : float
        Planning budget per AVOID, s.
    """

    def __init__(self, robot, scene: Scene | None = None, *, seed: int = 0,
                 budget: float = PLAN_BUDGET):
        self.robot = robot
        self.scene = scene if scene is not None else Scene()
        self.seed = int(seed)
        self.budget = float(budget)
        self._models: dict = {}           # grip state -> CollisionModel
        self._building: dict = {}         # grip state -> (thread, result box): prepare()
        self._worlds: dict = {}           # (scene, grip) -> World (the last few)
        self._verdicts: dict = {}         # (scene, grip) -> verdict key (the last few)

    # ---------------------------------------------------------------- statements
    def box(self, name, x, y, z, dx, dy, dz, a=0.0) -> str:
        """BOX: a box centred at ``(x, y, z)`` mm with sizes ``(dx, dy, dz)`` mm, turned by
        ``a`` degrees about z; returns the trace text."""
        v = _mm(self, (x, y, z, dx, dy, dz), "BOX x y z dx dy dz")
        _sizes(v[3:], "BOX needs sizes dx dy dz")
        self.scene = self.scene.with_obstacle(
            Box(str(name), v[:3] / 1000.0, v[3:] / 1000.0, math.radians(_deg(a, "BOX a"))))
        return f"BOX {name} at {_fmt(v[:3])}, size {_fmt(v[3:])}, turned {float(a):.1f}"

    def cylinder(self, name, x, y, z, r, h) -> str:
        """CYLINDER: upright, its centre (half-way up) at ``(x, y, z)`` mm, radius ``r``
        and height ``h`` mm."""
        v = _mm(self, (x, y, z, r, h), "CYLINDER x y z r h")
        _sizes(v[3:], "CYLINDER needs a radius r and a height h")
        self.scene = self.scene.with_obstacle(Cylinder(str(name), v[:3] / 1000.0,
                                                       v[3] / 1000.0, v[4] / 1000.0))
        return f"CYLINDER {name} at {_fmt(v[:3])}, radius {v[3]:.1f}, height {v[4]:.1f}"

    def sphere(self, name, x, y, z, r) -> str:
        """SPHERE: centre ``(x, y, z)`` mm, radius ``r`` mm."""
        v = _mm(self, (x, y, z, r), "SPHERE x y z r")
        _sizes(v[3:], "SPHERE needs a radius r")
        self.scene = self.scene.with_obstacle(Sphere(str(name), v[:3] / 1000.0, v[3] / 1000.0))
        return f"SPHERE {name} at {_fmt(v[:3])}, radius {v[3]:.1f}"

    def remove(self, name) -> str:
        """REMOVE: take the obstacle ``name`` (any case) out of the scene."""
        gone = self.scene.get(str(name)).name
        self.scene = self.scene.without(gone)
        return f"REMOVE {gone}"

    def clearance(self, d) -> str:
        """CLEARANCE: every moving link keeps ``d`` mm (≥ 0) from every obstacle."""
        v = _mm(self, (d,), "CLEARANCE d")[0]
        if v < 0:
            raise InputError(f"CLEARANCE needs a distance >= 0 mm, got {v:g}")
        self.scene = self.scene.with_clearance(v / 1000.0)
        return f"CLEARANCE {v:.1f}"

    def floor(self, on) -> str:
        """FLOOR ON / FLOOR OFF: the half space z <= 0 of the base frame is an obstacle."""
        self.scene = self.scene.with_floor(bool(on))
        return f"FLOOR {'ON' if on else 'OFF'}"

    def drawing(self) -> dict:
        """The scene for the viewer (JSON-able, SI): ``{"obstacles": [...], "floor": bool,
        "clearance": m}``,
        each obstacle ``{"name", "shape": "box"|"cylinder"|"sphere", "centre"}`` with
        ``size`` and ``yaw``, ``radius`` and ``height``, or ``radius``."""
        out = []
        for o in self.scene.obstacles:
            d = {"name": o.name, "centre": [float(v) for v in o.centre]}
            if isinstance(o, Box):
                d.update(shape="box", size=[float(v) for v in o.size], yaw=float(o.yaw))
            elif isinstance(o, Cylinder):
                d.update(shape="cylinder", radius=float(o.radius), height=float(o.height))
            else:
                d.update(shape="sphere", radius=float(o.radius))
            out.append(d)
        return {"obstacles": out, "floor": bool(self.scene.floor),
                "clearance": float(self.scene.clearance)}

    # ---------------------------------------------------------------- checks
    def prepare(self, grip: float) -> None:
        """Begin building the collision model of the gripper at ``grip`` in a background
        thread (IPRETRAJ: it then overlaps the wait for the compute server's first answer,
        docs/performance.md, start-up). :meth:`world` takes it over; the model is the one
        :meth:`world` would build, so every check stays the same."""
        g = float(grip)
        if g in self._models or g in self._building:
            return
        box: dict = {}

        def build():
            try:
                box["model"] = _collision_model(self.robot, g)
            except BaseException:       # world() builds it again and raises there
                pass

        thread = threading.Thread(target=build, daemon=True, name="robolang-collision-model")
        self._building[g] = (thread, box)
        thread.start()

    def _model(self, grip: float):
        """The collision model of the gripper at ``grip``, built once (or by :meth:`prepare`)."""
        model = self._models.get(grip)
        if model is None:
            pending = self._building.pop(grip, None)
            if pending is not None:
                thread, box = pending
                while thread.is_alive():
                    thread.join(0.05)           # in steps: Ctrl-C reaches the waiting thread
                model = box.get("model")
            if model is None:
                model = _collision_model(self.robot, grip)
            self._models[grip] = model
        return model

    def world(self, grip: float) -> World:
        """The robot (gripper at ``grip``) in the current scene, built once per scene."""
        key = (self.scene, float(grip))
        w = self._worlds.get(key)
        if w is None:
            model = self._model(float(grip))
            if len(self._worlds) >= 8:
                self._worlds.pop(next(iter(self._worlds)))
            w = self._worlds[key] = World(model, self.scene)
        return w

    def verdict_key(self, grip: float) -> str:
        """What a stored "passed the collision check of this cell" depends on (64 hex
        digits): the check's code (:func:`robolang.control.cache.scene_check_hash`), the
        robot (its fingerprint), the gripper state and the scene — obstacles, floor and
        clearance, as :func:`robolang.server.messages.scene_to_arrays` writes them."""
        key = (self.scene, float(grip))
        got = self._verdicts.get(key)
        if got is None:
            from ..server.messages import scene_to_arrays
            from .cache import scene_check_hash
            params, arrays = scene_to_arrays(self.scene)
            h = hashlib.sha256(f"robolang-scene-verdict-v1|{scene_check_hash()}|"
                               f"{self.robot.fingerprint()}|{float(grip)!r}|".encode())
            h.update(json.dumps(params, sort_keys=True).encode())
            h.update(np.ascontiguousarray(arrays["obstacles"], dtype="<f8").tobytes())
            if len(self._verdicts) >= 8:
                self._verdicts.pop(next(iter(self._verdicts)))
            got = self._verdicts[key] = h.hexdigest()
        return got

    def check(self, q, t, grip: float) -> None:
        """Refuse a motion (samples ``q`` (m, n) at times ``t`` (m,), s) that touches an
        obstacle or the robot itself or enters the clearance, between samples too.

        Raises
        ------
        robolang.scene.CollisionRefused
            Its message gives the time within the motion (docs/scene.md).
        """
        hit = first_collision(self.world(grip), q, t=t)
        if hit is not None:
            raise CollisionRefused(hit)

    # ---------------------------------------------------------------- planning
    def plan(self, q_start, q_goal, t, speed: float, dt: float, grip: float):
        """A collision-free timed trajectory from ``q_start`` to ``q_goal`` (DH, (n,)).

        ``t`` None: the vias' shortest timing scaled by 100/``speed``; else the path is
        timed to last ``t`` s, and a ``t`` shorter than the shortest timing is refused
        with it as ``min_time``. Returns ``(trajectory, plan)``.

        Raises
        ------
        robolang.scene.PlanRefused
            Start or goal in collision, no path within the budget.
        MotionRefused
            ``t`` too short (``kind='velocity'``).
        """
        return plan_motion(self.robot, self.world(grip), q_start, q_goal, t=t, speed=speed,
                           dt=dt, seed=self.seed, budget_s=self.budget)


def collision_model(robot, grip: float):
    """The robot's collision model: a URDF robot's ``<collision>`` shapes
    (:func:`robolang.scene.collision.from_pinocchio`; its gripper is part of the file and
    does not move with GRIP), else the shapes of :func:`robot_collision_model`. The cell
    and the viewer's red links (robolang.viewer.cellview) both use it."""
    geometry = getattr(robot, "collision_geometry", None)
    if geometry is None:
        return robot_collision_model(robot, grip=grip)
    from ..scene.collision import from_pinocchio
    model, geom = geometry()
    links = [model.frames[g.parentFrame].name for g in geom.geometryObjects]  # URDF links
    return from_pinocchio(model, geom, links=links, q_ref=robot.home())


_collision_model = collision_model


def _mm(cell, values, what) -> np.ndarray:
    try:
        v = np.array([float(x) for x in values])
    except (TypeError, ValueError):
        raise InputError(f"{what} takes numbers (mm), got {values!r}") from None
    if not np.all(np.isfinite(v)) or np.any(np.abs(v) > 1e6):
        raise InputError(f"{what} takes finite lengths within 1e6 mm, got {v.tolist()}")
    return v


def _sizes(v, what) -> None:
    """Sizes of an obstacle, mm (shape (k,)): each must be > 0; the message speaks mm, as
    the program does (the scene model checks again in metres)."""
    if np.any(v <= 0):
        raise InputError(f"{what} > 0 mm, got {' '.join(f'{float(x):g}' for x in v)}")


def _deg(a, what) -> float:
    try:
        v = float(a)
    except (TypeError, ValueError):
        raise InputError(f"{what} takes an angle in degrees, got {a!r}") from None
    if not math.isfinite(v) or abs(v) > 3600.0:
        raise InputError(f"{what} takes an angle within 3600 degrees, got {v:g}")
    return v


def _fmt(v) -> str:
    return " ".join(f"{round(float(x), 1) + 0.0:.1f}" for x in v)
