"""Input validation shared by the robot layer: shapes, dtypes, finiteness.

Every public function accepts one sample or a batch; these helpers turn either
into a batch and remember which it was, so results come back in the shape the
caller gave.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError


def batch_vectors(x, n: int, name: str = "q") -> tuple[np.ndarray, bool]:
    """Return ``x`` as a float64 ``(N, n)`` array and whether it was one sample.

    Parameters
    ----------
    x : array_like, shape (n,) or (N, n)
    n : int
        Expected length of the last axis.
    name : str
        Argument name used in error messages.

    Raises
    ------
    InputError
        On a wrong shape, a non-numeric value, NaN or infinity.
    """
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be numeric, got {type(x).__name__}") from exc
    if a.ndim == 1 and a.shape[0] == n:
        single = True
        a = a[np.newaxis, :]
    elif a.ndim == 2 and a.shape[1] == n:
        single = False
    else:
        raise InputError(f"{name} must have shape ({n},) or (N, {n}), got {a.shape}")
    if not np.all(np.isfinite(a)):
        bad = np.argwhere(~np.isfinite(a))[0]
        raise InputError(f"{name} contains a non-finite value at index {tuple(int(i) for i in bad)}")
    return a, single


#: The last row of a homogeneous transform, as a column.
_BOTTOM = np.array([[0.0], [0.0], [0.0], [1.0]])


def batch_poses(T, name: str = "T") -> tuple[np.ndarray, bool]:
    """Return ``T`` as a float64 ``(N, 4, 4)`` array and whether it was one pose.

    Checks that each pose is a homogeneous transform (orthonormal rotation with
    determinant +1 to 1e-6, last row ``[0 0 0 1]``).
    """
    a, _, single = batch_pose_rows(T, name)
    return a, single


def batch_pose_rows(T, name: str = "T") -> tuple[np.ndarray, np.ndarray, bool]:
    """:func:`batch_poses`, and the poses' top three rows entry by entry.

    Returns
    -------
    a : (N, 4, 4) float64 array
    E : (3, 4, N) array
        ``E[i, j] = a[:, i, j]``, every entry a contiguous ``(N,)`` row (what the
        per-entry formulas of a closed-form IK work on; docs/performance.md).
    single : bool
    """
    try:
        a = np.asarray(T, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be numeric, got {type(T).__name__}") from exc
    if a.shape == (4, 4):
        single, a = True, a[np.newaxis]
    elif a.ndim == 3 and a.shape[1:] == (4, 4):
        single = False
    else:
        raise InputError(f"{name} must have shape (4, 4) or (N, 4, 4), got {a.shape}")
    N = a.shape[0]
    flat = a.reshape(N, 16)
    if not np.isfinite(flat.sum()) and not np.all(np.isfinite(a)):
        raise InputError(f"{name} contains a non-finite value")
    # one transposed copy: E[i, j] is the contiguous (N,) row of entry (i, j)
    E = flat.T.copy().reshape(4, 4, N)
    R = E[:3, :3]
    # R·Rᵀ − I and det R from the rows, no batched 3×3 products: the Gram matrix's nine
    # entries in one contraction (the six distinct ones and their mirrors)
    G = np.einsum("ikn,jkn->ijn", R, R)
    G[0, 0] -= 1.0
    G[1, 1] -= 1.0
    G[2, 2] -= 1.0
    ortho = np.abs(G.reshape(9, N)).max(axis=0)
    # the 3×3 determinant written out (np.linalg.det is a LAPACK call per matrix)
    det = (R[0, 0] * (R[1, 1] * R[2, 2] - R[1, 2] * R[2, 1])
           - R[0, 1] * (R[1, 0] * R[2, 2] - R[1, 2] * R[2, 0])
           + R[0, 2] * (R[1, 0] * R[2, 1] - R[1, 1] * R[2, 0]))
    bad = (ortho > 1e-6) | (np.abs(det - 1.0) > 1e-6)
    bottom = np.abs(E[3].reshape(4, N) - _BOTTOM)
    if bottom.max() > 1e-12:            # per pose only then
        bad |= bottom.max(axis=0) > 1e-12
    if np.any(bad):
        i = int(np.argmax(bad))
        raise InputError(f"{name}[{i}] is not a homogeneous transform (rotation not orthonormal "
                         f"or last row not [0 0 0 1])")
    return a, E[:3], single


def unbatch(x: np.ndarray, single: bool) -> np.ndarray:
    """Drop the batch axis again when the input was a single sample."""
    return x[0] if single else x
