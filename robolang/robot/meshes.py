"""The visual meshes of a URDF robot, loaded with yourdfpy for the viewer.

A robot built from a URDF (:class:`~robolang.robot.urdf_robot.URDFRobot`) keeps the URDF
text; its ``<visual>`` meshes are read from this machine only, never downloaded
(docs/viewer.md, *URDF robots*):

* ``package://PKG/PATH`` — from the installed ``example-robot-data`` descriptions (whose
  URDFs name their meshes ``package://example-robot-data/robots/…``), then from the
  directory of the URDF file and its parents (``DIR/PATH``, ``DIR/PKG/PATH``, …);
* a relative path or ``file://`` — relative to the URDF file's directory;
* anything else (``http://`` …) is not read: that link is drawn without its mesh.

The URDF's directory is :attr:`URDFRobot.urdf_dir` (set by ``URDFRobot.from_file`` and
kept in a Recording as ``robot_dir``). yourdfpy is part of the ``robots`` extra.
"""

from __future__ import annotations

import io
import logging
from pathlib import Path

import numpy as np

from ..errors import ModelError
from .descriptions import INSTALL_HINT

#: The sentence a missing yourdfpy gives.
MISSING_YOURDFPY = (f"drawing a URDF robot with its meshes needs yourdfpy; install it with: "
                    f"{INSTALL_HINT}")


def mesh_roots(robot) -> list[Path]:
    """Directories a ``package://`` mesh of ``robot`` is looked up in, in order."""
    roots = []
    try:
        from .descriptions import robots_dir
        roots.append(robots_dir().parents[1])      # …/share: holds example-robot-data/robots
    except ModelError:
        pass
    d = getattr(robot, "urdf_dir", "") or ""
    if d:
        p = Path(d)
        roots += [p, *list(p.parents)[:3]]
    return roots


def resolve_mesh(robot, fname: str) -> str | None:
    """The local file of a URDF mesh reference, or None when it is not on this machine
    (see the module docstring for the rules)."""
    roots = mesh_roots(robot)
    d = getattr(robot, "urdf_dir", "") or ""
    if fname.startswith("package://"):
        rest = fname[len("package://"):]
        pkg, _, tail = rest.partition("/")
        cands = [r / rest for r in roots] + [r / tail for r in roots]
    elif fname.startswith("file://"):
        cands = [Path(d) / fname[len("file://"):]] if d else [Path(fname[len("file://"):])]
    elif "://" in fname:
        return None
    else:
        p = Path(fname)
        cands = [p] if p.is_absolute() else ([Path(d) / p] if d else [])
    for c in cands:
        if c.is_file():
            return str(c)
    return None


def load_visual(robot):
    """The robot's URDF with its visual meshes as a ``yourdfpy.URDF``, or None for a robot
    without URDF text (a DH robot is drawn from its shapes).

    Raises
    ------
    ModelError
        yourdfpy is missing (:data:`MISSING_YOURDFPY`) or the URDF cannot be read.
    """
    text = getattr(robot, "urdf", None)
    if not isinstance(text, str):
        return None
    try:
        import yourdfpy
    except ImportError:
        raise ModelError(MISSING_YOURDFPY) from None
    missing: list[str] = []

    def handler(fname: str) -> str:
        path = resolve_mesh(robot, fname)
        if path is None:
            missing.append(fname)
            return "/nonexistent/" + Path(fname).name
        return path

    quiet = logging.getLogger("yourdfpy")
    level = quiet.level
    quiet.setLevel(logging.CRITICAL)      # its own warnings for the meshes we report below
    try:
        urdf = yourdfpy.URDF.load(io.BytesIO(text.encode("utf-8")), filename_handler=handler,
                                  build_scene_graph=True, load_meshes=True,
                                  build_collision_scene_graph=False, load_collision_meshes=False)
    except Exception as exc:  # yourdfpy raises a variety of parser errors
        raise ModelError(f"cannot read the URDF's visual meshes: {exc}") from None
    finally:
        quiet.setLevel(level)
    urdf.robolang_missing_meshes = tuple(dict.fromkeys(missing))
    return urdf


def cfg_map(robot, urdf) -> tuple[np.ndarray, np.ndarray]:
    """How the URDF's actuated joint vector follows the robot's: ``cfg = where(index ≥ 0,
    q[index], value)``.

    Returns
    -------
    index : ndarray, shape (A,), int
        Position in the robot's joint vector ``q (n,)`` of each of the URDF's actuated
        joints (``urdf.actuated_joint_names``), −1 for a joint that is not the arm's.
    value : ndarray, shape (A,)
        The locked value of the others (``robot.locked``; 0 when unnamed).
    """
    names = list(robot.names)
    locked = dict(getattr(robot, "locked", {}) or {})
    index = np.array([names.index(j) if j in names else -1 for j in urdf.actuated_joint_names],
                     dtype=int)
    value = np.array([float(locked.get(j, 0.0)) for j in urdf.actuated_joint_names])
    return index, value


def hand_joints(robot, urdf) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The URDF's own hand: its actuated joints that are not the arm's and hang beyond the
    arm's last joint (the Panda's fingers), which the viewer opens and closes with the
    gripper state instead of drawing the primitive gripper.

    Returns
    -------
    mask : ndarray, shape (A,), bool
        Per actuated joint (``urdf.actuated_joint_names``): a hand joint.
    closed, opened : ndarray, shape (A,)
        Its value for a closed gripper (the lower limit) and an open one (the upper limit).
    """
    joints = urdf.joint_map
    by_child = {j.child: j for j in joints.values()}
    last = next((joints[n].child for n in reversed(robot.names) if n in joints), None)
    arm = set(robot.names)

    def beyond_arm(link: str) -> bool:
        seen = set()
        while link is not None and link not in seen:
            if link == last:
                return True
            seen.add(link)
            j = by_child.get(link)
            link = None if j is None else j.parent
        return False

    names = list(urdf.actuated_joint_names)
    mask = np.array([n not in arm and beyond_arm(joints[n].parent) for n in names], dtype=bool)
    lo = np.array([float(joints[n].limit.lower) if joints[n].limit is not None
                   and joints[n].limit.lower is not None else 0.0 for n in names])
    hi = np.array([float(joints[n].limit.upper) if joints[n].limit is not None
                   and joints[n].limit.upper is not None else 0.0 for n in names])
    return mask, lo, hi
