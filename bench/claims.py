"""The Note's claims C1–C4 (spec §8), judged on a run's tables with the intervals that decide them.

Every part of a claim is judged *holds*, *fails* or *undecided* from 95 % intervals:

* "positive for every c" (C1, and C2 for c below the centre ``c < N / 2``): simultaneous
  intervals over the column counts judged (Bonferroni: ``diff +- t(1 - 0.025 / m, n - 1) se``
  for ``m`` column counts). Holds when every lower bound is above 0; fails when some upper
  bound is below 0; undecided otherwise.
* "falls / shrinks as c grows" (C1, C2) and "largest at low c" (C3): the least-squares slope of
  the difference against c (``trends.csv``, statistic ``slope``). Holds when the interval lies
  below 0; fails when it lies above 0.
* "larger at 5 dB than at the headline SNR" (C3): the average over c of the difference at
  5 dB minus that at the headline SNR (``average_minus_headline``); holds when the interval lies
  above 0, fails when below.
* "small beside either method's own RMS error" (C4): at every c, ``|diff| / min(RMS_era,
  RMS_mstd)`` against ``ratio`` (default 0.5) for the mean and the RMS damping differences,
  with simultaneous intervals on ``|diff|`` and the RMS errors. Holds when every upper bound
  of the ratio is below ``ratio``; fails when some lower bound is above it.

A claim holds when all its parts hold for every mode; fails when any part fails for any mode;
otherwise it is undecided. C1, C2 and C4 are judged at every SNR of the run (the Note's figure
is the headline SNR, the first of the config); C3 compares 5 dB with the headline.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy import stats as _st

HOLDS, FAILS, UNDECIDED, NOT_APPLICABLE = "holds", "fails", "undecided", "n/a"
LEVEL = 0.95
CLAIM_TEXT = {
    "C1": "ERA - MSTD mean damping is positive for every c and falls as c grows",
    "C2": "ERA - MSTD RMS damping error is positive for c below the centre and shrinks as c grows",
    "C3": "at 5 dB the differences are larger than at the headline SNR, and largest at low c",
    "C4": "the differences are small beside either method's own RMS error",
}


def applies(methods, reference) -> bool:
    """Whether the Note's claims can be judged on a study: it has ERA - MSTD differences."""
    return "era" in methods and "mstd" in methods and reference == "mstd"


def combine(verdicts) -> str:
    """Fails if any part fails, holds if all hold, undecided otherwise."""
    verdicts = [v for v in verdicts if v != NOT_APPLICABLE]
    if not verdicts:
        return NOT_APPLICABLE
    if FAILS in verdicts:
        return FAILS
    return HOLDS if all(v == HOLDS for v in verdicts) else UNDECIDED


def _sign_verdict(low: float, high: float, want_positive: bool) -> str:
    if want_positive:
        return HOLDS if low > 0 else FAILS if high < 0 else UNDECIDED
    return HOLDS if high < 0 else FAILS if low > 0 else UNDECIDED


def _simultaneous(n: np.ndarray, m: int) -> np.ndarray:
    return _st.t.ppf(1 - (1 - LEVEL) / (2 * m), np.maximum(np.asarray(n, float) - 1, 1))


def _row(claim, part, snr, mode, verdict, statistic, estimate, low, high, rule):
    return {"claim": claim, "part": part, "snr_db": snr, "mode": mode, "verdict": verdict,
            "statistic": statistic, "estimate": estimate, "ci_low": low, "ci_high": high,
            "rule": rule}


def _every_c_positive(sel: pd.DataFrame, col: str, claim: str, part: str, snr, mode) -> dict:
    k = _simultaneous(sel["paired"].to_numpy(), len(sel))
    lo = sel[col].to_numpy() - k * sel[col + "_se"].to_numpy()
    hi = sel[col].to_numpy() + k * sel[col + "_se"].to_numpy()
    if np.isnan(lo).any():
        verdict = UNDECIDED
    else:
        verdict = HOLDS if (lo > 0).all() else FAILS if (hi < 0).any() else UNDECIDED
    worst = int(np.nanargmin(lo)) if not np.isnan(lo).all() else 0
    return _row(claim, part, snr, mode, verdict,
                f"{col} at c={int(sel['columns'].iloc[worst])} (lowest simultaneous bound, "
                f"{len(sel)} column counts)", float(sel[col].iloc[worst]), float(lo[worst]),
                float(hi[worst]), "every simultaneous lower bound > 0")


def _trend(trends, quantity, statistic, snr, mode, claim, part, want_positive, rule):
    sel = trends[(trends.quantity == quantity) & (trends.statistic == statistic)
                 & (trends.snr_db == snr) & (trends["mode"] == mode)]
    if sel.empty:
        return _row(claim, part, snr, mode, NOT_APPLICABLE, f"{statistic} of {quantity}",
                    np.nan, np.nan, np.nan, rule)
    r = sel.iloc[0]
    return _row(claim, part, snr, mode, _sign_verdict(r.ci_low, r.ci_high, want_positive),
                f"{statistic} of {quantity}", float(r.estimate), float(r.ci_low),
                float(r.ci_high), rule)


def _c4(diff_sel, summ, snr, mode, ratio) -> list[dict]:
    rows = []
    m = len(diff_sel)
    for col in ("diff_mean_damping", "diff_rms_damping"):
        k = _simultaneous(diff_sel["paired"].to_numpy(), m)
        d, se = diff_sel[col].to_numpy(), diff_sel[col + "_se"].to_numpy()
        lo, hi = d - k * se, d + k * se
        abs_hi = np.maximum(np.abs(lo), np.abs(hi))
        abs_lo = np.where((lo > 0) | (hi < 0), np.minimum(np.abs(lo), np.abs(hi)), 0.0)
        s = summ[(summ.snr_db == snr) & (summ["mode"] == mode)]
        cols = diff_sel["columns"].to_numpy()
        wide = s.set_index(["columns", "method"])[["rms_damping", "se_rms_damping"]].unstack()
        rms = wide["rms_damping"].reindex(cols).to_numpy()
        se_rms = wide["se_rms_damping"].reindex(cols).to_numpy()
        kk = k[:, None]
        den_lo = np.min(rms - kk * se_rms, axis=1)
        den_hi = np.min(rms + kk * se_rms, axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            r_hi = np.where(den_lo > 0, abs_hi / den_lo, np.inf)
            r_lo = abs_lo / den_hi
            r_est = np.abs(d) / np.min(rms, axis=1)
        verdict = HOLDS if (r_hi < ratio).all() else FAILS if (r_lo > ratio).any() else UNDECIDED
        worst = int(np.nanargmax(r_est)) if not np.isnan(r_est).all() else 0
        rows.append(_row("C4", f"|{col}| / min RMS < {ratio:g}", snr, mode, verdict,
                         f"ratio at c={int(cols[worst])} (largest)", float(r_est[worst]),
                         float(r_lo[worst]), float(r_hi[worst]),
                         f"every simultaneous upper bound of the ratio < {ratio:g}"))
    return rows


def evaluate(summary: pd.DataFrame, differences: pd.DataFrame, trends: pd.DataFrame,
             samples: int, ratio: float = 0.5) -> pd.DataFrame:
    """Judge C1–C4 on a run's tables (ERA minus MSTD); one row per claim part, SNR and mode.

    Parameters
    ----------
    summary, differences, trends : DataFrame
        ``summary.csv``, ``differences.csv`` and ``trends.csv`` of a run.
    samples : int
        Record length N; the centre of C2 is ``c = N / 2`` (square H1).
    ratio : float
        C4's threshold on ``|difference| / min RMS error``.

    Returns
    -------
    DataFrame
        Columns ``claim, part, snr_db, mode, verdict, statistic, estimate, ci_low, ci_high,
        rule``.
    """
    diffs = differences[(differences.method == "era") & (differences.reference == "mstd")]
    tr = trends[(trends.method == "era") & (trends.reference == "mstd")]
    snrs = list(dict.fromkeys(diffs.snr_db))
    headline = snrs[0] if snrs else None
    rows: list[dict] = []
    centre = samples / 2
    for snr in snrs:
        for mode in sorted(diffs["mode"].unique()):
            sel = diffs[(diffs.snr_db == snr) & (diffs["mode"] == mode)].sort_values("columns")
            rows.append(_every_c_positive(sel, "diff_mean_damping", "C1", "positive for every c",
                                          snr, mode))
            rows.append(_trend(tr, "diff_mean_damping", "slope", snr, mode, "C1",
                               "falls as c grows", False, "slope interval below 0"))
            below = sel[sel["columns"] < centre]
            if below.empty:
                rows.append(_row("C2", "positive for c < centre", snr, mode, NOT_APPLICABLE,
                                 "no column count below the centre", np.nan, np.nan, np.nan, ""))
            else:
                rows.append(_every_c_positive(below, "diff_rms_damping", "C2",
                                              "positive for c < centre", snr, mode))
            rows.append(_trend(tr, "diff_rms_damping", "slope", snr, mode, "C2",
                               "shrinks as c grows", False, "slope interval below 0"))
            rows.extend(_c4(sel, summary, snr, mode, ratio))
    if 5.0 in snrs and headline != 5.0:
        for mode in sorted(diffs["mode"].unique()):
            for q in ("diff_mean_damping", "diff_rms_damping"):
                rows.append(_trend(tr, q, "average_minus_headline", 5.0, mode, "C3",
                                   f"{q}: larger at 5 dB than at {headline:g} dB", True,
                                   "interval of the average over c, 5 dB minus headline, above 0"))
                rows.append(_trend(tr, q, "slope", 5.0, mode, "C3",
                                   f"{q}: largest at low c (5 dB)", False,
                                   "slope interval at 5 dB below 0"))
    else:
        rows.append(_row("C3", "needs 5 dB and another headline SNR", np.nan, 0, NOT_APPLICABLE,
                         "", np.nan, np.nan, np.nan, ""))
    return pd.DataFrame(rows)


def verdicts(claims: pd.DataFrame, headline: float | None) -> pd.DataFrame:
    """One line per claim: the verdict at the headline SNR (C3: 5 dB versus the headline)."""
    out = []
    for claim in ("C1", "C2", "C3", "C4"):
        sel = claims[claims.claim == claim]
        if claim != "C3" and headline is not None:
            sel = sel[sel.snr_db == headline]
        out.append({"claim": claim, "verdict": combine(sel.verdict), "text": CLAIM_TEXT[claim]})
    return pd.DataFrame(out)
