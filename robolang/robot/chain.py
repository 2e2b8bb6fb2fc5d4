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
        self._base = np.array(base, dtype=float)
        P[0] = self._base @ P[0]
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
        #: ρ + 1: ρ = Σ|offsets| after the first joint bounds every joint-to-tool distance,
        #: so ρ + 1 bounds ½·|∂²p/∂qᵢ∂qⱼ| twice over (numerical IK's certificate).
        self.second_order = float(np.linalg.norm(self._pp[1:], axis=1).sum()
                                  + np.linalg.norm(self._pe) + 1.0)
        self._ABC = np.stack([self._A.reshape(-1, 9), self._B.reshape(-1, 9),
                              self._C.reshape(-1, 9)], axis=1)   # (n, 3, 9)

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
        R, p, frames = self.fk(q)
        return R, p, (self.jacobian(frames, p) if jacobian else None)

    def fk(self, q: np.ndarray):
        """Tool rotation ``(N, 3, 3)``, position ``(N, 3)`` and the joint frames that
        :meth:`jacobian` needs (rotations ``(n+1, N, 3, 3)``, origins ``(n, N, 3)``)."""
        N, n = q.shape
        Rl = self._local(q)                                  # (n, N, 3, 3)
        # Rs[i] is the rotation of joint i's frame before its own motion for i < n (the
        # placement is folded into the joint before's _local), Rs[n] the last joint's after.
        Rs = np.empty((n + 1, N, 3, 3))
        Rs[0] = np.eye(3)
        Rs[1] = Rl[0]
        for i in range(1, n):
            np.matmul(Rs[i], Rl[i], out=Rs[i + 1])
        # placement offsets in the world, one matrix–vector product per joint over the batch
        v = (Rs[:n].reshape(n, N * 3, 3) @ self._pp[:, :, None]).reshape(n, N, 3)
        if self.prismatic.any():                             # slides, world: q·R_i·a_i
            pr = np.flatnonzero(self.prismatic)
            u = np.zeros_like(v)
            u[pr] = q.T[pr, :, None] * (Rs[pr + 1] @ self.axes[pr][:, None, :, None])[..., 0]
            o = np.cumsum(v, axis=0) + np.cumsum(u, axis=0) - u
            end = o[-1] + u[-1]
        else:
            o = np.cumsum(v, axis=0)                         # joint origins, world
            end = o[-1]
        Rn = Rs[n]
        return Rn @ self._Re, end + Rn @ self._pe, (Rs, o)

    def jacobian(self, frames, p: np.ndarray) -> np.ndarray:
        """World Jacobian ``(N, 6, n)`` from :meth:`fk`'s frames and tool positions."""
        Rs, o = frames
        n, N = o.shape[:2]
        w = (Rs[:n].reshape(n, N * 3, 3) @ self._w[:, :, None]).reshape(n, N, 3)  # axes, world
        d = p[None] - o                                      # joint origin → tool
        wx, wy, wz = w[..., 0], w[..., 1], w[..., 2]
        dx, dy, dz = d[..., 0], d[..., 1], d[..., 2]
        Jt = np.empty((6, n, N))
        Jt[0], Jt[1], Jt[2] = wy * dz - wz * dy, wz * dx - wx * dz, wx * dy - wy * dx
        Jt[3], Jt[4], Jt[5] = wx, wy, wz
        if self.prismatic.any():
            pr = self.prismatic
            Jt[:3, pr] = np.moveaxis(w[pr], 2, 0)
            Jt[3:, pr] = 0.0
        return Jt.transpose(2, 0, 1)

    def select(self, frames, keep: np.ndarray):
        """The frames of the samples ``keep`` (index or mask over N)."""
        Rs, o = frames
        return Rs[:, keep], o[:, keep]

    def _local(self, q: np.ndarray) -> np.ndarray:
        """Placement rotation times joint rotation of every joint, ``(n, N, 3, 3)``
        (the placement alone for a prismatic joint): ``[1, sin q, 1 − cos q]`` times the
        stacked ``A, B, C`` of Rodrigues' formula, one matrix product per joint."""
        N, n = q.shape
        qt = q.T
        coef = np.empty((n, N, 3))
        coef[..., 0] = 1.0
        np.sin(qt, out=coef[..., 1])
        np.cos(qt, out=coef[..., 2])
        np.subtract(1.0, coef[..., 2], out=coef[..., 2])
        if self.prismatic.any():
            coef[self.prismatic, :, 1:] = 0.0
        return (coef @ self._ABC).reshape(n, N, 3, 3)

    def frames(self, q: np.ndarray) -> np.ndarray:
        """The base, every joint's moving frame and the tool in the world: ``(N, n+2, 4, 4)``.

        Frame i (1…n) is joint i's frame after its motion (``base·P_1·J_1⋯P_i·J_i``); the
        base frame is the world placement of the URDF root (or DH base).
        """
        N, n = q.shape
        out = np.zeros((N, n + 2, 4, 4))
        out[:, :, 3, 3] = 1.0
        out[:, 0, :3, :3] = self._base[:3, :3]
        out[:, 0, :3, 3] = self._base[:3, 3]
        R = np.broadcast_to(np.eye(3), (N, 3, 3))
        p = np.zeros((N, 3))
        Rl = self._local(q)
        for i in range(n):
            p = p + R @ self._pp[i]
            R = R @ Rl[i]
            if self.prismatic[i]:
                p = p + q[:, i, None] * (R @ self.axes[i])
            out[:, i + 1, :3, :3], out[:, i + 1, :3, 3] = R, p
        out[:, -1, :3, 3] = p + R @ self._pe
        out[:, -1, :3, :3] = R @ self._Re
        return out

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
