"""Paul's drive transform (R. P. Paul, *Robot Manipulators*, 1981, ch. 5; docs/motion.md).

A move from pose ``TA`` to pose ``TB`` is one translation and two rotations,

    D(r) = Tr(r·x, r·y, r·z) · Ra(r·θ about k(ψ)) · Ro(r·φ about z),   T(r) = TA·D(r),

with ``k(ψ) = (−sin ψ, cos ψ, 0)``. ``Ra`` turns the approach vector (z axis) of ``TA``
into that of ``TB``, ``Ro`` then turns the gripper about its approach vector. The rotations
are standard axis–angle (Rodrigues) rotations (the thesis' printed ``Ra`` has two typos).
"""

from __future__ import annotations

import numpy as np

from robolang.errors import InputError

__all__ = ["drive_params", "drive_transform", "drive_matrix", "drive_rows", "rows_to_poses",
           "check_pose"]


def check_pose(T, name="pose", *, batch=False) -> np.ndarray:
    """Validate a homogeneous transform (or a stack of them) and return it as float64.

    Parameters
    ----------
    T : array_like, (4, 4) or (k, 4, 4) if ``batch``
    name : str
        Used in the error message.

    Raises
    ------
    InputError
        Wrong shape, non-finite entries, a last row other than ``[0 0 0 1]`` or a rotation
        part that is not orthonormal with determinant +1 (to 1e-6).
    """
    try:
        A = np.array(T, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be a numeric 4x4 matrix") from exc
    want = "(k, 4, 4)" if batch else "(4, 4)"
    if A.ndim != (3 if batch else 2) or A.shape[-2:] != (4, 4):
        raise InputError(f"{name} must have shape {want}, got {A.shape}")
    if not np.all(np.isfinite(A)):
        raise InputError(f"{name} contains NaN or infinite values")
    S = A.reshape(-1, 4, 4)
    if np.any(np.abs(S[:, 3, :] - [0.0, 0.0, 0.0, 1.0]) > 1e-9):
        raise InputError(f"{name} must have the last row [0 0 0 1]")
    R = S[:, :3, :3]
    err = np.abs(R @ np.swapaxes(R, 1, 2) - np.eye(3)).max(axis=(1, 2))
    if np.any(err > 1e-6) or np.any(np.linalg.det(R) < 0):
        raise InputError(f"{name} has a rotation part that is not a proper rotation matrix")
    return np.ascontiguousarray(A)


def _sincos(x):
    """``sin x, cos x`` of an ``(m,)`` array; once for all samples when they hold one angle
    (a line of constant orientation: docs/performance.md, "Trajectory engine")."""
    x0 = x[:1]
    if x.size and (x == x0).all():
        return np.broadcast_to(np.sin(x0), x.shape), np.broadcast_to(np.cos(x0), x.shape)
    return np.sin(x), np.cos(x)


def drive_rows(off, psi) -> np.ndarray:
    """Drive transforms for explicit parameters, entry by entry.

    ``Ra`` is the Rodrigues rotation ``I + sin θ·K + (1 − cos θ)·K²`` about the unit axis
    ``k = (−sin ψ, cos ψ, 0)`` (``K = [k]×``, so ``K² = k·kᵀ − |k|²·I`` with ``k_z = 0``),
    ``Ro = Rz(φ)``; the rotation of D is ``Ra·Ro``: its columns are
    ``cos φ·a₀ + sin φ·a₁``, ``cos φ·a₁ − sin φ·a₀`` and ``a₂`` (``a_j`` the columns of Ra).

    Parameters
    ----------
    off : (5, m) array
        ``[x, y, z, θ, φ]`` rows (already scaled by r).
    psi : (m,) array
        Axis direction ψ of the approach rotation.

    Returns
    -------
    (3, 4, m) array
        The top three rows of ``Tr(x, y, z)·Ra(θ about k(ψ))·Ro(φ about z)``, ``[i, j]`` the
        ``(m,)`` row of entry (i, j) (the last row is ``[0 0 0 1]``).
    """
    m = psi.shape[0]
    sp, cp = _sincos(psi)
    kx, ky = -sp, cp
    s, c = _sincos(off[3])
    v = 1.0 - c
    sf, cf = _sincos(off[4])
    vx, vy = v * kx, v * ky
    vxy = vx * ky
    a00 = 1.0 - vy * ky
    a11 = 1.0 - vx * kx
    D = np.empty((3, 4, m))
    D[0, 0] = a00 * cf + vxy * sf
    D[1, 0] = vxy * cf + a11 * sf
    D[0, 1] = vxy * cf - a00 * sf
    D[1, 1] = a11 * cf - vxy * sf
    sx, sy = s * kx, s * ky
    np.multiply(-sy, cf, out=D[2, 0])
    D[2, 0] += sx * sf
    np.multiply(sx, cf, out=D[2, 1])
    D[2, 1] += sy * sf
    D[0, 2] = sy
    np.negative(sx, out=D[1, 2])
    D[2, 2] = 1.0 - v * (kx * kx + ky * ky)
    D[:, 3] = off[:3]
    return D


def rows_to_poses(E) -> np.ndarray:
    """Homogeneous transforms ``(m, 4, 4)`` from their top rows ``E (3, 4, m)``."""
    m = E.shape[2]
    T = np.empty((m, 4, 4))
    T[:, :3, :] = E.transpose(2, 0, 1)
    T[:, 3, :3] = 0.0
    T[:, 3, 3] = 1.0
    return T


def drive_matrix(p, psi) -> np.ndarray:
    """Drive transforms for explicit parameters (:func:`drive_rows`).

    Parameters
    ----------
    p : (m, 5) array
        ``[x, y, z, θ, φ]`` per sample (already scaled by r).
    psi : (m,) array
        Axis direction ψ of the approach rotation, ``k = (−sin ψ, cos ψ, 0)``.

    Returns
    -------
    (m, 4, 4) array
        ``Tr(x, y, z)·Ra(θ about k(ψ))·Ro(φ about z)``.
    """
    p = np.asarray(p, dtype=np.float64)
    psi = np.asarray(psi, dtype=np.float64)
    return rows_to_poses(drive_rows(np.ascontiguousarray(p.T), psi))


def drive_params(TA, TB) -> np.ndarray:
    """Drive parameters of the move from ``TA`` to ``TB`` (Paul ch. 5).

    With ``D = TA⁻¹·TB = Tr·Ra·Ro``: ``(x, y, z)`` is the translation of D; the approach
    vector ``a`` (third column of D's rotation) is ``(sin θ cos ψ, sin θ sin ψ, cos θ)``, so
    ``θ = atan2(√(ax² + ay²), az) ∈ [0, π]`` and ``ψ = atan2(ay, ax)`` (0 when θ = 0);
    ``φ`` is the angle of ``Ro = Ra⁻¹·R_D`` about z.

    Parameters
    ----------
    TA, TB : (4, 4) arrays
        Start and end poses.

    Returns
    -------
    (6,) array
        ``[x, y, z, θ, φ, ψ]`` (m, rad).
    """
    TA = check_pose(TA, "TA")
    TB = check_pose(TB, "TB")
    R_A, R_B = TA[:3, :3], TB[:3, :3]
    pos = R_A.T @ (TB[:3, 3] - TA[:3, 3])
    R = R_A.T @ R_B
    a = R[:, 2]
    sxy = np.hypot(a[0], a[1])
    theta = np.arctan2(sxy, a[2])
    psi = np.arctan2(a[1], a[0]) if sxy > 1e-12 else 0.0
    Ra = drive_matrix(np.array([[0.0, 0.0, 0.0, theta, 0.0]]), np.array([psi]))[0, :3, :3]
    Ro = Ra.T @ R
    phi = np.arctan2(Ro[1, 0], Ro[0, 0])
    return np.array([pos[0], pos[1], pos[2], theta, phi, psi])


def drive_transform(params, r) -> np.ndarray:
    """Paul's drive transform ``D(r)``, with ``D(0) = I`` and ``TA·D(1) = TB``.

    Parameters
    ----------
    params : (6,) array
        ``[x, y, z, θ, φ, ψ]`` from :func:`drive_params`.
    r : float or (m,) array
        Fraction of the move, normally in [0, 1].

    Returns
    -------
    (4, 4) array if ``r`` is a scalar, else (m, 4, 4).
    """
    p = np.asarray(params, dtype=np.float64)
    if p.shape != (6,) or not np.all(np.isfinite(p)):
        raise InputError(f"drive params must be 6 finite numbers, got shape {p.shape}")
    r_arr = np.asarray(r, dtype=np.float64)
    if r_arr.ndim > 1 or not np.all(np.isfinite(r_arr)):
        raise InputError("r must be a finite scalar or a 1-D array")
    rr = np.atleast_1d(r_arr)
    D = drive_matrix(rr[:, None] * p[None, :5], np.full(rr.shape, p[5]))
    return D[0] if r_arr.ndim == 0 else D
