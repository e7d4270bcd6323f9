"""The claims verdict on constructed tables where a claim holds, fails or cannot be decided."""

import numpy as np
import pandas as pd
import pytest

from bench.claims import FAILS, HOLDS, UNDECIDED, combine, evaluate, verdicts

COLS = np.arange(60, 142, 2)


def tables(mean_diff, rms_diff, se=1e-5, snrs=(10.0, 5.0), slope_scale=None, rms=5e-3):
    """Constructed summary/differences/trends for one mode, every SNR the same curves x factor."""
    summ, diffs, trends = [], [], []
    for i, snr in enumerate(snrs):
        f = 1.0 + 2.0 * i if snr == 5.0 else 1.0
        md, rd = f * mean_diff(COLS), f * rms_diff(COLS)
        for method in ("era", "mstd"):
            summ.append(pd.DataFrame({"snr_db": snr, "columns": COLS, "method": method, "mode": 1,
                                      "rms_damping": rms, "se_rms_damping": rms / 10}))
        diffs.append(pd.DataFrame({
            "snr_db": snr, "columns": COLS, "mode": 1, "method": "era", "reference": "mstd",
            "paired": 100, "diff_mean_damping": md, "diff_mean_damping_se": se,
            "diff_rms_damping": rd, "diff_rms_damping_se": se}))
        for q, curve in (("diff_mean_damping", md), ("diff_rms_damping", rd)):
            slope = np.polyfit(COLS, curve, 1)[0]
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
    return pd.concat(summ), pd.concat(diffs), pd.DataFrame(trends)


def claim(judged, name, snr=10.0):
    sel = judged[judged.claim == name]
    if name != "C3":
        sel = sel[sel.snr_db == snr]
    return combine(sel.verdict)


def test_all_claims_hold_on_note_like_curves():
    def decay(c):
        return 1e-3 * np.exp(-(c - 60) / 30.0)

    judged = evaluate(*tables(decay, decay), samples=200)
    for name in ("C1", "C2", "C3", "C4"):
        assert claim(judged, name) == HOLDS, judged[judged.claim == name]
    assert set(verdicts(judged, 10.0).verdict) == {HOLDS}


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
    def decay(c):
        return 1e-3 * np.exp(-(c - 60) / 30.0)

    judged = evaluate(*tables(decay, decay, snrs=(10.0, 20.0)), samples=200)
    assert claim(judged, "C3") == "n/a"


@pytest.mark.parametrize(("parts", "expect"), [
    ([HOLDS, HOLDS], HOLDS), ([HOLDS, UNDECIDED], UNDECIDED), ([UNDECIDED, FAILS], FAILS),
])
def test_combine(parts, expect):
    assert combine(parts) == expect
