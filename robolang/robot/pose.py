"""Targets of 6-axis robots: ``x y z a b c`` in KUKA's convention, and target forms.

The orientation ``a b c`` is a rotation ``a`` about z, then ``b`` about the new y, then
``c`` about the new x (intrinsic z–y′–x″)::

    R = Rz(a)·Ry(b)·Rx(c)

so ``(0, 0, π)`` is the tool pointing straight down (its z axis along −z of the world).
SI units and radians here; the language's millimetres and degrees are converted at the
Controller (docs/robots.md, "Pose convention", has a worked example).

Gimbal lock: at ``b = ±π/2`` only ``a ∓ c`` is determined; :func:`xyzabc_from_pose` then
returns ``c = 0`` and the whole rotation about the world's vertical in ``a``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError

#: ``|cos b|`` below which :func:`xyzabc_from_pose` treats the pose as gimbal-locked.
GIMBAL_EPS = 1e-10


@dataclass(frozen=True)
class TargetForm:
    """Names and SI units (``"m"``, ``"rad"``) of the components of a robot's target."""

    names: tuple[str, ...]
    units: tuple[str, ...]
    #: Index of the component that is a turn about the base's vertical (KUKA's ``a``), or
    #: None: a work frame turned by φ about z (BASE) adds φ to it (docs/robots.md).
    azimuth: int | None = None
    #: Indices of the components that are angles of a full turn (KUKA's ``a`` and ``c``):
    #: the language shows them in (−180°, 180°], a value within 0.05° above −180° as
    #: its equal near +180° (docs/robots.md), so that rounding never flips the sign.
    periodic: tuple = ()

    def __len__(self) -> int:
        return len(self.names)


#: The target of a 6-axis robot: position and KUKA angles.
XYZABC = TargetForm(("x", "y", "z", "a", "b", "c"), ("m", "m", "m", "rad", "rad", "rad"),
                    azimuth=3, periodic=(3, 5))


def pose_from_xyzabc(v) -> np.ndarray:
    """Homogeneous poses of targets ``x y z a b c`` (m, rad).

    Parameters
    ----------
    v : array_like, shape (6,) or (N, 6)

    Returns
    -------
    T : ndarray, shape (4, 4) or (N, 4, 4)
        ``T[:3, :3] = Rz(a)·Ry(b)·Rx(c)``, ``T[:3, 3] = (x, y, z)``.
    """
    a = np.asarray(v, dtype=float)
    if a.shape[-1:] != (6,) or a.ndim not in (1, 2):
        raise InputError(f"a target x y z a b c must have shape (6,) or (N, 6), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputError("a target x y z a b c contains a non-finite value")
    single = a.ndim == 1
    a = np.atleast_2d(a)
    ca, sa = np.cos(a[:, 3]), np.sin(a[:, 3])
    cb, sb = np.cos(a[:, 4]), np.sin(a[:, 4])
    cc, sc = np.cos(a[:, 5]), np.sin(a[:, 5])
    T = np.zeros((a.shape[0], 4, 4))
    T[:, 0, 0], T[:, 0, 1], T[:, 0, 2] = ca * cb, ca * sb * sc - sa * cc, ca * sb * cc + sa * sc
    T[:, 1, 0], T[:, 1, 1], T[:, 1, 2] = sa * cb, sa * sb * sc + ca * cc, sa * sb * cc - ca * sc
    T[:, 2, 0], T[:, 2, 1], T[:, 2, 2] = -sb, cb * sc, cb * cc
    T[:, :3, 3] = a[:, :3]
    T[:, 3, 3] = 1.0
    return T[0] if single else T


def xyzabc_from_pose(T) -> np.ndarray:
    """Targets ``x y z a b c`` (m, rad) of homogeneous poses; the inverse of
    :func:`pose_from_xyzabc`.

    ``b ∈ [−π/2, π/2]``, ``a, c ∈ (−π, π]``. Where ``|cos b| < GIMBAL_EPS`` (b at ±90°),
    ``c = 0`` and ``a`` carries the rotation about the vertical.

    Parameters
    ----------
    T : array_like, shape (4, 4) or (N, 4, 4)

    Returns
    -------
    v : ndarray, shape (6,) or (N, 6)
    """
    from ._arrays import batch_poses
    Tb, single = batch_poses(T)
    R = Tb[:, :3, :3]
    cb = np.hypot(R[:, 0, 0], R[:, 1, 0])
    b = np.arctan2(-R[:, 2, 0], cb)
    lock = cb < GIMBAL_EPS
    a = np.where(lock, np.arctan2(-R[:, 0, 1], R[:, 1, 1]), np.arctan2(R[:, 1, 0], R[:, 0, 0]))
    c = np.where(lock, 0.0, np.arctan2(R[:, 2, 1], R[:, 2, 2]))
    out = np.column_stack([Tb[:, :3, 3], a, b, c])
    return out[0] if single else out
