"""The plain baseline: one full LAPACK SVD per realisation (``numpy.linalg.svd``, full matrices).

The reference the fast kernels are measured and checked against (``mstd-bench perf``); the same
formulas as :mod:`bench.kernels.era` and :mod:`bench.kernels.mstd`, without batching.
"""

from __future__ import annotations

import numpy as np

from .hankel import check_columns, hankel, split_shifted
from .mstd import shift_matrix
from .subspace import PoleEstimate, eigvals_or_nan, scale_free


def _per_row(y, columns, order, poles_of, svd_columns) -> PoleEstimate:
    """Apply ``poles_of(h, order) -> (poles, singular values)`` to each row's Hankel matrix,
    whose SVD is of a matrix with ``N - columns`` rows and ``svd_columns`` columns."""
    y = np.atleast_2d(np.asarray(y, dtype=float))
    check_columns(y.shape[-1], columns, order)
    poles = np.empty((len(y), order), complex)
    svs = np.empty((len(y), min(y.shape[-1] - columns, svd_columns)))
    for k, row in enumerate(y):
        poles[k], svs[k] = poles_of(hankel(row, columns), order)
    return PoleEstimate(poles, svs)


def _era_one(h, order):
    h1, h2 = split_shifted(h)
    u, s, vt = np.linalg.svd(h1, full_matrices=True)
    w = 1.0 / np.sqrt(s[:order])
    a = w[:, None] * (u[:, :order].T @ h2 @ vt[:order].T) * w[None, :]
    return eigvals_or_nan(a), s


def _mstd_one(h, order):
    _, s, vt = np.linalg.svd(h, full_matrices=True)
    return eigvals_or_nan(shift_matrix(vt[:order].T)), s


@scale_free()
def era_loop(y: np.ndarray, columns: int, order: int) -> PoleEstimate:
    """ERA poles of each row of ``y`` (shape (R, N)), one full SVD per row."""
    return _per_row(y, columns, order, _era_one, columns)  # H1


@scale_free()
def mstd_loop(y: np.ndarray, columns: int, order: int) -> PoleEstimate:
    """MSTD poles of each row of ``y`` (shape (R, N)), one full SVD per row."""
    return _per_row(y, columns, order, _mstd_one, columns + 1)  # H
