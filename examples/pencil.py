"""A worked example of an mstd-bench estimator plugin: Hua and Sarkar's matrix pencil.

Use it from a study config (paths are relative to the config's folder)::

    [estimate]
    methods = ["era", "mstd", "pencil"]
    [estimate.plugins]
    pencil = "pencil.py:estimate"

The contract (see :mod:`bench.methods`): ``estimate(y, *, columns, order, dt)`` receives a
float64 array ``(R, N)``, a batch of records with sample 0 first, and returns the discrete-time
poles ``z`` of each record as an array ``(R, m)``, NaN where none was found. ``columns`` is the
column count ``c`` of ERA's ``H1`` in mstd-bench's Hankel convention: the data Hankel matrix is
``H[i, j] = y[i + j]`` with ``N - c`` rows and ``c + 1`` columns.

The matrix pencil with pencil parameter ``L = c`` takes the SVD of ``H``, keeps the ``order``
leading right singular vectors ``V`` (``(c + 1) x order``), and solves the shift equation
``V[:-1] Z = V[1:]`` in the least-squares sense; the poles are the eigenvalues of ``Z``. That is
the least-squares form of MSTD, so this plugin reproduces mstd-bench's ``mstd`` to rounding: a
check that a plugin enters the benchmark exactly as a built-in estimator does.

References
----------
Y. Hua and T. K. Sarkar, "Matrix pencil method for estimating parameters of exponentially
damped/undamped sinusoids in noise", IEEE Trans. Acoust., Speech, Signal Process. 38(5),
814-824, 1990.
"""

import numpy as np


def estimate(y, *, columns, order, dt):
    """Discrete poles of each record by the (total-least-squares) matrix pencil."""
    y = np.asarray(y, dtype=float)
    rows = y.shape[1] - columns
    poles = np.full((len(y), order), np.nan + 0j)
    for k, record in enumerate(y):
        if not np.isfinite(record).all():
            continue  # no poles: a counted failure
        hankel = np.lib.stride_tricks.sliding_window_view(record, columns + 1)[:rows]
        _, s, vt = np.linalg.svd(hankel, full_matrices=False)
        if s[order - 1] <= s[0] * 1e-14:
            continue  # rank-deficient record: no poles to find
        v = vt[:order].T
        shift = np.linalg.lstsq(v[:-1], v[1:], rcond=None)[0]
        poles[k] = np.linalg.eigvals(shift)
    return poles
