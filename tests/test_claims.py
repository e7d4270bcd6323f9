"""The claims verdict on constructed tables where a claim holds, fails or cannot be decided."""

import numpy as np
import pandas as pd
import pytest

from bench.claims import (
    FAILS,
    HOLDS,
    NOT_APPLICABLE,
    SHARE,
    SLOPE,
    UNDECIDED,
    asymptotic,
    combine,
    evaluate,
    judge,
    verdicts,
)
from bench.stats import LEVEL

COLS = np.arange(60, 142, 2)


def tables(mean_diff, rms_diff, se=1e-5, snrs=(10.0, 5.0), slope_scale=None, rms=5e-3,
           cols=COLS, others=None):
    """Constructed summary/differences/trends for one mode, every SNR the same curves x factor.

    ``others`` maps further methods of the run to their RMS damping error (summary rows only,
    as a run with more methods than ERA and MSTD would have). A run of one column count has no
    slope rows, as ``trends.csv`` has none then.
    """
    summ, diffs, trends = [], [], []
    methods = {"era": rms, "mstd": rms, **(others or {})}
    for i, snr in enumerate(snrs):
        f = 1.0 + 2.0 * i if snr == 5.0 else 1.0
        md, rd = f * mean_diff(cols), f * rms_diff(cols)
        for method, r in methods.items():
            summ.append(pd.DataFrame({"snr_db": snr, "columns": cols, "method": method, "mode": 1,
                                      "rms_damping": r, "se_rms_damping": r / 10}))
        diffs.append(pd.DataFrame({
            "snr_db": snr, "columns": cols, "mode": 1, "method": "era", "reference": "mstd",
            "paired": 100, "diff_mean_damping": md, "diff_mean_damping_se": se,
            "diff_rms_damping": rd, "diff_rms_damping_se": se}))
        for q, curve in (("diff_mean_damping", md), ("diff_rms_damping", rd)):
            if len(cols) >= 2:
                slope = np.polyfit(cols, curve, 1)[0]
                s_se = slope_scale if slope_scale is not None else 1e-7
                trends.append({"snr_db": snr, "mode": 1, "method": "era", "reference": "mstd",
                               "quantity": q, "statistic": "slope", "estimate": slope,
                               "ci_low": slope - 2 * s_se, "ci_high": slope + 2 * s_se})
            if i > 0:
                base = np.mean(curve) / f
                ex = np.mean(curve) - base
                trends.append({"snr_db": snr, "mode": 1, "method": "era", "reference": "mstd",
                               "quantity": q, "statistic": "average_minus_headline",
                               "estimate": ex, "ci_low": ex - 2 * se, "ci_high": ex + 2 * se})
    trends = pd.DataFrame(trends, columns=["snr_db", "method", "mode", "reference", "quantity",
                                           "statistic", "estimate", "ci_low", "ci_high"])
    return pd.concat(summ), pd.concat(diffs), trends


def decay(c):
    return 1e-3 * np.exp(-(c - 60) / 30.0)


def claim(judged, name, snr=10.0):
    sel = judged[judged.claim == name]
    if name != "C3":
        sel = sel[sel.snr_db == snr]
    return combine(sel.verdict)


def test_all_claims_hold_on_note_like_curves():
    judged = evaluate(*tables(decay, decay), samples=200)
    for name in ("C1", "C2", "C3", "C4"):
        assert claim(judged, name) == HOLDS, judged[judged.claim == name]
    v = verdicts(judged, 10.0)
    assert set(v.verdict) == {HOLDS} and set(v.reason) == {""}


def test_c1_fails_when_the_difference_is_negative_somewhere():
    def dips(c):
        return np.where(c == 120, -1e-3, 1e-3 * np.exp(-(c - 60) / 30.0))

    judged = evaluate(*tables(dips, dips), samples=200)
    assert claim(judged, "C1") == FAILS


def test_c1_undecided_when_intervals_straddle_zero():
    def tiny(c):
        return 1e-6 * (200 - c)  # positive and falling, but within noise of se = 1e-5

    judged = evaluate(*tables(tiny, tiny, slope_scale=1e-4), samples=200)
    assert claim(judged, "C1") == UNDECIDED


def test_c1_fails_when_the_difference_grows():
    def grows(c):
        return 1e-5 * c

    judged = evaluate(*tables(grows, grows), samples=200)
    part = judged[(judged.claim == "C1") & (judged.part == "falls as c grows")
                  & (judged.snr_db == 10.0)]
    assert part.verdict.iloc[0] == FAILS and claim(judged, "C1") == FAILS


def test_c2_only_judges_columns_below_the_centre():
    def mean(c):
        return 1e-3 * np.exp(-(c - 60) / 30.0)

    def rms(c):
        return np.where(c < 100, 5e-4, -5e-4)  # negative beyond the centre: still holds

    judged = evaluate(*tables(mean, rms), samples=200)
    part = judged[(judged.claim == "C2") & (judged.part == "positive for c < centre")]
    assert set(part.verdict) == {HOLDS}


def test_c4_fails_when_differences_rival_the_rms_error():
    def big(c):
        return 4e-3 * np.exp(-(c - 60) / 30.0)  # 0.8 of the RMS error at c = 60

    judged = evaluate(*tables(big, big), samples=200)
    assert claim(judged, "C4") == FAILS


def test_c3_not_applicable_without_5_db():
    judged = evaluate(*tables(decay, decay, snrs=(10.0, 20.0)), samples=200)
    assert claim(judged, "C3") == NOT_APPLICABLE
    row = judged[judged.claim == "C3"].iloc[0]
    assert row.statistic.startswith("not testable: ")
    v = verdicts(judged, 10.0).set_index("claim")
    assert v.verdict["C3"] == NOT_APPLICABLE and "5 dB" in v.reason["C3"]


def test_c4_compares_with_era_and_mstd_rms_only():
    # the run also holds LS (RMS NaN where it failed everywhere) and a method with a tiny RMS
    # error: neither may enter C4's denominator
    plain = evaluate(*tables(decay, decay), samples=200)
    crowded = evaluate(*tables(decay, decay, others={"ls": np.nan, "tls-esprit": 1e-5}),
                       samples=200)
    c4 = crowded[crowded.claim == "C4"]
    pd.testing.assert_frame_equal(c4.reset_index(drop=True),
                                  plain[plain.claim == "C4"].reset_index(drop=True))
    # the largest ratio at 10 dB is |diff| / RMS at c = 60: 1e-3 / 5e-3
    head = c4[c4.snr_db == 10.0]
    assert set(head.verdict) == {HOLDS} and head.estimate.max() == pytest.approx(0.2, rel=1e-12)
    assert verdicts(crowded, 10.0).set_index("claim").verdict["C4"] == HOLDS


def test_one_column_count_cannot_show_a_trend():
    # "falls as c grows" needs a slope: with one column count C1 is not reported to hold
    judged = evaluate(*tables(decay, decay, cols=np.array([60])), samples=200)
    v = verdicts(judged, 10.0).set_index("claim")
    assert v.verdict["C1"] == UNDECIDED
    assert "falls as c grows" in v.reason["C1"] and "2 column counts" in v.reason["C1"]
    part = judged[(judged.claim == "C1") & (judged.part == "falls as c grows")
                  & (judged.snr_db == 10.0)].iloc[0]
    assert part.verdict == NOT_APPLICABLE
    assert part.statistic == "not testable: needs at least 2 column counts"
    first = judged[(judged.claim == "C1") & (judged.part == "positive for every c")]
    assert set(first.verdict) == {HOLDS}
    assert v.verdict["C3"] == UNDECIDED  # its slope at 5 dB is untestable too
    assert v.verdict["C4"] == HOLDS and v.reason["C4"] == ""


def test_c2_without_a_column_count_below_the_centre_is_undecided():
    judged = evaluate(*tables(decay, decay), samples=100)  # centre 50, every c >= 60
    part = judged[(judged.claim == "C2") & (judged.part == "positive for c < centre")]
    assert set(part.verdict) == {NOT_APPLICABLE}
    assert part.statistic.iloc[0].startswith("not testable: no column count below the centre")
    v = verdicts(judged, 10.0).set_index("claim")
    assert v.verdict["C2"] == UNDECIDED and "below the centre" in v.reason["C2"]


def test_reason_names_the_interval_that_straddles_its_threshold():
    def tiny(c):
        return 1e-6 * (200 - c)

    judged = evaluate(*tables(tiny, tiny, slope_scale=1e-4), samples=200)
    v = verdicts(judged, 10.0).set_index("claim")
    assert v.verdict["C1"] == UNDECIDED
    # every c is positive, but the slope's interval straddles 0
    slope = judged[(judged.claim == "C1") & (judged.part == "falls as c grows")
                   & (judged.snr_db == 10.0)].iloc[0]
    assert v.reason["C1"] == (f"falls as c grows (10 dB, mode 1): slope of diff_mean_damping in "
                              f"[{slope.ci_low:.3g}, {slope.ci_high:.3g}] (needs slope interval "
                              f"below 0)")
    assert slope.ci_low < 0 < slope.ci_high
    # C3's two slopes at 5 dB are both undecided: the first is named, the other counted
    assert v.verdict["C3"] == UNDECIDED
    assert v.reason["C3"].startswith("diff_mean_damping: largest at low c (5 dB) (mode 1): slope")
    assert v.reason["C3"].endswith("; 1 more part not decided")


def test_verdicts_are_the_headline_snr_s():
    # a claim failing at 5 dB only does not change the headline verdict (C3 aside)
    summ, diffs, trends = tables(decay, decay)
    diffs = diffs.copy()
    at5 = (diffs.snr_db == 5.0) & (diffs["columns"] == 120)
    diffs.loc[at5, "diff_mean_damping"] = -1e-3
    judged = evaluate(summ, diffs, trends, samples=200)
    assert claim(judged, "C1", snr=5.0) == FAILS
    assert verdicts(judged, 10.0).set_index("claim").verdict["C1"] == HOLDS


@pytest.mark.parametrize(("parts", "expect"), [
    ([HOLDS, HOLDS], HOLDS), ([HOLDS, UNDECIDED], UNDECIDED), ([UNDECIDED, FAILS], FAILS),
    # a part that could not be tested never lets a claim hold, and never hides a failure
    ([HOLDS, NOT_APPLICABLE], UNDECIDED), ([NOT_APPLICABLE, FAILS], FAILS),
    ([NOT_APPLICABLE, NOT_APPLICABLE], NOT_APPLICABLE), ([], NOT_APPLICABLE),
])
def test_combine(parts, expect):
    assert combine(parts) == expect


def test_a_trend_without_interval_is_undecided_and_says_why():
    # trends.csv gives no interval where a column count kept fewer than 2 paired realisations
    summ, diffs, trends = tables(decay, decay)
    trends = trends.copy()
    gone = (trends.snr_db == 10.0) & (trends.quantity == "diff_mean_damping")
    trends.loc[gone, ["ci_low", "ci_high"]] = np.nan
    judged = evaluate(summ, diffs, trends, samples=200)
    part = judged[(judged.claim == "C1") & (judged.part == "falls as c grows")
                  & (judged.snr_db == 10.0)].iloc[0]
    assert part.verdict == UNDECIDED
    v = verdicts(judged, 10.0).set_index("claim")
    assert v.verdict["C1"] == UNDECIDED
    assert v.reason["C1"] == ("falls as c grows (10 dB, mode 1): slope of diff_mean_damping has "
                              "no interval (fewer than 2 paired realisations at some c)")


# ------------------------------------------------------------------ C5: the asymptotic claim

LENGTHS = (400, 800, 1600)


def swept_tables(b_mstd, diff, se=1e-7, d_se=None, lengths=LENGTHS, snrs=(10.0,), n=500,
                 fraction=0.5):
    """summary/differences of a study sweeping samples: per N the MSTD bias ``b_mstd(N)`` and
    the paired ERA - MSTD ``diff(N)`` (ERA's bias their sum), one mode, one column sequence
    (``c = fraction N``, or the fixed count ``fraction`` when it is an int)."""
    summ, diffs = [], []
    for snr in snrs:
        for length in lengths:
            if isinstance(fraction, int):
                key = {"samples": length, "snr_db": snr, "columns": fraction, "mode": 1}
            else:
                key = {"samples": length, "column_fraction": fraction, "snr_db": snr,
                       "columns": round(fraction * length), "mode": 1}
            bm, d = b_mstd(length), diff(length)
            for method, b in (("era", bm + d), ("mstd", bm)):
                summ.append({**key, "method": method, "realisations": n, "failures": 0,
                             "bias_damping": b, "se_mean_damping": se, "rms_damping": 1e-3,
                             "se_rms_damping": 1e-5})
            diffs.append({**key, "method": "era", "reference": "mstd", "paired": n,
                          "diff_mean_damping": d,
                          "diff_mean_damping_se": se / 10 if d_se is None else d_se,
                          "diff_rms_damping": 0.0, "diff_rms_damping_se": 1e-6})
    return pd.DataFrame(summ), pd.DataFrame(diffs)


def c5(judged, snr=10.0):
    sel = judged[(judged.claim == "C5") & (judged.snr_db == snr)]
    return {row.part.split(" (")[0]: row for row in sel.itertuples()}


def power(a, p):
    return lambda n: a * (n / 400) ** p


def test_c5_holds_where_mstd_s_bias_vanishes_and_era_s_does_not():
    # MSTD's bias falls like 1/N, ERA's keeps a constant excess of 1e-3
    judged = asymptotic(*swept_tables(power(1e-3, -1.0), power(1e-3, 0.0)))
    parts = c5(judged)
    assert {p.verdict for p in parts.values()} == {HOLDS}, judged
    # the estimates are the exponents and the share at the largest N, exactly
    assert parts["MSTD's bias tends to 0"].estimate == pytest.approx(-1.0, rel=1e-12)
    assert parts["ERA - MSTD does not vanish"].estimate == pytest.approx(0.0, abs=1e-12)
    assert parts["MSTD's bias is below half ERA's"].estimate == pytest.approx(
        2.5e-4 / 1.25e-3, rel=1e-12)
    assert "N=800 to N=1600" in parts["MSTD's bias tends to 0"].statistic
    assert "c = 0.5 N" in judged.part.iloc[0]
    assert verdicts(judged, 10.0).set_index("claim").verdict["C5"] == HOLDS


def test_c5_slope_interval_is_the_box_of_two_simultaneous_intervals():
    judged = asymptotic(*swept_tables(power(1e-3, -1.0), power(1e-3, 0.0), se=1e-4))
    part = c5(judged)["MSTD's bias tends to 0"]
    from scipy.stats import t

    k = t.ppf(1 - (1 - LEVEL) / 4, 499)  # two intervals at once, Bonferroni
    b1, b2 = 5e-4, 2.5e-4
    low = np.log((b2 - k * 1e-4) / (b1 + k * 1e-4)) / np.log(2)
    high = np.log((b2 + k * 1e-4) / (b1 - k * 1e-4)) / np.log(2)
    assert part.ci_low == pytest.approx(low, rel=1e-10)
    assert part.ci_high == pytest.approx(high, rel=1e-10)
    assert part.verdict == UNDECIDED and part.ci_low < SLOPE < part.ci_high
    assert "realisations would decide it" in part.statistic


def test_c5_fails_where_both_biases_vanish_together():
    # the Note's SNR over a growing record: ERA - MSTD falls like N^-3.5, both biases with it
    judged = asymptotic(*swept_tables(power(1e-4, -1.0), power(3e-5, -3.5)))
    parts = c5(judged)
    assert parts["ERA - MSTD does not vanish"].verdict == FAILS
    assert parts["ERA - MSTD does not vanish"].estimate == pytest.approx(-3.5, rel=1e-12)
    assert parts["MSTD's bias tends to 0"].verdict == HOLDS
    assert verdicts(judged, 10.0).set_index("claim").verdict["C5"] == FAILS


def test_c5_fails_where_neither_estimator_is_consistent():
    # the noise level held: both biases level off at 1.5e-4, ERA's larger by 1 %
    judged = asymptotic(*swept_tables(power(1.5e-4, 0.0), power(2e-6, 0.0), se=5e-6,
                                      d_se=5e-8))
    parts = c5(judged)
    assert parts["MSTD's bias tends to 0"].verdict == FAILS
    assert parts["ERA - MSTD does not vanish"].verdict == HOLDS
    share = parts["MSTD's bias is below half ERA's"]
    assert share.verdict == FAILS and share.ci_low > SHARE
    assert share.estimate == pytest.approx(1.5e-4 / 1.52e-4, rel=1e-12)


def test_c5_is_undecided_where_the_biases_are_within_noise():
    judged = asymptotic(*swept_tables(power(1e-5, 0.0), power(1e-3, 0.0), se=1e-4))
    parts = c5(judged)
    tends = parts["MSTD's bias tends to 0"]
    assert tends.verdict == UNDECIDED and "not clear of 0" in tends.statistic
    assert np.isinf(tends.ci_low) and np.isinf(tends.ci_high)
    assert parts["ERA - MSTD does not vanish"].verdict == HOLDS  # D itself is precise
    v = verdicts(judged, 10.0).set_index("claim")
    assert v.verdict["C5"] == UNDECIDED and v.reason["C5"].startswith("MSTD's bias tends to 0")


def test_c5_share_is_undecided_while_era_s_bias_straddles_zero():
    judged = asymptotic(*swept_tables(power(-1e-3, 0.0), power(1e-3, 0.0), se=1e-4))
    share = c5(judged)["MSTD's bias is below half ERA's"]  # ERA's bias is 0 +- 1e-4
    assert share.verdict == UNDECIDED and "is not clear of 0" in share.statistic
    assert share.ci_low == 0.0 and np.isinf(share.ci_high)


def test_c5_takes_the_two_largest_lengths_in_any_order_and_fixed_columns():
    # the swept values in any order; a fixed column count is its own sequence
    summ, diffs = swept_tables(power(1e-3, -1.0), power(1e-3, 0.0), lengths=(1600, 400, 800),
                               fraction=100)
    judged = asymptotic(summ, diffs)
    assert set(judged.verdict) == {HOLDS}
    assert judged.part.str.endswith("(c = 100)").all()
    assert judged.statistic.iloc[0].startswith("log-log slope of |bias_mstd| from N=800 to N=1600")


def test_c5_without_an_interval_is_undecided():
    summ, diffs = swept_tables(power(1e-3, -1.0), power(1e-3, 0.0))
    summ["se_mean_damping"] = np.nan  # fewer than 2 realisations
    parts = c5(asymptotic(summ, diffs))
    assert parts["MSTD's bias tends to 0"].verdict == UNDECIDED
    assert "no interval" in parts["MSTD's bias tends to 0"].statistic


def test_c5_verdict_is_the_headline_snr_s():
    summ, diffs = swept_tables(power(1e-3, -1.0), power(1e-3, 0.0), snrs=(10.0, 0.0))
    bad = (diffs.snr_db == 0.0)
    diffs.loc[bad, "diff_mean_damping"] *= (diffs.loc[bad, "samples"] / 400.0) ** -3
    judged = asymptotic(summ, diffs)
    assert combine(judged[(judged.claim == "C5") & (judged.snr_db == 0.0)].verdict) == FAILS
    assert verdicts(judged, 10.0).set_index("claim").verdict["C5"] == HOLDS


def test_c5_needs_two_record_lengths():
    judged = asymptotic(*swept_tables(power(1e-3, -1.0), power(1e-3, 0.0), lengths=(400,)))
    assert list(judged.verdict) == [NOT_APPLICABLE]
    assert "at least 2 record lengths" in judged.statistic.iloc[0]


def _config(axes=None):
    doc = {"signal": {"samples": 200}, "sweep": {"snr_db": [10.0]}}
    if axes:
        doc["sweep"]["axes"] = axes
    return doc


def test_judge_c5_on_a_study_that_sweeps_samples_and_c1_c4_elsewhere():
    summ, diffs = swept_tables(power(1e-3, -1.0), power(1e-3, 0.0))
    swept = judge(_config({"samples": list(LENGTHS)}), summ, diffs, pd.DataFrame())
    v = verdicts(swept, 10.0).set_index("claim")
    assert list(v.index) == ["C1", "C2", "C3", "C4", "C5"]
    assert set(v.verdict[["C1", "C2", "C3", "C4"]]) == {NOT_APPLICABLE}
    assert "sweeps samples" in v.reason["C1"] and v.verdict["C5"] == HOLDS
    # a plain study judges C1-C4 and cannot test C5
    plain = judge(_config(), *tables(decay, decay))
    v = verdicts(plain, 10.0).set_index("claim")
    assert set(v.verdict[["C1", "C2", "C3", "C4"]]) == {HOLDS}
    assert v.verdict["C5"] == NOT_APPLICABLE and "sweeps samples" in v.reason["C5"]


def test_c5_is_not_applicable_when_another_field_is_swept_too():
    summ, diffs = swept_tables(power(1e-3, -1.0), power(1e-3, 0.0))
    judged = judge(_config({"samples": list(LENGTHS), "modes.2.frequency": [1.2]}), summ, diffs,
                   pd.DataFrame())
    v = verdicts(judged, 10.0).set_index("claim")
    assert set(v.verdict) == {NOT_APPLICABLE}
    assert "sweep samples alone" in v.reason["C5"] and "modes.2.frequency" in v.reason["C5"]
    other = judge(_config({"dt": [0.1, 0.2]}), summ, diffs, pd.DataFrame())
    assert verdicts(other, 10.0).set_index("claim").verdict["C5"] == NOT_APPLICABLE


# ------------------------------------------------------------------ the pair, from the run

PAIR = {"era": "next-era", "mstd": "next-mstd"}


def _renamed(*frames):
    """The tables with ERA and MSTD renamed as the ambient pair (methods and references)."""
    out = []
    for f in frames:
        f = f.copy()
        for col in ("method", "reference"):
            if col in f:
                f[col] = f[col].replace(PAIR)
        out.append(f)
    return out


def _ambient_config(lags=None, axes=None, samples=20000):
    doc = {"signal": {"excitation": "ambient", "samples": samples}, "sweep": {"snr_db": [10.0]},
           "estimate": {"methods": ["next-era", "next-mstd", "ssi-dat"],
                        "reference": "next-mstd"}}
    if lags is not None:
        doc["estimate"]["lags"] = lags
    if axes:
        doc["sweep"]["axes"] = axes
    return doc


def test_the_pair_is_taken_from_the_run():
    from bench.claims import applies, pair

    assert pair(["era", "mstd", "kung"], "mstd") == ("era", "mstd")
    assert pair(["next-era", "next-mstd", "ssi-cov"], "next-mstd") == ("next-era", "next-mstd")
    for methods, ref in ((["era", "mstd"], "era"), (["next-era", "ssi-cov"], "ssi-cov"),
                         (["next-era", "next-mstd"], "ssi-dat"), (["era", "next-mstd"], "mstd")):
        assert pair(methods, ref) is None and not applies(methods, ref)


def test_an_ambient_run_is_judged_on_next_era_minus_next_mstd_as_an_impulse_run_on_era_mstd():
    """The same tables, renamed: every verdict, estimate and interval is the impulse run's; with
    lags = 200 the correlation sequence has 200 samples and C2's centre is c = 100, as an impulse
    record's of N = 200. Rows of ERA and MSTD in an ambient run's tables (there are none in a
    real one) are not read: the pair is the run's."""
    summ, diffs, trends = tables(decay, decay, others={"ssi-dat": 1e-5})
    impulse = judge(_config() | {"estimate": {"methods": ["era", "mstd"], "reference": "mstd"}},
                    summ, diffs, trends)
    ambient = judge(_ambient_config(lags=200), *_renamed(summ, diffs, trends))
    pd.testing.assert_frame_equal(ambient, impulse)
    # the impulse pair's rows beside the ambient pair's change nothing
    both = judge(_ambient_config(lags=200), *(pd.concat([a, b]) for a, b in zip(
        _renamed(summ, diffs, trends), (summ, diffs.assign(diff_mean_damping=-1.0), trends),
        strict=True)))
    pd.testing.assert_frame_equal(both, impulse)
    v = verdicts(ambient, 10.0, ("next-era", "next-mstd")).set_index("claim")
    assert v.text["C1"] == ("NExT-ERA - NExT-MSTD mean damping is positive for every c and "
                            "falls as c grows")
    assert v.text["C5"] == "NExT-MSTD's mean-damping bias tends to 0 as N grows, NExT-ERA's does not"
    assert list(v.verdict) == list(verdicts(impulse, 10.0).verdict)


def test_with_the_default_lags_every_column_count_lies_below_c2_s_centre():
    # L = 2 c + 1: the centre c + 1/2, so C2's first part is judged on all 41 column counts
    # (with N = 200 and impulse records only the 20 below c = 100 are)
    summ, diffs, trends = _renamed(*tables(decay, decay))
    judged = judge(_ambient_config(), summ, diffs, trends)
    part = judged[(judged.claim == "C2") & (judged.part == "positive for c < centre")]
    assert part.statistic.str.endswith("41 column counts)").all()
    # fixed lags below every column count's double: no column count below the centre
    judged = judge(_ambient_config(lags=100), summ, diffs, trends)
    part = judged[(judged.claim == "C2") & (judged.part == "positive for c < centre")]
    assert set(part.verdict) == {NOT_APPLICABLE}
    assert set(part.statistic) == {"not testable: no column count below the centre c = 50"}


def test_c5_on_an_ambient_record_length_sweep_names_the_pair():
    summ, diffs = swept_tables(power(1e-3, -1.0), power(1e-3, 0.0))
    impulse = judge(_config({"samples": list(LENGTHS)}), summ, diffs, pd.DataFrame())
    ambient = judge(_ambient_config(axes={"samples": list(LENGTHS)}),
                    *_renamed(summ, diffs), pd.DataFrame())
    for col in ("verdict", "estimate", "ci_low", "ci_high", "rule"):
        pd.testing.assert_series_equal(ambient[col], impulse[col])
    c5 = ambient[ambient.claim == "C5"]
    assert set(c5.part.str.split(" [(]").str[0]) == {
        "NExT-MSTD's bias tends to 0", "NExT-ERA - NExT-MSTD does not vanish",
        "NExT-MSTD's bias is below half NExT-ERA's"}
    assert c5.statistic.str.contains("bias_next-mstd").any()
    assert not c5.statistic.str.contains("bias_mstd|bias_era").any()


@pytest.mark.parametrize("run", ["fig1", "fig1-hz", "fig1-10k", "methods", "mimo", "peers",
                                 "asymptotic", "asymptotic-sigma", "ambient"])
def test_a_committed_run_s_claims_are_rewritten_byte_for_byte(run, tmp_path):
    """Taking the pair from the run leaves an impulse run's claims.csv as it was, to the byte
    (and the committed ambient run's is what the code gives on its tables)."""
    import json

    from bench.store import write_csv

    from .helpers import ROOT

    d = ROOT / "results" / run
    config = json.loads((d / "manifest.json").read_text())["config"]
    fresh = judge(config, pd.read_csv(d / "summary.csv"), pd.read_csv(d / "differences.csv"),
                  pd.read_csv(d / "trends.csv"))
    write_csv(tmp_path / "claims.csv", fresh)
    assert (tmp_path / "claims.csv").read_bytes() == (d / "claims.csv").read_bytes()
