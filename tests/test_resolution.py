"""The resolution rule: a pole counts for a mode only within the mode's gate (half the distance
to the nearest other mode in natural frequency); outside it the mode is misidentified, counted
apart from failures and left out of every statistic. Oracles: closed forms of the gate, hand
counts, the plain reference's loop, scipy's Wilson interval and the issue's measured cases."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from bench.config import load_config, parse_config
from bench.kernels import assign_to_modes, gate_radius, within_gate
from bench.pairing import paired_modes
from bench.shipped import shipped
from bench.stats import bound_informative, summary_table, wilson_interval
from bench.sweep import run_sweep
from bench.work import SweepResult

from .helpers import study_doc
from .plain_reference import POLES, paired_modal

S3 = np.array([-0.02 + 1.0j, -0.024 + 1.2j, -0.048 + 1.6j])


def _pole(w: float, zeta: float = 0.02) -> complex:
    return complex(-zeta * w, w * np.sqrt(1 - zeta**2))


def test_gate_is_half_the_gap_to_the_nearest_other_mode_and_at_most_half_the_frequency():
    w = np.abs(S3)
    np.testing.assert_allclose(gate_radius(S3), [(w[1] - w[0]) / 2, (w[1] - w[0]) / 2,
                                                 (w[2] - w[1]) / 2], rtol=1e-15)
    assert gate_radius(np.array([_pole(2.0)])) == pytest.approx(1.0, rel=1e-15)  # alone: w / 2
    far = np.array([_pole(1.0), _pole(5.0)])
    np.testing.assert_allclose(gate_radius(far), [0.5, 2.0], rtol=1e-15)
    assert (gate_radius(np.array([_pole(1.0, 0.02), _pole(1.0, 0.1)])) == 0).all()


def test_a_pole_beyond_the_midpoint_or_far_from_every_mode_is_misidentified():
    s_true = np.array([_pole(1.0), _pole(1.2)])
    z = np.exp(np.array([
        [_pole(1.01), _pole(1.19)],      # both resolved
        [_pole(1.11), _pole(8.2)],       # one pole past the midpoint, one noise pole
        [_pole(1.02), np.nan],           # mode 2 has no pole: a failure
        [_pole(1.0999), _pole(1.1999)],  # just inside the gate (1.1 is the midpoint)
    ]) * 0.2)
    z = np.concatenate([z, z.conj()], axis=1)
    f, d, wrong = paired_modes(z, 0.2, s_true)
    np.testing.assert_array_equal(wrong, [[0, 0], [1, 1], [0, 0], [0, 0]])
    np.testing.assert_array_equal(np.isnan(d), [[0, 0], [1, 1], [0, 1], [0, 0]])
    np.testing.assert_allclose(f[0], np.array([1.01, 1.19]) / (2 * np.pi), rtol=1e-12)
    # the old rule keeps every assigned pole, however far
    f_old, _, wrong_old = paired_modes(z, 0.2, s_true, "nearest")
    assert not wrong_old.any() and np.isfinite(f_old[1]).all()
    np.testing.assert_allclose(f_old[1] * 2 * np.pi, [1.11, 8.2], rtol=1e-12)


def test_gate_matches_the_plain_reference_loop_on_random_poles(rng):
    cand = rng.uniform(-0.3, 0.1, (400, 3)) + 1j * rng.uniform(0.7, 1.9, (400, 3))
    paired = assign_to_modes(cand, S3)
    got = within_gate(paired, S3)
    for k in range(400):
        z = np.exp(np.r_[cand[k], cand[k].conj()] * 0.2)
        f_ref, _ = paired_modal(z, 0.2, S3)
        np.testing.assert_array_equal(got[k], ~np.isnan(f_ref))
    assert 0.2 < got.mean() < 0.9  # the draw exercises both sides of the gates


def test_batched_equals_single():
    s_true = np.array([_pole(1.0), _pole(1.2)])
    cand = np.array([[_pole(1.01), _pole(1.3)], [_pole(1.15), _pole(0.5)]])
    batch = within_gate(assign_to_modes(cand, s_true), s_true)
    for k in range(2):
        np.testing.assert_array_equal(
            within_gate(assign_to_modes(cand[k:k + 1], s_true), s_true)[0], batch[k])


def test_summary_counts_misidentified_apart_and_leaves_them_out_of_the_statistics(small_config):
    cfg = small_config
    shape = (2, 2, 3, 6, 2)
    rng = np.random.default_rng(5)
    damping = 0.02 + 0.001 * rng.standard_normal(shape)
    freq = cfg.signal.frequency_hz + 0.001 * rng.standard_normal(shape)
    wrong = np.zeros(shape, bool)
    damping[0, 1, 0, [0, 2, 3], 1] = freq[0, 1, 0, [0, 2, 3], 1] = np.nan
    wrong[0, 1, 0, [2, 3], 1] = True  # of the three: one failure, two misidentified
    table = summary_table(cfg, SweepResult(damping, freq, wrong))
    row = table[(table.method == "era") & (table.snr_db == 0.0) & (table["columns"] == 60)
                & (table["mode"] == 2)].iloc[0]
    assert (row.failures, row.misidentified, row.realisations) == (1, 2, 6)
    assert row.resolution_rate == 0.5
    keep = np.isfinite(damping[0, 1, 0, :, 1])
    assert row.mean_damping == pytest.approx(damping[0, 1, 0, keep, 1].mean(), rel=1e-13)
    lo, hi = stats.binomtest(3, 6).proportion_ci(0.95, method="wilson")
    assert (row.resolution_rate_ci_low, row.resolution_rate_ci_high) == (
        pytest.approx(lo, abs=1e-12), pytest.approx(hi, abs=1e-12))
    assert table.misidentified.sum() == 2 and table.failures.sum() == 1
    others = table.drop(row.name)
    assert (others.resolution_rate == 1).all() and (others.resolution_rate_ci_high == 1).all()


@pytest.mark.parametrize(("k", "n"), [(0, 20), (1, 20), (10, 20), (19, 20), (20, 20), (7, 200),
                                      (163, 200), (1, 1)])
def test_wilson_interval_against_scipy(k, n):
    lo, hi = stats.binomtest(k, n).proportion_ci(0.95, method="wilson")
    got = wilson_interval(k, n)
    assert got[0] == pytest.approx(lo, abs=1e-12) and got[1] == pytest.approx(hi, abs=1e-12)


def test_bound_informative_at_a_third_of_the_gate():
    assert bound_informative([0.1, 1 / 3 + 1e-12, 1 / 3 - 1e-12, np.nan], 1.0).tolist() == [
        True, False, True, False]


@pytest.fixture(scope="module")
def close_modes():
    """suite/close-modes at 40 realisations, ERA and MSTD."""
    cfg = load_config(shipped("suite/close-modes"), {"sweep.realisations": 40, "run.jobs": 1})
    return cfg, run_sweep(cfg, jobs=1)


def test_close_modes_mode_2_is_mostly_misidentified_not_a_success(close_modes):
    """On the old rule about 80 % of suite/close-modes' mode-2 estimates were noise poles near
    1.3 Hz counted as successes (mean frequency 1.11 Hz against the true 0.167 Hz)."""
    cfg, res = close_modes
    table = summary_table(cfg, res)
    sig = cfg.signal
    from bench.sweep import records
    y = records(cfg, 0, 40)[0]
    for m, method in enumerate(cfg.estimate.methods):
        if method != "era":
            continue
        # the plain reference: full SVDs, linear_sum_assignment and the gate by loops
        ref = np.array([paired_modal(POLES[method](y[k], 100, 4), sig.dt, sig.true_poles)[0]
                        for k in range(40)])
        nearest = np.array([paired_modal(POLES[method](y[k], 100, 4), sig.dt, sig.true_poles,
                                         gated=False)[0] for k in range(40)])
        row = table[(table.method == method) & (table["mode"] == 2)].iloc[0]
        assert row.misidentified == (np.isfinite(nearest[:, 1]) & np.isnan(ref[:, 1])).sum()
        assert row.failures == np.isnan(nearest[:, 1]).sum()
        assert row.misidentified >= 0.6 * 40  # most of them
        # what is left is within the gate: the mean frequency is the mode's, not 1.1 Hz
        gate = table.gate_frequency_hz.iloc[1]
        assert abs(row.mean_frequency_hz - sig.frequency_hz[1]) < gate
        np.testing.assert_allclose(res.frequency_hz[m, 0, 0, :, 1], ref[:, 1], rtol=1e-9)
    assert (table.bound_informative == 0).all()  # sqrt(CRB) of frequency 3.6 gates


def test_the_notes_case_has_nothing_misidentified_and_an_informative_bound():
    cfg = parse_config(study_doc(columns=[60, 100], snr_db=[10.0, 5.0], realisations=30))
    table = summary_table(cfg, run_sweep(cfg, jobs=1))
    assert (table.misidentified == 0).all() and (table.bound_informative == 1).all()


def test_identify_bootstrap_counts_a_replicate_pole_outside_the_gate_as_missed(monkeypatch):
    """bench.identify's bootstrap pairs replicates with the reported modes by the same rule: a
    replicate whose pole for mode 2 is a noise pole (or mode 1's) has missed mode 2."""
    from bench.identification import bootstrap as boot

    modes = np.array([_pole(1.0), _pole(1.2)])
    reps = np.array([[_pole(1.01), _pole(1.19)], [_pole(1.0), _pole(6.0)],
                     [_pole(1.02), _pole(1.08)], [_pole(0.99), _pole(1.21)]])
    z = np.exp(np.concatenate([reps, reps.conj()], axis=1) * 0.2)
    monkeypatch.setattr(boot, "batch_poles_at",
                        lambda y, columns, orders, *a, **k: {n: z[:len(y)] for n in orders})
    out = boot.bootstrap(np.zeros((50, 1)), np.ones(1), modes, dt=0.2, columns=20, order=4,
                          method="era", detrend="none", replicates=4, seed=1)
    np.testing.assert_array_equal(np.isnan(out), [[0, 0], [0, 1], [0, 1], [0, 0]])
    np.testing.assert_allclose(out[3], reps[3], rtol=1e-12)
    summary = boot.interval_summary(np.abs(out) / (2 * np.pi), np.abs(modes) / (2 * np.pi), 0.95)
    assert summary["failures"].tolist() == [0, 2]


@pytest.mark.parametrize("value", ["Gated", "", 1, ["gated"], True, {"rule": "gated"}])
def test_pairing_is_validated_like_every_field(value):
    from bench.config import ConfigError

    doc = study_doc()
    doc["estimate"]["pairing"] = value
    with pytest.raises(ConfigError, match=r"estimate\.pairing.*must be one of gated, nearest"):
        parse_config(doc)


def test_nearest_pairing_is_the_old_rule_and_keys_its_own_work():
    doc = study_doc(columns=[100], snr_db=[10.0], realisations=8)
    doc["signal"]["modes"][1]["frequency"] = 1.05  # close modes: the rules differ
    gated = parse_config(doc)
    doc["estimate"]["pairing"] = "nearest"
    nearest = parse_config(doc)
    assert nearest.estimate.pairing == "nearest" and gated.estimate.pairing == "gated"
    assert nearest.study_hash() != gated.study_hash()
    assert parse_config(nearest.to_dict()).study_hash() == nearest.study_hash()
    res = run_sweep(nearest, jobs=1)
    assert not res.misidentified.any()
    from bench.sweep import records
    y = records(nearest, 0, 8)[0]
    sig = nearest.signal
    ref = np.array([paired_modal(POLES["era"](y[k], 100, 4), sig.dt, sig.true_poles,
                                 gated=False)[0] for k in range(8)])
    np.testing.assert_allclose(res.frequency_hz[0, 0, 0], ref, rtol=1e-9)
    assert run_sweep(gated, jobs=1).misidentified.any()
