"""Geometry for drawing a robot: its parts (from the robot layer), quaternions, workspace.

A robot's shapes are the robot layer's (:mod:`robolang.robot.shapes`: every robot class
says what it looks like through ``robot.shapes()``), so nothing here is specific to one
robot: :func:`robot_parts` and :func:`linkage_parts` are that description's rigid and
linkage parts, :func:`linkage_poses` poses the linkage for a batch of frames. This module
adds the viewer's own geometry: rotation ↔ quaternion and the workspace outline.
"""

from __future__ import annotations

import numpy as np

from ..robot.shapes import (COLORS, Part, joint_frame_index, link_radius, link_segments,
                            part_world_poses, robot_scale, rotx, segment_pose)


def robot_parts(robot) -> list[Part]:
    """All rigidly attached parts of the robot's drawing (``robot.shapes().parts``)."""
    return robot.shapes().parts


def linkage_parts(robot) -> list[Part]:
    """Parts posed from several frames (the IRB-6's parallelogram); ``frame = −1``."""
    return robot.shapes().linkage


def linkage_poses(robot, frames: np.ndarray) -> dict[str, np.ndarray]:
    """World poses ``name -> (N, 4, 4)`` of the linkage parts for frames ``(N, n+2, 4, 4)``."""
    return robot.shapes().linkage_poses(frames)


def quat_wxyz(R) -> np.ndarray:
    """Unit quaternions ``(w, x, y, z)`` of rotation matrices (Shepperd's method).

    Parameters
    ----------
    R : array_like, shape (..., 3, 3)

    Returns
    -------
    ndarray, shape (..., 4), with ``w ≥ 0``.
    """
    R = np.asarray(R, dtype=float)
    m00, m11, m22 = R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]
    tr = m00 + m11 + m22
    cand = np.stack([
        np.stack([1 + tr, R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0],
                  R[..., 1, 0] - R[..., 0, 1]], -1),
        np.stack([R[..., 2, 1] - R[..., 1, 2], 1 + m00 - m11 - m22,
                  R[..., 0, 1] + R[..., 1, 0], R[..., 0, 2] + R[..., 2, 0]], -1),
        np.stack([R[..., 0, 2] - R[..., 2, 0], R[..., 0, 1] + R[..., 1, 0],
                  1 - m00 + m11 - m22, R[..., 1, 2] + R[..., 2, 1]], -1),
        np.stack([R[..., 1, 0] - R[..., 0, 1], R[..., 0, 2] + R[..., 2, 0],
                  R[..., 1, 2] + R[..., 2, 1], 1 - m00 - m11 + m22], -1),
    ], -2)  # (..., 4, 4): row j is 4·q_j·q
    j = np.argmax(np.stack([tr, m00, m11, m22], -1), axis=-1)
    q = np.take_along_axis(cand, j[..., None, None], axis=-2)[..., 0, :]
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    return q * np.where(q[..., :1] < 0, -1.0, 1.0)


def quat_to_matrix(wxyz) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` of unit quaternions ``(..., 4)`` (w, x, y, z)."""
    w, x, y, z = np.moveaxis(np.asarray(wxyz, dtype=float), -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def workspace_points(robot, count: int = 20000, seed: int = 0) -> np.ndarray:
    """Tool positions ``(M, 3)`` at random joint values inside the joint limits.

    Joint values are drawn uniformly in :meth:`dh_bounds` (±π where unbounded)
    and kept where :meth:`limit_coords` lies inside ``qlim`` — the reachable
    workspace as a point cloud (reproducible: fixed seed).
    """
    lo, hi = robot.dh_bounds()
    span = np.where(robot.sigma == 1, 0.5 * robot_scale(robot), np.pi)
    lo = np.where(np.isfinite(lo), lo, -span)
    hi = np.where(np.isfinite(hi), hi, span)
    rng = np.random.default_rng(seed)
    q = rng.uniform(lo, hi, size=(count, robot.n))
    # half of the samples on a face of the joint box: the workspace boundary is
    # the image of the faces (and of singular sets), so the outline gets sharp
    face = np.arange(count) % 2 == 1
    j = rng.integers(0, robot.n, face.sum())
    q[np.flatnonzero(face), j] = np.where(rng.random(face.sum()) < 0.5, lo[j], hi[j])
    c = robot.limit_coords(q)
    ok = np.all((c >= robot.qlim[0] - 1e-12) & (c <= robot.qlim[1] + 1e-12), axis=1)
    return robot.fkine(q[ok])[:, :3, 3]


def workspace_profile(robot, count: int = 40000, bins: int = 72, seed: int = 0) -> np.ndarray:
    """Outer boundary of the reachable workspace in the arm plane, ``(K, 2)`` as ``(ρ, z)``.

    The tool positions of :func:`workspace_points`, in the base frame, are mapped
    to the half plane ``ρ = √(x² + y²)``, ``z`` (the workspace of an arm whose
    first joint turns about the base z axis is this region swept about z). Around
    the centroid of that region, the farthest point in each of ``bins`` angular
    sectors is kept; in angle order they outline the region (exact for a region
    that is star-shaped about its centroid, a close outline otherwise).
    """
    p = workspace_points(robot, count, seed)
    p = (p - robot.base[:3, 3]) @ robot.base[:3, :3]       # into the base frame
    rz = np.column_stack([np.hypot(p[:, 0], p[:, 1]), p[:, 2]])
    c = rz.mean(axis=0)
    d = rz - c
    ang = np.arctan2(d[:, 1], d[:, 0])
    k = np.minimum(((ang + np.pi) / (2 * np.pi) * bins).astype(int), bins - 1)
    r = np.hypot(d[:, 0], d[:, 1])
    order = np.lexsort((-r, k))                             # by sector, farthest first
    first = order[np.r_[True, k[order][1:] != k[order][:-1]]]
    return rz[first]


def workspace_outline(robot, *, meridians: int = 13, count: int = 40000) -> np.ndarray:
    """Line segments ``(S, 2, 3)`` (world) drawing the workspace limits.

    The :func:`workspace_profile` revolved to ``meridians`` azimuths across the
    first joint's range (±π when unlimited), plus the circles swept by the
    profile's farthest and highest points over that range.
    """
    prof = workspace_profile(robot, count)
    lo, hi = robot.dh_bounds()[:, 0]
    if robot.sigma[0] or not (np.isfinite(lo) and np.isfinite(hi)) or hi - lo >= 2 * np.pi:
        lo, hi = -np.pi, np.pi
    az = np.linspace(lo, hi, meridians)
    loop = np.vstack([prof, prof[:1]])                     # closed (ρ, z) polygon
    pts = np.stack([np.cos(az)[:, None] * loop[None, :, 0], np.sin(az)[:, None] * loop[None, :, 0],
                    np.broadcast_to(loop[:, 1], (meridians, len(loop)))], -1)  # (A, K+1, 3)
    segs = [np.stack([pts[:, :-1], pts[:, 1:]], 2).reshape(-1, 2, 3)]
    arc = np.linspace(lo, hi, 90)
    for j in (np.argmax(prof[:, 0]), np.argmax(prof[:, 1])):
        rho, z = prof[j]
        ring = np.column_stack([rho * np.cos(arc), rho * np.sin(arc), np.full_like(arc, z)])
        segs.append(np.stack([ring[:-1], ring[1:]], 1))
    local = np.concatenate(segs)
    return local @ robot.base[:3, :3].T + robot.base[:3, 3]


__all__ = ["COLORS", "Part", "joint_frame_index", "link_radius", "link_segments",
           "linkage_parts", "linkage_poses", "part_world_poses", "quat_to_matrix", "quat_wxyz",
           "robot_parts", "robot_scale", "rotx", "segment_pose", "workspace_outline",
           "workspace_points", "workspace_profile"]
