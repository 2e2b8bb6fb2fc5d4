"""URDF export of a DH robot.

Joint frames are those of :func:`robolang.robot.dynamics.link_fixed_transforms`
(the same frames the Pinocchio model uses): joint i turns about (or slides
along) z of its frame. Each link carries its inertial data and a cylinder from
its joint to the next one as visual geometry; a fixed ``tool`` link sits at the
tool transform.
"""

from __future__ import annotations

from xml.sax.saxutils import quoteattr

import numpy as np

from .dynamics import link_fixed_transforms


def rpy_from_matrix(R: np.ndarray) -> np.ndarray:
    """URDF roll–pitch–yaw of a rotation, ``R = Rz(yaw)·Ry(pitch)·Rx(roll)`` (the URDF specification)."""
    pitch = np.arctan2(-R[2, 0], np.hypot(R[0, 0], R[1, 0]))
    if np.hypot(R[0, 0], R[1, 0]) < 1e-12:  # gimbal lock: put it all in roll
        return np.array([np.arctan2(-R[1, 2], R[1, 1]), pitch, 0.0])
    return np.array([np.arctan2(R[2, 1], R[2, 2]), pitch, np.arctan2(R[1, 0], R[0, 0])])


def _num(v) -> str:
    """Shortest round-tripping decimal form of a float."""
    return repr(float(v))


def _origin(T: np.ndarray) -> str:
    xyz = " ".join(repr(float(v)) for v in T[:3, 3])
    rpy = " ".join(repr(float(v)) for v in rpy_from_matrix(T[:3, :3]))
    return f'<origin xyz="{xyz}" rpy="{rpy}"/>'


def _segment_visual(p: np.ndarray, radius: float, rgba: str) -> str:
    """A cylinder from the frame origin to ``p`` (3,), or nothing if ``p`` is ~0."""
    length = float(np.linalg.norm(p))
    if length < 1e-6:
        return ""
    z = p / length
    x = np.cross([0.0, 1.0, 0.0], z) if abs(z[1]) < 0.9 else np.cross([1.0, 0.0, 0.0], z)
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    T[:3, 3] = p / 2
    return (f'<visual>{_origin(T)}<geometry><cylinder radius="{radius}" length="{_num(length)}"/>'
            f'</geometry><material name="link"><color rgba="{rgba}"/></material></visual>')


def robot_to_urdf(robot, *, radius: float = 0.04, rgba: str = "0.93 0.55 0.13 1") -> str:
    """Write ``robot`` as a URDF string (metres, radians, kg).

    Parameters
    ----------
    robot : Robot
    radius : float
        Radius of the cylinders drawn along the links (m).
    rgba : str
        Colour of the links.
    """
    placements, body = link_fixed_transforms(robot.dh, robot.convention)
    lo, hi = robot.dh_bounds()
    out = ['<?xml version="1.0"?>', f"<robot name={quoteattr(robot.name)}>",
           '<link name="base_link"/>']
    if not np.allclose(robot.base, np.eye(4)):
        out[-1] = '<link name="world"/>'
        out.append(f'<joint name="base" type="fixed"><parent link="world"/>'
                   f'<child link="base_link"/>{_origin(robot.base)}</joint>')
        out.append('<link name="base_link"/>')
    parent = "base_link"
    for i in range(robot.n):
        child = f"link{i + 1}"
        kind = "prismatic" if robot.sigma[i] else "revolute"
        effort = robot.tau_max[i] if np.isfinite(robot.tau_max[i]) else 1e6
        vel = robot.qd_max[i] if np.isfinite(robot.qd_max[i]) else 1e3
        lower = lo[i] if np.isfinite(lo[i]) else -1e3
        upper = hi[i] if np.isfinite(hi[i]) else 1e3
        out.append(f'<joint name={quoteattr(robot.names[i])} type="{kind}">'
                   f'<parent link="{parent}"/><child link="{child}"/>{_origin(placements[i])}'
                   f'<axis xyz="0 0 1"/><limit lower="{_num(lower)}" upper="{_num(upper)}" '
                   f'effort="{_num(effort)}" velocity="{_num(vel)}"/></joint>')
        B = body[i]
        c = B[:3, :3] @ robot.com[i] + B[:3, 3]
        I = B[:3, :3] @ robot.link_inertia[i] @ B[:3, :3].T
        m = max(float(robot.mass[i]), 1e-6)  # URDF consumers reject zero mass
        inertial = (f'<inertial><origin xyz="{" ".join(repr(float(v)) for v in c)}" rpy="0 0 0"/>'
                    f'<mass value="{_num(m)}"/><inertia ixx="{_num(I[0, 0])}" ixy="{_num(I[0, 1])}" '
                    f'ixz="{_num(I[0, 2])}" iyy="{_num(I[1, 1])}" iyz="{_num(I[1, 2])}" izz="{_num(I[2, 2])}"/>'
                    f'</inertial>')
        nxt = (placements[i + 1] if robot.convention == "modified" and i + 1 < robot.n
               else body[i] if i + 1 < robot.n else body[i] @ robot.tool)
        out.append(f'<link name="{child}">{inertial}'
                   f'{_segment_visual(nxt[:3, 3], radius, rgba)}</link>')
        parent = child
    tool = robot.tool if robot.convention == "modified" else body[-1] @ robot.tool
    out.append(f'<joint name="tool_joint" type="fixed"><parent link="{parent}"/>'
               f'<child link="tool"/>{_origin(tool)}</joint>')
    out.append('<link name="tool"/>')
    out.append("</robot>")
    return "\n".join(out) + "\n"
