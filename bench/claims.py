"""The Note's claims C1–C5, judged on a run's tables with the intervals that decide them.

See docs/science.md, "The Note's claims".

The claims compare a pair of methods, taken from the run (:func:`pair`): ERA with MSTD on
impulse responses (the Note's), NExT-ERA with NExT-MSTD on the correlation functions of ambient
records (the same two algorithms on the correlation sequence, :mod:`bench.kernels.ambient`).
Below, "ERA" and "MSTD" stand for the pair's method and reference. On a correlation sequence of
``L`` lags (``[estimate] lags``, by default ``2 c + 1`` at each column count) the Hankel matrix is
built from ``L`` samples, so C2's centre is ``c = L / 2``; with the default lags every column
count lies just below it (``H1`` has ``c + 1`` rows and ``c`` columns, as an impulse record's at
``c = N / 2 - 1/2``), and C2's first part is judged at every column count.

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
  with simultaneous intervals on ``|diff|`` and the RMS errors (ERA's and MSTD's own, from
  ``summary.csv``, whatever other methods the run holds). Holds when every upper bound of the
  ratio is below ``ratio``; fails when some lower bound is above it.

A part whose interval is not available (fewer than 2 paired realisations at some column
count) is undecided.

A part that the run cannot test is *n/a*, and its row's ``statistic`` says why (a slope needs
at least 2 column counts, C2's first part a column count below the centre, C3 the 5 dB row and
a headline SNR other than 5 dB).

A claim fails when any part fails for any mode; otherwise it holds when all its parts hold for
every mode; it is n/a when no part could be tested, and undecided otherwise, including when
some part could not be tested (a claim is never reported to hold on a part that was not
tested). C1, C2 and C4 are judged at every SNR of the run, and their verdict
(:func:`verdicts`) is the headline SNR's (the first of the config, the Note's figure); C3
compares 5 dB with the headline.

C5 ("MSTD is asymptotically unbiased, whereas the ERA is still asymptotically biased") is the
claim about record length: it is judged on a study whose one swept field is ``samples``, from
the two largest record lengths ``N1 < N2``, per SNR, mode and column sequence (a column
fraction ``c = round(f N)``, or a fixed column count), with ``b_era``, ``b_mstd`` the
mean-damping biases (``summary.csv``) and ``D = b_era - b_mstd`` the paired difference
(``differences.csv``). Every interval below is a box of simultaneous intervals, two at a time
(Bonferroni, ``t(1 - 0.025 / 2, n - 1)``), so it holds whatever the correlation between record
lengths (the tables do not hold it; a shorter record's noise is a prefix of a longer one's):

* "MSTD's bias tends to 0": the log-log slope ``ln(|b_mstd(N2)| / |b_mstd(N1)|) / ln(N2 /
  N1)``; holds when its interval lies below ``SLOPE`` (-1/2), fails when above.
* "ERA - MSTD does not vanish" (ERA's bias does not tend to 0 with MSTD's): the same slope of
  ``D``; holds when its interval lies above ``SLOPE``, fails when below. Given the first part,
  ERA's limiting bias is ``D``'s; if ``D`` vanishes, the two limits are the same.
* "MSTD's bias is below half ERA's": ``|b_mstd| / |b_era| = |1 - D / b_era|`` at
  ``N2`` (through the paired ``D``, whose error is far smaller than either bias's); holds when
  its interval lies below ``SHARE`` (1/2), fails when above.

A slope of -1/2 is half-way, on log axes, between a bias that levels off (slope 0) and the
``O(1/N)`` bias of a consistent estimator (slope -1). On a study that does not sweep
``samples``, or sweeps another field too, C5 is n/a and C1–C4 are judged (or n/a on a swept
study) as before.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy.special import stdtrit

from .stats import LEVEL

#: C5's threshold on a log-log slope against the record length (see the module docstring).
SLOPE = -0.5
#: C5's threshold on ``|b_mstd| / |b_era|`` at the largest record length.
SHARE = 0.5

HOLDS, FAILS, UNDECIDED, NOT_APPLICABLE = "holds", "fails", "undecided", "n/a"
CLAIM_TEXT = {
    "C1": "ERA - MSTD mean damping is positive for every c and falls as c grows",
    "C2": "ERA - MSTD RMS damping error is positive for c below the centre and shrinks as c grows",
    "C3": "at 5 dB the differences are larger than at the headline SNR, and largest at low c",
    "C4": "the differences are small beside either method's own RMS error",
    "C5": "MSTD's mean-damping bias tends to 0 as N grows, ERA's does not",
}
#: The columns of ``summary.csv`` and ``differences.csv`` the claims use.
COLUMNS = {"summary": ("rms_damping", "se_rms_damping", "bias_damping", "se_mean_damping"),
           "differences": ("diff_mean_damping", "diff_mean_damping_se", "diff_rms_damping",
                           "diff_rms_damping_se")}


#: The pairs (method, reference) the claims compare, by family of records.
PAIRS = {"impulse": ("era", "mstd"), "ambient": ("next-era", "next-mstd")}
#: How the claims' texts name the pairs' methods.
LABELS = {"era": "ERA", "mstd": "MSTD", "next-era": "NExT-ERA", "next-mstd": "NExT-MSTD"}


def pair(methods, reference) -> tuple[str, str] | None:
    """The pair (method, reference) of :data:`PAIRS` whose differences a study has, if any.

    A study has them when it runs both methods of a pair with the pair's reference as its
    ``reference`` (the differences are method - reference).
    """
    for method, ref in PAIRS.values():
        if method in methods and ref in methods and reference == ref:
            return method, ref
    return None


def applies(methods, reference) -> bool:
    """Whether the Note's claims can be judged on a study: it has the differences of a pair."""
    return pair(methods, reference) is not None


def named(text: str, which: tuple[str, str]) -> str:
    """``text`` of the claims (written of ERA and MSTD) for the pair ``which``.

    ``ERA``/``MSTD`` become the pair's labels (:data:`LABELS`) and ``bias_era``/``bias_mstd``
    the pair's names; for the impulse pair the text is unchanged.
    """
    import re

    if tuple(which) == PAIRS["impulse"]:
        return text
    method, ref = which
    text = text.replace("bias_era", f"bias_{method}").replace("bias_mstd", f"bias_{ref}")
    return re.sub(r"\b(ERA|MSTD)\b", lambda m: LABELS.get(method if m[1] == "ERA" else ref,
                                                          m[1]), text)


def claim_text(which: tuple[str, str] = PAIRS["impulse"]) -> dict[str, str]:
    """:data:`CLAIM_TEXT` for the pair ``which`` (:func:`named`)."""
    return {k: named(v, which) for k, v in CLAIM_TEXT.items()}


def combine(verdicts) -> str:
    """The verdict of a claim from those of its parts.

    Fails if any part fails; n/a if no part was testable; holds if every part holds; undecided
    otherwise (some part undecided or not testable).
    """
    verdicts = list(verdicts)
    if FAILS in verdicts:
        return FAILS
    if all(v == NOT_APPLICABLE for v in verdicts):
        return NOT_APPLICABLE
    return HOLDS if all(v == HOLDS for v in verdicts) else UNDECIDED


def _sign_verdict(low: float, high: float, want_positive: bool) -> str:
    if want_positive:
        return HOLDS if low > 0 else FAILS if high < 0 else UNDECIDED
    return HOLDS if high < 0 else FAILS if low > 0 else UNDECIDED


def _simultaneous(n: np.ndarray, m: int) -> np.ndarray:
    # Student's t quantile (scipy.stats.t.ppf is this function, without importing the module)
    return stdtrit(np.maximum(np.asarray(n, float) - 1, 1), 1 - (1 - LEVEL) / (2 * m))


def _row(claim, part, snr, mode, verdict, statistic, estimate, low, high, rule):
    return {"claim": claim, "part": part, "snr_db": snr, "mode": mode, "verdict": verdict,
            "statistic": statistic, "estimate": estimate, "ci_low": low, "ci_high": high,
            "rule": rule}


def _untestable(claim, part, snr, mode, why) -> dict:
    return _row(claim, part, snr, mode, NOT_APPLICABLE, f"not testable: {why}", np.nan, np.nan,
                np.nan, "")


def _every_c_positive(sel: pd.DataFrame, col: str, claim: str, part: str, snr, mode) -> dict:
    k = _simultaneous(sel["paired"].to_numpy(), len(sel))
    lo = sel[col].to_numpy() - k * sel[col + "_se"].to_numpy()
    hi = sel[col].to_numpy() + k * sel[col + "_se"].to_numpy()
    rule = "every simultaneous lower bound > 0"
    if np.isnan(lo).any():
        # NaN where fewer than 2 realisations are paired: that point cannot be bounded
        i = int(np.flatnonzero(np.isnan(lo))[0])
        return _row(claim, part, snr, mode, UNDECIDED,
                    f"{col} at c={int(sel['columns'].iloc[i])}: no interval "
                    f"({int(sel['paired'].iloc[i])} paired)", float(sel[col].iloc[i]), np.nan,
                    np.nan, rule)
    verdict = HOLDS if (lo > 0).all() else FAILS if (hi < 0).any() else UNDECIDED
    worst = int(np.argmin(lo))
    counts = f"{len(sel)} column count{'s' if len(sel) > 1 else ''}"
    return _row(claim, part, snr, mode, verdict,
                f"{col} at c={int(sel['columns'].iloc[worst])} (lowest simultaneous bound, "
                f"{counts})", float(sel[col].iloc[worst]), float(lo[worst]), float(hi[worst]),
                rule)


def _trend(trends, quantity, statistic, snr, mode, claim, part, want_positive, rule, missing):
    """A sign test on one trends.csv row; ``missing`` says why the part is untestable without it."""
    sel = trends[(trends.quantity == quantity) & (trends.statistic == statistic)
                 & (trends.snr_db == snr) & (trends["mode"] == mode)]
    if sel.empty:
        return _untestable(claim, part, snr, mode, missing)
    r = sel.iloc[0]
    return _row(claim, part, snr, mode, _sign_verdict(r.ci_low, r.ci_high, want_positive),
                f"{statistic} of {quantity}", float(r.estimate), float(r.ci_low),
                float(r.ci_high), rule)


def _slope_missing(n_columns: int) -> str:
    return ("needs at least 2 column counts" if n_columns < 2
            else "no slope in trends.csv")


def _c4(diff_sel, summ, snr, mode, ratio, which) -> list[dict]:
    rows = []
    m = len(diff_sel)
    for col in ("diff_mean_damping", "diff_rms_damping"):
        k = _simultaneous(diff_sel["paired"].to_numpy(), m)
        d, se = diff_sel[col].to_numpy(), diff_sel[col + "_se"].to_numpy()
        lo, hi = d - k * se, d + k * se
        abs_hi = np.maximum(np.abs(lo), np.abs(hi))
        abs_lo = np.where((lo > 0) | (hi < 0), np.minimum(np.abs(lo), np.abs(hi)), 0.0)
        # the pair's own RMS errors only, whatever other methods the run holds
        s = summ[(summ.snr_db == snr) & (summ["mode"] == mode) & summ.method.isin(which)]
        cols = diff_sel["columns"].to_numpy()
        wide = s.set_index(["columns", "method"])[["rms_damping", "se_rms_damping"]].unstack()
        both = list(which)  # a method missing from the summary gives NaN: undecided
        rms = wide["rms_damping"].reindex(index=cols, columns=both).to_numpy()
        se_rms = wide["se_rms_damping"].reindex(index=cols, columns=both).to_numpy()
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
             samples: int, ratio: float = 0.5, which: tuple[str, str] = PAIRS["impulse"],
             centre=None) -> pd.DataFrame:
    """Judge C1–C4 on a run's tables (ERA minus MSTD); one row per claim part, SNR and mode.

    Parameters
    ----------
    summary, differences, trends : DataFrame
        ``summary.csv``, ``differences.csv`` and ``trends.csv`` of a run.
    samples : int
        Record length N; the centre of C2 is ``c = N / 2`` (square H1) unless ``centre``.
    ratio : float
        C4's threshold on ``|difference| / min RMS error``.
    which : (str, str)
        The pair (method, reference) compared (:data:`PAIRS`); default ERA and MSTD.
    centre : callable, optional
        C2's centre at a column count, ``centre(c)`` (the lag count over 2 on correlation
        functions: module docstring); default ``N / 2``.

    Returns
    -------
    DataFrame
        Columns ``claim, part, snr_db, mode, verdict, statistic, estimate, ci_low, ci_high,
        rule``.
    """
    method, ref = which
    diffs = differences[(differences.method == method) & (differences.reference == ref)]
    tr = trends[(trends.method == method) & (trends.reference == ref)]
    snrs = list(dict.fromkeys(diffs.snr_db))
    headline = snrs[0] if snrs else None
    rows: list[dict] = []
    if centre is None:
        def centre(_c, half=samples / 2):
            return half
    for snr in snrs:
        for mode in sorted(diffs["mode"].unique()):
            sel = diffs[(diffs.snr_db == snr) & (diffs["mode"] == mode)].sort_values("columns")
            slope_missing = _slope_missing(len(sel))
            rows.append(_every_c_positive(sel, "diff_mean_damping", "C1", "positive for every c",
                                          snr, mode))
            rows.append(_trend(tr, "diff_mean_damping", "slope", snr, mode, "C1",
                               "falls as c grows", False, "slope interval below 0",
                               slope_missing))
            below = sel[sel["columns"] < sel["columns"].map(centre)]
            if below.empty:
                at = centre(int(sel["columns"].iloc[0])) if len(sel) else centre(0)
                rows.append(_untestable("C2", "positive for c < centre", snr, mode,
                                        f"no column count below the centre c = {at:g}"))
            else:
                rows.append(_every_c_positive(below, "diff_rms_damping", "C2",
                                              "positive for c < centre", snr, mode))
            rows.append(_trend(tr, "diff_rms_damping", "slope", snr, mode, "C2",
                               "shrinks as c grows", False, "slope interval below 0",
                               slope_missing))
            rows.extend(_c4(sel, summary, snr, mode, ratio, which))
    if 5.0 in snrs and headline != 5.0:
        n5 = len(diffs[diffs.snr_db == 5.0].drop_duplicates("columns"))
        for mode in sorted(diffs["mode"].unique()):
            for q in ("diff_mean_damping", "diff_rms_damping"):
                rows.append(_trend(tr, q, "average_minus_headline", 5.0, mode, "C3",
                                   f"{q}: larger at 5 dB than at {headline:g} dB", True,
                                   "interval of the average over c, 5 dB minus headline, above 0",
                                   "no average_minus_headline in trends.csv"))
                rows.append(_trend(tr, q, "slope", 5.0, mode, "C3",
                                   f"{q}: largest at low c (5 dB)", False,
                                   "slope interval at 5 dB below 0", _slope_missing(n5)))
    else:
        rows.append(_untestable("C3", "needs 5 dB and another headline SNR", np.nan, 0,
                                "needs a 5 dB row and a headline SNR other than 5 dB"))
    return pd.DataFrame(rows)


def _reason(parts: pd.DataFrame, verdict: str) -> str:
    """Why a claim is undecided or n/a: its first untestable part, else its first undecided one."""
    if verdict not in (UNDECIDED, NOT_APPLICABLE):
        return ""
    todo = pd.concat([parts[parts.verdict == NOT_APPLICABLE], parts[parts.verdict == UNDECIDED]])
    if todo.empty:
        return "no part judged"
    r = todo.iloc[0]
    if not r["mode"]:
        where = ""  # a claim-wide row
    elif f"{r.snr_db:g} dB" in r.part:
        where = f" (mode {r['mode']})"
    else:
        where = f" ({r.snr_db:g} dB, mode {r['mode']})"
    text = f"{r.part}{where}: {r.statistic}"
    if r.verdict == UNDECIDED:
        if np.isnan(r.ci_low) or np.isnan(r.ci_high):
            if "no interval" not in r.statistic:
                text += " has no interval (fewer than 2 paired realisations at some c)"
        else:
            text += f" in [{r.ci_low:.3g}, {r.ci_high:.3g}] (needs {r.rule})"
    more = len(todo) - 1
    return text + (f"; {more} more part{'s' if more > 1 else ''} not decided" if more else "")


def not_applicable(why: str, claims=("C1", "C2", "C3", "C4")) -> pd.DataFrame:
    """Claim rows for a study on which ``claims`` cannot be judged at all.

    C1–C4 are about one scenario, the Note's: a study that sweeps the signal, the noise or the
    order has no single set of curves to judge; each claim is then ``n/a``, saying why.
    """
    return pd.DataFrame([_untestable(claim, "the whole claim", np.nan, 0, why)
                         for claim in claims])


def _interval(value: float, se: float, k: float) -> tuple[float, float]:
    """``value +- k se``, NaN where ``se`` is (fewer than 2 realisations)."""
    return value - k * se, value + k * se


def _magnitude(lo: float, hi: float) -> tuple[float, float]:
    """The interval of ``|x|`` for ``x`` in ``[lo, hi]``."""
    if lo > 0:
        return lo, hi
    if hi < 0:
        return -hi, -lo
    return 0.0, max(-lo, hi)


def _needed(n: float, estimate: float, low: float, high: float, threshold: float) -> str:
    """How many realisations would clear ``threshold`` if the estimate held (intervals ~ 1/sqrt n)."""
    half = max(estimate - low, high - estimate)
    gap = abs(estimate - threshold)
    if not (np.isfinite(half) and np.isfinite(gap)) or gap == 0:
        return ""
    return f"; about {n * (half / gap) ** 2:,.0f} realisations would decide it"


def _c5_verdict(low, high, threshold, below: bool) -> str:
    if np.isnan(low) or np.isnan(high):
        return UNDECIDED
    if below:
        return HOLDS if high < threshold else FAILS if low > threshold else UNDECIDED
    return HOLDS if low > threshold else FAILS if high < threshold else UNDECIDED


def _slope(q, lengths, n, name, part, key, below, rule) -> dict:
    """C5's log-log slope of ``|q|`` from the smaller record length to the larger one.

    ``q`` is ((value, se), (value, se)) at ``lengths`` (N1, N2); ``n`` the realisations behind
    the smaller of the two intervals' counts.
    """
    (v1, s1), (v2, s2) = q
    n1, n2 = lengths
    k = _simultaneous(np.array(n), 2)
    a1 = _magnitude(*_interval(v1, s1, k))
    a2 = _magnitude(*_interval(v2, s2, k))
    span = np.log(n2 / n1)
    with np.errstate(divide="ignore", invalid="ignore"):
        est = float(np.log(abs(v2) / abs(v1)) / span)
        low = float((np.log(a2[0]) - np.log(a1[1])) / span)
        high = float((np.log(a2[1]) - np.log(a1[0])) / span)
    verdict = _c5_verdict(low, high, SLOPE, below)
    statistic = f"log-log slope of |{name}| from N={n1} to N={n2}"
    if np.isnan(low) or np.isnan(high):
        statistic += " (no interval: fewer than 2 realisations)"
    elif verdict == UNDECIDED:
        unclear = [f"N={length}" for length, a in ((n1, a1), (n2, a2)) if a[0] == 0]
        if unclear:
            statistic += f" ({name} at {' and '.join(unclear)} is not clear of 0)"
        statistic += _needed(n, est, low, high, SLOPE)
    snr, mode = key
    return _row("C5", part, snr, mode, verdict, statistic, est, low, high, rule)


def _share(d, b_era, n, length, part, key) -> dict:
    """C5's ``|b_mstd| / |b_era| = |1 - D / b_era|`` at record length ``length``."""
    k = _simultaneous(np.array(n), 2)
    d_lo, d_hi = _interval(*d, k)
    b_lo, b_hi = _interval(*b_era, k)
    rule = f"interval below {SHARE:g}"
    statistic = f"|bias_mstd| / |bias_era| = |1 - diff_mean_damping / bias_era| at N={length}"
    snr, mode = key
    if np.isnan([d_lo, d_hi, b_lo, b_hi]).any():
        return _row("C5", part, snr, mode, UNDECIDED, statistic + " (no interval: fewer than 2 "
                    "realisations)", np.nan, np.nan, np.nan, rule)
    est = float(abs(1.0 - d[0] / b_era[0])) if b_era[0] else np.inf
    if b_lo <= 0 <= b_hi:  # ERA's bias is not clear of 0: the ratio is unbounded
        low, high = 0.0, np.inf
        statistic += f" (bias_era {b_era[0]:.3g} is not clear of 0)"
    else:
        corners = [x / y for x in (d_lo, d_hi) for y in (b_lo, b_hi)]
        r_lo, r_hi = 1.0 - max(corners), 1.0 - min(corners)  # the interval of 1 - D / b_era
        low, high = _magnitude(r_lo, r_hi)
    verdict = _c5_verdict(low, high, SHARE, True)
    if verdict == UNDECIDED and np.isfinite(high):
        statistic += _needed(n, est, low, high, SHARE)
    return _row("C5", part, snr, mode, verdict, statistic, est, float(low), float(high), rule)


def asymptotic(summary: pd.DataFrame, differences: pd.DataFrame,
               which: tuple[str, str] = PAIRS["impulse"]) -> pd.DataFrame:
    """Judge C5 on the tables of a study that sweeps ``samples`` (and nothing else).

    Parameters
    ----------
    summary, differences : DataFrame
        ``summary.csv`` and ``differences.csv`` of the run, with their ``samples`` key column
        (and ``column_fraction`` where the column counts are fractions of ``N``).
    which : (str, str)
        The pair (method, reference) compared (:data:`PAIRS`); its names replace ERA's and
        MSTD's in the parts and statistics (:func:`named`).

    Returns
    -------
    DataFrame
        The rows of :func:`evaluate`'s table for C5: three parts per SNR, column sequence and
        mode, judged from the two largest record lengths (module docstring); one n/a row when
        the study has fewer than 2 record lengths.
    """
    method, ref = which
    diffs = differences[(differences.method == method) & (differences.reference == ref)]
    lengths = sorted(int(n) for n in diffs["samples"].unique())
    if len(lengths) < 2:
        return not_applicable(f"needs at least 2 record lengths; the study has {len(lengths)}",
                              ("C5",))
    n1, n2 = lengths[-2:]
    by = "column_fraction" if "column_fraction" in diffs else "columns"
    rows = []
    for snr in dict.fromkeys(diffs.snr_db):
        for seq in sorted(diffs.loc[diffs.snr_db == snr, by].unique()):
            label = f"c = {seq:g} N" if by == "column_fraction" else f"c = {int(seq)}"
            for mode in sorted(diffs["mode"].unique()):
                def at(frame, n, method=None, snr=snr, seq=seq, mode=mode):
                    sel = frame[(frame.snr_db == snr) & (frame[by] == seq)
                                & (frame["mode"] == mode) & (frame["samples"] == n)]
                    return sel[sel.method == method] if method else sel
                d = [at(diffs, n) for n in (n1, n2)]
                m = [at(summary, n, ref) for n in (n1, n2)]
                e = at(summary, n2, method)
                if any(t.empty for t in (*d, *m, e)):
                    rows.append(_untestable("C5", f"the whole claim ({label})", snr, mode,
                                            f"no rows at N={n1} and N={n2}"))
                    continue
                d, m, e = [t.iloc[0] for t in d], [t.iloc[0] for t in m], e.iloc[0]
                paired = min(int(t.paired) for t in d)
                ok = [int(t.realisations - t.failures) for t in m]
                key = (snr, mode)
                rows.append(_slope([(t.bias_damping, t.se_mean_damping) for t in m], (n1, n2),
                                   min(ok), "bias_mstd", f"MSTD's bias tends to 0 ({label})",
                                   key, True, f"slope interval below {SLOPE:g}"))
                rows.append(_slope([(t.diff_mean_damping, t.diff_mean_damping_se) for t in d],
                                   (n1, n2), paired, "diff_mean_damping",
                                   f"ERA - MSTD does not vanish ({label})", key,
                                   False, f"slope interval above {SLOPE:g}"))
                n_e = int(e.realisations - e.failures)
                rows.append(_share((d[1].diff_mean_damping, d[1].diff_mean_damping_se),
                                   (e.bias_damping, e.se_mean_damping), min(paired, n_e), n2,
                                   f"MSTD's bias is below half ERA's ({label})", key))
    out = pd.DataFrame(rows)
    if not out.empty:
        for col in ("part", "statistic"):
            out[col] = out[col].map(lambda s: named(s, which))
    return out


def judge(config: dict, summary: pd.DataFrame, differences: pd.DataFrame,
          trends: pd.DataFrame, ratio: float = 0.5) -> pd.DataFrame:
    """Every claim, C1–C5, on a run's tables: what the study can test is judged, the rest n/a.

    Parameters
    ----------
    config : dict
        The run's resolved config (``manifest.json``'s ``config``, or ``Config.to_dict()``).
    summary, differences, trends : DataFrame
        The run's tables.
    ratio : float
        C4's threshold.

    Returns
    -------
    DataFrame
        The rows of ``claims.csv`` (:func:`evaluate`'s columns). A plain study has C1–C4
        judged and C5 n/a; a study that sweeps ``samples`` alone has C5 judged and C1–C4 n/a;
        any other swept study has every claim n/a. The pair compared is the run's
        (:func:`pair` of its methods and reference; ERA and MSTD where it has none).
    """
    est = config.get("estimate") or {}
    which = pair(est.get("methods", ()), est.get("reference")) or PAIRS["impulse"]
    centre = None
    if (config.get("signal") or {}).get("excitation") == "ambient":
        lags = est.get("lags")

        def centre(c, lags=lags):  # the correlation sequence's L samples (module docstring)
            return (2 * c + 1 if lags is None else lags) / 2
    swept = list((config.get("sweep") or {}).get("axes") or {})
    if not swept:
        return pd.concat([evaluate(summary, differences, trends, config["signal"]["samples"],
                                   ratio=ratio, which=which, centre=centre),
                          not_applicable("needs a study that sweeps samples (the record "
                                         "length), everything else held", ("C5",))],
                         ignore_index=True)
    one = not_applicable(f"the study sweeps {', '.join(swept)}; C1-C4 are about one "
                         "scenario, so judge a point by running it as a study of its own")
    if swept == ["samples"]:
        return pd.concat([one, asymptotic(summary, differences, which)], ignore_index=True)
    return pd.concat([one, not_applicable(
        f"the study sweeps {', '.join(swept)}; C5 compares record lengths with everything "
        "else held, so sweep samples alone", ("C5",))], ignore_index=True)


def verdicts(claims: pd.DataFrame, headline: float | None,
             which: tuple[str, str] = PAIRS["impulse"]) -> pd.DataFrame:
    """One line per claim in ``claims``: the verdict at the headline SNR (C3: 5 dB versus it).

    Columns ``claim, verdict, text, reason``; ``text`` is the claim's statement for the pair
    ``which`` (:func:`claim_text`); ``reason`` says, for an undecided or n/a claim, which part
    could not be tested or which interval is not clear of its threshold (and how many more
    parts are not decided), and is empty otherwise.
    """
    out = []
    texts = claim_text(which)
    for claim in CLAIM_TEXT:
        sel = claims[claims.claim == claim]
        if sel.empty:  # a table of C1-C4 only (``evaluate``)
            continue
        if claim != "C3" and headline is not None:  # parts of no one SNR apply at every SNR
            sel = sel[(sel.snr_db == headline) | sel.snr_db.isna()]
        verdict = combine(sel.verdict)
        out.append({"claim": claim, "verdict": verdict, "text": texts[claim],
                    "reason": _reason(sel, verdict)})
    return pd.DataFrame(out)


def report(verdicts: pd.DataFrame, parts: pd.DataFrame) -> list[str]:
    """The text ``mstd-bench verify`` prints: one line per claim, then one per part.

    Parameters
    ----------
    verdicts : DataFrame
        :func:`verdicts` of the claims.
    parts : DataFrame
        The judged parts (``claims.csv``).

    Returns
    -------
    list of str
        The lines, without line ends.
    """
    lines = [f"{'claim':6} {'verdict':10} statement"]
    for r in verdicts.itertuples():
        lines.append(f"{r.claim:6} {r.verdict:10} {r.text}")
        if isinstance(r.reason, str) and r.reason:
            lines.append(f"{'':17} why: {r.reason}")
    lines.append("")
    lines.append(f"{'claim':5} {'SNR':>5} {'mode':>4} {'verdict':10} {'estimate':>11} "
                 f"{f'{100 * LEVEL:g}% interval':>25}  part / statistic")
    for r in parts.itertuples():
        snr = "" if r.snr_db != r.snr_db else f"{r.snr_db:g}"
        lines.append(f"{r.claim:5} {snr:>5} {r.mode:>4} {r.verdict:10} {r.estimate:11.3e} "
                     f"[{r.ci_low:11.3e}, {r.ci_high:11.3e}]  {r.part}; {r.statistic}")
    return lines
