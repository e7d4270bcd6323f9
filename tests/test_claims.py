"""The claims verdict on constructed tables where a claim holds, fails or cannot be decided."""

import numpy as np
import pandas as pd
import pytest

from bench.claims import (
    FAILS,
    HOLDS,
    NOT_APPLICABLE,
    UNDECIDED,
    combine,
    evaluate,
    verdicts,
)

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
