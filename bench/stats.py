"""Per-realisation arrays -> tidy summary, difference and trend tables (spec §7 and beyond).

Failures (NaN: a mode without a partner pole) are counted and left out of every statistic of
that (SNR, column count, method, mode).

How each uncertainty is computed (``n`` = realisations that did not fail, ``e = x - truth``):

* ``std_*``: sample standard deviation (``ddof = 1``); ``se_mean_* = std / sqrt(n)``.
* ``se_rms_*``: delta method, ``RMS = sqrt(mean(e^2))`` so
  ``se = sd(e^2) / (2 RMS sqrt(n))``.
* ``crb_*``: square root of the Cramér–Rao bound (:mod:`bench.crb`) at the row's SNR;
  ``efficiency_* = rms / crb`` (1 is the best an unbiased estimator can do).
* Differences (method − reference) use the realisations where *both* succeeded (``paired``),
  since both saw the same noise. ``diff_mean_*`` and ``diff_rms_*`` are differences of the
  summary values; their standard errors come from the per-realisation *influence* of each
  statistic: ``x_m - x_ref`` for a mean difference, ``(e_m^2 - ms_m) / (2 RMS_m) -
  (e_ref^2 - ms_ref) / (2 RMS_ref)`` for an RMS difference (delta method), and
  ``se = sd(influence) / sqrt(paired)``. The 95 % interval is ``diff +- t(0.975, paired - 1) se``.
* Trends (``trends.csv``): a linear combination ``T = sum_c w_c D(c)`` of a difference across
  column counts (the least-squares slope against ``c``, or the average over ``c``, or that
  average at one SNR minus the headline SNR's) has influence ``sum_c w_c psi_k(c)`` per
  realisation, because every column count and SNR sees the same noise draw k; its standard
  error is ``sd / sqrt(R)`` over realisations, which accounts for the strong correlation
  between neighbouring column counts that a plain regression standard error would ignore.
  A realisation that failed at some grid point contributes 0 there (exact without failures).

Caveat: these are moment-based (normal-theory) errors. Where the estimates have rare gross
errors (low SNR with a low column count, for example), a run with few realisations mostly
misses them and then understates the standard error of an RMS; use more realisations there.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy import stats as _st

from .config import Config
from .crb import crb
from .sweep import SweepResult

LEVEL = 0.95
QUANTITIES = ("damping", "frequency_hz")
DIFF_STATS = tuple(f"diff_{s}_{q}" for q in QUANTITIES for s in ("mean", "rms"))


def _t(n: np.ndarray) -> np.ndarray:
    """Two-sided t critical value at LEVEL for ``n`` observations (NaN below 2)."""
    n = np.asarray(n, dtype=float)
    with np.errstate(invalid="ignore"):
        return np.where(n >= 2, _st.t.ppf(0.5 + LEVEL / 2, np.maximum(n - 1, 1)), np.nan)


def _nanstats(x: np.ndarray, truth: np.ndarray) -> dict[str, np.ndarray]:
    """Per-cell statistics over the realisation axis (-2) of ``x`` (..., R, modes)."""
    ok = ~np.isnan(x)
    n = ok.sum(axis=-2)
    # an empty cell divides by zero; a gross outlier's squared error may overflow to inf
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        mean = np.where(ok, x, 0.0).sum(axis=-2) / n
        dev = np.where(ok, x - mean[..., None, :], 0.0)
        std = np.sqrt((dev**2).sum(axis=-2) / (n - 1))
        e2 = np.where(ok, (x - truth) ** 2, 0.0)
        ms = e2.sum(axis=-2) / n
        rms = np.sqrt(ms)
        sd_e2 = np.sqrt((np.where(ok, e2 - ms[..., None, :], 0.0) ** 2).sum(axis=-2) / (n - 1))
        se_rms = sd_e2 / (2.0 * rms * np.sqrt(n))
        std = np.where(n >= 2, std, np.nan)
        se_rms = np.where(n >= 2, se_rms, np.nan)
        return {
            "n": n, "mean": mean, "bias": mean - truth, "std": std,
            "se_mean": std / np.sqrt(n), "rms": rms, "se_rms": se_rms, "ms": ms,
        }


def _grid_frame(config: Config, columns: dict[str, np.ndarray]) -> pd.DataFrame:
    """Rows (snr, columns, method, mode) in config order from arrays (method, snr, columns, mode)."""
    methods, snrs, cols = config.estimate.methods, config.sweep.snr_db, config.sweep.columns
    n_modes = len(config.signal.modes)
    idx = np.indices((len(snrs), len(cols), len(methods), n_modes)).reshape(4, -1)
    frame = {
        "snr_db": np.asarray(snrs)[idx[0]],
        "columns": np.asarray(cols)[idx[1]],
        "method": np.asarray(methods)[idx[2]],
        "mode": idx[3] + 1,
    }
    for name, arr in columns.items():
        arr = np.broadcast_to(arr, (len(methods), len(snrs), len(cols), n_modes))
        frame[name] = arr.transpose(1, 2, 0, 3).ravel()
    return pd.DataFrame(frame)


def bounds(config: Config) -> dict[str, np.ndarray]:
    """sqrt(CRB) per (snr, mode) for damping and frequency (Hz)."""
    sig = config.signal
    sigmas = sig.noise_sigma(np.array(config.sweep.snr_db))
    out = {q: np.empty((len(sigmas), len(sig.modes))) for q in QUANTITIES}
    for i, s in enumerate(sigmas):
        b = crb(sig, s)
        out["damping"][i], out["frequency_hz"][i] = b.damping, b.frequency_hz
    return out


def summary_table(config: Config, result: SweepResult) -> pd.DataFrame:
    """One row per (snr_db, columns, method, mode), in config order; mode numbered from 1.

    Columns: ``snr_db, columns, method, mode, realisations, failures``, then for ``q`` in
    damping and frequency_hz: ``mean_q, rms_q, bias_q, std_q, se_mean_q, se_rms_q, crb_q,
    efficiency_q`` (RMS about the true value, as in the Note).
    """
    sig = config.signal
    crbs = bounds(config)
    cols: dict[str, np.ndarray] = {}
    for q, truth, arr in (("damping", sig.damping, result.damping),
                          ("frequency_hz", sig.frequency_hz, result.frequency_hz)):
        st = _nanstats(arr, truth)
        if q == "damping":
            cols["realisations"] = np.full(st["n"].shape, config.sweep.realisations)
            cols["failures"] = config.sweep.realisations - st["n"]
        bound = crbs[q][None, :, None, :]  # (1, snr, 1, mode)
        cols.update({
            f"mean_{q}": st["mean"], f"rms_{q}": st["rms"], f"bias_{q}": st["bias"],
            f"std_{q}": st["std"], f"se_mean_{q}": st["se_mean"], f"se_rms_{q}": st["se_rms"],
            f"crb_{q}": bound, f"efficiency_{q}": st["rms"] / bound,
        })
    order = ["realisations", "failures", "mean_damping", "rms_damping", "mean_frequency_hz",
             "rms_frequency_hz"]
    rest = [k for k in cols if k not in order]
    return _grid_frame(config, {k: cols[k] for k in order + rest})


def _influences(config: Config, result: SweepResult, method: int, ref: int) -> dict[str, tuple]:
    """Per-realisation influence arrays (snr, columns, R, mode) of each difference statistic.

    Returns ``{stat: (value, influence, paired_n)}`` with NaN-free influences (0 where a
    realisation is not paired) centred over the paired realisations.
    """
    sig = config.signal
    out = {}
    for q, truth, arr in (("damping", sig.damping, result.damping),
                          ("frequency_hz", sig.frequency_hz, result.frequency_hz)):
        a, b = arr[method], arr[ref]
        both = ~np.isnan(a) & ~np.isnan(b)
        n = both.sum(axis=-2)
        sa, sb = _nanstats(a, truth), _nanstats(b, truth)
        with np.errstate(invalid="ignore", divide="ignore"):
            d = np.where(both, a - b, 0.0)
            psi = np.where(both, d - d.sum(axis=-2, keepdims=True) / n[..., None, :], 0.0)
            out[f"diff_mean_{q}"] = (sa["mean"] - sb["mean"], psi, n)
            ua = ((a - truth) ** 2 - sa["ms"][..., None, :]) / (2 * sa["rms"][..., None, :])
            ub = ((b - truth) ** 2 - sb["ms"][..., None, :]) / (2 * sb["rms"][..., None, :])
            u = np.where(both, ua - ub, 0.0)
            u = np.where(both, u - u.sum(axis=-2, keepdims=True) / n[..., None, :], 0.0)
            out[f"diff_rms_{q}"] = (sa["rms"] - sb["rms"], u, n)
    return out


def _se(psi: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Standard error of a statistic from its centred influence over axis -2."""
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n >= 2, np.sqrt((psi**2).sum(axis=-2) / (n * (n - 1))), np.nan)


def _pairs(config: Config, reference: str) -> list[tuple[int, int]]:
    methods = config.estimate.methods
    if reference not in methods:
        return []
    r = methods.index(reference)
    return [(i, r) for i in range(len(methods)) if i != r]


def differences_table(
    config: Config, result: SweepResult, reference: str | None = None
) -> pd.DataFrame:
    """Method minus ``reference`` (default: the config's) per (snr_db, columns, mode), with
    paired 95 % intervals.

    Columns: ``snr_db, columns, mode, method, reference, paired``, then for each of
    ``diff_mean_damping, diff_rms_damping, diff_mean_frequency_hz, diff_rms_frequency_hz``:
    the value, ``_se``, ``_ci_low`` and ``_ci_high``. With ERA and MSTD this is the Note's
    ERA - MSTD.
    """
    reference = reference or config.estimate.reference
    snrs, cols = config.sweep.snr_db, config.sweep.columns
    n_modes = len(config.signal.modes)
    frames = []
    for m, r in _pairs(config, reference):
        infl = _influences(config, result, m, r)
        idx = np.indices((len(snrs), len(cols), n_modes)).reshape(3, -1)
        frame = {
            "snr_db": np.asarray(snrs)[idx[0]],
            "columns": np.asarray(cols)[idx[1]],
            "mode": idx[2] + 1,
            "method": config.estimate.methods[m],
            "reference": reference,
            "paired": infl["diff_mean_damping"][2].ravel(),
        }
        for stat in DIFF_STATS:
            value, psi, n = infl[stat]
            se = _se(psi, n)
            half = _t(n) * se
            frame[stat] = value.ravel()
            frame[stat + "_se"] = se.ravel()
            frame[stat + "_ci_low"] = (value - half).ravel()
            frame[stat + "_ci_high"] = (value + half).ravel()
        frames.append(pd.DataFrame(frame))
    if not frames:
        return pd.DataFrame(columns=["snr_db", "columns", "mode", "method", "reference", "paired"])
    out = pd.concat(frames, ignore_index=True)
    # stable: within an (snr, columns) group rows stay in method order, then mode order
    rank = {s: i for i, s in enumerate(snrs)}
    out = out.sort_values(["snr_db", "columns"], kind="stable",
                          key=lambda c: c.map(rank) if c.name == "snr_db" else c)
    return out.reset_index(drop=True)


def trends_table(
    config: Config, result: SweepResult, reference: str | None = None
) -> pd.DataFrame:
    """Linear combinations across column counts of each difference, with 95 % intervals.

    One row per (snr_db, mode, method, quantity, statistic), where ``statistic`` is
    ``slope`` (least-squares slope of the difference against c, per column), ``average``
    (mean over the column counts) or ``average_minus_headline`` (this SNR's average minus the
    headline SNR's, the first in the config; ``versus_snr_db`` names it). Columns:
    ``estimate, se, ci_low, ci_high`` (``estimate +- z se``, normal, since R is large).
    """
    reference = reference or config.estimate.reference
    snrs, cols = config.sweep.snr_db, np.asarray(config.sweep.columns, dtype=float)
    R = config.sweep.realisations
    z = _st.norm.ppf(0.5 + LEVEL / 2)
    weights = {"average": np.full(cols.size, 1.0 / cols.size)}
    if cols.size >= 2:
        weights["slope"] = (cols - cols.mean()) / ((cols - cols.mean()) ** 2).sum()
    rows = []
    for m, r in _pairs(config, reference):
        infl = _influences(config, result, m, r)
        for stat in DIFF_STATS:
            value, psi, _ = infl[stat]  # (snr, columns, mode), (snr, columns, R, mode)
            combos = {}
            for name, w in weights.items():
                combos[name] = (np.einsum("c,scm->sm", w, value), np.einsum("c,scrm->srm", w, psi))
            avg_v, avg_psi = combos["average"]
            for si, snr in enumerate(snrs):
                for mode in range(value.shape[-1]):
                    cands = [(k, combos[k][0][si, mode], combos[k][1][si, :, mode], np.nan)
                             for k in combos]
                    if si > 0:
                        cands.append(("average_minus_headline", avg_v[si, mode] - avg_v[0, mode],
                                      avg_psi[si, :, mode] - avg_psi[0, :, mode], snrs[0]))
                    for name, est, psi_k, versus in cands:
                        se = np.sqrt((psi_k**2).sum() / (R * (R - 1))) if R >= 2 else np.nan
                        rows.append({
                            "snr_db": snr, "mode": mode + 1,
                            "method": config.estimate.methods[m], "reference": reference,
                            "quantity": stat, "statistic": name, "versus_snr_db": versus,
                            "estimate": est, "se": se,
                            "ci_low": est - z * se, "ci_high": est + z * se,
                        })
    return pd.DataFrame(rows)
