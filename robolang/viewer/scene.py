"""Scene nodes of one robot in a viser scene (the actual robot or its reference ghost).

Node layout under a prefix (``/actual`` or ``/reference``)::

    {prefix}/frame{k}            k = 0 … n+1, posed at fkine_all(q)[k] (world)
    {prefix}/frame{k}/{part}     the parts of robot.shapes(), constant local pose
    {prefix}/{linkage}           linkage parts (the IRB-6's lever, crank, rod), world pose per update

The frame nodes are siblings (not nested), so a frame node's pose *is* the link's
world pose — the property the unit tests check against ``robot.fkine_all``.
"""

from __future__ import annotations

import numpy as np

from . import geometry as geo

#: Colour and opacity of the translucent reference ghost.
GHOST_COLOR = (70, 140, 255)
GHOST_OPACITY = 0.35
#: The ghost's parts are this much smaller than the robot's, so that a ghost that
#: coincides with the robot (perfect tracking) hides inside it instead of z-fighting.
GHOST_SHRINK = 0.94


def _add_part(scene, name: str, part: geo.Part, color, opacity, shrink: float = 1.0):
    T = part.pose
    size = tuple(shrink * v for v in part.size)
    kw = dict(color=color, opacity=opacity, wxyz=geo.quat_wxyz(T[:3, :3]), position=T[:3, 3],
              cast_shadow=False, receive_shadow=False)
    if part.kind == "box":
        return scene.add_box(name, dimensions=size, **kw)
    if part.kind == "cylinder":
        return scene.add_cylinder(name, radius=size[0], height=size[1], radial_segments=24, **kw)
    return scene.add_icosphere(name, radius=size[0], **kw)


class RobotView:
    """The nodes of one robot drawing and their update from joint values.

    Parameters
    ----------
    scene : viser.SceneApi
    robot : Robot
    prefix : str
        Scene path, e.g. ``"/actual"``.
    ghost : bool
        Draw translucent in :data:`GHOST_COLOR` (the reference) instead of the part colours.
    """

    def __init__(self, scene, robot, prefix: str, *, ghost: bool = False):
        self.robot = robot
        self.prefix = prefix
        self.shapes = robot.shapes()       # the robot layer's description, built once
        self.parts = self.shapes.parts
        self.linkages = self.shapes.linkage
        self.root = scene.add_frame(prefix, show_axes=False)
        self.frames = [scene.add_frame(f"{prefix}/frame{k}", show_axes=False)
                       for k in range(robot.n + 2)]
        color = (lambda p: GHOST_COLOR) if ghost else (lambda p: geo.COLORS[p.role])
        opacity = GHOST_OPACITY if ghost else None
        shrink = GHOST_SHRINK if ghost else 1.0
        self.part_nodes = {p.name: _add_part(scene, f"{prefix}/frame{p.frame}/{p.name}", p,
                                             color(p), opacity, shrink) for p in self.parts}
        self.linkage_nodes = {p.name: _add_part(scene, f"{prefix}/{p.name}", p, color(p),
                                                opacity, shrink) for p in self.linkages}
        self._movable = [p for p in self.parts if np.any(p.open_shift)]
        self._colors = {p.name: color(p) for p in self.parts + self.linkages}
        self.red: frozenset = frozenset()
        self.q = None

    def set_red(self, names, color) -> None:
        """Draw the parts ``names`` (part or linkage names) in ``color``, the others in
        their own colours; only the parts whose colour changes are sent."""
        names = frozenset(names)
        nodes = {**self.part_nodes, **self.linkage_nodes}
        for name in names ^ self.red:
            if name in nodes:
                nodes[name].color = color if name in names else self._colors[name]
        self.red = names

    @property
    def visible(self) -> bool:
        return self.root.visible

    @visible.setter
    def visible(self, value: bool) -> None:
        self.root.visible = bool(value)

    def set_state(self, q, grip: float = 1.0) -> None:
        """Pose every node for joint values ``q (n,)`` (DH, rad/m) and gripper state ``grip``."""
        q = np.asarray(q, dtype=float).reshape(self.robot.n)
        frames = self.robot.fkine_all(q[None])          # (1, n+2, 4, 4)
        wxyz = geo.quat_wxyz(frames[0, :, :3, :3])      # (n+2, 4)
        for node, T, w in zip(self.frames, frames[0], wxyz):
            node.position = T[:3, 3]
            node.wxyz = w
        for p in self._movable:
            self.part_nodes[p.name].position = p.pose[:3, 3] + (1.0 - float(grip)) * p.open_shift
        for name, T in self.shapes.linkage_poses(frames).items():
            node = self.linkage_nodes[name]
            node.position = T[0, :3, 3]
            node.wxyz = geo.quat_wxyz(T[0, :3, :3])
        self.q = q
