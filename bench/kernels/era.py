"""Eigensystem Realization Algorithm (Juang & Pappa), batched (docs/science.md, "ERA")."""

from __future__ import annotations

import numpy as np

from .contract import PoleEstimate, eigvals_or_nan, scale_free
from .hankel import check_columns, hankel, split_shifted
from .subspace import leading_svd


@scale_free()
def era(y: np.ndarray, columns: int, order: int) -> PoleEstimate:
    """Discrete poles of ``y`` by ERA.

    With ``H1 = P S Q^T`` truncated to the ``order`` leading singular triplets,
    ``A = S^{-1/2} P^T H2 Q S^{-1/2}`` and the poles are ``eig(A)``.

    Parameters
    ----------
    y : ndarray, shape (..., N)
        Sampled impulse or free-decay responses; sample 0 is ``y[..., 0]``.
    columns : int
        Column count ``c`` of ``H1`` (``r = N - c`` rows); see :mod:`bench.kernels.hankel`.
    order : int
        Model order ``n`` (twice the number of oscillatory modes sought).

    Returns
    -------
    PoleEstimate
        ``poles`` of shape (..., order); ``singular_values`` of ``H1``.
    """
    y = np.asarray(y, dtype=float)
    check_columns(y.shape[-1], columns, order)
    h1, h2 = split_shifted(hankel(y, columns))
    p, s, q, s_all = leading_svd(h1, order)
    w = 1.0 / np.sqrt(s)
    a = w[..., :, None] * (np.swapaxes(p, -1, -2) @ h2 @ q) * w[..., None, :]
    return PoleEstimate(eigvals_or_nan(a), s_all)
