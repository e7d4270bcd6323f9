"""Leading singular triplets of stacks of matrices by one batched LAPACK SVD.

The batched-LAPACK path of ERA, MSTD, the family and MIMO (:mod:`bench.kernels.era`,
:mod:`bench.kernels.mstd`, :mod:`bench.kernels.family`, :mod:`bench.kernels.mimo`); the Gram
path of :mod:`bench.kernels.fast` and the plain loops of :mod:`bench.kernels.plain` take their
own.
"""

from __future__ import annotations

import numpy as np


def leading_svd(m: np.ndarray, order: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The ``order`` leading singular triplets of each matrix in a stack.

    Parameters
    ----------
    m : ndarray, shape (..., p, q)
    order : int
        Number of triplets kept, ``order <= min(p, q)``.

    Returns
    -------
    u : ndarray, shape (..., p, order)
        Leading left singular vectors (orthonormal columns).
    s : ndarray, shape (..., order)
        Leading singular values, descending.
    v : ndarray, shape (..., q, order)
        Leading right singular vectors (orthonormal columns).
    s_all : ndarray, shape (..., min(p, q))
        All singular values, descending.
    """
    u, s, vt = np.linalg.svd(m, full_matrices=False)
    return u[..., :, :order], s[..., :order], np.swapaxes(vt[..., :order, :], -1, -2), s
