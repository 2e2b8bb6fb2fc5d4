"""Denavit–Hartenberg link transforms, vectorised over samples.

Standard DH (docs/motion.md, docs/irb6.md):  ``A_i = Rz(θ_i)·Tz(d_i)·Tx(a_i)·Rx(α_i)``
Modified DH (Craig):    ``A_i = Rx(α_{i-1})·Tx(a_{i-1})·Rz(θ_i)·Tz(d_i)``
"""

from __future__ import annotations

import numpy as np


def rotz(theta) -> np.ndarray:
    """Rotation about z as homogeneous transforms, shape ``(..., 4, 4)``."""
    theta = np.asarray(theta, dtype=float)
    c, s = np.cos(theta), np.sin(theta)
    T = np.zeros(theta.shape + (4, 4))
    T[..., 0, 0], T[..., 0, 1] = c, -s
    T[..., 1, 0], T[..., 1, 1] = s, c
    T[..., 2, 2] = T[..., 3, 3] = 1.0
    return T


def rotx(alpha) -> np.ndarray:
    """Rotation about x as homogeneous transforms, shape ``(..., 4, 4)``."""
    alpha = np.asarray(alpha, dtype=float)
    c, s = np.cos(alpha), np.sin(alpha)
    T = np.zeros(alpha.shape + (4, 4))
    T[..., 0, 0] = T[..., 3, 3] = 1.0
    T[..., 1, 1], T[..., 1, 2] = c, -s
    T[..., 2, 1], T[..., 2, 2] = s, c
    return T


def transl(x=0.0, y=0.0, z=0.0) -> np.ndarray:
    """Pure translation, shape ``(..., 4, 4)`` (broadcast over the arguments)."""
    x, y, z = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (x, y, z)))
    T = np.zeros(x.shape + (4, 4))
    T[..., 0, 0] = T[..., 1, 1] = T[..., 2, 2] = T[..., 3, 3] = 1.0
    T[..., 0, 3], T[..., 1, 3], T[..., 2, 3] = x, y, z
    return T


def dh_standard(theta, d, a, alpha) -> np.ndarray:
    """Standard DH link transform ``Rz(θ)·Tz(d)·Tx(a)·Rx(α)``, shape ``(..., 4, 4)``.

    The closed form::

        | cθ  -sθ·cα   sθ·sα   a·cθ |
        | sθ   cθ·cα  -cθ·sα   a·sθ |
        | 0    sα      cα      d    |
        | 0    0       0       1    |
    """
    theta, d, a, alpha = np.broadcast_arrays(
        *(np.asarray(v, dtype=float) for v in (theta, d, a, alpha)))
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    T = np.zeros(theta.shape + (4, 4))
    T[..., 0, 0], T[..., 0, 1], T[..., 0, 2], T[..., 0, 3] = ct, -st * ca, st * sa, a * ct
    T[..., 1, 0], T[..., 1, 1], T[..., 1, 2], T[..., 1, 3] = st, ct * ca, -ct * sa, a * st
    T[..., 2, 1], T[..., 2, 2], T[..., 2, 3] = sa, ca, d
    T[..., 3, 3] = 1.0
    return T


def dh_modified(theta, d, a_prev, alpha_prev) -> np.ndarray:
    """Modified (Craig) DH link transform ``Rx(α_{i-1})·Tx(a_{i-1})·Rz(θ)·Tz(d)``.

    Closed form (Craig, *Introduction to Robotics*, eq. 3.6)::

        | cθ      -sθ      0     a      |
        | sθ·cα    cθ·cα  -sα   -sα·d   |
        | sθ·sα    cθ·sα   cα    cα·d   |
        | 0        0       0     1      |
    """
    theta, d, a, alpha = np.broadcast_arrays(
        *(np.asarray(v, dtype=float) for v in (theta, d, a_prev, alpha_prev)))
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    T = np.zeros(theta.shape + (4, 4))
    T[..., 0, 0], T[..., 0, 1], T[..., 0, 3] = ct, -st, a
    T[..., 1, 0], T[..., 1, 1], T[..., 1, 2], T[..., 1, 3] = st * ca, ct * ca, -sa, -sa * d
    T[..., 2, 0], T[..., 2, 1], T[..., 2, 2], T[..., 2, 3] = st * sa, ct * sa, ca, ca * d
    T[..., 3, 3] = 1.0
    return T


def inverse_transform(T: np.ndarray) -> np.ndarray:
    """Inverse of homogeneous transforms ``(..., 4, 4)`` using ``Rᵀ`` and ``-Rᵀp``."""
    R = T[..., :3, :3]
    Ti = np.zeros_like(T)
    Rt = np.swapaxes(R, -1, -2)
    Ti[..., :3, :3] = Rt
    Ti[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, T[..., :3, 3])
    Ti[..., 3, 3] = 1.0
    return Ti


def rotation_log(R: np.ndarray) -> np.ndarray:
    """Rotation vectors (axis·angle) of rotation matrices ``(..., 3, 3)`` → ``(..., 3)``.

    Uses ``θ = atan2(|w|, (tr R − 1)/2)`` with ``w = vee(R − Rᵀ)/2``; near θ = π
    the axis is taken from the diagonal of ``(R + I)/2``.
    """
    R = np.asarray(R, dtype=float)
    w = 0.5 * np.stack([R[..., 2, 1] - R[..., 1, 2],
                        R[..., 0, 2] - R[..., 2, 0],
                        R[..., 1, 0] - R[..., 0, 1]], axis=-1)
    s = np.linalg.norm(w, axis=-1)
    c = 0.5 * (np.trace(R, axis1=-2, axis2=-1) - 1.0)
    theta = np.arctan2(s, c)
    with np.errstate(invalid="ignore", divide="ignore"):
        scale = np.where(s > 1e-12, theta / np.where(s > 1e-12, s, 1.0), 1.0 + (1.0 - c) / 6.0)
    out = w * scale[..., None]
    near_pi = (c < -0.999999)
    if np.any(near_pi):
        Rp = R[near_pi]
        B = 0.5 * (Rp + np.eye(3))
        k = np.argmax(np.diagonal(B, axis1=-2, axis2=-1), axis=-1)
        axis = B[np.arange(len(k)), :, k]
        axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
        # choose the sign consistent with w
        sign = np.where(np.einsum("ij,ij->i", axis, w[near_pi]) < 0, -1.0, 1.0)
        out[near_pi] = axis * (sign * theta[near_pi])[:, None]
    return out


def chain(base: np.ndarray, theta: np.ndarray, d: np.ndarray, a: np.ndarray, alpha: np.ndarray,
          convention: str = "standard") -> np.ndarray:
    """``base·A_1·…·A_n`` for a batch, without forming the link matrices.

    Parameters
    ----------
    base : (4, 4) array
    theta, d : (N, n) arrays
        Joint angles and offsets of every link (joint variables included).
    a, alpha : (n,) arrays
    convention : "standard" or "modified"

    Returns
    -------
    (N, 4, 4) array

    Notes
    -----
    Each link updates the three rotation columns ``r0 r1 r2`` and the origin ``p`` in
    place of a 4×4 product: standard DH ``Rz(θ)·Tz(d)·Tx(a)·Rx(α)`` gives
    ``x = cθ·r0 + sθ·r1``, ``y' = −sθ·r0 + cθ·r1``, ``p += a·x + d·r2``,
    ``(r0, r1, r2) = (x, cα·y' + sα·r2, −sα·y' + cα·r2)``; modified DH
    ``Rx(α)·Tx(a)·Rz(θ)·Tz(d)`` the same in the other order. About ten times faster
    than chained ``matmul`` of ``(N, 4, 4)`` arrays, and memory-light.
    """
    N, n = theta.shape
    # (3, N) columns and (n, N) trig tables keep every operation contiguous
    ct, st = np.ascontiguousarray(np.cos(theta).T), np.ascontiguousarray(np.sin(theta).T)
    dT = np.ascontiguousarray(np.broadcast_to(d, (N, n)).T)
    ca, sa = np.cos(alpha), np.sin(alpha)
    r0, r1, r2, p = (np.repeat(base[:3, k:k + 1], N, axis=1) for k in range(4))
    for i in range(n):
        c, s = ct[i], st[i]
        if convention == "standard":
            x = c * r0 + s * r1
            y = c * r1 - s * r0
            p = p + a[i] * x + dT[i] * r2
            r0, r1, r2 = x, ca[i] * y + sa[i] * r2, ca[i] * r2 - sa[i] * y
        else:
            p = p + a[i] * r0
            u1 = ca[i] * r1 + sa[i] * r2
            u2 = ca[i] * r2 - sa[i] * r1
            p = p + dT[i] * u2
            r0, r1, r2 = c * r0 + s * u1, c * u1 - s * r0, u2
    T = np.empty((N, 4, 4))
    T[:, :3, 0], T[:, :3, 1], T[:, :3, 2], T[:, :3, 3] = r0.T, r1.T, r2.T, p.T
    T[:, 3, :3] = 0.0
    T[:, 3, 3] = 1.0
    return T
