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


def batch_poses(T, name: str = "T") -> tuple[np.ndarray, bool]:
    """Return ``T`` as a float64 ``(N, 4, 4)`` array and whether it was one pose.

    Checks that each pose is a homogeneous transform (orthonormal rotation with
    determinant +1 to 1e-6, last row ``[0 0 0 1]``).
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
    if not np.all(np.isfinite(a)):
        raise InputError(f"{name} contains a non-finite value")
    # entries as contiguous (N,) rows: R[i, j] is E[i, j] (no batched 3×3 products)
    E = np.ascontiguousarray(a[:, :3, :3].transpose(1, 2, 0))
    ortho = np.zeros(a.shape[0])
    for i in range(3):                  # max |R·Rᵀ − I| over the six distinct entries
        for j in range(i, 3):
            g = E[i, 0] * E[j, 0] + E[i, 1] * E[j, 1] + E[i, 2] * E[j, 2]
            if i == j:
                g -= 1.0
            np.maximum(ortho, np.abs(g), out=ortho)
    # the 3×3 determinant written out (np.linalg.det is a LAPACK call per matrix)
    det = (E[0, 0] * (E[1, 1] * E[2, 2] - E[1, 2] * E[2, 1])
           - E[0, 1] * (E[1, 0] * E[2, 2] - E[1, 2] * E[2, 0])
           + E[0, 2] * (E[1, 0] * E[2, 1] - E[1, 1] * E[2, 0]))
    bottom = np.abs(a[:, 3, :] - [0.0, 0.0, 0.0, 1.0]).max(axis=1)
    bad = (ortho > 1e-6) | (np.abs(det - 1.0) > 1e-6) | (bottom > 1e-12)
    if np.any(bad):
        i = int(np.argmax(bad))
        raise InputError(f"{name}[{i}] is not a homogeneous transform (rotation not orthonormal "
                         f"or last row not [0 0 0 1])")
    return a, single


def unbatch(x: np.ndarray, single: bool) -> np.ndarray:
    """Drop the batch axis again when the input was a single sample."""
    return x[0] if single else x
