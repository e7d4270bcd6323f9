"""Public API: modal parameters of one response or a batch, by ERA or MSTD."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .kernels import ESTIMATORS, continuous_poles, frequency_damping, sorted_by_frequency
from .kernels.hankel import check_columns


@dataclass(frozen=True)
class Identification:
    """Result of :func:`identify`.

    Attributes
    ----------
    frequency_hz : ndarray, shape (order // 2,) or (R, order // 2)
        Natural frequencies ``|s| / (2 pi)`` (Hz) of the oscillatory poles (``Im z > 0``), in
        ascending order; NaN where fewer oscillatory poles were found.
    damping : ndarray, same shape
        Damping ratios ``-Re(s) / |s|`` (dimensionless), matching ``frequency_hz``.
    poles : ndarray, complex, same shape
        Continuous poles ``s = ln(z) / dt`` (rad/s), matching ``frequency_hz``.
    singular_values : ndarray, shape (k,) or (R, k)
        Singular values of the matrix the method decomposes (``H1`` for ERA, ``H`` for MSTD),
        descending, in the units of ``y``: their drop after ``order`` supports the order.
    """

    frequency_hz: np.ndarray
    damping: np.ndarray
    poles: np.ndarray
    singular_values: np.ndarray


def identify(y, *, dt: float, order: int, columns: int, method: str = "mstd") -> Identification:
    """Identify modal parameters of sampled impulse or free-decay responses.

    Parameters
    ----------
    y : array_like, shape (N,) or (R, N)
        The response (any units), sample 0 first; a 2-D array is R independent records.
    dt : float
        Sampling interval (s).
    order : int
        Model order, even: twice the number of modes sought.
    columns : int
        Column count ``c`` of ERA's ``H1``; ``H`` is ``(N - c) x (c + 1)`` with
        ``H[i, j] = y[i + j]`` (see :mod:`bench.kernels.hankel`).
    method : {"era", "mstd", "ls", "kung", "tls-esprit", "mstd-iter"}
        See :mod:`bench.kernels.family` for the estimators beyond ERA and MSTD.

    Returns
    -------
    Identification

    Raises
    ------
    ValueError
        On a bad argument, naming it and its value.

    Examples
    --------
    >>> import numpy as np, bench
    >>> t = np.arange(200) * 0.2
    >>> y = np.exp(-0.02 * t) * np.sin(np.sqrt(1 - 0.02**2) * t)
    >>> r = bench.identify(y, dt=0.2, order=2, columns=100, method="era")
    >>> print(f"{r.frequency_hz[0]:.6f} Hz, damping {r.damping[0]:.6f}")
    0.159155 Hz, damping 0.020000
    """
    if method not in ESTIMATORS:
        raise ValueError(f"method={method!r}: must be one of {', '.join(ESTIMATORS)}")
    if isinstance(order, bool) or not isinstance(order, int | np.integer) or order < 2 or order % 2:
        raise ValueError(f"order={order!r}: must be an even integer >= 2")
    if not (isinstance(dt, int | float | np.floating) and np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt={dt!r}: must be a finite number > 0 (seconds)")
    arr = np.asarray(y, dtype=float)
    if arr.ndim not in (1, 2):
        raise ValueError(f"y has shape {arr.shape}: must be (N,) or (R, N)")
    if not np.isfinite(arr).all():
        raise ValueError("y contains NaN or infinity")
    if isinstance(columns, bool) or not isinstance(columns, int | np.integer):
        raise ValueError(f"columns={columns!r}: must be an integer")
    check_columns(arr.shape[-1], int(columns), int(order))
    batch = arr[None] if arr.ndim == 1 else arr
    est = ESTIMATORS[method](batch, int(columns), int(order))
    s = sorted_by_frequency(continuous_poles(est.poles, dt), order // 2)
    f, d = frequency_damping(s)
    sv = est.singular_values
    if arr.ndim == 1:
        f, d, s, sv = f[0], d[0], s[0], sv[0]
    return Identification(frequency_hz=f, damping=d, poles=s, singular_values=sv)
