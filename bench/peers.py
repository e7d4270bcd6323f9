"""Other libraries' ERA-type estimators behind the mstd-bench estimator contract.

Each adapter runs one record at a time through a third-party implementation and follows the
contract the method registry calls::

    estimate(y, *, columns, order, dt) -> poles

``y`` is a float64 array ``(R, N)`` of impulse or free-decay records (sample 0 first, at
``t = 0``); the result is a complex array ``(R, order)`` of discrete-time poles ``z``, unsorted,
NaN where a pole was not found. A record with a NaN or an infinity is not given to the peer
(it has no poles, as in :mod:`bench.kernels`); a record on which the peer fails numerically (an
all-zero record, for instance) gives a NaN row, a counted failure, and never stops the batch.
Bad arguments (shape, column count, order, ``dt``) raise ``ValueError`` naming the value before
any record is run; an error of any other kind inside a peer propagates.

Every adapter maps our column count ``c`` (the columns of ERA's ``H1``, ``r = N - c`` rows,
see :mod:`bench.kernels.hankel`) onto the peer's own Hankel parameters so that the peer's
shifted pair of Hankel matrices is exactly our ``(H1, H2)``: all three then compute ERA's poles
(PyDMD by a similar matrix) and agree with :func:`bench.kernels.era` to rounding.

The peers are optional (``pip install 'mstd-bench[peers]'``): this module imports none of them;
each adapter imports its package on first call, and :func:`available` tells without importing.
"""

from __future__ import annotations

import importlib.util
import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .kernels.hankel import check_columns


@dataclass(frozen=True)
class Peer:
    """One peer implementation, as the method registry sees it.

    Attributes
    ----------
    estimate : callable
        ``estimate(y, *, columns, order, dt) -> ndarray`` (see the module docstring).
    distribution : str
        Import name of the package the adapter needs (for all three peers also the name of its
        PyPI distribution).
    summary : str
        One line naming the library and the algorithm.
    """

    estimate: Callable[..., np.ndarray]
    distribution: str
    summary: str


def _is_int(value) -> bool:
    return isinstance(value, int | np.integer) and not isinstance(value, bool)


def _checked(y, columns, order, dt) -> tuple[np.ndarray, int, int, float]:
    """The arguments of the contract, validated, as (records, columns, order, dt)."""
    y = np.asarray(y, dtype=float)
    if y.ndim != 2:
        raise ValueError(f"y has shape {y.shape}: must be (R, N), a batch of records")
    for name, value in (("columns", columns), ("order", order)):
        if not _is_int(value):
            raise ValueError(f"{name}={value!r}: must be an integer")
    if order < 1:
        raise ValueError(f"order={order!r}: must be >= 1")
    check_columns(y.shape[1], int(columns), int(order))
    if not (isinstance(dt, int | float | np.integer | np.floating) and math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt={dt!r}: must be a finite number > 0 (seconds)")
    return y, int(columns), int(order), float(dt)


def _per_record(y: np.ndarray, order: int, solve: Callable[[np.ndarray], np.ndarray],
                failures: tuple[type[BaseException], ...]) -> np.ndarray:
    """``solve`` on each finite record; its poles, or NaN where it raised one of ``failures``.

    A peer that returns fewer than ``order`` poles leaves the rest of its row NaN.
    """
    out = np.full((y.shape[0], order), np.nan, dtype=complex)
    # degenerate records divide by zero on the way to a failure: counted, not warned
    with np.errstate(all="ignore"):
        for k, record in enumerate(y):
            if not np.isfinite(record).all():
                continue  # LAPACK would print to the terminal and fail
            try:
                poles = np.asarray(solve(record)).astype(complex).ravel()
            except failures:
                continue
            if poles.size > order:
                raise RuntimeError(f"the peer returned {poles.size} poles for order={order}")
            out[k, : poles.size] = poles
    return out


def control_era(y: np.ndarray, *, columns: int, order: int, dt: float) -> np.ndarray:
    """Discrete poles by python-control's ERA, ``control.eigensys_realization``.

    Parameters
    ----------
    y : ndarray, shape (R, N)
        Impulse or free-decay records (any units); sample 0 is ``y[:, 0]``, at ``t = 0``.
    columns : int
        Column count ``c`` of ERA's ``H1`` (``r = N - c`` rows).
    order : int
        Model order ``n`` (singular values kept), python-control's ``r``.
    dt : float
        Sampling interval (s), passed as python-control's ``dt`` (it scales ``B`` only).

    Returns
    -------
    ndarray, complex, shape (R, order)
        Eigenvalues of the identified ``A`` (``StateSpace.poles()``), NaN for a record with a
        non-finite sample or on which they cannot be computed.

    Notes
    -----
    Mapping: ``eigensys_realization(np.r_[0.0, y_k], r=order, m=N - c, n=c, dt=dt)``.
    python-control takes sample 0 of its data as the feed-through ``D`` and builds its Hankel
    matrix from sample 1 on: ``H[i, j] = data[1 + i + j]`` for ``m`` block rows and ``n + 1``
    block columns, ``Hf = H[:, :n]``, ``Hl = H[:, 1:]`` (it needs ``len(data) - 1 >= m + n``).
    With a zero sample prepended as ``D``, ``data[1 + i + j] = y[i + j]``: its ``Hf`` and ``Hl``
    are exactly our ``H1`` and ``H2`` over ``y_0 .. y_{N-1}`` (sample 0 included), and its
    balanced realisation ``A = S^-1/2 U^T Hl V S^-1/2`` is ERA's, so the poles equal
    :func:`bench.kernels.era`'s to rounding. Calling it on ``y_k`` itself would drop sample 0
    (its Hankel would start at ``y_1``). An all-zero record gives a NaN ``A``, whose
    eigenvalues raise ``LinAlgError``: a NaN row.

    References
    ----------
    .. [1] J.-N. Juang and R. S. Pappa, "An eigensystem realization algorithm for modal
       parameter identification and model reduction", J. Guidance, Control, and Dynamics 8(5),
       620-627 (1985).
    .. [2] S. Fuller, B. Greiner, J. Moore, R. Murray, R. van Paassen and R. Yorke, "The Python
       Control Systems Library (python-control)", 60th IEEE Conference on Decision and Control
       (2021), 4875-4881.
    .. [3] python-control documentation, ``control.eigensys_realization``,
       https://python-control.readthedocs.io/en/0.10.2/generated/control.eigensys_realization.html
    """
    y, columns, order, dt = _checked(y, columns, order, dt)
    import control

    rows = y.shape[1] - columns

    def solve(record):
        data = np.concatenate(([0.0], record))  # the leading sample is python-control's D
        sysd, _ = control.eigensys_realization(data, r=order, m=rows, n=columns, dt=dt)
        return sysd.poles()

    return _per_record(y, order, solve, (np.linalg.LinAlgError,))


def pydmd_hankel(y: np.ndarray, *, columns: int, order: int, dt: float) -> np.ndarray:
    """Discrete poles by PyDMD's Hankel (delay-embedded) DMD, ``pydmd.HankelDMD``.

    Parameters
    ----------
    y : ndarray, shape (R, N)
        Impulse or free-decay records (any units); sample 0 is ``y[:, 0]``.
    columns : int
        Column count ``c`` of ERA's ``H1``; the delays are ``d = N - c``.
    order : int
        Model order ``n``, PyDMD's ``svd_rank`` (passed as a Python ``int``: PyDMD reads any
        other type, ``numpy.int64`` included, as "no truncation").
    dt : float
        Sampling interval (s); DMD's eigenvalues are per sample, so it is checked but unused.

    Returns
    -------
    ndarray, complex, shape (R, order)
        DMD eigenvalues (``HankelDMD.eigs``), NaN for a record with a non-finite sample or on
        which PyDMD fails (``LinAlgError``, e.g. an all-zero record).

    Notes
    -----
    Mapping: ``HankelDMD(svd_rank=order, d=N - c, tlsq_rank=0, forward_backward=False,
    rescale_mode=None).fit(y_k[None, :])``. PyDMD stacks ``d`` delayed copies of the scalar
    series into the snapshot matrix ``X[i, j] = y[i + j]``, ``d x (N - d + 1)``, which with
    ``d = N - c`` is our ``H`` over ``y_0 .. y_{N-1}`` (sample 0 included), and runs exact-data
    projected DMD on ``(X[:, :-1], X[:, 1:]) = (H1, H2)``: with ``H1 = U S V^T`` truncated to
    ``order``, ``Atilde = U^T H2 V S^-1 = S^1/2 A S^-1/2``, a diagonal similarity of ERA's
    ``A``, so its eigenvalues are ERA's to rounding. The options that would change them (total
    least squares, forward-backward DMD, rescaling) are pinned off. Beyond ERA's work PyDMD
    computes the condition number of the snapshot matrix (a second full SVD; it warns when it
    exceeds 1e5, as it always does for low-rank data: that warning is silenced here), the DMD
    modes and their amplitudes (a least-squares solve); none of these touch the eigenvalues.

    References
    ----------
    .. [1] H. Arbabi and I. Mezic, "Ergodic theory, dynamic mode decomposition, and computation
       of spectral properties of the Koopman operator", SIAM J. Applied Dynamical Systems 16(4),
       2096-2126 (2017).
    .. [2] J. H. Tu, C. W. Rowley, D. M. Luchtenburg, S. L. Brunton and J. N. Kutz, "On dynamic
       mode decomposition: theory and applications", J. Computational Dynamics 1(2), 391-421
       (2014) (DMD of Hankel data and ERA).
    .. [3] N. Demo, M. Tezzele and G. Rozza, "PyDMD: Python Dynamic Mode Decomposition",
       J. Open Source Software 3(22), 530 (2018); documentation https://pydmd.github.io/PyDMD/
    """
    y, columns, order, dt = _checked(y, columns, order, dt)
    from pydmd import HankelDMD

    delays = y.shape[1] - columns

    def solve(record):
        dmd = HankelDMD(svd_rank=order, d=delays, tlsq_rank=0, forward_backward=False,
                        rescale_mode=None)
        dmd.fit(record[None, :])
        return dmd.eigs

    # warnings.catch_warnings changes process-wide state: run adapters in processes, not threads
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Input data condition number",
                                category=UserWarning, module="pydmd")
        return _per_record(y, order, solve, (np.linalg.LinAlgError,))


def pyyeti_era(y: np.ndarray, *, columns: int, order: int, dt: float) -> np.ndarray:
    """Discrete poles by pyYeti's ERA, ``pyyeti.era.ERA``.

    Parameters
    ----------
    y : ndarray, shape (R, N)
        Impulse or free-decay records (any units); sample 0 is ``y[:, 0]``.
    columns : int
        Column count ``c`` of ERA's ``H1``: pyYeti's ``beta``; ``alpha = N - c``.
    order : int
        Model order ``n``, even (pyYeti rounds an odd count of singular values up): pyYeti's
        ``svd_tol`` (a value >= 1 is the number of singular values kept).
    dt : float
        Sampling interval (s); pyYeti's sample rate is ``sr = 1 / dt``.

    Returns
    -------
    ndarray, complex, shape (R, order)
        Discrete eigenvalues ``ERA.eigs`` (ordered by frequency in pairs), NaN for a record
        with a non-finite sample or on which pyYeti fails, and NaN for a pair its mode
        selection drops.

    Notes
    -----
    Mapping: ``ERA(y_k, sr=1/dt, svd_tol=order, alpha=N - c, beta=c, auto=True,
    verbose=False, show_plot=False, all_lower_limits=-inf, damp_range=(-inf, inf),
    freq_range=(-inf, inf))``. pyYeti keeps sample 0 and builds ``H_0[i, j] = y[i + j]`` and
    ``H_1[i, j] = y[i + j + 1]`` for ``alpha`` block rows and ``beta`` block columns (it caps
    ``alpha`` at ``N - 2`` and ``beta`` at ``N - alpha``; both caps are inactive for
    ``2 <= c < N``): exactly our ``H1`` and ``H2`` over ``y_0 .. y_{N-1}``. With ``H_0 = R S
    S_T`` truncated to ``svd_tol`` values, ``A_hat = S^-1/2 R^T H_1 S_T^T S^-1/2`` is ERA's
    ``A`` (ref. [1], eq. 5.34), so its eigenvalues equal :func:`bench.kernels.era`'s to
    rounding. ``auto=True`` with ``verbose=False`` replaces the interactive mode selection
    (which reads from standard input) and prints nothing, ``show_plot=False`` draws nothing,
    and the open limits keep every mode, so ``eigs`` holds all ``order`` eigenvalues, except a
    pair whose indicators are NaN (degenerate data), which the selection drops. pyYeti also
    computes its mode indicators and simulates the fit (work beyond ERA's). It fails on an
    all-zero record (``ValueError`` from a non-finite ``A_hat``), and with ``RuntimeError``
    when every pair's indicators are NaN: a NaN row. Its indicators overflow or underflow for
    records far from unit scale (for the Note's record, a peak above about 1e155 or below about
    1e-165), which then fail the same way; the other two peers, like our kernels, do not.

    References
    ----------
    .. [1] J.-N. Juang, Applied System Identification, Prentice Hall (1994), ch. 5.
    .. [2] J.-N. Juang and R. S. Pappa, "An eigensystem realization algorithm for modal
       parameter identification and model reduction", J. Guidance, Control, and Dynamics 8(5),
       620-627 (1985).
    .. [3] pyYeti documentation, ``pyyeti.era.ERA``, https://pyyeti.readthedocs.io/
    """
    y, columns, order, dt = _checked(y, columns, order, dt)
    if order % 2:
        raise ValueError(f"order={order}: pyyeti-era needs an even order (pyYeti keeps an even "
                         "number of singular values)")
    with np.printoptions():  # pyYeti's modules set numpy's legacy printing on first import
        from pyyeti.era import ERA

    rows = y.shape[1] - columns
    sr = 1.0 / dt
    everything = (-np.inf, np.inf)

    def solve(record):
        with np.printoptions():  # as above, for what pyYeti imports while it runs
            fit = ERA(record, sr, svd_tol=order, alpha=rows, beta=columns, auto=True,
                      verbose=False, show_plot=False, all_lower_limits=-np.inf,
                      damp_range=everything, freq_range=everything)
        return fit.eigs

    return _per_record(y, order, solve, (np.linalg.LinAlgError, ValueError, RuntimeError))


PEERS = {
    "control-era": Peer(estimate=control_era, distribution="control",
                        summary="python-control eigensys_realization (ERA)"),
    "pydmd-hankel": Peer(estimate=pydmd_hankel, distribution="pydmd",
                         summary="PyDMD HankelDMD (DMD of the delay-embedded record)"),
    "pyyeti-era": Peer(estimate=pyyeti_era, distribution="pyyeti",
                       summary="pyYeti era.ERA (ERA, every mode kept)"),
}


def available(name: str) -> bool:
    """Whether the package of peer ``name`` can be imported (found, not imported).

    Raises
    ------
    ValueError
        ``name`` is not a key of :data:`PEERS`.
    """
    if name not in PEERS:
        raise ValueError(f"peer={name!r}: must be one of {', '.join(PEERS)}")
    return importlib.util.find_spec(PEERS[name].distribution) is not None
