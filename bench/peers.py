"""Other libraries' estimators behind the mstd-bench estimator contract: ERA-type and OMA.

Each adapter runs one record at a time through a third-party implementation and follows the
contract the method registry calls. The impulse adapters (ERA-type: python-control, PyDMD,
pyYeti)::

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

Output-only (OMA) peers
-----------------------
The ambient adapters (pyOMA2, koma, oma-python) take the ambient contract of
:mod:`bench.methods`::

    estimate(y, *, columns, order, dt, lags, references) -> poles

``y`` is a float64 array ``(R, N, p)`` of stationary output-only records (``p`` channels,
sample 0 first), ``lags`` the largest correlation lag ``L`` and ``references`` the reference
channels (0-based output indices); the result as above. Each maps our ``c`` and ``L`` onto
its own parameters (documented per adapter): all three take square block matrices with
``L = 2 c + 1`` (our default lags), ``c + 1`` block rows, and koma and oma-python take every
output as a reference. Other lags or references are a ``ValueError`` naming the value
before any record runs, and a config error when a study is validated
(:func:`check_ambient`). Orders are singular values kept (model order
``n``), as ours; the peers' automated mode selection (stabilisation diagrams, hard criteria,
clustering) is not run: every adapter returns the ``order`` eigenvalues of the peer's state
matrix at that order, as pyYeti's is run with every mode kept. How each peer's estimate
relates to ours:

* ``pyoma2-ssi-dat`` is our ``ssi-dat`` (the same data Hankel matrix and projection): the
  same poles to rounding;
* ``koma-covssi`` is our ``ssi-cov`` for one output (the same unbiased correlation estimate
  and Hankel matrix): the same poles to rounding; for several outputs it stacks the
  transposed correlation matrices, so its left subspace is our Hankel matrix's right one and
  its poles are our ``next-mstd``'s;
* ``pyoma2-ssi-cov`` forms the covariances from the data Hankel matrix, each from the same
  ``N - L`` products, where ours uses all ``N - k`` products at lag ``k``: a different
  estimate of the same covariances, whose poles differ from ``ssi-cov``'s by far less than
  their spread but not to rounding;
* ``oma-python-covssi`` is SSI-cov on the mean-removed correlations multiplied by its
  exponential window ``exp(-0.75 k dt)``, which it does not correct for: every pole's decay
  rate is raised by 0.75 1/s (damping by about ``0.75 / w``), and it works in single
  precision (poles to about 1e-7).

The peers are optional (``pip install 'mstd-bench[peers]'`` for the impulse peers and
pyOMA2, ``'mstd-bench[oma-peers]'`` for the OMA ones, README "Peers' implementations"): this
module imports none of them; each adapter imports its package on first call, and
:func:`available` tells without importing.
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .kernels.ambient import check_lag_columns, check_references, default_lags
from .kernels.hankel import check_columns


@dataclass(frozen=True)
class Peer:
    """One peer implementation, as the method registry sees it.

    Attributes
    ----------
    estimate : callable
        ``estimate(y, *, columns, order, dt) -> ndarray`` (see the module docstring).
    distribution : str
        Import name of the package the adapter needs (for the ERA-type peers also the name of
        its PyPI distribution).
    summary : str
        One line naming the library and the algorithm.
    excitations : tuple of str
        The record families it takes (``"impulse"`` or ``"ambient"``, see
        :mod:`bench.methods`).
    project : str, optional
        Its PyPI distribution, where that is not ``distribution``.
    extra : str
        The mstd-bench extra that installs it.
    requires : tuple of str
        Further import names it needs at run time (checked by :func:`available`).
    """

    estimate: Callable[..., np.ndarray]
    distribution: str
    summary: str
    excitations: tuple[str, ...] = ("impulse",)
    project: str | None = None
    extra: str = "peers"
    requires: tuple[str, ...] = ()

    @property
    def pypi(self) -> str:
        """The PyPI distribution (for its version and the install hint)."""
        return self.project or self.distribution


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


# --------------------------------------------------------------------------- output-only peers


def _checked_ambient(y, columns, order, dt, lags, references, name: str, all_references: bool,
                     extra_lags: int = 0) -> tuple[np.ndarray, int, int, float, tuple[int, ...]]:
    """The ambient contract's arguments, validated, as (records, columns, order, dt, refs).

    Besides the contract's rules (those of the built-in SSI-cov,
    :func:`bench.kernels.ambient.check_lag_columns`), the peers' square block matrices need
    ``lags = 2 c + 1``, ``all_references`` every output as a reference, and ``extra_lags``
    more lags than that within the record.
    """
    y = np.asarray(y, dtype=float)
    if y.ndim != 3:
        raise ValueError(f"y has shape {y.shape}: must be (R, N, outputs), a batch of ambient "
                         "records")
    for label, value in (("columns", columns), ("order", order), ("lags", lags)):
        if not _is_int(value):
            raise ValueError(f"{label}={value!r}: must be an integer")
    if order < 1:
        raise ValueError(f"order={order!r}: must be >= 1")
    if not (isinstance(dt, int | float | np.integer | np.floating) and math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt={dt!r}: must be a finite number > 0 (seconds)")
    samples, outputs = y.shape[1:]
    refs = check_references(references, outputs)
    columns, order, lags = int(columns), int(order), int(lags)
    if columns < 1:
        raise ValueError(f"columns={columns}: must be >= 1")
    if lags != default_lags(columns):
        raise ValueError(f"lags={lags}: {name} takes square block matrices of c + 1 = "
                         f"{columns + 1} block rows, lags 2 c + 1 = {default_lags(columns)} "
                         "(the default [estimate] lags)")
    if all_references and refs != tuple(range(outputs)):
        raise ValueError(f"references={refs!r} (output indices from 0): {name} takes every "
                         f"one of the {outputs} outputs as a reference; leave [estimate] "
                         "references out")
    if lags + extra_lags > samples - 1:
        raise ValueError(f"lags={lags}: {name} needs {lags + extra_lags} lags, at most "
                         f"samples - 1 = {samples - 1}")
    check_lag_columns(lags, columns, order, outputs, len(refs), ("ssi-cov",))
    return y, columns, order, float(dt), refs


#: What each output-only peer needs beyond the contract (:func:`_checked_ambient`): every
#: output a reference, and how many lags beyond ``L`` it estimates.
_AMBIENT_RULES = {"pyoma2-ssi-cov": (False, 0), "pyoma2-ssi-dat": (False, 0),
                  "koma-covssi": (True, 2), "oma-python-covssi": (True, 2)}


def check_ambient(name: str, samples: int, outputs: int, columns: int, order: int, lags: int,
                  references) -> None:
    """Raise ``ValueError`` unless output-only peer ``name`` can run a study of this shape.

    The check its adapter makes before any record runs (without importing its package), for a
    config's validation.
    """
    all_references, extra = _AMBIENT_RULES[name]
    _checked_ambient(np.empty((0, samples, outputs)), columns, order, 1.0, lags, references,
                     name, all_references, extra)


@contextlib.contextmanager
def _pyoma2():
    """pyOMA2's ``functions.ssi``, imported and run with the process's state kept, silent.

    Importing pyOMA2 calls ``np.seterr(divide="ignore", invalid="ignore")`` (which would
    silence those warnings for the rest of the process), sets the ``matplotlib`` logger's level
    above CRITICAL, and gives its ``pyoma2`` logger a console handler at INFO, which logs every
    Hankel matrix it builds: the first two are restored afterwards, and the ``pyoma2`` logger
    is at WARNING while the adapter runs (its level restored after). Its progress bars
    (tqdm) would create a multiprocessing lock, a semaphore that a run's worker processes leave
    behind ("leaked semaphore objects" at exit): where tqdm has no lock yet it is given a
    thread lock (the bars are not shown anyway).
    """
    import logging
    import threading

    before = np.geterr()
    mpl = logging.getLogger("matplotlib")
    mpl_level = mpl.level
    try:
        from pyoma2.functions import ssi
        from tqdm import tqdm

        if getattr(tqdm, "_lock", None) is None:
            tqdm.set_lock(threading.RLock())

        own = logging.getLogger("pyoma2")
        own_level = own.level
        own.setLevel(logging.WARNING)
        try:
            yield ssi
        finally:
            own.setLevel(own_level)
    finally:
        np.seterr(**before)
        mpl.setLevel(mpl_level)


def _pyoma2_poles(y, columns, order, dt, lags, references, method: str, name: str) -> np.ndarray:
    """pyOMA2's SSI (``method``, "cov" or "dat") on each record (:func:`pyoma2_ssi_cov`)."""
    y, columns, order, dt, refs = _checked_ambient(y, columns, order, dt, lags, references,
                                                   name, *_AMBIENT_RULES[name])
    br = columns + 1
    with _pyoma2() as ssi:

        def solve(record):
            data = record.T  # pyOMA2's (channels, samples)
            hank, _ = ssi.build_hank(Y=data, Yref=data[list(refs)], br=br, method=method,
                                     calc_unc=False)
            # SSI_fast draws a tqdm progress bar on stderr for its loop over orders
            with contextlib.redirect_stderr(io.StringIO()):
                _, a, _, _ = ssi.SSI_fast(hank, br, order)
            return np.linalg.eigvals(a[-1])

        return _per_record(y, order, solve, (np.linalg.LinAlgError,))


def pyoma2_ssi_cov(y: np.ndarray, *, columns: int, order: int, dt: float, lags: int,
                   references) -> np.ndarray:
    """Discrete poles by pyOMA2's covariance-driven SSI (``method = "cov"``).

    Parameters
    ----------
    y : ndarray, shape (R, N, p)
        Ambient records (any units); sample 0 is ``y[:, 0]``.
    columns : int
        Column count ``c``: pyOMA2's block rows ``br = c + 1``.
    order : int
        Model order ``n``, pyOMA2's ``ordmax`` (the state matrix at that order is taken).
    dt : float
        Sampling interval (s); checked, unused (the poles are discrete).
    lags : int
        ``L``, which must be ``2 c + 1``.
    references : sequence of int or None
        Reference channels, pyOMA2's ``ref_ind`` (``Yref = Y[references]``).

    Returns
    -------
    ndarray, complex, shape (R, order)
        ``eig(A)`` of pyOMA2's state matrix, NaN for a record with a non-finite sample or on
        which it fails (``LinAlgError``).

    Notes
    -----
    Mapping: ``H, _ = build_hank(Y=y_k.T, Yref=y_k.T[references], br=c + 1, method="cov")``,
    ``_, A, _, _ = SSI_fast(H, c + 1, order)``, poles ``eig(A[order])``: the two functions
    ``SSI.run`` calls, without its hard and soft criteria, which select poles for a
    stabilisation diagram. pyOMA2 stacks ``br`` future block rows of every output (samples
    from ``br`` on) and ``br`` past block rows of the references (newest first) over
    ``j = N - 2 br + 1 = N - L`` columns and forms ``H = Y_f Y_p^T / j``, whose block
    ``(a, b)`` estimates ``R_{a + b + 1}``: the shape of our correlation Hankel matrix with
    ``L - c = c + 1`` block rows and columns. ``SSI_fast`` takes ``O = U S^1/2`` of its SVD
    and ``A = O_up^+ O_down`` (by the QR factors of ``O_up``), Kung's shift as in our
    ``ssi-cov``. The estimates differ: pyOMA2's lag-``k`` covariance is a sum over the same
    ``j`` products for every lag, ours over all ``N - k`` (:mod:`bench.kernels.ambient`), so
    the two Hankel matrices differ by ``O(L / N)`` edge terms and the poles by far less than
    their spread, not to rounding. pyOMA2's ``"cov_R"`` is not used: it divides the lag-``k``
    sum of ``N - k`` products by ``j - k`` and puts lag 0 (which carries the measurement
    noise) in its first block.

    References
    ----------
    .. [1] B. Peeters and G. De Roeck, "Reference-based stochastic subspace identification for
       output-only modal analysis", Mechanical Systems and Signal Processing 13(6), 855-878
       (1999).
    .. [2] D. P. Pasca, A. Aloisio, M. M. Rosso and S. Sotiropoulos, "PyOMA and PyOMA_GUI: a
       Python module and software for operational modal analysis", SoftwareX 20, 101216
       (2022); pyOMA2 documentation, https://pyoma.readthedocs.io/
    """
    return _pyoma2_poles(y, columns, order, dt, lags, references, "cov", "pyoma2-ssi-cov")


def pyoma2_ssi_dat(y: np.ndarray, *, columns: int, order: int, dt: float, lags: int,
                   references) -> np.ndarray:
    """Discrete poles by pyOMA2's data-driven SSI (``method = "dat"``).

    Parameters and return as for :func:`pyoma2_ssi_cov`.

    Notes
    -----
    Mapping as for :func:`pyoma2_ssi_cov` with ``method="dat"``: pyOMA2 stacks the same past
    (references, ``br = c + 1`` block rows, newest first) and future (every output, ``br``
    block rows) data Hankel matrices over ``j = N - L`` columns, scaled by ``1 / sqrt(j)``,
    takes the LQ factor ``L`` (by NumPy's QR of the transpose) and its block ``L21`` (future
    rows, past columns), then ``SSI_fast``'s SVD and shift. Our ``ssi-dat``
    (:mod:`bench.kernels.ambient`) stacks the same samples with ``i_p = c + 1`` past and
    ``i_f = L - c = c + 1`` future block rows, the past oldest first. The order of the past
    rows changes ``L21`` but not the projection ``Y_f / Y_p = L21 Q1^T``, whose left singular
    vectors are those of ``L21``: the observability matrices span the same subspace and the
    poles are ours to rounding.

    References
    ----------
    .. [1] P. Van Overschee and B. De Moor, Subspace Identification for Linear Systems, Kluwer
       (1996), ch. 3.
    .. [2] pyOMA2 documentation, https://pyoma.readthedocs.io/
    """
    return _pyoma2_poles(y, columns, order, dt, lags, references, "dat", "pyoma2-ssi-dat")


def koma_covssi(y: np.ndarray, *, columns: int, order: int, dt: float, lags: int,
                references) -> np.ndarray:
    """Discrete poles by koma's covariance-driven SSI, ``koma.oma.covssi``.

    Parameters
    ----------
    y : ndarray, shape (R, N, p)
        Ambient records (any units); sample 0 is ``y[:, 0]``.
    columns : int
        Column count ``c``: koma's block rows ``i = c + 1``.
    order : int
        Model order ``n``, koma's ``orders=[order]``.
    dt : float
        Sampling interval (s); koma's ``fs = 1 / dt``.
    lags : int
        ``L``, which must be ``2 c + 1`` (koma estimates ``2 i + 1 = L + 2`` lags).
    references : sequence of int or None
        Every output (koma takes all channels as references).

    Returns
    -------
    ndarray, complex, shape (R, order)
        ``exp(lambda dt)`` of koma's continuous eigenvalues, NaN for a record with a non-finite
        sample or on which it fails (``LinAlgError``).

    Notes
    -----
    Mapping: ``covssi(y_k, 1/dt, c + 1, [order], showinfo=False, discard_conjugates=False,
    return_flat=False)`` with its defaults ``weighting="none"``, ``matrix_type="hankel"``,
    ``algorithm="shift"`` (koma compares these strings by identity, so they are left to its
    defaults). koma estimates the correlations ``R[a, b, k] = (1 / (N - k)) sum_j
    y_{j+k, b} y_{j, a}`` (scipy's ``correlate``, the unbiased normalisation of ours but the
    transpose of our ``R_k``), stacks the Hankel matrix ``H0`` of ``i`` block rows and
    columns, block ``(r, s) = R_{r+s+1}`` (lags ``1 .. 2 i - 1 = L``), takes ``O = U S^1/2``
    of its SVD and ``A = O_up^+ O_down``. With the transposed blocks ``H0`` is our correlation
    Hankel matrix transposed: for one output the two are equal and koma's poles are our
    ``ssi-cov``'s to rounding; for several its left subspace is our right one, the poles our
    ``next-mstd``'s. koma returns ``log(eig(A)) / dt``, which the adapter maps back by
    ``exp(lambda dt)`` (to rounding; a negative real eigenvalue kept real, :func:`_discrete`).
    The automated pole selection and clustering of ``koma.clustering`` are not run.

    References
    ----------
    .. [1] K. A. Kvåle, O. Øiseth and A. Rønnquist, "Operational modal analysis of an
       end-supported pontoon bridge", Engineering Structures 148, 410-423 (2017); koma,
       https://github.com/knutankv/koma
    .. [2] L. Hermans and H. Van der Auweraer, "Modal testing and analysis of structures under
       operational conditions: industrial applications", Mechanical Systems and Signal
       Processing 13(2), 193-216 (1999).
    """
    y, columns, order, dt, _ = _checked_ambient(y, columns, order, dt, lags, references,
                                                "koma-covssi", *_AMBIENT_RULES["koma-covssi"])
    from koma.oma import covssi

    i = columns + 1

    def solve(record):
        lambd, _ = covssi(record, 1.0 / dt, i, [order], showinfo=False,
                          discard_conjugates=False, return_flat=False)
        return _discrete(np.asarray(lambd[0], dtype=complex), dt)

    return _per_record(y, order, solve, (np.linalg.LinAlgError,))


#: oma-python's exponential window on its correlation functions, ``exp(-DECAY k dt)`` (1/s).
OMA_PYTHON_DECAY = 0.75


def oma_python_covssi(y: np.ndarray, *, columns: int, order: int, dt: float, lags: int,
                      references) -> np.ndarray:
    """Discrete poles by oma-python's covariance SSI, ``dynoma.CovSSI``.

    Parameters
    ----------
    y : ndarray, shape (R, N, p)
        Ambient records (any units); sample 0 is ``y[:, 0]``.
    columns : int
        Column count ``c``: oma-python's ``time_lag = (c + 2) dt``.
    order : int
        Model order ``n``: ``order_min = order_max = n``.
    dt : float
        Sampling interval (s).
    lags : int
        ``L``, which must be ``2 c + 1``.
    references : sequence of int or None
        Every output (oma-python takes all channels as references).

    Returns
    -------
    ndarray, complex, shape (R, order)
        Poles rebuilt from its frequencies and damping ratios (Notes), NaN for a record with a
        non-finite sample, for a zero eigenvalue, or where it fails.

    Notes
    -----
    oma-python's public ``CovSSI.apply`` runs an automated pipeline (thresholds, stability
    across orders, clustering) that returns clustered modes, not the estimate at one order.
    The adapter runs the stages ``apply`` runs before that selection, in its order:
    ``_compute_impulse_response_optimized`` (the correlations), ``_build_hankel_matrix``,
    ``torch.linalg.svd`` and ``_perform_modal_identification`` with ``order_min = order_max
    = order`` (version 0.1.1; private methods, so the adapter is tied to it). With
    ``time_lag = (c + 2) dt`` its ``2 time_lag / dt - 1 = 2 c + 3`` lags give a block Toeplitz
    matrix ``T[a, b] = R_{c + 1 + a - b}`` of ``c + 1`` block rows and columns (lags ``1 ..
    L``), our correlation Hankel matrix with its block columns reversed (the same left
    subspace), and ``A`` by least squares on the shift of ``O = U S^1/2``: our ``ssi-cov``'s
    algorithm. Its correlations differ from ours in two ways, both its defaults: each channel's
    mean is removed first, and lag ``k`` is multiplied by ``exp(-0.75 k dt)`` (``DECAY_RATE``),
    an exponential window it does not correct for, so each pole is ``exp(-0.75 dt)`` times its
    unwindowed value in the noise-free limit (the decay rate raised by 0.75 1/s, the damping
    by about ``0.75 / w``). It casts ``O`` to single precision (``complex64``) before the
    shift, so its poles carry about 1e-7 of rounding, and a record whose peak nears single
    precision's range (about 1e37 for the Note's record) overflows it: a NaN row, where our
    kernels rescale. It returns natural frequencies ``f``
    (Hz) and damping ratios ``zeta`` (%), not poles: the adapter rebuilds ``s = 2 pi f
    (-zeta + i sqrt(1 - zeta^2))`` and ``z = exp(s dt)`` and gives the second of each pair,
    in order of frequency, the conjugate. ``torch`` runs on one thread during the call (the
    project's one BLAS thread per worker); its setting is restored afterwards.

    References
    ----------
    .. [1] B. Peeters and G. De Roeck, "Reference-based stochastic subspace identification for
       output-only modal analysis", Mechanical Systems and Signal Processing 13(6), 855-878
       (1999).
    .. [2] oma-python (``dynoma``) 0.1.1, https://pypi.org/project/oma-python/
    """
    y, columns, order, dt, _ = _checked_ambient(y, columns, order, dt, lags, references,
                                                "oma-python-covssi", *_AMBIENT_RULES["oma-python-covssi"])
    import torch
    from dynoma import CovSSI
    from dynoma.exceptions import ModalIdentificationError

    algorithm = CovSSI(frequency_max=0.5 / dt, frequency_min=0.0, order_min=order,
                       order_max=order, order_steps=1, time_lag=(columns + 2) * dt)

    def solve(record):
        irf = algorithm._compute_impulse_response(record, dt)
        u, s, _ = torch.linalg.svd(torch.tensor(algorithm._build_hankel_matrix(irf)))
        f, zeta, _ = algorithm._perform_modal_identification(u, s, record.shape[1], dt, 1)
        return _rebuilt_poles(f[:, 0], zeta[:, 0] / 100.0, dt)

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    # warnings.catch_warnings changes process-wide state: run adapters in processes, not threads
    try:
        with warnings.catch_warnings():
            # scipy's correlate warns when an overflowed correlation is inf (a failure, counted)
            warnings.filterwarnings("ignore", message="Use of fft convolution on input with NAN",
                                    category=RuntimeWarning)
            return _per_record(y, order, solve, (np.linalg.LinAlgError,
                                                 ModalIdentificationError, RuntimeError))
    finally:
        torch.set_num_threads(threads)


def _discrete(s: np.ndarray, dt: float) -> np.ndarray:
    """``z = exp(s dt)`` of a peer's continuous poles ``s = log(z) / dt``, real ones kept real.

    A negative real eigenvalue comes back from ``log`` with ``Im(s dt) = pi``; ``exp`` would
    give it an imaginary part of rounding (about 1e-17), which would make it an oscillatory
    pole at the Nyquist frequency: within 1e-9 of ``pi`` it is made real again.
    """
    s = np.asarray(s, dtype=complex)
    z = np.exp(s * dt)
    nyquist = np.abs(np.abs(s.imag * dt) - np.pi) < 1e-9
    return np.where(nyquist, z.real + 0j, z)


def _rebuilt_poles(f: np.ndarray, zeta: np.ndarray, dt: float) -> np.ndarray:
    """Discrete poles from natural frequencies (Hz) and damping ratios, conjugates paired.

    ``f = 0`` (oma-python's mark of a zero eigenvalue) gives NaN. Poles off the real axis
    come in conjugate pairs with equal ``(f, zeta)``: in order of frequency, every second one
    is conjugated.
    """
    w = 2.0 * np.pi * np.asarray(f, dtype=float)
    zeta = np.clip(np.asarray(zeta, dtype=float), -1.0, 1.0)
    s = w * (-zeta + 1j * np.sqrt(1.0 - zeta**2))
    z = np.where(w > 0, _discrete(s, dt), np.nan)
    complex_ = np.flatnonzero(np.abs(z.imag) > 0)
    second = complex_[np.argsort(w[complex_], kind="stable")][1::2]
    z[second] = np.conj(z[second])
    return z


PEERS = {
    "control-era": Peer(estimate=control_era, distribution="control",
                        summary="python-control eigensys_realization (ERA)"),
    "pydmd-hankel": Peer(estimate=pydmd_hankel, distribution="pydmd",
                         summary="PyDMD HankelDMD (DMD of the delay-embedded record)"),
    "pyyeti-era": Peer(estimate=pyyeti_era, distribution="pyyeti",
                       summary="pyYeti era.ERA (ERA, every mode kept)"),
    "pyoma2-ssi-cov": Peer(estimate=pyoma2_ssi_cov, distribution="pyoma2",
                           summary="pyOMA2 covariance-driven SSI (build_hank 'cov', SSI_fast)",
                           excitations=("ambient",), project="pyoma-2"),
    "pyoma2-ssi-dat": Peer(estimate=pyoma2_ssi_dat, distribution="pyoma2",
                           summary="pyOMA2 data-driven SSI (build_hank 'dat', SSI_fast)",
                           excitations=("ambient",), project="pyoma-2"),
    "koma-covssi": Peer(estimate=koma_covssi, distribution="koma",
                        summary="koma oma.covssi (covariance-driven SSI, no weighting)",
                        excitations=("ambient",), project="koma-python", extra="oma-peers"),
    "oma-python-covssi": Peer(estimate=oma_python_covssi, distribution="dynoma",
                              summary="oma-python CovSSI (covariance SSI, its exponential "
                                      "window kept)",
                              excitations=("ambient",), project="oma-python",
                              extra="oma-peers", requires=("torch",)),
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
    peer = PEERS[name]
    return all(importlib.util.find_spec(m) is not None for m in (peer.distribution, *peer.requires))
