"""Working memory of the estimator kernels, estimated before they run.

A caller that is about to run a kernel on ``batch`` records of ``samples`` samples can ask how
much memory the kernel will hold at its peak, and refuse work that would not fit instead of
failing half-way. The estimates count the large arrays each path allocates (the Hankel copies,
Gram matrices and SVD factors); they are upper bounds to within the small per-matrix workspace.
"""

from __future__ import annotations

import math

_F8 = 8  # bytes per float64
#: Signals per block of the fast path (:data:`bench.kernels.fast.BLOCK`), kept in step with it.
_FAST_BLOCK = 32


def working_bytes(method: str, algorithm: str, samples: int, columns: int, order: int,
                  batch: int, outputs: int = 1, inputs: int = 1) -> int:
    """Peak bytes a kernel allocates for ``batch`` records, besides the records themselves.

    Parameters
    ----------
    method : str
        Estimator name (``era``, ``mstd``, ``ls``, ``kung``, ``tls-esprit``, ``mstd-iter``).
    algorithm : {"fast", "svd", "loop"}
        The linear-algebra path (see :func:`bench.kernels.estimate_poles`).
    samples, columns, order, batch : int
        Record length ``N``, column count ``c`` of ``H1``, model order, number of records.
    outputs, inputs : int
        Channels of a MIMO record (block Hankel ``(r p) x ((c + 1) q)``).

    Returns
    -------
    int
        Bytes.
    """
    rows = (samples - columns) * outputs
    cols = (columns + 1) * inputs
    small = min(rows, cols)
    if algorithm == "fast" and method != "ls":
        # blocks of signals: the Gram of the smaller (block) Hankel side, its leading block and
        # the bordered block, the Hankel copy, Ritz blocks (Cadzow's iterations hold less)
        m = min((columns + 1) * inputs, (samples - columns + 1) * outputs)
        copy = (samples - columns + 1) * outputs * (columns + 1) * inputs
        per = 3 * m * m + copy + 12 * m * (order + 8 + 4 * max(outputs, inputs)) + 8 * samples
        return _F8 * min(batch, _FAST_BLOCK) * per
    if algorithm == "loop" and method != "ls":
        # one signal at a time, full_matrices=True: U is rows x rows, V cols x cols
        return _F8 * (rows * rows + cols * cols + 2 * rows * cols)
    if method == "ls":
        n = order
        return _F8 * batch * 4 * (samples - n) * (n + 1)
    # batched LAPACK SVD of the stack: its input copy, U, V^T and the products formed after
    svd = rows * cols + rows * small + small * cols
    per = svd + rows * cols  # the block Hankel copy (MIMO) or ERA's H2 products
    if method == "mstd-iter":
        per += 2 * rows * cols + 2 * samples  # Cadzow's low-rank product and new records
    return _F8 * batch * per


def records_bytes(batch: int, samples: int, channels: int = 1) -> int:
    """Bytes of ``batch`` records with their noise (two float64 arrays of that shape)."""
    return 2 * _F8 * batch * samples * channels


def human(nbytes: float) -> str:
    """``nbytes`` as a short figure in MiB, GiB or TiB."""
    for unit, size in (("TiB", 2**40), ("GiB", 2**30)):
        if nbytes >= size:
            return f"{nbytes / size:.1f} {unit}"
    return f"{math.ceil(nbytes / 2**20)} MiB"
