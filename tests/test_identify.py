"""Identification of a measured record (bench.identification) and `mstd-bench identify`.

Oracles: the block Hankel matrix and full SVDs of the kernels, noise-free exact recovery, plain
least squares on the full Vandermonde matrix, closed forms, bench.crb and finite differences,
Monte Carlo spread and coverage.
"""

import dataclasses
import json
import os
import signal
import threading
import warnings

import numpy as np
import pytest

import bench
import bench.kernels
from bench.api import IdentifyWarning
from bench.cli import app
from bench.crb import crb, residue_crb
from bench.identification import bootstrap as boot
from bench.identification import engine, realization, records, shapes, stabilisation
from bench.kernels import block_hankel, era, era_mimo, gram, mstd, mstd_mimo
from bench.signals import Mode, SignalModel

from .events import GUARD, cli, start
from .helpers import note_signal, runner

THREE = SignalModel((Mode(1.0, 1.0, 0.02), Mode(0.8, 1.7, 0.03), Mode(0.6, 2.6, 0.01)), 0.1,
                    400, "Hz")
SHAPES = ((1.0, 0.6, -0.4), (0.3, -1.0, 0.8), (0.7, 0.7, 1.0))
THREE_CH = SignalModel(tuple(Mode(m.amplitude, m.frequency, m.damping, s, (1.0,))
                             for m, s in zip(THREE.modes, SHAPES, strict=True)),
                       0.1, 400, "Hz", 3, 1)


def noisy(model, snr, key, channels=False):
    """One record of ``model`` at ``snr`` dB with the noise of ``default_rng(key)``."""
    rng = np.random.default_rng(key)
    if channels:
        clean = model.clean()[:, :, 0]
        return clean + model.noise_sigma(snr)[:, 0] * rng.standard_normal(clean.shape)
    return model.clean() + model.noise_sigma(snr) * rng.standard_normal(model.samples)


# ------------------------------------------------------------------ the Gram matrix


@pytest.mark.parametrize(("n", "c", "p"), [(200, 100, 1), (200, 60, 3), (201, 150, 2),
                                           (50, 1, 1), (50, 49, 1), (3000, 500, 2)])
def test_gram_matches_the_block_hankel_matrix(rng, n, c, p):
    y = rng.standard_normal((n, p))
    h = block_hankel(y[:, :, None], c)  # (r p) x (c + 1), block (i, j) = y[i + j]
    ref = h.T @ h
    scale = np.abs(ref).max()
    fft = gram.channel_gram_fft(y, c)
    assert np.abs(fft - ref).max() <= 1e-13 * scale
    np.testing.assert_array_equal(fft, fft.T)
    both = gram.channel_gram(np.stack([y, 2 * y]), c)  # the GEMM kernel for short records
    assert np.abs(both[0] - ref).max() <= 1e-13 * scale
    assert np.abs(both[1] - 4 * ref).max() <= 4e-13 * scale


@pytest.mark.parametrize(("n", "c", "p"), [(300, 100, 2), (1500, 450, 2)])
def test_gram_of_a_batch_is_each_records_gram_and_gives_the_full_svd(rng, n, c, p):
    """channel_gram of a batch equals that of each record alone, bit for bit, on the GEMM
    (c + 1 <= 400) and the FFT path; the square roots of its eigenvalues are the singular values
    of the plain full SVD of the block Hankel matrix to 1e-12 of the largest."""
    y = rng.standard_normal((3, n, p)) * np.array([1.0, 1e-3, 1e3])[:, None, None]
    batch = gram.channel_gram(y, c)
    for k in range(3):
        np.testing.assert_array_equal(batch[k], gram.channel_gram(y[k:k + 1], c)[0])
        s = np.linalg.svd(block_hankel(y[k][:, :, None], c), compute_uv=False)
        w = np.sqrt(np.maximum(np.linalg.eigvalsh(batch[k])[::-1], 0.0))
        assert np.abs(w[:len(s)] - s).max() <= 1e-12 * s[0]


# ------------------------------------------------------------------ realisations


@pytest.mark.parametrize("method", ["era", "mstd"])
def test_poles_of_every_order_match_the_full_svd(method):
    y = noisy(note_signal(), 10.0, [3, 1])
    real = realization.StateSpaceModel(gram.channel_gram(y[None, :, None], 100)[0], y[:101, None], method)
    kernel = {"era": era, "mstd": mstd}[method]
    for order in (2, 4, 6, 8):  # the leading n vectors of one decomposition give order n
        ref = kernel(y, 100, order)
        np.testing.assert_allclose(np.sort_complex(real.poles(order)),
                                   np.sort_complex(ref.poles), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(real.singular_values[:20], ref.singular_values[:20], rtol=1e-9)


@pytest.mark.parametrize("method", ["era", "mstd"])
def test_joint_poles_match_the_block_hankel_svd(method):
    kernel = {"era": era_mimo, "mstd": mstd_mimo}[method]
    long = dataclasses.replace(THREE_CH, samples=1200)
    for model, c in ((THREE_CH, 150), (long, 450)):  # the GEMM and the FFT Gram
        y = noisy(model, 10.0, [3, 2], channels=True)
        ref = kernel(y[:, :, None], c, 6)
        real = realization.StateSpaceModel(gram.channel_gram(y[None], c)[0], y[:c + 1], method)
        np.testing.assert_allclose(np.sort_complex(real.poles(6)), np.sort_complex(ref.poles),
                                   rtol=1e-9)
        np.testing.assert_allclose(real.singular_values[:12], ref.singular_values[:12],
                                   rtol=1e-9)


@pytest.mark.parametrize("method", ["era", "mstd"])
def test_realisation_shapes_are_the_true_shapes_without_noise(method):
    y = THREE_CH.clean()[:, :, 0]
    real = realization.StateSpaceModel(gram.channel_gram(y[None], 150)[0], y[:151], method)
    z, phi = real.poles(6, shapes=True)
    keep = z.imag > 0
    order = np.argsort(np.abs(np.log(z[keep])))
    found = shapes.normalised_shape(phi[:, keep].T[order])
    true = shapes.normalised_shape(np.array(SHAPES, complex))
    np.testing.assert_allclose(np.diag(shapes.mac(found, true)), 1.0, atol=1e-10)


def test_batch_poles_take_the_fast_path_to_the_same_poles(rng):
    sig = note_signal()
    y = sig.clean() + 0.3 * rng.standard_normal((5, 200))
    for method, kernel in (("era", era), ("mstd", mstd)):
        got = realization.batch_poles(y[:, :, None], 100, 4, method)
        ref = kernel(y, 100, 4).poles
        np.testing.assert_allclose(np.sort_complex(got), np.sort_complex(ref), rtol=1e-9)
    y3 = np.stack([noisy(THREE_CH, 10.0, [4, k], channels=True) for k in range(3)])
    for method, kernel in (("era", era_mimo), ("mstd", mstd_mimo)):
        got = realization.batch_poles(y3, 150, 6, method)
        ref = kernel(y3[..., None], 150, 6).poles
        np.testing.assert_allclose(np.sort_complex(got), np.sort_complex(ref), rtol=1e-9)


# ------------------------------------------------------------------ residues, shapes


def test_residues_recover_amplitudes_and_phases_and_match_plain_least_squares(rng):
    n, dt = 300, 0.1
    s = np.array([-0.05 + 2.0j, -0.2 + 5.0j, 0.01 + 3.0j])  # the last grows: |z| > 1
    c = np.array([[1.0 + 0.5j, -0.3j], [0.2 - 0.7j, 0.9 + 0.0j], [1e-3 + 0j, 2e-3j]])
    t = np.arange(n) * dt
    y = (c[None, :, :] * np.exp(s[None, :, None] * t[:, None, None])).imag.sum(axis=1)
    y = y + 0.5 * np.exp(-0.3 * t)[:, None] * np.array([1.0, -2.0])  # a real pole
    z = np.concatenate([np.exp(s * dt), np.exp(np.conj(s) * dt), [np.exp(-0.3 * dt)]])
    got, fitted, rss = shapes.fit_residues(y, z)
    np.testing.assert_allclose(got, c, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(fitted, y, atol=1e-11)
    assert (rss < 1e-20).all()
    yn = y + 0.01 * rng.standard_normal(y.shape)
    got, fitted, rss = shapes.fit_residues(yn, z)
    vander = np.exp(np.arange(n)[:, None] * np.log(z)[None, :])  # plain complex least squares
    coef = np.linalg.lstsq(vander, yn.astype(complex), rcond=None)[0]
    np.testing.assert_allclose(got, 2j * coef[:3], rtol=1e-7)  # c = 2 i R
    np.testing.assert_allclose(rss, np.sum(np.abs(yn - (vander @ coef).real) ** 2, axis=0),
                               rtol=1e-9)


def test_mpc_and_mac_closed_forms():
    real = np.array([[1.0, -0.5, 0.25]]) * np.exp(0.7j)  # a real mode, any complex scale
    circular = np.array([[1.0, 1j]])
    np.testing.assert_allclose(shapes.mpc(real), 1.0, rtol=1e-12)
    np.testing.assert_allclose(shapes.mpc(circular), 0.0, atol=1e-15)
    a = np.array([[1.0, 2.0, 0.0], [0.0, 0.0, 1.0]], complex)
    m = shapes.mac(a, a * np.array([[3j], [-2.0]]))
    np.testing.assert_allclose(m, np.eye(2), atol=1e-15)
    b = np.array([[1.0, 1.0, 1.0]], complex)
    assert shapes.mac(a[:1], b)[0, 0] == pytest.approx(9 / (5 * 3))  # |1 + 2|^2 / (5 * 3)
    shape = shapes.normalised_shape(np.array([[0.5j, -1.0j, 0.2]]))
    assert np.linalg.norm(shape) == pytest.approx(1.0)
    assert shape[0, 1].imag == 0.0 and shape[0, 1].real > 0


# ------------------------------------------------------------------ Cramér–Rao bound


def test_bound_at_phase_zero_is_bench_crb():
    sig = note_signal()
    d, f = residue_crb(sig.true_poles, np.array([[1.0], [1.2]]), np.array([0.1]), 0.2, 200)
    ref = crb(sig, 0.1)
    np.testing.assert_allclose(d, ref.damping, rtol=1e-10)
    np.testing.assert_allclose(f, ref.frequency_hz, rtol=1e-10)
    sigma = np.array([0.1, 0.2, 0.05])
    c = np.array([m.amplitude * np.array(m.shape) for m in THREE_CH.modes], complex)
    d, f = residue_crb(THREE_CH.true_poles, c, sigma, THREE_CH.dt, THREE_CH.samples)
    ref = crb(THREE_CH, sigma[:, None])
    np.testing.assert_allclose(d, ref.damping, rtol=1e-10)
    np.testing.assert_allclose(f, ref.frequency_hz, rtol=1e-10)


def test_bound_at_any_phase_against_finite_differences():
    # an independent model y[k, o] = A_o e^{-sigma t} sin(wd t + phi_o), polar residues, and its
    # Jacobian by central differences
    dt, n, sigma_n = 0.2, 120, np.array([0.05, 0.1])
    params = np.array([0.04, 1.1, 0.9, 0.8, -0.6, 2.1,   # sigma, wd, A1, phi1, A2, phi2
                       0.03, 1.6, 0.5, 2.4, 1.2, -0.3])
    t = np.arange(n) * dt

    def model(p):
        out = np.zeros((n, 2))
        for m in range(2):
            sg, wd = p[6 * m], p[6 * m + 1]
            for o in range(2):
                amp, ph = p[6 * m + 2 + 2 * o], p[6 * m + 3 + 2 * o]
                out[:, o] += amp * np.exp(-sg * t) * np.sin(wd * t + ph)
        return out

    jac = np.empty((n, 2, len(params)))
    for k in range(len(params)):
        h = 1e-6 * max(1.0, abs(params[k]))
        up, dn = params.copy(), params.copy()
        up[k] += h
        dn[k] -= h
        jac[:, :, k] = (model(up) - model(dn)) / (2 * h)
    jw = (jac / sigma_n[None, :, None]).reshape(2 * n, -1)
    cov = np.linalg.inv(jw.T @ jw)
    s = np.array([-params[0] + 1j * params[1], -params[6] + 1j * params[7]])
    c = np.array([[params[2] * np.exp(1j * params[3]), params[4] * np.exp(1j * params[5])],
                  [params[8] * np.exp(1j * params[9]), params[10] * np.exp(1j * params[11])]])
    d, f = residue_crb(s, c, sigma_n, dt, n)
    for m in range(2):
        sg, wd = params[6 * m], params[6 * m + 1]
        w = np.hypot(sg, wd)
        block = cov[6 * m:6 * m + 2, 6 * m:6 * m + 2]
        gz = np.array([wd**2 / w**3, -sg * wd / w**3])
        gf = np.array([sg / w, wd / w]) / (2 * np.pi)
        assert d[m] == pytest.approx(np.sqrt(gz @ block @ gz), rel=1e-6)
        assert f[m] == pytest.approx(np.sqrt(gf @ block @ gf), rel=1e-6)


# ------------------------------------------------------------------ degenerate records


@pytest.mark.parametrize(("name", "y"), [("constant", np.full(200, 3.0)),
                                         ("impulse", np.r_[1.0, np.zeros(199)]),
                                         ("zero", np.zeros(200)),
                                         ("long constant", np.full(50_000, -2.5))])
def test_records_without_signal_give_no_mode(name, y):
    # a constant's Hankel matrix has rank one: rounding must not become a mode above Nyquist
    with pytest.warns(IdentifyWarning):
        r = bench.identify(y, dt=0.2, order=4)
    assert np.isnan(r.frequency_hz).all(), name
    assert r.frequency_hz.shape == (2,)


def test_a_dc_offset_is_warned_about_and_detrending_keeps_both_modes():
    sig = note_signal()
    y = noisy(sig, 20.0, [5, 1]) + 2.0
    with pytest.warns(IdentifyWarning, match="real pole at z = 1"):
        lost = bench.identify(y, dt=0.2, order=4, columns=100)
    assert np.isnan(lost.frequency_hz).any()  # the offset took one of the two pole pairs
    kept = bench.identify(y, dt=0.2, order=4, columns=100, detrend="mean")
    np.testing.assert_allclose(kept.frequency_hz, sig.frequency_hz, rtol=3e-3)


# ------------------------------------------------------------------ stabilisation


def test_classes_against_the_previous_order():
    f_prev, d_prev = np.array([1.0, 2.0]), np.array([0.02, 0.05])
    f = np.array([1.005, 2.05, 1.9, 3.0])
    d = np.array([0.0205, 0.05, 0.051, 0.01])
    cls, partner = stabilisation.classify(f, d, None, f_prev, d_prev, None, 0.01, 0.05, 0.98)
    assert cls == ["stable", "new", "new", "new"]  # 2.05 is 2.5 % away, 1.9 5 %
    assert partner.tolist() == [0, -1, -1, -1]
    cls, _ = stabilisation.classify(np.array([1.005, 1.998]), np.array([0.03, 0.05]), None, f_prev,
                            d_prev, None, 0.01, 0.05, 0.98)
    assert cls == ["frequency", "stable"]
    phi_prev = np.array([[1.0, 0.0], [0.0, 1.0]], complex)
    phi = np.array([[1.0, 0.0], [0.6, 0.8]], complex)  # MAC 1 and 0.64
    cls, _ = stabilisation.classify(np.array([1.0, 2.0]), np.array([0.03, 0.05]), phi, f_prev, d_prev,
                            phi_prev, 0.01, 0.05, 0.98)
    assert cls == ["shape", "damping"]


@pytest.mark.parametrize("channels", [False, True])
def test_the_diagram_finds_exactly_the_true_modes_of_a_hidden_order_record(channels):
    model = THREE_CH if channels else THREE
    for key in range(4):
        y = noisy(model, 20.0, [8, key], channels)
        r = bench.identify(y, dt=model.dt, orders=range(2, 42, 2), axis=0,
                           channel_axis=1 if channels else None)
        assert r.frequency_hz.shape == (3,), (key, r.frequency_hz)
        np.testing.assert_allclose(r.frequency_hz, THREE.frequency_hz, rtol=2e-3)
        np.testing.assert_allclose(r.damping, THREE.damping, rtol=0.15)
        assert r.order == 6  # the lowest order holding every mode
        st = r.records[0].stabilisation
        assert set(st.mode[st.mode > 0]) == {1, 2, 3}


def test_a_white_noise_record_has_no_physical_mode():
    y = np.random.default_rng([8, 99]).standard_normal(1000)
    r = bench.identify(y, dt=0.1, orders=range(2, 42, 2))
    assert r.frequency_hz.shape == (0,)


# ------------------------------------------------------------------ joint identification


def test_joint_identification_shares_poles_and_recovers_the_shapes_at_20_db():
    true = shapes.normalised_shape(np.array(SHAPES, complex))
    runs = np.stack([noisy(THREE_CH, 20.0, [9, k], channels=True) for k in range(40)])
    r = bench.identify(runs, dt=THREE_CH.dt, order=6, columns=200, axis=1, channel_axis=2)
    assert r.frequency_hz.shape == (40, 3) and r.shapes.shape == (40, 3, 3)
    spread_f, spread_d = r.frequency_hz.std(axis=0), r.damping.std(axis=0)
    # every record's shared poles within 4 Monte Carlo standard deviations of the truth, and the
    # Monte Carlo mean within 4 of its standard errors plus the bound-sized bias ERA/MSTD have
    assert (np.abs(r.frequency_hz - THREE.frequency_hz) < 4 * spread_f).all()
    assert (np.abs(r.damping - THREE.damping) < 4 * spread_d).all()
    bound = crb(THREE_CH, THREE_CH.noise_sigma(20.0))
    assert (np.abs(r.frequency_hz.mean(0) - THREE.frequency_hz) < 4 * spread_f / np.sqrt(40)
            + bound.frequency_hz).all()
    assert (spread_f < 1.5 * bound.frequency_hz).all()  # near the bound, not per channel
    mac = np.einsum("kmo,mo->km", r.shapes.conj(), true)
    assert (np.abs(mac) ** 2 > 0.99).all()
    assert (r.mpc > 0.99).all()


def test_per_channel_records_disagree_where_joint_ones_share():
    y = noisy(THREE_CH, 10.0, [9, 1], channels=True)
    per = bench.identify(y, dt=THREE_CH.dt, order=6, axis=0)
    assert per.frequency_hz.shape == (3, 3)  # one record per channel
    assert np.ptp(per.frequency_hz[:, 1]) > 0  # the same mode, three different estimates
    joint = bench.identify(y, dt=THREE_CH.dt, order=6, axis=0, channel_axis=1)
    assert joint.frequency_hz.shape == (3,)


# ------------------------------------------------------------------ bootstrap


def test_bootstrap_uses_the_seed_k_noise_and_is_reproducible():
    y = noisy(note_signal(), 10.0, [12, 0])
    a = bench.identify(y, dt=0.2, order=4, columns=100, uncertainty=20, seed=3)
    b = bench.identify(y, dt=0.2, order=4, columns=100, uncertainty=20, seed=3)
    c = bench.identify(y, dt=0.2, order=4, columns=100, uncertainty=20, seed=4)
    np.testing.assert_array_equal(a.uncertainty["damping_std"], b.uncertainty["damping_std"])
    assert (a.uncertainty["damping_std"] != c.uncertainty["damping_std"]).all()
    # the replicates are the fitted model plus sigma * default_rng([seed, k]) draws
    rec = a.records[0]
    fit = shapes.fit_order(y[:, None], realization.poles_by_method(
        y[:, None], engine.Settings(columns=100, order=4))[0](4), 0.2)
    est = boot.bootstrap(fit["fitted"], fit["sigma"], rec.poles, dt=0.2, columns=100, order=4,
                          method="mstd", detrend="none", replicates=20, seed=3)
    f = np.abs(est) / (2 * np.pi)
    np.testing.assert_allclose(a.uncertainty["frequency_std"], f.std(axis=0, ddof=1), rtol=1e-12)
    one = fit["fitted"][:, 0] + fit["sigma"][0] * np.random.default_rng([3, 7]).standard_normal(200)
    z = mstd(one, 100, 4).poles
    s = bench.kernels.assign_to_modes(bench.kernels.continuous_poles(z[None], 0.2), rec.poles)
    np.testing.assert_allclose(est[7], s[0], rtol=1e-9)
    # the bootstrap spread is the Monte Carlo spread's size, near the bound
    assert (a.uncertainty["damping_std"] < 2 * a.uncertainty["damping_crb"]).all()
    assert (a.uncertainty["damping_std"] > 0.5 * a.uncertainty["damping_crb"]).all()


# ------------------------------------------------------------------ long records


def test_a_million_samples_at_the_default_column_count_stay_small(tmp_path):
    import tracemalloc

    model = SignalModel((Mode(1.0, 5.0, 0.01), Mode(0.7, 12.0, 0.02)), 1e-3, 1_000_000, "Hz")
    y = noisy(model, 0.0, [13, 0])
    tracemalloc.start()
    r = bench.identify(y, dt=1e-3, order=4)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert r.columns == 800  # the default is bounded, not N / 2
    assert peak < 200 * 2**20, peak / 2**20  # a dense SVD of the default would need terabytes
    np.testing.assert_allclose(r.frequency_hz, model.frequency_hz, rtol=1e-3)


# ------------------------------------------------------------------ the command


@pytest.fixture
def record(tmp_path):
    sig = note_signal()
    t = np.arange(sig.samples) * sig.dt
    path = tmp_path / "rec.csv"
    np.savetxt(path, np.column_stack([t, sig.clean(), 0.5 * sig.clean()]), delimiter=",",
               header="time,a,b", comments="")
    return path, sig


def test_per_channel_csv_recovers_the_modes(record):
    path, sig = record
    res = runner.invoke(app, ["identify", str(path), "--per-channel", "--format", "csv"])
    assert res.exit_code == 0, res.output
    lines = res.output.strip().splitlines()
    assert lines[0].startswith("channel,mode,frequency_hz,damping,")
    rows = [ln.split(",") for ln in lines[1:]]
    assert [r[0] for r in rows] == ["a", "a", "b", "b"]
    for r in rows:
        k = int(r[1]) - 1
        assert float(r[2]) == pytest.approx(sig.frequency_hz[k], rel=1e-9)
        assert float(r[3]) == pytest.approx(sig.damping[k], rel=1e-8)


def test_joint_csv_carries_the_shapes_and_quotes_names(tmp_path):
    y = noisy(THREE_CH, 30.0, [14, 0], channels=True)
    path = tmp_path / "rec.csv"
    np.savetxt(path, y, delimiter=",", header='"north, top",east,up', comments="")
    res = runner.invoke(app, ["identify", str(path), "--dt", "0.1", "--order", "6",
                              "--format", "csv"])
    assert res.exit_code == 0, res.output
    from io import StringIO

    import pandas as pd

    table = pd.read_csv(StringIO(res.output))
    assert list(table.channel[:3]) == ["north, top", "east", "up"]
    assert {"shape_re", "shape_im", "mpc", "amplitude", "phase_deg"} <= set(table.columns)
    true = shapes.normalised_shape(np.array(SHAPES, complex))
    for m in range(3):
        rows = table[table["mode"] == m + 1]
        phi = rows.shape_re.to_numpy() + 1j * rows.shape_im.to_numpy()
        assert shapes.mac(phi, true[m])[0, 0] > 0.999
        assert rows.frequency_hz.nunique() == 1  # shared


def test_json_plot_and_orders(tmp_path):
    y = noisy(THREE_CH, 20.0, [8, 0], channels=True)
    npy = tmp_path / "y.npy"
    np.save(npy, y)
    png = tmp_path / "stab.png"
    res = runner.invoke(app, ["identify", str(npy), "--dt", "0.1", "--format", "json",
                              "--orders", "2:30:2", "--plot", str(png), "--uncertainty", "20"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)  # warnings and progress go to stderr
    assert out["identification"] == "joint" and out["method"] == "mstd"
    rec = out["records"][0]
    assert rec["order"] == 6 and len(rec["modes"]) == 3
    np.testing.assert_allclose([m["frequency_hz"] for m in rec["modes"]], THREE.frequency_hz,
                               rtol=2e-3)
    mode = rec["modes"][0]
    assert len(mode["shape"]) == 3 and mode["stabilisation"]["orders_stable"] >= 5
    assert mode["uncertainty"]["damping"]["crb"] > 0 and len(rec["mac"]) == 3
    assert rec["stabilisation"]["orders"] == list(range(2, 31, 2))
    assert {p["stability"] for p in rec["stabilisation"]["poles"]} <= set(stabilisation.CLASSES)
    assert png.stat().st_size > 0


def test_table_prints_modes_shapes_and_singular_values(record):
    path, _ = record
    res = runner.invoke(app, ["identify", str(path), "--order", "4"])
    assert res.exit_code == 0, res.output
    assert "jointly (2 channels, shared poles)" in res.output
    assert "MAC between the modes" in res.output and "leading singular values" in res.output


@pytest.mark.parametrize(("args", "needle"), [
    (["--plot", ""], "--plot ''"),
    (["--plot", "{tmp}"], "not a directory"),
    (["--plot", "{tmp}/"], "not a directory"),
    (["--plot", "out.txt"], ".png, .pdf or .svg"),
    (["--plot", "{tmp}/none/x.png"], "does not exist"),
    (["--dt", "1e-320"], "--dt 1e-320"),
    (["--dt", "nan", "--time-column", "1"], "--dt nan"),
    (["--dt", "inf"], "--dt inf"),
    (["--delimiter", ""], "--delimiter ''"),
    (["--delimiter", "ab"], "--delimiter 'ab'"),
    (["--orders", "3:9"], "even integer"),
    (["--orders", "x"], "--orders 'x'"),
    (["--order", "6", "--orders", "2:4"], "--order 6"),
    (["--columns", "100000"], "--columns 100000"),
    (["--method", "ls"], "--per-channel"),
    (["--tol-frequency", "0"], "--tol-frequency"),
    (["--uncertainty", "1"], "--uncertainty"),
    (["--format", "xml"], "--format"),
])
def test_bad_options_exit_2_with_one_message(record, tmp_path, args, needle):
    path, _ = record
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    res = runner.invoke(app, ["identify", str(path), *args])
    assert res.exit_code == 2, res.output
    assert needle in res.output and "Traceback" not in res.output
    assert not (tmp_path / ".png").exists() and not (tmp_path.parent / f"{tmp_path.name}.png").exists()


def test_the_tab_escape_the_hints_print_is_accepted(tmp_path):
    sig = note_signal()
    path = tmp_path / "rec.tsv"
    np.savetxt(path, np.column_stack([sig.clean(), sig.clean()]), delimiter="\t")
    res = runner.invoke(app, ["identify", str(path), "--dt", "0.2", "--delimiter", ",",
                              "--per-channel"])
    assert res.exit_code == 2 and "pass --delimiter '\\t'" in res.output, res.output
    res = runner.invoke(app, ["identify", str(path), "--dt", "0.2", "--delimiter", "\\t",
                              "--format", "csv", "--per-channel"])
    assert res.exit_code == 0, res.output


def test_warnings_go_to_stderr_and_name_the_channel(tmp_path):
    sig = note_signal()
    path = tmp_path / "rec.csv"
    np.savetxt(path, np.column_stack([sig.clean() + 3.0, sig.clean()]), delimiter=",",
               header="offset,clean", comments="")
    res = runner.invoke(app, ["identify", str(path), "--dt", "0.2", "--per-channel"])
    assert res.exit_code == 0, res.output
    assert "warning: channel offset: a real pole" in res.output


def test_progress_is_quiet_at_first_then_occasional():
    import io

    now = [0.0]
    out = io.StringIO()
    prog = ident_progress(lambda: now[0], out, tty=False)
    for t, done in ((1.0, 1), (2.9, 2), (3.5, 3), (8.0, 4), (14.0, 5), (30.0, 6)):
        now[0] = t
        prog("bootstrap", done, 10)
    lines = out.getvalue().splitlines()
    assert lines == ["identify: bootstrap 3/10 (30 %), 4 s", "identify: bootstrap 5/10 (50 %), 14 s",
                     "identify: bootstrap 6/10 (60 %), 30 s"]


def ident_progress(clock, stream, tty):
    from bench.cli.progress import IdentifyProgress

    return IdentifyProgress(clock, stream, tty)


def test_ctrl_c_stops_a_long_identification_at_once(tmp_path):
    y = noisy(THREE_CH, 20.0, [15, 0], channels=True)
    big = np.tile(y, (25, 1))[:10_000]
    path = tmp_path / "y.npy"
    np.save(path, big)
    proc = start(cli("identify", path, "--dt", "0.1", "--order", "6", "--columns", "2000",
                     "--uncertainty", "8000"), env={**os.environ, "PYTHONUNBUFFERED": "1"})
    # its first progress line: into the decomposition or the bootstrap, many minutes from its end
    line = proc.stderr.readline()
    assert line.startswith("identify: "), line + proc.communicate()[1]
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=GUARD)  # not hours: a hang fails here
    assert proc.returncode == 130, err
    assert "Traceback" not in err and err.strip().endswith("mstd-bench: interrupted"), err


def test_era_agrees_with_python_control():
    control = pytest.importorskip("control", reason="python-control is not installed")
    sig = note_signal()
    rng = np.random.default_rng([7, 7])
    y = sig.clean() + sig.noise_sigma(10.0) * rng.standard_normal(sig.samples)
    m, n = 90, 80  # python-control: m block rows, n columns of Hf, built from y[1:]
    sysd, s_ctrl = control.eigensys_realization(y[: m + n + 1], r=4, m=m, n=n)
    # its Hankel drops sample 0: H[i, j] = y[1 + i + j]; ours of y[1 : m+n+1] with c = n is the same
    ours = bench.kernels.era(y[1: m + n + 1], n, 4)
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(sysd.A)),
                               np.sort_complex(ours.poles), rtol=1e-10)
    np.testing.assert_allclose(s_ctrl[:10], ours.singular_values[:10], rtol=1e-10)


def test_a_long_lapack_call_does_not_hold_back_ctrl_c(monkeypatch):
    # a signal handler runs only in the main thread between bytecodes: the decomposition runs
    # in a helper thread that the main thread waits on in short steps
    with pytest.raises(ZeroDivisionError):  # the helper's exceptions reach the caller
        realization.in_thread(lambda: 1 / 0)
    release, returned = threading.Event(), threading.Event()

    def held_lapack(g):  # as LAPACK: outside the interpreter until done, here until released
        os.kill(os.getpid(), signal.SIGALRM)  # the Ctrl-C arrives meanwhile
        release.wait(GUARD)
        returned.set()
        return np.linalg.eigvalsh(np.eye(2)), np.eye(2)

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    monkeypatch.setattr(np.linalg, "eigh", held_lapack)
    previous = signal.signal(signal.SIGALRM, interrupt)
    try:
        with pytest.raises(KeyboardInterrupt):
            realization.eigh_descending(np.zeros((realization._THREAD_FROM, realization._THREAD_FROM)))
        assert not returned.is_set()  # raised while the call was still held
    finally:
        release.set()
        signal.signal(signal.SIGALRM, previous)


def test_help_states_the_default_column_count():
    res = runner.invoke(app, ["identify", "--help"], env={"COLUMNS": "200"})
    assert res.exit_code == 0
    # the help is at most 100 columns wide: the option's text wraps inside its table cell
    text = " ".join(res.output.replace("│", " ").split())
    assert "min(N // 2, max(800, 20 x the largest order), 4000)" in text


# ------------------------------------------------------------------ hostile records and options


@pytest.mark.parametrize("shift", [-990, -300, 300, 990])
def test_identification_is_free_of_the_records_scale(shift):
    # scaling by 2^k is exact: the same modes, the residues scaled, no warning of any kind (a
    # record at 1e-300 once had a "mean large against the signal (standard deviation 0)")
    y = noisy(THREE, 20.0, [17, 0])
    ref = bench.identify(y, dt=0.1, order=6)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = bench.identify(np.ldexp(y, shift), dt=0.1, order=6)
    np.testing.assert_array_equal(r.frequency_hz, ref.frequency_hz)
    np.testing.assert_array_equal(r.damping, ref.damping)
    np.testing.assert_array_equal(r.residues, np.ldexp(ref.residues.real, shift)
                                  + 1j * np.ldexp(ref.residues.imag, shift))


def test_a_mean_is_judged_against_the_signal_at_any_scale(rig):
    # the worked example's record warns of nothing at order 4; at 1e-300 its squares underflow
    # and a standard deviation of 0 once made its mean "large against the signal"
    y, _ = rig
    for shift in (0, -1000, 990):
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            bench.identify(np.ldexp(y, shift), dt=0.002, axis=0, channel_axis=1, order=4)
    mean, std = records.mean_std(y)
    for shift in (-1070, -1000, 990):  # the statistics scale exactly with the record
        m, s = records.mean_std(np.ldexp(y, shift))
        if shift >= -1000:
            np.testing.assert_array_equal(m, np.ldexp(mean, shift))
        np.testing.assert_allclose(s, np.ldexp(std, shift), rtol=1e-6 if shift < -1000 else 0)


@pytest.fixture(scope="module")
def rig():
    """The worked example's rig: four modes, three sensors, a sensor bias, 15 dB."""
    shapes = [(1.0, 0.7, 0.3), (0.9, -0.2, -0.8), (0.4, -1.0, 0.6), (0.5, -0.4, 0.25)]
    modes = [(1.0, 2.4, 0.015), (0.6, 6.1, 0.020), (0.5, 6.6, 0.012), (0.3, 15.3, 0.010)]
    model = SignalModel(tuple(Mode(a, f, z, s, (1.0,)) for (a, f, z), s in
                              zip(modes, shapes, strict=True)), 0.002, 4000, "Hz", 3, 1)
    y = model.clean()[:, :, 0] + np.array([0.0, 0.05, 0.0])
    y += 0.02 * np.random.default_rng(20261216).standard_normal(y.shape)
    own = bench.identify(y, dt=0.002, axis=0, channel_axis=1, orders=range(2, 42, 2))
    return y, own


@pytest.mark.parametrize("order", [4, 8, 10, 24])
def test_a_given_order_reports_the_diagrams_modes_and_names_those_it_lacks(rig, order):
    y, own = rig
    assert own.order == 10 and len(own.frequency_hz) == 4  # the diagram alone
    with warnings.catch_warnings(record=True) as got:
        warnings.simplefilter("always")
        r = bench.identify(y, dt=0.002, axis=0, channel_axis=1, orders=range(2, 42, 2),
                           order=order)
    # the same physical modes with the same figures over the diagram, whatever the order
    np.testing.assert_array_equal(r.records[0].cluster["frequency_mean"],
                                  own.records[0].cluster["frequency_mean"])
    st = r.records[0].stabilisation
    held = {int(m) for m in st.mode[st.order == order] if m > 0}
    lacking = [m for m in range(1, 5) if m not in held]
    assert np.isfinite(r.frequency_hz[[m - 1 for m in held]]).all()
    assert np.isnan(r.frequency_hz[[m - 1 for m in lacking]]).all()
    notes = [str(w.message) for w in got if "holds no pole" in str(w.message)]
    if lacking:
        assert len(notes) == 1
        for m in lacking:
            f = own.records[0].cluster["frequency_mean"][m - 1]
            assert f"{m} at {f:.5g} Hz" in notes[0]
        assert notes[0].startswith(f"order {order} holds no pole of physical mode")
        assert notes[0].endswith("order 10, the diagram's own choice, holds every mode")
    else:
        assert not notes
    if order == 8:  # the sensor bias takes a pole pair: the 15.3 Hz mode has none at order 8
        assert lacking == [4]


def test_the_table_says_which_modes_have_no_pole_at_the_order(rig, tmp_path):
    y, _ = rig
    path = tmp_path / "rig.npy"
    np.save(path, y)
    res = runner.invoke(app, ["identify", str(path), "--dt", "0.002", "--orders", "2:40:2",
                              "--order", "8"])
    assert res.exit_code == 0, res.output
    assert "4 physical mode(s)" in res.output
    assert "warning: order 8 holds no pole of physical mode 4 at 15.3" in res.output
    row = next(ln for ln in res.output.splitlines() if ln.startswith("     4  "))
    assert "(no pole at order 8)" in row and "nan" not in row


@pytest.mark.parametrize(("args", "needle"), [
    (["--orders", "2:1000000000000:2"], "--orders '2:1000000000000:2': reaches order "
                                        "1,000,000,000,000, above the largest, 4000"),
    (["--orders", "2:100000000:2"], "--orders '2:100000000:2': reaches order 100,000,000"),
    (["--order", "1000000000000"], "--order 1000000000000: must be an even integer in 2 .. 4000"),
    (["--confidence", "0"], "--confidence 0.0: must be a number in the open interval (0, 1)"),
    (["--confidence", "1"], "--confidence 1.0: must be a number in the open interval (0, 1)"),
    (["--confidence", "0.9999999999999999"], "must be a number in the open interval (0, 1)"),
])
def test_options_are_refused_before_the_record_is_read(tmp_path, args, needle):
    res = runner.invoke(app, ["identify", str(tmp_path / "absent.csv"), "--dt", "0.1", *args])
    assert res.exit_code == 2, res.output
    assert needle in res.output and "absent.csv" not in res.output, res.output


@pytest.mark.parametrize(("args", "needle"), [
    (["--uncertainty", "1000000000"], "--uncertainty 1000000000: at most 100,000 bootstrap"),
    (["--uncertainty", "1" + "0" * 30], "--uncertainty 1000000000000000000000000000000: at most"),
    (["--orders", "2:400:2"], "rec.csv: 200 samples of 2 channels is too short for order 400, "
                              "which needs at least 600 samples"),
])
def test_options_too_large_for_the_record_are_one_message(record, args, needle):
    path, _ = record
    res = runner.invoke(app, ["identify", str(path), *args])
    assert res.exit_code == 2, res.output
    assert needle in res.output and "Traceback" not in res.output
    assert res.output.count("\n") == 1


@pytest.mark.parametrize(("content", "needle"), [
    ("1\n", "one.csv: 1 sample of 1 channel is too short for order 4, which needs at least 8"),
    ("1\n2\n3\n", "one.csv: 3 samples of 1 channel is too short for order 4"),
    (",".join(["1.0"] * 4000) + "\n", "one.csv: row 1 has 4,000 fields but the file has at "
                                      "most 2 lines: more channels than samples"),
    ("0\n1e308\n-1e308\n" + "1\n" * 20, "one.csv: a sample of magnitude 1e+308 (at index "
                                        "(1, 0)) is above 1e+300"),
])
def test_a_record_unfit_for_identification_is_named_not_an_option(tmp_path, content, needle):
    path = tmp_path / "one.csv"
    path.write_text(content)
    res = runner.invoke(app, ["identify", str(path), "--dt", "0.1"])
    assert res.exit_code == 2, res.output
    assert needle in res.output and "--columns" not in res.output, res.output


def test_a_long_orders_option_is_shown_cut(record):
    path, _ = record
    text = ",".join(str(2 * k) for k in range(1, 2003))
    res = runner.invoke(app, ["identify", str(path), "--orders", text])
    assert res.exit_code == 2 and "2,002 orders, more than the 2000" in res.output, res.output
    assert len(res.output) < 300


@pytest.mark.parametrize(("channels", "line"), [
    (1, "MSTD, columns 200 (H 200 x 201 per channel)"),
    (2, "MSTD jointly (2 channels, shared poles), columns 200 (H 200 x 201 per channel)")])
def test_the_method_line_reads_the_same_for_one_channel_and_several(tmp_path, channels, line):
    y = SignalModel((Mode(1.0, 1.0, 0.02),), 0.1, 400, "Hz").clean()
    path = tmp_path / "r.npy"
    np.save(path, np.column_stack([y * (k + 1) for k in range(channels)]))
    res = runner.invoke(app, ["identify", str(path), "--dt", "0.1", "--order", "2"])
    assert res.exit_code == 0, res.output
    assert res.output.splitlines()[1] == line
