"""Public API: modal parameters of measured responses, one record or a batch.

:func:`identify` takes impulse or free-decay responses as arrays and returns an
:class:`Identification`; :mod:`bench.identification` holds the numerics.
"""

from __future__ import annotations

import numbers
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from . import identification as _engine
from .errors import ParameterError, RecordWarning
from .rules import (  # noqa: F401 (DT_RANGE, MAX_ORDERS, CONFIDENCE_RANGE: documented here)
    CONFIDENCE_RANGE,
    DT_RANGE,
    MAX_ORDER,
    MAX_ORDERS,
    check_confidence,
    check_dt,
    check_order,
    check_orders,
)
from .rules import even_order as _order
from .rules import integer as _integer
from .rules import real as _real
from .rules import shown as _shown


class IdentifyWarning(RecordWarning):
    """Something in a record the user should know about.

    Issued for an offset, too few singular values above the rounding floor, or bootstrap records
    that missed a mode. ``record`` is the index of the record it is about in a batch (its
    message then begins ``record k: ``), None for a single record; ``note`` the message
    without it.
    """


@dataclass(frozen=True)
class Identification:
    """Result of :func:`identify` for one record or a batch (leading shape ``batch``).

    Per mode, in ascending frequency (``M`` slots: ``order // 2``, or the physical modes of a
    stabilisation diagram; NaN where a slot is empty):

    Attributes
    ----------
    frequency_hz : ndarray, shape (*batch, M)
        Natural frequencies ``|s| / (2 pi)`` (Hz).
    damping : ndarray, shape (*batch, M)
        Damping ratios ``-Re(s) / |s|``.
    poles : ndarray, complex, shape (*batch, M)
        Continuous poles ``s = ln(z) / dt`` (rad/s), upper half plane.
    singular_values : ndarray, shape (*batch, k)
        Singular values of the decomposed Hankel matrix (``H1`` for ERA, ``H`` for MSTD),
        descending, units of ``y``; their drop after the order-th supports the order. From the
        Gram matrix for ERA and MSTD, so values below about ``1e-7`` of the largest are
        rounding.
    shapes : ndarray, complex, shape (*batch, M, p)
        Mode shapes over the ``p`` channels: unit norm, largest entry real and positive
        (one channel: 1).
    residues : ndarray, complex, shape (*batch, M, p)
        Complex amplitudes ``c`` of ``y_o[k] = Im(c_o exp(s k dt))`` (units of ``y``): the
        mode is ``|c_o| exp(Re(s) t) sin(Im(s) t + arg c_o)`` in channel ``o``.
    mpc : ndarray, shape (*batch, M)
        Modal phase collinearity of each shape (1: a real, normal mode; 0: circular).
    mac : ndarray, shape (*batch, M, M)
        Modal assurance criterion between the identified modes.
    energy : ndarray, shape (*batch, M)
        Each mode's fitted signal energy over the noise variance, summed over channels
        (:func:`bench.identification.mode_energy`): tens or less for a pole fitted to noise.
    noise_sigma : ndarray, shape (*batch, p)
        Noise standard deviation per channel, from the residual of the least-squares fit of
        all the poles of the order (units of ``y``).
    order : int or ndarray of int
        The analysis order (per record with a stabilisation diagram: ``order`` if given, else
        the lowest order holding every physical mode), whose model gives ``noise_sigma``.
    mode_order : ndarray of int, shape (*batch, M)
        The order each mode's pole is taken at (-1 for an empty slot). With a diagram and no
        ``order``, each mode is reported from its own cluster of stable poles, its median pole
        by damping ratio (:mod:`bench.identification.reporting`); else every mode at ``order``.
    columns : int
        Column count ``c`` of ``H1``.
    uncertainty : dict of ndarray or None
        With ``uncertainty=R``, per mode (shape (*batch, M)): ``frequency_std``,
        ``frequency_bias``, ``frequency_ci_low``, ``frequency_ci_high``, ``frequency_crb``, the
        same for ``damping``, ``frequency_estimator_limited`` and ``damping_estimator_limited``
        (bool: the bootstrap std is more than :data:`bench.identification.bootstrap.ESTIMATOR_LIMIT`,
        3, times the bound, so the estimator, not the data, limits the estimate and the interval's
        coverage is not claimed), and ``failures`` (bootstrap records that missed the
        mode: no pole within its resolution gate, half the distance to the nearest other mode).
    records : tuple of bench.identification.RecordResult
        Each record's full result (C order over ``batch``), with its stabilisation diagram.
    settings : bench.identification.Settings
        How the records were identified (method, column count, orders, tolerances, bootstrap).
    """

    frequency_hz: np.ndarray
    damping: np.ndarray
    poles: np.ndarray
    singular_values: np.ndarray
    shapes: np.ndarray
    residues: np.ndarray
    mpc: np.ndarray
    mac: np.ndarray
    energy: np.ndarray
    noise_sigma: np.ndarray
    order: int | np.ndarray
    columns: int
    uncertainty: dict | None
    records: tuple
    channel_names: tuple[str, ...] = ()
    batch_shape: tuple[int, ...] = ()
    settings: _engine.Settings | None = None
    mode_order: np.ndarray | None = None

    def to_frame(self, *, per_channel: bool = False, channels: Sequence[str] | None = None):
        """The modes as a tidy :class:`pandas.DataFrame`, one row per (record, mode, channel).

        Columns, in this order (that of ``mstd-bench identify --format csv``): ``record``
        (flat index, only for a batch), ``channel``, ``mode`` (1-based), ``frequency_hz``,
        ``damping``, ``order`` (the order the mode's pole is taken at, :attr:`mode_order`),
        ``energy``, ``amplitude`` and ``phase_deg`` (of the channel's
        damped sine, ``residues``), with several channels ``shape_re``,
        ``shape_im``, ``shape_abs``, ``shape_phase_deg`` and ``mpc``; with a stabilisation
        diagram ``frequency_mean``, ``frequency_spread``, ``damping_mean``, ``damping_spread``
        (over the stable orders), ``orders_stable`` and ``first_order``; with uncertainty the
        keys of :attr:`uncertainty` (``failures`` as ``bootstrap_failures``; the
        ``*_estimator_limited`` flags after each quantity's ``*_crb``).

        Parameters
        ----------
        per_channel : bool
            The batch is the channels of one record, each identified alone (``identify
            --per-channel``): the ``record`` column gives way to ``channel``, named by
            ``channels`` (default ``ch1``, ``ch2``, ...).
        channels : sequence of str, optional
            The channels' names, with ``per_channel``.
        """
        from .identification.report import to_frame

        return to_frame(self, per_channel=per_channel, channels=channels)

    def to_dict(self, record=None, *, file=None, per_channel: bool = False) -> dict:
        """The identification as a plain document: the JSON of ``identify --format json``.

        Numbers are Python floats and ints (a NaN of an empty slot or an infinity stays a float:
        encode them as the writer needs; the command writes NaN as null and infinity as the
        strings ``"inf"`` and ``"-inf"``), and keys keep the order the command prints.

        Parameters
        ----------
        record : bench.datafile.Record, optional
            The record read from a file (:func:`bench.datafile.read_record`): the document then
            begins with ``file``, ``samples``, ``dt``, ``dt_source``, ``start_s`` and ``notes``
            (without it, ``samples`` and ``dt``) and names the record's channels.
        file : str or path, optional
            The file's name, as written in ``file``.
        per_channel : bool
            The batch is the record's channels, each identified alone.

        Returns
        -------
        dict
            ``channels``, ``method``, ``identification`` (``joint`` or ``per-channel``),
            ``columns``, ``detrend`` and ``records``: per record its ``channels``, ``order``,
            ``rank``, ``noise_sigma``, ``modes`` (frequency, damping, energy, amplitude and
            phase per channel, the ``order`` the mode is taken at; with several channels ``mpc``
            and ``shape``; ``stabilisation`` and ``uncertainty`` figures where computed, the
            latter with ``estimator_limited`` per quantity), the first 48 ``singular_values``,
            ``mac``, the ``stabilisation`` diagram's poles, the ``bootstrap``'s settings and
            noise model, and its ``warnings``.
        """
        from .identification.report import to_dict

        return to_dict(self, record, file=file, per_channel=per_channel)

    def to_text(self, record=None, *, file=None, per_channel: bool = False,
                show: int = 10) -> str:
        """The report ``mstd-bench identify`` prints: the modes, their uncertainty and shapes.

        ``record``, ``file`` and ``per_channel`` as for :meth:`to_dict`; ``show`` leading
        singular values are listed. Lines are joined by newlines, without a final one.
        """
        from .identification.report import to_text

        return to_text(self, record, file=file, per_channel=per_channel, show=show)

    def stabilisation_frame(self):
        """Every oscillatory pole of every order of the stabilisation diagrams, as a tidy table.

        A :class:`pandas.DataFrame` with columns ``record`` (for a batch), ``order``,
        ``frequency_hz``, ``damping``, ``stability`` (new, frequency, damping, shape or stable
        against the previous order) and ``mode`` (the physical mode it belongs to, 0 for none).
        """
        import pandas as pd

        frames = []
        for k, rec in enumerate(self.records):
            st = rec.stabilisation
            if st is None:
                continue
            df = pd.DataFrame({"order": st.order, "frequency_hz": st.frequency_hz,
                               "damping": st.damping, "stability": st.stability,
                               "mode": st.mode})
            if self.batch_shape:
                df.insert(0, "record", k)
            frames.append(df)
        if not frames:
            raise ValueError("no stabilisation diagram: pass orders= to identify")
        return pd.concat(frames, ignore_index=True)


#: Most bootstrap records, and the most work they may take: records times the numbers each
#: one draws and decomposes, ``N p + (c + 1)^2`` (2^35: for example 2,000 records at 4,000
#: columns, or 9,000 of a million samples of three channels).
MAX_REPLICATES, MAX_BOOTSTRAP_WORK = 100_000, 2**35
#: Largest magnitude of a sample: the singular values, about the peak times ``sqrt(N c)``,
#: must stay finite in the record's units.
MAX_PEAK = 1e300


def _array(y) -> np.ndarray:
    """``y`` as a real float array; ValueError, naming what is wrong, for anything else.

    ValueError is scipy's convention for argument errors.
    """
    if np.ma.isMaskedArray(y):
        masked = int(np.ma.getmaskarray(y).sum())
        if masked:
            raise ParameterError(f"y is a masked array with {masked} masked sample(s): identification "
                             "needs every sample of a uniformly sampled record; fill them or "
                             "cut the record", name="y", value=y)
        y = np.ma.getdata(y)
    if isinstance(y, dict | set | str | bytes):
        raise ParameterError(f"y is a {type(y).__name__}: must be an array of real numbers",
                             name="y", value=y)
    try:
        arr = np.asarray(y)
    except (ValueError, TypeError) as exc:
        raise ParameterError(f"y cannot be read as an array of numbers ({exc})", name="y", value=y) from None
    except OverflowError:  # a sequence holding an int beyond every integer type
        arr = np.asarray(y, dtype=object)
    if arr.dtype.kind == "c":
        raise ParameterError("y is complex: identify takes real responses (pass y.real, or the "
                         "real and imaginary parts as two channels)", name="y", value=y)
    if arr.dtype.kind == "O":
        if not all(isinstance(v, numbers.Real) and not isinstance(v, bool | np.bool_)
                   for v in arr.flat):
            raise ParameterError("y holds objects that are not real numbers", name="y", value=y)
        try:
            arr = arr.astype(float)
        except OverflowError:
            big = next(i for i, v in enumerate(arr.flat) if abs(v) > MAX_PEAK)
            index = tuple(int(i) for i in np.unravel_index(big, arr.shape))
            raise ParameterError(f"y holds {_shown(arr.flat[big])} at index {index}: beyond double "
                             "precision", name="y", value=y) from None
    if arr.dtype.kind not in "iuf":
        raise ParameterError(f"y has dtype {arr.dtype}: must hold real numbers", name="y", value=y)
    if arr.ndim == 0:
        raise ParameterError("y is a scalar: must be an array with a time axis", name="y", value=y)
    arr = np.asarray(arr, dtype=float)
    if not np.isfinite(arr).all():
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise ParameterError(f"y contains NaN or infinity (first at index {tuple(int(i) for i in bad)})",
                             name="y", value=y)
    peak = float(np.max(np.abs(arr))) if arr.size else 0.0
    if peak > MAX_PEAK:
        index = tuple(int(i) for i in np.unravel_index(int(np.argmax(np.abs(arr))), arr.shape))
        raise ParameterError.of("y", f"a sample of magnitude {peak:.4g} (at index {index}) is "
                                f"above {MAX_PEAK:g}: results in its units would overflow; "
                                "rescale it (the modes do not depend on the scale)", value=y)
    return arr


def _plural(n: int, noun: str) -> str:
    return f"{n:,} {noun}" + ("" if n == 1 else "s")


def _callable_or_none(name: str, value):
    if value is not None and not callable(value):
        raise ParameterError.of(name, f"must be a callable {name}(stage, done, total) or None",
                                _shown(value), value=value)
    return value


def _names(channel_names, p: int) -> tuple[str, ...]:
    """The channels' names: ``ch1 .. chp`` by default, else as many distinct strings."""
    if channel_names is None:
        return tuple(f"ch{k + 1}" for k in range(p))
    if isinstance(channel_names, str | bytes) or not isinstance(channel_names,
                                                                 Sequence | np.ndarray):
        raise ParameterError(f"channel_names={_shown(channel_names)}: must be a sequence of "
                         f"{p} name(s), e.g. {[f'ch{k + 1}' for k in range(min(p, 2))]}",
                             name="channel_names", value=channel_names)
    if len(channel_names) != p:
        raise ParameterError(f"channel_names has {len(channel_names):,} names for {p} channels",
                             name="channel_names", value=channel_names)
    names = tuple(str(n) for n in channel_names)
    if len(set(names)) != p:
        twice = next(n for n in names if names.count(n) > 1)
        raise ParameterError(f"channel_names: {_shown(twice)} names two channels",
                             name="channel_names", value=channel_names)
    return names


def _columns_for(n_samp: int, p: int, top: int, method: str, columns) -> int:
    """The column count: ``columns`` checked, or the default made valid for a short record.

    The default (:func:`bench.identification.default_columns`) is raised to ``top`` where half
    a short record is below it; a record too short for ``top`` at any column count is refused
    naming its length, not an option the caller never gave.
    """
    from .kernels.hankel import check_columns, column_range

    methods = (method,)
    if columns is None:
        lo, hi = column_range(n_samp, top, p, 1, methods)
        hi = min(hi, _engine.MAX_COLUMNS)
        if lo > hi:
            extra = 1 if method == "kung" else 0
            need = top + -(-top // p) + extra
            raise ParameterError.of(
                "y", f"{_plural(n_samp, 'sample')} of {_plural(p, 'channel')} is too short for "
                     f"order {top}, which needs at least {need:,} samples (H1 at least {top} x "
                     f"{top})")
        return int(min(max(_engine.default_columns(n_samp, top), lo), hi))
    columns = _integer("columns", columns, low=1)
    if columns > _engine.MAX_COLUMNS:
        raise ParameterError.of("columns", f"at most {_engine.MAX_COLUMNS} (the Gram matrix is "
                                "(c + 1) x (c + 1)); decimate an oversampled record",
                                _shown(columns), value=columns)
    check_columns(n_samp, columns, top, p, 1, methods=methods)
    return columns


def _check_bootstrap(replicates: int, n_samp: int, p: int, columns: int) -> None:
    """Refuse, by arithmetic, a bootstrap beyond :data:`MAX_REPLICATES` or its work limit."""
    work = replicates * (n_samp * p + (columns + 1) ** 2)
    if replicates > MAX_REPLICATES or work > MAX_BOOTSTRAP_WORK:
        most = MAX_BOOTSTRAP_WORK // (n_samp * p + (columns + 1) ** 2)
        raise ParameterError.of("uncertainty", f"at most {min(MAX_REPLICATES, most):,} "
                                f"bootstrap records for {n_samp:,} samples x {p} channel(s) at "
                                f"{columns} columns (records x (N p + (c + 1)^2) at most 2^35, "
                                f"and at most {MAX_REPLICATES:,} records)", str(replicates),
                                value=replicates)


def identify(y, *, dt: float, order: int | None = None, columns: int | None = None,
             method: str = "mstd", axis: int = -1, channel_axis: int | None = None,
             orders: Sequence[int] | None = None, tol_frequency: float = _engine.TOL_FREQUENCY,
             tol_damping: float = _engine.TOL_DAMPING, min_mac: float = _engine.MIN_MAC,
             min_stable: int | None = None, uncertainty: int = 0, seed: int = 0,
             confidence: float = 0.95, detrend: str = "none",
             channel_names: Sequence[str] | None = None,
             progress: Callable[[str, int, int], None] | None = None,
             noise: str = "ar", excitation: str = "impulse",
             references: Sequence[int | str] | None = None, lags: int | None = None,
             inputs: Sequence[int | str] | int | str | None = None, markov: str = "okid",
             observer: int | None = None) -> Identification:
    """Identify modal parameters of sampled impulse, free-decay, ambient or forced responses.

    Each record (every 1-D slice along ``axis``, or with ``channel_axis`` every slice along both
    axes) is identified on its own; several channels of one record are identified jointly as a
    single-input, multi-output system (shared poles, one mode shape per mode).

    Parameters
    ----------
    y : array_like of real numbers
        The responses (any units), sample 0 first along ``axis``. A masked array must have no
        masked sample; complex input, NaN, infinity and magnitudes above :data:`MAX_PEAK`
        (1e300) are refused.
    dt : float
        Sampling interval (s), in ``[1e-12, 1e12]``.
    order : int, optional
        Model order, even, at most :data:`MAX_ORDER` (4000): twice the number of modes sought
        (default 4; with ``orders``, each mode at its own order, and ``order`` the lowest order
        of the diagram holding every physical mode, the analysis order). A record shorter than
        ``n + ceil(n / p)`` samples (``p`` channels) is too short for order ``n``.
    columns : int, optional
        Column count ``c`` of ERA's ``H1``; ``H`` is ``(N - c) x (c + 1)`` per channel with
        ``H[i, j] = y[i + j]`` (:mod:`bench.kernels.hankel`). Default
        ``min(N // 2, max(800, 20 * order), 4000)`` (:func:`bench.identification.default_columns`,
        ``order`` the largest order asked for), raised to ``order`` where half of a short
        record is below it; at most 4000.
    method : {"mstd", "era", "ls", "kung", "tls-esprit", "mstd-iter"}
        ERA and MSTD use the fast Gram-matrix path for any record length and identify several
        channels jointly; the others (:mod:`bench.kernels.family`) take one channel.
    axis : int
        The time axis.
    channel_axis : int, optional
        The axis of the channels of one record (sensors measured together). None: every slice
        along ``axis`` is a separate single-channel record.
    orders : sequence of int, optional
        A stabilisation diagram: identify at every order (even, increasing, at most
        :data:`MAX_ORDERS` of them up to :data:`MAX_ORDER`, from one decomposition), classify
        each pole against the previous order and cluster the stable ones into physical modes;
        the modes reported are those, each from its own cluster (its median pole by damping
        ratio, at its own order: :attr:`Identification.mode_order`), or all at ``order`` when
        given (see the README): a mode without a pole there is NaN but for its figures over the
        diagram, and warned about.
    tol_frequency, tol_damping : float
        Stability tolerances, relative to the previous order's pole (1 % and 5 %).
    min_mac : float
        Smallest MAC of a stable pole's shape with the previous order's (several channels).
    min_stable : int, optional
        Orders a physical mode must be stable in (default: a third of the orders, at least 3).
    uncertainty : int
        Parametric bootstrap records (0: none; e.g. 200): the identified model with the noise
        level and colour of its residual (``noise``) is simulated with the project's (seed, k)
        noise and re-identified with the same settings; each mode gets a standard deviation, a
        bias and an interval (Student's, :func:`bench.identification.interval_summary`), with
        the Cramér–Rao bound at the identified parameters under the same noise model. At most
        :data:`MAX_REPLICATES`, and records times ``N p + (c + 1)^2`` at most
        :data:`MAX_BOOTSTRAP_WORK` (2^35).
    seed : int
        Seed of the bootstrap noise (realisation k draws ``default_rng([seed, k])``).
    confidence : float
        Confidence level of the bootstrap interval, in the open interval (0, 1)
        (:func:`check_confidence`).
    detrend : {"none", "mean", "linear"}
        Remove each channel's mean or least-squares line first (also from every bootstrap
        record).
    channel_names : sequence of str, optional
        As many distinct names as channels (default ``ch1``, ``ch2``, ...), used by
        :meth:`to_frame`.
    progress : callable, optional
        ``progress(stage, done, total)``, called as long stages (the orders of a diagram, the
        bootstrap) advance.
    noise : {"ar", "white"}
        The noise model of the bootstrap records and of the bound (with ``uncertainty``):
        ``"ar"`` (default) an autoregressive model fitted to each channel's residual, its order
        chosen by BIC (white where no coefficient pays for itself), so coloured noise gets
        intervals and a bound of its own colour; ``"white"`` white noise of the residual's
        level, as before this option. Each record's model and the Ljung–Box whiteness test of
        its residual are in ``records[k].uncertainty["noise"]``
        (:func:`bench.identification.residual_noise`).
    excitation : {"impulse", "ambient"}
        ``"impulse"`` (default): free decays or impulse responses, as above. ``"ambient"``: the
        stationary response to unmeasured broadband forces (operational modal analysis),
        identified from its correlation functions with the ``references``
        (:mod:`bench.identification.operational`): ``method`` ``"mstd"`` / ``"next-mstd"`` or
        ``"era"`` / ``"next-era"`` (NExT), ``"ssi-cov"`` or ``"ssi-dat"``; each channel's mean
        (or, with ``detrend="linear"``, its line) is removed first. ``columns`` is then the
        block columns ``c`` of the correlation Hankel matrix, by default
        ``min(120, max(20, N // 30))`` raised to what the largest order needs (see
        :mod:`bench.identification.operational` for why); with
        ``uncertainty`` the bootstrap simulates the identified stochastic model (white modal
        forces and measurement noise at the identified levels) and the bound is the exact
        stationary one (:func:`bench.crb_ambient.ambient_crb`). The residues and singular
        values are then those of the correlation functions (units of ``y`` squared) and
        ``noise_sigma`` each channel's measurement noise (its variance beyond the identified
        model's).
    references : sequence of int or str, optional
        Ambient records: the reference channels (0-based indices or names of
        ``channel_names``), distinct; default every channel.
    lags : int, optional
        Ambient records: the correlation lags ``L`` (default ``2 c + 1``: the Hankel matrix
        square). With ``inputs``: the Markov parameters ``K`` estimated (``h_0 .. h_{K-1}``;
        default ``min(N // 2, 2 c + 2)``, ``c = min(400, max(50, N // 10))``), of which
        ``h_1 ..`` are identified (``h_0`` is the feed-through).
    inputs : int, str or sequence of them, optional
        Measured input channels (0-based indices or names): an impact hammer's force, a
        shaker's or a base's motion. The other channels are the outputs; the Markov parameters
        of the inputs to the outputs (``markov``) are identified by ``method`` (``"era"`` or
        ``"mstd"``), several inputs by the block form. Not with ``excitation="ambient"``.
    markov : {"okid", "fir"}
        With ``inputs``: OKID (Juang et al. 1993; any initial state, the first ``observer``
        samples only condition the observer) or least squares on the finite impulse response
        (the record starting from rest, the response dying out within ``lags`` samples)
        (:mod:`bench.kernels.markov`).
    observer : int, optional
        OKID's observer lags ``l`` (default ``max(10, 2 ceil(n / p) + 2)``, ``p`` outputs).

    Returns
    -------
    Identification

    Raises
    ------
    ValueError
        On a bad argument, naming it and its value, before any work; limits are checked by
        arithmetic (``orders=range(2, 10**12, 2)`` is refused at once, never listed).

    Warns
    -----
    IdentifyWarning
        A constant offset left in a record, fewer singular values above the rounding floor than
        the order, physical modes of a diagram without a pole at the order reported, bootstrap
        records that missed a mode, a residual that is not white (Ljung–Box, with
        ``uncertainty``), an estimator-limited interval, the traps of
        :mod:`bench.identification.traps` (a quiet pre-trigger segment, a feed-through sample 0,
        a harmonic, a time skew between channels, a frequency drift between the halves), and a
        record identified as a free decay with a damping ratio near zero that has not decayed
        by its last quarter (an ambient or forced record: pass ``excitation="ambient"`` or
        ``inputs``).

    Notes
    -----
    The work runs with one BLAS (and OpenMP) thread, as the command does, by
    :func:`threadpoolctl.threadpool_limits`; the caller's limits are restored on return. The
    work is many small products and decompositions, which threads slow down.

    References
    ----------
    J.-N. Juang and R. S. Pappa, "An eigensystem realization algorithm for modal parameter
    identification and model reduction", *J. Guidance, Control, and Dynamics* 8(5), 620-627,
    1985.

    G. H. James III, T. G. Carne and J. P. Lauffer, "The Natural Excitation Technique (NExT)
    for modal parameter extraction from operating structures", *Modal Analysis* 10(4),
    260-277, 1995.

    B. Peeters and G. De Roeck, "Reference-based stochastic subspace identification for
    output-only modal analysis", *Mechanical Systems and Signal Processing* 13(6), 855-878,
    1999.

    J.-N. Juang, M. Phan, L. G. Horta and R. W. Longman, "Identification of observer/Kalman
    filter Markov parameters: theory and experiments", *J. Guidance, Control, and Dynamics*
    16(2), 320-329, 1993.

    Examples
    --------
    >>> import numpy as np, bench
    >>> t = np.arange(200) * 0.2
    >>> y = np.exp(-0.02 * t) * np.sin(np.sqrt(1 - 0.02**2) * t)
    >>> r = bench.identify(y, dt=0.2, order=2, columns=100, method="era")
    >>> print(f"{r.frequency_hz[0]:.6f} Hz, damping {r.damping[0]:.6f}")
    0.159155 Hz, damping 0.020000

    Three sensors, the channels along the last axis, with a bootstrap:

    >>> shape = np.array([1.0, 0.5, -0.8])
    >>> rng = np.random.default_rng(1)
    >>> y3 = y[:, None] * shape + 0.01 * rng.standard_normal((200, 3))
    >>> r = bench.identify(y3, dt=0.2, order=2, axis=0, channel_axis=1, uncertainty=50)
    >>> print(np.round(r.shapes[0].real / r.shapes[0, 0].real, 2))
    [ 1.   0.5 -0.8]
    >>> f = r.to_frame()
    >>> print(f.columns[:4].tolist(), len(f))
    ['channel', 'mode', 'frequency_hz', 'damping'] 3
    >>> bool(r.uncertainty["damping_ci_low"][0] < 0.02 < r.uncertainty["damping_ci_high"][0])
    True
    """
    from .identification.operational import AMBIENT_METHODS
    from .methods import BUILTIN

    if excitation == "ambient" and isinstance(method, str) and method in AMBIENT_METHODS:
        pass  # checked with the other ambient arguments
    elif isinstance(method, str) and method in AMBIENT_METHODS and method not in BUILTIN:
        raise ParameterError(f"method={_shown(method)}: takes ambient records; pass "
                             "excitation='ambient'", name="method", value=method)
    elif not isinstance(method, str) or method not in BUILTIN:
        raise ParameterError(f"method={_shown(method)}: must be one of {', '.join(BUILTIN)}",
                             name="method", value=method)
    dt = check_dt(dt)
    if orders is not None:
        orders = check_orders(orders)
    if order is not None:
        order = _order("order", order)
        if orders is not None and order not in orders:
            listed = ", ".join(map(str, orders)) if len(orders) <= 12 else \
                f"{', '.join(map(str, orders[:3]))}, ..., {orders[-1]}"
            raise ParameterError.of("order", f"must be one of the orders of the diagram "
                                    f"({listed})", str(order), value=order)
    elif orders is None:
        order = 4
    top = max(orders) if orders else order
    tol_frequency = _real("tol_frequency", tol_frequency, 0.0, 1.0)
    tol_damping = _real("tol_damping", tol_damping, 0.0, 10.0)
    min_mac = _real("min_mac", min_mac, 0.0, 1.0)
    min_stable = _integer("min_stable", min_stable, low=1, optional=True)
    uncertainty = _integer("uncertainty", uncertainty, low=0)
    if uncertainty == 1:
        raise ParameterError.of("uncertainty", "a bootstrap needs at least 2 records (e.g. 200)",
                                "1", value=uncertainty)
    seed = _integer("seed", seed, low=0)
    confidence = check_confidence(confidence)
    if not isinstance(detrend, str) or detrend not in ("none", "mean", "linear"):
        raise ParameterError(f"detrend={_shown(detrend)}: must be 'none', 'mean' or 'linear'",
                             name="detrend", value=detrend)
    if not isinstance(noise, str) or noise not in _engine.NOISE_MODELS:
        raise ParameterError(f"noise={_shown(noise)}: must be 'ar' or 'white'", name="noise", value=noise)
    progress = _callable_or_none("progress", progress)
    arr = _array(y)
    ndim = arr.ndim
    axis = _axis("axis", axis, ndim)
    if channel_axis is not None:
        channel_axis = _axis("channel_axis", channel_axis, ndim)
        if channel_axis == axis:
            raise ParameterError(f"channel_axis={channel_axis}: must differ from axis={axis}",
                                 name="channel_axis", value=channel_axis)
        arr = np.moveaxis(arr, (axis, channel_axis), (-2, -1))
    else:
        arr = np.moveaxis(arr, axis, -1)[..., None]
    batch, (n_samp, p) = arr.shape[:-2], arr.shape[-2:]
    if p == 0 or n_samp == 0 or 0 in batch:
        raise ParameterError(f"y has shape {np.shape(y)}: no samples, channels or records", name="y", value=y)
    if p > 1 and method not in _engine.JOINT_METHODS and excitation == "impulse":
        raise ParameterError(f"method={method!r} takes one channel; several channels are "
                         f"identified jointly by {' or '.join(_engine.JOINT_METHODS)}",
                             name="method", value=method)
    names = _names(channel_names, p)
    if excitation != "impulse" or inputs is not None or references is not None \
            or lags is not None or observer is not None or markov != "okid":
        from .identification.operational import run_settings

        settings, names = run_settings(
            n_samp=n_samp, p=p, names=names, top=top, method=method, columns=columns,
            order=order, orders=orders, tol_frequency=tol_frequency, tol_damping=tol_damping,
            min_mac=min_mac, min_stable=min_stable, uncertainty=uncertainty, seed=seed,
            confidence=confidence, detrend=detrend, noise=noise, excitation=excitation,
            references=references, lags=lags, inputs=inputs, markov=markov, observer=observer)
        if uncertainty:
            _check_bootstrap(uncertainty, n_samp, p, settings.columns)
        return _run(arr.reshape(-1, n_samp, p), dt, settings, progress, batch, names,
                    uncertainty)
    columns = _columns_for(n_samp, p, top, method, columns)
    if method not in _engine.JOINT_METHODS and (n_samp - columns) * (columns + 1) > 2**25:
        raise ParameterError(f"method={method!r} takes a full SVD of the {n_samp - columns} x "
                         f"{columns + 1} Hankel matrix, more than 2^25 entries: use 'era' or "
                         "'mstd', fewer columns, or a shorter record", name="method", value=method)
    if uncertainty:
        _check_bootstrap(uncertainty, n_samp, p, columns)
    settings = _engine.Settings(
        method=method, columns=columns, order=order, orders=orders,
        tol_frequency=tol_frequency, tol_damping=tol_damping, min_mac=min_mac,
        min_stable=min_stable, uncertainty=uncertainty, seed=seed, confidence=confidence,
        detrend=detrend, noise=noise)
    return _run(arr.reshape(-1, n_samp, p), dt, settings, progress, batch, names, uncertainty)


def _run(flat, dt, settings, progress, batch, names, uncertainty) -> Identification:
    """Identify each record of ``flat`` (B, N, p) with one BLAS thread, warning as it goes."""
    from threadpoolctl import threadpool_limits

    from .identification.operational import identify_ambient, identify_forced

    records = []
    # one BLAS thread, as the command and the benchmark's workers: the work is many small
    # products and decompositions, which threads slow down; the caller's limits come back
    if uncertainty or settings.excitation == "ambient" or settings.inputs:
        # scipy's own BLAS is loaded with scipy.linalg, which the bootstrap's statistics and AR
        # noise import (and the ambient and forced paths): loaded inside the limit, the limit
        # would not reach it
        import scipy.linalg  # noqa: F401
    one = identify_ambient if settings.excitation == "ambient" else \
        identify_forced if settings.inputs else _engine.identify_record
    with threadpool_limits(limits=1):
        for k in range(len(flat)):
            rec = one(flat[k], dt, settings, progress)
            for note in rec.warnings:
                warnings.warn(IdentifyWarning(note, k if batch else None), stacklevel=3)
            records.append(rec)
    return _collect(records, batch, names, settings.columns, settings)


def _axis(name: str, value, ndim: int) -> int:
    value = _integer(name, value)
    if not -ndim <= value < ndim:
        raise ParameterError.of(name, f"y has {ndim} dimension(s)", _shown(value), value=value)
    return value % ndim


def _collect(records, batch, names, columns, settings) -> Identification:
    """Stack per-record results into batch-shaped arrays (NaN-padded to the most modes)."""
    m_max = max(len(r.poles) for r in records)
    p = len(names)

    def pad(get, shape, fill, dtype):
        out = np.full((len(records), *shape), fill, dtype=dtype)
        for k, r in enumerate(records):
            v = get(r)
            out[(k, *tuple(slice(0, s) for s in v.shape))] = v
        return out.reshape(*batch, *shape)

    nan_c = np.nan + 0j
    sv_len = max(len(r.singular_values) for r in records)
    unc = None
    if records[0].uncertainty is not None or any(r.uncertainty for r in records):
        keys = [k for k in next(r.uncertainty for r in records if r.uncertainty)
                if k not in ("replicates", "seed", "confidence", "noise")]
        unc = {}
        for k in keys:
            out_key = {"frequency_low": "frequency_ci_low", "frequency_high": "frequency_ci_high",
                       "damping_low": "damping_ci_low", "damping_high": "damping_ci_high"
                       }.get(k, k)
            flag = k.endswith("_estimator_limited")
            unc[out_key] = pad(lambda r, k=k: r.uncertainty[k] if r.uncertainty
                               else np.full(0, np.nan), (m_max,), False if flag else np.nan,
                               bool if flag else float)
    orders = np.array([r.order for r in records]).reshape(batch)
    return Identification(
        frequency_hz=pad(lambda r: r.frequency_hz, (m_max,), np.nan, float),
        damping=pad(lambda r: r.damping, (m_max,), np.nan, float),
        poles=pad(lambda r: r.poles, (m_max,), nan_c, complex),
        singular_values=pad(lambda r: r.singular_values, (sv_len,), np.nan, float),
        shapes=pad(lambda r: r.shapes, (m_max, p), nan_c, complex),
        residues=pad(lambda r: r.residues, (m_max, p), nan_c, complex),
        mpc=pad(lambda r: r.mpc, (m_max,), np.nan, float),
        mac=pad(lambda r: r.mac, (m_max, m_max), np.nan, float),
        energy=pad(lambda r: r.energy, (m_max,), np.nan, float),
        noise_sigma=pad(lambda r: r.noise_sigma, (p,), np.nan, float),
        order=int(orders) if not batch else orders,
        mode_order=pad(lambda r: r.mode_order, (m_max,), -1, int),
        columns=columns, uncertainty=unc, records=tuple(records), channel_names=names,
        batch_shape=tuple(batch), settings=settings)
