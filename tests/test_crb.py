"""Cramér–Rao bound: analytic Jacobian, scaling, an independent parametrisation, spec values."""

import numpy as np
import pytest
from conftest import note_signal, study_doc

from bench.config import parse_config
from bench.crb import crb, fisher, jacobian
from bench.signals import Mode, SignalModel
from bench.stats import summary_table
from bench.sweep import run_sweep


def model_samples(theta, t):
    """The model at parameters (A, phi, sigma, wd) per mode, written out independently."""
    y = np.zeros_like(t)
    for a, phi, sigma, wd in theta.reshape(-1, 4):
        y += a * np.exp(-sigma * t) * np.sin(wd * t + phi)
    return y


def true_theta(sig):
    rows = []
    for m, w in zip(sig.modes, sig.omega, strict=True):
        rows.append([m.amplitude, 0.0, m.damping * w, w * np.sqrt(1 - m.damping**2)])
    return np.array(rows).ravel()


@pytest.mark.parametrize("unit", ["rad/s", "Hz"])
def test_analytic_jacobian_equals_finite_differences(unit):
    sig = note_signal(unit)
    t = np.arange(sig.samples) * sig.dt
    theta = true_theta(sig)
    fd = np.empty((sig.samples, theta.size))
    for j in range(theta.size):
        h = 1e-6 * max(1.0, abs(theta[j]))
        up, dn = theta.copy(), theta.copy()
        up[j] += h
        dn[j] -= h
        fd[:, j] = (model_samples(up, t) - model_samples(dn, t)) / (2 * h)
    j_an = jacobian(sig)
    np.testing.assert_allclose(j_an, fd, rtol=0, atol=1e-7 * np.abs(j_an).max())
    f_fd = fd.T @ fd / 0.3**2
    np.testing.assert_allclose(fisher(sig, 0.3), f_fd, rtol=1e-6, atol=1e-8 * np.abs(f_fd).max())


def test_bound_scales_exactly_with_noise():
    sig = note_signal()
    a, b = crb(sig, 0.1), crb(sig, 0.4)
    np.testing.assert_allclose(b.damping, 4.0 * a.damping, rtol=1e-12)
    np.testing.assert_allclose(b.frequency_hz, 4.0 * a.frequency_hz, rtol=1e-12)


def test_single_mode_against_direct_parametrisation():
    # parametrise by (A, phi, zeta, w) directly: var(zeta) is then a diagonal entry of F^-1,
    # with no delta method; the two must agree (invariance of the bound)
    sig = SignalModel((Mode(0.8, 1.3, 0.05),), 0.1, 300)
    t = np.arange(sig.samples) * sig.dt

    def y(p):
        a, phi, z, w = p
        return a * np.exp(-z * w * t) * np.sin(w * np.sqrt(1 - z * z) * t + phi)

    p0 = np.array([0.8, 0.0, 0.05, 1.3])
    jac = np.empty((t.size, 4))
    for j in range(4):
        h = 1e-7 * max(1.0, abs(p0[j]))
        up, dn = p0.copy(), p0.copy()
        up[j] += h
        dn[j] -= h
        jac[:, j] = (y(up) - y(dn)) / (2 * h)
    cov = np.linalg.inv(jac.T @ jac / 0.05**2)
    b = crb(sig, 0.05)
    assert b.damping[0] == pytest.approx(np.sqrt(cov[2, 2]), rel=1e-6)
    assert b.frequency_hz[0] == pytest.approx(np.sqrt(cov[3, 3]) / (2 * np.pi), rel=1e-6)


@pytest.mark.parametrize(("snr", "expect"), [(5.0, (0.0089, 0.0071)), (10.0, (0.0050, 0.0040)),
                                             (20.0, (0.0016, 0.0013))])
def test_reference_values_of_the_spec(snr, expect):
    sig = note_signal()
    np.testing.assert_allclose(crb(sig, float(sig.noise_sigma(snr))).damping, expect, atol=5e-5)


def test_era_at_square_hankel_is_near_the_bound_at_30_db():
    # subspace estimators are not efficient: at high SNR their RMS error sits 10-30 % above
    # sqrt(CRB). With 2000 realisations the Monte Carlo error of an RMS is about 1.6 %, so the
    # stated band [1.0, 1.35] of RMS / sqrt(CRB) cannot be met by chance.
    doc = study_doc(columns=[100], snr_db=[30.0], realisations=2000)
    doc["estimate"]["methods"] = ["era"]
    cfg = parse_config(doc)
    s = summary_table(cfg, run_sweep(cfg, jobs=2))
    assert ((s.efficiency_damping > 1.0) & (s.efficiency_damping < 1.35)).all(), s
    assert ((s.efficiency_frequency_hz > 1.0) & (s.efficiency_frequency_hz < 1.35)).all(), s
