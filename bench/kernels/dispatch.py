"""Dispatch: every built-in estimator by name, on one of three linear-algebra paths."""

from __future__ import annotations

import numpy as np

from .era import era
from .family import kung, ls, mstd_iter, tls_esprit
from .fast import SHARED, era_mstd, era_mstd_mimo, ls_fast, mstd_iter_fast
from .mimo import MIMO_ESTIMATORS
from .mstd import mstd
from .plain import (
    era_loop,
    era_mimo_loop,
    kung_loop,
    ls_loop,
    mstd_iter_loop,
    mstd_loop,
    mstd_mimo_loop,
    tls_esprit_loop,
)

#: Estimators by config name; each is ``f(y, columns, order) -> PoleEstimate`` (batched LAPACK).
ESTIMATORS = {"era": era, "mstd": mstd, "ls": ls, "kung": kung, "tls-esprit": tls_esprit,
              "mstd-iter": mstd_iter}
#: The same estimators as one plain SVD per realisation (the baseline).
LOOP_ESTIMATORS = {"era": era_loop, "mstd": mstd_loop, "ls": ls_loop, "kung": kung_loop,
                   "tls-esprit": tls_esprit_loop, "mstd-iter": mstd_iter_loop}
#: Block-Hankel ERA and MSTD, one plain SVD per record.
MIMO_LOOP_ESTIMATORS = {"era": era_mimo_loop, "mstd": mstd_mimo_loop}


def estimate_poles(y, columns: int, order: int, methods, algorithm: str = "fast") -> dict:
    """Poles of every method in ``methods`` by one linear-algebra path.

    Parameters
    ----------
    y : ndarray, shape (R, N), or (R, N, outputs, inputs) for MIMO (ERA and MSTD only)
    columns, order : int
    methods : sequence of str
    algorithm : {"fast", "svd", "loop"}
        ``fast``: the Gram paths of :mod:`bench.kernels.fast`, exact to their convergence test
        with a plain-SVD fallback: ERA, MSTD, Kung and TLS-ESPRIT from one structured Gram
        matrix (:func:`era_mstd`; :func:`era_mstd_mimo` for MIMO), LS with the singular values
        of its small triangular factor (:func:`ls_fast`), Cadzow's iterations warm-started
        from one another (:func:`mstd_iter_fast`); ``svd``: batched LAPACK SVDs
        (:data:`ESTIMATORS`, :data:`MIMO_ESTIMATORS`); ``loop``: one plain SVD per
        realisation (:data:`LOOP_ESTIMATORS`, :data:`MIMO_LOOP_ESTIMATORS`).

    Returns
    -------
    dict
        Method -> :class:`PoleEstimate`. On the fast path ``singular_values`` holds the
        ``order`` leading ones; on the others all of them.
    """
    if np.ndim(y) == 4:  # (R, N, outputs, inputs): block-Hankel ERA / MSTD
        if algorithm == "fast":
            return era_mstd_mimo(y, columns, order, tuple(methods))
        table = MIMO_LOOP_ESTIMATORS if algorithm == "loop" else MIMO_ESTIMATORS
        return {m: table[m](y, columns, order) for m in methods}
    if algorithm != "fast":
        table = LOOP_ESTIMATORS if algorithm == "loop" else ESTIMATORS
        return {m: table[m](y, columns, order) for m in methods}
    out = {}
    shared = tuple(m for m in methods if m in SHARED)
    if shared:
        out.update(era_mstd(y, columns, order, shared))
    for m in methods:
        if m == "ls":
            out[m] = ls_fast(y, columns, order)
        elif m == "mstd-iter":
            out[m] = mstd_iter_fast(y, columns, order)
    return {m: out[m] for m in methods}



__all__ = ["ESTIMATORS", "LOOP_ESTIMATORS", "MIMO_ESTIMATORS", "MIMO_LOOP_ESTIMATORS", "SHARED",
           "estimate_poles"]
