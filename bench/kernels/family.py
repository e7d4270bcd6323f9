"""The rest of the Note's family of estimators, under the same batched contract as ERA and MSTD.

Every function is ``f(y, columns, order) -> PoleEstimate`` with ``y`` of shape (..., N), the
Hankel convention of :mod:`bench.kernels.hankel` and the discrete poles of the identified model.

* :func:`ls` — the least-squares characteristic polynomial (Prony / ITD family, the LS end of the
  Note's comparison): linear prediction of order ``order`` over every sample, companion roots.
  Its Hankel matrix has ``order`` columns by construction, so ``columns`` only has to be valid.
* :func:`kung` — shift invariance on the *left* (observability) singular subspace of ``H``.
* :func:`tls_esprit` — total least squares on the shift equation of the right signal subspace.
* :func:`mstd_iter` — Cadzow's structured low-rank iterations (rank ``order`` truncation of
  ``H``, then averaging along anti-diagonals back to a record) followed by MSTD, in the spirit of
  Tasker and Chopra's iterative first method. Stopping rule: the record changes by less than
  ``CADZOW_TOL`` relative (2-norm) from one iteration to the next, or ``CADZOW_MAX`` iterations.
"""

from __future__ import annotations

import numpy as np

from .contract import PoleEstimate, eigvals_or_nan, per_matrix_or_nan, scale_free
from .hankel import check_columns, hankel
from .mstd import mstd, shift_matrix
from .subspace import leading_svd

CADZOW_TOL = 1e-10
CADZOW_MAX = 200


def _flat(y: np.ndarray) -> tuple[np.ndarray, tuple[int, ...]]:
    y = np.asarray(y, dtype=float)
    return y.reshape(-1, y.shape[-1]), y.shape[:-1]


def companion(coeffs: np.ndarray) -> np.ndarray:
    """Frobenius companion matrices of monic polynomials ``z^n + c_{n-1} z^{n-1} + ... + c_0``.

    Parameters
    ----------
    coeffs : ndarray, shape (B, n)
        ``c_0 .. c_{n-1}``.

    Returns
    -------
    ndarray, shape (B, n, n)
        Eigenvalues are the polynomial's roots.
    """
    b, n = coeffs.shape
    m = np.zeros((b, n, n))
    m[:, np.arange(1, n), np.arange(n - 1)] = 1.0
    m[:, :, -1] = -coeffs
    return m


def ls_fit(y2: np.ndarray, order: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Prony's least-squares fit of every row of ``y2`` by Householder QR.

    Parameters
    ----------
    y2 : ndarray, shape (B, N)
        Records, any units.
    order : int
        Model order ``n`` (the regressor's columns).

    Returns
    -------
    poles : ndarray, complex, shape (B, order)
        Roots of ``z^n + a_{n-1} z^{n-1} + ... + a_0``, NaN where the regressor is singular.
    a_mat : ndarray, shape (B, N - n, n)
        The regressor ``[y_{k+i}]`` (a view).
    r : ndarray, shape (B, n, n)
        Its triangular factor, which has the regressor's singular values.
    """
    h = hankel(y2, order)  # (B, N - n, n + 1)
    a_mat, rhs = h[..., :order], h[..., order]
    q, r = np.linalg.qr(a_mat)
    coef = per_matrix_or_nan(np.linalg.solve, r, np.einsum("bij,bi->bj", q, rhs)[..., None])[..., 0]
    return eigvals_or_nan(companion(-coef)), a_mat, r


@scale_free()
def ls(y: np.ndarray, columns: int, order: int) -> PoleEstimate:
    """Least-squares characteristic polynomial (Prony): ``y_{k+n} = -sum_i a_i y_{k+i}``.

    Returns the roots of ``z^n + a_{n-1} z^{n-1} + ... + a_0`` fitted by least squares over
    ``k = 0 .. N - n - 1``.

    ``y`` (shape (..., N)), ``columns`` and ``order`` as for :func:`bench.kernels.mstd`;
    ``columns`` only has to be valid, the regressor has ``order`` columns. ``singular_values``
    are all ``order`` of the ``(N - n) x n`` regressor's, in the units of ``y``.
    """
    y2, lead = _flat(y)
    check_columns(y2.shape[-1], columns, order)
    poles, a_mat, _ = ls_fit(y2, order)
    sv = np.linalg.svd(a_mat, compute_uv=False)
    return PoleEstimate(poles.reshape(*lead, order), sv.reshape(*lead, sv.shape[-1]))


@scale_free()
def kung(y: np.ndarray, columns: int, order: int) -> PoleEstimate:
    """Kung's method: least-squares shift invariance of the left singular subspace of ``H``.

    ``U_n`` (``r x n``) spans the observability subspace; ``A = U_n[:-1]^+ U_n[1:]``, whose
    eigenvalues are the poles (computed with the same Sherman–Morrison form as MSTD).

    ``y`` (shape (..., N)), ``columns``, ``order`` and the :class:`PoleEstimate` returned as for
    :func:`bench.kernels.mstd` (``singular_values``: all of ``H``), except that Kung's method
    needs one row more, ``r - 1 >= order``.
    """
    y2, lead = _flat(y)
    check_columns(y2.shape[-1], columns, order, methods=("kung",))
    u, _, _, s_all = leading_svd(hankel(y2, columns), order)
    poles = eigvals_or_nan(shift_matrix(u))
    return PoleEstimate(poles.reshape(*lead, order), s_all.reshape(*lead, s_all.shape[-1]))


@scale_free()
def tls_esprit(y: np.ndarray, columns: int, order: int) -> PoleEstimate:
    """TLS-ESPRIT on the right signal subspace ``S`` of ``H`` (``(c+1) x n``).

    With ``[S[:-1], S[1:]] = W D V^T`` and ``V = [[V11, V12], [V21, V22]]`` (``n x n`` blocks),
    the TLS shift operator is ``-V12 V22^{-1}``; its eigenvalues are the poles.

    ``y`` (shape (..., N)), ``columns``, ``order`` and the :class:`PoleEstimate` returned as for
    :func:`bench.kernels.mstd` (``singular_values``: all of ``H``).
    """
    y2, lead = _flat(y)
    check_columns(y2.shape[-1], columns, order)
    _, _, v, s_all = leading_svd(hankel(y2, columns), order)
    pair = np.concatenate([v[:, :-1, :], v[:, 1:, :]], axis=2)
    # all 2n right singular vectors: with c < 2n rows the pair has a null space, and the TLS
    # solution lies in it
    vt = np.linalg.svd(pair, full_matrices=True)[2]
    vv = np.swapaxes(vt, -1, -2)
    v12, v22 = vv[:, :order, order:], vv[:, order:, order:]
    psi = -v12 @ per_matrix_or_nan(np.linalg.inv, v22)
    poles = eigvals_or_nan(psi)
    return PoleEstimate(poles.reshape(*lead, order), s_all.reshape(*lead, s_all.shape[-1]))


def antidiagonal_mean(h: np.ndarray, samples: int) -> np.ndarray:
    """Average a stack of ``r x m`` matrices along anti-diagonals into records.

    Parameters
    ----------
    h : ndarray, shape (B, r, m)
        The matrices.
    samples : int
        Record length, ``r + m - 1``.

    Returns
    -------
    ndarray, shape (B, samples)
        Entry ``k`` the mean of ``h[:, i, j]`` over ``i + j = k``.
    """
    b, r, m = h.shape
    out = np.zeros((b, samples))
    for j in range(m):
        out[:, j:j + r] += h[:, :, j]
    return out / _counts(r, samples)


def _counts(rows: int, samples: int) -> np.ndarray:
    """How many entries of a ``rows x (samples - rows + 1)`` matrix lie on each anti-diagonal."""
    k = np.arange(samples)
    return np.minimum.reduce([k + 1, np.full(samples, rows), np.full(samples, samples - rows + 1),
                              samples - k]).astype(float)


def lowrank_antidiagonal_mean(left: np.ndarray, right: np.ndarray, samples: int) -> np.ndarray:
    """:func:`antidiagonal_mean` of ``left @ right^T`` (``left`` (B, r, n), ``right`` (B, m, n)).

    The anti-diagonal sums of ``sum_l a_l b_l^T`` are the convolutions ``sum_l a_l * b_l``,
    taken by real FFTs of length ``r + m - 1`` (no ``r x m`` product is formed; rounding
    about ``1e-16`` of the largest entry). Each record is transformed on its own, so its result
    never depends on the others in the batch.

    Parameters
    ----------
    left : ndarray, shape (B, r, n)
        Left factor.
    right : ndarray, shape (B, m, n)
        Right factor.
    samples : int
        Record length, ``r + m - 1``.

    Returns
    -------
    ndarray, shape (B, samples)
        The anti-diagonal means of ``left @ right^T``.
    """
    r = left.shape[1]
    spectrum = np.einsum("bkl,bkl->bk", np.fft.rfft(left, samples, axis=1),
                         np.fft.rfft(right, samples, axis=1))
    return np.fft.irfft(spectrum, samples, axis=1) / _counts(r, samples)


def cadzow(y: np.ndarray, columns: int, order: int) -> tuple[np.ndarray, np.ndarray]:
    """Cadzow denoising of each record: the rank-``order`` structured Hankel approximation.

    Parameters
    ----------
    y : ndarray, shape (..., N)
        Sampled impulse or free-decay responses, any units; sample 0 is ``y[..., 0]``.
    columns : int
        Column count ``c`` of ERA's ``H1`` (``r = N - c`` rows); see :mod:`bench.kernels.hankel`.
    order : int
        Model order ``n``.

    Returns
    -------
    records : ndarray, shape (B, N)
        The denoised records, ``B`` the product of the batch axes, in the units of ``y``.
    iterations : ndarray of int, shape (B,)
        Iterations each record took (``CADZOW_MAX`` where the stopping rule was not met).
    """
    y2 = np.array(y, dtype=float).reshape(-1, np.shape(y)[-1])
    n_samp = y2.shape[-1]
    its = np.full(len(y2), CADZOW_MAX)
    active = np.arange(len(y2))
    cur = y2.copy()
    for it in range(1, CADZOW_MAX + 1):
        u, s, v, _ = leading_svd(hankel(cur[active], columns), order)
        new = lowrank_antidiagonal_mean(u * s[:, None, :], v, n_samp)
        change = np.linalg.norm(new - cur[active], axis=1) / np.linalg.norm(cur[active], axis=1)
        cur[active] = new
        done = change < CADZOW_TOL
        its[active[done]] = it
        active = active[~done]
        if not active.size:
            break
    return cur, its


@scale_free()
def mstd_iter(y: np.ndarray, columns: int, order: int) -> PoleEstimate:
    """MSTD on the Cadzow-denoised record (see :func:`cadzow` for the stopping rule).

    ``y`` (shape (..., N)), ``columns``, ``order`` and the :class:`PoleEstimate` returned as for
    :func:`bench.kernels.mstd` (``singular_values``: all of the denoised record's ``H``).
    """
    y2, lead = _flat(y)
    check_columns(y2.shape[-1], columns, order)
    den, _ = cadzow(y2, columns, order)
    est = mstd(den, columns, order)
    return PoleEstimate(est.poles.reshape(*lead, order),
                        est.singular_values.reshape(*lead, est.singular_values.shape[-1]))
