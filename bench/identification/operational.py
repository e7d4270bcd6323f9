"""Ambient and forced records: made impulse-like sequences, then identified as free decays are.

An **ambient** record (the stationary response of a structure to unmeasured broadband forces,
``excitation="ambient"``) holds its modes in its correlation functions: for the modal model the
output correlations with the reference channels at positive lags are a free response,
``R_k = C A^{k-1} G`` (the Natural Excitation Technique, James et al. 1995). Its correlation
functions at lags ``1 .. L`` (:func:`bench.kernels.ambient.correlations`, unbiased, by FFT) are
identified as an impulse response whose channels are the ``p r`` (output, reference) pairs:

* ``next-era`` / ``next-mstd`` (``method="era"`` / ``"mstd"``): ERA or MSTD on that sequence.
  With one reference, every order from one decomposition
  (:class:`bench.identification.StateSpaceModel`), which is exactly the kernels'
  :func:`bench.kernels.ambient.next_era` / ``next_mstd`` (block Hankel of ``L - c`` block rows
  of ``p`` and ``c + 1`` columns); with several, the kernels' block form (``c + 1`` block
  columns of ``r``), one call per order of a diagram.
* ``ssi-cov`` and ``ssi-dat``: the kernels' covariance-driven and data-driven stochastic subspace
  identification (:func:`bench.kernels.ambient.from_correlations`,
  :func:`bench.kernels.ambient.ssi_dat`), one call per order of a diagram.

Residues, shapes, the stabilisation diagram and each mode's energy are those of the correlation
sequence (the residues are in units of ``y`` squared). A mode's shape is the leading left
singular vector of its ``p x r`` residue matrix (rank one for the modal model: the mode's
correlation with reference ``rho`` is ``phi phi[rho]`` times one function of the lag).

**Forced** records (``inputs``: measured input channels, e.g. an impact hammer's force, a
shaker's or a base's acceleration) give the system's Markov parameters ``h_0 = D``,
``h_k = C A^{k-1} B`` by OKID (Juang et al. 1993; the default) or by least squares on the
finite impulse response (:mod:`bench.kernels.markov`), and ``h_1 .. h_{K-1}`` (the feed-through
``D = h_0`` apart, as it is not of the form ERA factorises) are identified as an impulse
response with ``p q`` channels, as above.

Defaults and why
----------------
Correlations: ``c + 1`` block columns, ``c = min(120, max(20, N // 30))`` raised to the least
the order needs (``c min(p, r) >= n``: block rows of ``p``, block columns of ``r``), and
``L = 2 c + 1`` lags (:func:`bench.kernels.ambient.default_lags`: the Hankel matrix square,
``c + 1`` block rows and columns, Peeters and De Roeck's ``T_{1|i}`` with ``i = c + 1``).
The estimated correlation's error does not fall along the lags while the correlation itself
decays, so its tail adds noise and no signal, and too few lags cover too
little of the slowest mode's decay: the best ``c`` depends on the modes (measured with NExT-MSTD
at order 4, 8 records each: the Note's two modes at 20 dB, N = 2000, best at c = 100 to 150;
a three-output frame with a faster second mode at 30 dB, N = 3000, best at c = 40 to 60; this
rule's 66 and 100 had at most 1.7 and 2.0 times the best c's RMS error in a mode's frequency
or damping). Pass ``columns`` (and
``lags``) where the correlation time is known: ``L`` of about one to two correlation times
``1 / (zeta w dt)`` of the slowest mode. Markov parameters: ``K = min(N // 2, 2 c' + 2)``
of them with ``c' = min(400, max(50, N // 10))``, raised to what the order needs; OKID's
observer ``l = max(10, 2 ceil(n / p) + 2)`` lags (at least the observability index ``n / p``
for exactness, more under noise, where the least-squares observer tends to the Kalman filter's,
whose ``(A - K C)^l`` must be negligible).

Uncertainty (ambient): a parametric bootstrap of the identified *stochastic* model. The modes
identified at the reported order, with their real (normal-mode) shapes, are driven by
independent white modal forces whose intensities are fitted to the measured correlation
functions at lags ``1 .. L`` by non-negative least squares, plus white measurement noise of the
variance each channel has beyond the model's (:func:`stochastic_model`). Bootstrap record ``k``
is that model sampled exactly (:func:`bench.kernels.statespace.simulate`, started in
stationarity) from ``state_draws(seed, k)`` and ``standard_noise(seed, k)``, the streams of the
benchmark's ambient records, and is re-identified with the same estimator, lags, columns,
references and order; the bound beside it is the exact stationary Cramér–Rao bound of that
model (:func:`bench.crb_ambient.ambient_crb`), every parameter of it unknown.

References
----------
G. H. James III, T. G. Carne and J. P. Lauffer, "The Natural Excitation Technique (NExT) for
modal parameter extraction from operating structures", *Modal Analysis* 10(4), 1995,
pp. 260-277.

B. Peeters and G. De Roeck, "Reference-based stochastic subspace identification for output-only
modal analysis", *Mechanical Systems and Signal Processing* 13(6), 1999, pp. 855-878.

J.-N. Juang, M. Phan, L. G. Horta and R. W. Longman, "Identification of observer/Kalman filter
Markov parameters: theory and experiments", *J. Guidance, Control, and Dynamics* 16(2), 1993,
pp. 320-329.

B. Efron and R. J. Tibshirani, *An Introduction to the Bootstrap*, Chapman & Hall, 1993
(the parametric bootstrap).
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from .records import apply_detrend
from .shapes import fit_residues, mac, mpc, normalised_shape

if TYPE_CHECKING:
    from .engine import RecordResult, Settings

#: Ambient estimators by the names ``method`` takes: ERA and MSTD run on the correlations.
AMBIENT_METHODS = {"era": "next-era", "mstd": "next-mstd", "next-era": "next-era",
                   "next-mstd": "next-mstd", "ssi-cov": "ssi-cov", "ssi-dat": "ssi-dat"}
#: How the Markov parameters of a forced record are estimated.
MARKOV_METHODS = ("okid", "fir")
#: Default block columns of the correlation Hankel matrix: ``N // 30`` within these bounds.
AMBIENT_COLUMNS = (20, 120)
#: Default ERA/MSTD columns on Markov parameters: ``N // 10`` within these bounds.
FORCED_COLUMNS = (50, 400)
#: Markov parameters whose last quarter exceeds their first by more than this come from an
#: unstable identified observer (OKID on a record its input hardly excites, e.g. a hammer hit
#: in a long record of noise): refused, naming the estimator.
MAX_GROWTH = 1e6
#: Floor of the measurement-noise variance of the stochastic model, relative to the channel's
#: variance (the bound needs it positive).
NOISE_FLOOR = 1e-6


def _ceil(a: int, b: int) -> int:
    return -(-a // b)


def ambient_columns(samples: int, top: int, outputs: int, references: int,
                    method: str) -> int:
    """The default block columns ``c`` of the correlation Hankel matrix (module docstring)."""
    lo, hi = AMBIENT_COLUMNS
    need = _ceil(top, min(outputs, references))
    return int(max(need, min(hi, max(lo, samples // 30))))


def forced_counts(samples: int, top: int, outputs: int, inputs: int) -> tuple[int, int, int]:
    """Default Markov parameter count ``K``, ERA columns and OKID observer lags (docstring)."""
    lo, hi = FORCED_COLUMNS
    columns = max(_ceil(top, inputs), min(hi, max(lo, samples // 10)))
    count = max(min(samples // 2, 2 * columns + 2), columns + _ceil(top, outputs) + 1)
    observer = max(10, 2 * _ceil(top, outputs) + 2)
    return int(count), int(columns), int(observer)


# ------------------------------------------------------------------ shared post-processing


def _scale(x: np.ndarray) -> tuple[np.ndarray, int]:
    """``x`` scaled by a power of 2 to a peak in [0.5, 1) (exact), and the exponent."""
    peak = float(np.max(np.abs(x))) if x.size else 0.0
    if peak == 0 or not np.isfinite(peak):
        return x, 0
    shift = int(np.frexp(peak)[1])
    return np.ldexp(x, -shift), shift


def _collapse(rec: RecordResult, outputs: int, width: int, unit: float):
    """Residues of the first reference/input, shapes, MPC and MAC over the ``outputs``.

    ``rec`` was identified on ``outputs x width`` channels (output-major); each mode's shape is
    the leading left singular vector of its ``outputs x width`` residue matrix.
    """
    m_count = len(rec.poles)
    res = rec.residues.reshape(m_count, outputs, width)
    shapes = np.full((m_count, outputs), np.nan + 0j)
    for m in range(m_count):
        if np.isfinite(res[m]).all():
            u = np.linalg.svd(res[m])[0][:, 0] if width > 1 else res[m][:, 0]
            shapes[m] = u
    shapes = normalised_shape(shapes) if m_count else shapes
    with np.errstate(over="ignore", invalid="ignore"):
        first = res[:, :, 0] * unit
    return first, shapes, (mpc(shapes) if m_count else np.empty(0)), \
        (mac(shapes) if m_count else np.empty((0, 0)))


def _inner(settings: Settings, method: str) -> Settings:
    return replace(settings, method=method, detrend="none", uncertainty=0,
                   excitation="impulse", inputs=(), references=None)


# ------------------------------------------------------------------ ambient records


def _kernel_realise(ys: np.ndarray, corr: np.ndarray, refs: tuple[int, ...], lags: int,
                    method: str):
    """A ``realise`` for the engine: every order's poles from the kernel of ``method``.

    The shapes compared in the diagram are the residues fitted to the correlation sequence.
    """
    from ..kernels.ambient import from_correlations, ssi_dat

    def realise(seq, settings):
        cache: dict = {}
        c = settings.columns

        def at(n, shapes=False):
            if n not in cache:
                est = (ssi_dat(ys, c, n, refs, lags) if method == "ssi-dat" else
                       from_correlations(corr, c, n, (method,))[method])
                cache[n] = est
            z = np.asarray(cache[n].poles, complex)
            if not shapes:
                return z
            phi = np.zeros((seq.shape[1], len(z)), complex)
            fin = np.isfinite(z)
            osc = fin & (z.imag > 0)
            if osc.any():
                phi[:, osc] = fit_residues(seq, z[fin])[0].T
            return z, phi

        top = max(settings.orders) if settings.orders else settings.order
        at(top)
        return at, np.asarray(cache[top].singular_values), None

    return realise


def spectrum(y: np.ndarray, dt: float, references) -> dict:
    """Welch's output spectral density matrix's first singular value (drawn beside the diagram).

    Segments of ``min(N, max(256, 2^floor(log2(N / 8))))`` samples, half overlapping, Hann
    window (:func:`bench.kernels.spectral.spectral_matrix`).
    """
    from ..kernels.spectral import spectral_matrix, spectral_singular_values

    n_samp = y.shape[0]
    seg = min(n_samp, max(256, 2 ** int(math.log2(max(n_samp // 8, 1)))))
    f, g = spectral_matrix(y, dt, segment=seg, references=references)
    return {"frequency_hz": f, "first": spectral_singular_values(g)[:, 0], "segment": seg}


def identify_ambient(y: np.ndarray, dt: float, settings: Settings, progress=None) -> RecordResult:
    """Identify one ambient record (N, p) by NExT-ERA/MSTD, SSI-cov or SSI-dat (docstring)."""
    from ..kernels.ambient import correlations
    from .engine import identify_record

    n_samp, p = y.shape
    y = apply_detrend(y, "linear" if settings.detrend == "linear" else "mean")
    ys, shift = _scale(y)
    refs = settings.references if settings.references is not None else tuple(range(p))
    r, lags, method = len(refs), settings.lags, settings.method
    corr = correlations(ys, lags, refs)  # (L + 1, p, r), units of ys squared
    seq = corr[1:].reshape(lags, p * r)
    realise = None if method in ("next-era", "next-mstd") and r == 1 else \
        _kernel_realise(ys, corr, refs, lags, method)
    inner = _inner(settings, {"next-era": "era", "next-mstd": "mstd"}.get(method, "era"))
    rec = identify_record(seq, dt, inner, progress, realise=realise, derived=True)
    with np.errstate(over="ignore"):  # a correlation beyond the float range is inf
        unit2 = np.ldexp(1.0, 2 * shift)
    residues, shapes, mpc_, mac_ = _collapse(rec, p, r, unit2)
    notes = list(rec.warnings)
    model, noise_var, keep = stochastic_model(corr, np.mean(ys * ys, axis=0), refs,
                                              rec.poles, shapes, dt)
    sigma = np.sqrt(noise_var) if noise_var is not None else np.full(p, np.nan)
    unc = None
    if settings.uncertainty and model is not None:
        unc = ambient_uncertainty(model, noise_var, keep, rec.poles, n_samp, rec.order,
                                  settings, refs, notes, progress)
    with np.errstate(over="ignore"):
        sv = np.asarray(rec.singular_values) * unit2
        sigma = np.ldexp(sigma, shift)
        if unc is not None:  # the stochastic model's levels in the record's units
            for key in ("intensity", "noise_var"):
                unc["noise"][key] = [float(v) for v in np.ldexp(unc["noise"][key], 2 * shift)]
    spec = spectrum(y, dt, refs)
    return replace(rec, method=settings.method, samples=n_samp, residues=residues,
                   shapes=shapes, mpc=mpc_, mac=mac_, singular_values=sv, noise_sigma=sigma,
                   uncertainty=unc, warnings=tuple(notes), spectrum=spec,
                   sequence={"kind": "correlations", "references": list(refs), "lags": lags,
                             "columns": settings.columns})


def stochastic_model(corr: np.ndarray, variance: np.ndarray, refs, poles: np.ndarray,
                     shapes: np.ndarray, dt: float):
    """The identified modes as a stochastic modal model, and each channel's noise variance.

    Each mode with a finite pole, a damping ratio in (0, 1) and a frequency below Nyquist keeps
    its real shape (the real part of its normalised shape; its modulus where that vanishes) and
    gets an independent white modal force; the forces' intensities are the non-negative least
    squares fit of the model's correlations to ``corr`` at lags ``1 .. L``, and each channel's
    measurement-noise variance is its variance beyond the model's (at least
    :data:`NOISE_FLOOR` of it).

    Parameters
    ----------
    corr : ndarray, shape (L + 1, p, r)
        The record's correlation functions with the references ``refs`` (units of y squared).
    variance : ndarray, shape (p,)
        Each channel's variance (mean square after the mean is removed).
    refs : sequence of int
    poles : ndarray, complex, shape (M,)
        The identified continuous poles (NaN in an empty slot).
    shapes : ndarray, complex, shape (M, p)
        Their normalised shapes.
    dt : float

    Returns
    -------
    model : bench.kernels.statespace.ModalModel or None
        None when no mode qualifies or every fitted intensity is zero.
    noise_var : ndarray, shape (p,) or None
    keep : ndarray of bool, shape (M,)
        The slots of ``poles`` the model's modes are, in order.
    """
    from scipy.optimize import nnls

    from ..kernels.statespace import covariance_sequence, modal_model

    lags = corr.shape[0] - 1
    s = np.asarray(poles)
    w = np.abs(s)
    with np.errstate(invalid="ignore", divide="ignore"):
        zeta = -s.real / w
    keep = np.isfinite(s) & (zeta > 0) & (zeta < 1) & (w < np.pi / dt) & (w > 0)
    if not keep.any():
        return None, None, keep
    phi = shapes[keep].real.T.copy()  # (p, M)
    for m in range(phi.shape[1]):
        if not np.any(phi[:, m]):
            phi[:, m] = np.abs(shapes[keep][m])
    cols = []
    for m in range(phi.shape[1]):
        one = modal_model(w[keep][m:m + 1], zeta[keep][m:m + 1], dt, phi[:, m:m + 1])
        cols.append(covariance_sequence(one, lags)[1:][:, :, list(refs)].ravel())
    intensity, _ = nnls(np.column_stack(cols), corr[1:].ravel())
    live = intensity > 0  # a mode the fit gives no force is left out of the model
    if not live.any():
        return None, None, np.zeros_like(keep)
    slots = np.flatnonzero(keep)
    keep = np.zeros_like(keep)
    keep[slots[live]] = True
    phi, intensity = phi[:, live], intensity[live]
    model = modal_model(w[keep], zeta[keep], dt, phi, np.eye(phi.shape[1]), intensity)
    var = np.asarray(variance, float)
    model_var = np.diag(covariance_sequence(model, 0)[0])
    noise_var = np.maximum(var - model_var, NOISE_FLOOR * var)
    return model, noise_var, keep


def _reidentify_ambient(yb: np.ndarray, settings: Settings, refs, order: int) -> np.ndarray:
    """Discrete poles (B, order) of a batch of ambient records, by the record's estimator."""
    from ..kernels.ambient import correlations, estimate_ambient
    from .realization import batch_poles

    method, c, lags = settings.method, settings.columns, settings.lags
    if method in ("next-era", "next-mstd") and len(refs) == 1:  # as the engine's realization
        corr = correlations(yb, lags, refs)
        seq = corr[:, 1:].reshape(len(yb), lags, -1)
        seq = seq / np.max(np.abs(seq), axis=(1, 2), keepdims=True)  # scale-free estimators
        return batch_poles(seq, c, order, "era" if method == "next-era" else "mstd")
    return estimate_ambient(yb, c, order, (method,), refs, lags)[method].poles


def ambient_uncertainty(model, noise_var, kept, poles, samples: int, order: int, settings: Settings,
                        refs, notes: list, progress=None) -> dict:
    """Bootstrap and bound figures of every mode of an ambient record (module docstring)."""
    from ..crb_ambient import ambient_crb
    from ..kernels import assign_to_modes, continuous_poles, within_gate
    from ..kernels.statespace import discrete, simulate
    from ..signals import standard_noise, state_draws
    from .bootstrap import bootstrap_figures

    modes = np.asarray(poles)[kept]
    reps, seed, dt = settings.uncertainty, settings.seed, model.dt
    p = model.outputs
    sampled = discrete(model)
    est = np.empty((reps, len(modes)), complex)
    block = 8
    for start in range(0, reps, block):
        ks = np.arange(start, min(start + block, reps))
        a = state_draws(seed, ks, samples, model.order)
        e = standard_noise(seed, ks, samples, (p,))
        # one record at a time: a record is a function of (seed, k) alone, whatever the block
        yb = np.stack([simulate(model, a[j], e[j], noise_var, sampled) for j in range(len(ks))])
        yb = apply_detrend(yb, "linear" if settings.detrend == "linear" else "mean", axis=1)
        z = _reidentify_ambient(yb, settings, refs, order)
        s = assign_to_modes(continuous_poles(z, dt), modes)
        est[ks] = np.where(within_gate(s, modes), s, np.nan + 0j)
        if progress is not None:
            progress("bootstrap", int(ks[-1]) + 1, reps)
    bound = ambient_crb(model, noise_var, samples)
    head = {"replicates": reps, "seed": seed, "confidence": settings.confidence,
            "noise": {"model": "ambient", "intensity": [float(v) for v in model.intensity],
                      "noise_var": [float(v) for v in noise_var]}}
    return bootstrap_figures(np.asarray(poles), kept, est, bound.damping, bound.frequency_hz,
                             settings.confidence, head, notes)


# ------------------------------------------------------------------ forced records


def markov_parameters(u: np.ndarray, y: np.ndarray, settings: Settings) -> np.ndarray:
    """``h_0 .. h_{K-1}`` (K, p, q) of one record by OKID (from any state) or FIR (from rest)."""
    from ..kernels.markov import markov_fir, okid

    if settings.markov == "fir":
        return markov_fir(u, y, settings.lags, at_rest=True)
    return okid(u, y, settings.lags, settings.observer, at_rest=False)


def identify_forced(yall: np.ndarray, dt: float, settings: Settings,
                    progress=None) -> RecordResult:
    """Identify one record with measured inputs: Markov parameters, then ERA/MSTD (docstring)."""
    from ..errors import ParameterError
    from .engine import identify_record

    n_samp = yall.shape[0]
    ins = list(settings.inputs)
    outs = [o for o in range(yall.shape[1]) if o not in ins]
    u = apply_detrend(yall[:, ins], settings.detrend)
    y = apply_detrend(yall[:, outs], settings.detrend)
    us, su = _scale(u)
    ys, sy = _scale(y)
    p, q = ys.shape[1], us.shape[1]
    h = markov_parameters(us, ys, settings)
    if not np.isfinite(h).all():
        raise ParameterError.of(
            "inputs", f"the input channel(s) do not excite the record's {settings.lags:,} "
            f"Markov parameters ({settings.markov}: the input is zero, or not persistently "
            "exciting of that order); pick the measured force or base motion, or fewer lags")
    growth = _growth(h)
    if growth > MAX_GROWTH:
        raise ParameterError.of(
            "markov", f"OKID's observer fitted to this record is unstable: its Markov "
            f"parameters grow by a factor {growth:.3g} over the {settings.lags:,} asked for; "
            "pass markov='fir' (--markov fir) for a record from rest such as a hammer test, "
            "or more observer lags", repr(settings.markov), value=settings.markov)
    seq = h[1:].reshape(settings.lags - 1, p * q)
    inner = _inner(settings, settings.method)
    rec = identify_record(seq, dt, inner, progress, derived=True)
    with np.errstate(over="ignore"):
        unit = np.ldexp(1.0, sy - su)
    residues, shapes, mpc_, mac_ = _collapse(rec, p, q, unit)
    # the noise of the outputs: what the identified model leaves of the record
    ok = np.isfinite(rec.poles)
    # (the engine's residues are in the units of the sequence it was given)
    impulse = _pair_response(rec.poles[ok], rec.residues[ok], dt, n_samp - 1)
    model_h = np.concatenate([h[:1], impulse.reshape(n_samp - 1, p, q)])
    fitted = _forced_response(model_h, us)
    sigma_s = np.sqrt(np.mean((ys - fitted) ** 2, axis=0))
    sigma = np.ldexp(sigma_s, sy)
    with np.errstate(over="ignore"):
        sv = np.asarray(rec.singular_values) * unit
    notes = list(rec.warnings)
    unc = None
    if settings.uncertainty and ok.any():
        unc = forced_uncertainty(us, fitted, sigma_s, rec.poles, rec.residues, dt, rec.order,
                                 settings, notes, progress)
    return replace(rec, samples=n_samp, residues=residues, shapes=shapes, mpc=mpc_, mac=mac_,
                   singular_values=sv, noise_sigma=sigma, warnings=tuple(notes), uncertainty=unc,
                   sequence={"kind": "markov", "markov": settings.markov,
                             "inputs": ins, "count": settings.lags,
                             "observer": settings.observer if settings.markov == "okid"
                             else None, "columns": settings.columns,
                             "feedthrough": (h[0] * unit).tolist()})


def _growth(h: np.ndarray) -> float:
    """How much the Markov parameters' last quarter exceeds their first (past ``h_0``)."""
    k = len(h)
    head = np.max(np.abs(h[1:max(2, k // 4)]), initial=0.0)
    tail = np.max(np.abs(h[-max(1, k // 4):]), initial=0.0)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        return float(tail / head) if head > 0 else 0.0


def _forced_response(h: np.ndarray, u: np.ndarray) -> np.ndarray:
    """``sum_j h_j u_{k-j}`` (N, p) from rest, by FFT per (output, input)."""
    from scipy.signal import fftconvolve

    n_samp = u.shape[0]
    out = np.zeros((n_samp, h.shape[1]))
    for o in range(h.shape[1]):
        for i in range(h.shape[2]):
            out[:, o] += fftconvolve(u[:, i], h[:, o, i])[:n_samp]
    return out


# ------------------------------------------------------------------ the arguments, checked


def _channels(name: str, value, names: tuple[str, ...]) -> tuple[int, ...]:
    """``value`` (an index, a name, or a sequence of them) as distinct 0-based channel indices."""
    from ..errors import ParameterError
    from ..rules import shown

    p = len(names)
    items = [value] if isinstance(value, str | int | np.integer) else value
    if isinstance(items, bytes | dict | set) or not isinstance(items, list | tuple | np.ndarray):
        raise ParameterError.of(name, "must be a channel (0-based index or name) or a sequence "
                                "of them", shown(value), value=value)
    out = []
    for v in items:
        if isinstance(v, str):
            if v not in names:
                raise ParameterError.of(name, f"no channel is named {v!r} (the channels: "
                                        f"{', '.join(names)})", shown(value), value=value)
            out.append(names.index(v))
        elif isinstance(v, int | np.integer) and not isinstance(v, bool | np.bool_):
            if not 0 <= int(v) < p:
                raise ParameterError.of(name, f"channel index {int(v)} is not in 0 .. {p - 1} "
                                        f"({p} channel(s))", shown(value), value=value)
            out.append(int(v))
        else:
            raise ParameterError.of(name, "must be a channel (0-based index or name) or a "
                                    "sequence of them", shown(value), value=value)
    if not out:
        raise ParameterError.of(name, "names no channel", shown(value), value=value)
    if len(set(out)) < len(out):
        twice = next(names[k] for k in out if out.count(k) > 1)
        raise ParameterError.of(name, f"channel {twice} is named twice", shown(value),
                                value=value)
    return tuple(out)


def run_settings(*, n_samp: int, p: int, names: tuple[str, ...], top: int, method: str,
                 columns, order, orders, tol_frequency, tol_damping, min_mac, min_stable,
                 uncertainty, seed, confidence, detrend, noise, excitation, references, lags,
                 inputs, markov, observer):
    """The :class:`Settings` of an ambient or forced identification, every argument checked.

    Returns the settings and the names of the channels the modes' shapes are over (the
    outputs). Raises :class:`bench.errors.ParameterError` naming the argument and its value.
    """
    from ..errors import ParameterError
    from ..kernels.ambient import check_lag_columns, check_ssi_dat
    from ..kernels.hankel import check_columns
    from ..methods import EXCITATIONS
    from ..rules import MAX_COLUMNS, integer, shown
    from .engine import Settings

    if not isinstance(excitation, str) or excitation not in EXCITATIONS:
        raise ParameterError.of("excitation", f"must be {' or '.join(map(repr, EXCITATIONS))}",
                                shown(excitation), value=excitation)
    common = dict(order=order, orders=orders, tol_frequency=tol_frequency,
                  tol_damping=tol_damping, min_mac=min_mac, min_stable=min_stable,
                  uncertainty=uncertainty, seed=seed, confidence=confidence, detrend=detrend,
                  noise=noise, excitation=excitation)
    given_columns, given_lags = columns, lags
    if columns is not None:
        columns = integer("columns", columns, low=1)
        if columns > MAX_COLUMNS:
            raise ParameterError.of("columns", f"at most {MAX_COLUMNS}", shown(columns),
                                    value=columns)
    if lags is not None:
        lags = integer("lags", lags, low=1)
    if excitation == "ambient":
        if inputs is not None:
            raise ParameterError.of("inputs", "an ambient record has no measured input "
                                    "(excitation='ambient' is output-only); leave "
                                    "excitation='impulse' to identify from a measured input",
                                    shown(inputs), value=inputs)
        for name, value, default in (("markov", markov, "okid"), ("observer", observer, None)):
            if value != default:
                raise ParameterError.of(name, "only for records with a measured input "
                                        "(inputs=...)", shown(value), value=value)
        if not isinstance(method, str) or method not in AMBIENT_METHODS:
            raise ParameterError.of("method", "ambient records are identified by "
                                    + ", ".join(AMBIENT_METHODS), shown(method), value=method)
        name = AMBIENT_METHODS[method]
        refs = tuple(range(p)) if references is None else _channels("references", references,
                                                                    names)
        r = len(refs)
        if given_columns is None:
            columns = ambient_columns(n_samp, top, p, r, name)
        if lags is None:
            lags = 2 * columns + 1
            if lags > n_samp - 1:  # a short record: as many lags as it has, columns to match
                lags = n_samp - 1
                if given_columns is None:
                    columns = max(1, (lags - 1) // 2)
        if lags > n_samp - 1:
            raise ParameterError.of("lags", f"at most samples - 1 = {n_samp - 1:,} for a record "
                                    f"of {n_samp:,} samples", shown(lags), value=lags)
        try:
            if name.startswith("next") and r == 1:
                check_columns(lags, columns, top, p, 1, (name[5:],))
            else:
                check_lag_columns(lags, columns, top, p, r, (name,))
            if name == "ssi-dat":
                check_ssi_dat(n_samp, lags, columns, top, p, r)
        except ValueError as exc:
            reason = str(exc).split(": ", 1)[-1] if ": " in str(exc) else str(exc)
            if given_columns is None and given_lags is None:
                raise ParameterError.of(
                    "y", f"{n_samp:,} samples of {p} channel(s) are too short for order {top} "
                    f"by {name} (lags = {lags}, columns = {columns}: {reason})") from None
            if given_columns is None and lags is not None:
                raise ParameterError.of("lags", f"with the default columns {columns}: "
                                        + reason, shown(lags), value=lags) from None
            bad = "columns" if given_columns is not None else "y"
            raise ParameterError.of(bad, f"with lags = {lags}: " + str(exc),
                                    shown(columns) if bad == "columns" else None,
                                    value=columns) from None
        return Settings(method=name, columns=columns, references=refs, lags=lags,
                        **common), names
    # forced records
    if references is not None:
        raise ParameterError.of("references", "only for excitation='ambient' (reference "
                                "channels of the correlation functions)", shown(references),
                                value=references)
    if inputs is None:
        raise ParameterError.of("lags" if lags is not None else "markov" if markov != "okid"
                                else "observer", "only for ambient records or records with a "
                                "measured input (inputs=...)",
                                shown(lags if lags is not None else markov if markov != "okid"
                                      else observer))
    if not isinstance(markov, str) or markov not in MARKOV_METHODS:
        raise ParameterError.of("markov", "must be 'okid' or 'fir'", shown(markov), value=markov)
    if markov == "fir" and observer is not None:
        raise ParameterError.of("observer", "OKID's observer lags: only with markov='okid'",
                                shown(observer), value=observer)
    if method not in ("era", "mstd"):
        raise ParameterError.of("method", "records with a measured input are identified by "
                                "'era' or 'mstd' on their Markov parameters", shown(method),
                                value=method)
    ins = _channels("inputs", inputs, names)
    if len(ins) >= p:
        raise ParameterError.of("inputs", f"names every channel of the record ({p}): at least "
                                "one must be an output", shown(inputs), value=inputs)
    q, outs = len(ins), p - len(ins)
    count, c_default, l_default = forced_counts(n_samp, top, outs, q)
    obs = l_default if observer is None else integer("observer", observer, low=1)
    count = count if lags is None else lags
    if count < 2:
        raise ParameterError.of("lags", "at least 2 Markov parameters (h_0, the feed-through, "
                                "is not identified)", shown(count), value=count)
    if count > n_samp:  # OKID's recursion would go on past what the record holds (and hang)
        raise ParameterError.of("lags", f"at most samples = {n_samp:,} Markov parameters for a "
                                f"record of {n_samp:,} samples", shown(count), value=count)
    rows = n_samp - (obs if markov == "okid" else 0)
    coef = (obs + 1) * q + obs * outs if markov == "okid" else count * q
    if rows < coef:
        what = ("observer", obs) if markov == "okid" else ("lags", count)
        raise ParameterError.of(what[0], f"the {markov.upper()} least squares has {rows:,} "
                                f"rows for {coef:,} coefficients: too few samples ({n_samp:,}) "
                                "for this many lags", shown(what[1]), value=what[1])
    if given_columns is None:
        columns = min(c_default, max(1, (count - 1) // 2))
        columns = max(columns, top) if count - 1 - top >= 1 else columns
    try:
        check_columns(count - 1, columns, top, outs * q, 1, (method,))
    except ValueError as exc:
        bad = "columns" if given_columns is not None else "lags"
        raise ParameterError.of(bad, f"with {count:,} Markov parameters: " + str(exc),
                                shown(columns if bad == "columns" else count),
                                value=columns) from None
    out_names = tuple(n for k, n in enumerate(names) if k not in ins)
    return Settings(method=method, columns=columns, lags=count, inputs=ins, markov=markov,
                    observer=obs if markov == "okid" else None, **common), out_names


def _pair_response(s: np.ndarray, c: np.ndarray, dt: float, samples: int) -> np.ndarray:
    """``Im(sum_m c_m exp(s_m k dt))``, ``k = 0 .. samples - 1``, per channel: (samples, channels)."""
    t = np.arange(samples) * dt
    out = np.zeros((samples, c.shape[1]))
    for m in range(len(s)):
        out += (c[m][None, :] * np.exp(s[m] * t)[:, None]).imag
    return out


def forced_crb(s: np.ndarray, c: np.ndarray, u: np.ndarray, noise_sigma: np.ndarray,
               dt: float) -> tuple[np.ndarray, np.ndarray]:
    """sqrt(CRB) of damping ratio and frequency (Hz) from a record with known inputs.

    The output-error model ``y_o[k] = sum_i (D_oi u_i[k] + sum_{j>=1} h_oi[j] u_i[k - j]) +
    e_o[k]``, ``h_oi[j] = Im(sum_m c_m,(o,i) exp(s_m (j - 1) dt))`` (the Markov parameters as
    identified: a residue per mode and (output, input) pair), the record from rest, white
    Gaussian noise of standard deviation ``noise_sigma[o]``. Unknowns: per mode ``sigma``, ``wd``
    and the pairs' complex residues, and every ``D_oi``. The Jacobian is that of the impulse
    response (:func:`bench.crb.residue_jacobian`) convolved with the inputs; the delta method
    maps ``(sigma, wd)`` to ``(zeta, f)`` (:func:`bench.crb.delta_method`).

    Parameters
    ----------
    s : ndarray, complex, shape (M,)
    c : ndarray, complex, shape (M, p q)
        Output-major pairs ``(o, i)``.
    u : ndarray, shape (N, q)
    noise_sigma : ndarray, shape (p,)
    dt : float

    Returns
    -------
    (damping, frequency_hz) : ndarrays, shape (M,)
    """
    from scipy.signal import fftconvolve

    from ..crb import delta_method, residue_jacobian

    n_samp, q = u.shape
    p = len(noise_sigma)
    jac = residue_jacobian(s, c, np.arange(n_samp - 1) * dt)  # (N - 1, p q, K)
    k_modes = jac.shape[2]
    f_mat = np.zeros((k_modes + p * q, k_modes + p * q))
    for o in range(p):
        j_o = np.zeros((n_samp, k_modes + p * q))
        for i in range(q):
            for col in range(k_modes):
                j_o[1:, col] += fftconvolve(u[:, i], jac[:, o * q + i, col])[:n_samp - 1]
            j_o[:, k_modes + o * q + i] = u[:, i]
        f_mat += j_o.T @ j_o / noise_sigma[o] ** 2
    width = jac.shape[2] // len(s)
    w = np.abs(s)
    return delta_method(f_mat, -s.real, s.imag, w, [(m * width, m * width + 1)
                                                     for m in range(len(s))])


def forced_uncertainty(u, fitted, sigma, poles, residues, dt, order, settings: Settings, notes,
                       progress=None) -> dict:
    """Bootstrap and bound figures of every mode of a record with measured inputs.

    Bootstrap record ``k`` is the identified model's response to the measured input plus white
    noise of each output's residual level, ``standard_noise(seed, k)``; its Markov parameters
    and poles are estimated as the record's were (same estimator, counts, columns, order).
    The bound is :func:`forced_crb` at the identified modes.
    """
    from ..kernels import assign_to_modes, continuous_poles, within_gate
    from ..signals import standard_noise
    from .bootstrap import bootstrap_figures
    from .realization import batch_poles

    valid = np.isfinite(poles)
    modes = poles[valid]
    reps, seed = settings.uncertainty, settings.seed
    n_samp, p = fitted.shape
    est = np.empty((reps, len(modes)), complex)
    for start in range(0, reps, 8):
        ks = np.arange(start, min(start + 8, reps))
        yb = fitted[None] + standard_noise(seed, ks, n_samp, (p,)) * sigma
        h = markov_parameters(u, yb, settings)
        seq = h[:, 1:].reshape(len(ks), settings.lags - 1, -1)
        peak = np.max(np.abs(seq), axis=(1, 2), keepdims=True)
        seq = seq / np.where(np.isfinite(peak) & (peak > 0), peak, 1.0)
        z = batch_poles(seq, settings.columns, order, settings.method)
        sm = assign_to_modes(continuous_poles(z, dt), modes)
        est[ks] = np.where(within_gate(sm, modes), sm, np.nan + 0j)
        if progress is not None:
            progress("bootstrap", int(ks[-1]) + 1, reps)
    crb_d, crb_f = forced_crb(modes, residues[valid], u, sigma, dt)
    head = {"replicates": reps, "seed": seed, "confidence": settings.confidence,
            "noise": {"model": "forced"}}  # its level is the record's noise_sigma
    return bootstrap_figures(poles, valid, est, crb_d, crb_f, settings.confidence, head, notes)
