"""The contract every estimator kernel keeps: its return type, the float range, failure as NaN.

:class:`PoleEstimate` is what a kernel returns; :func:`scale_free` makes a kernel exact over the
whole float range and turns a dead signal (zero or non-finite) into NaN poles;
:func:`per_matrix_or_nan` and :func:`eigvals_or_nan` turn a failing LAPACK call into NaN for that
matrix alone. A NaN pole is a counted failure downstream, never an exception that stops a sweep.
"""

from __future__ import annotations

import functools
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


# Peaks outside this range are brought back to ~1 before any product is formed: squared
# entries and Gram sums of ~N * c terms must neither overflow nor underflow.
_PEAK_RANGE = (2.0**-100, 2.0**100)


def per_matrix_or_nan(fn, a: np.ndarray, *more: np.ndarray) -> np.ndarray:
    """``fn`` (a batched LAPACK routine) over a stack of square matrices, NaN where it fails.

    A matrix with a non-finite entry (an exactly rank-deficient subspace divides by zero),
    a singular one, or one on which LAPACK does not converge yields NaN: a counted failure
    downstream, never an exception that stops a whole sweep. Other matrices get exactly
    ``fn``'s result (LAPACK treats each matrix of a stack on its own).

    Parameters
    ----------
    fn : callable
        ``numpy.linalg.eigvals``, ``solve`` or ``inv``.
    a : ndarray, shape (..., n, n)
    *more : ndarray
        Further per-matrix arguments with the same leading shape as ``a`` (the right-hand
        side of ``solve``).
    """
    a = np.asarray(a)
    lead = a.shape[:-2]
    ok = np.isfinite(a).all(axis=(-1, -2))
    if ok.all():
        try:
            return fn(a, *more)
        except np.linalg.LinAlgError:
            pass
    flat = a.reshape(-1, *a.shape[-2:])
    more = [np.reshape(m, (len(flat),) + np.shape(m)[len(lead):]) for m in more]
    probe = fn(np.eye(a.shape[-1]), *(m[0] for m in more))
    out = np.full((len(flat),) + probe.shape, np.nan, dtype=probe.dtype)
    for k in np.flatnonzero(ok.reshape(-1)):
        try:
            out[k] = fn(flat[k], *(m[k] for m in more))
        except np.linalg.LinAlgError:
            pass
    return out.reshape(lead + probe.shape)


def eigvals_or_nan(a: np.ndarray) -> np.ndarray:
    """Eigenvalues of each matrix in a stack (B, n, n), complex, NaN where there are none."""
    return per_matrix_or_nan(lambda m: np.linalg.eigvals(m).astype(complex), a)


def scale_free(sample_axes: int = 1):
    """Make an estimator ``f(y, columns, order) -> PoleEstimate`` safe over the float range.

    Poles do not depend on the scale of ``y`` and singular values scale with it, so each
    signal (the last ``sample_axes`` axes) whose peak lies outside ``[2^-100, 2^100]`` is
    multiplied by a power of 4, which is exact in binary floating point, and its singular
    values are scaled back. When every signal lies inside that range the kernel runs on ``y``
    untouched, so results there are bit for bit those of the unwrapped kernel (each row's
    result never depends on the other rows). An all-zero signal, or one with a NaN or an
    infinity, has no poles: NaN poles and zero singular values. The wrapped kernel may
    return one :class:`PoleEstimate` or a dict of them.
    """
    def wrap(kernel):
        @functools.wraps(kernel)
        def scaled(y, columns, order, *args, **kwargs):
            y = np.asarray(y, dtype=float)
            peak = np.max(np.abs(y), axis=tuple(range(-sample_axes, 0)), initial=0.0)
            live = np.isfinite(peak) & (peak > 0)
            inside = (peak >= _PEAK_RANGE[0]) & (peak <= _PEAK_RANGE[1])
            # rank-deficient data divide by zero on the way to NaN poles: counted, not warned
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                if inside.all():
                    return kernel(y, columns, order, *args, **kwargs)
                k = np.where(inside | ~live, 0, np.frexp(peak)[1] // 2)
                ys = np.ldexp(y, (-2 * k).reshape(k.shape + (1,) * sample_axes))
                if y.ndim == sample_axes:  # one signal: give the kernel a batch of one
                    ys, k, live = ys[None], k[None], live[None]
                est = kernel(ys[live], columns, order, *args, **kwargs)
            out = _unscale(est, k, live)
            if y.ndim == sample_axes:
                out = ({m: PoleEstimate(e.poles[0], e.singular_values[0]) for m, e in out.items()}
                       if isinstance(out, dict) else PoleEstimate(out.poles[0], out.singular_values[0]))
            return out
        return scaled
    return wrap


def _unscale(est, k, live):
    """Undo :func:`scale_free`'s scaling on one estimate or a dict of them; NaN where dead."""
    if isinstance(est, dict):
        return {m: _unscale(e, k, live) for m, e in est.items()}
    poles = np.full(live.shape + est.poles.shape[1:], np.nan, dtype=complex)
    sv = np.zeros(live.shape + est.singular_values.shape[1:])
    poles[live] = est.poles
    sv[live] = np.ldexp(est.singular_values, 2 * k[live][:, None])
    return PoleEstimate(poles, sv)
