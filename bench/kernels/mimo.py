"""Block-Hankel ERA and MSTD for impulse responses with p outputs and q inputs.

Convention: ``Y`` has shape (..., N, p, q), ``Y[..., k, :, :]`` the p x q impulse-response
matrix at sample k (sample 0 first). For a column count c (block columns of ERA's ``H1``) and
``r = N - c`` block rows, the block Hankel matrix ``H`` is ``(r p) x ((c + 1) q)`` with block
``(i, j) = Y_{i + j}``. ERA shifts by one block column (``H1`` / ``H2`` drop the last / first q
columns); MSTD drops the last / first q rows of ``S2``. With p = q = 1 both reduce exactly to
:func:`bench.kernels.era` and :func:`bench.kernels.mstd`.
"""

from __future__ import annotations

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from .contract import PoleEstimate, eigvals_or_nan, per_matrix_or_nan, scale_free
from .hankel import check_columns
from .subspace import leading_svd


def block_hankel(y: np.ndarray, columns: int) -> np.ndarray:
    """The block Hankel matrix ``H``, block ``(i, j) = y[..., i + j, :, :]``.

    Parameters
    ----------
    y : ndarray, shape (..., N, p, q)
        Impulse-response matrices (``p`` outputs, ``q`` inputs), any units; sample 0 first.
    columns : int
        Block columns ``c`` of ERA's ``H1`` (``r = N - c`` block rows).

    Returns
    -------
    ndarray, shape (..., r p, (c + 1) q)
        A copy, in the units of ``y``.
    """
    y = np.asarray(y, dtype=float)
    n, p, q = y.shape[-3:]
    win = sliding_window_view(y, columns + 1, axis=-3)  # (..., r, p, q, c + 1)
    win = np.moveaxis(win, -1, -3)  # (..., r, c + 1, p, q)
    r = n - columns
    blocks = np.swapaxes(win, -3, -2)  # (..., r, p, c + 1, q)
    return blocks.reshape(*y.shape[:-3], r * p, (columns + 1) * q)


def block_shift_matrix(s2: np.ndarray, inputs: int) -> np.ndarray:
    """MSTD's ``B = (G1^+ G2)^T`` for an orthonormal ``S2`` whose block rows have ``inputs`` rows.

    ``G1^T G1 = I - g^T g`` with ``g`` the last ``inputs`` rows, inverted by Woodbury:
    ``B = G2^T G1 (I + g^T (I_q - g g^T)^{-1} g)``; for q = 1 this is the Note's Eq. (18).

    Parameters
    ----------
    s2 : ndarray, shape (..., (c + 1) q, n)
        Orthonormal columns spanning the right signal subspace of the block Hankel ``H``.
    inputs : int
        Inputs ``q`` (rows per block row of ``S2``).

    Returns
    -------
    ndarray, shape (..., n, n)
        NaN where ``I_q - g g^T`` is singular.
    """
    q = inputs
    g1, g2, g = s2[..., :-q, :], s2[..., q:, :], s2[..., -q:, :]
    return block_shift_from_products(np.swapaxes(g2, -1, -2) @ g1, g)


def block_shift_from_products(g21: np.ndarray, g: np.ndarray) -> np.ndarray:
    """:func:`block_shift_matrix`'s ``B`` from ``G2^T G1`` and the last block of ``S2``.

    Where ``I_q - g g^T`` is singular (an exactly rank-deficient record whose subspace contains
    the last block column's directions) ``B`` is NaN: a counted failure, not an exception.

    Parameters
    ----------
    g21 : ndarray, shape (..., n, n)
        ``G2^T G1``.
    g : ndarray, shape (..., q, n)
        The last ``q`` rows of the orthonormal ``S2``.

    Returns
    -------
    ndarray, shape (..., n, n)
    """
    q, n = g.shape[-2:]
    gt = np.swapaxes(g, -1, -2)
    inner = per_matrix_or_nan(np.linalg.inv, np.eye(q) - g @ gt)
    return g21 @ (np.eye(n) + gt @ inner @ g)


@scale_free(3)
def era_mimo(y: np.ndarray, columns: int, order: int) -> PoleEstimate:
    """ERA on the block Hankel matrix of ``y``.

    With ``H1 = P S Q^T`` truncated to the ``order`` leading singular triplets,
    ``A = S^{-1/2} P^T H2 Q S^{-1/2}`` (``H1`` / ``H2`` drop the last / first block column).

    Parameters
    ----------
    y : ndarray, shape (..., N, p, q)
        Impulse-response matrices (``p`` outputs, ``q`` inputs), any units; sample 0 first.
    columns : int
        Block columns ``c`` of ERA's ``H1`` (``r = N - c`` block rows).
    order : int
        Model order ``n``.

    Returns
    -------
    PoleEstimate
        ``poles`` of shape (..., order); ``singular_values`` (all of ``H1``), in the units of ``y``.
    """
    y = np.asarray(y, dtype=float)
    n, p, q = y.shape[-3:]
    check_columns(n, columns, order, p, q)
    h = block_hankel(y, columns)
    h1, h2 = h[..., :, :-q], h[..., :, q:]
    u, s, v, s_all = leading_svd(h1, order)
    w = 1.0 / np.sqrt(s)
    a = w[..., :, None] * (np.swapaxes(u, -1, -2) @ h2 @ v) * w[..., None, :]
    return PoleEstimate(eigvals_or_nan(a), s_all)


@scale_free(3)
def mstd_mimo(y: np.ndarray, columns: int, order: int) -> PoleEstimate:
    """MSTD on the block Hankel matrix of ``y``.

    The ``order`` leading right singular vectors ``S2`` of ``H`` give :func:`block_shift_matrix`,
    whose eigenvalues are the poles; NaN poles (a counted failure, not an exception) where its
    ``I_q - g g^T`` is singular, as for an impulse-like record.

    ``y`` (shape (..., N, p, q)), ``columns`` (block columns), ``order`` and the
    :class:`PoleEstimate` returned as for :func:`era_mimo` (``singular_values``: all of ``H``).
    """
    y = np.asarray(y, dtype=float)
    n, p, q = y.shape[-3:]
    check_columns(n, columns, order, p, q)
    _, _, v, s_all = leading_svd(block_hankel(y, columns), order)
    return PoleEstimate(eigvals_or_nan(block_shift_matrix(v, q)), s_all)


MIMO_ESTIMATORS = {"era": era_mimo, "mstd": mstd_mimo}
