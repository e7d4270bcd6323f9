"""The plain baseline: one full LAPACK SVD per realisation (``numpy.linalg.svd``, full matrices).

The reference the fast kernels are measured and checked against (``mstd-bench perf``); the same
formulas as :mod:`bench.kernels.era`, :mod:`bench.kernels.mstd`, :mod:`bench.kernels.family` and
:mod:`bench.kernels.mimo`, without batching. LS solves its least-squares problem by LAPACK's
SVD-based ``lstsq``; Cadzow's iterations take one SVD of the current record's Hankel matrix each
(only its rank-``order`` product is used, so the economy SVD).
"""

from __future__ import annotations

import numpy as np

from .contract import PoleEstimate, eigvals_or_nan, per_matrix_or_nan, scale_free
from .family import CADZOW_MAX, CADZOW_TOL, companion, lowrank_antidiagonal_mean
from .hankel import check_columns, hankel, split_shifted
from .mimo import block_hankel, block_shift_matrix
from .mstd import shift_matrix


def _per_record(y, columns, order, poles_of, svd_count, sample_axes=1) -> PoleEstimate:
    """Apply ``poles_of(record, columns, order) -> (poles, singular values)`` to each record.

    ``y`` has any leading batch axes before the ``sample_axes`` axes of one record (``(N,)`` or
    ``(N, p, q)``); the result has the same leading axes, ``svd_count`` singular values kept
    per record.
    """
    lead = y.shape[:y.ndim - sample_axes]
    flat = y.reshape((-1,) + y.shape[y.ndim - sample_axes:])
    poles = np.empty((len(flat), order), complex)
    svs = np.empty((len(flat), svd_count))
    for k, record in enumerate(flat):
        poles[k], svs[k] = poles_of(record, columns, order)
    return PoleEstimate(poles.reshape(*lead, order), svs.reshape(*lead, svd_count))


def _era_one(row, columns, order):
    h1, h2 = split_shifted(hankel(row, columns))
    u, s, vt = np.linalg.svd(h1, full_matrices=True)
    w = 1.0 / np.sqrt(s[:order])
    a = w[:, None] * (u[:, :order].T @ h2 @ vt[:order].T) * w[None, :]
    return eigvals_or_nan(a), s


def _mstd_one(row, columns, order):
    _, s, vt = np.linalg.svd(hankel(row, columns), full_matrices=True)
    return eigvals_or_nan(shift_matrix(vt[:order].T)), s


def _ls_one(row, columns, order):
    h = hankel(row, order)
    coef, _, _, s = np.linalg.lstsq(h[:, :order], -h[:, order], rcond=None)
    return eigvals_or_nan(companion(coef[None]))[0], s


def _kung_one(row, columns, order):
    u, s, _ = np.linalg.svd(hankel(row, columns), full_matrices=True)
    return eigvals_or_nan(shift_matrix(u[:, :order])), s


def _tls_esprit_one(row, columns, order):
    _, s, vt = np.linalg.svd(hankel(row, columns), full_matrices=True)
    v = vt[:order].T
    vv = np.linalg.svd(np.hstack([v[:-1], v[1:]]), full_matrices=True)[2].T
    n = order
    psi = -vv[:n, n:] @ per_matrix_or_nan(np.linalg.inv, vv[n:, n:])
    return eigvals_or_nan(psi), s


def _mstd_iter_one(row, columns, order):
    cur = np.array(row, dtype=float)
    for _ in range(CADZOW_MAX):
        u, s, vt = np.linalg.svd(hankel(cur, columns), full_matrices=False)
        new = lowrank_antidiagonal_mean((u[:, :order] * s[:order])[None], vt[:order].T[None],
                                        len(cur))[0]
        change = np.linalg.norm(new - cur) / np.linalg.norm(cur)
        cur = new
        if change < CADZOW_TOL:  # the stopping rule of bench.kernels.family.cadzow
            break
    return _mstd_one(cur, columns, order)


def _era_mimo_one(rec, columns, order):
    q = rec.shape[-1]
    h = block_hankel(rec, columns)
    u, s, vt = np.linalg.svd(h[:, :-q], full_matrices=True)
    w = 1.0 / np.sqrt(s[:order])
    a = w[:, None] * (u[:, :order].T @ h[:, q:] @ vt[:order].T) * w[None, :]
    return eigvals_or_nan(a), s


def _mstd_mimo_one(rec, columns, order):
    _, s, vt = np.linalg.svd(block_hankel(rec, columns), full_matrices=True)
    return eigvals_or_nan(block_shift_matrix(vt[:order].T, rec.shape[-1])), s


def _siso(y, columns, order, one, svd_columns, methods=()) -> PoleEstimate:
    y = np.asarray(y, dtype=float)
    check_columns(y.shape[-1], columns, order, methods=methods)
    return _per_record(y, columns, order, one, svd_columns)


def _mimo(y, columns, order, one, block_columns) -> PoleEstimate:
    y = np.asarray(y, dtype=float)
    n, p, q = y.shape[-3:]
    check_columns(n, columns, order, p, q)
    return _per_record(y, columns, order, one, min((n - columns) * p, block_columns * q), 3)


@scale_free()
def era_loop(y: np.ndarray, columns: int, order: int) -> PoleEstimate:
    """ERA poles of each record of ``y``, one full SVD per record.

    The plain baseline of :func:`bench.kernels.era`: the same parameters, conventions and
    returns (``singular_values``: all of ``H1``), record by record with ``numpy.linalg``.
    """
    return _siso(y, columns, order, _era_one, min(y.shape[-1] - columns, columns))  # H1


@scale_free()
def mstd_loop(y: np.ndarray, columns: int, order: int) -> PoleEstimate:
    """MSTD poles of each record of ``y``, one full SVD per record.

    The plain baseline of :func:`bench.kernels.mstd`: the same parameters, conventions and
    returns (``singular_values``: all of ``H``), record by record with ``numpy.linalg``.
    """
    return _siso(y, columns, order, _mstd_one, min(y.shape[-1] - columns, columns + 1))  # H


@scale_free()
def ls_loop(y: np.ndarray, columns: int, order: int) -> PoleEstimate:
    """LS (Prony) poles of each record of ``y``, one SVD-based ``lstsq`` per record.

    The plain baseline of :func:`bench.kernels.ls`: the same parameters, conventions and
    returns (``singular_values``: the ``(N - n) x n`` regressor's), record by record.
    """
    return _siso(y, columns, order, _ls_one, order)  # the (N - n) x n regressor


@scale_free()
def kung_loop(y: np.ndarray, columns: int, order: int) -> PoleEstimate:
    """Kung's poles of each record of ``y``, one full SVD per record.

    The plain baseline of :func:`bench.kernels.kung`: the same parameters, conventions and
    returns (``singular_values``: all of ``H``), record by record with ``numpy.linalg``.
    """
    return _siso(y, columns, order, _kung_one, min(y.shape[-1] - columns, columns + 1),
                 ("kung",))


@scale_free()
def tls_esprit_loop(y: np.ndarray, columns: int, order: int) -> PoleEstimate:
    """TLS-ESPRIT poles of each record of ``y``, one full SVD per record.

    The plain baseline of :func:`bench.kernels.tls_esprit`: the same parameters, conventions and
    returns (``singular_values``: all of ``H``), record by record with ``numpy.linalg``.
    """
    return _siso(y, columns, order, _tls_esprit_one, min(y.shape[-1] - columns, columns + 1))


@scale_free()
def mstd_iter_loop(y: np.ndarray, columns: int, order: int) -> PoleEstimate:
    """Cadzow-then-MSTD poles of each record of ``y``, one full SVD per iteration.

    The plain baseline of :func:`bench.kernels.mstd_iter`: the same parameters, conventions and
    returns (``singular_values``: all of the denoised ``H``), record by record with ``numpy.linalg``.
    """
    return _siso(y, columns, order, _mstd_iter_one, min(y.shape[-1] - columns, columns + 1))


@scale_free(3)
def era_mimo_loop(y: np.ndarray, columns: int, order: int) -> PoleEstimate:
    """Block-Hankel ERA poles of each record of ``y``, one full SVD per record.

    The plain baseline of :func:`bench.kernels.era_mimo`: the same parameters, conventions and
    returns (``singular_values``: all of ``H1``), record by record with ``numpy.linalg``.
    """
    return _mimo(y, columns, order, _era_mimo_one, columns)


@scale_free(3)
def mstd_mimo_loop(y: np.ndarray, columns: int, order: int) -> PoleEstimate:
    """Block-Hankel MSTD poles of each record of ``y``, one full SVD per record.

    The plain baseline of :func:`bench.kernels.mstd_mimo`: the same parameters, conventions and
    returns (``singular_values``: all of ``H``), record by record with ``numpy.linalg``.
    """
    return _mimo(y, columns, order, _mstd_mimo_one, columns + 1)
