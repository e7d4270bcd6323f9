"""Cramér–Rao bound: analytic Jacobians, scaling, independent parametrisations, spec values."""

import numpy as np
import pytest

from bench.config import load_config, parse_config
from bench.crb import crb, fisher, jacobian, mimo_fisher, mimo_jacobian
from bench.noise import NoiseModel
from bench.shipped import shipped
from bench.signals import Mode, SignalModel
from bench.stats import summary_table
from bench.sweep import run_sweep

from .helpers import mimo_signal, note_signal, study_doc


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


# --- MIMO: the rank-one residue model -------------------------------------------------------

def wide_signal():
    """3 outputs, 2 inputs, a zero in a mode shape, the largest participation on input 1."""
    return SignalModel((Mode(1.0, 1.0, 0.03, (1.0, 0.0, -0.7), (0.5, -1.2)),
                        Mode(0.8, 1.4, 0.02, (0.4, 1.0, 0.9), (1.0, 0.3))),
                       0.2, 150, outputs=3, inputs=2)


def channel_noise(sig):
    """Unequal noise per channel, so that a wrong weighting cannot go unnoticed."""
    return 0.1 * (1.0 + np.arange(sig.outputs * sig.inputs).reshape(sig.outputs, sig.inputs))


def rank_one_samples(sig, theta, fixed):
    """y[k, o, i] = sum_m Im(c_o b_i exp((-sigma + i wd) t)), written out from the parameters.

    Per mode: sigma, wd, (Re c_o, Im c_o) for every output, then (Re b_i, Im b_i) for every
    input but ``fixed[m]``, where b is 1.
    """
    p, q = sig.outputs, sig.inputs
    t = np.arange(sig.samples) * sig.dt
    y = np.zeros((sig.samples, p, q))
    size = 2 * (p + q)
    for m, j in enumerate(fixed):
        th = theta[m * size:(m + 1) * size]
        c = th[2:2 + 2 * p:2] + 1j * th[3:3 + 2 * p:2]
        others = th[2 + 2 * p:]
        b = np.ones(q, dtype=complex)
        b[[i for i in range(q) if i != j]] = others[0::2] + 1j * others[1::2]
        z = np.exp((-th[0] + 1j * th[1]) * t)
        y += np.einsum("k,o,i->koi", z, c, b).imag
    return y


def rank_one_truth(sig, fixed):
    """True parameters in the layout of ``rank_one_samples``: c b^T = A shape participation^T."""
    rows = []
    for mode, w, j in zip(sig.modes, sig.omega, fixed, strict=True):
        shape, part = np.array(mode.shape), np.array(mode.participation)
        c, b = mode.amplitude * shape * part[j], part / part[j]
        row = [mode.damping * w, w * np.sqrt(1 - mode.damping**2)]
        row += [v for x in c for v in (x, 0.0)]
        row += [v for i, x in enumerate(b) if i != j for v in (x, 0.0)]
        rows += row
    return np.array(rows)


def central_jacobian(fun, theta, rel=1e-6):
    """Central differences of ``fun`` (any output shape) at ``theta``; last axis = parameter."""
    cols = []
    for j in range(theta.size):
        h = rel * max(1.0, abs(theta[j]))
        up, dn = theta.copy(), theta.copy()
        up[j] += h
        dn[j] -= h
        cols.append((fun(up) - fun(dn)) / (2 * h))
    return np.stack(cols, axis=-1)


def weighted_fisher(jac, noise):
    """Fisher matrix of a (samples, p, q, params) Jacobian with per-channel noise std."""
    j = (jac / noise[None, :, :, None]).reshape(-1, jac.shape[-1])
    return j.T @ j


def delta_bound(sig, cov, index):
    """sqrt of the delta-method variance of (zeta, f) from each mode's (sigma, wd) block."""
    zeta, freq = [], []
    for (a, b), mode, w in zip(index, sig.modes, sig.omega, strict=True):
        s, wd = mode.damping * w, w * np.sqrt(1 - mode.damping**2)
        blk = cov[np.ix_([a, b], [a, b])]
        gz = np.array([wd**2 / w**3, -s * wd / w**3])
        gf = np.array([s / w, wd / w]) / (2 * np.pi)
        zeta.append(np.sqrt(gz @ blk @ gz))
        freq.append(np.sqrt(gf @ blk @ gf))
    return np.array(zeta), np.array(freq)


def full_residue_bound(sig, noise_sigma):
    """Oracle: every channel its own amplitude and phase per mode (decay, damped frequency shared).

    The bound of a model with more unknowns than the realisation's; channels where a mode has
    zero gain carry no amplitude or phase of it.
    """
    t = np.arange(sig.samples) * sig.dt
    w_noise = 1.0 / np.asarray(noise_sigma, dtype=float).ravel()
    cols, index = [], []
    n_ch = sig.outputs * sig.inputs
    for mode, w in zip(sig.modes, sig.omega, strict=True):
        sigma, wd = mode.damping * w, w * np.sqrt(1.0 - mode.damping**2)
        e = np.exp(-sigma * t)
        sn, cs = np.sin(wd * t), np.cos(wd * t)
        gains = mode.amplitude * sig.channel_gains(mode).ravel()
        d_sigma = np.concatenate([-t * g * e * sn * wn for g, wn in zip(gains, w_noise, strict=True)])
        d_wd = np.concatenate([t * g * e * cs * wn for g, wn in zip(gains, w_noise, strict=True)])
        index.append((len(cols), len(cols) + 1))
        cols += [d_sigma, d_wd]
        for c in range(n_ch):
            if gains[c] == 0:
                continue
            for wave in (e * sn, gains[c] * e * cs):
                col = np.zeros(n_ch * sig.samples)
                col[c * sig.samples:(c + 1) * sig.samples] = wave * w_noise[c]
                cols.append(col)
    j = np.column_stack(cols)
    return delta_bound(sig, np.linalg.inv(j.T @ j), index)


def largest_participation(sig):
    return [int(np.argmax(np.abs(m.participation))) for m in sig.modes]


@pytest.mark.parametrize("make", [mimo_signal, wide_signal])
def test_mimo_jacobian_equals_finite_differences_of_the_rank_one_model(make):
    sig = make()
    fixed = largest_participation(sig)
    theta = rank_one_truth(sig, fixed)
    np.testing.assert_allclose(rank_one_samples(sig, theta, fixed), sig.clean(), rtol=0,
                               atol=1e-14)  # the truth is the signal
    fd = central_jacobian(lambda th: rank_one_samples(sig, th, fixed), theta)
    j_an = mimo_jacobian(sig)
    assert j_an.shape == fd.shape == (sig.samples, sig.outputs, sig.inputs, theta.size)
    np.testing.assert_allclose(j_an, fd, rtol=0, atol=1e-8 * np.abs(j_an).max())
    noise = channel_noise(sig)
    f_fd = weighted_fisher(fd, noise)
    np.testing.assert_allclose(mimo_fisher(sig, noise), f_fd, rtol=1e-6,
                               atol=1e-8 * np.abs(f_fd).max())


def test_mimo_bound_against_a_direct_polar_parametrisation():
    # (zeta, w, |c_o|, arg c_o, |b_i|, arg b_i) with b fixed to 1 at the *smallest*
    # participation instead of the largest: zeta and w are diagonal entries of F^-1, no delta
    # method, and neither the fixed entry nor the coordinates may change the bound
    sig = mimo_signal()
    p, q = sig.outputs, sig.inputs
    fixed = [int(np.argmin(np.abs(m.participation))) for m in sig.modes]
    t = np.arange(sig.samples) * sig.dt
    size = 2 * (p + q)

    def y(th):
        out = np.zeros((sig.samples, p, q))
        for m, j in enumerate(fixed):
            zeta, w, *rest = th[m * size:(m + 1) * size]
            c = np.array(rest[0:2 * p:2]) * np.exp(1j * np.array(rest[1:2 * p:2]))
            b = np.ones(q, dtype=complex)
            b[[i for i in range(q) if i != j]] = (np.array(rest[2 * p::2])
                                                  * np.exp(1j * np.array(rest[2 * p + 1::2])))
            z = np.exp(w * (-zeta + 1j * np.sqrt(1 - zeta**2)) * t)
            out += np.einsum("k,o,i->koi", z, c, b).imag
        return out

    theta = []
    for mode, w, j in zip(sig.modes, sig.omega, fixed, strict=True):
        part = np.array(mode.participation)
        c, b = mode.amplitude * np.array(mode.shape) * part[j], part / part[j]
        theta += [mode.damping, w]
        theta += [v for x in c for v in (abs(x), np.angle(x))]
        theta += [v for i, x in enumerate(b) if i != j for v in (abs(x), np.angle(x))]
    theta = np.array(theta)
    np.testing.assert_allclose(y(theta), sig.clean(), rtol=0, atol=1e-14)
    noise = channel_noise(sig)
    cov = np.linalg.inv(weighted_fisher(central_jacobian(y, theta, rel=1e-7), noise))
    got = crb(sig, noise)
    np.testing.assert_allclose(got.damping, np.sqrt(np.diag(cov)[0::size]), rtol=1e-6)
    np.testing.assert_allclose(got.frequency_hz, np.sqrt(np.diag(cov)[1::size]) / (2 * np.pi),
                               rtol=1e-6)


@pytest.mark.parametrize("make", [mimo_signal, wide_signal])
def test_mimo_bound_against_the_pseudo_inverse_of_the_over_parametrised_model(make):
    # c and b both free: F has a two-dimensional null space per mode (the complex scale c ->
    # alpha c, b -> b / alpha), and for the estimable (sigma, wd) any generalised inverse, here
    # a column-scaled pseudo-inverse, gives the bound
    sig = make()
    p, q = sig.outputs, sig.inputs
    t = np.arange(sig.samples) * sig.dt
    size = 2 + 2 * p + 2 * q

    def y(th):
        out = np.zeros((sig.samples, p, q))
        for m in range(len(sig.modes)):
            s, wd, *rest = th[m * size:(m + 1) * size]
            c = np.array(rest[0:2 * p:2]) + 1j * np.array(rest[1:2 * p:2])
            b = np.array(rest[2 * p::2]) + 1j * np.array(rest[2 * p + 1::2])
            out += np.einsum("k,o,i->koi", np.exp((-s + 1j * wd) * t), c, b).imag
        return out

    theta = []
    for mode, w in zip(sig.modes, sig.omega, strict=True):
        theta += [mode.damping * w, w * np.sqrt(1 - mode.damping**2)]
        theta += [v for x in mode.amplitude * np.array(mode.shape) for v in (x, 0.0)]
        theta += [v for x in mode.participation for v in (x, 0.0)]
    theta = np.array(theta)
    np.testing.assert_allclose(y(theta), sig.clean(), rtol=0, atol=1e-14)
    noise = channel_noise(sig)
    f_mat = weighted_fisher(central_jacobian(y, theta), noise)
    d = 1.0 / np.sqrt(np.diag(f_mat))
    scaled = d[:, None] * f_mat * d[None, :]
    eig = np.linalg.eigvalsh(scaled)
    null = 2 * len(sig.modes)
    assert eig[null - 1] < 1e-12 * eig[-1] and eig[null] > 1e-8 * eig[-1]  # a clean gap
    cov = d[:, None] * np.linalg.pinv(scaled, rcond=1e-10, hermitian=True) * d[None, :]
    zeta, freq = delta_bound(sig, cov, [(size * m, size * m + 1) for m in range(len(sig.modes))])
    got = crb(sig, noise)
    np.testing.assert_allclose(got.damping, zeta, rtol=1e-6)
    np.testing.assert_allclose(got.frequency_hz, freq, rtol=1e-6)


@pytest.mark.parametrize(("outputs", "inputs"), [(3, 1), (1, 3)])
def test_mimo_bound_equals_the_full_residue_bound_when_rank_one_is_no_constraint(outputs,
                                                                                 inputs):
    # one input (SIMO) or one output (MISO): every p x q residue has rank one
    shape = {3: (1.0, -0.6, 0.3), 1: (1.0,)}
    part = {3: (0.4, 1.0, -0.8), 1: (1.0,)}
    sig = SignalModel((Mode(1.0, 1.0, 0.02, shape[outputs], part[inputs]),
                       Mode(1.2, 1.2, 0.02, shape[outputs][::-1], part[inputs][::-1])),
                      0.2, 200, outputs=outputs, inputs=inputs)
    noise = channel_noise(sig)
    zeta, freq = full_residue_bound(sig, noise)
    got = crb(sig, noise)
    np.testing.assert_allclose(got.damping, zeta, rtol=1e-12)
    np.testing.assert_allclose(got.frequency_hz, freq, rtol=1e-12)


def test_mimo_bound_is_below_the_full_residue_bound_on_the_mimo_config():
    # configs/mimo.toml at 10 dB: the full-residue bound over the rank-one one is measured as
    # 1.770 and 1.978 (damping, modes 1 and 2), 1.863 and 1.792 (frequency)
    sig = mimo_signal()
    noise = sig.noise_sigma(10.0)
    zeta, freq = full_residue_bound(sig, noise)
    got = crb(sig, noise)
    assert np.all((zeta / got.damping > 1.6) & (zeta / got.damping < 2.2)), zeta / got.damping
    assert np.all((freq / got.frequency_hz > 1.6) & (freq / got.frequency_hz < 2.2))


def test_no_mimo_estimator_beats_the_bound():
    # Monte Carlo calibration on configs/mimo.toml: at 10 dB and c = 100, 200 realisations give
    # ERA efficiencies of 1.08 and 1.17 (damping), 1.06 and 1.08 (frequency); the Monte Carlo
    # error of an efficiency at 400 realisations is about 4 %, so an honest bound cannot fall
    # below 1 - 3 se by chance (the full-residue bound puts ERA near 0.6)
    import dataclasses

    cfg = load_config(shipped("mimo"))
    cfg = dataclasses.replace(
        cfg, sweep=dataclasses.replace(cfg.sweep, columns=(100,), snr_db=(10.0,),
                                       realisations=400),
        estimate=dataclasses.replace(cfg.estimate, methods=("era",)))
    s = summary_table(cfg, run_sweep(cfg, jobs=1))
    for q in ("damping", "frequency_hz"):
        eff, se = s[f"efficiency_{q}"], s[f"se_rms_{q}"] / s[f"crb_{q}"]
        assert ((eff > 1.0 - 3.0 * se) & (eff < 1.5)).all(), s


# --- coloured noise: AR(1) ------------------------------------------------------------------

AR1_PHIS = [0.5, 0.8, -0.6]


def direct_fisher(jac, noise_sigma, model):
    """Oracle: J^T Sigma^-1 J per channel, Sigma = sigma^2 phi^|i-j| built and solved in full.

    ``jac`` is (samples, params) or (samples, p, q, params); ``noise_sigma`` broadcasts to the
    channels.
    """
    n = jac.shape[0]
    chans = jac.reshape(n, -1, jac.shape[-1])
    sig = np.broadcast_to(np.asarray(noise_sigma, dtype=float), jac.shape[1:-1]).ravel()
    corr = model.correlation(n)
    f_mat = np.zeros((jac.shape[-1], jac.shape[-1]))
    for c in range(chans.shape[1]):
        f_mat += chans[:, c].T @ np.linalg.solve(sig[c] ** 2 * corr, chans[:, c])
    return f_mat


@pytest.mark.parametrize("phi", AR1_PHIS)
def test_ar1_bound_against_the_full_covariance_siso(phi):
    sig = note_signal()
    s = float(sig.noise_sigma(10.0))
    noise = NoiseModel("ar1", phi)
    f_direct = direct_fisher(jacobian(sig), s, noise)
    np.testing.assert_allclose(fisher(sig, s, noise), f_direct, rtol=1e-10,
                               atol=1e-12 * np.abs(f_direct).max())
    zeta, freq = delta_bound(sig, np.linalg.inv(f_direct),
                             [(4 * m + 2, 4 * m + 3) for m in range(len(sig.modes))])
    got = crb(sig, s, noise=noise)
    np.testing.assert_allclose(got.damping, zeta, rtol=1e-10)
    np.testing.assert_allclose(got.frequency_hz, freq, rtol=1e-10)


@pytest.mark.parametrize("phi", AR1_PHIS)
def test_ar1_bound_against_the_full_covariance_mimo(phi):
    sig = mimo_signal()
    s = channel_noise(sig)  # unequal per channel, so that a wrong weighting shows
    noise = NoiseModel("ar1", phi)
    f_direct = direct_fisher(mimo_jacobian(sig), s, noise)
    np.testing.assert_allclose(mimo_fisher(sig, s, noise), f_direct, rtol=1e-10,
                               atol=1e-12 * np.abs(f_direct).max())
    size = 2 * (sig.outputs + sig.inputs)
    zeta, freq = delta_bound(sig, np.linalg.inv(f_direct),
                             [(size * m, size * m + 1) for m in range(len(sig.modes))])
    got = crb(sig, s, noise=noise)
    np.testing.assert_allclose(got.damping, zeta, rtol=1e-10)
    np.testing.assert_allclose(got.frequency_hz, freq, rtol=1e-10)


@pytest.mark.parametrize("make", [note_signal, mimo_signal])
def test_ar1_with_phi_zero_is_the_white_bound(make):
    sig = make()
    s = sig.noise_sigma(10.0)
    white, ar0 = crb(sig, s), crb(sig, s, noise=NoiseModel("ar1", 0.0))
    np.testing.assert_allclose(ar0.damping, white.damping, rtol=1e-12)
    np.testing.assert_allclose(ar0.frequency_hz, white.frequency_hz, rtol=1e-12)


def test_white_noise_model_is_the_default_bit_for_bit():
    sig = note_signal()
    s = float(sig.noise_sigma(10.0))
    a, b = crb(sig, s), crb(sig, s, noise=NoiseModel())
    np.testing.assert_array_equal(a.damping, b.damping)
    np.testing.assert_array_equal(fisher(sig, s), jacobian(sig).T @ jacobian(sig) / s**2)


def test_ar1_bound_follows_the_noise_spectrum_at_the_modes():
    # The Note's modes sit at 0.20 and 0.24 rad per sample, far below Nyquist (pi). AR(1)
    # noise of unit variance has spectrum (1 - phi^2) / |1 - phi exp(-i w)|^2: about 5.0 and
    # 4.2 times white at the modes for phi = 0.8, about 0.26 for phi = -0.6, so at the same
    # sigma the bound grows (shrinks) roughly as the square root. Measured at 10 dB, sqrt(CRB)
    # over white: phi = 0.8, damping 2.105 and 1.810, frequency 2.134 and 2.101 (modes 1, 2);
    # phi = -0.6, damping 0.512 and 0.514.
    sig = note_signal()
    s = float(sig.noise_sigma(10.0))
    white = crb(sig, s)
    pos, neg = crb(sig, s, noise=NoiseModel("ar1", 0.8)), crb(sig, s, noise=NoiseModel("ar1", -0.6))
    for got, ref in ((pos.damping, white.damping), (pos.frequency_hz, white.frequency_hz)):
        assert np.all((got / ref > 1.6) & (got / ref < 2.4)), got / ref
    assert np.all((neg.damping / white.damping > 0.4) & (neg.damping / white.damping < 0.65))
