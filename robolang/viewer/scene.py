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
    shapes : robolang.robot.shapes.Shapes, optional
        The parts to draw; default ``robot.shapes()``.
    """

    def __init__(self, scene, robot, prefix: str, *, ghost: bool = False, shapes=None):
        self.robot = robot
        self.prefix = prefix
        # the robot layer's description (robot.shapes()), built once
        self.shapes = robot.shapes() if shapes is None else shapes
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
        if self.root.visible != bool(value):   # sent to the browsers only when it changes
            self.root.visible = bool(value)

    def set_state(self, q, grip: float = 1.0) -> None:
        """Pose every node for joint values ``q (n,)`` (DH, rad/m) and gripper state ``grip``."""
        q = np.asarray(q, dtype=float).reshape(self.robot.n)
        frames = self.robot.fkine_all(q[None])          # (1, n+2, 4, 4)
        wxyz = geo.quat_wxyz(frames[0, :, :3, :3])      # (n+2, 4)
        self.world = frames[0]                          # (n+2, 4, 4), the last pose drawn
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


class MeshRobotView(RobotView):
    """A URDF robot drawn with its visual meshes (viser's ``ViserUrdf`` on yourdfpy).

    The frame nodes are those of :class:`RobotView` (posed at ``fkine_all``) and carry only
    the gripper (the parts on the tool frame); the meshes hang under ``{prefix}/mesh``,
    posed at the robot's base, and follow the URDF's actuated joints (the arm's from ``q``,
    the others at their locked values, :func:`robolang.robot.meshes.cfg_map`). A URDF with
    its own hand (:func:`robolang.robot.meshes.hand_joints`: the Panda's fingers) gets no
    primitive gripper; its hand joints go from their upper limit (open, grip 0) to their
    lower one (closed, grip 1).

    Parameters
    ----------
    server : viser.ViserServer
    robot : URDFRobot
    prefix : str
    urdf : yourdfpy.URDF
        From :func:`robolang.robot.meshes.load_visual` (the actual robot and its ghost
        may share one).
    ghost : bool
        The reference ghost: the meshes in translucent :data:`GHOST_COLOR`. Meshes cannot
        be drawn thinner, so the viewer shows this ghost only where it stands apart from
        the robot (docs/viewer.md, *URDF robots*).
    """

    def __init__(self, server, robot, prefix: str, urdf, *, ghost: bool = False):
        from viser.extras import ViserUrdf

        from ..robot.meshes import cfg_map
        from ..robot.shapes import Shapes

        from ..robot.meshes import hand_joints

        tool = robot.n + 1
        shapes = robot.shapes()
        self._hand, self._hand_closed, self._hand_open = hand_joints(robot, urdf)
        # a URDF with its own hand (the Panda) shows the gripper state with it; any other
        # gets the primitive gripper on the tool frame
        grip = [] if self._hand.any() else [p for p in shapes.parts if p.frame == tool]
        super().__init__(server.scene, robot, prefix, ghost=ghost,
                         shapes=Shapes(grip, link_names=shapes.link_names))
        base = np.asarray(robot.base, dtype=float)
        self.mesh_root = server.scene.add_frame(f"{prefix}/mesh", show_axes=False,
                                                position=base[:3, 3],
                                                wxyz=geo.quat_wxyz(base[:3, :3]))
        color = (*GHOST_COLOR, GHOST_OPACITY) if ghost else None
        self.urdf = ViserUrdf(server, urdf, root_node_name=f"{prefix}/mesh",
                              mesh_color_override=color)
        self._cfg_index, self._cfg_value = cfg_map(robot, urdf)
        self.missing_meshes = tuple(getattr(urdf, "robolang_missing_meshes", ()))
        self._yourdf, self._scene_api, self._cfg = urdf, server.scene, None
        #: URDF link name -> its red copy (built the first time the link is red)
        self.red_nodes: dict = {}
        self.red_links: frozenset = frozenset()

    def set_red(self, names, color) -> None:
        """Draw the URDF links ``names`` (and gripper parts of that name) in ``color``.

        The meshes keep their own materials: a link is drawn red by a copy of its visual
        meshes in ``color``, 1.5 % larger about their centre so that it covers the link
        (docs/viewer.md, *URDF robots*), shown while the link is red and posed with it."""
        super().set_red(names, color)
        names = frozenset(names)
        for link in names ^ self.red_links:
            node = self.red_nodes.get(link)
            if node is None and link in names:
                node = self._red_node(link, color)
            if node is not None:
                node.visible = link in names
        self.red_links = names
        self._pose_red()

    def _red_node(self, link: str, color):
        """The red copy of ``link``'s visual meshes, in the link's frame (None: no mesh)."""
        import trimesh

        scene = self._yourdf.scene
        if scene is None:
            return None
        parents = scene.graph.transforms.parents
        parts = []
        for name, mesh in scene.geometry.items():
            if parents.get(name) == link and isinstance(mesh, trimesh.Trimesh):
                m = mesh.copy()
                m.apply_transform(self._yourdf.get_transform(name, link))
                parts.append(m)
        if not parts:
            self.red_nodes[link] = None
            return None
        m = trimesh.util.concatenate(parts)
        c = m.bounding_box.centroid
        vertices = c + 1.015 * (m.vertices - c)
        node = self.red_nodes[link] = self._scene_api.add_mesh_simple(
            f"{self.prefix}/mesh/red/{link}", vertices, m.faces, color=tuple(color))
        return node

    def _pose_red(self) -> None:
        """Pose the shown red copies at their links (the base frame of the mesh root)."""
        if not self.red_links or self._cfg is None:
            return
        self._yourdf.update_cfg(self._cfg)      # the ghost may share this URDF object
        base = self._yourdf.base_link
        for link in self.red_links:
            node = self.red_nodes.get(link)
            if node is not None:
                T = self._yourdf.get_transform(link, base)
                node.position = T[:3, 3]
                node.wxyz = geo.quat_wxyz(T[:3, :3])

    def set_state(self, q, grip: float = 1.0) -> None:
        """Pose the frames and gripper (:meth:`RobotView.set_state`) and the meshes."""
        super().set_state(q, grip)
        idx = self._cfg_index
        cfg = np.where(idx >= 0, self.q[np.maximum(idx, 0)], self._cfg_value)
        g = float(grip)
        cfg = np.where(self._hand, g * self._hand_closed + (1.0 - g) * self._hand_open, cfg)
        self.urdf.update_cfg(cfg)
        self._cfg = cfg
        self._pose_red()
