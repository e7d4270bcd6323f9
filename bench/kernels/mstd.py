"""Modified sparse time-domain method (Tasker & Chopra, second method), batched.

See docs/science.md, "MSTD".
"""

from __future__ import annotations

import numpy as np

from .contract import PoleEstimate, eigvals_or_nan, scale_free
from .hankel import check_columns, hankel
from .subspace import leading_svd


def shift_matrix(s2: np.ndarray) -> np.ndarray:
    """The MSTD matrix ``B`` from an orthonormal right signal subspace ``S2``.

    ``B = G2^T G1 (I + g_l (1 - g_l^T g_l)^{-1} g_l^T)`` with ``G1`` / ``G2`` = ``S2`` without
    its last / first row and ``g_l`` its last row: the Note's Eq. (18). Because
    ``S2^T S2 = I``, the bracket is ``(G1^T G1)^{-1}`` by Sherman–Morrison, so ``B`` equals
    ``(G1^+ G2)^T``, the least-squares shift-invariance solution on that subspace.

    Parameters
    ----------
    s2 : ndarray, shape (..., q, n)
        Orthonormal columns spanning the right signal subspace of ``H``.

    Returns
    -------
    ndarray, shape (..., n, n)
    """
    g1, g2, gl = s2[..., :-1, :], s2[..., 1:, :], s2[..., -1, :]
    return shift_from_products(np.swapaxes(g2, -1, -2) @ g1, gl)


def shift_from_products(g21: np.ndarray, gl: np.ndarray) -> np.ndarray:
    """:func:`shift_matrix`'s ``B`` from ``G2^T G1`` and the last row ``g_l`` of ``S2``.

    Parameters
    ----------
    g21 : ndarray, shape (..., n, n)
        ``G2^T G1``.
    gl : ndarray, shape (..., n)
        Last row of the orthonormal ``S2``.

    Returns
    -------
    ndarray, shape (..., n, n)
        ``G2^T G1 (I + g_l (1 - g_l^T g_l)^{-1} g_l^T)``.
    """
    n = gl.shape[-1]
    denom = 1.0 - np.einsum("...i,...i->...", gl, gl)
    bracket = np.eye(n) + gl[..., :, None] * gl[..., None, :] / denom[..., None, None]
    return g21 @ bracket


@scale_free()
def mstd(y: np.ndarray, columns: int, order: int) -> PoleEstimate:
    """Discrete poles of ``y`` by MSTD.

    The SVD is of the full data Hankel matrix ``H`` (``r x (c+1)``, one column more than ERA's
    ``H1``); its ``order`` leading right singular vectors ``S2`` give ``B`` of
    :func:`shift_matrix`, whose eigenvalues are the poles.

    Parameters
    ----------
    y : ndarray, shape (..., N)
        Sampled impulse or free-decay responses; sample 0 is ``y[..., 0]``.
    columns : int
        Column count ``c`` of ERA's ``H1``; MSTD uses ``H`` with ``c + 1`` columns, so both
        methods see the same ``N`` samples.
    order : int
        Model order ``n``.

    Returns
    -------
    PoleEstimate
        ``poles`` of shape (..., order); ``singular_values`` of ``H``.
    """
    y = np.asarray(y, dtype=float)
    check_columns(y.shape[-1], columns, order)
    _, _, v, s_all = leading_svd(hankel(y, columns), order)
    return PoleEstimate(eigvals_or_nan(shift_matrix(v)), s_all)
