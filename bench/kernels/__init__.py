"""Pure, batched numerical kernels: arrays in, arrays out.

Nothing here reads configs or files, draws random numbers, logs or plots. Every function
accepts a leading batch axis (realisations) and returns arrays with the same leading axis.
"""

import numpy as np

from .era import era
from .family import cadzow, kung, ls, mstd_iter, tls_esprit
from .fast import era_mstd, hankel_gram, top_eigh
from .hankel import hankel, split_shifted
from .mimo import MIMO_ESTIMATORS, block_hankel, era_mimo, mstd_mimo
from .modal import assign_to_modes, continuous_poles, frequency_damping, sorted_by_frequency
from .mstd import mstd, shift_matrix
from .plain import era_loop, mstd_loop
from .subspace import PoleEstimate, leading_svd

#: Bumped whenever a kernel change can alter results (even in the last digit): stored work of
#: another kernel version is never mixed into a run (it is part of the study hash).
KERNEL_VERSION = 4

#: Estimators by config name; each is ``f(y, columns, order) -> PoleEstimate``.
ESTIMATORS = {"era": era, "mstd": mstd, "ls": ls, "kung": kung, "tls-esprit": tls_esprit,
              "mstd-iter": mstd_iter}
#: The same estimators as one plain full SVD per realisation (the baseline).
LOOP_ESTIMATORS = {"era": era_loop, "mstd": mstd_loop}


def estimate_poles(y, columns: int, order: int, methods, algorithm: str = "fast") -> dict:
    """Poles of every method in ``methods`` by one linear-algebra path.

    Parameters
    ----------
    y : ndarray, shape (R, N), or (R, N, outputs, inputs) for MIMO (ERA and MSTD only, by
        batched LAPACK SVD of the block Hankel matrix whatever ``algorithm``)
    columns, order : int
    methods : sequence of str
    algorithm : {"fast", "svd", "loop"}
        For ERA and MSTD: ``fast``: :func:`era_mstd` (one structured Gram shared by both,
        exact to its convergence test with a plain-SVD fallback); ``svd``: batched LAPACK SVD;
        ``loop``: one full SVD per realisation. The other estimators always use their batched
        LAPACK path.

    Returns
    -------
    dict
        Method -> :class:`PoleEstimate`.
    """
    if np.ndim(y) == 4:  # (R, N, outputs, inputs): block-Hankel ERA / MSTD, one path
        return {m: MIMO_ESTIMATORS[m](y, columns, order) for m in methods}
    out = {}
    shared = tuple(m for m in methods if m in ("era", "mstd"))
    if algorithm == "fast" and shared:
        out.update(era_mstd(y, columns, order, shared))
    table = LOOP_ESTIMATORS if algorithm == "loop" else ESTIMATORS
    for m in methods:
        if m not in out:
            # the family beyond ERA and MSTD has one (batched LAPACK) path
            out[m] = table.get(m, ESTIMATORS[m])(y, columns, order)
    return {m: out[m] for m in methods}

__all__ = [
    "ESTIMATORS",
    "MIMO_ESTIMATORS",
    "block_hankel",
    "era_mimo",
    "mstd_mimo",
    "cadzow",
    "kung",
    "ls",
    "mstd_iter",
    "tls_esprit",
    "KERNEL_VERSION",
    "LOOP_ESTIMATORS",
    "era_loop",
    "era_mstd",
    "estimate_poles",
    "hankel_gram",
    "mstd_loop",
    "top_eigh",
    "PoleEstimate",
    "assign_to_modes",
    "continuous_poles",
    "era",
    "frequency_damping",
    "hankel",
    "leading_svd",
    "mstd",
    "shift_matrix",
    "sorted_by_frequency",
    "split_shifted",
]
