"""The cell of a run at each moment, and which links of the robot to draw red.

A run records its cell as ``"scene"`` markers (the cell from the marker's time ``t``
on; docs/scene.md, *The viewer*). :class:`CellView` rebuilds a
:class:`robolang.scene.World` for each recorded cell once (per gripper state) and,
for one displayed sample, returns the viewer part names of the links that touch an
obstacle, come closer to one than the clearance, or touch another link
(docs/viewer.md, *The cell*). It runs per displayed frame, never per recorded sample.
"""

from __future__ import annotations

import numpy as np

from ..errors import ModelError

#: Colour of a link in collision or inside the clearance.
RED = (230, 20, 20)


def scene_markers(markers) -> list[dict]:
    """The ``"scene"`` markers of a run in the order they were recorded."""
    return [m for m in markers if m.get("kind") == "scene"]


def scene_at(scenes, t: float) -> int:
    """Index in ``scenes`` of the cell at time ``t`` (s): the last marker whose ``t``
    (0 when absent) is at or before it; −1 when there is none."""
    k = -1
    for i, m in enumerate(scenes):
        if float(m.get("t", 0.0)) <= t + 1e-9:
            k = i
    return k


def scene_of(marker):
    """The :class:`robolang.scene.Scene` of a ``"scene"`` marker (SI units)."""
    from ..scene import Box, Cylinder, Scene, Sphere

    obs = []
    for o in marker.get("obstacles", ()):
        shape, name, c = o.get("shape"), str(o.get("name", "")), tuple(o["centre"])
        if shape == "box":
            obs.append(Box(name, c, tuple(o["size"]), float(o.get("yaw", 0.0))))
        elif shape == "cylinder":
            obs.append(Cylinder(name, c, float(o["radius"]), float(o["height"])))
        elif shape == "sphere":
            obs.append(Sphere(name, c, float(o["radius"])))
    return Scene(tuple(obs), bool(marker.get("floor", True)),
                 float(marker.get("clearance", 0.0)))


class CellView:
    """Red links of one robot against the cells of one run.

    Parameters
    ----------
    robot : robolang.robot.Robot
        The robot the viewer draws. Its collision model is the cell's
        (:func:`robolang.control.cell.collision_model`): the viewer's shapes of a DH robot,
        whose red parts are the viewer parts of the red links; a URDF robot's
        ``<collision>`` shapes, whose red parts are the URDF link names themselves (a
        :class:`robolang.viewer.scene.MeshRobotView` draws those links red).
    """

    def __init__(self, robot):
        self.robot = robot
        self.available = True
        #: why there are no red links (the collision model could not be built), or None
        self.unavailable = None
        #: parts are link names (URDF robots) rather than the shapes' own names
        self._by_link = getattr(robot, "collision_geometry", None) is not None
        self._models: dict = {}    # grip state -> CollisionModel
        self._worlds: dict = {}    # (id of the scene marker, grip state) -> (marker, World)
        self._names: dict = {}     # grip state -> (links (G,), shape names (G,))

    def _world(self, marker, grip: float):
        from ..control.cell import collision_model
        from ..scene import World

        key = (id(marker), grip)
        hit = self._worlds.get(key)
        if hit is not None and hit[0] is marker:
            return hit[1]
        model = self._models.get(grip)
        if model is None:
            model = self._models[grip] = collision_model(self.robot, grip)
            links = np.array(model.links, dtype=object)
            self._names[grip] = (links, links if self._by_link else
                                 np.array([g.name for g in model.geometry.geometryObjects],
                                          dtype=object))
        if len(self._worlds) >= 8:
            self._worlds.pop(next(iter(self._worlds)))
        w = World(model, scene_of(marker), threads=1)
        self._worlds[key] = (marker, w)
        return w

    def red_parts(self, marker, q, grip: float) -> frozenset:
        """Viewer part names (:func:`robolang.viewer.geometry.robot_parts` and
        ``linkage_parts``) of every link with a shape in collision or inside the
        clearance at joint values ``q (n,)``.

        ``grip`` ≥ 0.5 is the closed gripper's model, else the open one's.
        """
        if not self.available:
            return frozenset()
        g = 1.0 if float(grip) >= 0.5 else 0.0
        try:
            w = self._world(marker, g)
        except ModelError as exc:   # e.g. a URDF whose collision meshes are not here
            self.available, self.unavailable = False, str(exc)
            return frozenset()
        bad = w.violating_shapes(np.asarray(q, dtype=float))
        if not bad.any():
            return frozenset()
        links, names = self._names[g]
        return frozenset(names[np.isin(links, links[bad])])

    def links_of(self, parts) -> frozenset:
        """The link names (docs/scene.md) of the viewer parts ``parts``."""
        out = set()
        for links, names in self._names.values():
            out |= set(links[np.isin(names, list(parts))])
        return frozenset(out)
