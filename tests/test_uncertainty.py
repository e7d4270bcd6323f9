"""Standard errors and intervals against the empirical spread over independent blocks.

A run of 60 x 50 realisations is split into 60 independent blocks of 50 (each block is what a
run with its own seed would give). The standard deviation across blocks of each statistic must
match the average standard error the tables report for one block. With 60 blocks the relative
sampling error of that standard deviation is about 1/sqrt(2 * 59) = 9 %, so a band of +-30 %
is over three of its standard errors.

The check is at 10 dB. At 5 dB and c = 64 one realisation in 3000 has a gross frequency error
(about 40 times the median), and a block of 50 mostly misses it, so the reported standard error
of an RMS is then too small for most blocks: a real limit of any moment-based standard error
under heavy tails, stated in :mod:`bench.stats`.
"""

import numpy as np
import pytest
from conftest import study_doc

from bench.config import parse_config
from bench.stats import differences_table, summary_table, trends_table
from bench.sweep import SweepResult, run_sweep

BLOCKS, PER = 60, 50


@pytest.fixture(scope="module")
def blocks():
    doc = study_doc(columns=[64, 80, 100], snr_db=[10.0], realisations=BLOCKS * PER)
    doc["run"] = {"jobs": 2, "chunk": 500}
    big = parse_config(doc)
    res = run_sweep(big)
    doc["sweep"]["realisations"] = PER
    one = parse_config(doc)
    out = []
    for b in range(BLOCKS):
        sl = slice(b * PER, (b + 1) * PER)
        r = SweepResult(res.damping[..., sl, :], res.frequency_hz[..., sl, :])
        out.append((summary_table(one, r), differences_table(one, r), trends_table(one, r)))
    return out


def _spread_matches(values, ses):
    values, ses = np.array(values), np.array(ses)
    ratio = values.std(axis=0, ddof=1) / ses.mean(axis=0)
    assert np.all((ratio > 0.7) & (ratio < 1.3)), ratio


@pytest.mark.parametrize(("stat", "se"), [
    ("mean_damping", "se_mean_damping"), ("rms_damping", "se_rms_damping"),
    ("mean_frequency_hz", "se_mean_frequency_hz"), ("rms_frequency_hz", "se_rms_frequency_hz"),
])
def test_summary_standard_errors(blocks, stat, se):
    _spread_matches([b[0][stat] for b in blocks], [b[0][se] for b in blocks])


@pytest.mark.parametrize("stat", ["diff_mean_damping", "diff_rms_damping",
                                  "diff_mean_frequency_hz"])
def test_paired_difference_standard_errors(blocks, stat):
    _spread_matches([b[1][stat] for b in blocks], [b[1][stat + "_se"] for b in blocks])


def test_interval_coverage(blocks):
    # the 95 % paired intervals of one block should cover the 3000-realisation value ~95 % of
    # the time; over 60 blocks x 6 rows, coverage below 85 % would be far outside chance
    pooled = np.mean([b[1]["diff_mean_damping"] for b in blocks], axis=0)
    low = np.array([b[1]["diff_mean_damping_ci_low"] for b in blocks])
    high = np.array([b[1]["diff_mean_damping_ci_high"] for b in blocks])
    coverage = ((low <= pooled) & (pooled <= high)).mean()
    assert 0.85 < coverage <= 1.0, coverage


def test_trend_standard_errors(blocks):
    sel = [b[2][b[2].statistic == "slope"] for b in blocks]
    _spread_matches([s["estimate"] for s in sel], [s["se"] for s in sel])


def test_trend_slope_is_least_squares_slope_of_the_curve(blocks):
    diffs, trends = blocks[0][1], blocks[0][2]
    for mode in (1, 2):
        d = diffs[diffs["mode"] == mode]
        slope = np.polyfit(d["columns"], d["diff_mean_damping"], 1)[0]
        t = trends[(trends["mode"] == mode) & (trends.statistic == "slope")
                   & (trends.quantity == "diff_mean_damping")]
        assert t.estimate.iloc[0] == pytest.approx(slope, rel=1e-10)


def test_paired_se_by_hand(small_config):
    rng = np.random.default_rng(5)
    shape = (2, 2, 3, 6, 2)
    damping = 0.02 + 0.002 * rng.standard_normal(shape)
    freq = 0.2 + 0.01 * rng.standard_normal(shape)
    damping[0, 1, 0, 2, 1] = np.nan  # ERA fails once: that realisation is not paired
    freq[0, 1, 0, 2, 1] = np.nan
    d = differences_table(small_config, SweepResult(damping, freq))
    row = d[(d.snr_db == 0.0) & (d["columns"] == 60) & (d["mode"] == 2)].iloc[0]
    era, mstd = damping[0, 1, 0, :, 1], damping[1, 1, 0, :, 1]
    ok = ~np.isnan(era)
    paired = era[ok] - mstd[ok]
    assert row.paired == 5
    assert row.diff_mean_damping == pytest.approx(np.nanmean(era) - mstd.mean(), rel=1e-12)
    assert row.diff_mean_damping_se == pytest.approx(paired.std(ddof=1) / np.sqrt(5), rel=1e-12)
    from scipy import stats

    half = stats.t.ppf(0.975, 4) * row.diff_mean_damping_se
    assert row.diff_mean_damping_ci_high - row.diff_mean_damping == pytest.approx(half, rel=1e-12)
