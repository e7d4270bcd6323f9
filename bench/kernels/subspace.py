"""Leading singular subspaces of batched matrices, and the estimator return type.

This is the seam between the estimators and the linear algebra: ERA and MSTD ask for the
``order`` leading singular triplets of a stack of matrices, and :func:`leading_svd` decides
how to compute them. The plain path is one LAPACK SVD per matrix (``numpy.linalg.svd``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class PoleEstimate(NamedTuple):
    """What every estimator kernel returns.

    Attributes
    ----------
    poles : ndarray, complex, shape (..., order)
        Discrete-time poles ``z`` (eigenvalues of the identified state matrix), unsorted.
    singular_values : ndarray, shape (..., k)
        Singular values of the matrix whose SVD the method takes, descending (all ``k`` of them
        on the plain path), in the units of ``y``.
    """

    poles: np.ndarray
    singular_values: np.ndarray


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
