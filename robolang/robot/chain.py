"""Vectorised kinematics of a serial chain of one-axis joints: poses and Jacobians together.

A chain is ``T(q) = base · P_1·J_1(q_1) · P_2·J_2(q_2) ⋯ P_n·J_n(q_n) · F · tool`` with
fixed placements ``P_i`` (joint i's frame in joint i−1's moving frame), a joint motion
``J_i`` (rotation about, or translation along, the unit axis ``a_i`` of its frame) and a
fixed flange transform ``F``. DH tables (standard and modified) and URDF chains (the
joints that carry the tool frame) both take this form, so one kernel serves every robot's
numerical IK (docs/robots.md, "Inverse kinematics").

Everything is numpy, vectorised over samples: one pass over the joints computes the tool
pose and the geometric Jacobian of a whole batch, never the same product twice.
"""

from __future__ import annotations

import numpy as np


class SerialChain:
    """Kinematics of a serial chain, batched.

    Parameters
    ----------
    placements : array_like, shape (n, 4, 4)
        ``P_i``: joint i's unmoved frame in joint i−1's moving frame (joint 1: in ``base``).
    axes : array_like, shape (n, 3)
        Unit joint axes in the joint frames.
    prismatic : array_like of bool, shape (n,)
    flange : array_like, shape (4, 4)
        ``F``: the tool frame (without ``tool``) in joint n's moving frame.
    base, tool : array_like, shape (4, 4)
    """

    def __init__(self, placements, axes, prismatic, flange, base, tool):
        P = np.array(placements, dtype=float)
        a = np.array(axes, dtype=float)
        a = a / np.linalg.norm(a, axis=1, keepdims=True)
        self.n = P.shape[0]
        self.prismatic = np.array(prismatic, dtype=bool)
        self.axes = a
        # Base folded into the first placement, tool into the flange.
        P = P.copy()
        P[0] = np.asarray(base, dtype=float) @ P[0]
        E = np.asarray(flange, dtype=float) @ np.asarray(tool, dtype=float)
        self._Rp, self._pp = P[:, :3, :3].copy(), P[:, :3, 3].copy()
        self._Re, self._pe = E[:3, :3].copy(), E[:3, 3].copy()
        # Joint rotation R(q) = I + sin q·K + (1 − cos q)·K² (Rodrigues); pre-multiplied by
        # the placement's rotation so that each joint costs one batched 3×3 product.
        K = np.zeros((self.n, 3, 3))
        K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -a[:, 2], a[:, 1], -a[:, 0]
        K = K - np.swapaxes(K, 1, 2)
        self._A = self._Rp
        self._B = self._Rp @ K
        self._C = self._Rp @ K @ K
        self._w = np.einsum("nij,nj->ni", self._Rp, a)   # joint axis in the parent frame

    def fk_jac(self, q: np.ndarray, jacobian: bool = True):
        """Tool rotation, position and (optionally) world Jacobian of a batch.

        Parameters
        ----------
        q : ndarray, shape (N, n)

        Returns
        -------
        R : ndarray, shape (N, 3, 3)
        p : ndarray, shape (N, 3)
        J : ndarray, shape (N, 6, n) or None
            Rows ``[vx vy vz ωx ωy ωz]`` of the tool point, columns revolute
            ``[w × (p − o); w]``, prismatic ``[w; 0]`` (w the joint axis, o its origin).
        """
        N, n = q.shape
        R = np.broadcast_to(np.eye(3), (N, 3, 3))
        p = np.zeros((N, 3))
        if jacobian:
            w = np.empty((N, n, 3))
            o = np.empty((N, n, 3))
        s, c = np.sin(q), 1.0 - np.cos(q)
        for i in range(n):
            p = p + R @ self._pp[i]
            if jacobian:
                w[:, i] = R @ self._w[i]
                o[:, i] = p
            if self.prismatic[i]:
                R = R @ self._A[i]
                p = p + q[:, i, None] * (R @ self.axes[i])
            else:
                Rl = self._A[i] + s[:, i, None, None] * self._B[i] + c[:, i, None, None] * self._C[i]
                R = R @ Rl
        p = p + R @ self._pe
        R = R @ self._Re
        if not jacobian:
            return R, p, None
        J = np.empty((N, 6, n))
        rev = ~self.prismatic
        Jv = np.cross(w, p[:, None, :] - o)
        J[:, :3, :] = np.swapaxes(np.where(rev[None, :, None], Jv, w), 1, 2)
        J[:, 3:, :] = np.swapaxes(np.where(rev[None, :, None], w, 0.0), 1, 2)
        return R, p, J

    def fkine(self, q: np.ndarray) -> np.ndarray:
        """Tool poses ``(N, 4, 4)`` of a batch ``(N, n)``."""
        R, p, _ = self.fk_jac(q, jacobian=False)
        T = np.zeros((q.shape[0], 4, 4))
        T[:, :3, :3], T[:, :3, 3], T[:, 3, 3] = R, p, 1.0
        return T


def dh_chain(robot) -> SerialChain:
    """The :class:`SerialChain` of a DH robot (its joints turn about z of their frames)."""
    from .dynamics import link_fixed_transforms
    placements, body = link_fixed_transforms(robot.dh, robot.convention)
    flange = body[-1] if robot.convention == "standard" else np.eye(4)
    axes = np.tile([0.0, 0.0, 1.0], (robot.n, 1))
    return SerialChain(placements, axes, robot.sigma == 1, flange, robot.base, robot.tool)
