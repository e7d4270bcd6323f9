"""The uncertainty of identified modes: parametric bootstrap, intervals, the residual's noise model.

The bound printed beside the bootstrap is :func:`bench.crb.residue_crb`.

References
----------
B. Efron and R. J. Tibshirani, *An Introduction to the Bootstrap*, Chapman & Hall, 1993, ch. 6,
10 and 13 (parametric bootstrap, bias, intervals).

G. M. Ljung and G. E. P. Box, "On a measure of lack of fit in time series models",
*Biometrika* 65(2), 297-303, 1978.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..crb import residue_crb
from .realization import JOINT_METHODS, batch_poles_at, gram_block
from .records import apply_detrend
from .shapes import BLOCK

if TYPE_CHECKING:
    from .engine import Settings

# ------------------------------------------------------------------ parametric bootstrap


def bootstrap(fitted: np.ndarray, noise_sigma: np.ndarray, modes: np.ndarray, *, dt: float,
              columns: int, order: int, method: str, detrend: str, replicates: int, seed: int,
              progress=None, noise=None, orders_of=None) -> np.ndarray:
    """Re-identify ``replicates`` records simulated from an identified model.

    Record ``k`` is ``fitted + noise_sigma * e_k``, ``e_k`` the project's unit draw of
    realisation ``k`` (:func:`bench.signals.standard_noise` with ``seed``), in each channel
    coloured by that channel's noise model (``noise``, e.g. the
    :func:`bench.noise.fit_autoregressive` model of its residual, started in stationarity;
    None: white), detrended as the
    original record was, and identified with the same method, column count and order. Its
    oscillatory poles are paired with ``modes`` by the minimum-total-distance assignment of
    :func:`bench.kernels.assign_to_modes`, and a paired pole counts only within the mode's
    resolution gate (:func:`bench.kernels.within_gate`, half the distance to the nearest other
    mode), as in the benchmark's pairing: a replicate whose pole for a mode lies nearer another
    mode, or far from every mode, has missed the mode (it is counted, not let into the spread,
    where one such pole would widen the interval by a jump between modes). With ``orders_of``
    (per mode the orders of its cluster in a stabilisation diagram) a replicate is identified at
    each of those orders, its poles at an order are paired with the modes whose clusters hold
    that order, and its estimate of a mode is the median pole by damping over the mode's orders
    (:func:`bench.identification.reporting.median_pole_rows`): the reported pole is taken the
    same way.

    Parameters
    ----------
    fitted : ndarray, shape (N, p)
        The identified model's signal (:func:`fit_residues`).
    noise_sigma : ndarray, shape (p,)
        Each channel's noise standard deviation (the marginal one, also for coloured noise).
    modes : ndarray, complex, shape (M,)
        Continuous poles (rad/s) the replicates' poles are paired with.
    progress : callable, optional
        ``progress(done, total)`` after each block of records.
    noise : sequence of bench.noise.AutoRegressive, optional
        One unit-variance noise model per channel (default: white in every channel).
    orders_of : sequence of tuple of int, optional
        Per mode the orders its estimate is the median over (default: ``order`` for every mode).

    Returns
    -------
    ndarray, complex, shape (replicates, M)
        The replicates' poles paired with each mode, NaN where a mode found no partner
        within its gate.
    """
    from ..signals import standard_noise

    n_samp, p = fitted.shape
    if orders_of is None:
        orders_of = [(order,)] * len(modes)
    every = sorted({n for held in orders_of for n in held})
    out = np.empty((replicates, len(modes)), complex)
    block = gram_block(columns + 1) if method in JOINT_METHODS else 1
    for start in range(0, replicates, block):
        ks = np.arange(start, min(start + block, replicates))
        y = fitted[None] + _coloured(standard_noise(seed, ks, n_samp, (p,)), noise) * noise_sigma
        y = apply_detrend(y, detrend, axis=1)
        out[ks] = _paired(batch_poles_at(y, columns, every, method), modes, orders_of, dt)
        if progress is not None:
            progress(int(ks[-1]) + 1, replicates)
    return out


def _paired(z_at: dict, modes: np.ndarray, orders_of, dt: float) -> np.ndarray:
    """Each mode's pole in a batch of replicates (B, M): the median over its orders, NaN if none.

    At each order the poles are paired with the modes whose clusters hold the order, by the
    minimum-total-distance assignment and within each mode's resolution gate.
    """
    from ..kernels import assign_to_modes, continuous_poles, gate_radius
    from .reporting import median_pole_rows

    b = len(next(iter(z_at.values())))
    radius, w = gate_radius(modes), np.abs(modes)  # the gates of all the modes, at every order
    per = {}  # (mode, order) -> (B,) paired pole
    for n, z in z_at.items():
        which = np.array([m for m, held in enumerate(orders_of) if n in held], int)
        if not len(which):
            continue
        s = assign_to_modes(continuous_poles(z, dt), modes[which])
        with np.errstate(invalid="ignore"):
            s = np.where(np.abs(np.abs(s) - w[which]) < radius[which], s, np.nan + 0j)
        for j, m in enumerate(which):
            per[m, n] = s[:, j]
    out = np.empty((b, len(modes)), complex)
    for m, held in enumerate(orders_of):
        out[:, m] = median_pole_rows(np.column_stack([per[m, n] for n in held]))
    return out


def _coloured(draws: np.ndarray, noise) -> np.ndarray:
    """Unit draws (B, N, p) coloured along time by each channel's noise model (None: white)."""
    if noise is None or not any(nm.order for nm in noise):
        return draws
    out = np.empty_like(draws)
    for o, nm in enumerate(noise):
        out[:, :, o] = nm.colour(draws[:, :, o], axis=1)
    return out


def interval_summary(estimates: np.ndarray, centre: np.ndarray, confidence: float) -> dict:
    """Bootstrap standard deviation, bias and interval of each column of ``estimates``.

    With ``theta`` the identified value (``centre``) and ``theta*`` the ``n`` replicates'
    estimates that found the mode (NaN where a replicate missed it): ``std`` = sample standard
    deviation of ``theta*``; ``bias`` = mean(``theta*``) - ``theta``, the estimator's bias at
    the identified model (Efron & Tibshirani, ch. 10); the interval is the bias-corrected
    interval ``theta - bias +- t std sqrt(1 + 1/n)``, ``t`` Student's quantile at
    ``(1 + confidence) / 2`` with ``n - 1`` degrees of freedom.

    ``std`` and ``bias`` are Monte Carlo estimates from ``n`` records, not the values they
    estimate: where ``theta - theta_true`` is normal with the spread ``std`` estimates,
    ``theta - bias - theta_true`` has variance ``sigma^2 (1 + 1/n)`` (the mean of ``n``
    replicates has variance ``sigma^2 / n``) and ``std^2 / sigma^2`` is chi-square with ``n - 1``
    degrees of freedom over ``n - 1``, so the pivot ``(theta - bias - theta_true) / (std
    sqrt(1 + 1/n))`` is Student's t. The normal quantile ``z`` in its place undercovers at small
    ``n`` (about 91 % at 10 records, 94 % at 40 for a 95 % level) and equals it as ``n`` grows.
    Percentile and percentile-t intervals read the tails of ``theta*`` (or of the studentised
    replicates) and need about a thousand replicates for a 95 % level (Efron & Tibshirani,
    ch. 12-14); measured at 40 they covered 89-91 %.

    Returns
    -------
    dict of ndarray, each shape (M,)
        ``std``, ``bias``, ``low``, ``high`` and ``failures`` (replicates without the mode).

    References
    ----------
    B. Efron and R. J. Tibshirani, *An Introduction to the Bootstrap*, Chapman & Hall, 1993,
    ch. 6, 10, 12-14.
    """
    from scipy.stats import t as student

    est = np.asarray(estimates, float)
    ok = np.isfinite(est)
    n = ok.sum(axis=0)
    std, bias, half = (np.full(est.shape[1], np.nan) for _ in range(3))
    for m in range(est.shape[1]):
        e = est[ok[:, m], m]
        if len(e) >= 2 and np.isfinite(centre[m]):
            std[m] = np.std(e, ddof=1)
            bias[m] = e.mean() - centre[m]
            q = float(student.ppf(0.5 + confidence / 2.0, len(e) - 1))
            half[m] = q * std[m] * np.sqrt(1.0 + 1.0 / len(e))
    mid = np.asarray(centre, float) - bias
    return {"std": std, "bias": bias, "low": mid - half, "high": mid + half,
            "failures": est.shape[0] - n}


#: The residual's whiteness test: Ljung–Box over this many lags (fewer, N // 10, for a short
#: record) at this level for the record, shared among its channels (Bonferroni). With 20 lags
#: the chi-square tail is too thin for short records (3.6 % of white series of 100 samples
#: beyond its 1 % point, 1.8 % of 400; 2.0 % and 1.0 % with 10).
WHITENESS_LAGS, WHITENESS_LEVEL = 10, 0.01
#: The accepted residual noise models of the bootstrap and the bound.
NOISE_MODELS = ("ar", "white")


def residual_noise(residual: np.ndarray, kind: str, fit=None) -> tuple[list, dict]:
    """Each channel's noise model for the bootstrap and the bound, and its whiteness test.

    Parameters
    ----------
    residual : ndarray, shape (N, p)
        The record less the fit of all the poles of the order.
    kind : {"ar", "white"}
        ``"ar"``: the Yule–Walker AR model of each channel's residual, its order by BIC up to
        :func:`bench.noise.default_max_order` (order 0, white, where no coefficient pays for
        itself; :func:`bench.noise.fit_autoregressive`). ``"white"``: white in every channel.
    fit : (s, c, dt), optional
        The fitted modes (continuous poles, complex residues (M, p)) and the sampling
        interval: the Ljung–Box statistic is then centred on the autocorrelation the fit
        itself leaves in the residual of white noise (:func:`_fit_imprint`).

    Returns
    -------
    models : list of bench.noise.AutoRegressive
        One per channel, unit variance (the level is the residual's ``noise_sigma``).
    info : dict
        ``model`` (``kind``), ``order`` and ``reflection`` per channel, and the Ljung–Box test of
        each channel's residual: ``lags``, ``level`` (for the record; each of ``p`` channels is
        tested at ``level / p``), ``ljung_box_q`` and ``ljung_box_p`` per channel, and
        ``innovations_p`` per channel (the same test of the fitted model's innovations, with
        ``lags - order`` degrees of freedom; NaN for ``"white"``).

    References
    ----------
    G. M. Ljung and G. E. P. Box, "On a measure of lack of fit in time series models",
    *Biometrika* 65(2), 297-303, 1978.
    """
    from ..noise import AutoRegressive, fit_autoregressive, ljung_box

    n_samp, p = residual.shape
    lags = max(1, min(WHITENESS_LAGS, n_samp // 10))
    tested, imprint = _fit_imprint(fit, residual, lags) if fit is not None and len(fit[0]) \
        else (residual, [None] * p)
    models, q, pv, inno = [], [], [], []
    for o in range(p):
        x = residual[:, o]
        stat, pval = ljung_box(tested[:, o], lags, mean=imprint[o])
        q.append(stat)
        pv.append(pval)
        nm = fit_autoregressive(x) if kind == "ar" else AutoRegressive()
        models.append(nm)
        inno.append(ljung_box(nm.whiten(x), lags, fitted=nm.order)[1] if kind == "ar"
                    else np.nan)
    info = {"model": kind, "order": [nm.order for nm in models],
            "reflection": [nm.reflection for nm in models], "lags": lags,
            "level": WHITENESS_LEVEL, "ljung_box_q": q, "ljung_box_p": pv, "innovations_p": inno}
    return models, info


def _fit_imprint(fit, residual: np.ndarray, lags: int) -> tuple[np.ndarray, list[np.ndarray]]:
    """The residual free of the fit's tangent directions, and its expected autocorrelation.

    The residual of an exact least-squares fit of the modes to ``s + e`` is ``(I - P) e`` to
    first order, ``P`` the projection onto the span of the model's Jacobian ``J`` in that
    channel (each mode's decay and damped frequency, and its residue there:
    :func:`bench.crb.residue_jacobian`). The poles here come from the subspace estimator, not
    from that fit, so the residual also holds part of ``J`` (the estimator's pole error times
    its derivatives); projecting ``J`` out of it, ``r - J G^-1 J^T r`` with ``G = J^T J``,
    leaves ``(I - P) e``. Under white noise its lag-``k`` autocorrelation has mean
    ``mu_k = -tr(G^-1 A_k) / (N - q)``, ``A_k = sum_t J_t^T J_{t+k}``, ``q`` the rank (the fit's
    imprint, which the Ljung–Box statistic is centred on). Block by block, ``O(N q^2 h)``.

    Returns
    -------
    residual : ndarray, shape (N, p)
    mu : list of ndarray, shape (lags,), one per channel
    """
    from ..crb import residue_jacobian

    s, c, dt = fit
    n_samp, p = residual.shape
    m_count = c.shape[0]
    width = 2 + 2 * p
    out, mus = residual.copy(), []

    def jac_of(o, start, stop):
        cols = np.concatenate([[m * width, m * width + 1, m * width + 2 + 2 * o,
                                m * width + 3 + 2 * o] for m in range(m_count)]).astype(int)
        return residue_jacobian(s, c, np.arange(start, stop) * dt)[:, o][:, cols]

    with np.errstate(all="ignore"):
        for o in range(p):
            q = 4 * m_count
            g, a, jtr = np.zeros((q, q)), np.zeros((lags, q, q)), np.zeros(q)
            for start in range(0, n_samp, BLOCK):
                jac = jac_of(o, start, min(start + BLOCK + lags, n_samp))
                own = min(BLOCK, n_samp - start)
                g += jac[:own].T @ jac[:own]
                jtr += jac[:own].T @ residual[start:start + own, o]
                for k in range(1, lags + 1):
                    reach = min(own, len(jac) - k)
                    a[k - 1] += jac[:reach].T @ jac[k:k + reach]
            ginv = np.linalg.pinv(g)
            coef = ginv @ jtr
            if np.isfinite(coef).all():
                for start in range(0, n_samp, BLOCK):
                    stop = min(start + BLOCK, n_samp)
                    out[start:stop, o] -= jac_of(o, start, stop) @ coef
            mu = -np.einsum("ij,kji->k", ginv, a) / max(n_samp - q, 1)
            mus.append(np.where(np.isfinite(mu), mu, 0.0))
    return out, mus


def whiteness_notes(info: dict, kind: str) -> list[str]:
    """A warning naming the channels whose residual fails the whiteness test, if any."""
    p = len(info["order"])
    level = info["level"] / p
    bad = [o for o in range(p) if info["ljung_box_p"][o] < level]
    if not bad:
        return []
    where = "the residual" if p == 1 else \
        "the residual of channel" + ("s " if len(bad) > 1 else " ") + \
        ", ".join(str(o + 1) for o in bad)
    stats = "; ".join(f"Q = {info['ljung_box_q'][o]:.4g}, p = {info['ljung_box_p'][o]:.2g}"
                      for o in bad)
    head = (f"{where} is not white (Ljung-Box over {info['lags']} lags: {stats}; level "
            f"{info['level']:g}): coloured noise, or a mode or drift outside the model")
    if kind == "white":
        return [head + "; the bootstrap and the bound assume white noise, so their intervals "
                "are likely too narrow (noise='ar', --noise ar, models it)"]
    orders = ", ".join(f"AR({info['order'][o]})" if info["order"][o] else
                       "white: no AR coefficient paid for itself" for o in bad)
    tail = f"; the bootstrap and the bound use the noise model fitted to it ({orders})"
    poor = [o for o in bad if info["order"][o] and info["innovations_p"][o] < level]
    if poor:
        inno = ", ".join(f"{info['innovations_p'][o]:.2g}" for o in poor)
        tail += (f", whose innovations are not white either (p = {inno}): no AR "
                 "model of the orders tried describes it, and the intervals may be too narrow")
    return [head + tail]


#: A bootstrap standard deviation more than this many times the Cramér–Rao bound says that the
#: estimator, not the data, limits the estimate: its interval is flagged ``estimator_limited``
#: and its coverage is not claimed. An efficient estimator's spread is the bound; ERA and MSTD on
#: the benchmark's scenarios run at a median of about 1.2 times it, and the bootstrap's own
#: estimate of a spread from R records is within about 3 / sqrt(2 R) of it (25 % at 70 records),
#: so a ratio of 3 is neither Monte Carlo error nor ordinary inefficiency: the estimate sits
#: where the estimator is unstable (a split or mixed pole, an order where the mode is barely
#: held), its distribution is far from the normal one the interval assumes, and the coverage
#: measured on synthetic records (python -m bench.coverage) does not extend there.
ESTIMATOR_LIMIT = 3.0
#: ... and only a spread above this fraction of the value: a noise-free record's spread and bound
#: are both rounding, whose ratio says nothing about the estimator.
ROUNDING = 1e-9


def record_uncertainty(fitted, sigma, poles, resid, dt, settings: Settings, order: int, notes,
                 progress, residual, orders_of=None) -> dict:
    """Bootstrap and bound figures of every mode (NaN for empty slots).

    ``residual`` (N, p) is the record less ``fitted``: its noise model (:func:`residual_noise`)
    colours the bootstrap's noise and whitens the bound. ``orders_of`` (per mode, with a
    diagram's per-mode reporting) the orders each mode's replicates take their median over.
    Per mode and quantity, ``*_estimator_limited`` is True where the bootstrap's standard
    deviation exceeds :data:`ESTIMATOR_LIMIT` times the bound and :data:`ROUNDING` of the value
    (a warning names them).
    """
    valid = np.isfinite(poles)
    n_samp = fitted.shape[0]
    models, info = residual_noise(residual, settings.noise, (poles[valid], resid[valid], dt))
    notes += whiteness_notes(info, settings.noise)
    report = None if progress is None else (lambda d, t: progress("bootstrap", d, t))
    est = bootstrap(fitted, sigma, poles[valid], dt=dt, columns=settings.columns, order=order,
                    method=settings.method, detrend=settings.detrend,
                    replicates=settings.uncertainty, seed=settings.seed, progress=report,
                    noise=models, orders_of=None if orders_of is None else
                    [held for held, ok in zip(orders_of, valid, strict=True) if ok])
    crb_d, crb_f = residue_crb(poles[valid], resid[valid], sigma, dt, n_samp, noise=models)
    head = {"replicates": settings.uncertainty, "seed": settings.seed,
            "confidence": settings.confidence, "noise": info}
    return bootstrap_figures(poles, valid, est, crb_d, crb_f, settings.confidence, head, notes)


def bootstrap_figures(poles, valid, est, crb_damping, crb_frequency, confidence: float,
                      head: dict, notes: list) -> dict:
    """The uncertainty figures of every mode from the bootstrap's paired poles and the bound.

    ``poles`` (M,) are the identified continuous poles, ``valid`` those the bootstrap
    followed, ``est`` (R, valid.sum()) the replicates' paired poles (NaN where missed) and the
    bounds per followed mode; ``head`` begins the dict. A mode missed by more than a tenth of
    the replicates is warned about in ``notes``. Returns ``head`` with ``{frequency,
    damping}_{std, bias, low, high, crb, estimator_limited}`` and ``failures``, each (M,),
    NaN (False) where not followed; the estimator-limited modes are warned about in ``notes``.
    """
    w = np.abs(poles[valid])
    f_hat, d_hat = w / (2 * np.pi), -poles[valid].real / w
    with np.errstate(invalid="ignore", divide="ignore"):
        f_star, d_star = np.abs(est) / (2 * np.pi), -est.real / np.abs(est)
    out = dict(head)
    m_count, replicates = len(poles), est.shape[0]
    for name, star, hat, bound in (("frequency", f_star, f_hat, crb_frequency),
                                   ("damping", d_star, d_hat, crb_damping)):
        summ = interval_summary(star, hat, confidence)
        for key in ("std", "bias", "low", "high"):
            arr = np.full(m_count, np.nan)
            arr[valid] = summ[key]
            out[f"{name}_{key}"] = arr
        arr = np.full(m_count, np.nan)
        arr[valid] = bound
        out[f"{name}_crb"] = arr
        value = np.full(m_count, np.nan)
        value[valid] = hat
        with np.errstate(invalid="ignore", divide="ignore"):
            out[f"{name}_estimator_limited"] = (out[f"{name}_std"] > ESTIMATOR_LIMIT * arr) \
                & (out[f"{name}_std"] > ROUNDING * np.abs(value))
    fails = np.zeros(m_count, int)
    fails[valid] = interval_summary(f_star, f_hat, confidence)["failures"]
    out["failures"] = fails
    notes += limited_notes(out)
    worst = int(fails.max()) if m_count else 0
    if worst > 0.1 * replicates:
        notes.append(f"{worst} of {replicates} bootstrap records did not find mode "
                     f"{int(np.argmax(fails)) + 1}: its figures use the rest and understate "
                     "its uncertainty")
    return out


def limited_notes(out: dict) -> list[str]:
    """A warning naming the modes whose bootstrap spread is far above the bound, if any."""
    parts, which = [], set()
    for q in ("frequency", "damping"):
        for m in np.flatnonzero(out[f"{q}_estimator_limited"]):
            which.add(int(m) + 1)
            parts.append(f"{q} of mode {m + 1}: "
                         f"{out[f'{q}_std'][m] / out[f'{q}_crb'][m]:.3g} times the bound")
    if not parts:
        return []
    many = len(which) > 1
    return [f"the bootstrap spread is far above the Cramér-Rao bound ({'; '.join(parts)}; more "
            f"than {ESTIMATOR_LIMIT:g} times counts as far): the estimator, not the data, limits "
            f"mode{'s' if many else ''} {', '.join(map(str, sorted(which)))} here (a split or "
            "mixed pole, or an order that barely holds the mode), so the coverage of "
            f"{'their' if many else 'its'} interval is not claimed (estimator_limited); look at "
            f"{'their' if many else 'its'} poles in the stabilisation diagram and identify at an "
            "order where the mode stands alone (--order), or over a span or channels where it is "
            "stronger"]
