"""Hankel matrices of sampled responses: the one place the convention lives.

Convention
----------
For a record ``y_0 .. y_{N-1}`` and a column count ``c`` (the columns of ERA's ``H1``):

* ``r = N - c`` rows;
* the data Hankel matrix ``H`` is ``r x (c + 1)`` with ``H[i, j] = y[i + j]``, so it uses
  every sample from ``y_0`` (sample 0 included) to ``y_{N-1}`` exactly once on its last
  anti-diagonal;
* ``H1 = H[:, :c]`` (drop the last column) and ``H2 = H[:, 1:]`` (drop the first), so ``H2``
  is ``H1`` shifted by one sample. At ``c = N / 2`` ``H1`` is square.

All functions take a leading batch axis (or several): ``y`` has shape ``(..., N)``.
"""

from __future__ import annotations

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

# Estimators whose shift equation needs more than H1's own rule: Kung's method solves
# U[:-1] A = U[1:] on the r x n left subspace, which determines A only if r - 1 >= n.
_FEWER_COLUMNS = {"kung": 1}


def column_range(samples: int, order: int, outputs: int = 1, inputs: int = 1,
                 methods: tuple[str, ...] = ()) -> tuple[int, int]:
    """The column counts ``c`` (inclusive bounds) that leave ``H1`` at least ``order`` rows and columns.

    The rule: ``(N - c) p >= order`` and ``c q >= order``, with at least one block row and column;
    Kung's method (among ``methods``) needs one row more, ``N - c - 1 >= order``.

    Parameters
    ----------
    samples : int
        Record length ``N``.
    order : int
        Model order ``n`` (number of retained singular values).
    outputs, inputs : int
        Block size ``p x q`` of a MIMO record (1 x 1 for a single channel).
    methods : tuple of str, optional
        The estimators that will run on these column counts.

    Returns
    -------
    (lo, hi) : tuple of int
        Empty (``lo > hi``) when no column count is valid.
    """
    lo = max(1, -(-order // inputs))
    hi = samples - max(1, -(-order // outputs))
    hi -= max((_FEWER_COLUMNS.get(m, 0) for m in methods), default=0)
    return lo, hi


def check_columns(samples: int, columns: int, order: int, outputs: int = 1,
                  inputs: int = 1, methods: tuple[str, ...] = ()) -> None:
    """Raise ``ValueError`` unless ``columns`` is in :func:`column_range`.

    Parameters
    ----------
    samples : int
        Record length ``N``.
    columns : int
        Column count ``c`` of ``H1`` (block columns for a MIMO record).
    order : int
        Model order ``n`` (number of retained singular values).
    outputs, inputs : int
        Block size of a MIMO record.
    methods : tuple of str, optional
        The estimators that will run.
    """
    lo, hi = column_range(samples, order, outputs, inputs, methods)
    if not lo <= columns <= hi:
        raise ValueError(f"columns={columns} " + column_rule(samples, columns, order, outputs,
                                                             inputs, methods))


def column_rule(samples: int, columns: int, order: int, outputs: int = 1, inputs: int = 1,
                methods: tuple[str, ...] = ()) -> str:
    """Why ``columns`` is not valid (see :func:`column_range`), as the end of a message.

    The parameters are those of :func:`check_columns`.
    """
    lo, hi = column_range(samples, order, outputs, inputs, methods)
    rows = samples - columns
    shape = f"{rows * outputs} x {columns * inputs}"
    block = f" ({outputs} outputs, {inputs} inputs)" if outputs * inputs > 1 else ""
    valid = f"valid column counts are {lo} .. {hi}" if lo <= hi else "no column count is valid"
    # the note only where Kung's extra row is what the column count misses
    extra = [m for m in methods if m in _FEWER_COLUMNS and rows * outputs - _FEWER_COLUMNS[m] < order]
    more = (f" ({', '.join(extra)} needs one row more: r - 1 >= order)" if extra else "")
    return (f"leaves H1 {shape} for samples={samples}{block}; both sides must be at least "
            f"order={order}{more}: {valid}")


def hankel(y: np.ndarray, columns: int) -> np.ndarray:
    """Data Hankel matrix ``H`` (``r x (c+1)``, ``H[i, j] = y[i+j]``) as a read-only view.

    Parameters
    ----------
    y : ndarray, shape (..., N)
        Sampled responses (any units); the last axis is time.
    columns : int
        Column count ``c`` of ``H1``; ``H`` has ``c + 1`` columns and ``N - c`` rows.

    Returns
    -------
    ndarray, shape (..., N - c, c + 1)
        A strided view (no copy) of ``y``.
    """
    y = np.asarray(y)
    n = y.shape[-1]
    if not 1 <= columns < n:
        raise ValueError(f"columns={columns} must be in 1 .. {n - 1} for {n} samples")
    return sliding_window_view(y, columns + 1, axis=-1)


def split_shifted(h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(H1, H2)``: ``H`` without its last column and without its first column (views).

    Parameters
    ----------
    h : ndarray, shape (..., r, c + 1)
        A data Hankel matrix (:func:`hankel`).
    """
    return h[..., :, :-1], h[..., :, 1:]
